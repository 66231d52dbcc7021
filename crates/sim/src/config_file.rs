//! The simulator's configuration file (`kfc run/grid/compare --config FILE.toml`): parsed, every
//! section checked, and each error placed at the line of the field it names.
//!
//! [`SimConfig`]'s sections validate where they are used (the NMPC's settings when an NMPC is
//! built, the reference's factor when a feasible reference is planned), so a file could hold a
//! bad `[nmpc]` that a `kfc` run never noticed. [`SimConfig::check`] checks them all at once;
//! [`SimConfig::from_toml`] runs it on a file and names `file:line`, the section and the field.

use std::path::Path;

pub use kfc_stack::ConfigFileError;
use kfc_stack::{ConfigText, FieldOf};

use crate::experiment::{ConfigError, PlantKind, SimConfig, check_plant_mu_scale};
use crate::runner::RunError;

/// A section of a [`SimConfig`] that failed its check: the section (`""` for the top-level
/// fields), the field it names (as data) and the section's own error message.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}{message}", if section.is_empty() { String::new() } else { format!("[{section}] ") })]
pub struct SectionError {
    /// `vehicle`, `kfc`, `kfc_path`, `nmpc`, `fallback`, `run`, or `""` (top level).
    pub section: &'static str,
    /// The field of the section the error is about, if one.
    pub field: Option<String>,
    /// The message of the section's `validate`.
    pub message: String,
}

impl FieldOf for RunError {
    fn field(&self) -> Option<String> {
        match self {
            Self::NotPositive(f) | Self::OutOfRange { field: f, .. } => Some((*f).to_string()),
            Self::Monitor { field, .. } => Some(format!("tick.monitor.{field}")),
            _ => None,
        }
    }
}

impl FieldOf for ConfigError {
    fn field(&self) -> Option<String> {
        match self {
            Self::PlantMuScale(_) => Some("plant_mu_scale".into()),
        }
    }
}

impl FieldOf for SectionError {
    fn field(&self) -> Option<String> {
        self.field.clone()
    }
}

impl SimConfig {
    /// Check every section, used or not by the run at hand: `[vehicle]`, `[kfc]`, `[kfc_path]`,
    /// `[nmpc]`, `[fallback]`, `[run]`, and the top-level `plant_mu_scale`,
    /// `limit_speed_factor` (in (0, 1]), `calibrated_limit`, `delay_steps` and `noise` (as the
    /// run settings of either plant check them).
    ///
    /// # Errors
    /// The first [`SectionError`], in that order.
    pub fn check(&self) -> Result<(), SectionError> {
        fn at<E: std::fmt::Display + FieldOf>(section: &'static str, r: Result<(), E>) -> Result<(), SectionError> {
            r.map_err(|e| SectionError { section, field: e.field(), message: e.to_string() })
        }
        at("vehicle", self.stack.vehicle.validate())?;
        at("kfc", self.stack.kfc.validate())?;
        at("kfc_path", self.stack.kfc_path.validate())?;
        at("nmpc", self.stack.nmpc.validate())?;
        at("fallback", self.stack.fallback.validate())?;
        at("run", self.run.validate())?;
        at("", check_plant_mu_scale(self.plant_mu_scale).map(drop))?;
        at("", kfc_stack::check_limit_speed_factor(self.stack.limit_speed_factor).map(drop))?;
        if let Some(fit) = &self.stack.calibrated_limit {
            fit.validate().map_err(|e| SectionError {
                section: "calibrated_limit",
                field: None,
                message: e.to_string(),
            })?;
        }
        for plant in [PlantKind::Dynamic, PlantKind::Kinematic] {
            at("", self.run_settings(plant).validate())?;
        }
        Ok(())
    }

    /// Parse a configuration file's text and [`check`](SimConfig::check) it; `file` names it in
    /// errors ([`kfc_stack::config_file`], the loader every configuration shares).
    ///
    /// # Errors
    /// [`ConfigFileError`] at the line of the field: a TOML or type error where the TOML parser
    /// stopped, a value out of range at the line of the field its section's check names (else of
    /// the section).
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ConfigFileError> {
        Self::from_text(&ConfigText::new(text, file))
    }

    /// Read and parse a configuration file ([`SimConfig::from_toml`]).
    ///
    /// # Errors
    /// [`ConfigFileError`]: the OS's reason when the file cannot be read, else as
    /// [`SimConfig::from_toml`].
    pub fn load(path: &Path) -> Result<Self, ConfigFileError> {
        Self::from_text(&ConfigText::read(path)?)
    }

    fn from_text(src: &ConfigText) -> Result<Self, ConfigFileError> {
        let config: Self = src.parse()?;
        config.check().map_err(|e| src.error_at(e.section, e.field.as_deref(), &e))?;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use proptest::strategy::Strategy;

    use super::*;

    fn err(text: &str) -> ConfigFileError {
        SimConfig::from_toml(text, "c.toml").unwrap_err()
    }

    #[test]
    fn the_defaults_pass_every_check() {
        assert_eq!(SimConfig::default().check(), Ok(()));
        assert_eq!(SimConfig::from_toml("", "c.toml").unwrap(), SimConfig::default());
    }

    #[test]
    fn a_bad_value_in_each_section_names_its_line_and_field() {
        let cases: [(&str, usize, &str); 13] = [
            (
                "[vehicle]\nmass_kg = 3.7\nmu = -1.0\n",
                4,
                "[vehicle] dynamic vehicle parameter `mu` must be finite and > 0",
            ),
            ("[kfc]\nk1 = -1.0\n", 3, "[kfc] setting `k1`"),
            ("[kfc_path]\nomega_n_radps = 0.0\n", 3, "[kfc_path] setting `omega_n_radps`"),
            ("[nmpc]\nhorizon = 0\n", 3, "[nmpc]"),
            ("[fallback]\nbudget_s = -1.0\n", 3, "[fallback]"),
            ("[run]\nlaps = 2\nrate_hz = 0.0\n", 4, "[run] run setting `rate_hz`"),
            ("[run]\ntimeout_laps = 1e300\n", 3, "`timeout_laps` = 1e300 is out of range"),
            ("plant_mu_scale = 0.0\n", 2, "plant_mu_scale must be finite and in (0, 2], got 0"),
            ("limit_speed_factor = 5.0\n", 2, "limit_speed_factor must be in (0, 1], got 5"),
            ("delay_steps = 4000000000\n", 2, "`delay_steps` = 4000000000.0 is out of range"),
            ("[noise]\nposition_m = -1.0\n", 3, "noise.position_m"),
            ("[vehicle]\nmass = 3\n", 3, "[vehicle] mass: unknown field `mass`"),
            ("[run]\nlaps = \"x\"\n", 3, "[run] laps: invalid type: string \"x\", expected u32"),
        ];
        for (body, line, want) in cases {
            let e = err(&format!("# a comment\n{body}"));
            assert_eq!(e.line, Some(line), "{body}: {e}");
            assert!(e.to_string().starts_with(&format!("c.toml:{line}: ")), "{body}: {e}");
            assert!(e.message.contains(want), "{body}: {e}");
        }
    }

    #[test]
    fn a_field_of_a_section_in_dotted_form_is_placed_too() {
        let e = err("run.rate_hz = 0.0\n");
        assert_eq!(e.line, Some(1), "{e}");
        let e = err("[run]\n\n[run.noise]\nspeed_mps = -2.0\n");
        assert_eq!(e.line, Some(4), "{e}");
    }

    /// A valid file with every section: the defaults written out.
    fn full_file() -> String {
        let c = SimConfig { noise: Some(crate::NoiseSettings::NONE), delay_steps: Some(1), ..Default::default() };
        toml::to_string(&c).unwrap()
    }

    #[test]
    fn the_defaults_written_out_read_back() {
        let text = full_file();
        for section in ["[vehicle]", "[kfc]", "[kfc_path]", "[nmpc]", "[fallback]", "[run]"] {
            assert!(text.contains(section), "{section} in\n{text}");
        }
        let back = SimConfig::from_toml(&text, "c.toml").unwrap();
        assert_eq!(back.delay_steps, Some(1));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 256, ..Default::default() })]

        /// Mutated valid files: bytes replaced by ones that make numbers, signs, exponents,
        /// strings and table headers. Every outcome is a configuration that passes its checks
        /// or an error at a line of the file.
        #[test]
        fn mutated_files_give_a_checked_config_or_an_error_with_a_line(
            edits in proptest::collection::vec((0usize..100_000, 0usize..16), 1..6),
        ) {
            const BYTES: &[u8; 16] = b"0-e9.=[]\n\"x#,{}1";
            let mut bytes = full_file().into_bytes();
            for (at, b) in edits {
                let i = at % bytes.len();
                bytes[i] = BYTES[b];
            }
            let text = String::from_utf8_lossy(&bytes);
            match SimConfig::from_toml(&text, "m.toml") {
                Ok(c) => proptest::prop_assert!(c.check().is_ok()),
                Err(e) => {
                    let lines = text.lines().count().max(1);
                    proptest::prop_assert!(e.line.is_some_and(|l| l >= 1 && l <= lines + 1), "{e}\n{text}");
                }
            }
        }

        /// Any value of any key of the file: the same.
        #[test]
        fn any_value_of_any_field_gives_a_checked_config_or_an_error_with_a_line(
            pick in 0usize..1000,
            value in proptest::prop_oneof![
                proptest::num::f64::ANY.prop_map(|v| format!("{v:?}")),
                proptest::num::i64::ANY.prop_map(|v| v.to_string()),
                proptest::strategy::Just("nan".to_string()),
                proptest::strategy::Just("-inf".to_string()),
                proptest::strategy::Just("1e300".to_string()),
                proptest::strategy::Just("\"text\"".to_string()),
            ],
        ) {
            let text = full_file();
            let keys: Vec<usize> = text.lines().enumerate().filter(|(_, l)| l.contains(" = ")).map(|(i, _)| i).collect();
            let k = keys[pick % keys.len()];
            let edited: String = text
                .lines()
                .enumerate()
                .map(|(i, l)| if i == k { format!("{} = {value}\n", l.split(" = ").next().unwrap_or("")) } else { format!("{l}\n") })
                .collect();
            match SimConfig::from_toml(&edited, "m.toml") {
                Ok(c) => proptest::prop_assert!(c.check().is_ok()),
                // At the edited line, or at the line of a field the message names (a value that
                // puts a neighbour out of range: a bias needs its time constant, `dynamic_above`
                // must stay above `kinematic_below`).
                Err(e) => {
                    let line = e.line.unwrap_or(0);
                    let key_there = edited.lines().nth(line.saturating_sub(1)).and_then(|l| l.split(" = ").next());
                    let ok = line == k + 1 || key_there.is_some_and(|f| e.message.contains(f.trim()));
                    proptest::prop_assert!(ok, "edited line {}: {}\n{}", k + 1, e, edited);
                }
            }
        }
    }

    #[test]
    fn a_file_that_is_not_toml_names_the_line_where_it_stops() {
        let e = err("[run]\nlaps = 2\nthis is not toml\n");
        assert_eq!(e.line, Some(3), "{e}");
    }
}
