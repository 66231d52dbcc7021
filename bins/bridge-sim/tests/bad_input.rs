//! `kfc-bridge-sim` refuses a duration it cannot run for.

use std::process::Command;

#[test]
fn a_duration_that_is_not_a_positive_number_of_seconds_is_refused() {
    for value in ["-1", "nan", "0", "inf"] {
        let out =
            Command::new(env!("CARGO_BIN_EXE_kfc-bridge-sim")).arg(format!("--duration={value}")).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "--duration {value}: {err}");
        assert!(err.to_lowercase().contains(&format!("--duration {value}")), "--duration {value}: {err}");
    }
}
