//! kfc-path's unit tests.

use super::*;
use core::f64::consts::FRAC_PI_2;
use kfc_bicycle::Circle;

fn on_circle(r: f64, v: f64) -> State {
    State { x_m: r, y_m: 0.0, theta_rad: core::f64::consts::FRAC_PI_2, v_mps: v }
}

#[test]
fn the_governor_caps_the_speed_in_a_bend_the_tyres_cannot_take() {
    // A 2 m circle at 8 m/s asks for 32 m/s²; the governor allows sqrt(a_y,max · r).
    let settings = PathSettings::default();
    let mut c = PathKfc::new(Params::default(), settings).unwrap();
    let mut reference = Circle { radius_m: 2.0, speed_mps: 8.0 };
    c.reset(0.0, &on_circle(2.0, 8.0));
    let out = c.step(0.0, &on_circle(2.0, 8.0), &mut reference).unwrap();
    let cap = (settings.governor_lateral_grip * Params::default().grip_mps2() * 2.0).sqrt();
    assert!(out.command.speed_mps <= cap + 1e-9, "{} above {cap}", out.command.speed_mps);
    // Off, the speed command stays near the reference's speed.
    let mut free = PathKfc::new(Params::default(), PathSettings { governor_lateral_grip: 0.0, ..settings }).unwrap();
    free.reset(0.0, &on_circle(2.0, 8.0));
    let out = free.step(0.0, &on_circle(2.0, 8.0), &mut reference).unwrap();
    assert!(out.command.speed_mps > 7.0, "{}", out.command.speed_mps);
}

#[test]
fn the_governor_leaves_a_gentle_bend_alone() {
    // 50 m at 8 m/s: 1.3 m/s², far below a_y,max; the command follows the reference.
    let mut c = PathKfc::new(Params::default(), PathSettings::default()).unwrap();
    let mut reference = Circle { radius_m: 50.0, speed_mps: 8.0 };
    c.reset(0.0, &on_circle(50.0, 8.0));
    let out = c.step(0.0, &on_circle(50.0, 8.0), &mut reference).unwrap();
    assert!((out.command.speed_mps - 8.0).abs() < 0.1, "{}", out.command.speed_mps);
}

#[test]
fn yaw_damping_counter_steers_a_car_that_rotates_faster_than_it_steers() {
    // On a straight reference the car keeps its line but its heading turns left at 1 rad/s
    // (the rear sliding out) while it steers straight: the damped law steers right of the
    // undamped one, by about K_ψ · 1 rad/s · L / V.
    let run = |yaw_damping: f64| {
        let settings = PathSettings { yaw_damping, delay_s: 0.0, ..PathSettings::default() };
        let mut c = PathKfc::new(Params::default(), settings).unwrap();
        let mut reference = Circle { radius_m: 1e6, speed_mps: 5.0 };
        let mut steer = 0.0;
        for k in 0..6 {
            let t = k as f64 * 0.01;
            let state =
                State { x_m: 1e6, y_m: 5.0 * t, theta_rad: core::f64::consts::FRAC_PI_2 + 0.01 * k as f64, v_mps: 5.0 };
            if k == 0 {
                c.reset(t, &state);
            }
            steer = c.step(t, &state, &mut reference).unwrap().command.steer_rad;
        }
        steer
    };
    let (damped, undamped) = (run(3.0), run(0.0));
    let l = Params::default().wheelbase_m();
    assert!(damped < undamped - 0.5 * 3.0 * l / 5.0, "damped {damped}, undamped {undamped}");
}

#[test]
fn heading_noise_shakes_the_steering_less_with_the_fitted_yaw_rate() {
    // Straight reference at 8 m/s, the car on it, its measured heading with white noise of
    // 0.005 rad (the simulator's estimator): the yaw damping sees only noise. The fit over six
    // headings moves the command less from step to step than the old filtered difference
    // quotient (issue 20: a ±0.03 rad square wave at 50 Hz): 0.015 against 0.022 rad per step
    // (the rest is the heading noise through the cross-track rate, which both share).
    let mean_step = |settings: PathSettings| {
        let mut c = PathKfc::new(Params::default(), settings).unwrap();
        let mut reference = Circle { radius_m: 1e6, speed_mps: 8.0 };
        let mut gauss = super::yaw::test_gauss(7);
        let (mut last, mut sum, mut count) = (0.0, 0.0, 0.0);
        for k in 0..2000 {
            let t = k as f64 * 0.01;
            let theta = core::f64::consts::FRAC_PI_2 + 0.005 * gauss();
            let state = State { x_m: 1e6, y_m: 8.0 * t, theta_rad: theta, v_mps: 8.0 };
            if k == 0 {
                c.reset(t, &state);
            }
            let steer = c.step(t, &state, &mut reference).unwrap().command.steer_rad;
            if k > 100 {
                sum += (steer - last).abs();
                count += 1.0;
            }
            last = steer;
        }
        sum / count
    };
    let unshrunk = PathSettings { yaw_shrink_sigmas: 0.0, ..PathSettings::default() };
    let fitted = mean_step(unshrunk);
    let old = mean_step(PathSettings { yaw_window_s: 0.01, yaw_filter_s: 0.02, ..unshrunk });
    assert!(fitted < 0.8 * old, "fitted {fitted} rad per step, old {old}");
}

/// kfc-path on a straight reference at `v` m/s, the car on it with its measured heading noisy
/// (white, `sigma` rad) for `quiet` steps and then turning left at `slide_radps` beyond what it
/// steers for `slide` steps: the mean step-to-step change of the steering command over the quiet
/// steps after the first second, and the last command.
fn noisy_straight(settings: PathSettings, sigma: f64, quiet: usize, slide: usize, slide_radps: f64) -> (f64, f64) {
    let v = 8.0;
    let mut c = PathKfc::new(Params::default(), settings).unwrap();
    let mut reference = Circle { radius_m: 1e6, speed_mps: v };
    let mut gauss = super::yaw::test_gauss(7);
    let (mut last, mut sum, mut count, mut turned) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..quiet + slide {
        let t = k as f64 * 0.01;
        if k >= quiet {
            turned += slide_radps * 0.01;
        }
        let theta = FRAC_PI_2 + sigma * gauss() + turned;
        let state = State { x_m: 1e6, y_m: v * t, theta_rad: theta, v_mps: v };
        if k == 0 {
            c.reset(t, &state);
        }
        let steer = c.step(t, &state, &mut reference).unwrap().command.steer_rad;
        if k > 100 && k < quiet {
            sum += (steer - last).abs();
            count += 1.0;
        }
        last = steer;
    }
    (sum / count.max(1.0), last)
}

#[test]
fn the_yaw_damping_leaves_the_heading_noise_alone_but_not_a_slide() {
    // Heading noise of 0.005 rad (the simulator's estimator): with the excess yaw rate shrunk
    // by its own measured noise the command moves less from step to step than with the
    // estimate as it is (issue 20's chatter)...
    let shrunk = PathSettings::default();
    let raw = PathSettings { yaw_shrink_sigmas: 0.0, ..shrunk };
    let (quiet_shrunk, _) = noisy_straight(shrunk, 0.005, 2000, 0, 0.0);
    let (quiet_raw, _) = noisy_straight(raw, 0.005, 2000, 0, 0.0);
    assert!(quiet_shrunk < 0.7 * quiet_raw, "shrunk {quiet_shrunk} rad per step, raw {quiet_raw}");
    // The counter-steer is the mean of two steps' (stop 32): 0.0059 rad per step here, 0.0090
    // with this step's alone (0.0094 and 0.0150 without the shrinkage).
    assert!(quiet_shrunk < 0.007, "shrunk {quiet_shrunk} rad per step");
    // ... but a car whose heading starts turning at 1 rad/s more than it steers (the rear
    // sliding out), 0.1 s into the slide, is counter-steered (by about half of
    // K_ψ · 1 rad/s · L / V against the undamped law, which also steers against the heading) as
    // much as with the raw estimate.
    let undamped = PathSettings { yaw_damping: 0.0, ..shrunk };
    let (_, steer_shrunk) = noisy_straight(shrunk, 0.005, 300, 10, 1.0);
    let (_, steer_raw) = noisy_straight(raw, 0.005, 300, 10, 1.0);
    let (_, steer_free) = noisy_straight(undamped, 0.005, 300, 10, 1.0);
    let full = shrunk.yaw_damping * 1.0 * Params::default().wheelbase_m() / 8.0;
    assert!(steer_raw < steer_free - 0.4 * full, "raw {steer_raw}, undamped {steer_free}, full {full}");
    let (counter_shrunk, counter_raw) = (steer_free - steer_shrunk, steer_free - steer_raw);
    assert!(counter_shrunk > 0.9 * counter_raw, "counter-steer shrunk {counter_shrunk}, raw {counter_raw}");
}

#[test]
fn a_yaw_window_beyond_the_buffer_is_refused() {
    let s = PathSettings { yaw_window_s: 0.2, ..PathSettings::default() };
    assert!(matches!(s.validate(), Err(SettingsError::AtMost { name: "yaw_window_s", .. })));
}

/// A straight reference along x at `v0_mps` with one burst of acceleration `accel_mps2` over
/// `[t0_s, t0_s + burst_s]` (the bump a spline puts at a planner's acceleration switch).
struct Burst {
    v0_mps: f64,
    accel_mps2: f64,
    t0_s: f64,
    burst_s: f64,
}

impl Reference for Burst {
    fn sample(&mut self, t_s: f64) -> FlatSample {
        let tau = (t_s - self.t0_s).clamp(0.0, self.burst_s);
        let v = self.v0_mps + self.accel_mps2 * tau;
        // ∫v: the burst's parabola, then the higher speed after it.
        let x = self.v0_mps * t_s + self.accel_mps2 * (0.5 * tau * tau + tau * (t_s - self.t0_s - tau).max(0.0));
        let a = if t_s > self.t0_s && t_s < self.t0_s + self.burst_s { self.accel_mps2 } else { 0.0 };
        FlatSample { t_s, x_m: x, y_m: 0.0, vx_mps: v, vy_mps: 0.0, ax_mps2: a, ay_mps2: 0.0 }
    }
}

#[test]
fn a_short_burst_of_planned_acceleration_is_led_by_its_mean_not_its_peak() {
    // 10 m/s² for 40 ms (+0.4 m/s) at 8 m/s from 1 s, the car on the reference at 0.96 s (its
    // 30 ms delay puts the point it tracks 10 ms before the burst). The lead of the
    // acceleration at the point would be τ_up · 10 = 2.1 m/s above the reference's speed; the
    // mean over the next τ_up / 2 asks the 0.4 m/s within that window: τ_up · 0.4 / 0.105 =
    // 0.8 m/s. After the burst, on the steady speed, no lead at all.
    let settings = PathSettings::default();
    let mut reference = Burst { v0_mps: 8.0, accel_mps2: 10.0, t0_s: 1.0, burst_s: 0.04 };
    let command_at = |t: f64, reference: &mut Burst| {
        let mut c = PathKfc::new(Params::default(), settings).unwrap();
        let r = reference.sample(t);
        let state = State { x_m: r.x_m, y_m: 0.0, theta_rad: 0.0, v_mps: r.speed_mps() };
        c.reset(t, &state);
        let out = c.step(t, &state, reference).unwrap();
        (out.command.speed_mps, reference.sample(t + settings.delay_s).speed_mps())
    };
    let (speed, v_ref) = command_at(0.96, &mut reference);
    let lead = speed - v_ref;
    let expected = settings.speed_lead_up_s * 0.4 / (0.5 * settings.speed_lead_up_s);
    assert!(lead > 0.7 * expected && lead < 1.2 * expected, "lead {lead} m/s, expected about {expected}");
    let (speed, v_ref) = command_at(1.5, &mut reference);
    assert!((speed - v_ref).abs() < 0.05, "{speed} against {v_ref} on the steady speed");
}

#[test]
fn a_late_car_catches_up_in_a_bend_the_reference_takes_within_the_tyres() {
    // A 20 m circle at 12.5 m/s (7.8 m/s², 0.76 μ g): the car 2 m behind the time law asks the
    // full catch-up, and the governor lets it drive up to `governor_catch_up_grip` of the grip
    // in the bend, not the `governor_lateral_grip` it keeps where a reference asks more.
    let (r, v) = (20.0, 12.5);
    let command = |settings: PathSettings| {
        let mut c = PathKfc::new(Params::default(), settings).unwrap();
        let mut reference = Circle { radius_m: r, speed_mps: v };
        let behind = -2.0 / r;
        let state = State { x_m: r * behind.cos(), y_m: r * behind.sin(), theta_rad: behind + FRAC_PI_2, v_mps: v };
        c.reset(0.0, &state);
        c.step(0.0, &state, &mut reference).unwrap().command.speed_mps
    };
    let settings = PathSettings::default();
    let grip = Params::default().grip_mps2();
    let (catch_up, lateral) =
        ((settings.governor_catch_up_grip * grip * r).sqrt(), (settings.governor_lateral_grip * grip * r).sqrt());
    let speed = command(settings);
    assert!(speed > lateral + 0.2 && speed <= catch_up + 1e-9, "{speed} m/s: caps {lateral} and {catch_up}");
    let held = command(PathSettings { governor_catch_up_grip: settings.governor_lateral_grip, ..settings });
    assert!(held <= lateral + 1e-9, "{held} above {lateral}");
}

#[test]
fn a_lag_beyond_the_near_band_is_caught_up_faster_on_a_straight_only() {
    let p = Params::default();
    let s = PathSettings::default();
    let c = PathKfc::new(p, s).unwrap();
    let near = s.catch_up_gain_per_s;
    // Within `catch_up_near_m` (0.1 m): the gentle gain alone, as before stop 32.
    assert!((c.catch_up_mps(0.05, 8.0, 0.0) - near * 0.05).abs() < 1e-12);
    // Half a metre behind on a straight: the far gain on the 0.4 m beyond the band, and the
    // same ahead of the time law with the sign turned.
    let far = near * 0.5 + (s.catch_up_far_gain_per_s - near) * 0.4;
    assert!((c.catch_up_mps(0.5, 8.0, 0.0) - far).abs() < 1e-12);
    assert!((c.catch_up_mps(-0.5, 8.0, 0.0) + far).abs() < 1e-12);
    // In a bend the plan takes at `catch_up_far_lateral_grip` of the grip (or harder): the gentle
    // gain alone; halfway there, half the far part.
    let kappa = s.catch_up_far_lateral_grip * p.grip_mps2() / 64.0;
    assert!((c.catch_up_mps(0.5, 8.0, kappa) - near * 0.5).abs() < 1e-12);
    assert!((c.catch_up_mps(0.5, 8.0, -2.0 * kappa) - near * 0.5).abs() < 1e-12);
    assert!((c.catch_up_mps(0.5, 8.0, 0.5 * kappa) - 0.5 * (far + near * 0.5)).abs() < 1e-12);
    // Bounded by `catch_up_mps` either way.
    assert_eq!(c.catch_up_mps(5.0, 8.0, 0.0), s.catch_up_mps);
    assert_eq!(c.catch_up_mps(-5.0, 8.0, 0.0), -s.catch_up_mps);
    // The far gain equal to the near one: one gain throughout (the law before stop 32).
    let one = PathKfc::new(p, PathSettings { catch_up_far_gain_per_s: near, ..s }).unwrap();
    assert!((one.catch_up_mps(0.5, 8.0, 0.0) - near * 0.5).abs() < 1e-12);
}

/// A circle of `radius_m` driven at `speed_mps` at time 0, braking at `brake_mps2` throughout
/// (faster before 0) until it stops.
struct BrakingCircle {
    radius_m: f64,
    speed_mps: f64,
    brake_mps2: f64,
}

impl Reference for BrakingCircle {
    fn sample(&mut self, t_s: f64) -> FlatSample {
        let (r, v0, a) = (self.radius_m, self.speed_mps, self.brake_mps2);
        let t = t_s.min(v0 / a);
        let (v, phi) = (v0 - a * t, (v0 * t - 0.5 * a * t * t) / r);
        let (s, c) = phi.sin_cos();
        let a_t = if t_s < v0 / a { -a } else { 0.0 };
        FlatSample {
            t_s,
            x_m: r * c,
            y_m: r * s,
            vx_mps: -v * s,
            vy_mps: v * c,
            ax_mps2: -a_t * s - v * v / r * c,
            ay_mps2: a_t * c - v * v / r * s,
        }
    }
}

#[test]
fn the_speed_command_brakes_no_harder_than_the_tyres_allow_while_they_turn() {
    // A 20 m bend at 12 m/s (7.2 m/s², 0.7 μ g) that the reference brakes through at 9 m/s²:
    // beyond the rear axle there, which holds about 4 m/s² with the steering error's reserve.
    // The command asks the speed loop for no more (`τ_down` and one period of it below the car's
    // speed); with the floor off it follows the reference's braking, led by `τ_down`.
    let p = Params::default();
    let command = |settings: PathSettings| {
        let mut c = PathKfc::new(p, settings).unwrap();
        let mut reference = BrakingCircle { radius_m: 20.0, speed_mps: 12.0, brake_mps2: 9.0 };
        let state = on_circle(20.0, 12.0);
        c.reset(0.0, &state);
        (c.step(0.0, &state, &mut reference).unwrap().command.speed_mps, c.command_braking_mps2(12.0, 1.0 / 20.0))
    };
    let s = PathSettings::default();
    let (floored, braking) = command(s);
    let expected = 12.0 - braking * (s.speed_lead_down_s + s.dt_s);
    assert!(braking > 3.0 && braking < 5.0, "{braking} m/s² at 0.7 μ g");
    assert!((floored - expected).abs() < 1e-6, "{floored} m/s against the floor {expected}");
    let (free, _) = command(PathSettings { command_brake_grip: 0.0, ..s });
    assert!(free < expected - 0.3, "{free} m/s: the floor off follows the reference's braking");
}
