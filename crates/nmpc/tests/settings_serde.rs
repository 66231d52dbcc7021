//! Settings can be set from TOML/JSON: every field optional, unknown fields rejected.

use kfc_nmpc::{QpForm, Settings};

#[test]
fn partial_settings_fill_defaults_and_unknown_fields_are_rejected() {
    let s: Settings = serde_json::from_str(r#"{ "horizon": 20, "dt_s": 0.05, "form": "sparse" }"#).unwrap();
    assert_eq!(s, Settings { horizon: 20, dt_s: 0.05, form: QpForm::Sparse, ..Settings::default() });
    assert!(serde_json::from_str::<Settings>(r#"{ "horizn": 20 }"#).is_err());
}
