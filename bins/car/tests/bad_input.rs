//! `kfc-car` refuses bad input before it opens a service or a log, with the file, line and
//! field (the end-to-end laps are the kfc-bridge-sim package's tests, which drive this binary).

use std::process::Command;

fn kfc_car(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_kfc-car")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn a_bad_config_names_its_file_line_and_field_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let cases = [
        ("[log]\nqueue = 4000000000000\n", "car.toml:2: [log] queue = 4000000000000: must be in 1..=1048576"),
        ("[controller]\nrate_hz = 1e-300\n", "car.toml:2: [controller] rate_hz = 0.000"),
        ("[transport]\nstate_rate_hz = 1e-300\n", "car.toml:2: [transport] state_rate_hz"),
        ("[trajectory]\nspeed_mps = \"fast\"\n", "car.toml:2: [trajectory] speed_mps: invalid type"),
        ("[trajectory]\nspeedmps = 2.0\n", "car.toml:2: [trajectory] speedmps: unknown field `speedmps`"),
        ("[trajectory]\nkind = \"feasible\"\nspeed_mps = 1e300\n", "[trajectory]"),
    ];
    for (body, want) in cases {
        let config = dir.path().join("car.toml");
        // The log's path after the bad line, in the same `[log]` section when the case has one.
        let path = format!("path = \"{}\"\n", log.display());
        let text = if body.starts_with("[log]") { format!("{body}{path}") } else { format!("{body}[log]\n{path}") };
        std::fs::write(&config, text).unwrap();
        let (ok, err) = kfc_car(&["run", "--config", config.to_str().unwrap(), "--wait-first-state", "0.1"]);
        assert!(!ok, "{body}: {err}");
        let err = err.replace(&format!("{}", config.display()), "car.toml");
        assert!(err.contains(want), "{body}: {err}");
        assert!(!log.exists(), "{body}: a refused start wrote {}", log.display());
    }
}

#[test]
fn seconds_flags_must_be_finite_and_positive() {
    for (flag, value) in [("--wait-first-state", "nan"), ("--wait-first-state", "-1"), ("--duration", "inf")] {
        let (ok, err) = kfc_car(&["run", &format!("{flag}={value}"), "--no-log"]);
        assert!(
            !ok && err.to_lowercase().contains(&format!("{flag} {value}")) && err.contains("must be finite"),
            "{flag} {value}: {err}"
        );
    }
}
