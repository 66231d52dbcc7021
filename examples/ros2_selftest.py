#!/usr/bin/env python3
"""Check ``examples/ros2_car.py`` alone, without the Rust bridge, in a private network namespace
(root or ``CAP_SYS_ADMIN``; nothing leaves it)::

    /work/venv-ros/bin/python examples/ros2_selftest.py     # from the repository root

1. The car (``--config examples/car.toml --duration 3``) against a stand-in driver that reads
   the odometry and publishes a drive (speed 1.0 m/s, steering 0.1 rad) at 100 Hz: the car got
   the drives, and every odometry decodes right (frame ids, a unit yaw quaternion, fresh
   stamps) and shows the car at about 1 m/s.
2. ``--latency-probe`` (1 s at 100 Hz) against a driver echoing each odometry's x as speed.

Exit status 0: passed; 1: a check failed (named on stderr); 77: no network namespace (skipped).
"""

import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import ros2_car as rc  # noqa: E402


class Driver(threading.Thread):
    """The bridge's stand-in: keeps every odometry received (with its receive time,
    ``CLOCK_REALTIME`` ns) and publishes drives on ``/drive``: a constant one at 100 Hz, or,
    ``echo``, one per odometry with ``speed`` = its ``pose.position.x``."""

    def __init__(self, echo: bool) -> None:
        super().__init__(daemon=True)
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        dp = DomainParticipant(0)
        self.reader = DataReader(dp, Topic(dp, rc.dds_topic("/ego_racecar/odom"), rc.Odometry_), qos=rc.ros2_qos())
        self.writer = DataWriter(dp, Topic(dp, rc.dds_topic("/drive"), rc.AckermannDriveStamped_), qos=rc.ros2_qos())
        self.echo = echo
        self.odoms: list = []
        self.stop = threading.Event()

    def drive(self, speed: float, steer: float) -> None:
        header = rc.Header_(stamp=rc.ros_time(rc.realtime_ns()), frame_id="selftest")
        self.writer.write(rc.AckermannDriveStamped_(header, rc.AckermannDrive_(steering_angle=steer, speed=speed)))

    def run(self) -> None:
        next_ns = rc.monotonic_ns()
        while not self.stop.is_set():
            for o in self.reader.take(N=64):
                if isinstance(o, rc.Odometry_):
                    self.odoms.append((rc.realtime_ns(), o))
                    if self.echo:
                        self.drive(o.pose.pose.position.x, 0.0)
            if not self.echo and rc.monotonic_ns() >= next_ns:
                self.drive(1.0, 0.1)
                next_ns += 10_000_000
            time.sleep(0.0005)


def run_against(echo: bool, car_args: list) -> tuple:
    """Run ``ros2_car.py car_args`` against a :class:`Driver`; its report and the odometry."""
    driver = Driver(echo)
    driver.start()
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "report.json")
        car = [sys.executable, os.path.join(HERE, "ros2_car.py"), *car_args, "--report-json", path]
        subprocess.run(car, check=True, timeout=60)
        time.sleep(0.1)
        driver.stop.set()
        driver.join()
        with open(path) as f:
            return json.load(f), driver.odoms


def check(ok: bool, what: str) -> None:
    print(f"ros2_selftest: {'ok  ' if ok else 'FAIL'} {what}", file=sys.stderr)
    if not ok:
        sys.exit(1)


def main() -> int:
    try:
        rc.private_network()
    except rc.NamespaceUnavailable as e:
        print(f"ros2_selftest: skipped: {e}", file=sys.stderr)
        return 77

    report, odoms = run_against(False, ["--config", os.path.join(HERE, "car.toml"), "--duration", "3"])
    check(report["drives_received"] >= 200 and report["commands_received"] >= 200,
          f"car received {report['drives_received']} drives ({report['commands_received']} commands)")
    last = report["last_drive"]
    check(
        report["drive_frame_ids"] == ["selftest"] and last["speed"] == 1.0 and abs(last["steering_angle"] - 0.1) < 1e-6,
        f"last drive {last}",
    )
    check(len(odoms) >= 250 and len(odoms) >= report["odom_published"] - 2,
          f"driver decoded {len(odoms)} of {report['odom_published']} odometry")
    bad = [
        o for t_ns, o in odoms
        if o.header.frame_id != "map" or o.child_frame_id != "ego_racecar/base_link"
        or o.pose.pose.position.z != 0.0 or o.pose.pose.orientation.x != 0.0 or o.pose.pose.orientation.y != 0.0
        or abs(math.hypot(o.pose.pose.orientation.z, o.pose.pose.orientation.w) - 1.0) > 1e-12
        or any(o.pose.covariance) or any(o.twist.covariance)
        or abs(t_ns - (o.header.stamp.sec * 10**9 + o.header.stamp.nanosec)) > 50_000_000
    ]
    check(not bad, f"frames map, ego_racecar/base_link, unit yaw quaternion, no covariance, fresh stamps ({len(bad)} bad)")
    first, final = odoms[0][1], odoms[-1][1]
    p0, p1, tw = first.pose.pose.position, final.pose.pose.position, final.twist.twist
    moved = math.hypot(p1.x - p0.x, p1.y - p0.y)
    check(
        abs(tw.linear.x - 1.0) < 0.1 and moved > 1.0,
        f"car at {tw.linear.x:.3f} m/s, yaw rate {tw.angular.z:.3f} rad/s, moved {moved:.2f} m",
    )

    probe, _ = run_against(True, ["--latency-probe", "--rate-hz", "100", "--duration", "1"])
    lat = probe["latencies_us"]
    check(
        probe["odom_published"] == 100 and len(lat) >= 95 and probe["drives_unmatched"] == 0 and 0 < min(lat),
        f"latency probe: {len(lat)} of {probe['odom_published']} answered, median {probe['latency_us_median']:.0f} us",
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
