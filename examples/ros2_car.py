#!/usr/bin/env python3
"""A ROS 2 car without ROS: the project's dynamic plant behind ROS 2 topics, on Eclipse Cyclone
DDS (the ``cyclonedds`` Python package), the test peer of ``kfc-ros2-bridge``.

It behaves like the F1tenth gym's ROS 2 wrapper (``f1tenth_gym_ros``'s ``gym_bridge``): it
publishes ``nav_msgs/msg/Odometry`` of the car on ``/ego_racecar/odom`` at a fixed rate (header
stamp ``CLOCK_REALTIME``, the wrapper's ``now()``; ``frame_id`` ``map``, ``child_frame_id``
``ego_racecar/base_link``; writer reliable, keep last 10, volatile) and applies the newest
``ackermann_msgs/msg/AckermannDriveStamped`` from ``/drive`` (speed set point, m/s, and steering
angle, rad, positive left). It speaks the ROS 2 wire directly: DDS topic ``rt/<topic>``, DDS
type ``<pkg>::msg::dds_::<Name>_``, plain CDR (XCDR1) as ``rmw_cyclonedds_cpp`` writes it.

The car is ``kfc.BridgeSim``, stepped exactly as ``python -m kfc.bridge`` steps it (the car's
TOML file, its reference and start, the plant in 1 ms steps, the watchdog that brakes when
drives stop for ``[transport] command_timeout_s``, as ``ackermann_mux``'s timeout would, the
publication grid ``[transport] state_rate_hz`` and the report); only the wire differs::

    python examples/ros2_car.py --config examples/car.toml --duration 30 --report-json car.json

``--latency-probe`` runs no plant: it publishes odometry whose ``pose.position.x`` is the
publication's index and times the drives that echo it back in ``drive.speed`` (its quantiles
are ``kfc.quantile``'s).

``private_network()`` puts a test harness (and every child it starts afterwards) in a private
network namespace with only the loopback interface, multicast on, so that no DDS traffic leaves
it. The message types and ``private_network`` import without ``kfc``.
"""

import argparse
import ctypes
import errno
import fcntl
import json
import math
import os
import re
import socket
import struct
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from typing import Any, List, Optional

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

__all__ = [
    "Time_",
    "Header_",
    "Point_",
    "Quaternion_",
    "Pose_",
    "PoseWithCovariance_",
    "Vector3_",
    "Twist_",
    "TwistWithCovariance_",
    "Odometry_",
    "AckermannDrive_",
    "AckermannDriveStamped_",
    "NamespaceUnavailable",
    "cyclone_lo_config",
    "private_network",
    "dds_topic",
    "ros2_qos",
    "yaw_quaternion",
    "Ros2Link",
    "Ros2Car",
    "latency_probe",
    "main",
]

# ---- the ROS 2 message types, field for field as their .msg files ------------------------------


@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """``builtin_interfaces/msg/Time``: seconds and nanoseconds (``[0, 1e9)``) of a clock."""

    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    """``std_msgs/msg/Header``: the data's time and the frame it is expressed in."""

    stamp: Time_ = field(default_factory=Time_)
    frame_id: str = ""


@dataclass
class Point_(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    """``geometry_msgs/msg/Point``, m."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion_(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    """``geometry_msgs/msg/Quaternion`` (x, y, z, w; the .msg's default is the identity)."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose_(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    """``geometry_msgs/msg/Pose``: position and orientation."""

    position: Point_ = field(default_factory=Point_)
    orientation: Quaternion_ = field(default_factory=Quaternion_)


@dataclass
class PoseWithCovariance_(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    """``geometry_msgs/msg/PoseWithCovariance``: a pose and its 6x6 row-major covariance."""

    pose: Pose_ = field(default_factory=Pose_)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    """``geometry_msgs/msg/Vector3``."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Twist_(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    """``geometry_msgs/msg/Twist``: linear (m/s) and angular (rad/s) velocity."""

    linear: Vector3_ = field(default_factory=Vector3_)
    angular: Vector3_ = field(default_factory=Vector3_)


@dataclass
class TwistWithCovariance_(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    """``geometry_msgs/msg/TwistWithCovariance``: a twist and its 6x6 row-major covariance."""

    twist: Twist_ = field(default_factory=Twist_)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Odometry_(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    """``nav_msgs/msg/Odometry``: the pose in ``header.frame_id``, the twist in
    ``child_frame_id`` (the body frame)."""

    header: Header_ = field(default_factory=Header_)
    child_frame_id: str = ""
    pose: PoseWithCovariance_ = field(default_factory=PoseWithCovariance_)
    twist: TwistWithCovariance_ = field(default_factory=TwistWithCovariance_)


@dataclass
class AckermannDrive_(IdlStruct, typename="ackermann_msgs::msg::dds_::AckermannDrive_"):
    """``ackermann_msgs/msg/AckermannDrive``: steering angle (rad, positive left) and its rate
    (rad/s), speed (m/s), acceleration (m/s²), jerk (m/s³)."""

    steering_angle: float32 = 0.0
    steering_angle_velocity: float32 = 0.0
    speed: float32 = 0.0
    acceleration: float32 = 0.0
    jerk: float32 = 0.0


@dataclass
class AckermannDriveStamped_(IdlStruct, typename="ackermann_msgs::msg::dds_::AckermannDriveStamped_"):
    """``ackermann_msgs/msg/AckermannDriveStamped``."""

    header: Header_ = field(default_factory=Header_)
    drive: AckermannDrive_ = field(default_factory=AckermannDrive_)


# ---- a private network for the test harness ----------------------------------------------------

_CLONE_NEWNET = 0x40000000
_SIOCGIFFLAGS = 0x8913
_SIOCSIFFLAGS = 0x8914
_IFF_UP = 0x1
_IFF_RUNNING = 0x40
_IFF_MULTICAST = 0x1000
_IFREQ = "16sH22x"  # struct ifreq: ifr_name[IFNAMSIZ], ifr_flags, padding to 40 bytes


class NamespaceUnavailable(OSError):
    """The process may not enter a new network namespace (``unshare(CLONE_NEWNET)`` refused:
    no ``CAP_SYS_ADMIN``, or namespaces disabled); the message carries the errno's text."""


def cyclone_lo_config() -> str:
    """The ``CYCLONEDDS_URI`` (inline XML, Cyclone DDS 0.10+ syntax) that puts a domain on the
    loopback interface only, with multicast (Cyclone takes ``lo`` for unicast-only otherwise)."""
    return (
        "<CycloneDDS><Domain><General><Interfaces>"
        '<NetworkInterface name="lo" multicast="true"/>'
        "</Interfaces><AllowMulticast>true</AllowMulticast></General></Domain></CycloneDDS>"
    )


def private_network() -> None:
    """Move this process into a new network namespace whose only interface is the loopback,
    brought up with ``IFF_UP | IFF_RUNNING | IFF_MULTICAST``, and set ``CYCLONEDDS_URI`` to
    :func:`cyclone_lo_config`. Children started afterwards inherit both, so a harness calls it
    first, before any DDS participant or thread exists (``unshare`` moves the calling thread
    only). Needs ``CAP_SYS_ADMIN``; raises :class:`NamespaceUnavailable` when refused."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(_CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise NamespaceUnavailable(
            err, f"unshare(CLONE_NEWNET) refused: {os.strerror(err)} ({errno.errorcode.get(err, err)})"
        )
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        name = b"lo"
        flags = struct.unpack(_IFREQ, fcntl.ioctl(s.fileno(), _SIOCGIFFLAGS, struct.pack(_IFREQ, name, 0)))[1]
        flags |= _IFF_UP | _IFF_RUNNING | _IFF_MULTICAST
        fcntl.ioctl(s.fileno(), _SIOCSIFFLAGS, struct.pack(_IFREQ, name, flags))
        flags = struct.unpack(_IFREQ, fcntl.ioctl(s.fileno(), _SIOCGIFFLAGS, struct.pack(_IFREQ, name, 0)))[1]
    if flags & (_IFF_UP | _IFF_MULTICAST) != _IFF_UP | _IFF_MULTICAST:
        raise OSError(f"private_network: lo flags {flags:#x} after SIOCSIFFLAGS: not up with multicast")
    os.environ["CYCLONEDDS_URI"] = cyclone_lo_config()


# ---- the ROS 2 wire ----------------------------------------------------------------------------


def dds_topic(ros_topic: str) -> str:
    """The DDS topic of an absolute ROS 2 topic (``/drive`` -> ``rt/drive``; a relative name
    is taken as absolute, the car runs in no namespace)."""
    return "rt/" + ros_topic.lstrip("/")


def yaw_quaternion(yaw_rad: float) -> Quaternion_:
    """The rotation by ``yaw_rad`` about z (``transforms3d.euler.euler2quat(0, 0, yaw)``)."""
    return Quaternion_(0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad))


def monotonic_ns() -> int:
    """``CLOCK_MONOTONIC`` now, ns."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def realtime_ns() -> int:
    """``CLOCK_REALTIME`` now, ns (ROS 2 system time)."""
    return time.clock_gettime_ns(time.CLOCK_REALTIME)


def ros_time(t_ns: int) -> Time_:
    """``builtin_interfaces/Time`` of a time in ns."""
    return Time_(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def ros2_qos(reliable: bool = True) -> Qos:
    """A ROS 2 default-profile QoS (keep last 10, volatile; reliable or best effort) in plain
    CDR, the representation ``rmw_cyclonedds_cpp`` offers and accepts."""
    reliability = Policy.Reliability.Reliable(duration(milliseconds=100)) if reliable else Policy.Reliability.BestEffort
    return Qos(
        reliability,
        Policy.History.KeepLast(10),
        Policy.Durability.Volatile,
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


class Ros2Link:
    """The car's end of the ROS 2 topics on DDS domain ``domain_id``: an ``Odometry_`` writer on
    ``rt/<odom_topic>`` (reliable or, ``odom_reliable=False``, best effort; keep last 10) and an
    ``AckermannDriveStamped_`` reader on ``rt/<drive_topic>`` (reliable, keep last 10), with
    the counters and the log of every drive received."""

    def __init__(
        self, domain_id: int, odom_topic: str, drive_topic: str, odom_reliable: bool = True, twist_topic: Optional[str] = None
    ) -> None:
        self.participant = DomainParticipant(domain_id)
        #: With a ``twist_topic``, the odometry carries no twist (as a particle filter's pose) and
        #: an Odometry with the twist (frame ``odom``, as the VESC's wheel odometry) goes there.
        self.twist_writer = None
        if twist_topic is not None:
            twist = Topic(self.participant, dds_topic(twist_topic), Odometry_)
            self.twist_writer = DataWriter(self.participant, twist, qos=ros2_qos(odom_reliable))
        self.odom_topic = odom_topic
        self.drive_topic = drive_topic
        odom = Topic(self.participant, dds_topic(odom_topic), Odometry_)
        drive = Topic(self.participant, dds_topic(drive_topic), AckermannDriveStamped_)
        self.writer = DataWriter(self.participant, odom, qos=ros2_qos(odom_reliable))
        self.reader = DataReader(self.participant, drive, qos=ros2_qos(True))
        self.odom_published = 0
        self.drives_received = 0
        self.frame_ids: set = set()
        self.last_drive: Optional[AckermannDriveStamped_] = None
        #: One row per drive received: ``[t_mono_ns, t_wall_ns, stamp_sec, stamp_nanosec,
        #: steering_angle, speed, acceleration]`` (times when it was taken from the reader).
        self.drive_log: List[list] = []

    def publish_odom(
        self, x_m: float, y_m: float, yaw_rad: float, v_mps: float, yaw_rate_radps: float, stamp_ns: int
    ) -> None:
        """Publish the odometry of a pose in ``map`` (z 0, heading ``yaw_rad``) with forward
        speed ``v_mps`` and yaw rate ``yaw_rate_radps`` in ``ego_racecar/base_link``, stamped
        ``stamp_ns`` (``CLOCK_REALTIME``); covariances zero."""
        twist = TwistWithCovariance_(
            twist=Twist_(linear=Vector3_(v_mps, 0.0, 0.0), angular=Vector3_(0.0, 0.0, yaw_rate_radps))
        )
        if self.twist_writer is not None:
            self.twist_writer.write(
                Odometry_(header=Header_(stamp=ros_time(stamp_ns), frame_id="odom"), child_frame_id="base_link", twist=twist)
            )
            twist = TwistWithCovariance_()
        msg = Odometry_(
            header=Header_(stamp=ros_time(stamp_ns), frame_id="map"),
            child_frame_id="ego_racecar/base_link",
            pose=PoseWithCovariance_(pose=Pose_(position=Point_(x_m, y_m, 0.0), orientation=yaw_quaternion(yaw_rad))),
            twist=twist,
        )
        self.writer.write(msg)
        self.odom_published += 1

    def take_drives(self) -> List[AckermannDriveStamped_]:
        """Every drive received since the last call (oldest first, non-blocking), logged."""
        drives = [d for d in self.reader.take(N=256) if isinstance(d, AckermannDriveStamped_)]
        if drives:
            t_mono, t_wall = monotonic_ns(), realtime_ns()
            for d in drives:
                self.drive_log.append(
                    [t_mono, t_wall, d.header.stamp.sec, d.header.stamp.nanosec,
                     d.drive.steering_angle, d.drive.speed, d.drive.acceleration]
                )
                self.frame_ids.add(d.header.frame_id)
            self.drives_received += len(drives)
            self.last_drive = drives[-1]
        return drives

    def report(self) -> dict:
        """The link's part of a report: ``odom_topic``, ``drive_topic``, ``odom_published``,
        ``drives_received``, ``drive_frame_ids`` (sorted), ``last_drive`` (its fields, or
        ``None``), ``drive_log``."""
        last = None
        if self.last_drive is not None:
            d = self.last_drive
            last = {
                "frame_id": d.header.frame_id,
                "stamp_sec": d.header.stamp.sec,
                "stamp_nanosec": d.header.stamp.nanosec,
                "steering_angle": d.drive.steering_angle,
                "steering_angle_velocity": d.drive.steering_angle_velocity,
                "speed": d.drive.speed,
                "acceleration": d.drive.acceleration,
                "jerk": d.drive.jerk,
            }
        return {
            "odom_topic": self.odom_topic,
            "drive_topic": self.drive_topic,
            "odom_published": self.odom_published,
            "drives_received": self.drives_received,
            "drive_frame_ids": sorted(self.frame_ids),
            "last_drive": last,
            "drive_log": self.drive_log,
        }


# ---- the car -----------------------------------------------------------------------------------


def _with_state_rate(config: Optional[str], rate_hz: float) -> str:
    """The text of the TOML file ``config`` (``None``: empty) with ``[transport] state_rate_hz``
    set to ``rate_hz`` (replaced, or added to the section, or a new section)."""
    text = "" if config is None else open(config, encoding="utf-8").read()
    lines = text.splitlines()
    setting = f"state_rate_hz = {float(rate_hz)!r}"
    header = next((i for i, l in enumerate(lines) if re.match(r"\s*\[\s*transport\s*\]", l)), None)
    if header is None:
        lines += ["", "[transport]", setting]
    else:
        end = next((i for i in range(header + 1, len(lines)) if re.match(r"\s*\[", lines[i])), len(lines))
        key = next((i for i in range(header + 1, end) if re.match(r"\s*state_rate_hz\s*=", lines[i])), None)
        if key is None:
            lines.insert(header + 1, setting)
        else:
            lines[key] = setting
    out = "\n".join(lines) + "\n"
    if tomllib.loads(out).get("transport", {}).get("state_rate_hz") != float(rate_hz):
        raise ValueError(f"--rate-hz: cannot set [transport] state_rate_hz in {config}")
    return out


class Ros2Car:
    """The project's dynamic plant (``kfc.BridgeSim``) behind ROS 2 topics.

    ``config``: the car's TOML file (``None``: the defaults); ``start_t_s``: start where the
    reference is at that time, s; ``duration_s``: end the run after it, s; ``rate_hz``: the
    odometry rate, overriding ``[transport] state_rate_hz`` (the file is copied to a temporary
    file with it replaced, so a file error names the copy). ``pose_point``: the car's point the
    odometry's position is, ``"rear_axle"`` (the plant's state), ``"cg"`` (``[vehicle] lr_m``
    ahead of it, the F1tenth gym's point) or a distance ahead of the rear axle in m.
    ``odom_reliable``: the odometry writer's reliability. Faults: ``stop_odom_after_s`` (no
    more odometry after that much run time while the plant keeps going) and ``nan_after_s``
    (odometry x NaN from then), s. ``twist_topic``: publish the twist there (an Odometry in
    ``odom``, as a VESC's wheel odometry) and none with the pose (as a particle filter's).
    Raises ``kfc.SettingsError`` for a bad file."""

    def __init__(
        self,
        config: Optional[str] = None,
        *,
        start_t_s: float = 0.0,
        duration_s: Optional[float] = None,
        rate_hz: Optional[float] = None,
        odom_topic: str = "/ego_racecar/odom",
        drive_topic: str = "/drive",
        domain_id: int = 0,
        pose_point: str = "rear_axle",
        odom_reliable: bool = True,
        stop_odom_after_s: Optional[float] = None,
        nan_after_s: Optional[float] = None,
        twist_topic: Optional[str] = None,
    ) -> None:
        import kfc

        path = config
        tmp = None
        if rate_hz is not None:
            tmp = tempfile.NamedTemporaryFile("w", prefix="ros2_car_", suffix=".toml", delete=False)
            with tmp:
                tmp.write(_with_state_rate(config, rate_hz))
            path = tmp.name
        try:
            self.sim = kfc.BridgeSim(path, None, start_t_s, duration_s)
            lr_m = kfc.car_config(path)["vehicle"]["lr_m"]
        finally:
            if tmp is not None:
                os.unlink(tmp.name)
        if pose_point == "rear_axle":
            self.pose_offset_m = 0.0
        elif pose_point == "cg":
            self.pose_offset_m = float(lr_m)
        else:
            self.pose_offset_m = float(pose_point)
        self.pose_point = pose_point
        self.odom_qos = "reliable" if odom_reliable else "best_effort"
        self.domain_id = domain_id
        self.stop_odom_after_s = stop_odom_after_s
        self.nan_after_s = nan_after_s
        self.link = Ros2Link(domain_id, odom_topic, drive_topic, odom_reliable, twist_topic)

    def _command(self, drive: AckermannDriveStamped_) -> Any:
        """The ``kfc.bridge.Command`` of a drive: ``drive`` mode, its speed and steering angle,
        ``accel_mps2`` 0, ``seq`` the drive's count, ``stamp_ns`` its header stamp (ROS time)."""
        from kfc.bridge import Command

        stamp_ns = drive.header.stamp.sec * 1_000_000_000 + drive.header.stamp.nanosec
        d = drive.drive
        return Command("drive", float(d.speed), float(d.steering_angle), 0.0, self.link.drives_received, stamp_ns)

    def run(self) -> dict:
        """Run until the duration is over or SIGINT / SIGTERM; return the report:
        ``BridgeSim.report`` (``states_published`` counts the publication grid's ticks,
        ``commands_received`` the drives the watchdog saw) plus :meth:`Ros2Link.report` and
        ``pose_point``, ``pose_offset_m``, ``odom_qos``, ``domain_id``, ``last_rear_axle`` (the
        plant's rear-axle ``[x, y, theta]`` of the last odometry published, the truth a bridge's
        conversion is checked against)."""
        sim, link = self.sim, self.link
        x, y, _, _ = sim.start
        rate_hz = 1e3 / sim.publish_every
        print(
            f"ros2_car: dynamic car at ({x:.2f}, {y:.2f}), odometry {dds_topic(link.odom_topic)} at {rate_hz:g} Hz "
            f"({self.odom_qos}, {self.pose_point} {self.pose_offset_m:+.3f} m), drive {dds_topic(link.drive_topic)}, "
            f"domain {self.domain_id}, watchdog {sim.command_timeout_s * 1e3:.0f} ms",
            file=sys.stderr,
            flush=True,
        )
        from kfc.bridge import drive_plant

        t0_ns = None
        last_rear_axle = None

        def latest_command() -> Any:
            drives = link.take_drives()
            return self._command(drives[-1]) if drives else None

        def publish(tick: Any) -> None:
            nonlocal t0_ns, last_rear_axle
            t0_ns = tick.stamp_ns if t0_ns is None else t0_ns
            run_s = (tick.stamp_ns - t0_ns) * 1e-9
            if self.stop_odom_after_s is not None and run_s >= self.stop_odom_after_s:
                return
            c, s = math.cos(tick.theta_rad), math.sin(tick.theta_rad)
            px = tick.x_m + self.pose_offset_m * c
            if self.nan_after_s is not None and run_s >= self.nan_after_s:
                px = math.nan
            py = tick.y_m + self.pose_offset_m * s
            link.publish_odom(px, py, tick.theta_rad, tick.v_mps, tick.yaw_rate_radps, realtime_ns())
            last_rear_axle = [tick.x_m, tick.y_m, tick.theta_rad]

        drive_plant(sim, "ros2_car", latest_command, publish)
        report = dict(sim.report(monotonic_ns(), 0))
        report.update(link.report())
        report.update(
            pose_point=self.pose_point, pose_offset_m=self.pose_offset_m, odom_qos=self.odom_qos, domain_id=self.domain_id,
            last_rear_axle=last_rear_axle,
        )
        print(
            f"ros2_car: {report['odom_published']} odometry published ({report['states_published']} states), "
            f"{report['drives_received']} drives received, {report['watchdog_episodes']} watchdog episode(s); "
            f"period median {report['period_us_median']:.0f} us, jitter p99 {report['jitter_us_p99']:.0f} us, "
            f"max {report['jitter_us_max']:.0f} us",
            file=sys.stderr,
            flush=True,
        )
        return report


# ---- the latency probe -------------------------------------------------------------------------


def latency_probe(
    rate_hz: float,
    duration_s: float,
    odom_topic: str = "/ego_racecar/odom",
    drive_topic: str = "/drive",
    domain_id: int = 0,
    odom_reliable: bool = True,
    grace_s: float = 0.2,
) -> dict:
    """Publish odometry at ``rate_hz`` for ``duration_s`` (publication ``i`` from 1 has
    ``pose.position.x = i``, y 0, yaw 0, twist zero, a fresh stamp) and time the drives that
    answer (``i = round(drive.speed)``; speed 0, a watchdog's, answers none): receive minus publish time, ``CLOCK_MONOTONIC``. Drives
    are waited for ``grace_s`` after the last publication. Returns ``latencies_us`` (one per
    matched drive, in arrival order), their ``latency_us_median`` / ``_p99`` / ``_max``,
    ``odom_published``, ``drives_received``, ``drives_unmatched`` (no such publication) and the
    run's settings. Stops early on SIGINT / SIGTERM."""
    from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
    from kfc import quantile  # the project's nearest rank
    from kfc.bridge import StopOnSignal

    link = Ros2Link(domain_id, odom_topic, drive_topic, odom_reliable)
    waitset = WaitSet(link.participant)
    waitset.attach(ReadCondition(link.reader, SampleState.Any | ViewState.Any | InstanceState.Any))
    period_ns = round(1e9 / rate_hz)
    sent_ns: List[int] = []
    latencies_us: List[float] = []
    unmatched = 0
    print(
        f"ros2_car: latency probe, odometry {dds_topic(odom_topic)} at {rate_hz:g} Hz for {duration_s:g} s, "
        f"drive {dds_topic(drive_topic)}, domain {domain_id}",
        file=sys.stderr,
        flush=True,
    )
    start_ns = monotonic_ns()
    end_ns = start_ns + round(duration_s * 1e9)
    with StopOnSignal() as stop:
        next_ns = start_ns
        while not stop.set:
            now = monotonic_ns()
            if now >= next_ns and next_ns < end_ns:
                i = len(sent_ns) + 1
                sent_ns.append(monotonic_ns())
                link.publish_odom(float(i), 0.0, 0.0, 0.0, 0.0, realtime_ns())
                next_ns = start_ns + i * period_ns
                continue
            if next_ns >= end_ns and now >= end_ns + round(grace_s * 1e9):
                break
            waitset.wait(max(0, (next_ns if next_ns < end_ns else end_ns + round(grace_s * 1e9)) - now))
            drives = link.take_drives()
            rx_ns = link.drive_log[-1][0] if drives else 0  # when this batch was taken
            for d in drives:
                i = round(d.drive.speed) if math.isfinite(d.drive.speed) else -1
                if 1 <= i <= len(sent_ns):
                    latencies_us.append((rx_ns - sent_ns[i - 1]) * 1e-3)
                else:
                    unmatched += 1
    s = sorted(latencies_us)
    report = {
        "mode": "latency_probe",
        "rate_hz": rate_hz,
        "duration_s": duration_s,
        "odom_topic": odom_topic,
        "drive_topic": drive_topic,
        "odom_published": link.odom_published,
        "drives_received": link.drives_received,
        "drives_unmatched": unmatched,
        "latency_us_median": quantile(s, 0.5) if s else math.nan,
        "latency_us_p99": quantile(s, 0.99) if s else math.nan,
        "latency_us_max": s[-1] if s else math.nan,
        "latencies_us": latencies_us,
    }
    print(
        f"ros2_car: latency probe: {report['odom_published']} odometry published, {report['drives_received']} drives "
        f"received; latency median {report['latency_us_median']:.0f} us, p99 {report['latency_us_p99']:.0f} us, "
        f"max {report['latency_us_max']:.0f} us",
        file=sys.stderr,
        flush=True,
    )
    return report


# ---- command line ------------------------------------------------------------------------------


def main(argv: Optional[list] = None) -> int:
    """``python examples/ros2_car.py [--config FILE] [--duration S] [--start-t S] [--rate-hz HZ]
    [--odom-topic T] [--drive-topic T] [--domain-id N] [--pose-point rear_axle|cg|M]
    [--odom-qos reliable|best_effort] [--stop-odom-after S] [--nan-after S] [--latency-probe]
    [--report-json FILE]``. Exit status 0, or 1 for a bad car file."""
    ap = argparse.ArgumentParser(
        prog="ros2_car.py",
        description="The project's dynamic plant as a ROS 2 car (Odometry out, AckermannDriveStamped in) on Cyclone DDS, "
        "like the F1tenth gym's ROS 2 wrapper",
    )
    ap.add_argument("--config", metavar="FILE", help="the car's TOML ([vehicle], [trajectory] for the start, [transport])")
    ap.add_argument("--duration", type=float, metavar="S", help="exit after this many seconds (probe: default 10)")
    ap.add_argument("--start-t", type=float, default=0.0, metavar="S", help="start where the reference is at S (default 0)")
    ap.add_argument(
        "--rate-hz", type=float, metavar="HZ", help="odometry rate, overrides [transport] state_rate_hz (probe: default 100)"
    )
    ap.add_argument("--odom-topic", default="/ego_racecar/odom", help="odometry topic (default /ego_racecar/odom)")
    ap.add_argument("--drive-topic", default="/drive", help="drive topic (default /drive)")
    ap.add_argument(
        "--twist-topic", metavar="T",
        help="publish the twist as an Odometry on T (a real car's /odom) and none with the pose (a particle filter's)",
    )
    ap.add_argument("--domain-id", type=int, default=0, metavar="N", help="DDS domain, ROS_DOMAIN_ID (default 0)")
    ap.add_argument(
        "--pose-point", default="rear_axle", metavar="rear_axle|cg|M",
        help="the odometry's position: rear axle (default), centre of gravity ([vehicle] lr_m ahead) or M metres ahead",
    )
    ap.add_argument(
        "--odom-qos", choices=("reliable", "best_effort"), default="reliable", help="odometry writer reliability"
    )
    ap.add_argument(
        "--stop-odom-after", type=float, metavar="S", help="fault: stop the odometry after S s (the plant runs on)"
    )
    ap.add_argument("--nan-after", type=float, metavar="S", help="fault: odometry x NaN after S s")
    ap.add_argument(
        "--latency-probe", action="store_true", help="no plant: odometry x = index, time the drives echoing it in speed"
    )
    ap.add_argument("--report-json", metavar="FILE", help="write the report as JSON")
    args = ap.parse_args(argv)
    if args.pose_point not in ("rear_axle", "cg"):
        try:
            float(args.pose_point)
        except ValueError:
            ap.error(f"--pose-point {args.pose_point!r}: rear_axle, cg or a number of metres")
    if args.latency_probe:
        report = latency_probe(
            args.rate_hz or 100.0, args.duration or 10.0, args.odom_topic, args.drive_topic, args.domain_id,
            args.odom_qos == "reliable",
        )
    else:
        import kfc

        try:
            car = Ros2Car(
                args.config,
                start_t_s=args.start_t,
                duration_s=args.duration,
                rate_hz=args.rate_hz,
                odom_topic=args.odom_topic,
                drive_topic=args.drive_topic,
                domain_id=args.domain_id,
                pose_point=args.pose_point,
                odom_reliable=args.odom_qos == "reliable",
                stop_odom_after_s=args.stop_odom_after,
                nan_after_s=args.nan_after,
                twist_topic=args.twist_topic,
            )
        except (kfc.KfcError, ValueError, OSError) as e:
            print(f"ros2_car: error: {e}", file=sys.stderr)
            return 1
        report = car.run()
    if args.report_json:
        with open(args.report_json, "w") as f:
            json.dump(report, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
