//! `[realtime]`: applied settings are reported on stderr and in the report; a setting the OS
//! refuses is a warning with its reason (the loop runs), or with `required = true` exit 1.

mod common;

fn run(name: &str, realtime: &str) -> (std::process::ExitStatus, String, Option<serde_json::Value>) {
    // Appended after [log]: the [realtime] section.
    let s = common::Scenario::new(name, &format!("\n[realtime]\n{realtime}"));
    let report = s.dir.path().join("report.json");
    let _bridge = s.bridge("bridge");
    let report_arg = report.display().to_string();
    let mut car = s.car("car", &["--laps", "0", "--duration", "1", "--no-log", "--report-json", &report_arg]);
    let status = car.wait(60.0);
    let text = car.text();
    let r = report.exists().then(|| common::read_report(&report));
    (status, text, r)
}

#[test]
fn fifo_locked_memory_and_pinning_are_applied_and_reported() {
    let (status, text, r) = run("rt-on", "priority = 50\nlock_memory = true\ncpu = 0\n");
    assert!(status.success(), "{text}");
    let rt = &r.unwrap()["realtime"];
    if rt["priority_applied"].as_bool() == Some(true) {
        assert!(text.contains("realtime: SCHED_FIFO priority 50, memory locked, pinned to CPU 0"), "{text}");
    } else {
        eprintln!("SCHED_FIFO refused on this machine: {rt}");
        assert!(text.contains("WARNING: realtime: priority = 50"), "{text}");
    }
    assert_eq!(rt["priority"].as_i64(), Some(50));
    assert_eq!(rt["cpu_applied"].as_bool(), Some(true), "{rt}");
}

#[test]
fn a_refused_setting_warns_with_the_os_reason_or_fails_when_required() {
    let (status, text, r) = run("rt-warn", "cpu = 1000\n");
    assert!(status.success(), "{text}");
    assert!(
        text.contains("WARNING: realtime: cpu = 1000: sched_setaffinity: Invalid argument (os error 22)"),
        "{text}"
    );
    let rt = &r.unwrap()["realtime"];
    assert_eq!(rt["cpu_applied"].as_bool(), Some(false));
    assert!(rt["warnings"][0].as_str().unwrap().contains("os error 22"), "{rt}");

    let (status, text, _) = run("rt-req", "cpu = 1000\nrequired = true\n");
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(text.contains("required = true and the OS refused") && text.contains("os error 22"), "{text}");
}

#[test]
fn out_of_range_settings_are_config_errors_naming_line_field_value_and_range() {
    let s = common::Scenario::new("rt-range", "\n[realtime]\npriority = 120\n");
    let mut car = s.car("car", &[]);
    let status = car.wait(30.0);
    let text = car.text();
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(text.contains("car.toml:") && text.contains("[realtime] priority = 120: must be in 1..=99"), "{text}");
}

#[test]
fn a_start_refused_by_required_realtime_writes_nothing_and_keeps_an_old_log() {
    let s = common::Scenario::new("rt-refused-log", "\n[realtime]\ncpu = 1000\nrequired = true\n");
    let old = b"the log of an earlier run".to_vec();
    std::fs::write(&s.log, &old).unwrap();
    let mcaps = |dir: &std::path::Path| {
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
            .filter(|n| n.ends_with(".mcap"))
            .collect();
        v.sort();
        v
    };
    let before = mcaps(s.dir.path());
    let mut car = s.car("car", &[]);
    let status = car.wait(30.0);
    let text = car.text();
    assert_eq!(status.code(), Some(1), "{text}");
    assert_eq!(std::fs::read(&s.log).unwrap(), old, "the old log is untouched");
    assert_eq!(mcaps(s.dir.path()), before, "no new log file");
}
