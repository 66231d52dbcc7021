"""The module's surface: sampling, profiles, params, controllers by name, grid records, calibration."""

import numpy as np
import pytest

import kfc


@pytest.fixture(scope="module")
def loop():
    return kfc.Track.resolve("loop")


def test_tracks_resolve_builtins_and_expose_numpy_arrays(loop):
    assert kfc.Track.builtin_names() == ["loop", "figure8", "uloop"]
    assert loop.points.shape == (len(loop), 2) and loop.w_left_m.shape == (len(loop),)
    assert abs(loop.length_m - 20.0) < 0.1
    again = kfc.Track.parse(loop.to_centerline_csv(), name="loop")
    np.testing.assert_allclose(again.points, loop.points, atol=1e-4)


def test_sampling_an_array_matches_sampling_each_time(loop):
    ref = kfc.Trajectory.feasible(loop, settings={"v_max_mps": 4.0, "a_max_mps2": 1.0})
    assert ref.kind == "feasible" and ref.lap_time_s > 5.0
    ts = np.linspace(0.0, 2 * ref.lap_time_s, 301)
    arrays = ref.sample(ts)
    for i in (0, 150, 300):
        one = ref.sample(float(ts[i]))
        for k, v in one.items():
            assert arrays[k][i] == pytest.approx(v, abs=1e-12), k
    assert arrays["speed_mps"].max() <= 4.0 + 1e-9
    assert ref.sample([0.0, 1.0])["x_m"].shape == (2,)
    assert ref.sample(np.arange(3, dtype=np.float32))["t_s"].dtype == np.float64


def test_profile_has_waypoint_and_segment_columns(loop):
    p = kfc.Trajectory.infeasible(loop, 2.0).profile()
    n = len(p["segment_lengths_m"])
    assert len(p["speeds_mps"]) == len(p["times_s"]) == n + 1
    assert np.allclose(p["speeds_mps"], 2.0)


def test_params_and_settings_round_trip_as_dicts():
    p = kfc.Params({"lf_m": 0.2})
    assert p.to_dict()["lf_m"] == 0.2 and p.wheelbase_m == pytest.approx(0.2 + kfc.Params().to_dict()["lr_m"])
    c = kfc.Kfc(params=p, settings={"k1": 4.0})
    assert c.params == p and c.settings["k1"] == 4.0 and c.settings["k2"] == kfc.Kfc().settings["k2"]
    c.settings = {"k2": 3.0}
    assert c.settings == {**kfc.Kfc().settings, "k2": 3.0}
    with pytest.raises(kfc.SettingsError):
        c.settings = {"dt_s": 0.0}
    assert c.settings["k2"] == 3.0


def test_every_controller_kind_is_made_by_name_and_steps(loop):
    ref = kfc.Trajectory.infeasible(loop, 2.0)
    s = ref.sample(0.0)
    assert "kfc" in kfc.controller_names()
    for name in kfc.controller_names():
        c = kfc.controller(name)
        assert c.name == name
        # 5 cm to the left of the reference, on it, and 5 cm to the right, 0.1 s after the reset
        # (so that no steering-rate limit binds): every controller steers back towards it (the
        # loop starts in a bend, so on the reference it already steers left: from the left it
        # steers less, from the right more).
        s1 = ref.sample(0.1)
        h = s1["heading_rad"]
        steers = []
        for side in (1.0, 0.0, -1.0):
            c.reset(0.0, s["x_m"], s["y_m"], s["heading_rad"], s["speed_mps"])
            x, y = s1["x_m"] - side * 0.05 * np.sin(h), s1["y_m"] + side * 0.05 * np.cos(h)
            speed, steer, status = c.step(0.1, x, y, h, s1["speed_mps"], ref)
            assert abs(speed - 2.0) < 0.5, (name, speed)
            assert not status.steer_saturated, name
            steers.append(steer)
        assert steers[0] < steers[1] < steers[2], (name, steers)
        assert set(status.to_dict()) >= {"speed_saturated", "steer_saturated", "solver_failed"}


def test_plant_moves_as_commanded():
    p = kfc.Plant("kinematic")
    p.reset(0.0, 0.0, 0.0, 1.0)
    p.advance(1.0, 0.0, 0.001, substeps=1000)
    x, y, theta, v = p.state()
    assert x == pytest.approx(1.0) and y == 0.0 and v == 1.0
    p.advance(0.0, 0.0, 0.01, mode="brake")
    assert p.state()[3] == 0.0


def test_grid_records_load_into_a_dataframe():
    pd = pytest.importorskip("pandas")
    cells = kfc.paper_cells(controllers=["kfc"], plant="kinematic", runs=1, tables=["IV"])
    assert len(cells) == 12 and {c["table"] for c in cells} == {"IV"}
    records = kfc.run_grid(cells[:3], jobs=2)
    df = pd.DataFrame.from_records(records)
    assert list(df["track"]) == ["Loop", "Loop", "Loop"] and (df["completed_runs"] == 1).all()
    assert df["rmse_t_m_mean"].notna().all()


def test_calibration_fit_feeds_a_feasible_trajectory(loop):
    result = kfc.calibrate(settings={"speeds_mps": [2.0, 4.0, 6.0, 8.0]})
    assert len(result["points"]) == 4 and result["fit"]["c"] > 0
    ref = kfc.Trajectory.feasible(loop, settings={"v_max_mps": 5.0}, limit=result["fit"])
    assert ref.lap_time_s > 0


def test_default_config_is_accepted_back():
    config = kfc.default_config()
    assert {"vehicle", "kfc", "run"} <= set(config)
    assert kfc.run("loop", "infeasible", 2.0, plant="kinematic", config=config)["completed_runs"] == 1


def test_plots_draw_without_a_display(loop):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import kfc.plot

    trace, _ = kfc.run_trace(loop, "infeasible", 2.0, plant="kinematic")
    ref = kfc.reference(loop, "infeasible", 2.0, plant="kinematic")
    fig = kfc.plot.overview(loop, ref, trace, title="loop")
    assert len(fig.axes) == 4  # three panels and the colour bar
