"""kfc.bridge: the wire format byte for byte, and one kfc-car lap against `python -m kfc.bridge`
compared with the same lap against kfc-bridge-sim (examples/car.toml)."""

import ctypes
import json
import os
import pathlib
import subprocess
import sys
import time

import pytest

import kfc
from kfc import bridge

ROOT = pathlib.Path(__file__).resolve().parents[3]
CAR_TOML = ROOT / "examples" / "car.toml"


def binary(name):
    """target/release or target/debug (whichever exists, the newer first), built when missing."""
    found = [ROOT / "target" / p / name for p in ("release", "debug") if (ROOT / "target" / p / name).exists()]
    if not found:
        subprocess.run(["cargo", "build", "-p", "kfc-car", "--bins"], cwd=ROOT, check=True)
        found = [ROOT / "target" / "debug" / name]
    return str(max(found, key=lambda p: p.stat().st_mtime))


def test_the_messages_have_the_readme_layout():
    assert (ctypes.sizeof(bridge.StateMsg), ctypes.alignment(bridge.StateMsg)) == (72, 8)
    assert (ctypes.sizeof(bridge.CommandMsg), ctypes.alignment(bridge.CommandMsg)) == (48, 8)
    offsets = {name: getattr(bridge.StateMsg, name).offset for name, _ in bridge.StateMsg._fields_}
    assert offsets == {
        "version": 0, "flags": 4, "seq": 8, "stamp_ns": 16, "x_m": 24, "y_m": 32,
        "theta_rad": 40, "v_mps": 48, "yaw_rate_radps": 56, "steer_rad": 64,
    }
    offsets = {name: getattr(bridge.CommandMsg, name).offset for name, _ in bridge.CommandMsg._fields_}
    assert offsets == {"version": 0, "mode": 4, "seq": 8, "stamp_ns": 16, "speed_mps": 24, "steer_rad": 32, "accel_mps2": 40}
    assert (bridge.StateMsg.type_name(), bridge.CommandMsg.type_name()) == ("kfc::StateMsg", "kfc::CommandMsg")
    # Little-endian bytes, as the Rust side lays them out.
    raw = bytes(bridge.StateMsg(version=1, flags=3, seq=2, x_m=1.5))
    assert raw[:4] == (1).to_bytes(4, "little") and raw[8:16] == (2).to_bytes(8, "little")
    assert raw[24:32] == bytes(ctypes.c_double(1.5))


def test_bad_commands_read_as_brake():
    nan = float("nan")
    c = bridge.Command.from_msg(bridge.CommandMsg(version=1, mode=0, speed_mps=nan, steer_rad=0.1))
    assert (c.mode, c.speed_mps, c.steer_rad) == ("brake", 0.0, 0.1)
    assert bridge.Command.from_msg(bridge.CommandMsg(version=1, mode=7, speed_mps=2.0)).mode == "brake"
    assert bridge.Command.from_msg(bridge.CommandMsg(version=1, mode=2, speed_mps=2.0)).mode == "idle"
    assert issubclass(bridge.BridgeError, kfc.KfcError)


def test_a_state_published_in_python_comes_back_as_a_command_from_python():
    pytest.importorskip("iceoryx2")
    prefix = f"kfc-pytest-{os.getpid()}"
    b = bridge.Bridge(prefix, "pytest-bridge")
    # The loop's end, written with the same module: a publisher of commands.
    import iceoryx2 as iox2

    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    pub = bridge.open_service(node, prefix, "command").publisher_builder().create()
    sub = bridge.open_service(node, prefix, "state").subscriber_builder().create()
    assert b.latest_command() is None
    for seq in (1, 2):
        pub.loan_uninit().write_payload(bridge.CommandMsg(version=1, mode=0, seq=seq, speed_mps=2.0, steer_rad=0.1)).send()
    c = b.latest_command()
    assert (c.mode, c.seq, c.speed_mps, c.steer_rad) == ("drive", 2, 2.0, 0.1)
    assert b.publish_state(1.0, 2.0, 0.3, 1.5, yaw_rate_radps=0.2) == 1
    m = sub.receive().payload().contents
    assert (m.version, m.flags, m.seq, m.x_m, m.y_m, m.theta_rad, m.v_mps, m.yaw_rate_radps) == (1, 1, 1, 1.0, 2.0, 0.3, 1.5, 0.2)
    assert m.stamp_ns > 0


def test_a_second_bridge_on_a_prefix_refuses_to_start_and_names_it():
    pytest.importorskip("iceoryx2")
    prefix = f"kfc-pytest-two-{os.getpid()}"
    first = bridge.Bridge(prefix, "pytest-bridge-1")
    with pytest.raises(bridge.BridgeError, match=f"prefix `{prefix}`: another bridge already publishes"):
        bridge.Bridge(prefix, "pytest-bridge-2")
    assert first.publish_state(0.0, 0.0, 0.0, 0.0) == 1


def lap(bridge_cmd, prefix, tmp, name):
    """One kfc-car lap of examples/car.toml against `bridge_cmd`; the car's report, its log's
    metrics and the bridge's report (when it writes one)."""
    env = dict(os.environ, KFC_TRACKS_DIR=os.environ.get("KFC_TRACKS_DIR", str(ROOT.parent / "shared" / "tracks")))
    with open(tmp / f"{name}-bridge.err", "w") as err:
        b = subprocess.Popen(bridge_cmd + ["--config", str(CAR_TOML), "--prefix", prefix, "--duration", "25"],
                             cwd=tmp, stderr=err, env=env)
        try:
            time.sleep(1.0)
            log, report = tmp / f"{name}.mcap", tmp / f"{name}.json"
            car = subprocess.run(
                [binary("kfc-car"), "run", "--config", str(CAR_TOML), "--prefix", prefix, "--log", str(log),
                 "--report-json", str(report), "--wait-first-state", "10"],
                cwd=tmp, capture_output=True, text=True, timeout=60, env=env,
            )
            assert car.returncode == 0, car.stderr
            time.sleep(0.5)  # the loop has stopped commanding: the bridge's watchdog brakes
        finally:
            b.terminate()
            b.wait(10)
    return json.loads(report.read_text()), kfc.read_log(log)["metrics"], (tmp / f"{name}-bridge.err").read_text()


def test_one_kfc_car_lap_against_the_python_bridge_matches_kfc_bridge_sim(tmp_path):
    pytest.importorskip("iceoryx2")
    pid = os.getpid()
    report_py = tmp_path / "bridge-report.json"
    py_car, py_metrics, py_err = lap(
        [sys.executable, "-m", "kfc.bridge", "--report-json", str(report_py)], f"kfc-py-{pid}", tmp_path, "py"
    )
    rs_car, rs_metrics, _ = lap([binary("kfc-bridge-sim")], f"kfc-rs-{pid}", tmp_path, "rs")
    assert py_car["lap_completed"] and rs_car["lap_completed"], py_err
    bridge_report = json.loads(report_py.read_text())
    print("python bridge:", json.dumps(bridge_report))
    for k in ("rmse_t_m", "rmse_p_m", "eps_m"):
        print(f"{k}: python bridge {py_metrics[k]:.5f}, kfc-bridge-sim {rs_metrics[k]:.5f}")
    print(f"lap_time_s: python bridge {py_car['lap_time_s']:.3f}, kfc-bridge-sim {rs_car['lap_time_s']:.3f}")
    assert py_car["lap_time_s"] == pytest.approx(rs_car["lap_time_s"], rel=0.05)
    for k in ("rmse_t_m", "rmse_p_m", "eps_m"):
        assert py_metrics[k] == pytest.approx(rs_metrics[k], rel=0.05), k
    assert bridge_report["commands_received"] > 900 and bridge_report["states_published"] > 1000
    assert bridge_report["period_us_median"] == pytest.approx(10_000, rel=0.02)
    # It brakes by itself when the loop stops commanding.
    assert bridge_report["watchdog_episodes"] >= 1 and "WATCHDOG" in py_err
