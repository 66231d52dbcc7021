//! Random states, including NaN and infinities, give an error or a finite command inside the
//! limits: never a panic.

use kfc_core::{Controller, FlatSample, Kfc, Params, PathKfc, PathSettings, Reference, Settings, State, StepError};
use proptest::prelude::*;

struct Fixed(FlatSample);

impl Reference for Fixed {
    fn sample(&mut self, _t_s: f64) -> FlatSample {
        self.0
    }
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -50.0f64..50.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => proptest::num::f64::ANY,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn random_states_give_an_error_or_a_finite_command_inside_the_limits(
        x in any_f64(), y in any_f64(), th in any_f64(), v in any_f64(),
        r in proptest::array::uniform6(any_f64()),
        rt in any_f64(),
        t in any_f64(),
    ) {
        let params = Params::default();
        let mut kfc = Kfc::new(params, Settings::default()).unwrap();
        let mut path = PathKfc::new(params, PathSettings { slip_filter_s: 0.05, ..PathSettings::default() }).unwrap();
        let state = State { x_m: x, y_m: y, theta_rad: th, v_mps: v };
        let sample = FlatSample { t_s: rt, x_m: r[0], y_m: r[1], vx_mps: r[2], vy_mps: r[3], ax_mps2: r[4], ay_mps2: r[5] };
        kfc.reset(0.0, &State::default());
        path.reset(0.0, &State::default());
        let controllers: [&mut dyn Controller; 2] = [&mut kfc, &mut path];
        for c in controllers {
        for k in 0..3 {
            match c.step(t + k as f64 * 0.01, &state, &mut Fixed(sample)) {
                Ok(out) => {
                    let c = out.command;
                    prop_assert!(c.is_finite());
                    prop_assert!(c.steer_rad.abs() <= params.steer_max_rad);
                    prop_assert!(c.speed_mps >= params.speed_min_mps && c.speed_mps <= params.speed_max_mps);
                    prop_assert!(c.accel_mps2.abs() <= params.accel_max_mps2);
                }
                Err(e) => prop_assert!(matches!(e, StepError::NonFiniteState | StepError::NonFiniteReference | StepError::NonFiniteTime)),
            }
        }
        }
    }
}

#[test]
fn non_finite_inputs_are_named_errors() {
    let mut kfc = Kfc::new(Params::default(), Settings::default()).unwrap();
    let good = FlatSample { vx_mps: 1.0, ..Default::default() };
    let nan_state = State { x_m: f64::NAN, ..State::default() };
    assert_eq!(kfc.step(0.0, &nan_state, &mut Fixed(good)), Err(StepError::NonFiniteState));
    let bad_ref = FlatSample { ay_mps2: f64::INFINITY, ..good };
    assert_eq!(kfc.step(0.0, &State::default(), &mut Fixed(bad_ref)), Err(StepError::NonFiniteReference));
    assert_eq!(kfc.step(f64::NAN, &State::default(), &mut Fixed(good)), Err(StepError::NonFiniteTime));
}

#[test]
fn invalid_settings_are_rejected_by_name() {
    let e = Kfc::new(Params::default(), Settings { k2: -1.0, ..Settings::default() }).unwrap_err();
    assert_eq!(e.to_string(), "setting `k2` must be finite and > 0");
    let e = Kfc::new(Params { lf_m: 0.0, ..Params::default() }, Settings::default()).unwrap_err();
    assert!(e.to_string().contains("lf_m"));
    let mut kfc = Kfc::new(Params::default(), Settings::default()).unwrap();
    assert!(kfc.set_settings(Settings { v_threshold_mps: f64::NAN, ..Settings::default() }).is_err());
    assert_eq!(*kfc.settings(), Settings::default());
}

#[test]
fn low_speed_uses_the_threshold_and_saturation_is_reported() {
    let mut kfc = Kfc::new(Params::default(), Settings::default()).unwrap();
    let far = FlatSample { x_m: 0.0, y_m: 50.0, vx_mps: 5.0, ..Default::default() };
    let out = kfc.step(0.0, &State::default(), &mut Fixed(far)).unwrap();
    assert!(out.status.threshold_active);
    assert!(out.status.steer_saturated);
    assert_eq!(out.command.steer_rad, Params::default().steer_max_rad);
}

#[test]
fn path_kfc_settings_are_validated_by_name() {
    let e = PathKfc::new(Params::default(), PathSettings { k_i: -1.0, ..PathSettings::default() }).unwrap_err();
    assert_eq!(e.to_string(), "setting `k_i` must be finite and >= 0");
    let e =
        PathKfc::new(Params::default(), PathSettings { omega_n_radps: 0.0, ..PathSettings::default() }).unwrap_err();
    assert!(e.to_string().contains("omega_n_radps"));
}

/// A reference that answers a good sample except at the calls listed, where the sample has a
/// NaN in `field` (0: t_s, 1..=6: x .. ay).
struct Faulty {
    good: FlatSample,
    calls: usize,
    bad_from: usize,
    field: usize,
}

impl Reference for Faulty {
    fn sample(&mut self, t_s: f64) -> FlatSample {
        self.calls += 1;
        let mut s = FlatSample { t_s, ..self.good };
        if self.calls > self.bad_from {
            let f = [&mut s.t_s, &mut s.x_m, &mut s.y_m, &mut s.vx_mps, &mut s.vy_mps, &mut s.ax_mps2, &mut s.ay_mps2];
            *f[self.field] = f64::NAN;
        }
        s
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn a_reference_that_turns_non_finite_in_any_field_is_an_error_and_leaves_the_controller_as_it_was(
        field in 0usize..7, bad_from in 0usize..40,
    ) {
        let params = Params::default();
        let good = FlatSample { x_m: 0.0, y_m: 0.0, vx_mps: 5.0, ..FlatSample::default() };
        let state = State { x_m: 0.0, y_m: 0.1, theta_rad: 0.0, v_mps: 5.0 };
        let mut path = PathKfc::new(params, PathSettings::default()).unwrap();
        path.reset(0.0, &state);
        let mut reference = Faulty { good, calls: 0, bad_from, field };
        for k in 0..6 {
            let before = format!("{path:?}");
            match path.step(k as f64 * 0.01, &state, &mut reference) {
                Ok(out) => prop_assert!(out.command.is_finite()),
                Err(e) => {
                    prop_assert_eq!(e, StepError::NonFiniteReference);
                    prop_assert_eq!(before, format!("{path:?}"), "a failed step changed the controller");
                }
            }
        }
    }
}

#[test]
fn a_nan_reference_time_is_a_reference_error_not_a_panic() {
    let mut path = PathKfc::new(Params::default(), PathSettings::default()).unwrap();
    let bad = FlatSample { t_s: f64::NAN, vx_mps: 5.0, ..FlatSample::default() };
    let state = State { v_mps: 5.0, ..State::default() };
    path.reset(0.0, &state);
    for k in 0..3 {
        assert_eq!(path.step(k as f64 * 0.01, &state, &mut Fixed(bad)), Err(StepError::NonFiniteReference));
    }
}
