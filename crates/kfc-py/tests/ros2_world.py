"""A ROS 2 world in a network namespace of its own: kfc-car, kfc-ros2-bridge and the Cyclone DDS
car of ``examples/ros2_car.py`` (the project's dynamic plant behind ROS 2 topics), with the
faults of issue 21, for ``test_ros2.py`` and ``scripts/ros2-latency``.

``python ros2_world.py SCENARIO --out FILE [options]`` unshares the network namespace first
(``ros2_car.private_network``: loopback up with multicast, Cyclone pinned to ``lo``), so every
DDS packet stays inside it; the processes it starts inherit it. Exit status 77 (and a message on
stderr) where namespaces are not permitted. The iceoryx2 side is shared memory, not network.

Scenarios (each writes a JSON object to ``--out``):

- ``lap``: one lap of ``--config``: the loop's, the bridge's and the car's reports, the bridge's
  CPU share and peak RSS;
- ``loop-killed``: SIGKILL of kfc-car mid-lap; when the kill happened and every drive the car
  received (the bridge's watchdog must send speed 0);
- ``bridge-killed``: SIGKILL of the bridge mid-lap; the loop's stderr (it brakes) and the car's
  report (its own watchdog, the ``ackermann_mux`` timeout's stand-in, brakes);
- ``car-silent``: the car stops publishing odometry mid-lap; the loop's stderr;
- ``nan-odom``: the car publishes x = NaN from mid-lap; the bridge's report and the loop's stderr;
- ``malformed-odom``: mid-lap the car's odometry stops and another publisher sends, on the same
  topic and type name, messages that are not an Odometry (a bare header): the bridge's report
  (they do not decode: refused, counted) and the loop's stderr (it brakes);
- ``latency``: the bridge between the car's latency probe (odometry x = its index) and an echo
  loop (answers each state at once with speed = x): odometry publish → ``/drive`` received;
- ``latency-direct``: the same probe against a Cyclone node that answers each odometry itself
  (what the path costs without the bridge and the loop's wire).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples"
sys.path.insert(0, str(EXAMPLES))
sys.path.insert(0, str(pathlib.Path(__file__).parent))

import ros2_car  # noqa: E402  (examples/ros2_car.py)
from binaries import binary  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a running process (``/proc/<pid>/stat``)."""
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def peak_rss_kib(pid: int) -> int:
    """``VmHWM`` of a running process, KiB."""
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return 0


class World:
    """The processes of one scenario, their stderr in files under ``tmp``."""

    def __init__(self, tmp: pathlib.Path, config: str, prefix: str) -> None:
        self.tmp, self.config, self.prefix = tmp, config, prefix
        self.procs: dict = {}

    def start(self, name: str, cmd: list) -> subprocess.Popen:
        err = open(self.tmp / f"{name}.err", "w")
        p = subprocess.Popen(cmd, cwd=self.tmp, stderr=err, stdout=subprocess.DEVNULL)
        self.procs[name] = p
        return p

    def err(self, name: str) -> str:
        return (self.tmp / f"{name}.err").read_text()

    def wait_for(self, name: str, text: str, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if text in self.err(name):
                return True
            if self.procs[name].poll() is not None:
                return text in self.err(name)
            time.sleep(0.02)
        return False

    def car(self, *extra: str) -> subprocess.Popen:
        """The Cyclone DDS car (``examples/ros2_car.py``)."""
        cmd = [sys.executable, str(EXAMPLES / "ros2_car.py"), "--config", self.config, "--duration", "120",
               "--report-json", str(self.tmp / "car.json"), *extra]
        return self.start("car", cmd)

    def bridge(self, *extra: str) -> subprocess.Popen:
        cmd = [binary("kfc-ros2-bridge"), "--config", self.config, "--prefix", self.prefix,
               "--report-json", str(self.tmp / "bridge.json"), *extra]
        return self.start("bridge", cmd)

    def loop(self, *extra: str) -> subprocess.Popen:
        cmd = [binary("kfc-car"), "run", "--config", self.config, "--prefix", self.prefix, "--no-log",
               "--report-json", str(self.tmp / "loop.json"), "--wait-first-state", "30", *extra]
        return self.start("loop", cmd)

    def stop(self, *names: str) -> None:
        for n in names:
            p = self.procs[n]
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for n in names:
            try:
                self.procs[n].wait(20)
            except subprocess.TimeoutExpired:
                self.procs[n].kill()

    def json(self, name: str):
        path = self.tmp / f"{name}.json"
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return None

    def close(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(10)


def car_args(args) -> list:
    """The car's arguments from the scenario's: the odometry rate and the extra ones."""
    return [*(["--rate-hz", str(args.rate_hz)] if args.rate_hz else []), *args.car_args]


def lap(w: World, args) -> dict:
    car = w.car(*car_args(args))
    bridge = w.bridge()
    if not w.wait_for("bridge", "subscribed", 30) or not w.wait_for("car", "dynamic car", 30):
        raise RuntimeError("the bridge or the car did not start:\n" + w.err("bridge") + w.err("car"))
    loop = w.loop()
    cpu0, t0 = cpu_s(bridge.pid), time.monotonic()
    loop.wait(300)
    cpu, run = cpu_s(bridge.pid) - cpu0, time.monotonic() - t0
    rss = peak_rss_kib(bridge.pid)
    time.sleep(0.3)  # the loop has stopped: the bridge's watchdog sends speed 0
    w.stop("bridge", "car")
    return {"loop_rc": loop.returncode, "bridge_cpu_percent": 100 * cpu / run, "bridge_peak_rss_kib": rss}


def start_running(w: World, args, *faults: str) -> None:
    """The car (with ``faults``), the bridge and a loop running laps until stopped; returns
    after ``--fault-at`` s of the loop running."""
    w.car(*car_args(args), *faults)
    w.bridge()
    if not w.wait_for("bridge", "subscribed", 30):
        raise RuntimeError("the bridge did not start:\n" + w.err("bridge"))
    w.loop("--laps", "0")
    if not w.wait_for("loop", "running", 30):
        raise RuntimeError("the loop did not start:\n" + w.err("loop"))
    time.sleep(args.fault_at)


def fault_run(w: World, args, faults=(), kill=None) -> dict:
    """The car, the bridge and a loop running laps until stopped; after ``--fault-at`` s of
    running, SIGKILL of ``kill`` (``loop`` or ``bridge``) if given; then ``--after`` s more.
    ``faults``: the car's fault arguments."""
    start_running(w, args, *faults)
    out = {}
    if kill:
        out["kill_mono_ns"] = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        w.procs[kill].kill()
        w.procs[kill].wait(10)
    time.sleep(args.after)
    w.stop(*[n for n in ("loop", "bridge", "car") if n != kill])
    return out


def echo(prefix: str) -> None:
    """The loop's side of the wire for ``latency``: each new state answered at once by a drive
    command of speed = its x (polled every 100 µs)."""
    import iceoryx2 as iox2
    from kfc import bridge as kb

    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    sub = kb.open_service(node, prefix, "state").subscriber_builder().buffer_size(1).create()
    pub = kb.open_service(node, prefix, "command").publisher_builder().create()
    seq, stop = 0, {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    while not stop["flag"]:
        sample = sub.receive()
        if sample is None:
            time.sleep(0.0001)
            continue
        x = sample.payload().contents.x_m
        seq += 1
        msg = kb.CommandMsg(version=kb.WIRE_VERSION, mode=0, seq=seq, stamp_ns=kb.monotonic_ns(), speed_mps=x)
        pub.loan_uninit().write_payload(msg).send()


def malformed_publisher(rate_hz: float) -> None:
    """Publish, until SIGTERM, a bare ``std_msgs/Header`` under Odometry's DDS type name on the
    odometry topic: CDR that ends where an Odometry has barely begun."""
    from dataclasses import dataclass

    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    @dataclass
    class NotOdometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
        header: ros2_car.Header_

    dp = DomainParticipant(0)
    writer = DataWriter(dp, Topic(dp, ros2_car.dds_topic("/ego_racecar/odom"), NotOdometry), qos=ros2_car.ros2_qos(True))
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    while not stop["flag"]:
        writer.write(NotOdometry(header=ros2_car.Header_(stamp=ros2_car.ros_time(ros2_car.realtime_ns()), frame_id="map")))
        time.sleep(1.0 / rate_hz)


def malformed(w: World, args) -> dict:
    start_running(w, args, "--stop-odom-after", str(args.fault_at + 1.0))
    w.start("malformed", [sys.executable, __file__, "malformed-publisher", "--out", os.devnull])
    time.sleep(args.after + 1.0)
    w.stop("loop", "bridge", "car", "malformed")
    return {}


def direct_echo() -> None:
    """A ROS 2 node on Cyclone DDS in place of bridge + loop, for ``latency-direct``: each
    odometry answered at once by a drive of speed = its x (a waitset, no polling)."""
    from cyclonedds.core import ReadCondition, SampleState, InstanceState, ViewState, WaitSet
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    dp = DomainParticipant(0)
    reader = DataReader(dp, Topic(dp, "rt/ego_racecar/odom", ros2_car.Odometry_), qos=ros2_car.ros2_qos(False))
    writer = DataWriter(dp, Topic(dp, "rt/drive", ros2_car.AckermannDriveStamped_), qos=ros2_car.ros2_qos(True))
    waitset = WaitSet(dp)
    waitset.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    while not stop["flag"]:
        waitset.wait(duration(milliseconds=100))
        for m in reader.take(N=64):
            if isinstance(m, ros2_car.Odometry_):
                drive = ros2_car.AckermannDrive_(0.0, 0.0, m.pose.pose.position.x, 0.0, 0.0)
                header = ros2_car.Header_(stamp=ros2_car.ros_time(ros2_car.realtime_ns()), frame_id="base_link")
                writer.write(ros2_car.AckermannDriveStamped_(header=header, drive=drive))


def latency(w: World, args, direct: bool = False) -> dict:
    """The probe against the bridge and the echo loop, or (``direct``) against a Cyclone node
    answering in their place: the same path without the bridge, to subtract."""
    if direct:
        bridge = w.start("echo", [sys.executable, __file__, "direct-echo", "--out", os.devnull])
    else:
        bridge = w.bridge()
        w.start("echo", [sys.executable, __file__, "echo", "--prefix", w.prefix, "--out", os.devnull])
        if not w.wait_for("bridge", "subscribed", 30):
            raise RuntimeError("the bridge did not start:\n" + w.err("bridge"))
    time.sleep(1.5)
    cpu0, t0 = cpu_s(bridge.pid), time.monotonic()
    probe = w.start("probe", [sys.executable, str(EXAMPLES / "ros2_car.py"), "--latency-probe", "--rate-hz",
                              str(args.rate_hz or 100), "--duration", str(args.after),
                              "--odom-qos", "best_effort", "--report-json", str(w.tmp / "probe.json")])
    probe.wait(args.after + 60)
    cpu, run = cpu_s(bridge.pid) - cpu0, time.monotonic() - t0
    rss = peak_rss_kib(bridge.pid)
    w.stop(*[n for n in ("echo", "bridge") if n in w.procs])
    return {"bridge_cpu_percent": 100 * cpu / run, "bridge_peak_rss_kib": rss}


SCENARIOS = {
    "lap": lap,
    "loop-killed": lambda w, a: fault_run(w, a, kill="loop"),
    "bridge-killed": lambda w, a: fault_run(w, a, kill="bridge"),
    "car-silent": lambda w, a: fault_run(w, a, faults=("--stop-odom-after", str(a.fault_at + 1.0))),
    "nan-odom": lambda w, a: fault_run(w, a, faults=("--nan-after", str(a.fault_at + 1.0))),
    "malformed-odom": malformed,
    "latency": latency,
    "latency-direct": lambda w, a: latency(w, a, direct=True),
}


def run_isolated(scenario: str, tmp: pathlib.Path, *extra: str, timeout_s: float = 400) -> dict:
    """Run ``scenario`` in a fresh namespace (a child process) and return its JSON; raises
    :class:`ros2_car.NamespaceUnavailable` when namespaces are not permitted here."""
    out = tmp / f"{scenario}.out.json"
    p = subprocess.run([sys.executable, __file__, scenario, "--out", str(out), "--tmp", str(tmp), *extra],
                       capture_output=True, text=True, timeout=timeout_s)
    if p.returncode == 77:
        raise ros2_car.NamespaceUnavailable(p.stderr.strip())
    if p.returncode != 0:
        raise RuntimeError(f"ros2_world.py {scenario} failed ({p.returncode}):\n{p.stderr}")
    return json.loads(out.read_text())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", choices=[*SCENARIOS, "echo", "direct-echo", "malformed-publisher"])
    ap.add_argument("--out", required=True, help="the JSON result")
    ap.add_argument("--tmp", help="folder for the processes' files (default: a new one)")
    ap.add_argument("--config", default=str(EXAMPLES / "car.toml"), help="the car's TOML (default examples/car.toml)")
    ap.add_argument("--prefix", default=f"kfc-ros2-{os.getpid()}", help="the iceoryx2 prefix")
    ap.add_argument("--rate-hz", type=float, help="the car's odometry rate (default: the config's)")
    ap.add_argument("--fault-at", type=float, default=3.0, help="seconds of running before the fault")
    ap.add_argument("--after", type=float, default=2.0, help="seconds after it (latency: the probe's duration)")
    ap.add_argument("--car-arg", dest="car_args", action="append", default=[], help="an extra ros2_car.py argument")
    args = ap.parse_args()
    if args.scenario == "echo":
        echo(args.prefix)
        return 0
    if args.scenario == "direct-echo":
        direct_echo()
        return 0
    if args.scenario == "malformed-publisher":
        malformed_publisher(args.rate_hz or 50.0)
        return 0
    try:
        ros2_car.private_network()
    except ros2_car.NamespaceUnavailable as e:
        print(f"ros2_world: no private network namespace here: {e}", file=sys.stderr)
        return 77
    tmp = pathlib.Path(args.tmp or tempfile.mkdtemp(prefix="ros2-world-"))
    w = World(tmp, args.config, args.prefix)
    try:
        result = SCENARIOS[args.scenario](w, args)
    finally:
        w.close()
    result.update({name: w.json(name) for name in ("loop", "bridge", "car", "probe")})
    result.update({f"{name}_err": w.err(name) for name in w.procs})
    pathlib.Path(args.out).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
