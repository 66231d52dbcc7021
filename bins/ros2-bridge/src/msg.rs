//! The ROS 2 messages the bridge reads and writes, field for field as their `.msg` definitions
//! give them, serialised as ROS 2 does: plain CDR (XCDR1), each struct its fields in order, a
//! string a `u32` length (with the NUL) then its bytes and a NUL, a fixed array its elements.
//!
//! | ROS 2 type | DDS type name |
//! | --- | --- |
//! | `nav_msgs/msg/Odometry` | `nav_msgs::msg::dds_::Odometry_` |
//! | `ackermann_msgs/msg/AckermannDriveStamped` | `ackermann_msgs::msg::dds_::AckermannDriveStamped_` |
//!
//! A ROS 2 topic `/name` is the DDS topic `rt/name` ([`kfc_stack::car_config::dds_topic_name`]).

use serde::de::{SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// DDS type name of `nav_msgs/msg/Odometry`.
pub const ODOMETRY_TYPE: &str = "nav_msgs::msg::dds_::Odometry_";
/// DDS type name of `ackermann_msgs/msg/AckermannDriveStamped`.
pub const DRIVE_TYPE: &str = "ackermann_msgs::msg::dds_::AckermannDriveStamped_";

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the Unix epoch of the sender's
/// clock (its wall clock, unless it runs on simulated time).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0..1e9.
    pub nanosec: u32,
}

impl Time {
    /// The time of `ns` since the epoch.
    pub fn from_ns(ns: u64) -> Self {
        Self { sec: (ns / 1_000_000_000) as i32, nanosec: (ns % 1_000_000_000) as u32 }
    }

    /// Nanoseconds since the epoch; `None` for the zero stamp (not set by the sender), a
    /// negative second or nanoseconds beyond a second.
    pub fn ns(&self) -> Option<u64> {
        let valid = self.sec >= 0 && self.nanosec < 1_000_000_000 && (self.sec, self.nanosec) != (0, 0);
        valid.then(|| self.sec as u64 * 1_000_000_000 + u64::from(self.nanosec))
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was measured, the sender's clock.
    pub stamp: Time,
    /// The frame the data is in.
    pub frame_id: String,
}

/// `geometry_msgs/msg/Point`, m.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

impl Quaternion {
    /// The rotation by `yaw` about z.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self { x: 0.0, y: 0.0, z: s, w: c }
    }

    /// Its norm.
    pub fn norm(&self) -> f64 {
        (self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w).sqrt()
    }

    /// The yaw (rotation about z, of the ZYX Euler angles), rad in (−π, π]; any norm.
    pub fn yaw(&self) -> f64 {
        let Self { x, y, z, w } = *self;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position, m.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// A row-major 6×6 covariance (`float64[36]`): 36 doubles, no length on the wire.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Self([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("36 doubles")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Covariance, A::Error> {
                let mut out = [0.0; 36];
                for (i, v) in out.iter_mut().enumerate() {
                    *v = seq.next_element()?.ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(out))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Its covariance (x, y, z, rotation about x, y, z).
    pub covariance: Covariance,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Its covariance.
    pub covariance: Covariance,
}

/// `nav_msgs/msg/Odometry`: the pose in `header.frame_id`, the twist in `child_frame_id` (the
/// car's own frame: `linear.x` its forward speed, `angular.z` its yaw rate).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp and the pose's frame.
    pub header: Header,
    /// The twist's frame.
    pub child_frame_id: String,
    /// The pose.
    pub pose: PoseWithCovariance,
    /// The twist.
    pub twist: TwistWithCovariance,
}

/// `ackermann_msgs/msg/AckermannDrive`. A zero `steering_angle_velocity`, `acceleration` or
/// `jerk` means "as fast as possible" (the message's own definition).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AckermannDrive {
    /// Steering angle, rad, positive left.
    pub steering_angle: f32,
    /// Steering angle velocity, rad/s.
    pub steering_angle_velocity: f32,
    /// Forward speed, m/s.
    pub speed: f32,
    /// Acceleration, m/s².
    pub acceleration: f32,
    /// Jerk, m/s³.
    pub jerk: f32,
}

/// `ackermann_msgs/msg/AckermannDriveStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AckermannDriveStamped {
    /// When it was sent (the bridge's wall clock) and its frame.
    pub header: Header,
    /// The set points.
    pub drive: AckermannDrive,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustdds::serialization::{CDRDeserializerAdapter, CDRSerializerAdapter};
    use rustdds::{RepresentationIdentifier, no_key::DeserializerAdapter, no_key::SerializerAdapter};

    fn bytes<T: Serialize>(v: &T) -> Vec<u8> {
        CDRSerializerAdapter::<T>::to_bytes(v).unwrap().to_vec()
    }

    #[test]
    fn a_drive_message_has_the_cdr_layout_of_its_msg_definition() {
        let m = AckermannDriveStamped {
            header: Header { stamp: Time { sec: 7, nanosec: 9 }, frame_id: "ab".into() },
            drive: AckermannDrive { steering_angle: 0.25, speed: 2.0, ..AckermannDrive::default() },
        };
        let b = bytes(&m);
        let mut want = Vec::new();
        want.extend(7i32.to_le_bytes());
        want.extend(9u32.to_le_bytes());
        want.extend(3u32.to_le_bytes()); // "ab" and its NUL
        want.extend(b"ab\0\0"); // padded to the next f32's 4-byte alignment
        for v in [0.25f32, 0.0, 2.0, 0.0, 0.0] {
            want.extend(v.to_le_bytes());
        }
        assert_eq!(b, want);
        let back: AckermannDriveStamped =
            CDRDeserializerAdapter::from_bytes(&b, RepresentationIdentifier::CDR_LE).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn an_odometry_message_has_the_cdr_layout_of_its_msg_definition() {
        let mut m = Odometry {
            header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "map".into() },
            child_frame_id: "base_link".into(),
            ..Odometry::default()
        };
        m.pose.pose.position = Point { x: 1.5, y: -2.0, z: 0.0 };
        m.pose.pose.orientation = Quaternion::from_yaw(0.5);
        m.pose.covariance.0[35] = 0.01;
        m.twist.twist.linear.x = 3.0;
        m.twist.twist.angular.z = 0.2;
        let b = bytes(&m);
        // header: 8 + 4 + "map\0" = 16; child_frame_id: 4 + "base_link\0" (10) = 30, padded to 32
        // for the doubles; pose 7 doubles, covariance 36; twist 6, covariance 36.
        assert_eq!(b.len(), 16 + 16 + 8 * (7 + 36 + 6 + 36));
        let f64_at = |off: usize| f64::from_le_bytes(b[off..off + 8].try_into().unwrap());
        assert_eq!(f64_at(32), 1.5, "pose.pose.position.x after the two strings");
        assert_eq!(f64_at(32 + 8 * 6), (0.25f64).cos(), "orientation.w");
        assert_eq!(f64_at(32 + 8 * (7 + 35)), 0.01, "pose covariance[35]");
        assert_eq!(f64_at(32 + 8 * (7 + 36)), 3.0, "twist.linear.x");
        assert_eq!(f64_at(32 + 8 * (7 + 36 + 5)), 0.2, "twist.angular.z");
        let back: Odometry = CDRDeserializerAdapter::from_bytes(&b, RepresentationIdentifier::CDR_LE).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn stamps_and_quaternions_convert() {
        assert_eq!(Time::from_ns(1_700_000_000_123_456_789).ns(), Some(1_700_000_000_123_456_789));
        assert_eq!(Time::default().ns(), None, "the zero stamp is unset");
        assert_eq!(Time { sec: -1, nanosec: 0 }.ns(), None);
        assert_eq!(Time { sec: 1, nanosec: 1_000_000_000 }.ns(), None);
        for yaw in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let q = Quaternion::from_yaw(yaw);
            assert!((q.yaw() - yaw).abs() < 1e-12 && (q.norm() - 1.0).abs() < 1e-12);
        }
    }
}
