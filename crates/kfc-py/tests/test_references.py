"""References from outside: numpy samples and race lines go wherever a Trajectory goes."""

import json

import numpy as np
import pytest

import kfc


def lap_samples(ref, dt=0.01):
    """`ref` sampled every `dt` s over one lap, with the closing sample at the lap time."""
    t = np.append(np.arange(0.0, ref.lap_time_s - 1e-9, dt), ref.lap_time_s)
    s = ref.sample(t)
    return t, s["x_m"], s["y_m"]


def test_numpy_samples_of_a_lap_give_the_same_metrics_as_the_planned_reference(tracks_dir):
    if tracks_dir is None:
        pytest.skip("F1tenth tracks not found")
    planned = kfc.reference("Oschersleben", "feasible", 10.0, amax=5.0, tracks_dir=tracks_dir)
    t, x, y = lap_samples(planned)
    sampled = kfc.Trajectory.from_samples(t, x, y, name="Oschersleben")
    assert sampled.kind == "samples"
    assert sampled.lap_time_s == pytest.approx(planned.lap_time_s, abs=1e-9)
    a = kfc.run("Oschersleben", planned, controller="kfc-path", runs=4, tracks_dir=tracks_dir)
    b = kfc.run("Oschersleben", sampled, controller="kfc-path", runs=4, tracks_dir=tracks_dir)
    assert b["kind"] == "samples" and b["completed_runs"] == 4
    # As crates/sim/tests/references_from_samples.rs: since issue 20's yaw-rate fit the samples
    # give a 3 % lower ε (one point of the lap) and 0.7-0.9 % lower rmse over 4 runs.
    for k, rel in [("rmse_t_m_mean", 0.01), ("rmse_p_m_mean", 0.01), ("eps_m_mean", 0.05), ("lap_time_s_mean", 0.01)]:
        assert b[k] == pytest.approx(a[k], rel=rel), k


def test_the_sampled_reference_passes_every_sample_at_its_time():
    theta = np.linspace(0.0, 2.0 * np.pi, 81)
    t = 2.0 + np.cumsum(np.r_[0.0, 0.1 + 0.05 * np.abs(np.sin(theta[1:] * 3.0))])
    x, y = 6.0 * np.cos(theta), 4.0 * np.sin(theta)
    ref = kfc.Trajectory.from_samples(t, x, y)
    s = ref.sample(t[:-1] - t[0])
    assert np.allclose(s["x_m"], x[:-1], atol=1e-9) and np.allclose(s["y_m"], y[:-1], atol=1e-9)
    assert (ref.sample(np.linspace(0.0, ref.lap_time_s, 2000))["speed_mps"] > 0.0).all()
    # A Trajectory steps a controller like a planned one.
    ctrl = kfc.controller("kfc-path")
    s0 = ref.sample(0.0)
    ctrl.reset(0.0, s0["x_m"], s0["y_m"], s0["heading_rad"], s0["speed_mps"])
    speed, steer, status = ctrl.step(0.0, s0["x_m"], s0["y_m"], s0["heading_rad"], s0["speed_mps"], ref)
    assert speed > 0.0 and abs(steer) < 0.4189 + 1e-12 and status is not None


def test_bad_samples_raise_a_track_error_naming_the_sample():
    t = np.array([0.0, 1.0, 1.0, 3.0, 4.0])
    x = np.array([0.0, 1.0, 2.0, 3.0, 0.0])
    with pytest.raises(kfc.TrackError, match=r":3: time 1 s does not increase"):
        kfc.Trajectory.from_samples(t, x, np.zeros(5))
    with pytest.raises(kfc.TrackError, match="different lengths"):
        kfc.Trajectory.from_samples(t, x[:3], np.zeros(5))
    with pytest.raises(kfc.TrackError, match="not finite"):
        kfc.Trajectory.from_samples(t, np.array([0.0, np.nan, 2.0, 3.0, 0.0]), np.zeros(5))


def test_race_lines_follow_their_speed_profile(kfc_cli, tracks_dir):
    if tracks_dir is None:
        pytest.skip("F1tenth tracks not found")
    line = kfc.Trajectory.raceline("IMS", speed_scale=0.9, tracks_dir=tracks_dir)
    assert line.kind == "raceline"
    assert line.sample(np.linspace(0.0, line.lap_time_s, 500))["speed_mps"].max() == pytest.approx(7.2, abs=1e-6)
    by_name = kfc.run("IMS", "raceline", controller="kfc-path", speed_scale=0.9, tracks_dir=tracks_dir)
    given = kfc.run("IMS", line, controller="kfc-path", tracks_dir=tracks_dir)
    assert by_name["speed_scale"] == 0.9 and by_name["completed_runs"] == 1
    assert given["rmse_t_m_mean"] == pytest.approx(by_name["rmse_t_m_mean"], rel=1e-9)
    cli = json.loads(
        kfc_cli("--json", "--tracks-dir", tracks_dir, "run", "--track", "IMS", "--kind", "raceline",
                "--speed-scale", "0.9", "--controller", "kfc-path")
    )
    assert cli["rmse_p_m_mean"] == pytest.approx(by_name["rmse_p_m_mean"], rel=1e-9)
    trace, metrics = kfc.run_trace("IMS", line, controller="kfc-path", tracks_dir=tracks_dir)
    assert metrics["completed"] and len(trace["t_s"]) > 1000


def test_a_planned_reference_without_a_speed_is_an_error():
    with pytest.raises(kfc.SettingsError, match="needs `speed`"):
        kfc.run("loop", "feasible")


def test_out_of_range_inputs_raise_kfc_errors_not_panics():
    with pytest.raises(kfc.KfcError, match="out of range"):
        kfc.run("loop", "infeasible", 1e-300)
    with pytest.raises(kfc.KfcError, match="timeout_laps"):
        kfc.run("loop", "infeasible", 2.0, config={"run": {"timeout_laps": 1e300}})
    with pytest.raises(kfc.KfcError, match="delay_steps"):
        kfc.run("loop", "infeasible", 2.0, delay_steps=4_000_000_000)


def test_plants_reject_non_finite_states_and_non_physical_steps():
    car = kfc.Plant("dynamic")
    with pytest.raises(kfc.SettingsError, match="finite"):
        car.reset(float("nan"), 0.0, 0.0, 1.0)
    car.reset(0.0, 0.0, 0.0, 1.0)
    for dt in (1e300, -0.01, 0.0, float("nan")):
        with pytest.raises(kfc.SettingsError, match="dt_s"):
            car.advance(1.0, 0.0, dt)
    with pytest.raises(kfc.SettingsError, match="substeps"):
        car.advance(1.0, 0.0, 0.001, substeps=0)
    car.advance(1.0, 0.0, 0.001, substeps=10)
    assert all(np.isfinite(car.state()))


def test_sampling_a_non_finite_time_raises():
    ref = kfc.Trajectory.infeasible(kfc.Track.resolve("loop"), 2.0)
    for t in (float("nan"), float("inf")):
        with pytest.raises(kfc.TrajectoryError, match="t_s"):
            ref.sample(t)
    with pytest.raises(kfc.TrajectoryError, match="t_s"):
        ref.sample(np.array([0.0, np.nan]))


def test_settings_that_are_not_a_dict_are_refused():
    with pytest.raises(kfc.SettingsError, match="must be a dict"):
        kfc.Kfc(settings=[1, 2])


def test_table_x_cells_come_from_a_folder_and_their_records_carry_the_new_metrics(tmp_path, monkeypatch):
    loop = kfc.Track.resolve("loop")
    t, x, y = lap_samples(kfc.Trajectory.infeasible(loop, 2.0), dt=0.05)
    rows = "\n".join(f"{a:.4f},{b:.6f},{c:.6f}" for a, b, c in zip(t, x, y))
    for name in ("loop_b.csv", "loop_a.csv"):
        (tmp_path / name).write_text("t_s,x_m,y_m\n" + rows + "\n")
    cells = kfc.paper_cells(controllers=["kfc-path"], runs=1, tables=["X"], references=tmp_path)
    assert [c["reference"].rsplit("/", 1)[-1] for c in cells] == ["loop_a.csv", "loop_b.csv"]
    assert {(c["table"], c["track"], c["kind"]) for c in cells} == {("X", "loop", "samples")}
    monkeypatch.setenv("KFC_REFERENCES_DIR", str(tmp_path))
    assert kfc.paper_cells(controllers=["kfc-path"], runs=1, tables=["X"]) == cells
    records = kfc.run_grid(cells, jobs=1)
    assert [r["reference_name"] for r in records] == ["loop_a", "loop_b"]
    for r in records:
        assert r["completed_runs"] == 1
        assert np.hypot(r["rmse_along_m_mean"], r["rmse_cross_m_mean"]) == pytest.approx(r["rmse_t_m_mean"], abs=1e-9)
        for k in ["steer_rate_median_radps_mean", "steer_rate_limited_share_mean", "steer_reversal_share_mean"]:
            assert r[k] >= 0.0, k
    run = kfc.run("loop", "infeasible", 2.0, controller="kfc")
    for k in ["rmse_along_m_mean", "rmse_cross_m_mean", "steer_rate_median_radps_mean"]:
        assert k in run, k
    trace, metrics = kfc.run_trace("loop", "infeasible", 2.0, controller="kfc")
    assert {"err_along_m", "err_cross_m", "cmd_steer_rate_radps"} <= set(trace)
    assert {"rmse_along_m", "rmse_cross_m", "steer_reversal_share"} <= set(metrics)
    monkeypatch.delenv("KFC_REFERENCES_DIR")
    with pytest.raises(kfc.SettingsError, match="references"):
        kfc.paper_cells(tables=["X"])
    (tmp_path / "Atlantis_1.csv").write_text("t_s,x_m,y_m\n" + rows + "\n")
    with pytest.raises(kfc.TrackError, match="Atlantis_1.csv"):
        kfc.paper_cells(tables=["X"], references=tmp_path)
