"""kfc.bridge: the wire format byte for byte; the Rust side it binds (the car's TOML file read as
kfc-car reads it, its reference, the simulated car's loop and report, the nearest-rank quantile);
and one kfc-car lap against `python -m kfc.bridge` compared with the same lap against
kfc-bridge-sim (examples/car.toml)."""

import ctypes
import json
import math
import os
import pathlib
import subprocess
import sys
import time

import pytest

import kfc
from binaries import binary
from kfc import bridge

ROOT = pathlib.Path(__file__).resolve().parents[3]
CAR_TOML = ROOT / "examples" / "car.toml"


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


def test_a_bad_car_config_raises_naming_file_line_and_field(tmp_path, capsys):
    bad = tmp_path / "car.toml"
    bad.write_text("[transport]\n# the watchdog\ncommand_timeout_s = 9.0\n")
    for call in (kfc.car_config, kfc.car_reference, kfc.BridgeSim):
        with pytest.raises(kfc.SettingsError) as e:
            call(str(bad))
        assert str(e.value).startswith(f"{bad}:3: [transport] command_timeout_s = 9"), str(e.value)
        assert (e.value.file, e.value.line, e.value.field) == (str(bad), 3, "transport.command_timeout_s")
    # An unknown field, as TOML rejects it, at its line.
    bad.write_text("[vehicle]\nmass_kg = 3.5\nmas_kg = 4.0\n")
    with pytest.raises(kfc.SettingsError, match=r":3: .*mas_kg") as e:
        kfc.car_config(bad)
    assert e.value.line == 3
    # An unknown track is found when the reference is planned.
    bad.write_text("[trajectory]\ntrack = \"nowhere\"\n")
    assert kfc.car_config(bad)["trajectory"]["track"] == "nowhere"
    with pytest.raises(kfc.SettingsError, match=r"\[trajectory\] track") as e:
        kfc.car_reference(bad)
    assert e.value.field == "trajectory.track"
    # The CLI: exit 1 with the same message, before any shared memory is opened.
    bad.write_text("[transport]\n# the watchdog\ncommand_timeout_s = 9.0\n")
    assert bridge.main(["--config", str(bad), "--duration", "1"]) == 1
    assert f"kfc.bridge: error: {bad}:3: [transport] command_timeout_s" in capsys.readouterr().err
    missing = tmp_path / "none.toml"
    assert bridge.main(["--config", str(missing)]) == 1
    assert f"kfc.bridge: error: {missing}: cannot read" in capsys.readouterr().err


def test_the_car_config_is_the_one_kfc_car_reads_with_its_defaults():
    c = kfc.car_config(CAR_TOML)
    assert c["transport"]["prefix"] == "kfc" and c["transport"]["command_timeout_s"] == 0.1
    assert set(c) >= {"vehicle", "controller", "kfc", "nmpc", "trajectory", "transport", "log", "realtime"}
    defaults = kfc.car_config()
    assert defaults["transport"] == {"prefix": "kfc", "use_sender_stamp": True, "command_timeout_s": 0.1, "state_rate_hz": 100.0}
    assert defaults["trajectory"]["start"] == "rest"
    track, traj = kfc.car_reference(CAR_TOML)
    assert (track.name, traj.kind) == (c["trajectory"]["track"], c["trajectory"]["kind"])


def test_a_reference_of_timed_samples_comes_from_the_car_config(tmp_path):
    planned = kfc.Trajectory.infeasible(kfc.Track.resolve("loop"), 2.0)
    n = int(planned.lap_time_s / 0.01)
    rows = ["t_s,x_m,y_m"]
    for k in range(n + 2):
        t = planned.lap_time_s if k > n else k * 0.01
        s = planned.sample(t)
        rows.append(f"{t!r},{s['x_m']!r},{s['y_m']!r}")
    (tmp_path / "lap.csv").write_text("\n".join(rows) + "\n")
    toml = tmp_path / "car.toml"
    toml.write_text(f'[trajectory]\ntrack = "loop"\nreference = "{tmp_path / "lap.csv"}"\nstart = "flying"\n')
    _, traj = kfc.car_reference(toml)
    assert traj.kind == "samples" and traj.lap_time_s == pytest.approx(planned.lap_time_s, rel=1e-6)
    sim = kfc.BridgeSim(toml, start_t_s=1.0)
    first = traj.sample(1.0)
    assert sim.start == pytest.approx((first["x_m"], first["y_m"], first["heading_rad"], first["speed_mps"]))


def test_the_quantile_is_the_rust_nearest_rank():
    def nearest_rank(values, p):
        v = sorted(values)
        return v[max(1, math.ceil(p * len(v))) - 1]

    assert kfc.quantile([4.0, 1.0, 3.0, 2.0], 0.5) == 2.0  # rank ceil(2) = 2, not the upper middle
    assert kfc.quantile([], 0.99) == 0.0 and kfc.quantile([7.0], 0.0) == 7.0
    values = [((k * 7919) % 1000) * 0.5 for k in range(1, 338)]
    for p in (0.0, 0.01, 0.5, 0.9, 0.99, 1.0):
        assert kfc.quantile(values, p) == nearest_rank(values, p), p
    with pytest.raises(kfc.SettingsError, match="p = 1.5"):
        kfc.quantile(values, 1.5)


def test_the_bridge_report_quantiles_are_the_rust_nearest_rank():
    # The simulated car on a clock we drive: 100 Hz publication (every 10 steps of 1 ms), with
    # every seventh publication late by k * 37 us.
    sim = kfc.BridgeSim(CAR_TOML, prefix="kfc-pytest-report", duration_s=2.0)
    assert (sim.prefix, sim.publish_every, sim.deadline_ns) == ("kfc-pytest-report", 10, 0)
    t0, stamps, tick = 10**12, [], None
    for k in range(2001):
        late = (k // 10 % 7 == 3) * (k // 10 % 25) * 37_000 if k % 10 == 0 else 0  # < 1 ms
        tick = sim.step(t0 + k * 1_000_000 + late)
        if tick.publish:
            stamps.append(tick.stamp_ns)
            assert tick.seq == len(stamps)
    assert tick.done and tick.index == 2000
    report = sim.report(t0 + 2_000_000_000, bad_version=3)
    periods = [(b - a) / 1e3 for a, b in zip(stamps, stamps[1:])]
    jitter = [abs(p - 10_000.0) for p in periods]
    assert (report["states_published"], report["bad_version"], report["steps"]) == (len(stamps), 3, 2000)
    assert report["period_nominal_us"] == 10_000.0
    assert report["period_us_median"] == kfc.quantile(periods, 0.5)
    assert report["period_us_p99"] == kfc.quantile(periods, 0.99)
    assert report["period_us_max"] == max(periods)
    assert report["jitter_us_p99"] == kfc.quantile(jitter, 0.99)
    assert report["jitter_us_median"] == kfc.quantile(jitter, 0.5)
    assert kfc.quantile(jitter, 0.5) == sorted(jitter)[math.ceil(0.5 * len(jitter)) - 1]
    assert set(report) == {
        "prefix", "steps", "run_s", "states_published", "commands_received", "bad_version", "watchdog_episodes",
        "period_nominal_us", "period_us_median", "period_us_p99", "period_us_max",
        "jitter_us_median", "jitter_us_p99", "jitter_us_max",
    }


def test_the_simulated_car_is_held_until_commanded_and_brakes_when_commands_stop():
    sim = kfc.BridgeSim(CAR_TOML)
    x0, y0, _, v0 = sim.start
    drive = bridge.Command("drive", 2.0, 0.0, 0.0, 1, 0)
    t0, ms = 5 * 10**9, 1_000_000
    for k in range(50):  # no command: the car stays where it is
        tick = sim.step(t0 + k * ms)
    assert (tick.x_m, tick.y_m, tick.v_mps, tick.braking) == (x0, y0, v0, False)
    k = 50
    for k in range(50, 1050):  # a command every 10 ms for a second
        tick = sim.step(t0 + k * ms, drive if k % 10 == 0 else None)
        assert tick.notice is None
    assert tick.v_mps > 1.0 and math.hypot(tick.x_m - x0, tick.y_m - y0) > 0.5
    notices, v_trip = [], None
    for k in range(1050, 1400):  # silence: braking after command_timeout_s (0.1 s)
        tick = sim.step(t0 + k * ms)
        if tick.notice:
            notices.append((k, tick.notice))
            v_trip = tick.v_mps
    # The last command came at step 1040: silent for more than 100 ms at step 1141.
    assert notices == [(1141, "WATCHDOG: no command for 101.0 ms: braking")]
    assert tick.braking and tick.v_mps < 0.5 * v_trip
    tick = sim.step(t0 + 1400 * ms, drive)
    assert (tick.notice, tick.braking) == ("commands again: watchdog released", False)
    report = sim.report(t0 + 1400 * ms)
    assert (report["watchdog_episodes"], report["commands_received"]) == (1, 101)
    # A late step integrates the time it missed, on the same grid.
    assert sim.deadline_ns == t0 + 1401 * ms
    assert sim.step(t0 + 1405 * ms + 300_000, drive).index == 1405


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
