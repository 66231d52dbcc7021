"""KFC racing stack from Python: tracks, reference trajectories, the KFC (and every controller
the simulator knows, by name), simulated plants, closed-loop runs, the paper's experiment grid and
the calibration experiment.

Everything here is the Rust core (``kfc._kfc``); this package only re-exports it. Units are in
the names (``x_m``, ``speed_mps``, ``steer_rad``). Settings are dicts of the core's fields,
missing fields take the core's defaults, and a bad field raises :class:`SettingsError` naming it.
Plots are in :mod:`kfc.plot` (``pip install .[plot]``).
"""

from ._kfc import (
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
    controller,
    controller_names,
    default_config,
    paper_cells,
    read_log,
    reference,
    run,
    run_grid,
    run_trace,
)

__all__ = [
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
    "controller",
    "controller_names",
    "default_config",
    "paper_cells",
    "read_log",
    "reference",
    "run",
    "run_grid",
    "run_trace",
]
