"""Every out-of-range argument of the issue's list raises its kfc.KfcError subclass, never a
PanicException, OverflowError or TypeError, and never takes the interpreter down or hangs."""

import math
import time

import numpy as np
import pytest

import kfc


def circle_track_text(offset, n=50, radius=20.0):
    rows = []
    for i in range(n):
        a = 2.0 * math.pi * i / n
        rows.append(f"{offset + radius * math.cos(a)},{offset + radius * math.sin(a)},1,1\n")
    return "".join(rows)


def loop_ref():
    return kfc.Trajectory.infeasible(kfc.Track.resolve("loop"), 2.0)


def run(**kw):
    return kfc.run("loop", "infeasible", kw.pop("speed", 2.0), plant="kinematic", **kw)


CASES = {
    "speed 1e-300": (kfc.TrajectoryError, "speed_mps", lambda: kfc.run("loop", "infeasible", 1e-300)),
    "speed 1e-9": (kfc.TrajectoryError, "speed_mps", lambda: kfc.run("loop", "infeasible", 1e-9)),
    "feasible speed 1e-9": (kfc.TrajectoryError, "v_max_mps", lambda: kfc.run("loop", "feasible", 1e-9)),
    "timeout_laps 1e300": (kfc.SettingsError, "timeout_laps", lambda: run(config={"run": {"timeout_laps": 1e300}})),
    "a 1e12 track": (kfc.TrackError, r"beyond ±1e7 m", lambda: kfc.Track.parse(circle_track_text(1e12))),
    "a folded track": (
        kfc.TrackError,
        "folds back",
        lambda: kfc.Track.parse("0,0,1,1\n10,0,1,1\n20,0,1,1\n30,0,1,1\n20,0.0001,1,1\n10,0.0001,1,1\n"),
    ),
    "all points equal": (kfc.TrackError, "same point", lambda: kfc.Track.parse("1,1,1,1\n" * 5)),
    "delay_steps 4e9": (kfc.SettingsError, "delay_steps", lambda: run(delay_steps=4_000_000_000)),
    "delay_steps 4e9 float": (kfc.SettingsError, "delay_steps", lambda: run(delay_steps=4e9)),
    "delay_steps 2**40": (kfc.SettingsError, "integer", lambda: run(delay_steps=2**40)),
    "delay_steps -1": (kfc.SettingsError, "integer", lambda: run(delay_steps=-1)),
    "laps 4e9": (kfc.SettingsError, "laps", lambda: run(config={"run": {"laps": 4_000_000_000}})),
    "rate_hz 1e-300": (kfc.SettingsError, "rate_hz", lambda: run(config={"run": {"rate_hz": 1e-300}})),
    "substeps 4e9": (kfc.SettingsError, "substeps", lambda: run(config={"run": {"substeps": 4_000_000_000}})),
    "advance dt 1e300": (kfc.SettingsError, "dt_s", lambda: kfc.Plant("dynamic").advance(1.0, 0.0, 1e300)),
    "advance dt negative": (kfc.SettingsError, "dt_s", lambda: kfc.Plant("kinematic").advance(1.0, 0.0, -0.01)),
    "advance substeps -1": (
        kfc.SettingsError,
        "integer",
        lambda: kfc.Plant("kinematic").advance(1.0, 0.0, 0.01, substeps=-1),
    ),
    "advance NaN speed": (kfc.SettingsError, "command", lambda: kfc.Plant("kinematic").advance(math.nan, 0.0, 0.01)),
    "advance NaN steer": (kfc.SettingsError, "command", lambda: kfc.Plant("dynamic").advance(1.0, math.nan, 0.01)),
    "advance inf speed": (kfc.SettingsError, "command", lambda: kfc.Plant("dynamic").advance(math.inf, 0.0, 0.01)),
    "reset NaN": (kfc.SettingsError, "finite", lambda: kfc.Plant("kinematic").reset(0.0, math.nan, 0.0, 1.0)),
    "Kfc(settings=[1, 2])": (kfc.SettingsError, "must be a dict", lambda: kfc.Kfc(settings=[1, 2])),
    "sample(nan)": (kfc.TrajectoryError, "t_s", lambda: loop_ref().sample(math.nan)),
    "sample(inf)": (kfc.TrajectoryError, "t_s", lambda: loop_ref().sample(math.inf)),
    "runs 0": (kfc.SettingsError, "runs = 0 is out of range", lambda: run(runs=0)),
    "runs -1": (kfc.SettingsError, "integer", lambda: run(runs=-1)),
    "runs 1.5": (kfc.SettingsError, r"runs: .*1\.5.*expected u32", lambda: run(runs=1.5)),
    "seed -1": (kfc.SettingsError, "integer", lambda: run(seed=-1)),
    "friction mu 0": (
        kfc.TrajectoryError,
        "`mu` must be finite and > 0",
        lambda: kfc.Trajectory.feasible(kfc.Track.resolve("loop"), limit={"mu": 0}),
    ),
    "hyperbola c 0": (
        kfc.TrajectoryError,
        "`c` must be finite and > 0",
        lambda: kfc.Trajectory.feasible(kfc.Track.resolve("loop"), limit={"u0_mps": 1, "kappa0_radpm": 0, "c": 0}),
    ),
    "u_min above V_max": (
        kfc.TrajectoryError,
        "u_min_mps",
        lambda: kfc.Trajectory.feasible(kfc.Track.resolve("loop"), settings={"u_min_mps": 1000, "v_max_mps": 3}),
    ),
    "grid jobs 0": (
        kfc.SimError,
        "jobs = 0",
        lambda: kfc.run_grid([dict(kfc.paper_cells(tables=["I"])[0], track="loop")], jobs=0),
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_out_of_range_arguments_raise_their_kfc_error_quickly(name):
    cls, match, call = CASES[name]
    start = time.monotonic()
    with pytest.raises(cls, match=match):
        call()
    assert time.monotonic() - start < 5.0, name


def test_a_track_shifted_to_utm_sized_coordinates_laps_like_the_original():
    near = kfc.Trajectory.infeasible(kfc.Track.parse(circle_track_text(0.0)), 5.0)
    utm = kfc.Trajectory.infeasible(kfc.Track.parse(circle_track_text(5e6)), 5.0)
    assert utm.lap_time_s == pytest.approx(near.lap_time_s, rel=1e-9)
    t = np.linspace(0.0, near.lap_time_s, 50)
    assert np.allclose(utm.sample(t)["curvature_radpm"], near.sample(t)["curvature_radpm"], atol=1e-6)


def test_integral_floats_are_counts():
    # A float that holds an integer is that integer (4e9 above is out of range for its field).
    assert run(runs=1.0)["completed_runs"] == 1


# Hypothesis is a test requirement (scripts/test installs it): a missing one fails the import,
# never skips these silently.
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, 1e-300, 1e300, 4e9, 4_000_000_000, -1]),
)
RUN_FIELDS = ["rate_hz", "substeps", "laps", "timeout_laps", "abort_distance_m", "delay_steps"]

@settings(max_examples=60, deadline=5000)
@given(field=st.sampled_from(RUN_FIELDS), value=NUMBERS)
def test_any_run_setting_runs_or_raises_a_kfc_error(field, value):
    try:
        run(config={"run": {field: value, "laps": 1} if field != "laps" else {field: value}})
    except kfc.KfcError:
        pass

@settings(max_examples=80, deadline=5000)
@given(speed=NUMBERS, steer=NUMBERS, dt=NUMBERS, substeps=NUMBERS)
def test_any_plant_step_advances_or_raises_a_kfc_error(speed, steer, dt, substeps):
    car = kfc.Plant("dynamic")
    try:
        car.advance(speed, steer, dt, substeps=substeps)
    except kfc.KfcError:
        return
    assert all(math.isfinite(v) for v in car.state())
