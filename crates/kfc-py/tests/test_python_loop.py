"""A controller stepped from Python, in a Python loop, drives the same path as the Rust runner
(same plant, no noise, no delay)."""

import numpy as np
import pytest

import kfc


def python_loop(ctrl, plant_kind, ref, steps, rate_hz=100.0, substeps=10):
    """Someone else's simulator: read the state, call the controller, apply the command."""
    plant = kfc.Plant(plant_kind)
    s = ref.sample(0.0)
    start = (s["x_m"], s["y_m"], s["heading_rad"], s["speed_mps"])
    plant.reset(*start)
    ctrl.reset(0.0, *start)
    dt = 1.0 / rate_hz
    out = {"x_m": [], "y_m": [], "cmd_speed_mps": [], "cmd_steer_rad": []}
    for k in range(steps):
        x, y, theta, v = plant.state()
        speed, steer, _status = ctrl.step(k * dt, x, y, theta, v, ref)
        for key, value in zip(out, (x, y, speed, steer)):
            out[key].append(value)
        plant.advance(speed, steer, dt / substeps, substeps=substeps)
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("plant,kind,speed", [("kinematic", "infeasible", 2.0), ("dynamic", "feasible", 4.0)])
def test_python_loop_drives_the_runners_path(plant, kind, speed):
    trace, metrics = kfc.run_trace("figure8", kind, speed, plant=plant, no_noise=True, delay_steps=0)
    assert metrics["completed"]
    ref = kfc.reference("figure8", kind, speed, plant=plant)
    mine = python_loop(kfc.Kfc(), plant, ref, len(trace["t_s"]))
    for key in mine:
        np.testing.assert_allclose(mine[key], trace[key], rtol=0, atol=1e-9, err_msg=key)


def test_run_trace_with_a_controller_object_uses_its_settings():
    soft = kfc.Kfc(settings={"k1": 1.0, "k2": 0.25, "k3": 1.0, "k4": 0.25})
    _, by_object = kfc.run_trace("loop", "infeasible", 2.0, controller=soft, plant="kinematic")
    _, by_config = kfc.run_trace("loop", "infeasible", 2.0, plant="kinematic",
                                 config={"kfc": {"k1": 1.0, "k2": 0.25, "k3": 1.0, "k4": 0.25}})
    _, default = kfc.run_trace("loop", "infeasible", 2.0, plant="kinematic")
    assert by_object["rmse_t_m"] == by_config["rmse_t_m"] != default["rmse_t_m"]
