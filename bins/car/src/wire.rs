//! The two messages between the control loop and the car's bridge, as they lie in shared memory.
//!
//! Both are `#[repr(C)]`, little-endian on every target we run on, with only fixed-size fields
//! (no padding, no pointers), so a bridge written in C, C++ or Python (iceoryx2 has bindings for
//! each) reads and writes them byte for byte. The iceoryx2 type names are fixed
//! (`kfc::StateMsg`, `kfc::CommandMsg`): a bridge must register its payload type under the same
//! name, size (72 / 48 bytes) and alignment (8).
//!
//! `StateMsg` (bridge → loop, service `<prefix>/state`), 72 bytes:
//!
//! | offset | type | field | meaning |
//! | --- | --- | --- | --- |
//! | 0 | u32 | `version` | [`WIRE_VERSION`]; the loop rejects other values |
//! | 4 | u32 | `flags` | bit 0: `yaw_rate_radps` valid; bit 1: `steer_rad` valid |
//! | 8 | u64 | `seq` | increments by one per message (gaps = lost messages) |
//! | 16 | u64 | `stamp_ns` | when the state was measured, `CLOCK_MONOTONIC` ns of this machine |
//! | 24 | f64 | `x_m` | rear-axle x, m |
//! | 32 | f64 | `y_m` | rear-axle y, m |
//! | 40 | f64 | `theta_rad` | heading, rad |
//! | 48 | f64 | `v_mps` | forward speed of the rear axle, m/s |
//! | 56 | f64 | `yaw_rate_radps` | yaw rate, rad/s (if flag bit 0) |
//! | 64 | f64 | `steer_rad` | measured steering angle, rad (if flag bit 1) |
//!
//! `CommandMsg` (loop → bridge, service `<prefix>/command`), 48 bytes:
//!
//! | offset | type | field | meaning |
//! | --- | --- | --- | --- |
//! | 0 | u32 | `version` | [`WIRE_VERSION`] |
//! | 4 | u32 | `mode` | 0 drive, 1 brake, 2 idle ([`kfc_core::DriveMode`]); anything else: brake |
//! | 8 | u64 | `seq` | increments by one per command |
//! | 16 | u64 | `stamp_ns` | when the loop sent it, `CLOCK_MONOTONIC` ns |
//! | 24 | f64 | `speed_mps` | speed set point, m/s (ignored on brake) |
//! | 32 | f64 | `steer_rad` | steering angle set point, rad, positive left |
//! | 40 | f64 | `accel_mps2` | the acceleration the controller planned with (informative) |
//!
//! A bridge must brake on its own when commands stop (the simulated bridge: after 100 ms).

use iceoryx2::prelude::ZeroCopySend;
use kfc_core::{Command, DriveMode, State};

/// Version of the wire format; bumped on any change of the layout.
pub const WIRE_VERSION: u32 = 1;

/// Flag of [`StateMsg::flags`]: `yaw_rate_radps` holds a measurement.
pub const STATE_HAS_YAW_RATE: u32 = 1;
/// Flag of [`StateMsg::flags`]: `steer_rad` holds a measurement.
pub const STATE_HAS_STEER: u32 = 2;

/// The car's state, from the bridge to the loop. Layout in the module doc.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("kfc::StateMsg")]
pub struct StateMsg {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// [`STATE_HAS_YAW_RATE`] | [`STATE_HAS_STEER`].
    pub flags: u32,
    /// Sequence number.
    pub seq: u64,
    /// Measurement time, `CLOCK_MONOTONIC` ns.
    pub stamp_ns: u64,
    /// Rear-axle x, m.
    pub x_m: f64,
    /// Rear-axle y, m.
    pub y_m: f64,
    /// Heading, rad.
    pub theta_rad: f64,
    /// Forward speed, m/s.
    pub v_mps: f64,
    /// Yaw rate, rad/s (valid with [`STATE_HAS_YAW_RATE`]).
    pub yaw_rate_radps: f64,
    /// Steering angle, rad (valid with [`STATE_HAS_STEER`]).
    pub steer_rad: f64,
}

/// The set points, from the loop to the bridge. Layout in the module doc.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("kfc::CommandMsg")]
pub struct CommandMsg {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// 0 drive, 1 brake, 2 idle.
    pub mode: u32,
    /// Sequence number.
    pub seq: u64,
    /// Send time, `CLOCK_MONOTONIC` ns.
    pub stamp_ns: u64,
    /// Speed set point, m/s.
    pub speed_mps: f64,
    /// Steering set point, rad.
    pub steer_rad: f64,
    /// Planned acceleration, m/s².
    pub accel_mps2: f64,
}

const _: () = {
    assert!(size_of::<StateMsg>() == 72 && align_of::<StateMsg>() == 8);
    assert!(core::mem::offset_of!(StateMsg, seq) == 8);
    assert!(core::mem::offset_of!(StateMsg, stamp_ns) == 16);
    assert!(core::mem::offset_of!(StateMsg, x_m) == 24);
    assert!(core::mem::offset_of!(StateMsg, steer_rad) == 64);
    assert!(size_of::<CommandMsg>() == 48 && align_of::<CommandMsg>() == 8);
    assert!(core::mem::offset_of!(CommandMsg, mode) == 4);
    assert!(core::mem::offset_of!(CommandMsg, speed_mps) == 24);
    assert!(core::mem::offset_of!(CommandMsg, accel_mps2) == 40);
};

impl StateMsg {
    /// The rear-axle state `[x, y, θ, v]`.
    pub fn state(&self) -> State {
        State { x_m: self.x_m, y_m: self.y_m, theta_rad: self.theta_rad, v_mps: self.v_mps }
    }

    /// Yaw rate, if measured.
    pub fn yaw_rate(&self) -> Option<f64> {
        (self.flags & STATE_HAS_YAW_RATE != 0).then_some(self.yaw_rate_radps)
    }

    /// Steering angle, if measured.
    pub fn steer(&self) -> Option<f64> {
        (self.flags & STATE_HAS_STEER != 0).then_some(self.steer_rad)
    }
}

impl CommandMsg {
    /// The message for `command`.
    pub fn new(command: &Command, seq: u64, stamp_ns: u64) -> Self {
        Self {
            version: WIRE_VERSION,
            mode: command.mode as u32,
            seq,
            stamp_ns,
            speed_mps: command.speed_mps,
            steer_rad: command.steer_rad,
            accel_mps2: command.accel_mps2,
        }
    }

    /// The command it carries; an unknown mode, a wrong version or a non-finite number reads as
    /// brake (steering kept when finite).
    pub fn command(&self) -> Command {
        let mode = match self.mode {
            0 => DriveMode::Drive,
            2 => DriveMode::Idle,
            _ => DriveMode::Brake,
        };
        let c = Command { speed_mps: self.speed_mps, steer_rad: self.steer_rad, accel_mps2: self.accel_mps2, mode };
        if self.version != WIRE_VERSION || !c.is_finite() {
            return Command::brake(if self.steer_rad.is_finite() { self.steer_rad } else { 0.0 });
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_round_trip_and_bad_ones_read_as_brake() {
        let c = Command { speed_mps: 2.0, steer_rad: 0.1, accel_mps2: 0.5, mode: DriveMode::Drive };
        assert_eq!(CommandMsg::new(&c, 3, 4).command(), c);
        let bad_mode = CommandMsg { mode: 7, ..CommandMsg::new(&c, 3, 4) };
        assert_eq!(bad_mode.command().mode, DriveMode::Brake);
        let nan = CommandMsg { speed_mps: f64::NAN, ..CommandMsg::new(&c, 3, 4) };
        assert_eq!(nan.command(), Command::brake(0.1));
        let old = CommandMsg { version: 0, ..CommandMsg::new(&c, 3, 4) };
        assert_eq!(old.command().mode, DriveMode::Brake);
    }

    #[test]
    fn type_names_are_fixed_for_bridges_in_other_languages() {
        // SAFETY-free: `type_name` is an unsafe trait fn only because implementors must be honest.
        #[allow(unsafe_code)]
        let (s, c) = unsafe { (StateMsg::type_name(), CommandMsg::type_name()) };
        assert_eq!((s, c), ("kfc::StateMsg", "kfc::CommandMsg"));
    }
}
