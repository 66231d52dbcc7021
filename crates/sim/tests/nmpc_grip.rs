//! The NMPC on a reference that asks more than the tyres hold: the first 6.5 s of the feasible
//! Oschersleben reference of `../shared/references` (another tool's plan: V_max 8, a_max 5, no
//! friction ellipse), whose first bends brake at 6.3 m/s² with 8.4 m/s² lateral, where the rear
//! axle of the f1tenth_gym car holds about 7.2 m/s². With SPEC 5's formulation the NMPC spins
//! there (4.5 s); with the speed command held near the measured speed and led by the car's own
//! speed loop (`speed_lead_max_mps`, `speed_lead_up_s`, `speed_lead_down_s`, see the kfc-nmpc
//! README) it does not.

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

fn run(config: &SimConfig, traj: &Trajectory) -> (kfc_sim::Summary, Trace) {
    let cell = Cell::new("Oschersleben", Kind::Samples, 0.0, ControllerKind::Nmpc, PlantKind::Dynamic);
    let track = common::track("Oschersleben");
    let (summary, _, trace) = CellRun::with_reference(&cell, &track, config, traj.clone()).run_all(true).unwrap();
    (summary, trace.unwrap())
}

#[test]
fn braking_inside_a_bend_beyond_the_grip_does_not_spin_the_held_and_led_speed_command() {
    let Some(traj) = head_of_reference("Oschersleben_feasible_8", 6.5) else {
        eprintln!("skipped: no ../references beside the tracks");
        return;
    };
    let steer_max = kfc_bicycle::Params::default().steer_max_rad;
    let mut config = SimConfig::default();
    config.stack.nmpc.speed_lead_max_mps = 1.0;
    config.stack.nmpc.speed_lead_up_s = 0.21;
    config.stack.nmpc.speed_lead_down_s = 0.053;
    let (summary, trace) = run(&config, &traj);
    let (slip, yaw, reversal) = grip_of(&trace, steer_max, 6.0);
    println!("held and led: slip {slip:.3} rad, yaw-rate excess {yaw:.3} rad/s, reversal {reversal}");
    assert!(summary.completed_runs == 1 && summary.eps_m_mean < 0.8, "{summary:?}");
    // Measured: the car slides (0.67 rad at 4.76 s, countersteering) and recovers; a spin
    // turns the heading through π.
    assert!(slip < 0.8, "rear-axle slip {slip} rad");
    assert!(yaw < 4.0, "yaw rate {yaw} rad/s off the reference's");
    assert!(!reversal, "full-lock reversal at speed");
    // SPEC 5's formulation (the paper grid's) spins in the same bend.
    let (_, trace) = run(&SimConfig::default(), &traj);
    let (slip, yaw, _) = grip_of(&trace, steer_max, 6.0);
    println!("SPEC 5: slip {slip:.3} rad, yaw-rate excess {yaw:.3} rad/s");
    assert!(slip > 1.0 && yaw > 8.0, "SPEC 5's NMPC held the bend: slip {slip} rad, yaw {yaw} rad/s");
}
