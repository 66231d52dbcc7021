//! From a lateral offset the KFC's error follows the linear error dynamics `ë + K3 ė + K4 e = 0`.

use kfc_bicycle::{Input, model};
use kfc_core::{Controller, FlatSample, Kfc, Params, Reference, Settings, State};

/// A reference moving along +x at constant speed.
struct Line {
    speed_mps: f64,
}

impl Reference for Line {
    fn sample(&mut self, t_s: f64) -> FlatSample {
        FlatSample { t_s, x_m: self.speed_mps * t_s, vx_mps: self.speed_mps, ..Default::default() }
    }
}

/// Drive the perfect kinematic bicycle (commanded speed applied at once, RK4) at 100 Hz.
fn drive(settings: Settings, start: State, seconds: f64) -> Vec<(f64, f64, f64)> {
    let params = Params::default();
    let mut kfc = Kfc::new(params, settings).unwrap();
    let mut line = Line { speed_mps: 5.0 };
    kfc.reset(0.0, &start);
    let mut x = start;
    let dt = 0.01;
    let mut out = Vec::new();
    for k in 0..(seconds / dt) as usize {
        let t = k as f64 * dt;
        let r = line.sample(t);
        out.push((t, x.y_m - r.y_m, x.x_m - r.x_m));
        let cmd = kfc.step(t, &x, &mut line).unwrap().command;
        x.v_mps = cmd.speed_mps;
        for _ in 0..10 {
            x = model::rk4_step(&params, &x, &Input { a_mps2: 0.0, delta_rad: cmd.steer_rad }, dt / 10.0);
        }
    }
    out
}

#[test]
fn error_decays_from_one_metre_offset_inside_the_linear_envelope() {
    let settings = Settings::default();
    // Critically damped: K3 = 2ω, K4 = ω². From e(0) = 1, ė(0) = 0: e(t) = (1 + ωt) e^{−ωt}.
    let omega = settings.k4.sqrt();
    assert!((settings.k3 - 2.0 * omega).abs() < 1e-12, "the defaults are critically damped");
    let start = State { x_m: 0.0, y_m: 1.0, theta_rad: 0.0, v_mps: 5.0 };
    for (t, e_lat, e_long) in drive(settings, start, 8.0) {
        let envelope = (1.0 + omega * t) * (-omega * t).exp();
        assert!(e_lat.abs() <= envelope + 0.01, "t = {t:.2}: lateral error {e_lat:.4} above envelope {envelope:.4}");
        assert!(e_lat >= -0.01, "t = {t:.2}: critically damped error overshoots ({e_lat:.4})");
        assert!(e_long.abs() < 0.05, "t = {t:.2}: along-track error {e_long:.4}");
        if t > 6.0 {
            assert!(e_lat.abs() < 0.01, "t = {t:.2}: {e_lat}");
        }
    }
}

#[test]
fn faster_gains_decay_faster() {
    let start = State { x_m: 0.0, y_m: 1.0, theta_rad: 0.0, v_mps: 5.0 };
    let slow = drive(Settings::critically_damped(1.0), start, 3.0);
    let fast = drive(Settings::critically_damped(2.5), start, 3.0);
    let (s, f) = (slow.last().unwrap().1.abs(), fast.last().unwrap().1.abs());
    assert!(f < s, "fast {f} vs slow {s}");
}
