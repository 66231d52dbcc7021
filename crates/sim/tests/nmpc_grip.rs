//! The NMPC on references that ask more than the tyres hold (`../shared/references`: another
//! tool's plans, V_max 8 and 12, a_max 5, no friction ellipse).
//!
//! The first 6.5 s of the feasible Oschersleben reference brake at 6.3 m/s² with 8.4 m/s²
//! lateral, where the rear axle of the f1tenth_gym car holds about 7.2 m/s². With SPEC 5's
//! formulation the NMPC spins there (4.5 s); with the defaults (the time governor, the
//! understeer term and the speed command held near the measured speed and led by the car's own
//! speed loop, see the kfc-nmpc README) it does not. The full laps of IMS at 12 m/s (which
//! keeps 12 m/s into the first bend and brakes inside it) and of Oschersleben's uniform-time
//! reference at 8 m/s (bends beyond μ g) complete without a slide.

mod common;

use kfc_sim::{Cell, CellRun, ControllerKind, PlantKind, SimConfig, Trace};
use kfc_trajectory::{Kind, Samples, Trajectory};

/// The first `seconds` of the sample reference `name`, or `None` when the references are not
/// beside the tracks.
fn head_of_reference(name: &str, seconds: f64) -> Option<Trajectory> {
    let path = common::tracks_dir().join("../references").join(format!("{name}.csv"));
    let text = std::fs::read_to_string(&path).ok()?;
    let rows: Vec<[f64; 3]> = text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<f64> = l.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            (f.len() >= 3).then(|| [f[0], f[1], f[2]])
        })
        .take_while(|r| r[0] <= seconds)
        .collect();
    let col = |i: usize| rows.iter().map(|r| r[i]).collect::<Vec<f64>>();
    let samples = Samples::from_arrays(name, &col(0), &col(1), &col(2)).ok()?;
    Trajectory::from_samples(name, &samples).ok()
}

/// What the trace says of the car's grip up to `until_s` (the open reference's last half second
/// brakes to its end): the largest rear-axle slip (course against heading, rad) and yaw-rate
/// excess over the reference's `v κ_ref` (rad/s) at 2 m/s and above, and whether the steering
/// swung from one lock to the other (beyond 80 % of full lock each way within 0.5 s) above 3 m/s.
fn grip_of(trace: &Trace, steer_max_rad: f64, until_s: f64) -> (f64, f64, bool) {
    let n = trace.t_s.iter().take_while(|&&t| t <= until_s).count();
    let (mut slip, mut yaw): (f64, f64) = (0.0, 0.0);
    let mut reversal = false;
    let heading = |a: f64, b: f64| kfc_bicycle::geometry::wrap_pi(b - a);
    for k in 1..n.saturating_sub(1) {
        let dt = trace.t_s[k + 1] - trace.t_s[k - 1];
        if trace.v_mps[k] < 2.0 || dt <= 0.0 {
            continue;
        }
        let course = (trace.y_m[k + 1] - trace.y_m[k - 1]).atan2(trace.x_m[k + 1] - trace.x_m[k - 1]);
        slip = slip.max(heading(trace.theta_rad[k], course).abs());
        let r = heading(trace.theta_rad[k - 1], trace.theta_rad[k + 1]) / dt;
        let ref_heading =
            |i: usize| (trace.ref_y_m[i + 1] - trace.ref_y_m[i - 1]).atan2(trace.ref_x_m[i + 1] - trace.ref_x_m[i - 1]);
        if k >= 2 && k + 2 < n {
            let ref_rate = heading(ref_heading(k - 1), ref_heading(k + 1)) / dt;
            yaw = yaw.max((r - ref_rate).abs());
        }
        if trace.v_mps[k] > 3.0 && trace.steer_rad[k].abs() > 0.8 * steer_max_rad {
            let sign = trace.steer_rad[k].signum();
            let later = (k..n).take_while(|&i| trace.t_s[i] <= trace.t_s[k] + 0.5);
            reversal |= later.into_iter().any(|i| trace.steer_rad[i] * sign < -0.8 * steer_max_rad);
        }
    }
    (slip, yaw, reversal)
}

fn run(config: &SimConfig, track: &str, traj: &Trajectory) -> (kfc_sim::Summary, Trace) {
    let cell = Cell::new(track, Kind::Samples, 0.0, ControllerKind::Nmpc, PlantKind::Dynamic);
    let track = common::track(track);
    let (summary, _, trace) = CellRun::with_reference(&cell, &track, config, traj.clone()).run_all(true).unwrap();
    (summary, trace.unwrap())
}

#[test]
fn braking_inside_a_bend_beyond_the_grip_does_not_spin_the_default_nmpc() {
    // The whole lap, judged over its first 6 s: the governor previews the reference, and an open
    // one cut at 6.5 s would stop the car there.
    let Some(traj) = head_of_reference("Oschersleben_feasible_8", f64::INFINITY) else {
        eprintln!("skipped: no ../references beside the tracks");
        return;
    };
    let steer_max = kfc_bicycle::Params::default().steer_max_rad;
    let (summary, trace) = run(&SimConfig::default(), "Oschersleben", &traj);
    let (slip, yaw, reversal) = grip_of(&trace, steer_max, 6.0);
    println!("defaults: slip {slip:.3} rad, yaw-rate excess {yaw:.3} rad/s, reversal {reversal}");
    assert!(summary.completed_runs == 1, "{summary:?}");
    assert!(slip < 0.3, "rear-axle slip {slip} rad");
    assert!(yaw < 2.0, "yaw rate {yaw} rad/s off the reference's");
    assert!(!reversal, "full-lock reversal at speed");
    // SPEC 5's formulation (the paper grid's) spins in the same bend.
    let mut spec5 = SimConfig::default();
    spec5.stack.nmpc = spec5.stack.nmpc.spec5();
    let (_, trace) = run(&spec5, "Oschersleben", &traj);
    let (slip, yaw, _) = grip_of(&trace, steer_max, 6.0);
    println!("SPEC 5: slip {slip:.3} rad, yaw-rate excess {yaw:.3} rad/s");
    assert!(slip > 1.0 && yaw > 8.0, "SPEC 5's NMPC held the bend: slip {slip} rad, yaw {yaw} rad/s");
}

#[test]
fn the_default_nmpc_laps_references_beyond_the_grip_without_a_slide() {
    let steer_max = kfc_bicycle::Params::default().steer_max_rad;
    for (name, track) in [("IMS_feasible_12", "IMS"), ("Oschersleben_infeasible_8", "Oschersleben")] {
        let Some(traj) = head_of_reference(name, f64::INFINITY) else {
            eprintln!("skipped: no ../references beside the tracks");
            return;
        };
        let (summary, trace) = run(&SimConfig::default(), track, &traj);
        let end = trace.t_s.last().copied().unwrap_or(0.0) - 0.5;
        // The governed clock runs behind the reference's here, so the yaw rate is judged by what
        // the tyres allow (`|r| v ≤ μ g` in a steady turn; the yaw rate from the trace's
        // headings) rather than against the reference's.
        let (slip, _, reversal) = grip_of(&trace, steer_max, end);
        let grip = kfc_bicycle::Params::default().grip_mps2();
        let yaw = (1..trace.t_s.len() - 1)
            .filter(|&k| trace.v_mps[k] > 2.0 && trace.t_s[k] <= end)
            .map(|k| {
                let turn = kfc_bicycle::geometry::wrap_pi(trace.theta_rad[k + 1] - trace.theta_rad[k - 1]);
                (turn / (trace.t_s[k + 1] - trace.t_s[k - 1])).abs() * trace.v_mps[k] / grip
            })
            .fold(0.0, f64::max);
        println!(
            "{name}: completed {}, rmse_p {:.3} m, lap {:?} s against {:.2}, slip {slip:.3} rad, |r| v {yaw:.2} μ g",
            summary.completed_runs, summary.rmse_p_m_mean, summary.lap_time_s_mean, summary.ref_lap_time_s
        );
        assert_eq!(summary.completed_runs, 1, "{name}: {summary:?}");
        assert!(summary.rmse_p_m_mean < 0.25, "{name}: rmse_p {}", summary.rmse_p_m_mean);
        // Measured 0.19 and 0.34 rad: the rear axle slides in a bend and recovers (a spin turns
        // the heading through π).
        assert!(slip < 0.5, "{name}: rear-axle slip {slip} rad");
        assert!(!reversal, "{name}: full-lock reversal at speed");
        // Measured 1.44 (IMS, the first bend's transient); a spin at speed gives 5 and more.
        assert!(yaw < 2.0, "{name}: yaw rate {yaw} μ g / v");
    }
}

#[test]
fn with_realistic_sensing_the_default_nmpc_steers_off_its_rate_limit() {
    // The understeer term scales the plan's steering at speed; when it was added after the QP,
    // whose rate band holds only the plan's own first input, the command was clamped back to
    // the servo's rate in 36 % of the steps of this lap (a noise-driven square wave), against
    // 1 % for SPEC 5's formulation. Fixed before the QP, with the band taken from the command,
    // it is clamped in about 1 % again.
    let mut c = Cell::new("Oschersleben", Kind::Raceline, 0.0, ControllerKind::Nmpc, PlantKind::Dynamic);
    c.run.reference.speed_scale = 0.8;
    c.resolve_reference(Some(&common::tracks_dir())).unwrap();
    let config = SimConfig { sensing: kfc_sim::Sensing::Realistic, ..SimConfig::default() };
    let (s, _, _) = CellRun::new(&c, &common::track("Oschersleben"), &config).unwrap().run_all(false).unwrap();
    println!(
        "rate-limited {:.1} % of steps, median command rate {:.2} rad/s, rmse_p {:.3} m",
        100.0 * s.steer_rate_limited_share_mean,
        s.steer_rate_median_radps_mean,
        s.rmse_p_m_mean
    );
    assert_eq!(s.completed_runs, 1, "{s:?}");
    assert!(s.steer_rate_limited_share_mean < 0.05, "rate-limited share {}", s.steer_rate_limited_share_mean);
    assert!(s.rmse_p_m_mean < 0.06, "rmse_p {}", s.rmse_p_m_mean);
}
