//! `kfc grid --tables X`: every CSV of a folder as a reference, in every output, and its errors.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `kfc` without the environment's track and references folders.
fn kfc(args: &[&str]) -> Output {
    kfc_env(args, None)
}

/// `kfc` with `$KFC_REFERENCES_DIR` set to `references` (when given) and no tracks folder.
fn kfc_env(args: &[&str], references: Option<&Path>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_kfc"));
    c.args(args).env_remove("KFC_TRACKS_DIR").env_remove("KFC_REFERENCES_DIR");
    if let Some(dir) = references {
        c.env("KFC_REFERENCES_DIR", dir);
    }
    c.output().expect("run kfc")
}

fn stdout(out: &Output) -> String {
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout.clone()).unwrap()
}

fn stderr_of_failure(out: &Output) -> String {
    assert_eq!(out.status.code(), Some(1), "stdout: {}", String::from_utf8_lossy(&out.stdout));
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fresh folder for one test.
fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kfc-cli-x-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// One lap of the built-in loop, feasible at V_max 3 m/s, written by `kfc traj` (about 680
/// rows) as `file`.
fn write_loop_lap(file: &Path) {
    let out = kfc(&["traj", "loop", "--kind", "feasible", "--speed", "3", "-o", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

const NEW_FIELDS: [&str; 8] = [
    "rmse_along_m_mean",
    "rmse_along_m_std",
    "rmse_cross_m_mean",
    "rmse_cross_m_std",
    "steer_rate_median_radps_mean",
    "steer_rate_limited_share_mean",
    "steer_reversal_share_mean",
    "reference_name",
];

#[test]
fn table_x_runs_every_csv_of_the_folder_in_name_order_in_every_output() {
    let dir = folder("outputs");
    write_loop_lap(&dir.join("loop_b.csv"));
    std::fs::copy(dir.join("loop_b.csv"), dir.join("loop_a.csv")).unwrap();
    std::fs::write(dir.join("README.md"), "not a reference").unwrap();
    let d = dir.to_str().unwrap();
    let base = ["grid", "--tables", "X", "--references", d, "--controllers", "kfc-path", "--runs", "1"];
    let with = |extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        stdout(&kfc(&a))
    };
    let json: serde_json::Value = serde_json::from_str(&with(&["--json", "--no-timing"])).unwrap();
    let rows = json.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (r, name) in rows.iter().zip(["loop_a", "loop_b"]) {
        assert_eq!(
            (r["table"].as_str(), r["kind"].as_str(), r["track"].as_str()),
            (Some("X"), Some("samples"), Some("Loop"))
        );
        assert_eq!(r["reference_name"], name);
        assert!(r["reference"].as_str().unwrap().ends_with(&format!("{name}.csv")), "{r}");
        assert_eq!(r["completed_runs"], 1, "{r}");
        for k in NEW_FIELDS {
            assert!(r.get(k).is_some_and(|v| !v.is_null()), "{k} in {r}");
        }
        let f = |k: &str| r[k].as_f64().unwrap();
        // One run: the cell's means are the run's, and rmse_t² = along² + cross².
        assert!((f("rmse_along_m_mean").hypot(f("rmse_cross_m_mean")) - f("rmse_t_m_mean")).abs() < 1e-9, "{r}");
        assert!(r.get("step_us_median").is_none(), "--no-timing");
    }
    let csv = with(&["--csv"]);
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for k in
        ["reference", "rmse_along_mean", "rmse_cross_mean", "steer_rate_median_radps_mean", "steer_reversal_share_mean"]
    {
        assert!(header.contains(&k), "{k} in {header:?}");
    }
    let names: Vec<&str> =
        lines.map(|l| l.split(',').nth(header.iter().position(|h| *h == "reference").unwrap()).unwrap()).collect();
    assert_eq!(names, ["loop_a", "loop_b"]);
    let md = with(&["--markdown"]);
    assert!(md.contains("| loop_a | Loop |") && md.contains("| loop_b | Loop |") && md.contains("rmse_cross"), "{md}");
    let summary = with(&["--summary"]);
    assert!(summary.contains("| X (2 cells) | kfc-path | 2 |"), "{summary}");
    // The folder from the environment when --references is not given.
    let from_env = kfc_env(
        &["grid", "--tables", "X", "--controllers", "kfc-path", "--runs", "1", "--json", "--no-timing"],
        Some(&dir),
    );
    assert_eq!(serde_json::from_str::<serde_json::Value>(&stdout(&from_env)).unwrap(), json);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn table_x_errors_name_the_flag_the_folder_the_file_and_the_line() {
    let err = stderr_of_failure(&kfc(&["grid", "--tables", "X"]));
    assert!(err.contains("--references"), "{err}");
    let dir = folder("errors");
    let missing = dir.join("nowhere");
    let err = stderr_of_failure(&kfc(&["grid", "--tables", "X", "--references", missing.to_str().unwrap()]));
    assert!(err.contains("nowhere"), "{err}");
    let d = dir.to_str().unwrap();
    let err = stderr_of_failure(&kfc(&["grid", "--tables", "X", "--references", d]));
    assert!(err.contains("no *.csv"), "{err}");
    write_loop_lap(&dir.join("Atlantis_feasible_3.csv"));
    let err = stderr_of_failure(&kfc(&["grid", "--tables", "X", "--references", d]));
    assert!(err.contains("Atlantis_feasible_3.csv") && err.contains("`Atlantis`"), "{err}");
    std::fs::remove_file(dir.join("Atlantis_feasible_3.csv")).unwrap();
    std::fs::write(dir.join("loop_bad.csv"), "t_s,x_m,y_m\n0,0,0\n1,1,0\n0.5,2,0\n3,3,0\n").unwrap();
    let err = stderr_of_failure(&kfc(&["grid", "--tables", "X", "--references", d]));
    assert!(err.contains("loop_bad.csv:4: time 0.5 s does not increase"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_trace_keeps_its_columns_and_adds_the_new_ones_at_the_end() {
    let dir = folder("trace");
    let trace = dir.join("t.csv");
    let out = kfc(&[
        "run",
        "--track",
        "loop",
        "--kind",
        "infeasible",
        "--speed",
        "2",
        "--controller",
        "kfc",
        "--trace",
        trace.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    for k in &NEW_FIELDS[..7] {
        assert!(v[k].as_f64().is_some(), "{k} in {v}");
    }
    let text = std::fs::read_to_string(&trace).unwrap();
    let header = text.lines().next().unwrap();
    assert_eq!(
        header,
        "t_s,x_m,y_m,theta_rad,v_mps,ref_x_m,ref_y_m,ref_v_mps,cmd_speed_mps,cmd_steer_rad,steer_rad,err_t_m,err_p_m,\
         err_c_m,step_ns,err_along_m,err_cross_m,cmd_steer_rate_radps"
    );
    // Every row: err_t² = along² + cross² (to the five decimals written).
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(f.len(), 18, "{line}");
        assert!((f[15].hypot(f[16]) - f[11]).abs() < 2e-5, "{line}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
