"""The car's side of kfc-car's shared-memory link, in Python: connect kfc-car to your own
simulator, a ROS 2 node or a real car, and ``python -m kfc.bridge --config car.toml``, the
project's dynamic plant behind that link (the Python twin of ``kfc-bridge-sim``).

The messages are the README's "Wire format", byte for byte: ``#[repr(C)]`` little-endian
structures of 72 (``kfc::StateMsg``) and 48 bytes (``kfc::CommandMsg``), 8-byte aligned, on the
iceoryx2 publish-subscribe services ``<prefix>/state`` and ``<prefix>/command`` (history 0,
subscriber buffer 1, at most 2 publishers, 4 subscribers, 8 nodes), stamps ``CLOCK_MONOTONIC``
ns, ``version`` 1. It needs the ``iceoryx2`` package of the Rust crate's version (0.10.0:
``pip install .[bridge]``)::

    from kfc.bridge import Bridge
    bridge = Bridge("kfc")                       # services kfc/state and kfc/command
    bridge.publish_state(x_m, y_m, theta_rad, v_mps, yaw_rate_radps=r, steer_rad=delta)
    cmd = bridge.latest_command()                # newest Command since the last call, or None

The state is the rear axle's (``kfc.rear_axle_state`` turns a centre-of-gravity state into it). A
bridge must brake by itself when commands stop (``Bridge.command_age_s``).
"""

from __future__ import annotations

import ctypes
import sys
import dataclasses
import time
from typing import Any, Optional

from ._kfc import KfcError

__all__ = [
    "WIRE_VERSION",
    "STATE_HAS_YAW_RATE",
    "STATE_HAS_STEER",
    "StateMsg",
    "CommandMsg",
    "Command",
    "Bridge",
    "BridgeError",
]

#: Version of the wire format (``version`` of both messages).
WIRE_VERSION = 1
#: ``StateMsg.flags`` bit: ``yaw_rate_radps`` holds a measurement.
STATE_HAS_YAW_RATE = 1
#: ``StateMsg.flags`` bit: ``steer_rad`` holds a measurement.
STATE_HAS_STEER = 2
#: ``CommandMsg.mode`` values.
MODES = {0: "drive", 1: "brake", 2: "idle"}


class BridgeError(KfcError):
    """The shared-memory link failed (iceoryx2 missing, a service that cannot be opened, a
    sample that cannot be loaned or sent); the message says which and why."""


class StateMsg(ctypes.LittleEndianStructure):
    """``kfc::StateMsg``, bridge to loop, 72 bytes (offsets in the README's "Wire format")."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("x_m", ctypes.c_double),
        ("y_m", ctypes.c_double),
        ("theta_rad", ctypes.c_double),
        ("v_mps", ctypes.c_double),
        ("yaw_rate_radps", ctypes.c_double),
        ("steer_rad", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, the Rust side's ``#[type_name]``."""
        return "kfc::StateMsg"


class CommandMsg(ctypes.LittleEndianStructure):
    """``kfc::CommandMsg``, loop to bridge, 48 bytes."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("speed_mps", ctypes.c_double),
        ("steer_rad", ctypes.c_double),
        ("accel_mps2", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, the Rust side's ``#[type_name]``."""
        return "kfc::CommandMsg"


assert ctypes.sizeof(StateMsg) == 72 and ctypes.alignment(StateMsg) == 8
assert ctypes.sizeof(CommandMsg) == 48 and ctypes.alignment(CommandMsg) == 8
assert StateMsg.steer_rad.offset == 64 and CommandMsg.accel_mps2.offset == 40


@dataclasses.dataclass(frozen=True)
class Command:
    """A command from the loop: set points (``speed_mps``, ``steer_rad`` positive left), the
    planned ``accel_mps2`` (informative), ``mode`` (``"drive"``, ``"brake"`` or ``"idle"``; an
    unknown mode or a non-finite number reads as ``"brake"``, as in the Rust bridge), the loop's
    ``seq`` and ``stamp_ns``."""

    mode: str
    speed_mps: float
    steer_rad: float
    accel_mps2: float
    seq: int
    stamp_ns: int

    @staticmethod
    def from_msg(m: CommandMsg) -> "Command":
        """The command a message carries (the Rust side's ``CommandMsg::command``)."""
        values = (m.speed_mps, m.steer_rad, m.accel_mps2)
        finite = all(v == v and abs(v) != float("inf") for v in values)
        mode = MODES.get(m.mode, "brake") if finite else "brake"
        steer = m.steer_rad if m.steer_rad == m.steer_rad and abs(m.steer_rad) != float("inf") else 0.0
        if mode == "brake":
            return Command("brake", 0.0, steer, 0.0, m.seq, m.stamp_ns)
        return Command(mode, m.speed_mps, m.steer_rad, m.accel_mps2, m.seq, m.stamp_ns)


def monotonic_ns() -> int:
    """``CLOCK_MONOTONIC`` now, ns (the clock of the stamps)."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def _iox2() -> Any:
    try:
        import iceoryx2
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise BridgeError("kfc.bridge needs the iceoryx2 package 0.10.0: pip install .[bridge]") from e
    return iceoryx2


def open_service(node: Any, prefix: str, name: str) -> Any:
    """Open (or create) the publish-subscribe service ``<prefix>/<name>`` (``name``: ``"state"``
    or ``"command"``) on an iceoryx2 ``node`` with the loop's settings: its message type, history
    0, subscriber buffer 1, at most 2 publishers, 4 subscribers, 8 nodes."""
    iox2 = _iox2()
    payload = {"state": StateMsg, "command": CommandMsg}[name]
    return (
        node.service_builder(iox2.ServiceName.new(f"{prefix}/{name}"))
        .publish_subscribe(payload)
        .history_size(0)
        .subscriber_max_buffer_size(1)
        .max_publishers(2)
        .max_subscribers(4)
        .max_nodes(8)
        .open_or_create()
    )


class Bridge:
    """The bridge's end of the link on the services ``<prefix>/state`` and ``<prefix>/command``
    (opened or created with the loop's settings). ``node_name`` names the iceoryx2 node.
    Raises :class:`BridgeError` when iceoryx2 cannot open them."""

    def __init__(self, prefix: str = "kfc", node_name: str = "kfc-bridge-py") -> None:
        iox2 = _iox2()
        iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
        self.prefix = prefix
        self._seq = 0
        self._last_rx_ns: Optional[int] = None
        self._last_cleanup_ns = 0
        #: Counters: ``published``, ``received``, ``bad_version``, ``dead_nodes_removed``.
        self.stats = {"published": 0, "received": 0, "bad_version": 0, "dead_nodes_removed": 0}
        try:
            self._node = (
                iox2.NodeBuilder.new()
                .name(iox2.NodeName.new(node_name))
                .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
                .create(iox2.ServiceType.Ipc)
            )
            state = open_service(self._node, prefix, "state")
            command = open_service(self._node, prefix, "command")
            # One bridge per prefix (the loop brakes on two state sources): dead nodes first, so
            # a killed bridge never blocks its restart.
            self._node.try_cleanup_dead_nodes()
            others = state.dynamic_config.number_of_publishers
            if others > 0:
                raise BridgeError(
                    f"kfc.bridge: prefix `{prefix}`: another bridge already publishes on `{prefix}/state` "
                    f"({others} other publisher(s)): stop it, or give this bridge another prefix"
                )
            self._publisher = state.publisher_builder().create()
            self._subscriber = command.subscriber_builder().buffer_size(1).create()
        except BridgeError:
            raise
        except Exception as e:
            raise BridgeError(f"kfc.bridge: cannot open {prefix}/state and {prefix}/command: {e!r}") from e


    def publish_state(
        self,
        x_m: float,
        y_m: float,
        theta_rad: float,
        v_mps: float,
        yaw_rate_radps: Optional[float] = None,
        steer_rad: Optional[float] = None,
        stamp_ns: Optional[int] = None,
    ) -> int:
        """Publish the rear axle's state (``x_m``, ``y_m`` m, heading ``theta_rad`` rad,
        forward speed ``v_mps`` m/s; yaw rate and steering angle when measured, flagged) with
        the next ``seq`` and ``stamp_ns`` (default: now, ``CLOCK_MONOTONIC``); written in place
        into a loaned shared-memory sample. Returns the ``seq``."""
        self._seq += 1
        flags = (STATE_HAS_YAW_RATE if yaw_rate_radps is not None else 0) | (
            STATE_HAS_STEER if steer_rad is not None else 0
        )
        msg = StateMsg(
            version=WIRE_VERSION,
            flags=flags,
            seq=self._seq,
            stamp_ns=monotonic_ns() if stamp_ns is None else stamp_ns,
            x_m=x_m,
            y_m=y_m,
            theta_rad=theta_rad,
            v_mps=v_mps,
            yaw_rate_radps=0.0 if yaw_rate_radps is None else yaw_rate_radps,
            steer_rad=0.0 if steer_rad is None else steer_rad,
        )
        try:
            self._publisher.loan_uninit().write_payload(msg).send()
        except Exception as e:
            raise BridgeError(f"kfc.bridge: publishing {self.prefix}/state: {e!r}") from e
        self.stats["published"] += 1
        return self._seq

    def latest_command(self) -> Optional[Command]:
        """The newest command received since the last call (older ones are dropped, as are
        messages of another wire version), or ``None``."""
        newest = None
        try:
            while True:
                sample = self._subscriber.receive()
                if sample is None:
                    break
                m = sample.payload().contents
                if m.version != WIRE_VERSION:
                    self.stats["bad_version"] += 1
                    continue
                newest = Command.from_msg(m)
        except Exception as e:
            raise BridgeError(f"kfc.bridge: receiving {self.prefix}/command: {e!r}") from e
        if newest is not None:
            self.stats["received"] += 1
            self._last_rx_ns = monotonic_ns()
        return newest

    def command_age_s(self) -> Optional[float]:
        """Seconds since the last command arrived (``None`` before the first): brake when it
        passes your timeout."""
        return None if self._last_rx_ns is None else (monotonic_ns() - self._last_rx_ns) * 1e-9

    def cleanup_dead_nodes(self) -> None:
        """Remove the resources of dead nodes (a killed loop) so that a restarted loop connects
        cleanly; call it while commands are missing (it does the work at most every 20 ms)."""
        now = monotonic_ns()
        if now - self._last_cleanup_ns < 20_000_000:
            return
        self._last_cleanup_ns = now
        try:
            result = self._node.try_cleanup_dead_nodes()
            removed = getattr(result, "cleanups", 0)
            self.stats["dead_nodes_removed"] += int(removed) if isinstance(removed, int) else 0
        except Exception:  # cleanup is best effort, as on the Rust side
            pass


# ---- python -m kfc.bridge: the dynamic plant behind the bridge --------------------------------

STEP_NS = 1_000_000


def _load_config(path: Optional[str]) -> dict:
    if path is None:
        return {}
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        try:
            import tomli as tomllib  # type: ignore[no-redef]
        except ImportError as e:
            raise BridgeError("reading --config needs Python 3.11 (tomllib) or the tomli package") from e
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise BridgeError(f"{path}: {e.strerror}") from e
    except tomllib.TOMLDecodeError as e:
        raise BridgeError(f"{path}: {e}") from e


def _samples(path: str) -> Any:
    import csv

    import numpy as np

    from ._kfc import Trajectory

    with open(path, newline="") as f:
        text = f.read()
    rows = list(csv.reader(text.splitlines(), delimiter=";" if ";" in text.splitlines()[0] else ","))
    header = [h.strip() for h in rows[0]]
    cols = {k: header.index(k) for k in ("t_s", "x_m", "y_m")}
    data = np.array([[float(r[cols[k]]) for k in ("t_s", "x_m", "y_m")] for r in rows[1:] if r], dtype=float)
    return Trajectory.from_samples(data[:, 0], data[:, 1], data[:, 2], name=path)


def reference_of(config: dict) -> Any:
    """The reference of a kfc-car configuration's ``[trajectory]`` (as kfc-car builds it: a
    feasible one with the vehicle's calibrated limit), for the start pose."""
    from . import _kfc

    traj = config.get("trajectory", {})
    vehicle = config.get("vehicle")
    tracks_dir = traj.get("tracks_dir")
    if traj.get("reference"):
        return _samples(traj["reference"])
    kind = traj.get("kind", "infeasible")
    track = traj.get("track", "loop")
    if kind == "raceline":
        return _kfc.Trajectory.raceline(track, traj.get("speed_scale", 1.0), tracks_dir)
    return _kfc.reference(
        track,
        kind,
        float(traj.get("speed_mps", 2.0)),
        plant="dynamic",
        amax=traj.get("a_max_mps2"),
        umin=traj.get("u_min_mps"),
        config=None if vehicle is None else {"vehicle": vehicle},
        tracks_dir=tracks_dir,
    )


def _percentile(sorted_values: list, q: float) -> float:
    if not sorted_values:
        return float("nan")
    i = min(len(sorted_values) - 1, max(0, int(round(q * (len(sorted_values) - 1)))))
    return float(sorted_values[i])


def serve(config: dict, prefix: Optional[str] = None, duration_s: Optional[float] = None, start_t_s: float = 0.0) -> dict:
    """Run the project's dynamic plant (``kfc.Plant("dynamic")`` with the config's
    ``[vehicle]``) behind a :class:`Bridge`: 1 ms plant steps on absolute deadlines, the state
    published every ``1 / [transport] state_rate_hz``, the newest command applied (anything but
    drive brakes), braking by itself when no command came for ``[transport]
    command_timeout_s``; the car starts where the reference is at ``start_t_s``, at rest or at
    its speed (``[trajectory] start``), and does not move before the first command. Stops after
    ``duration_s`` (or on SIGINT / SIGTERM) and returns its report: steps, states published,
    commands received, watchdog episodes and the publication period's jitter (``period_us_*``,
    the interval between publications; ``jitter_us_*``, its distance from the nominal period)."""
    import signal

    from ._kfc import Plant

    transport = config.get("transport", {})
    prefix = prefix or transport.get("prefix", "kfc")
    timeout_ns = int(float(transport.get("command_timeout_s", 0.1)) * 1e9)
    rate_hz = float(transport.get("state_rate_hz", 100.0))
    publish_every = max(1, round(1e9 / rate_hz / STEP_NS))
    ref = reference_of(config)
    first = ref.sample(float(start_t_s))
    start = config.get("trajectory", {}).get("start", "rest")
    v0 = first["speed_mps"] if start == "flying" else 0.0
    vehicle = config.get("vehicle")
    plant = Plant("dynamic", None if vehicle is None else {"vehicle": vehicle})
    plant.reset(first["x_m"], first["y_m"], first["heading_rad"], v0)
    bridge = Bridge(prefix, "kfc-bridge-py")
    print(
        f"kfc.bridge: dynamic car at ({first['x_m']:.2f}, {first['y_m']:.2f}), services {prefix}/state and "
        f"{prefix}/command, watchdog {timeout_ns / 1e6:.0f} ms",
        file=sys.stderr,
        flush=True,
    )
    stop = {"flag": False}

    def on_signal(signum: int, frame: Any) -> None:
        stop["flag"] = True

    old = [signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)]
    applied = ("brake", 0.0, 0.0)
    commanded = watchdog = False
    episodes = 0
    periods: list = []
    last_pub: Optional[int] = None
    t0 = monotonic_ns()
    index = last_index = 0
    next_publish = publish_every
    end_index = None if duration_s is None else int(duration_s * 1e9 / STEP_NS)
    try:
        while not stop["flag"]:
            index += 1
            deadline = t0 + index * STEP_NS
            now = monotonic_ns()
            if deadline > now:
                time.sleep((deadline - now) * 1e-9)
            else:  # late: take the steps missed in one go, on the same grid
                index = max(index, (now - t0) // STEP_NS)
            now = monotonic_ns()
            c = bridge.latest_command()
            if c is not None:
                applied = (c.mode, c.speed_mps, c.steer_rad) if c.mode == "drive" else ("brake", 0.0, c.steer_rad)
                commanded = True
                if watchdog:
                    watchdog = False
                    print("kfc.bridge: commands again: watchdog released", file=sys.stderr, flush=True)
            age = bridge.command_age_s()
            if age is not None and age * 1e9 > timeout_ns:
                if not watchdog:
                    watchdog = True
                    episodes += 1
                    applied = ("brake", 0.0, applied[2])
                    print(f"kfc.bridge: WATCHDOG: no command for {age * 1e3:.1f} ms: braking", file=sys.stderr, flush=True)
                bridge.cleanup_dead_nodes()
            steps = max(1, index - last_index) if commanded else 1
            last_index = index
            if commanded:
                mode, speed, steer = applied
                plant.advance(speed, steer, steps * STEP_NS * 1e-9, mode=mode)
            if index >= next_publish:  # on the publication grid, also after a late wake-up
                next_publish = (index // publish_every + 1) * publish_every
                x, y, theta, v = plant.state()
                stamp = monotonic_ns()
                bridge.publish_state(x, y, theta, v, plant.yaw_rate_radps, plant.steer_rad, stamp)
                if last_pub is not None:
                    periods.append(stamp - last_pub)
                last_pub = stamp
            if end_index is not None and index >= end_index:
                break
    finally:
        for s, h in zip((signal.SIGINT, signal.SIGTERM), old):
            signal.signal(s, h)
    nominal_ns = publish_every * STEP_NS
    p = sorted(periods)
    jitter = sorted(abs(d - nominal_ns) for d in periods)
    report = {
        "prefix": prefix,
        "steps": index,
        "run_s": (monotonic_ns() - t0) * 1e-9,
        "states_published": bridge.stats["published"],
        "commands_received": bridge.stats["received"],
        "bad_version": bridge.stats["bad_version"],
        "watchdog_episodes": episodes,
        "period_nominal_us": nominal_ns / 1e3,
        "period_us_median": _percentile(p, 0.5) / 1e3,
        "period_us_p99": _percentile(p, 0.99) / 1e3,
        "period_us_max": (p[-1] / 1e3) if p else float("nan"),
        "jitter_us_median": _percentile(jitter, 0.5) / 1e3,
        "jitter_us_p99": _percentile(jitter, 0.99) / 1e3,
        "jitter_us_max": (jitter[-1] / 1e3) if jitter else float("nan"),
    }
    print(
        f"kfc.bridge: {report['states_published']} states published, {report['commands_received']} commands "
        f"received, {episodes} watchdog episode(s); state period median {report['period_us_median']:.0f} us, "
        f"jitter p99 {report['jitter_us_p99']:.0f} us, max {report['jitter_us_max']:.0f} us",
        file=sys.stderr,
        flush=True,
    )
    return report


def main(argv: Optional[list] = None) -> int:
    """``python -m kfc.bridge [--config car.toml] [--prefix P] [--duration S] [--start-t S]
    [--report-json FILE]``: the flags of ``kfc-bridge-sim``."""
    import argparse
    import json

    ap = argparse.ArgumentParser(
        prog="python -m kfc.bridge",
        description="The project's dynamic plant behind kfc-car's shared-memory link (the Python twin of kfc-bridge-sim)",
    )
    ap.add_argument("--config", metavar="FILE", help="the kfc-car TOML ([vehicle], [trajectory] for the start, [transport])")
    ap.add_argument("--prefix", help="override [transport] prefix")
    ap.add_argument("--duration", type=float, metavar="S", help="exit after this many seconds")
    ap.add_argument("--start-t", type=float, default=0.0, metavar="S", help="start where the reference is at S (default 0)")
    ap.add_argument("--report-json", metavar="FILE", help="write the report (steps, counts, period jitter) as JSON")
    args = ap.parse_args(argv)
    try:
        report = serve(_load_config(args.config), args.prefix, args.duration, args.start_t)
    except KfcError as e:
        print(f"kfc.bridge: error: {e}", file=sys.stderr)
        return 1
    if args.report_json:
        with open(args.report_json, "w") as f:
            json.dump(report, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
