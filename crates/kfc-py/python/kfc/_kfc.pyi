"""Type stubs of the compiled module ``kfc._kfc`` (checked against it by the test suite)."""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union, final

from typing_extensions import Self, disjoint_base  # disjoint_base: PEP 800

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike]
_Dict = Mapping[str, Any]
_Times = Union[float, npt.ArrayLike]

__version__: str
__all__ = [
    "KfcError",
    "TrackError",
    "TrajectoryError",
    "SettingsError",
    "StepError",
    "SimError",
    "LogError",
    "Track",
    "Trajectory",
    "Params",
    "Controller",
    "Kfc",
    "Status",
    "Plant",
    "controller",
    "controller_names",
    "run",
    "run_trace",
    "reference",
    "paper_cells",
    "run_grid",
    "calibrate",
    "default_config",
    "read_log",
    "vehicle_from_f1tenth",
    "rear_axle_state",
    "__version__",
]

class KfcError(ValueError):
    """Base class of every error raised by the kfc module."""

class TrackError(KfcError):
    """A track could not be loaded: ``file:line: problem``."""

class TrajectoryError(KfcError):
    """A reference trajectory could not be built from its settings."""

class SettingsError(KfcError):
    """Invalid settings, parameters or names: the message names the bad field."""

class StepError(KfcError):
    """A control step could not produce a safe command (non-finite input): brake."""

class SimError(KfcError):
    """A simulation, grid or calibration could not run."""

class LogError(KfcError):
    """An MCAP log could not be read: the message names the file."""

@final
class Track:
    """A closed race track: centre line (m) and widths to the right and left (m)."""

    @staticmethod
    def resolve(name_or_path: str, tracks_dir: Optional[_Path] = None) -> Track:
        """Built-in name (loop, figure8, uloop), a CSV file, or ``<name>_centerline.csv`` in
        ``tracks_dir`` (default ``$KFC_TRACKS_DIR``)."""
    @staticmethod
    def load(path: _Path) -> Track:
        """Load a track file (either F1tenth CSV format)."""
    @staticmethod
    def parse(text: str, name: str = "track", file: str = "<string>") -> Track:
        """Parse track text; ``file`` only names it in error messages."""
    @staticmethod
    def builtin_names() -> List[str]:
        """Names of the built-in tracks."""
    @property
    def name(self) -> str: ...
    @property
    def points(self) -> npt.NDArray[np.float64]:
        """Centre-line points, shape (n, 2), m."""
    @property
    def w_right_m(self) -> npt.NDArray[np.float64]:
        """Width to the right of each point, m."""
    @property
    def w_left_m(self) -> npt.NDArray[np.float64]:
        """Width to the left of each point, m."""
    @property
    def length_m(self) -> float:
        """Length of the closed centre-line polyline, m."""
    def to_centerline_csv(self) -> str: ...
    def __len__(self) -> int: ...

@final
class Trajectory:
    """A reference trajectory (spline path + time law); sampling wraps laps."""

    @staticmethod
    def feasible(track: Track, settings: Optional[_Dict] = None, limit: Optional[_Dict] = None) -> Trajectory:
        """Time-optimal within ``settings`` (``v_max_mps``, ``a_max_mps2``, ``u_min_mps``) and the
        curvature limit: by default the one ``kfc run``, ``kfc traj`` and kfc-car use (the
        dynamic car's calibrated limit x0.9); or ``{"mu": ...}`` (friction), ``{"a_lat_mps2":
        ...}`` (lateral acceleration, m/s²), ``{"u0_mps", "kappa0_radpm", "c"}`` (hyperbola)."""
    @staticmethod
    def infeasible(track: Track, speed_mps: float) -> Trajectory:
        """Constant speed ``speed_mps`` (m/s) along the path."""
    @staticmethod
    def infeasible_lap_time(track: Track, lap_time_s: float) -> Trajectory:
        """Constant speed that laps the track in ``lap_time_s`` (s)."""
    @staticmethod
    def from_samples(t: _Times, x: _Times, y: _Times, name: str = "samples") -> Trajectory:
        """Through timed samples (numpy arrays: ``t`` s increasing, ``x``, ``y`` m): the periodic
        spline through the points, passing each at its time (the first at 0). The last sample
        must return to the first (within 1 cm); bad samples raise ``TrackError``."""
    @staticmethod
    def raceline(track: str, speed_scale: float = 1.0, tracks_dir: Optional[_Path] = None) -> Trajectory:
        """The track's race line (``<Name>_raceline.csv``, found like the centre line) at its own
        speed profile times ``speed_scale``."""
    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str:
        """``"feasible"``, ``"infeasible"``, ``"raceline"`` or ``"samples"``."""
    @property
    def lap_time_s(self) -> float: ...
    @property
    def length_m(self) -> float: ...
    def sample(self, t_s: _Times) -> Dict[str, Any]:
        """The reference at ``t_s`` (s): floats for a float, numpy arrays for an array. Keys
        ``t_s x_m y_m vx_mps vy_mps ax_mps2 ay_mps2 heading_rad speed_mps curvature_radpm
        tangential_accel_mps2``."""
    def profile(self) -> Dict[str, npt.NDArray[np.float64]]:
        """``speeds_mps``, ``times_s``, ``bounds_mps`` per waypoint; ``accels_mps2``,
        ``segment_lengths_m`` per segment."""
    @property
    def limit(self) -> Optional[Dict[str, Any]]:
        """Feasible: the curvature speed limit used (``limit``: ``"lateral"``, ``"hyperbola"``,
        ``"none"`` or ``"custom"``, its parameters, ``factor``); ``None`` otherwise."""
    def to_dict(self) -> Dict[str, Any]:
        """``name``, ``kind``, ``lap_time_s``, ``length_m``, ``limit`` (text)."""

@final
class Params:
    """Vehicle constants of the kinematic bicycle from a dict of the core's fields."""

    def __new__(cls, fields: Optional[_Dict] = None) -> Self: ...
    @staticmethod
    def from_vehicle(vehicle: _Dict) -> Params:
        """The controllers' parameters for a ``vehicle`` dict (``DynamicParams``; see
        :func:`vehicle_from_f1tenth`): its geometry, limits, μ and top speed."""
    def to_dict(self) -> Dict[str, float]: ...
    def validate(self) -> None:
        """Raise :class:`SettingsError` naming the first bad field."""
    @property
    def wheelbase_m(self) -> float: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class Status:
    """How a control step went (none of these is an error)."""

    @property
    def speed_saturated(self) -> bool: ...
    @property
    def steer_saturated(self) -> bool: ...
    @property
    def threshold_active(self) -> bool: ...
    @property
    def solver_failed(self) -> bool: ...
    @property
    def fallback_active(self) -> bool: ...
    @property
    def iterations(self) -> int: ...
    def to_dict(self) -> Dict[str, Any]: ...

@disjoint_base
class Controller:
    """A trajectory-tracking controller: state in, speed and steering angle out."""

    @property
    def name(self) -> str: ...
    def reset(self, t_s: float, x_m: float, y_m: float, theta_rad: float, v_mps: float) -> None:
        """Prepare a run starting at reference time ``t_s`` (s) from this rear-axle state."""
    def step(
        self, t_s: float, x_m: float, y_m: float, theta_rad: float, v_mps: float, reference: Trajectory
    ) -> Tuple[float, float, Status]:
        """``(speed_mps, steer_rad, status)`` for the measured rear-axle state at reference time
        ``t_s``; raises :class:`StepError` when no safe command exists."""
    @property
    def reference(self) -> Optional[Trajectory]:
        """The reference :meth:`action` follows; setting it resets the controller at the next
        :meth:`action`."""
    @reference.setter
    def reference(self, value: Optional[Trajectory]) -> None: ...
    @property
    def lr_m(self) -> float:
        """CG to rear axle of the car it was made for, m."""
    @property
    def last_status(self) -> Optional[Status]:
        """How the last :meth:`action` went."""
    def action(
        self, t_s: float, obs: Mapping[str, Any], agent: int = ..., reference: Optional[Trajectory] = None  # agent: default 0
    ) -> npt.NDArray[np.float64]:
        """The F1tenth gym's action ``numpy.array([[steer_rad, speed_mps]])`` for ``agent`` of the
        gym's observation dict (``poses_x``, ``poses_y``, ``poses_theta``, ``linear_vels_x``,
        ``linear_vels_y``: the centre of gravity's, turned into the rear axle's by
        :func:`rear_axle_state`); the first call after a new reference resets the controller."""

@final
class Kfc(Controller):
    """The Kinematic Flat Controller; ``settings``: dict of ``k1..k4``, ``v_threshold_mps``,
    ``dt_s``."""

    def __new__(cls, params: Union[Params, _Dict, None] = None, settings: Optional[_Dict] = None) -> Self: ...
    @property
    def settings(self) -> Dict[str, float]: ...
    @settings.setter
    def settings(self, value: _Dict) -> None: ...
    @property
    def params(self) -> Params: ...

@final
class Plant:
    """A simulated car: ``"dynamic"`` or ``"kinematic"``."""

    def __new__(cls, kind: str = "dynamic", config: Optional[_Dict] = None) -> Self: ...
    @property
    def name(self) -> str: ...
    def reset(self, x_m: float, y_m: float, theta_rad: float, v_mps: float) -> None: ...
    def advance(
        self, speed_mps: float, steer_rad: float, dt_s: float, mode: str = "drive", substeps: int = ...  # default 1
    ) -> None:
        """``substeps`` integration steps of ``dt_s`` (s) towards the command."""
    def state(self) -> Tuple[float, float, float, float]:
        """True rear-axle ``(x_m, y_m, theta_rad, v_mps)``."""
    @property
    def steer_rad(self) -> float: ...
    @property
    def yaw_rate_radps(self) -> float: ...

def controller(kind: str = "kfc", config: Optional[_Dict] = None) -> Controller:
    """Any controller the simulator knows, by name (``"kfc"``, ``"nmpc"``, ``"kfc-path"``,
    ``"nmpc-fallback"``), from a ``SimConfig`` dict (sections ``vehicle``, ``kfc``, ``nmpc``,
    ``kfc_path``, ``fallback``, ...)."""

def controller_names() -> List[str]: ...
def run(
    track: Union[Track, str],
    kind: Union[str, Trajectory],
    speed: Optional[float] = None,
    *,
    config: Optional[_Dict] = None,
    no_noise: bool = False,
    delay_steps: Optional[int] = None,
    tracks_dir: Optional[_Path] = None,
    sensing: Optional[str] = None,
    plant_mu_scale: Optional[float] = None,
    controller: str = ...,  # default "kfc"
    plant: str = ...,  # default "dynamic"
    runs: int = ...,  # default 1
    seed: int = ...,  # default 1
    start: str = ...,  # default "flying"
    amax: Optional[float] = ...,  # a_max_mps2, default 2
    umin: Optional[float] = ...,  # u_min_mps, default 0.5
    nmpc_n: Optional[int] = ...,  # nmpc_horizon, default: the config's
    nmpc_dt: Optional[float] = ...,  # nmpc_dt_s, default: the config's
    speed_scale: float = ...,  # default 1
    **spec: Any,
) -> Dict[str, Any]:
    """Summary of ``runs`` closed-loop runs: the dict ``kfc run --json`` prints.

    ``kind``: ``"feasible"``, ``"infeasible"`` (both need ``speed``), ``"raceline"`` (the
    track's race line times ``speed_scale``), or a ``Trajectory`` to follow as it is (ε is
    measured against ``track``'s centre line). The keywords after ``plant_mu_scale`` are the
    run's ``RunSpec`` fields (``amax``, ``umin``, ``nmpc_n``, ``nmpc_dt`` are the CLI's names of
    ``a_max_mps2``, ``u_min_mps``, ``nmpc_horizon``, ``nmpc_dt_s``; any field may be given by
    its own name); an unknown keyword raises ``SettingsError`` naming it.

    ``sensing``: ``"default"`` or ``"realistic"``; ``plant_mu_scale``: the dynamic plant's
    friction scale in (0, 2] (``None``: the ``config``'s, ``"default"`` and 1)."""

def run_trace(
    track: Union[Track, str],
    kind: Union[str, Trajectory],
    speed: Optional[float] = None,
    *,
    controller: Union[Controller, str, None] = None,
    config: Optional[_Dict] = None,
    no_noise: bool = False,
    delay_steps: Optional[int] = None,
    tracks_dir: Optional[_Path] = None,
    sensing: Optional[str] = None,
    plant_mu_scale: Optional[float] = None,
    plant: str = ...,  # default "dynamic"
    seed: int = ...,  # default 1
    start: str = ...,  # default "flying"
    amax: Optional[float] = ...,
    umin: Optional[float] = ...,
    nmpc_n: Optional[int] = ...,
    nmpc_dt: Optional[float] = ...,
    speed_scale: float = ...,
    **spec: Any,
) -> Tuple[Dict[str, npt.NDArray[Any]], Dict[str, Any]]:
    """One run: ``(trace, metrics)``, the trace a dict of numpy arrays per control step;
    keywords as :func:`run`'s (one run: no ``runs``)."""

def reference(
    track: Union[Track, str],
    kind: str,
    speed: Optional[float] = None,
    *,
    config: Optional[_Dict] = None,
    tracks_dir: Optional[_Path] = None,
    plant: str = ...,  # default "dynamic"
    amax: Optional[float] = ...,
    umin: Optional[float] = ...,
    speed_scale: float = ...,
    **spec: Any,
) -> Trajectory:
    """The reference a run of these arguments follows."""

def paper_cells(
    controllers: Optional[Sequence[str]] = None,
    plant: Optional[str] = None,
    runs: Optional[int] = None,
    seed: Optional[int] = None,
    amax: Optional[float] = None,
    start: Optional[str] = None,
    tables: Optional[Sequence[str]] = None,
    references: Optional[_Path] = None,
    tracks_dir: Optional[_Path] = None,
) -> List[Dict[str, Any]]:
    """The cells of the paper's Tables I-IV, R and X as dicts (``tables``; default I-IV), with
    ``kfc grid``'s defaults: controllers kfc and nmpc, dynamic plant, 5 runs, seed 1, the paper's
    a_max (``amax`` sets Tables I and III), flying start. Table X runs every ``*.csv`` of the
    folder ``references`` (default ``$KFC_REFERENCES_DIR``) on the track its file name begins
    with (up to the first ``_``), looked up in ``tracks_dir`` (default ``$KFC_TRACKS_DIR``)."""

def run_grid(
    cells: Sequence[_Dict],
    config: Optional[_Dict] = None,
    jobs: Optional[int] = None,
    no_noise: bool = False,
    delay_steps: Optional[int] = None,
    tracks_dir: Optional[_Path] = None,
    sensing: Optional[str] = None,
    plant_mu_scale: Optional[float] = None,
) -> List[Dict[str, Any]]:
    """One summary dict per cell (records for ``pandas.DataFrame``)."""

def calibrate(vehicle: Optional[_Dict] = None, settings: Optional[_Dict] = None) -> Dict[str, Any]:
    """The calibration experiment: measured points and the fitted hyperbola ``fit``."""

def default_config() -> Dict[str, Any]:
    """The simulator's default ``SimConfig`` as a dict."""

def read_log(path: _Path) -> Dict[str, Any]:
    """Summary and the paper's metrics of an MCAP control-loop log, counted as the car's report
    counts a run (``ticks`` are run ticks; ``stop_brake_ticks``, ``brake_ticks``, ``episodes``,
    ``faults`` by name); ``metrics`` is ``None`` when no run tick had an accepted state."""

def vehicle_from_f1tenth(params: _Dict) -> Dict[str, Any]:
    """The ``vehicle`` section (``DynamicParams``) for the F1tenth gym's parameter dict (``mu``,
    ``C_Sf``, ``C_Sr``, ``lf``, ``lr``, ``h``, ``m``, ``I``, ``s_min``, ``s_max``, ``sv_min``,
    ``sv_max``, ``v_switch``, ``a_max``, ``v_min``, ``v_max``, ``width``, ``length``)."""

def rear_axle_state(
    x_m: float, y_m: float, yaw_rad: float, v_mps: float, beta_rad: float = 0.0, lr_m: Optional[float] = None
) -> Tuple[float, float, float, float]:
    """The rear axle's ``(x_m, y_m, theta_rad, v_mps)`` from the centre of gravity's pose, speed
    and side slip: ``x − lr cos ψ``, ``y − lr sin ψ``, ``ψ``, ``v cos β``."""

# ---- the car's TOML file and python -m kfc.bridge's simulated car (src/bridge.rs) -----------

__all__ += ["BridgeSim", "BridgeTick", "car_config", "car_reference", "quantile"]

def car_config(path: Optional[_Path] = None) -> Dict[str, Any]:
    """The car's TOML file (``kfc-car --config``), read and validated as kfc-car reads it, as a
    dict of every section with the defaults filled (``None``: the defaults). A bad file raises
    :class:`SettingsError` (``file:line: [section] field: problem``) whose attributes ``file``,
    ``line`` (``None`` when not at a line) and ``field`` (``transport.command_timeout_s``) hold
    the place."""

def car_reference(path: Optional[_Path] = None) -> Tuple[Track, Trajectory]:
    """The track and the reference of the car's TOML file's ``[trajectory]``, planned exactly as
    kfc-car plans them (timed samples when ``reference`` is set). Errors as :func:`car_config`."""

def quantile(values: Sequence[float], p: float) -> float:
    """The ``p``-quantile (``p`` in [0, 1]) by nearest rank, the project's: the value of rank
    ``ceil(p n)`` (at least 1) in ascending order; 0 when ``values`` is empty."""

@final
class BridgeTick:
    """One step of :class:`BridgeSim`: the state to publish (when ``publish``) and the watchdog."""

    @property
    def index(self) -> int: ...
    @property
    def publish(self) -> bool: ...
    @property
    def seq(self) -> int: ...
    @property
    def stamp_ns(self) -> int: ...
    @property
    def x_m(self) -> float: ...
    @property
    def y_m(self) -> float: ...
    @property
    def theta_rad(self) -> float: ...
    @property
    def v_mps(self) -> float: ...
    @property
    def yaw_rate_radps(self) -> float: ...
    @property
    def steer_rad(self) -> float: ...
    @property
    def braking(self) -> bool: ...
    @property
    def notice(self) -> Optional[str]: ...
    @property
    def done(self) -> bool: ...

@final
class BridgeSim:
    """The car of ``python -m kfc.bridge`` without its wire: the dynamic plant of the car's TOML
    file ``config``, stepped on a 1 ms grid (sleep until ``deadline_ns``, then ``step``), its
    state published every ``1 / state_rate_hz``, braking when commands stop."""

    def __new__(
        cls,
        config: Optional[_Path] = None,
        prefix: Optional[str] = None,
        start_t_s: float = 0.0,
        duration_s: Optional[float] = None,
    ) -> Self: ...
    @property
    def prefix(self) -> str: ...
    @property
    def command_timeout_s(self) -> float: ...
    @property
    def publish_every(self) -> int: ...
    @property
    def start(self) -> Tuple[float, float, float, float]:
        """Rear-axle ``(x_m, y_m, theta_rad, v_mps)`` the car starts at."""
    @property
    def deadline_ns(self) -> int:
        """When the next step is due, ``CLOCK_MONOTONIC`` ns (0 before the first step)."""
    def step(self, now_ns: int, command: Optional[Any] = None) -> BridgeTick:
        """One step at ``now_ns`` with the newest command (``mode``, ``speed_mps``,
        ``steer_rad``, ``accel_mps2``, as ``kfc.bridge.Command``) or ``None``."""
    def report(self, now_ns: int, bad_version: int = 0) -> Dict[str, Any]:
        """The run's report: ``python -m kfc.bridge --report-json``'s fields."""
