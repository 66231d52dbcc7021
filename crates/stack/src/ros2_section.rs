//! `[ros2]` of the car's TOML file: how `kfc-ros2-bridge` joins a ROS 2 graph (topics, frames,
//! QoS, domain) and where the pose it reads lies on the car.
//!
//! ```toml
//! [ros2]
//! # domain_id = 0                   # unset: $ROS_DOMAIN_ID, else 0
//! odom_topic = "/ego_racecar/odom"  # nav_msgs/msg/Odometry: the pose (a real car: "/pf/pose/odom")
//! # twist_topic = "/odom"           # speed and yaw rate from this Odometry's twist instead
//! drive_topic = "/drive"            # ackermann_msgs/msg/AckermannDriveStamped out
//! pose_point = "rear_axle"          # where the pose lies: "rear_axle", "cg" or metres ahead of the rear axle
//! pose_frame = "map"                # odometry in another header.frame_id is refused ("" accepts any)
//! drive_frame = "base_link"         # header.frame_id of /drive
//! odom_reliability = "best_effort"  # or "reliable" (a reliable reader needs a reliable writer)
//! drive_reliability = "reliable"    # ackermann_mux subscribes reliable
//! history_depth = 1                 # keep-last depth of both (only the newest matters)
//! poll_period_s = 0.00025           # how often the bridge looks again for a command not there at its first look, s
//! ```

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Where on the car the received pose lies. The loop's state is the rear axle's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum PosePoint {
    /// The rear axle (F1tenth's `base_link`).
    #[default]
    RearAxle,
    /// The centre of gravity, `[vehicle] lr_m` ahead of the rear axle.
    Cg,
    /// This many metres ahead of the rear axle along the car's axis (negative: behind).
    AheadM(f64),
}

impl Serialize for PosePoint {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::RearAxle => s.serialize_str("rear_axle"),
            Self::Cg => s.serialize_str("cg"),
            Self::AheadM(m) => s.serialize_f64(*m),
        }
    }
}

impl<'de> Deserialize<'de> for PosePoint {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = PosePoint;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("\"rear_axle\", \"cg\" or metres ahead of the rear axle")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<PosePoint, E> {
                match v {
                    "rear_axle" => Ok(PosePoint::RearAxle),
                    "cg" => Ok(PosePoint::Cg),
                    _ => Err(E::custom(format!(
                        "pose_point {v:?}: expected \"rear_axle\", \"cg\" or metres ahead of the rear axle"
                    ))),
                }
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<PosePoint, E> {
                Ok(PosePoint::AheadM(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<PosePoint, E> {
                Ok(PosePoint::AheadM(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<PosePoint, E> {
                Ok(PosePoint::AheadM(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// DDS reliability of a topic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ros2Reliability {
    /// Newest sample or none; matches reliable and best-effort writers.
    BestEffort,
    /// Resent until acknowledged (within the history depth).
    Reliable,
}

/// `[ros2]`: the ROS 2 side of `kfc-ros2-bridge`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Section {
    /// DDS domain, 0..=232 (default none: `$ROS_DOMAIN_ID`, else 0).
    pub domain_id: Option<u16>,
    /// `nav_msgs/msg/Odometry` with the pose (default `/ego_racecar/odom`, the F1tenth gym's ROS 2
    /// wrapper; a car with a particle filter: `/pf/pose/odom`).
    pub odom_topic: String,
    /// `nav_msgs/msg/Odometry` whose twist gives speed and yaw rate instead of `odom_topic`'s
    /// (default none; a real F1tenth car: `/odom`, the VESC's wheel odometry, as a particle
    /// filter's pose carries no twist).
    pub twist_topic: Option<String>,
    /// `ackermann_msgs/msg/AckermannDriveStamped` the commands go to (default `/drive`).
    pub drive_topic: String,
    /// Where the pose lies on the car (default `rear_axle`).
    pub pose_point: PosePoint,
    /// The odometry's `header.frame_id` the reference is in; others are refused (default `map`;
    /// empty: any).
    pub pose_frame: String,
    /// `header.frame_id` of the drive messages (default `base_link`).
    pub drive_frame: String,
    /// Reliability of the odometry reader (default best effort).
    pub odom_reliability: Ros2Reliability,
    /// Reliability of the drive writer (default reliable).
    pub drive_reliability: Ros2Reliability,
    /// Keep-last history depth of readers and writer, 1..=100 (default 1).
    pub history_depth: u32,
    /// How often the bridge looks again for the loop's next command when it was not there at the
    /// first look (at the loop's next tick plus the 90th percentile of its send delay, predicted
    /// from the commands' send stamps), s, in [0.0001, 0.01] (default 0.00025; one command in ten
    /// takes a second look).
    pub poll_period_s: f64,
}

impl Default for Ros2Section {
    fn default() -> Self {
        Self {
            domain_id: None,
            odom_topic: "/ego_racecar/odom".into(),
            twist_topic: None,
            drive_topic: "/drive".into(),
            pose_point: PosePoint::RearAxle,
            pose_frame: "map".into(),
            drive_frame: "base_link".into(),
            odom_reliability: Ros2Reliability::BestEffort,
            drive_reliability: Ros2Reliability::Reliable,
            history_depth: 1,
            poll_period_s: 0.00025,
        }
    }
}

/// Highest DDS domain id (the RTPS port mapping's limit).
pub const MAX_DOMAIN_ID: u16 = 232;

/// The DDS topic name of a ROS 2 topic: `rt/` and the name without its leading `/`
/// (`/drive` → `rt/drive`), or why the name is not a valid ROS 2 topic name (tokens of ASCII
/// letters, digits and `_`, not starting with a digit, separated by single `/`; the bridge has
/// no namespace, so a relative name is taken from the root).
///
/// # Errors
/// The reason, to be placed in the config error.
pub fn dds_topic_name(ros_name: &str) -> Result<String, String> {
    let name = ros_name.strip_prefix('/').unwrap_or(ros_name);
    if name.is_empty() {
        return Err("is empty".into());
    }
    for token in name.split('/') {
        let first = token.chars().next();
        if token.is_empty() {
            return Err("has an empty token (`//` or a trailing `/`)".into());
        }
        if first.is_some_and(|c| c.is_ascii_digit()) {
            return Err(format!("token `{token}` starts with a digit"));
        }
        if let Some(c) = token.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_')) {
            return Err(format!("has `{c}`: only ASCII letters, digits, `_` and `/` are allowed"));
        }
    }
    Ok(format!("rt/{name}"))
}

impl Ros2Section {
    /// The distance from the rear axle forward to the pose point, m (`lr_m`: the vehicle's).
    pub fn pose_ahead_m(&self, lr_m: f64) -> f64 {
        match self.pose_point {
            PosePoint::RearAxle => 0.0,
            PosePoint::Cg => lr_m,
            PosePoint::AheadM(m) => m,
        }
    }

    /// The domain: `domain_id`, else `$ROS_DOMAIN_ID` (`env`), else 0.
    ///
    /// # Errors
    /// `$ROS_DOMAIN_ID` that is not a number in 0..=232.
    pub fn domain(&self, env: Option<&str>) -> Result<u16, String> {
        if let Some(d) = self.domain_id {
            return Ok(d);
        }
        match env.map(str::trim).filter(|s| !s.is_empty()) {
            None => Ok(0),
            Some(s) => s
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= MAX_DOMAIN_ID)
                .ok_or_else(|| format!("$ROS_DOMAIN_ID = {s:?}: must be a number in 0..={MAX_DOMAIN_ID}")),
        }
    }

    /// The first bad field and what is wrong with it (`(field, message)`), checked by the car
    /// config's `validate`.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if let Some(d) = self.domain_id
            && d > MAX_DOMAIN_ID
        {
            return Err(("domain_id", format!("[ros2] domain_id = {d}: must be in 0..={MAX_DOMAIN_ID}")));
        }
        let topics = [
            ("odom_topic", Some(&self.odom_topic)),
            ("twist_topic", self.twist_topic.as_ref()),
            ("drive_topic", Some(&self.drive_topic)),
        ];
        for (field, name) in topics {
            if let Some(name) = name
                && let Err(why) = dds_topic_name(name)
            {
                return Err((field, format!("[ros2] {field} = {name:?}: not a ROS 2 topic name: {why}")));
            }
        }
        if let PosePoint::AheadM(m) = self.pose_point
            && !(m.is_finite() && m.abs() <= 5.0)
        {
            return Err((
                "pose_point",
                format!("[ros2] pose_point = {m}: metres ahead of the rear axle must be in [-5, 5]"),
            ));
        }
        for (field, frame) in [("pose_frame", &self.pose_frame), ("drive_frame", &self.drive_frame)] {
            if frame.chars().any(|c| c.is_control() || c.is_whitespace()) {
                return Err((
                    field,
                    format!("[ros2] {field} = {frame:?}: a frame id has no spaces or control characters"),
                ));
            }
        }
        if !(1..=100).contains(&self.history_depth) {
            return Err((
                "history_depth",
                format!("[ros2] history_depth = {}: must be in 1..=100", self.history_depth),
            ));
        }
        if !(self.poll_period_s.is_finite() && (0.0001..=0.01).contains(&self.poll_period_s)) {
            return Err((
                "poll_period_s",
                format!("[ros2] poll_period_s = {}: must be in [0.0001, 0.01] s", self.poll_period_s),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_topic_names_map_to_dds_names_and_bad_ones_say_why() {
        assert_eq!(dds_topic_name("/drive").unwrap(), "rt/drive");
        assert_eq!(dds_topic_name("/pf/pose/odom").unwrap(), "rt/pf/pose/odom");
        assert_eq!(dds_topic_name("ego_racecar/odom").unwrap(), "rt/ego_racecar/odom");
        assert!(dds_topic_name("/").unwrap_err().contains("empty"));
        assert!(dds_topic_name("/a//b").unwrap_err().contains("empty token"));
        assert!(dds_topic_name("/a/").unwrap_err().contains("empty token"));
        assert!(dds_topic_name("/1odom").unwrap_err().contains("digit"));
        assert!(dds_topic_name("/pf pose").unwrap_err().contains("` `"));
    }

    #[test]
    fn the_domain_comes_from_the_file_then_the_environment() {
        let s = Ros2Section::default();
        assert_eq!(s.domain(None), Ok(0));
        assert_eq!(s.domain(Some("7")), Ok(7));
        assert!(s.domain(Some("300")).unwrap_err().contains("ROS_DOMAIN_ID"));
        let s = Ros2Section { domain_id: Some(3), ..s };
        assert_eq!(s.domain(Some("7")), Ok(3));
    }

    #[test]
    fn the_pose_point_reads_names_and_metres() {
        #[derive(Deserialize)]
        struct T {
            p: PosePoint,
        }
        let p = |s: &str| toml::from_str::<T>(&format!("p = {s}")).map(|t| t.p);
        assert_eq!(p("\"rear_axle\"").unwrap(), PosePoint::RearAxle);
        assert_eq!(p("\"cg\"").unwrap(), PosePoint::Cg);
        assert_eq!(p("0.25").unwrap(), PosePoint::AheadM(0.25));
        assert_eq!(p("1").unwrap(), PosePoint::AheadM(1.0));
        assert!(p("\"front\"").unwrap_err().to_string().contains("rear_axle"));
        let s = Ros2Section { pose_point: PosePoint::Cg, ..Ros2Section::default() };
        assert_eq!(s.pose_ahead_m(0.17), 0.17);
        let bad = Ros2Section { pose_point: PosePoint::AheadM(f64::NAN), ..Ros2Section::default() };
        assert_eq!(bad.check().unwrap_err().0, "pose_point");
    }
}
