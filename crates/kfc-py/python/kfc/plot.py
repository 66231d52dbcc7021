"""Plots of tracks, references and runs (matplotlib: ``pip install .[plot]``).

Each function draws on a matplotlib ``Axes`` (a new figure when ``ax`` is None) and returns it.
A ``trace`` is the first element of :func:`kfc.run_trace`'s result (a dict of numpy arrays).
"""

from __future__ import annotations

from typing import Any, Mapping, Optional, Sequence

import numpy as np

from . import Track, Trajectory

try:
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("kfc.plot needs matplotlib: pip install 'kfc[plot]'") from e

__all__ = ["track", "error_over_time", "speed_profile", "overview"]

Trace = Mapping[str, np.ndarray]


def _axes(ax: Any) -> Any:
    if ax is None:
        _, ax = plt.subplots()
    return ax


def _closed(a: np.ndarray) -> np.ndarray:
    return np.concatenate([a, a[:1]])


def track(
    t: Track,
    reference: Optional[Trajectory] = None,
    trace: Optional[Trace] = None,
    error: str = "err_t_m",
    ax: Any = None,
    samples: int = 2000,
) -> Any:
    """The track (centre line and edges), the reference path, and the driven path coloured by
    ``trace[error]`` (m) with a colour bar."""
    ax = _axes(ax)
    p = t.points
    # Edges for display only: the centre line offset along its normal by each side's width.
    d = np.gradient(p, axis=0)
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.linalg.norm(d, axis=1, keepdims=True)
    left = p + n * t.w_left_m[:, None]
    right = p - n * t.w_right_m[:, None]
    for edge in (left, right):
        ax.plot(_closed(edge[:, 0]), _closed(edge[:, 1]), color="0.6", lw=0.8)
    ax.plot(_closed(p[:, 0]), _closed(p[:, 1]), color="0.75", lw=0.6, ls="--", label="centre line")
    if reference is not None:
        s = reference.sample(np.linspace(0.0, reference.lap_time_s, samples))
        ax.plot(s["x_m"], s["y_m"], color="k", lw=1.0, label=f"reference ({reference.kind})")
    if trace is not None:
        xy = np.stack([trace["x_m"], trace["y_m"]], axis=1)
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        lc = LineCollection(segments, cmap="viridis", linewidths=2.0)
        lc.set_array(np.asarray(trace[error])[:-1])
        ax.add_collection(lc)
        ax.figure.colorbar(lc, ax=ax, label=f"{error} [m]")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(t.name)
    ax.legend(loc="best", fontsize="small")
    return ax


def error_over_time(
    trace: Trace, keys: Sequence[str] = ("err_t_m", "err_p_m", "err_c_m"), ax: Any = None, label: str = ""
) -> Any:
    """Tracking errors (m) against time (s)."""
    ax = _axes(ax)
    for k in keys:
        ax.plot(trace["t_s"], trace[k], label=f"{label} {k}".strip())
    ax.set_xlabel("t [s]")
    ax.set_ylabel("error [m]")
    ax.legend(loc="best", fontsize="small")
    return ax


def speed_profile(
    trace: Optional[Trace] = None, reference: Optional[Trajectory] = None, ax: Any = None, samples: int = 2000
) -> Any:
    """Reference speed and, from a trace, the car's and the commanded speed (m/s) against time."""
    ax = _axes(ax)
    if reference is not None:
        ts = np.linspace(0.0, reference.lap_time_s, samples)
        ax.plot(ts, reference.sample(ts)["speed_mps"], color="k", lw=1.0, label=f"reference ({reference.kind})")
    if trace is not None:
        ax.plot(trace["t_s"], trace["v_mps"], label="car")
        ax.plot(trace["t_s"], trace["cmd_speed_mps"], lw=0.8, alpha=0.7, label="command")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("speed [m/s]")
    ax.legend(loc="best", fontsize="small")
    return ax


def overview(t: Track, reference: Trajectory, trace: Trace, title: str = "") -> Any:
    """One figure: the track with both paths, the errors over time and the speed profile."""
    fig = plt.figure(figsize=(12, 5), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=[1.2, 1])
    track(t, reference, trace, ax=fig.add_subplot(grid[:, 0]))
    error_over_time(trace, ax=fig.add_subplot(grid[0, 1]))
    speed_profile(trace, reference, ax=fig.add_subplot(grid[1, 1]))
    if title:
        fig.suptitle(title)
    return fig
