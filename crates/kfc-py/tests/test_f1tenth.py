"""F1tenth conventions: the gym's parameter dict, the centre-of-gravity state, the gym's
observation dict and action, and examples/f1tenth_gym.py's glue driven on observation dicts of
the gym's documented format (a kfc.Plant standing in for the gym)."""

import importlib.util
import math
import pathlib

import numpy as np
import pytest

import kfc

ROOT = pathlib.Path(__file__).resolve().parents[3]

# f1tenth_gym's default `params` (F110Env).
GYM = {
    "mu": 1.0489, "C_Sf": 4.718, "C_Sr": 5.4562, "lf": 0.15875, "lr": 0.17145, "h": 0.074, "m": 3.74,
    "I": 0.04712, "s_min": -0.4189, "s_max": 0.4189, "sv_min": -3.2, "sv_max": 3.2, "v_switch": 7.319,
    "a_max": 9.51, "v_min": -5.0, "v_max": 20.0, "width": 0.31, "length": 0.58,
}


def gym_obs(poses, speeds, yaw_rates=None):
    """An observation dict as f1tenth_gym's `F110Env.step` returns it: one entry per agent, the
    CG pose, `linear_vels_x` the CG speed and `linear_vels_y` 0 (what the gym fills in)."""
    n = len(poses)
    return {
        "ego_idx": 0,
        "scans": [np.zeros(1080) for _ in range(n)],
        "poses_x": [p[0] for p in poses],
        "poses_y": [p[1] for p in poses],
        "poses_theta": [p[2] for p in poses],
        "linear_vels_x": list(speeds),
        "linear_vels_y": [0.0] * n,
        "ang_vels_z": list(yaw_rates or [0.0] * n),
        "collisions": np.zeros(n),
        "lap_times": np.zeros(n),
        "lap_counts": np.zeros(n),
    }


def test_the_gym_defaults_are_the_project_default_car_commanded_up_to_its_top_speed():
    v = kfc.vehicle_from_f1tenth(GYM)
    default = kfc.default_config()["vehicle"]
    assert dict(v, command_speed_max_mps=default["command_speed_max_mps"]) == default
    assert v["command_speed_max_mps"] == 20.0 and default["command_speed_max_mps"] == 15.0
    assert kfc.Params.from_vehicle(v).to_dict()["speed_max_mps"] == 20.0
    assert kfc.Params.from_vehicle(default).to_dict()["speed_max_mps"] == 15.0


def test_the_speed_cap_is_the_vehicle_s_top_speed():
    v = kfc.vehicle_from_f1tenth(dict(GYM, v_max=25.0))
    assert v["speed_max_mps"] == 25.0 and v["command_speed_max_mps"] == 25.0
    # Any vehicle: the cap is its command_speed_max_mps, never above its v_max.
    assert kfc.Params.from_vehicle(dict(v, command_speed_max_mps=30.0)).to_dict()["speed_max_mps"] == 25.0
    assert kfc.Params.from_vehicle(v).to_dict()["speed_max_mps"] == 25.0
    ctrl = kfc.Kfc(params=kfc.Params.from_vehicle(v))
    assert ctrl.params.to_dict()["speed_max_mps"] == 25.0


def test_the_gym_names_map_onto_the_vehicle_fields():
    v = kfc.vehicle_from_f1tenth(dict(GYM, mu=0.8, lr=0.2, I=0.05, s_min=-0.35, s_max=0.35, sv_min=-2.0, sv_max=2.0))
    assert (v["mu"], v["lr_m"], v["inertia_kgm2"], v["steer_max_rad"], v["steer_rate_max_radps"]) == (0.8, 0.2, 0.05, 0.35, 2.0)
    assert v["speed_gain_up_per_s"] == pytest.approx(10 * 9.51 / 20.0)


@pytest.mark.parametrize(
    "params, field",
    [
        ({k: v for k, v in GYM.items() if k != "mu"}, "mu"),
        (dict(GYM, wheelbase=0.33), "wheelbase"),
        (dict(GYM, s_min=-0.3), "s_min"),
        (dict(GYM, m=0.0), "mass_kg"),
    ],
)
def test_a_bad_gym_dict_raises_a_settings_error_naming_the_key(params, field):
    with pytest.raises(kfc.SettingsError, match=field):
        kfc.vehicle_from_f1tenth(params)


def test_the_rear_axle_is_lr_behind_the_cg_and_moves_at_v_cos_beta():
    x, y, th, v = kfc.rear_axle_state(1.0, 2.0, math.pi / 2, 4.0, beta_rad=0.1, lr_m=0.2)
    assert (x, y, th) == pytest.approx((1.0, 1.8, math.pi / 2))
    assert v == pytest.approx(4.0 * math.cos(0.1))
    assert kfc.rear_axle_state(0.0, 0.0, 0.0, 3.0)[:2] == pytest.approx((-0.17145, 0.0))


def test_action_is_the_gym_shape_and_the_step_on_the_rear_axle_state():
    ref = kfc.Trajectory.infeasible(kfc.Track.resolve("loop"), 2.0)
    a = kfc.controller("kfc", {"vehicle": kfc.vehicle_from_f1tenth(GYM)})
    b = kfc.controller("kfc", {"vehicle": kfc.vehicle_from_f1tenth(GYM)})
    s = ref.sample(0.0)
    cg = (s["x_m"] + 0.17145 * math.cos(s["heading_rad"]) + 0.05, s["y_m"] + 0.17145 * math.sin(s["heading_rad"]), s["heading_rad"])
    obs = gym_obs([(9.0, 9.0, 0.0), cg], [0.0, 1.5])
    act = a.action(0.0, obs, agent=1, reference=ref)
    assert isinstance(act, np.ndarray) and act.shape == (1, 2) and act.dtype == np.float64
    rear = kfc.rear_axle_state(cg[0], cg[1], cg[2], 1.5, 0.0, 0.17145)
    b.reset(0.0, *rear)
    speed, steer, _ = b.step(0.0, *rear, ref)
    assert act[0].tolist() == [steer, speed]
    assert a.last_status is not None and a.reference is ref
    # The gym's arrays may be numpy arrays; np.vstack of two agents' rows is the gym's action.
    obs_np = {k: np.asarray(v) if isinstance(v, list) else v for k, v in obs.items()}
    assert np.vstack([a.action(0.01, obs_np, agent=1), a.action(0.01, obs_np, agent=1)]).shape == (2, 2)


def test_action_errors_are_settings_errors_naming_the_problem():
    ctrl = kfc.controller("kfc-path")
    obs = gym_obs([(0.0, 0.0, 0.0)], [0.0])
    with pytest.raises(kfc.SettingsError, match="reference"):
        ctrl.action(0.0, obs)
    ref = kfc.Trajectory.infeasible(kfc.Track.resolve("loop"), 2.0)
    with pytest.raises(kfc.SettingsError, match="agent 3"):
        ctrl.action(0.0, obs, agent=3, reference=ref)
    with pytest.raises(kfc.SettingsError, match="poses_theta"):
        ctrl.action(0.0, {k: v for k, v in obs.items() if k != "poses_theta"}, reference=ref)


def load_example():
    spec = importlib.util.spec_from_file_location("f1tenth_gym_example", ROOT / "examples" / "f1tenth_gym.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # the gym itself is imported under __main__ only
    return module


def test_the_gym_example_glue_is_at_most_15_lines():
    # Every line of code between `import kfc` and the lap loop counts (the `def`, the
    # `if __name__` and the gym's import too); blank lines, comments and docstrings do not.
    lines = (ROOT / "examples" / "f1tenth_gym.py").read_text().splitlines()
    start = lines.index("import kfc") + 1
    end = next(i for i, l in enumerate(lines) if "# the lap loop" in l)
    code, in_doc = [], False
    for line in lines[start:end]:
        s = line.strip()
        if '"""' in s:  # a docstring line: one that opens or closes it, or both
            in_doc = in_doc != (s.count('"""') % 2 == 1)
            continue
        if in_doc or not s or s.startswith("#"):
            continue
        code.append(s)
    assert 10 <= len(code) <= 15, code


def test_the_gym_example_laps_a_track_on_gym_observations():
    # The gym's loop with a kfc.Plant standing in for the gym's car: the observation dicts carry
    # the CG pose and speed, the action is the gym's [[steer, speed]].
    example = load_example()
    ctrl, start = example.setup(GYM, "loop", v_max_mps=4.0)
    assert start.shape == (1, 3)
    lr = GYM["lr"]
    plant = kfc.Plant("dynamic", {"vehicle": kfc.vehicle_from_f1tenth(GYM)})
    x, y, th = start[0]
    plant.reset(x - lr * math.cos(th), y - lr * math.sin(th), th, 0.0)
    lap = ctrl.reference.lap_time_s
    worst = 0.0  # after the start from rest (the gym resets the car at rest): the second half lap
    t = 0.0
    steps = int(lap / 0.01)
    for k in range(steps):
        rx, ry, rth, v = plant.state()
        obs = gym_obs([(rx + lr * math.cos(rth), ry + lr * math.sin(rth), rth)], [v], [plant.yaw_rate_radps])
        steer, speed = ctrl.action(t, obs)[0]
        plant.advance(speed, steer, 0.001, substeps=10)
        t += 0.01
        r = ctrl.reference.sample(t)
        rx, ry, _, _ = plant.state()
        if k > steps // 2:
            worst = max(worst, math.hypot(rx - r["x_m"], ry - r["y_m"]))
    assert worst < 0.15, worst
    assert ctrl.last_status.speed_saturated is False
