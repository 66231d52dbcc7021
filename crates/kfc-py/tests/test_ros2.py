"""kfc-car on a ROS 2 car: kfc-ros2-bridge (RustDDS) against the Cyclone DDS car of
examples/ros2_car.py, in a network namespace each scenario creates itself (ros2_world.py: no
packet leaves it). A lap within 5 % of the same lap on kfc-bridge-sim, the faults of issue 21,
and the bridge's messages decoded with the Cyclone side's types. Skipped, with the reason, where
network namespaces are not permitted or the cyclonedds package is missing."""

import math
import os
import subprocess
import sys

import pytest

pytest.importorskip("cyclonedds", reason="the Cyclone DDS car needs the cyclonedds package (pip install cyclonedds)")
pytest.importorskip("iceoryx2", reason="kfc-car's wire needs the iceoryx2 package")

sys.path.insert(0, os.path.dirname(__file__))
import ros2_world  # noqa: E402
from binaries import binary  # noqa: E402
from ros2_world import ROOT, ros2_car  # noqa: E402
from test_bridge import lap  # noqa: E402  (one kfc-car lap against a bridge)

CAR_TOML = ROOT / "examples" / "car.toml"


def world(scenario, tmp_path, *extra):
    try:
        return ros2_world.run_isolated(scenario, tmp_path, *extra)
    except ros2_car.NamespaceUnavailable as e:
        pytest.skip(f"no network namespace for the DDS tests here: {e}")


def test_a_lap_through_ros2_matches_the_lap_on_kfc_bridge_sim(tmp_path):
    out = world("lap", tmp_path)
    loop, bridge, car = out["loop"], out["bridge"], out["car"]
    assert out["loop_rc"] == 0 and loop["lap_completed"], out["loop_err"]
    # The same lap of examples/car.toml on kfc-bridge-sim (iceoryx2 only): kfc-car's report.
    ref, _, _ = lap([binary("kfc-bridge-sim")], f"kfc-ros2-ref-{os.getpid()}", tmp_path, "ref")
    for k in ("rmse_t_m", "rmse_p_m", "eps_m", "lap_time_s"):
        print(f"{k}: through ROS 2 {loop[k]:.4f}, kfc-bridge-sim {ref[k]:.4f}")
        assert loop[k] == pytest.approx(ref[k], rel=0.05), k
    print(f"bridge CPU {out['bridge_cpu_percent']:.1f} % of a core, peak RSS {out['bridge_peak_rss_kib']} KiB; "
          f"stamp age median {bridge['stamp_age_us_median']:.0f} us; loop deadline misses {loop['deadline_misses']}")
    # Every odometry message reached the loop as a state, every command the car as a drive. Two
    # messages taken in one turn (a loaded machine) pass on only the newer: the older is counted
    # as superseded, never lost silently.
    assert bridge["odom_received"] > 900
    assert bridge["states_published"] + bridge["odom_superseded"] == bridge["odom_received"]
    assert bridge["odom_superseded"] < 0.02 * bridge["odom_received"]
    refused = sum(bridge[k] for k in bridge if k.startswith("refused_"))
    assert refused == 0 and bridge["odom_malformed"] == 0 and bridge["future_stamps"] == 0
    assert bridge["drives_published"] == bridge["commands_received"] > 900
    assert car["drives_received"] >= bridge["drives_published"] - 5
    # The drive messages as the Cyclone side decodes them: the bridge's frame, fresh wall-clock stamps.
    assert car["drive_frame_ids"] == ["base_link"]
    t_wall, sec, nsec = car["drive_log"][len(car["drive_log"]) // 2][1:4]
    assert abs(sec * 1e9 + nsec - t_wall) < 0.5e9
    speeds = [row[5] for row in car["drive_log"]]
    moving = sorted(v for v in speeds if v > 0)
    assert moving[len(moving) // 2] == pytest.approx(2.0, abs=0.3), "the loop's speed set points arrive (a 2 m/s lap)"
    # After the lap the loop stops commanding: the bridge's watchdog sends speed 0.
    assert bridge["watchdog_episodes"] == 1 and bridge["watchdog_drives_published"] >= 1
    assert speeds[-1] == 0.0
    last = car["last_drive"]
    assert (last["steering_angle_velocity"], last["acceleration"], last["jerk"]) == (0.0, 0.0, 0.0)


def test_the_pose_of_the_centre_of_gravity_is_moved_to_the_rear_axle(tmp_path):
    config = tmp_path / "cg.toml"
    text = CAR_TOML.read_text()
    assert 'pose_point = "rear_axle"' in text
    config.write_text(text.replace('pose_point = "rear_axle"', 'pose_point = "cg"'))
    out = world("lap", tmp_path, "--config", str(config), "--car-arg=--pose-point", "--car-arg=cg", "--rate-hz", "40")
    loop = out["loop"]
    assert loop["lap_completed"], out["loop_err"]
    print(f"odometry at the cg, 40 Hz: rmse_t {loop['rmse_t_m']:.4f}, rmse_p {loop['rmse_p_m']:.4f}, eps {loop['eps_m']:.4f}")
    assert loop["rmse_p_m"] < 0.08 and loop["rmse_t_m"] < 0.3
    assert "pose at the cg" in out["bridge_err"]
    # The state the loop drove on is the car's true rear axle (left at the cg it would lie
    # lr = 0.171 m ahead of it): the last one published against the plant's own, the car at rest.
    x, y, theta = out["bridge"]["last_state"]
    tx, ty, ttheta = out["car"]["last_rear_axle"]
    print(f"last state ({x:.4f}, {y:.4f}), the plant's rear axle ({tx:.4f}, {ty:.4f})")
    assert math.hypot(x - tx, y - ty) < 0.01
    assert abs(math.remainder(theta - ttheta, math.tau)) < 1e-6, "the yaw of the quaternion, in (-pi, pi]"


def test_speed_and_yaw_rate_come_from_the_twist_topic_beside_a_pose_without_twist(tmp_path):
    # A real F1tenth car: the particle filter's pose (no twist) and the VESC's wheel odometry.
    config = tmp_path / "twist.toml"
    text = CAR_TOML.read_text()
    assert '# twist_topic = "/odom"' in text
    config.write_text(text.replace('# twist_topic = "/odom"', 'twist_topic = "/odom"'))
    out = world("lap", tmp_path, "--config", str(config), "--car-arg=--twist-topic", "--car-arg=/odom")
    loop, bridge = out["loop"], out["bridge"]
    assert loop["lap_completed"], out["loop_err"]
    assert bridge["twist_received"] > 900 and bridge["refused_no_twist"] == 0, bridge
    assert "twist from /odom" in out["bridge_err"]
    print(f"pose and twist apart: rmse_t {loop['rmse_t_m']:.4f}, rmse_p {loop['rmse_p_m']:.4f}")
    # The pose's own twist is zero here: read as the speed, the loop would not follow the lap.
    assert loop["rmse_t_m"] < 0.2 and loop["rmse_p_m"] < 0.06


def test_the_bridge_sends_speed_zero_when_the_loop_is_killed(tmp_path):
    out = world("loop-killed", tmp_path)
    timeout_ns = 100e6  # examples/car.toml [transport] command_timeout_s
    after = [row for row in out["car"]["drive_log"] if row[0] > out["kill_mono_ns"]]
    assert after, out["bridge_err"]
    first_zero = next(row for row in after if row[5] == 0.0)
    delay_ms = (first_zero[0] - out["kill_mono_ns"]) * 1e-6
    print(f"speed 0 on /drive {delay_ms:.1f} ms after the loop was killed (timeout 100 ms)")
    assert delay_ms <= (timeout_ns + 10e6) * 1e-6 + 20, "timeout + one period (+ 20 ms for a loaded machine)"
    assert all(row[5] == 0.0 for row in after if row[0] >= first_zero[0]), "speed 0 until commands return"
    assert "WATCHDOG" in out["bridge_err"]
    assert out["bridge"]["watchdog_episodes"] == 1


def test_the_loop_brakes_when_the_bridge_is_killed_and_the_car_stops_itself(tmp_path):
    out = world("bridge-killed", tmp_path)
    assert "BRAKE:" in out["loop_err"], out["loop_err"]
    # The car's own timeout (ackermann_mux's on a real car): no drives, it brakes.
    assert out["car"]["watchdog_episodes"] >= 1 and "WATCHDOG" in out["car_err"]


def test_the_loop_brakes_when_the_car_stops_publishing_odometry(tmp_path):
    out = world("car-silent", tmp_path)
    assert "BRAKE:" in out["loop_err"], out["loop_err"]
    assert out["bridge"]["odom_received"] > 300


def test_non_finite_odometry_is_refused_counted_and_the_loop_brakes(tmp_path):
    out = world("nan-odom", tmp_path)
    bridge = out["bridge"]
    assert bridge["refused_non_finite"] > 50, bridge
    assert "refused odometry with a non-finite" in out["bridge_err"]
    assert "BRAKE:" in out["loop_err"], out["loop_err"]
    assert bridge["states_published"] == bridge["odom_received"] - bridge["refused_non_finite"] - bridge["odom_superseded"]


def test_odometry_that_does_not_decode_is_refused_counted_and_the_loop_brakes(tmp_path):
    out = world("malformed-odom", tmp_path)
    bridge = out["bridge"]
    assert bridge["odom_malformed"] > 20, bridge
    assert "refused odometry that does not decode" in out["bridge_err"]
    assert "BRAKE:" in out["loop_err"], out["loop_err"]


def test_a_bad_ros2_section_names_file_line_and_field(tmp_path):
    config = tmp_path / "bad.toml"
    config.write_text('[ros2]\nodom_topic = "/pf pose"\n')
    p = subprocess.run([binary("kfc-ros2-bridge"), "--config", str(config)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 1
    assert "bad.toml:2" in p.stderr and "odom_topic" in p.stderr and "not a ROS 2 topic name" in p.stderr, p.stderr
    config.write_text("[ros2]\npose_point = \"front\"\n")
    p = subprocess.run([binary("kfc-ros2-bridge"), "--config", str(config)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "bad.toml:2" in p.stderr and "rear_axle" in p.stderr, p.stderr
