//! `kfc-ros2-bridge` refuses a bad `[ros2]` section or flag before it joins a DDS domain or
//! opens a service, naming the file, line and field. (Its laps and faults against a ROS 2 car
//! of another DDS implementation are `crates/kfc-py/tests/test_ros2.py`, in a network namespace.)

use std::process::Command;

fn bridge(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_kfc-ros2-bridge")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn a_bad_ros2_section_names_its_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("car.toml");
    let report = dir.path().join("report.json");
    let cases = [
        ("[ros2]\ndomain_id = 233\n", "car.toml:2: [ros2] domain_id = 233: must be in 0..=232"),
        ("[ros2]\nodom_topic = \"/pf pose\"\n", "car.toml:2: [ros2] odom_topic = \"/pf pose\": not a ROS 2 topic name"),
        ("[ros2]\ndrive_topic = \"/drive/\"\n", "car.toml:2: [ros2] drive_topic = \"/drive/\": not a ROS 2 topic name"),
        ("[ros2]\ntwist_topic = \"/1odom\"\n", "car.toml:2: [ros2] twist_topic"),
        ("[ros2]\npose_point = \"front\"\n", "car.toml:2: [ros2] pose_point"),
        (
            "[ros2]\npose_point = 7.5\n",
            "car.toml:2: [ros2] pose_point = 7.5: metres ahead of the rear axle must be in [-5, 5]",
        ),
        ("[ros2]\nhistory_depth = 0\n", "car.toml:2: [ros2] history_depth = 0: must be in 1..=100"),
        ("[ros2]\npoll_period_s = 0.5\n", "car.toml:2: [ros2] poll_period_s = 0.5: must be in [0.0001, 0.01] s"),
        ("[ros2]\nodom_reliability = \"sometimes\"\n", "car.toml:2: [ros2] odom_reliability"),
        ("[ros2]\nodomtopic = \"/odom\"\n", "car.toml:2: [ros2] odomtopic: unknown field `odomtopic`"),
    ];
    for (body, want) in cases {
        std::fs::write(&config, body).unwrap();
        let (ok, err) = bridge(&["--config", config.to_str().unwrap(), "--report-json", report.to_str().unwrap()]);
        assert!(!ok, "{body}: {err}");
        let err = err.replace(&format!("{}", config.display()), "car.toml");
        assert!(err.contains(want), "{body}: {err}");
        assert!(!report.exists(), "{body}: a refused start wrote the report");
    }
}

#[test]
fn a_bad_domain_in_the_environment_and_bad_seconds_are_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_kfc-ros2-bridge")).env("ROS_DOMAIN_ID", "lots").output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("$ROS_DOMAIN_ID = \"lots\""), "{err}");
    let (ok, err) = bridge(&["--duration=-1"]);
    assert!(!ok && err.contains("--duration -1: must be finite"), "{err}");
}
