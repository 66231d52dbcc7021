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

``python -m kfc.bridge`` (:func:`serve`) is this wire around ``kfc.BridgeSim``, the Rust part:
the car's TOML file read and validated as kfc-car reads it, its reference, the plant, the
watchdog, the pacing grid and the report; nothing of that is restated here.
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
    "StopOnSignal",
    "drive_plant",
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
        self._send(msg)
        return self._seq

    def _send(self, msg: StateMsg) -> None:
        """Write ``msg`` as it is into a loaned shared-memory sample and send it."""
        try:
            self._publisher.loan_uninit().write_payload(msg).send()
        except Exception as e:
            raise BridgeError(f"kfc.bridge: publishing {self.prefix}/state: {e!r}") from e
        self.stats["published"] += 1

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


class StopOnSignal:
    """``with StopOnSignal() as stop:`` ... ``stop.set`` turns true on SIGINT or SIGTERM; the
    previous handlers are restored on leaving."""

    def __init__(self) -> None:
        self.set = False

    def __enter__(self) -> "StopOnSignal":
        import signal

        self._old = [(s, signal.signal(s, self._on_signal)) for s in (signal.SIGINT, signal.SIGTERM)]
        return self

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.set = True

    def __exit__(self, *exc: Any) -> None:
        import signal

        for s, h in self._old:
            signal.signal(s, h)


def drive_plant(
    sim: Any,
    name: str,
    latest_command: Any,
    publish: Any,
    on_braking: Optional[Any] = None,
) -> None:
    """Step ``sim`` (a ``kfc.BridgeSim``) on its 1 ms grid of absolute deadlines until its
    duration is over or SIGINT / SIGTERM: each step takes ``latest_command()`` (the newest
    command object, or ``None``), prints the watchdog's notices on stderr as ``<name>: ...``,
    calls ``on_braking()`` while the car brakes (a place to clean up a dead loop) and
    ``publish(tick)`` when a state is due. The loop of ``python -m kfc.bridge`` and of any other
    transport in front of the same simulated car."""
    with StopOnSignal() as stop:
        while not stop.set:
            wait_ns = sim.deadline_ns - monotonic_ns()
            if wait_ns > 0:
                time.sleep(wait_ns * 1e-9)
            tick = sim.step(monotonic_ns(), latest_command())
            if tick.notice is not None:
                print(f"{name}: {tick.notice}", file=sys.stderr, flush=True)
            if tick.braking and on_braking is not None:
                on_braking()
            if tick.publish:
                publish(tick)
            if tick.done:
                break


def serve(
    config: Optional[str] = None, prefix: Optional[str] = None, duration_s: Optional[float] = None, start_t_s: float = 0.0
) -> dict:
    """Run the project's dynamic plant behind a :class:`Bridge`: ``kfc.BridgeSim`` (Rust) reads
    and validates the car's TOML file ``config`` (``None``: the defaults) as kfc-car does, plans
    its reference, places the car where the reference is at ``start_t_s`` (at rest or at its
    speed, ``[trajectory] start``), steps the plant in 1 ms steps on absolute deadlines, says
    when to publish the state (every ``1 / [transport] state_rate_hz``) and brakes by itself
    when no command came for ``[transport] command_timeout_s``; this loop only sleeps, moves
    the messages and prints. Stops after ``duration_s`` (or on SIGINT / SIGTERM) and returns its
    report: steps, states published, commands received, watchdog episodes and the publication
    period's jitter (``period_us_*``, the interval between publications; ``jitter_us_*``, its
    distance from the nominal period; quantiles by nearest rank, :func:`kfc.quantile`). A bad
    file raises :class:`kfc.SettingsError` naming ``file:line``, the section and the field."""
    from ._kfc import BridgeSim

    sim = BridgeSim(config, prefix, start_t_s, duration_s)
    bridge = Bridge(sim.prefix, "kfc-bridge-py")
    x, y, _, _ = sim.start
    print(
        f"kfc.bridge: dynamic car at ({x:.2f}, {y:.2f}), services {sim.prefix}/state and {sim.prefix}/command, "
        f"watchdog {sim.command_timeout_s * 1e3:.0f} ms",
        file=sys.stderr,
        flush=True,
    )
    flags = STATE_HAS_YAW_RATE | STATE_HAS_STEER

    def publish(tick: Any) -> None:
        bridge._send(
            StateMsg(
                version=WIRE_VERSION,
                flags=flags,
                seq=tick.seq,
                stamp_ns=tick.stamp_ns,
                x_m=tick.x_m,
                y_m=tick.y_m,
                theta_rad=tick.theta_rad,
                v_mps=tick.v_mps,
                yaw_rate_radps=tick.yaw_rate_radps,
                steer_rad=tick.steer_rad,
            )
        )

    drive_plant(sim, "kfc.bridge", bridge.latest_command, publish, bridge.cleanup_dead_nodes)
    report = sim.report(monotonic_ns(), bridge.stats["bad_version"])
    print(
        f"kfc.bridge: {report['states_published']} states published, {report['commands_received']} commands "
        f"received, {report['watchdog_episodes']} watchdog episode(s); state period median "
        f"{report['period_us_median']:.0f} us, jitter p99 {report['jitter_us_p99']:.0f} us, max "
        f"{report['jitter_us_max']:.0f} us",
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
        report = serve(args.config, args.prefix, args.duration, args.start_t)
    except KfcError as e:
        print(f"kfc.bridge: error: {e}", file=sys.stderr)
        return 1
    if args.report_json:
        with open(args.report_json, "w") as f:
            json.dump(report, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
