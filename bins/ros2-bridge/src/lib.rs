//! `kfc-ros2-bridge`: kfc-car on a ROS 2 car. A native DDS participant (RustDDS: no ROS
//! installation) on one side, kfc-car's iceoryx2 wire on the other, so the loop itself does not
//! change.
//!
//! - in: `nav_msgs/msg/Odometry` (`[ros2] odom_topic`, default `/ego_racecar/odom`) → the
//!   loop's state: the pose moved to the rear axle from `[ros2] pose_point`, yaw from the
//!   quaternion, speed `twist.linear.x`, yaw rate `twist.angular.z` (or both from `[ros2]
//!   twist_topic`), the stamp put on the loop's monotonic clock ([`convert::map_stamp`]);
//!   malformed, non-finite or wrong-frame odometry is refused and counted, and the loop brakes
//!   on the state going stale;
//! - out: the loop's command → `ackermann_msgs/msg/AckermannDriveStamped` on `[ros2]
//!   drive_topic` (default `/drive`), with its own watchdog: no command for `[transport]
//!   command_timeout_s` → speed 0 until commands return.
//!
//! Modules: [`msg`] the ROS 2 types and their CDR layout, [`convert`] the conversions and the
//! clock, [`schedule`] when the loop's next command is looked for, [`bridge`] the running
//! bridge.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod bridge;
pub mod convert;
pub mod msg;
pub mod schedule;
