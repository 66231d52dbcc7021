"""The `sensing` and `plant_mu_scale` keywords of `run`, `run_trace` and `run_grid`."""

import numpy as np
import pytest

import kfc

LOOP = dict(track="loop", kind="infeasible", speed=1.5)


def test_default_sensing_is_recorded_and_equals_leaving_the_keywords_out():
    plain = kfc.run(**LOOP, runs=2)
    explicit = kfc.run(**LOOP, runs=2, sensing="default", plant_mu_scale=1.0)
    assert plain["sensing"] == "default" and plain["plant_mu_scale"] == 1.0
    for k in ("rmse_t_m_mean", "rmse_p_m_mean", "eps_m_mean", "steps"):
        assert plain[k] == explicit[k], k


def test_realistic_sensing_and_a_plant_mu_scale_are_recorded_and_change_the_run():
    default = kfc.run(**LOOP)
    realistic = kfc.run(**LOOP, sensing="realistic", plant_mu_scale=0.95)
    assert realistic["sensing"] == "realistic" and realistic["plant_mu_scale"] == 0.95
    assert realistic["completed_runs"] == 1
    assert realistic["rmse_p_m_mean"] != default["rmse_p_m_mean"]


def test_the_config_dict_sets_sensing_and_the_keywords_win_over_it():
    config = {"sensing": "realistic", "plant_mu_scale": 0.9}
    from_config = kfc.run(**LOOP, config=config)
    assert (from_config["sensing"], from_config["plant_mu_scale"]) == ("realistic", 0.9)
    overridden = kfc.run(**LOOP, config=config, sensing="default", plant_mu_scale=1.0)
    assert (overridden["sensing"], overridden["plant_mu_scale"]) == ("default", 1.0)
    assert overridden["rmse_p_m_mean"] == kfc.run(**LOOP)["rmse_p_m_mean"]


def test_realistic_sensing_measures_a_noisier_car_in_the_trace():
    trace, metrics = kfc.run_trace(**LOOP, controller="kfc", sensing="realistic")
    default_trace, _ = kfc.run_trace(**LOOP, controller="kfc")
    assert metrics["completed"]
    assert not np.array_equal(trace["x_m"], default_trace["x_m"])


def test_run_grid_takes_the_keywords_for_every_cell():
    cells = kfc.paper_cells(controllers=["kfc"], runs=1, tables=["III"])
    rows = kfc.run_grid(cells, sensing="realistic", plant_mu_scale=0.95, jobs=1)
    assert len(rows) == len(cells)
    assert all(r["sensing"] == "realistic" and r["plant_mu_scale"] == 0.95 for r in rows)


@pytest.mark.parametrize("bad", [0.0, -0.5, 2.5, float("nan")])
def test_a_plant_mu_scale_outside_zero_to_two_raises_naming_the_field(bad):
    with pytest.raises(kfc.SettingsError, match=r"plant_mu_scale.*\(0, 2\]"):
        kfc.run(**LOOP, plant_mu_scale=bad)


def test_an_unknown_sensing_lists_the_valid_ones():
    with pytest.raises(kfc.SettingsError, match="default or realistic"):
        kfc.run(**LOOP, sensing="perfect")
