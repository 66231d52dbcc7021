//! From ROS 2 to the loop's wire and back: the odometry judged and turned into the rear axle's
//! [`StateMsg`], ROS stamps put on the loop's clock, the loop's command turned into a drive
//! message. Pure functions of their inputs (the clocks are arguments), tested here.

use kfc_car::wire::{STATE_HAS_YAW_RATE, StateMsg, WIRE_VERSION};
use kfc_core::{Command, DriveMode};
use serde::Serialize;

use crate::msg::{AckermannDrive, AckermannDriveStamped, Header, Odometry, Time};

const _: () = assert!(Refusal::NoTwist as usize + 1 == Refusal::COUNT, "Refusal::COUNT is the number of reasons");

/// A quaternion further than this from unit norm is refused (a real one is within 1e-6; an
/// all-zero one, the default of an unset message, is 1 away).
pub const QUATERNION_NORM_TOLERANCE: f64 = 0.01;

/// Why an odometry message was not passed on (each counted in the report).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Refusal {
    /// A position, orientation or twist component is NaN or infinite.
    NonFinite,
    /// The orientation is not a unit quaternion.
    BadQuaternion,
    /// `header.frame_id` is not `[ros2] pose_frame`.
    WrongFrame,
    /// `[ros2] twist_topic` is set and has given no twist within `[controller] stale_after_s`.
    NoTwist,
}

impl Refusal {
    /// How many reasons there are (their discriminants are 0 to `COUNT - 1`).
    pub const COUNT: usize = 4;

    /// What the stderr line says.
    pub fn describe(self) -> &'static str {
        match self {
            Self::NonFinite => "a non-finite position, orientation or twist",
            Self::BadQuaternion => "an orientation that is not a unit quaternion",
            Self::WrongFrame => "a header.frame_id other than [ros2] pose_frame",
            Self::NoTwist => "no fresh twist on [ros2] twist_topic",
        }
    }
}

/// A stamp put on the loop's clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mapped {
    /// The stamp on `CLOCK_MONOTONIC`, ns: arrival minus the stamp's age, never after arrival.
    pub stamp_ns: u64,
    /// How old the stamp was on arrival, ns (0 for a future or unset stamp).
    pub age_ns: u64,
    /// The stamp was ahead of this machine's wall clock (the sender's clock is ahead).
    pub future: bool,
    /// The stamp was unset (zero) or invalid: arrival time used.
    pub unstamped: bool,
}

/// Put a ROS stamp (`stamp`, the sender's wall clock) on the loop's monotonic clock: its age is
/// this machine's wall clock at arrival (`wall_now_ns`) minus the stamp, and the monotonic stamp
/// is the arrival (`mono_now_ns`) minus that age. A stamp ahead of the wall clock (a sender
/// whose clock runs ahead) is taken as the arrival time and flagged, so the loop never sees a
/// stamp in its future; an unset stamp is the arrival time too. Wall-clock steps (NTP) move
/// the ages and are caught by the loop's staleness check, as a sender's clock offset is.
pub fn map_stamp(stamp: &Time, wall_now_ns: u64, mono_now_ns: u64) -> Mapped {
    match stamp.ns() {
        None => Mapped { stamp_ns: mono_now_ns, age_ns: 0, future: false, unstamped: true },
        Some(s) if s > wall_now_ns => Mapped { stamp_ns: mono_now_ns, age_ns: 0, future: true, unstamped: false },
        Some(s) => {
            let age_ns = (wall_now_ns - s).min(mono_now_ns);
            Mapped { stamp_ns: mono_now_ns - age_ns, age_ns, future: false, unstamped: false }
        }
    }
}

/// How odometry becomes the loop's state.
#[derive(Clone, Debug, PartialEq)]
pub struct OdomConversion {
    /// The pose point's distance ahead of the rear axle, m (`[ros2] pose_point`).
    pub pose_ahead_m: f64,
    /// The frame the pose must be in; empty: any (`[ros2] pose_frame`).
    pub pose_frame: String,
}

impl OdomConversion {
    /// The rear axle's state of `odom` (its twist from `twist` when given: `[ros2]
    /// twist_topic`), stamped `stamp_ns` (see [`map_stamp`]): the position moved back from the
    /// pose point along the heading, the heading the quaternion's yaw, the speed
    /// `twist.linear.x` (the same at every point of the car's axis: a rigid body's velocity
    /// along its axis does not change along it), the yaw rate `twist.angular.z` (flagged). No
    /// steering angle (Odometry has none). `seq` is left 0 (the link numbers the states).
    ///
    /// # Errors
    /// The [`Refusal`] of a message that must not reach the loop.
    pub fn state(&self, odom: &Odometry, twist: Option<&Odometry>, stamp_ns: u64) -> Result<StateMsg, Refusal> {
        let p = &odom.pose.pose;
        let tw = &twist.unwrap_or(odom).twist.twist;
        let q = &p.orientation;
        let numbers = [p.position.x, p.position.y, q.x, q.y, q.z, q.w, tw.linear.x, tw.angular.z];
        if !numbers.iter().all(|v| v.is_finite()) {
            return Err(Refusal::NonFinite);
        }
        if (q.norm() - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(Refusal::BadQuaternion);
        }
        if !self.pose_frame.is_empty() && odom.header.frame_id != self.pose_frame {
            return Err(Refusal::WrongFrame);
        }
        let theta = q.yaw();
        let (s, c) = theta.sin_cos();
        Ok(StateMsg {
            version: WIRE_VERSION,
            flags: STATE_HAS_YAW_RATE,
            seq: 0,
            stamp_ns,
            x_m: p.position.x - self.pose_ahead_m * c,
            y_m: p.position.y - self.pose_ahead_m * s,
            theta_rad: theta,
            v_mps: tw.linear.x,
            yaw_rate_radps: tw.angular.z,
            steer_rad: 0.0,
        })
    }
}

/// The drive message of the command the bridge applies (the watchdog's, see
/// [`kfc_stack::watchdog::CommandWatch`]): drive gives its speed, anything else speed 0 (the
/// VESC brakes to a stop on a zero speed), both with the command's steering; sent at
/// `wall_now_ns` in `frame_id`. Steering-angle velocity, acceleration and jerk are 0 ("as fast
/// as the car can": the F1tenth stack's `ackermann_to_vesc` reads only speed and steering).
pub fn drive_of(command: &Command, wall_now_ns: u64, frame_id: &str) -> AckermannDriveStamped {
    let speed = if command.mode == DriveMode::Drive { command.speed_mps } else { 0.0 };
    AckermannDriveStamped {
        header: Header { stamp: Time::from_ns(wall_now_ns), frame_id: frame_id.to_owned() },
        drive: AckermannDrive {
            steering_angle: command.steer_rad as f32,
            speed: speed as f32,
            ..AckermannDrive::default()
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Quaternion;

    fn odom(x: f64, y: f64, yaw: f64, v: f64) -> Odometry {
        let mut m = Odometry::default();
        m.header.frame_id = "map".into();
        m.pose.pose.position.x = x;
        m.pose.pose.position.y = y;
        m.pose.pose.orientation = Quaternion::from_yaw(yaw);
        m.twist.twist.linear.x = v;
        m.twist.twist.angular.z = 0.4;
        m
    }

    #[test]
    fn the_pose_point_is_moved_back_to_the_rear_axle_along_the_heading() {
        let c = OdomConversion { pose_ahead_m: 0.5, pose_frame: "map".into() };
        let s = c.state(&odom(1.0, 2.0, std::f64::consts::FRAC_PI_2, 3.0), None, 42).unwrap();
        assert!((s.x_m - 1.0).abs() < 1e-12 && (s.y_m - 1.5).abs() < 1e-12, "{s:?}");
        assert!((s.theta_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!((s.v_mps, s.yaw_rate(), s.steer(), s.stamp_ns), (3.0, Some(0.4), None, 42));
        let rear = OdomConversion { pose_ahead_m: 0.0, ..c };
        assert_eq!(rear.state(&odom(1.0, 2.0, 0.3, 1.0), None, 0).unwrap().x_m, 1.0);
    }

    #[test]
    fn the_twist_comes_from_the_twist_topic_when_given() {
        let c = OdomConversion { pose_ahead_m: 0.0, pose_frame: String::new() };
        let mut twist = odom(0.0, 0.0, 0.0, 4.5);
        twist.header.frame_id = "odom".into();
        twist.twist.twist.angular.z = -0.1;
        let s = c.state(&odom(1.0, 2.0, 0.0, 0.0), Some(&twist), 0).unwrap();
        assert_eq!((s.x_m, s.v_mps, s.yaw_rate_radps), (1.0, 4.5, -0.1));
    }

    #[test]
    fn bad_odometry_is_refused_with_its_reason() {
        let c = OdomConversion { pose_ahead_m: 0.0, pose_frame: "map".into() };
        let mut m = odom(1.0, 2.0, 0.0, 1.0);
        m.pose.pose.position.x = f64::NAN;
        assert_eq!(c.state(&m, None, 0), Err(Refusal::NonFinite));
        let mut m = odom(1.0, 2.0, 0.0, 1.0);
        m.twist.twist.linear.x = f64::INFINITY;
        assert_eq!(c.state(&m, None, 0), Err(Refusal::NonFinite));
        let mut m = odom(1.0, 2.0, 0.0, 1.0);
        m.pose.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 };
        assert_eq!(c.state(&m, None, 0), Err(Refusal::BadQuaternion));
        let mut m = odom(1.0, 2.0, 0.0, 1.0);
        m.header.frame_id = "odom".into();
        assert_eq!(c.state(&m, None, 0), Err(Refusal::WrongFrame));
        let any = OdomConversion { pose_frame: String::new(), ..c };
        assert!(any.state(&m, None, 0).is_ok(), "an empty pose_frame accepts any frame");
    }

    #[test]
    fn stamps_map_onto_the_monotonic_clock_and_never_into_its_future() {
        let wall = 1_700_000_000_000_000_000;
        let mono = 5_000_000_000;
        let m = map_stamp(&Time::from_ns(wall - 3_000_000), wall, mono);
        assert_eq!(m, Mapped { stamp_ns: mono - 3_000_000, age_ns: 3_000_000, future: false, unstamped: false });
        let m = map_stamp(&Time::from_ns(wall + 1_000_000), wall, mono);
        assert_eq!((m.stamp_ns, m.future), (mono, true));
        let m = map_stamp(&Time::default(), wall, mono);
        assert_eq!((m.stamp_ns, m.unstamped), (mono, true));
        let ancient = map_stamp(&Time { sec: 1, nanosec: 0 }, wall, mono);
        assert_eq!(ancient.stamp_ns, 0, "older than the monotonic clock: clamped at 0, stale for the loop");
    }

    #[test]
    fn commands_become_drive_messages() {
        let d = Command { speed_mps: 2.5, steer_rad: -0.2, accel_mps2: 1.0, mode: DriveMode::Drive };
        let m = drive_of(&d, 1_500_000_000, "base_link");
        assert_eq!((m.drive.speed, m.drive.steering_angle, m.drive.acceleration), (2.5, -0.2, 0.0));
        assert_eq!((m.header.stamp, m.header.frame_id.as_str()), (Time { sec: 1, nanosec: 500_000_000 }, "base_link"));
        let b = drive_of(&Command::brake(0.1), 0, "base_link");
        assert_eq!((b.drive.speed, b.drive.steering_angle), (0.0, 0.1));
        let idle = drive_of(&Command { mode: DriveMode::Idle, ..d }, 0, "");
        assert_eq!(idle.drive.speed, 0.0);
    }
}
