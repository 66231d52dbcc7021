"""One default for "feasible" across the CLI, Python and kfc-car (kfc_sim::experiment::feasible_limit),
and the limit used shown in the reference's repr, its dict and the run records."""

import json

import pytest

import kfc


def test_python_defaults_plan_the_reference_a_run_follows():
    track = kfc.Track.resolve("figure8")
    a = kfc.Trajectory.feasible(track, settings={"v_max_mps": 6.0})
    b = kfc.reference(track, "feasible", 6.0)
    assert a.lap_time_s == b.lap_time_s
    assert a.limit == b.limit and a.limit["limit"] == "hyperbola" and a.limit["factor"] == 0.9
    assert "limit calibrated hyperbola" in repr(a) and a.to_dict()["limit"].endswith("x0.9")
    record = kfc.run("figure8", "feasible", 6.0, runs=1, controller="kfc-path")
    assert record["ref_lap_time_s"] == pytest.approx(a.lap_time_s)
    assert record["reference_limit"] == a.to_dict()["limit"]
    assert kfc.run("figure8", "infeasible", 3.0, runs=1)["reference_limit"] is None
    assert kfc.Trajectory.infeasible(track, 3.0).limit is None


def test_the_lateral_limit_is_an_acceleration_beside_mu():
    track = kfc.Track.resolve("figure8")
    by_mu = kfc.Trajectory.feasible(track, settings={"v_max_mps": 6.0}, limit={"mu": 0.8})
    by_accel = kfc.Trajectory.feasible(track, settings={"v_max_mps": 6.0}, limit={"a_lat_mps2": 0.8 * 9.81})
    assert by_mu.lap_time_s == pytest.approx(by_accel.lap_time_s, rel=1e-12)
    assert by_accel.limit == {"limit": "lateral", "a_lat_mps2": pytest.approx(7.848), "mu": pytest.approx(0.8), "factor": 1.0}
    with pytest.raises(kfc.TrajectoryError, match="a_lat_mps2"):
        kfc.Trajectory.feasible(track, limit={"a_lat_mps2": 0.0})


def test_the_cli_traj_default_is_the_python_default(kfc_cli):
    v = json.loads(kfc_cli("traj", "figure8", "--kind", "feasible", "--speed", "6", "--json"))
    ref = kfc.Trajectory.feasible(kfc.Track.resolve("figure8"), settings={"v_max_mps": 6.0})
    assert v["lap_time_s"] == pytest.approx(ref.lap_time_s, rel=1e-12) and v["limit"] == ref.to_dict()["limit"]
