"""KFC racing stack from Python: tracks, reference trajectories, the KFC (and every controller
the simulator knows, by name), simulated plants, closed-loop runs, the paper's experiment grid and
the calibration experiment.

Everything here is the Rust core (``kfc._kfc``); this package only re-exports it. Units are in
the names (``x_m``, ``speed_mps``, ``steer_rad``). Settings are dicts of the core's fields,
missing fields take the core's defaults, and a bad field raises :class:`SettingsError` naming it.
Plots are in :mod:`kfc.plot` (``pip install .[plot]``); the car's side of kfc-car's
shared-memory link is :mod:`kfc.bridge` (``pip install .[bridge]``).

F1tenth conventions: :func:`vehicle_from_f1tenth` maps the gym's parameter dict onto the
``vehicle`` section, :func:`rear_axle_state` turns a centre-of-gravity state into the rear
axle's the controllers track, and ``Controller.action(t, obs, agent=0)`` takes the gym's
observation dict and returns its action, ``numpy.array([[steer, speed]])``.
"""

from typing import Any, Iterable, List, Optional

from ._kfc import (
    BridgeSim,
    BridgeTick,
    Controller,
    KfcError,
    LogError,
    Kfc,
    Params,
    Plant,
    SettingsError,
    SimError,
    Status,
    StepError,
    Track,
    TrackError,
    Trajectory,
    TrajectoryError,
    __version__,
    calibrate,
    car_config,
    car_reference,
    controller,
    controller_names,
    default_config,
    paper_cells,
    quantile,
    read_log,
    reference,
    rear_axle_state,
    run,
    run_grid as _run_grid,
    run_trace,
    vehicle_from_f1tenth,
)

__all__ = [
    "BridgeSim",
    "BridgeTick",
    "Controller",
    "KfcError",
    "LogError",
    "Kfc",
    "Params",
    "Plant",
    "SettingsError",
    "SimError",
    "Status",
    "StepError",
    "Track",
    "TrackError",
    "Trajectory",
    "TrajectoryError",
    "__version__",
    "calibrate",
    "car_config",
    "car_reference",
    "controller",
    "controller_names",
    "default_config",
    "paper_cells",
    "quantile",
    "read_log",
    "reference",
    "run",
    "run_grid",
    "run_trace",
    "rear_axle_state",
    "vehicle_from_f1tenth",
]


def _merged(config: Optional[Any], cell_config: Optional[Any]) -> Optional[Any]:
    """``config`` with a cell's own ``config`` over it, section by section."""
    if not cell_config:
        return config
    merged = dict(config or {})
    for key, value in cell_config.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def _grid_cell(cell: Any, kwargs: dict) -> Any:
    """One cell of :func:`run_grid` (a top-level function, so that it pickles by name for an
    executor's worker): the cell's own ``config`` over the shared one, and back in its record."""
    cell = dict(cell)
    own = cell.pop("config", None)
    jobs = kwargs.pop("jobs", 1)
    record = _run_grid([cell], jobs=jobs, **dict(kwargs, config=_merged(kwargs.get("config"), own)))[0]
    if own is not None:
        record["config"] = own
    return record


def run_grid(
    cells: Iterable[Any],
    config: Optional[Any] = None,
    jobs: Optional[int] = None,
    no_noise: bool = False,
    delay_steps: Optional[int] = None,
    tracks_dir: Optional[Any] = None,
    sensing: Optional[str] = None,
    plant_mu_scale: Optional[float] = None,
    executor: Optional[Any] = None,
    no_timing: bool = False,
) -> List[Any]:
    """Run the ``cells`` (dicts as :func:`paper_cells` gives them) and return one summary dict
    per cell, in order: records for ``pandas.DataFrame``. The overrides are :func:`run`'s. A
    cell may carry its own ``config`` (a ``SimConfig`` dict merged over ``config`` section by
    section: a gain sweep is one cell per gain), which its record carries back.

    Without ``executor`` the cells run in this process on ``jobs`` threads (default: every
    core). With one, any :class:`concurrent.futures.Executor` (a ``ProcessPoolExecutor``,
    Dask's ``Client.get_executor()``, Ray's), each cell is one task: the cells, the arguments
    and the records are plain dicts that pickle, the Rust work of a task releases the GIL, and a
    cell's record does not depend on where it ran (run ``i`` of a cell uses seed ``seed + i``),
    except the measured compute time ``step_us_median``, ``step_us_p99`` and ``step_us_max``;
    ``no_timing=True`` drops those (as ``kfc grid --no-timing``), and the records then equal
    the serial run's. The workers need the ``kfc`` package and the tracks (``tracks_dir``, or
    their ``$KFC_TRACKS_DIR``).
    """
    kwargs = dict(
        config=config,
        no_noise=no_noise,
        delay_steps=delay_steps,
        tracks_dir=None if tracks_dir is None else str(tracks_dir),
        sensing=sensing,
        plant_mu_scale=plant_mu_scale,
    )
    cells = list(cells)
    if executor is not None:
        futures = [executor.submit(_grid_cell, cell, kwargs) for cell in cells]
        records = [f.result() for f in futures]
    elif any(isinstance(c, dict) and "config" in c for c in cells):
        records = [_grid_cell(cell, dict(kwargs, jobs=jobs)) for cell in cells]
    else:
        records = list(_run_grid(cells, jobs=jobs, **kwargs))
    if no_timing:
        for r in records:
            for k in ("step_us_median", "step_us_p99", "step_us_max"):
                r.pop(k, None)
    return records
