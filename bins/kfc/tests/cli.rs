//! The `kfc` binary end to end: outputs, JSON fields, and errors on malformed input.

use std::path::PathBuf;
use std::process::{Command, Output};

fn kfc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kfc")).args(args).env_remove("KFC_TRACKS_DIR").output().expect("run kfc")
}

fn tracks_dir() -> String {
    std::env::var("KFC_TRACKS_DIR").unwrap_or_else(|_| format!("{}/../../../shared/tracks", env!("CARGO_MANIFEST_DIR")))
}

fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("valid JSON")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kfc-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn track_info_reports_published_lengths() {
    let dir = tracks_dir();
    for (name, len) in [("IMS", 293.1), ("Monza", 446.1), ("Silverstone", 457.9), ("Oschersleben", 260.7)] {
        let v = json(&kfc(&["track", "info", name, "--tracks-dir", &dir, "--json"]));
        let l = v["length_m"].as_f64().unwrap();
        assert!((l - len).abs() / len < 0.005, "{name}: {l}");
        assert_eq!(v["name"], name);
        assert!(v["points"].as_u64().unwrap() > 700);
        for k in ["min_width_m", "max_width_m", "max_kappa_radpm"] {
            assert!(v[k].as_f64().is_some(), "{k}");
        }
    }
}

#[test]
fn traj_writes_the_documented_columns_at_100_hz() {
    let out = tmp("loop.csv");
    let v = json(&kfc(&[
        "traj",
        "loop",
        "--kind",
        "feasible",
        "--speed",
        "5",
        "--amax",
        "0.5",
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]));
    for k in ["lap_time_s", "v_min_mps", "v_max_mps", "v_mean_mps"] {
        assert!(v[k].as_f64().is_some(), "{k}");
    }
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t_s,x_m,y_m,vx_mps,vy_mps,ax_mps2,ay_mps2,theta_rad,v_mps,kappa_radpm");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|f| f.parse().unwrap()).collect()).collect();
    let lap = v["lap_time_s"].as_f64().unwrap();
    // Every 10 ms, then the closing sample at the lap time, back on the first point.
    assert_eq!(rows.len(), (lap / 0.01).floor() as usize + 2);
    assert!((rows[1][0] - 0.01).abs() < 1e-9);
    let (first, last) = (&rows[0], &rows[rows.len() - 1]);
    assert!((last[0] - lap).abs() < 1e-6 && (last[1] - first[1]).abs() < 1e-9 && (last[2] - first[2]).abs() < 1e-9);
    let vmax = rows.iter().map(|r| r[8]).fold(0.0, f64::max);
    assert!(vmax <= 5.0 + 1e-6 && (vmax - v["v_max_mps"].as_f64().unwrap()).abs() < 1e-5);
}

#[test]
fn infeasible_lap_time_sets_the_mean_speed() {
    let v = json(&kfc(&["traj", "figure8", "--kind", "infeasible", "--lap-time", "15", "--json"]));
    assert!((v["lap_time_s"].as_f64().unwrap() - 15.0).abs() < 1e-9);
    assert!((v["v_mean_mps"].as_f64().unwrap() - 2.0).abs() < 0.01);
}

#[test]
fn malformed_track_files_fail_with_file_and_line() {
    let cases: [(&str, &str, &str); 8] = [
        ("empty.csv", "", "empty.csv: no points"),
        ("same.csv", "1,1,1,1\n1,1,1,1\n1,1,1,1\n1,1,1,1\n", "same.csv: all 4 points are the same point"),
        (
            "fold.csv",
            "0,0,1,1\n10,0,1,1\n20,0,1,1\n30,0,1,1\n20,0.0001,1,1\n10,0.0001,1,1\n",
            "fold.csv:1: the track turns by 180.0° at this point",
        ),
        ("far.csv", "1e12,0,1,1\n", "far.csv:1: field 1 (`x_m`) = 1e12 m is beyond ±1e7 m"),
        ("one.csv", "0,0,1,1\n", "needs at least 4"),
        ("text.csv", "# x\n0,0,1,1\nhello,1,1,1\n", "text.csv:3: field 1 (`x_m`) is not a number"),
        ("nan.csv", "0,0,1,1\n1,NaN,1,1\n", "nan.csv:2: field 2 (`y_m`) is not finite"),
        ("three.csv", "0,0,1\n1,0,1\n", "three.csv:1: 3 field(s)"),
    ];
    for (name, body, expect) in cases {
        let path = tmp(name);
        std::fs::write(&path, body).unwrap();
        for command in [&["track", "info"][..], &["traj", "--kind", "infeasible", "--speed", "2"]] {
            let out = kfc(&[command, &[path.to_str().unwrap()]].concat());
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{name}: {err}");
            assert!(err.contains(expect), "{name}: {err}");
            assert!(!err.contains("panicked"), "{name}: {err}");
        }
    }
}

#[test]
fn a_failed_write_keeps_the_previous_file() {
    let path = tmp("keep.csv");
    std::fs::write(&path, "precious").unwrap();
    let out = kfc(&["traj", "Nowhere", "--kind", "infeasible", "--speed", "2", "-o", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "precious");
}

#[test]
fn committed_track_files_match_the_builtins() {
    let dir = tmp("export");
    let out = kfc(&["track", "export", dir.to_str().unwrap()]);
    assert!(out.status.success());
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tracks");
    for name in ["loop", "figure8", "uloop"] {
        let file = format!("{name}_centerline.csv");
        let fresh = std::fs::read_to_string(dir.join(&file)).unwrap();
        let committed = std::fs::read_to_string(repo.join(&file)).unwrap();
        assert_eq!(fresh, committed, "tracks/{file} drifted: run `kfc track export tracks`");
        let v = json(&kfc(&["track", "info", repo.join(&file).to_str().unwrap(), "--json"]));
        assert_eq!(v["name"], name);
    }
}

#[test]
fn run_json_has_the_documented_fields() {
    let v = json(&kfc(&[
        "run",
        "--track",
        "loop",
        "--controller",
        "kfc",
        "--kind",
        "infeasible",
        "--speed",
        "1.5",
        "--plant",
        "dynamic",
        "--runs",
        "2",
        "--seed",
        "3",
        "--start",
        "rest",
        "--json",
    ]));
    for k in [
        "track",
        "controller",
        "kind",
        "plant",
        "speed_mps",
        "runs",
        "completed_runs",
        "rmse_t_m_mean",
        "rmse_t_m_std",
        "rmse_p_m_mean",
        "rmse_p_m_std",
        "eps_m_mean",
        "eps_m_std",
        "lap_time_s_mean",
        "step_us_median",
        "step_us_p99",
        "step_us_max",
    ] {
        assert!(v.get(k).is_some(), "missing field {k}");
    }
    assert_eq!(v["runs"], 2);
    assert_eq!(v["completed_runs"], 2);
    assert_eq!(v["controller"], "kfc");
}

#[test]
fn grid_with_the_same_seed_prints_identical_csv_in_the_papers_columns() {
    // Every controller, nmpc-fallback included (its budget is judged on the modelled step time).
    let args = [
        "grid",
        "--paper",
        "--tables",
        "III",
        "--runs",
        "2",
        "--controllers",
        "kfc,nmpc,kfc-path,nmpc-fallback",
        "--csv",
        "--jobs",
        "2",
    ];
    let a = kfc(&args);
    let b = kfc(&args);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert_eq!(a.stdout, b.stdout);
    let text = String::from_utf8(a.stdout).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("table,track,speed,controller,rmse_t_mean,rmse_t_std,rmse_p_mean"));
    assert_eq!(lines.count(), 12, "one row per small track and controller");
}

#[test]
fn bad_config_files_name_the_field() {
    let path = tmp("bad.toml");
    std::fs::write(&path, "[kfc]\nk9 = 1.0\n").unwrap();
    let out = kfc(&["compare", "--config", path.to_str().unwrap(), "--runs", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.toml") && err.contains("k9"), "{err}");
    // A value out of range in a section the run does not use: at its line, with its field.
    std::fs::write(&path, "# tuning\n[nmpc]\nhorizon = 0\n").unwrap();
    let out =
        kfc(&["run", "--config", path.to_str().unwrap(), "--track", "loop", "--kind", "infeasible", "--speed", "2"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.toml:3: [nmpc] NMPC setting `horizon`"), "{err}");
}

#[test]
fn realistic_sensing_and_the_plant_mu_scale_appear_in_the_json_record() {
    let base = ["run", "--track", "loop", "--kind", "infeasible", "--speed", "1.5", "--json"];
    let default = json(&kfc(&base));
    assert_eq!(default["sensing"], "default");
    assert_eq!(default["plant_mu_scale"], 1.0);
    let realistic = json(&kfc(&[&base[..], &["--sensing", "realistic", "--plant-mu-scale", "0.95"]].concat()));
    assert_eq!(realistic["sensing"], "realistic");
    assert_eq!(realistic["plant_mu_scale"], 0.95);
    assert_ne!(realistic["rmse_p_m_mean"], default["rmse_p_m_mean"]);
    let grid = json(&kfc(&[
        "grid",
        "--paper",
        "--tables",
        "III",
        "--runs",
        "1",
        "--controllers",
        "kfc",
        "--sensing",
        "realistic",
        "--json",
    ]));
    assert!(grid.as_array().unwrap().iter().all(|s| s["sensing"] == "realistic" && s["plant_mu_scale"] == 1.0));
}

#[test]
fn sensing_and_plant_mu_scale_are_read_from_the_config_file() {
    let path = tmp("sensing.toml");
    std::fs::write(&path, "sensing = \"realistic\"\nplant_mu_scale = 0.9\n").unwrap();
    let args = ["run", "--track", "loop", "--kind", "infeasible", "--speed", "1.5", "--json", "--config"];
    let v = json(&kfc(&[&args[..], &[path.to_str().unwrap()]].concat()));
    assert_eq!((v["sensing"].as_str(), v["plant_mu_scale"].as_f64()), (Some("realistic"), Some(0.9)));
    std::fs::write(&path, "plant_mu_scale = 3.0\n").unwrap();
    let out = kfc(&[&args[..], &[path.to_str().unwrap()]].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("sensing.toml") && err.contains("plant_mu_scale") && err.contains("(0, 2]"), "{err}");
}

#[test]
fn a_plant_mu_scale_of_zero_fails_naming_the_flag_and_the_range() {
    let out = kfc(&["run", "--track", "loop", "--kind", "infeasible", "--speed", "1.5", "--plant-mu-scale", "0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(matches!(out.status.code(), Some(1 | 2)), "{err}");
    assert!(err.contains("--plant-mu-scale") && err.contains("(0, 2]") && err.contains('0'), "{err}");
    let out = kfc(&["run", "--track", "loop", "--kind", "infeasible", "--speed", "1.5", "--sensing", "perfect"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("default or realistic"));
}

/// `kfc` with `--tracks-dir` the F1tenth tracks.
fn kfc_t(args: &[&str]) -> Output {
    let dir = tracks_dir();
    let mut all = vec!["--tracks-dir", dir.as_str()];
    all.extend_from_slice(args);
    kfc(&all)
}

#[test]
fn a_lap_written_by_traj_runs_back_as_a_reference() {
    // The 1 % agreement with the planned reference is checked in kfc-sim's
    // references_from_samples test; here the file round trip of the command line.
    let dir = std::env::temp_dir().join(format!("kfc-cli-samples-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let lap = dir.join("lap.csv");
    let t = json(&kfc_t(&[
        "traj",
        "Oschersleben",
        "--kind",
        "feasible",
        "--speed",
        "10",
        "--amax",
        "5",
        "-o",
        lap.to_str().unwrap(),
        "--json",
    ]));
    let v = json(&kfc_t(&[
        "run",
        "--track",
        "Oschersleben",
        "--reference",
        lap.to_str().unwrap(),
        "--controller",
        "kfc-path",
        "--json",
    ]));
    assert_eq!(v["kind"], "samples");
    assert_eq!(v["completed_runs"], 1);
    let (a, b) = (t["lap_time_s"].as_f64().unwrap(), v["ref_lap_time_s"].as_f64().unwrap());
    assert!((a - b).abs() < 1e-6, "traj lap {a} s, reference {b} s");
    assert!(v["rmse_p_m_mean"].as_f64().unwrap() < 0.1);
    let again = json(&kfc_t(&["traj", "Oschersleben", "--reference", lap.to_str().unwrap(), "--json"]));
    assert!((again["lap_time_s"].as_f64().unwrap() - a).abs() < 1e-6);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn race_lines_run_at_their_own_speed_profile() {
    let v = json(&kfc_t(&[
        "run",
        "--track",
        "IMS",
        "--kind",
        "raceline",
        "--speed-scale",
        "0.9",
        "--controller",
        "kfc-path",
        "--json",
    ]));
    assert_eq!(v["kind"], "raceline");
    assert_eq!(v["speed_scale"], 0.9);
    assert_eq!(v["completed_runs"], 1);
    let (lap, reference) = (v["lap_time_s_mean"].as_f64().unwrap(), v["ref_lap_time_s"].as_f64().unwrap());
    assert!((lap / reference - 1.0).abs() < 0.01, "lap {lap} s against the race line's {reference} s");
    // The race line's own top speed, 8 m/s, scaled.
    assert!((v["speed_mps"].as_f64().unwrap() - 7.2).abs() < 1e-9);
}

#[test]
fn bad_reference_files_name_the_file_the_line_and_the_problem() {
    let dir = std::env::temp_dir().join(format!("kfc-cli-badref-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.csv");
    std::fs::write(&file, "t_s,x_m,y_m\n0,0,0\n1,1,0\n0.5,2,0\n3,3,0\n").unwrap();
    let out = kfc_t(&["run", "--track", "loop", "--reference", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.csv:4: time 0.5 s does not increase"), "{err}");
    let out = kfc_t(&["traj", "loop", "--kind", "raceline"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no race line"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn grid_r_records_carry_the_race_line_fields() {
    let out = kfc_t(&["grid", "--tables", "R", "--controllers", "kfc-path", "--runs", "1", "--json", "--no-timing"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = json(&out);
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 12);
    for r in rows {
        assert_eq!(r["kind"], "raceline");
        assert_eq!(r["table"], "R");
        for k in ["speed_scale", "ref_lap_time_s", "lap_time_s_mean"] {
            assert!(r[k].as_f64().is_some(), "{k} in {r}");
        }
    }
    let bad = kfc_t(&["grid", "--tables", "IX"]);
    assert_eq!(bad.status.code(), Some(1));
}

#[test]
fn inputs_out_of_range_are_named_errors_not_panics() {
    let cases: [(&[&str], &str); 9] = [
        (&["run", "--track", "loop", "--kind", "infeasible", "--speed=1e-300"], "`speed_mps` = 1e-300 is out of range"),
        (&["traj", "loop", "--kind", "infeasible", "--speed", "1e-9"], "`speed_mps`"),
        (&["traj", "loop", "--kind", "feasible", "--speed", "5", "--rate", "1e12"], "--rate must be in (0, 10000]"),
        (&["run", "--track", "loop", "--kind", "feasible", "--speed", "3", "--umin", "1000"], "`u_min_mps` = 1000.0"),
        (
            &["run", "--track", "loop", "--kind", "infeasible", "--speed", "2", "--delay-steps", "4294967295"],
            "`delay_steps`",
        ),
        (&["compare", "--runs", "0"], "runs = 0 is out of range: 1 to 10000"),
        (&["grid", "--paper", "--amax", "nan"], "`a_max_large_mps2` = NaN is out of range"),
        (
            &["run", "--track", "loop", "--kind", "infeasible", "--speed", "2", "--speed-scale", "nan"],
            "`speed_scale` = NaN",
        ),
        (&["grid", "--paper", "--jobs", "0"], "--jobs must be at least 1"),
    ];
    for (args, want) in cases {
        let out = kfc(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(want) && !err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_kfc"))
        .args(["traj", "loop", "--kind", "feasible", "--speed", "5", "--rate", "1000", "-o", "-"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 16];
    child.stdout.as_mut().unwrap().read_exact(&mut first).unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[cfg(unix)]
#[test]
fn traj_onto_a_symlink_writes_the_target_and_keeps_the_link() {
    let (target, link) = (tmp("traj-target.csv"), tmp("traj-link.csv"));
    std::fs::write(&target, "old").unwrap();
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let out = kfc(&["traj", "loop", "--kind", "infeasible", "--speed", "2", "-o", link.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    assert!(std::fs::read_to_string(&target).unwrap().starts_with("t_s,x_m,y_m"));
}

#[test]
fn calibrate_refuses_the_noise_and_delay_options_it_cannot_use() {
    for args in [
        &["calibrate", "--no-noise"][..],
        &["calibrate", "--delay-steps", "3"],
        &["calibrate", "--sensing", "realistic"],
    ] {
        let out = kfc(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("unexpected argument"), "{args:?}: {err}");
    }
}

#[test]
fn calibrate_honours_the_plant_mu_scale() {
    let fit = |extra: &[&str]| {
        let mut args = vec!["--json", "calibrate"];
        args.extend_from_slice(extra);
        json(&kfc(&args))["fit"]["c"].as_f64().unwrap()
    };
    // The hyperbola's c scales the speed of every bend: a slippery car has a smaller one.
    let (nominal, slippery) = (fit(&[]), fit(&["--plant-mu-scale", "0.8"]));
    assert!(slippery < nominal - 1e-3, "{slippery} vs {nominal}");
}

#[test]
fn traj_and_run_plan_one_feasible_reference_by_default_and_say_with_which_limit() {
    let base = ["--kind", "feasible", "--speed", "6", "--json"];
    let traj = json(&kfc(&[&["traj", "figure8"][..], &base].concat()));
    let run = json(&kfc(&[&["run", "--track", "figure8", "--runs", "1"][..], &base].concat()));
    assert_eq!(traj["lap_time_s"], run["ref_lap_time_s"]);
    assert_eq!(traj["limit"], run["reference_limit"]);
    assert!(
        traj["limit"].as_str().unwrap().starts_with("calibrated hyperbola")
            && traj["limit"].as_str().unwrap().ends_with("x0.9")
    );
    // The friction bound as mu or as a lateral acceleration: the same reference.
    let mu = json(&kfc(&[&["traj", "figure8", "--mu", "0.8"][..], &base].concat()));
    let alat = json(&kfc(&[&["traj", "figure8", "--alat", "7.848"][..], &base].concat()));
    assert!((mu["lap_time_s"].as_f64().unwrap() - alat["lap_time_s"].as_f64().unwrap()).abs() < 1e-6);
    assert_ne!(mu["lap_time_s"], traj["lap_time_s"]);
    let out = kfc(&[&["traj", "figure8", "--limit", "dynamic", "--mu", "0.8"][..], &base].concat());
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn calibrate_toml_is_the_section_a_car_plans_with() {
    let dir = std::env::temp_dir().join(format!("kfc-calibrate-toml-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("heavy.toml");
    std::fs::write(&config, "[vehicle]\nmass_kg = 4.0\n").unwrap();
    let out = kfc(&["calibrate", "--config", config.to_str().unwrap(), "--toml"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let section = String::from_utf8(out.stdout).unwrap();
    assert!(section.starts_with("[calibrated_limit]\n"), "{section}");
    // Without the section the car refuses a feasible reference on this vehicle; with it, it plans.
    let car = "[vehicle]\nmass_kg = 4.0\n[trajectory]\nkind = \"feasible\"\nspeed_mps = 3.0\n";
    let e = kfc_stack::car_config::CarConfig::parse(car, "car.toml").unwrap().trajectory().unwrap_err();
    assert!(e.to_string().contains("calibrated_limit"), "{e}");
    let c = kfc_stack::car_config::CarConfig::parse(&format!("{car}{section}"), "car.toml").unwrap();
    assert!(c.trajectory().unwrap().1.limit().is_some_and(|l| l.to_string().contains("calibrated hyperbola")));
    let _ = std::fs::remove_dir_all(&dir);
}
