//! Two `kfc-car run` on one prefix would both drive the car: the second refuses to start, in any
//! environment (the exclusion follows the command service, not a lock file under `$TMPDIR`), a
//! killed loop leaves nothing behind, and distinct prefixes never collide. Likewise a second
//! bridge on a prefix refuses to start.

mod common;

use std::process::{Command, Stdio};

/// `kfc-car run` on `config` with `TMPDIR` set to `tmpdir`; its stderr goes to `<name>.err`.
fn car_in(s: &common::Scenario, name: &str, tmpdir: &std::path::Path, extra: &[&str]) -> common::Proc {
    let path = s.dir.path().join(format!("{name}.err"));
    let f = std::fs::File::create(&path).unwrap();
    let child = Command::new(common::kfc_car_exe())
        .args(["run", "--wait-first-state", "30", "--config"])
        .arg(&s.config)
        .args(extra)
        .env("TMPDIR", tmpdir)
        .stdout(Stdio::null())
        .stderr(f)
        .spawn()
        .unwrap();
    common::Proc { child, stderr: path }
}

#[test]
fn a_second_loop_on_a_prefix_in_use_refuses_to_start_whatever_its_tmpdir() {
    let s = common::Scenario::new("prefix", "");
    let tmp_a = s.dir.path().join("tmp-a");
    let tmp_b = s.dir.path().join("tmp-b");
    std::fs::create_dir_all(&tmp_a).unwrap();
    std::fs::create_dir_all(&tmp_b).unwrap();
    // No bridge: the first loop waits for the car's first state, holding the prefix.
    let mut first = car_in(&s, "first", &tmp_a, &[]);
    first.wait_for("waiting for state", 30.0);
    for (name, tmp) in [("second", &tmp_a), ("other-tmpdir", &tmp_b)] {
        let log = s.dir.path().join(format!("{name}.mcap"));
        let mut second = car_in(&s, name, tmp, &["--log", log.to_str().unwrap()]);
        let status = second.wait(30.0);
        let text = second.text();
        assert_eq!(status.code(), Some(1), "{text}");
        assert!(text.contains("another kfc-car loop already publishes") && text.contains(&s.prefix), "{text}");
        assert!(text.contains(&format!("pid {}", first.child.id())), "{text}");
        assert!(!log.exists(), "a refused start writes no log");
    }
    // Killed, the first loop's claim goes with it: a third loop starts.
    first.sigkill();
    let third = car_in(&s, "third", &tmp_b, &[]);
    third.wait_for("waiting for state", 30.0);
}

#[test]
fn prefixes_that_a_lock_file_name_would_confuse_are_distinct() {
    let s = common::Scenario::new("prefix-slash", "");
    let base = s.prefix.clone();
    let text = std::fs::read_to_string(&s.config).unwrap();
    let tmp = s.dir.path().to_path_buf();
    let mut loops = Vec::new();
    for (k, prefix) in [format!("{base}/a/b"), format!("{base}/a_b")].into_iter().enumerate() {
        let config = s.dir.path().join(format!("car-{k}.toml"));
        std::fs::write(&config, text.replace(&format!("prefix = \"{base}\""), &format!("prefix = \"{prefix}\"")))
            .unwrap();
        let path = s.dir.path().join(format!("loop-{k}.err"));
        let child = Command::new(common::kfc_car_exe())
            .args(["run", "--no-log", "--wait-first-state", "30", "--config"])
            .arg(&config)
            .env("TMPDIR", &tmp)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&path).unwrap())
            .spawn()
            .unwrap();
        let p = common::Proc { child, stderr: path };
        let started = p.wait_for("waiting for state", 30.0);
        assert!(started.contains(&prefix), "{started}");
        loops.push(p);
    }
}

#[test]
fn a_second_bridge_on_a_prefix_refuses_to_start() {
    let s = common::Scenario::new("two-bridges", "");
    let first = s.bridge("first");
    first.wait_for("watchdog", 30.0);
    let mut second = s.bridge("second");
    let status = second.wait(30.0);
    let text = second.text();
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(
        text.contains("another bridge already publishes") && text.contains(&format!("{}/state", s.prefix)),
        "{text}"
    );
}
