//! The dynamic single-track plant: actuator limits, steady turns, braking, reset.

use kfc_core::{Command, DriveMode, State};
use kfc_sim::{DynamicParams, DynamicPlant, SimPlant};

const DT_S: f64 = 0.001;

fn plant() -> DynamicPlant {
    DynamicPlant::new(DynamicParams::default()).unwrap()
}

fn drive(speed_mps: f64, steer_rad: f64) -> Command {
    Command { speed_mps, steer_rad, accel_mps2: 0.0, mode: DriveMode::Drive }
}

fn at_speed(v_mps: f64) -> State {
    State { x_m: 0.0, y_m: 0.0, theta_rad: 0.0, v_mps }
}

/// Drive `seconds` with `command`, then return the mean rear-axle path curvature `r / |v_P|` over
/// the following second.
fn steady_curvature(p: &mut DynamicPlant, command: &Command, seconds: f64) -> f64 {
    for _ in 0..(seconds / DT_S) as usize {
        p.advance(command, DT_S);
    }
    let mut sum = 0.0;
    for _ in 0..1000 {
        p.advance(command, DT_S);
        let speed = p.rear_forward_speed_mps().hypot(p.rear_lateral_speed_mps());
        sum += p.yaw_rate_radps() / speed;
    }
    sum / 1000.0
}

#[test]
fn straight_line_acceleration_respects_a_max_and_the_power_limit() {
    let params = DynamicParams::default();
    let mut p = plant();
    p.reset(&at_speed(0.0));
    let mut v = p.dynamic_state().v_mps;
    let mut reached_switch_at = None;
    for k in 0..8000 {
        p.advance(&drive(20.0, 0.0), DT_S);
        let v_next = p.dynamic_state().v_mps;
        let accel = (v_next - v) / DT_S;
        let limit = if v > params.v_switch_mps {
            params.accel_max_mps2 * params.v_switch_mps / v
        } else {
            params.accel_max_mps2
        };
        assert!(accel <= limit + 1e-6, "step {k}: a = {accel} above {limit} at v = {v}");
        assert!(v_next <= params.speed_max_mps);
        if reached_switch_at.is_none() && v_next >= params.v_switch_mps {
            reached_switch_at = Some(k);
        }
        v = v_next;
    }
    // Full acceleration up to v_switch: 7.319 / 9.51 = 0.77 s (+ the P loop's small tail, none here).
    let t_switch = reached_switch_at.unwrap() as f64 * DT_S;
    assert!((t_switch - params.v_switch_mps / params.accel_max_mps2).abs() < 0.01, "{t_switch}");
    // Power-limited phase v dv = a_max v_switch dt, then the P loop's tail: above 19 m/s in 8 s.
    assert!(v > 19.0 && v <= 20.0, "{v}");
    let s = p.state();
    assert!(s.y_m.abs() < 1e-9 && s.theta_rad.abs() < 1e-12);
}

#[test]
fn steady_circle_at_low_speed_matches_the_kinematic_radius() {
    let params = DynamicParams::default();
    let l = params.wheelbase_m();
    // Kinematic branch (0.3 m/s), full lock: exactly tan δ / L.
    let mut p = plant();
    p.reset(&at_speed(0.3));
    let kappa = steady_curvature(&mut p, &drive(0.3, params.steer_max_rad), 3.0);
    let expected = params.steer_max_rad.tan() / l;
    assert!((kappa / expected - 1.0).abs() < 0.005, "κ = {kappa}, kinematic {expected}");
    // Dynamic branch at 1.5 m/s, small angle: the linear single-track car's steady curvature is
    // δ / (L + K u²) with the understeer gradient K = (1 / C_Sf − 1 / C_Sr) / (μ g) (cornering
    // stiffness per normal load, f1tenth_gym's tyres): 1.9 % below the kinematic tan δ / L.
    let mut p = plant();
    p.reset(&at_speed(1.5));
    let kappa = steady_curvature(&mut p, &drive(1.5, 0.1), 3.0);
    let ratio = kappa / (0.1_f64.tan() / l);
    let expected = l / (l + understeer_gradient(&params) * 1.5 * 1.5);
    assert!((ratio - expected).abs() < 0.005, "κ / kinematic = {ratio}, linear understeer {expected}");
}

/// The linear single-track model's understeer gradient, rad per m/s².
fn understeer_gradient(params: &DynamicParams) -> f64 {
    (1.0 / params.c_sf_per_rad - 1.0 / params.c_sr_per_rad) / (params.mu * 9.81)
}

#[test]
fn at_high_speed_the_car_understeers_as_the_linear_model_says() {
    // 10 m/s, δ = 0.02 rad: 3 m/s² of lateral acceleration, within the tyres' linear range; the
    // curvature is about half the kinematic one (K u² = 0.28 m against L = 0.33 m).
    let params = DynamicParams::default();
    let l = params.wheelbase_m();
    let mut p = plant();
    p.reset(&at_speed(10.0));
    let kappa = steady_curvature(&mut p, &drive(10.0, 0.02), 3.0);
    let ratio = kappa / (0.02_f64.tan() / l);
    let expected = l / (l + understeer_gradient(&params) * 100.0);
    assert!((ratio / expected - 1.0).abs() < 0.03, "κ / kinematic = {ratio}, linear understeer {expected}");
    // The rear axle slips outwards: its velocity is no longer along the body axis.
    let rear_slip = p.rear_lateral_speed_mps().atan2(p.rear_forward_speed_mps());
    assert!(rear_slip.abs() > 1e-3, "rear slip {rear_slip} rad");
}

#[test]
fn a_step_to_full_lock_at_high_speed_spins_the_car() {
    // Full lock at 10 m/s asks for 135 m/s² on the kinematic circle, 13 times μ g: both axles
    // saturate and the rear lets go (observed: β beyond 1 rad within 2 s). This is why the
    // controllers' steering-rate limit and kfc-path's governor matter.
    let params = DynamicParams::default();
    let mut p = plant();
    p.reset(&at_speed(10.0));
    for _ in 0..(2.0 / DT_S) as usize {
        p.advance(&drive(10.0, params.steer_max_rad), DT_S);
    }
    let beta = p.dynamic_state().beta_rad;
    assert!(beta.abs() > 1.0, "β = {beta} rad: the car did not spin");
    // The speed loop still holds the commanded rear-axle speed's CG value.
    let ratio = params.steer_max_rad.tan() * params.lr_m / params.wheelbase_m();
    let cg_speed = p.dynamic_state().v_mps;
    assert!((cg_speed - 10.0 * (1.0 + ratio * ratio).sqrt()).abs() < 1e-3, "the speed loop holds {cg_speed}");
}

#[test]
fn steering_rate_never_exceeds_its_limit() {
    let params = DynamicParams::default();
    let mut p = plant();
    p.reset(&at_speed(5.0));
    let mut delta = p.steer_rad();
    for k in 0..4000 {
        let target = if (k / 150) % 2 == 0 { 1.0 } else { -1.0 };
        p.advance(&drive(5.0, target), DT_S);
        let rate = (p.steer_rad() - delta) / DT_S;
        assert!(rate.abs() <= params.steer_rate_max_radps + 1e-9, "step {k}: {rate} rad/s");
        assert!(p.steer_rad().abs() <= params.steer_max_rad);
        assert!(p.steer_rate_radps().abs() <= params.steer_rate_max_radps);
        delta = p.steer_rad();
    }
    // A commanded step larger than the lock ends at the lock.
    for _ in 0..300 {
        p.advance(&drive(5.0, 1.0), DT_S);
    }
    assert!((p.steer_rad() - params.steer_max_rad).abs() < 1e-9);
}

#[test]
fn starting_from_rest_at_full_lock_gives_no_nan() {
    let params = DynamicParams::default();
    for speed in [0.0, 0.4, 0.75, 3.0, 12.0, 20.0, -3.0] {
        let mut p = plant();
        p.reset(&at_speed(0.0));
        for k in 0..10_000 {
            let steer = if k < 5000 { params.steer_max_rad } else { -params.steer_max_rad };
            p.advance(&drive(speed, steer), DT_S);
            assert!(p.dynamic_state().is_finite(), "speed {speed}, step {k}: {:?}", p.dynamic_state());
            assert!(p.yaw_rate_radps().abs() < 50.0, "speed {speed}, step {k}: {:?}", p.dynamic_state());
        }
        // The loop holds the CG speed at the slip-free value of the commanded rear-axle speed.
        let ratio = params.steer_max_rad.tan() * params.lr_m / params.wheelbase_m();
        let target = (speed * (1.0 + ratio * ratio).sqrt()).min(params.speed_max_mps);
        assert!((p.dynamic_state().v_mps - target).abs() < 1e-3, "speed {speed}: {:?}", p.dynamic_state());
    }
    // Idle at rest stays put.
    let mut p = plant();
    p.reset(&at_speed(0.0));
    for _ in 0..1000 {
        p.advance(&Command { mode: DriveMode::Idle, ..drive(5.0, 0.3) }, DT_S);
    }
    assert_eq!(p.state(), at_speed(0.0));
}

#[test]
fn brake_stops_the_car_without_reversing() {
    let params = DynamicParams::default();
    let mut p = plant();
    p.reset(&at_speed(10.0));
    let mut t_stop = None;
    for k in 0..3000 {
        p.advance(&Command::brake(0.0), DT_S);
        let u = p.state().v_mps;
        assert!(u >= -1e-9, "reversing at step {k}: {u}");
        if t_stop.is_none() && u < 0.01 {
            t_stop = Some(k as f64 * DT_S);
        }
    }
    // Full braking takes 10 / 9.51 = 1.05 s, then the P loop (19 1/s) takes the last 0.5 m/s.
    let t_stop = t_stop.unwrap();
    assert!(t_stop < 10.0 / params.accel_max_mps2 + 0.3, "{t_stop}");
    let x = p.state().x_m;
    let full_braking_m = 100.0 / (2.0 * params.accel_max_mps2);
    assert!(x > full_braking_m - 0.01 && x < full_braking_m + 0.1, "stopped after {x} m");
    // Braking in a turn also stops.
    let mut p = plant();
    p.reset(&at_speed(8.0));
    for _ in 0..3000 {
        p.advance(&Command::brake(params.steer_max_rad), DT_S);
    }
    assert!(p.state().v_mps.abs() < 0.01 && p.dynamic_state().is_finite());
}

#[test]
fn reset_puts_the_rear_axle_where_asked() {
    let params = DynamicParams::default();
    let mut p = plant();
    p.advance(&drive(5.0, 0.3), 1.0);
    let target = State { x_m: 1.5, y_m: -2.0, theta_rad: 0.7, v_mps: 3.0 };
    p.reset(&target);
    let s = p.state();
    assert!((s.x_m - 1.5).abs() < 1e-12 && (s.y_m + 2.0).abs() < 1e-12, "{s:?}");
    assert!((s.theta_rad - 0.7).abs() < 1e-12 && (s.v_mps - 3.0).abs() < 1e-12, "{s:?}");
    let x = p.dynamic_state();
    assert!((x.sx_m - (1.5 + params.lr_m * 0.7_f64.cos())).abs() < 1e-12);
    assert!((x.sy_m - (-2.0 + params.lr_m * 0.7_f64.sin())).abs() < 1e-12);
    assert_eq!((x.delta_rad, x.r_radps, x.beta_rad), (0.0, 0.0, 0.0));
    assert_eq!(p.steer_rad(), 0.0);
    assert_eq!(p.yaw_rate_radps(), 0.0);
    // Driving straight on keeps the rear axle on the line through it.
    for _ in 0..1000 {
        p.advance(&drive(3.0, 0.0), DT_S);
    }
    let s = p.state();
    assert!(((s.y_m + 2.0) - (s.x_m - 1.5) * 0.7_f64.tan()).abs() < 1e-9);
    assert!((s.x_m - 1.5).hypot(s.y_m + 2.0) - 3.0 < 1e-6);
}
