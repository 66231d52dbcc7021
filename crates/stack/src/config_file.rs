//! One loader for every TOML configuration of the stack (`kfc run --config`, `kfc-car`'s and
//! the bridges' `car.toml`): parse with the field path of a bad value recorded as data
//! (`serde_path_to_error`), place it at its line from the parser's own spans, and place the
//! errors of a section's `validate` at the line of the field the error names ([`FieldOf`]).
//!
//! Every error is a [`ConfigFileError`]: `file:line: [section] field: problem`.

use std::collections::BTreeMap;
use std::fmt::Display;
use std::ops::Range;
use std::path::Path;

use serde::de::DeserializeOwned;

/// A configuration that cannot be used: the file, the line of the bad field (or of its section,
/// or none when the problem is not in the file), the field's path (`log.queue`; empty for the
/// file as a whole) and the problem naming the section and the field.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct ConfigFileError {
    /// The file (`<defaults>` when there is none).
    pub file: String,
    /// 1-based line of the field (or its section) in the file.
    pub line: Option<usize>,
    /// The field's path, sections and field joined by `.` (`trajectory.speed_mps`).
    pub field: String,
    /// What is wrong: `[section] field: problem`, or the top-level field and the problem.
    pub message: String,
}

/// The field of its section that a settings error is about, as data (`None`: the section as a
/// whole, or several fields).
pub trait FieldOf {
    /// The field's name within the section, possibly a dotted path (`noise.position_m`).
    fn field(&self) -> Option<String>;
}

impl FieldOf for kfc_core::SettingsError {
    fn field(&self) -> Option<String> {
        match self {
            Self::NotPositive(f) | Self::Negative(f) => Some((*f).to_string()),
            Self::Vehicle(e) => e.field(),
            _ => None,
        }
    }
}

impl FieldOf for kfc_bicycle::ParamsError {
    fn field(&self) -> Option<String> {
        match self {
            Self::NotPositive(f) | Self::Negative(f) => Some((*f).to_string()),
            Self::SteerTooLarge => Some("steer_max_rad".into()),
            Self::SpeedRange => Some("speed_min_mps".into()),
            _ => None,
        }
    }
}

impl FieldOf for kfc_nmpc::SettingsError {
    fn field(&self) -> Option<String> {
        match self {
            Self::NotPositive(f) | Self::Negative(f) | Self::OutOfRange(f, _) => Some((*f).to_string()),
            Self::Vehicle(e) => e.field(),
            _ => None,
        }
    }
}

impl FieldOf for kfc_nmpc::NewError {
    fn field(&self) -> Option<String> {
        match self {
            Self::Settings(e) => e.field(),
            _ => None,
        }
    }
}

impl FieldOf for crate::vehicle::DynamicParamsError {
    fn field(&self) -> Option<String> {
        Some(
            match self {
                Self::NotPositive(f) | Self::Negative(f) => f,
                Self::SteerTooLarge => "steer_max_rad",
                Self::SpeedRange => "speed_min_mps",
                Self::BlendBand => "dynamic_above_mps",
                Self::LoadTransfer => "h_m",
            }
            .to_string(),
        )
    }
}

impl FieldOf for crate::spec::SpecError {
    fn field(&self) -> Option<String> {
        match self {
            Self::OutOfRange { field, .. } => Some((*field).to_string()),
            Self::Runs(_) => Some("runs".into()),
            Self::NoFile(_) => Some("reference".into()),
        }
    }
}

impl FieldOf for kfc_core::monitor::MonitorSettingsError {
    fn field(&self) -> Option<String> {
        Some(self.0.to_string())
    }
}

impl FieldOf for crate::StackError {
    fn field(&self) -> Option<String> {
        use crate::StackError as E;
        match self {
            E::Controller(e) => e.field(),
            E::Nmpc(e) => e.field(),
            E::Vehicle(e) => e.field(),
            E::Spec(e) => e.field(),
            E::LimitSpeedFactor(_) => Some("limit_speed_factor".into()),
            E::NoCalibratedLimit => Some("calibrated_limit".into()),
            _ => None,
        }
    }
}

/// A configuration file's text, indexed: where each key is.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ConfigText {
    file: String,
    text: String,
    lines: BTreeMap<String, usize>,
    tables: Vec<String>,
    spans: Vec<(Range<usize>, String)>,
}

impl ConfigText {
    /// `text`, which came from `file` (its name in errors).
    pub fn new(text: &str, file: &str) -> Self {
        let mut out = Self { file: file.into(), text: text.into(), ..Self::default() };
        if let Ok(doc) = toml::de::DeTable::parse(text) {
            out.index(doc.get_ref(), "");
        }
        out
    }

    /// No file: the defaults (errors name `<defaults>`, at no line).
    pub fn defaults() -> Self {
        Self::new("", "<defaults>")
    }

    /// Read `path`.
    ///
    /// # Errors
    /// [`ConfigFileError`] with the OS's reason.
    pub fn read(path: &Path) -> Result<Self, ConfigFileError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigFileError {
            file: file.clone(),
            line: None,
            field: String::new(),
            message: format!("cannot read: {e}"),
        })?;
        Ok(Self::new(&text, &file))
    }

    /// The file's name.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The file as `T` (unknown fields and wrong types are errors where `T` says so).
    ///
    /// # Errors
    /// [`ConfigFileError`] at the line where the parser stopped, naming the field's path.
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T, ConfigFileError> {
        let de = toml::de::Deserializer::parse(&self.text).map_err(|e| self.toml_error(&e, String::new()))?;
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let path = if path == "." { String::new() } else { path };
            self.toml_error(e.inner(), path)
        })
    }

    fn toml_error(&self, e: &toml::de::Error, path: String) -> ConfigFileError {
        let offset = e.span().map(|r| r.start);
        let at_offset = offset.and_then(|o| self.at(o)).map(str::to_string);
        let field = at_offset.filter(|k| k.len() >= path.len()).unwrap_or(path);
        let line = offset.map(|o| line_of(&self.text, o)).or_else(|| self.line(&field));
        ConfigFileError {
            file: self.file.clone(),
            line,
            message: format!("{}{}", self.place(&field), e.message().trim_end()),
            field,
        }
    }

    /// `[section] field: ` for a field path (`section.field`), `[section]: ` for a table, `name: `
    /// for a top-level value, nothing for the file.
    fn place(&self, path: &str) -> String {
        if path.is_empty() {
            return String::new();
        }
        match path.split_once('.') {
            Some((section, field)) => format!("[{section}] {field}: "),
            None if self.tables.iter().any(|t| t == path) => format!("[{path}]: "),
            None => format!("{path}: "),
        }
    }

    /// An error about `field` of `section` (`""`: the top level; `field` `None`: the section),
    /// at its line (or its section's) when it is in the file. `message` names the field itself.
    pub fn error_at(&self, section: &str, field: Option<&str>, message: impl Display) -> ConfigFileError {
        let path = match (section, field) {
            ("", Some(f)) => f.to_string(),
            (s, Some(f)) => format!("{s}.{f}"),
            (s, None) => s.to_string(),
        };
        let line = self.line(&path).or_else(|| self.line(section));
        ConfigFileError { file: self.file.clone(), line, field: path, message: message.to_string() }
    }

    /// The result of `section`'s own `validate`, its error placed at the field it names:
    /// `[section] <the error>`.
    ///
    /// # Errors
    /// [`ConfigFileError`] at the field's line.
    pub fn check<E: FieldOf + Display>(&self, section: &str, result: Result<(), E>) -> Result<(), ConfigFileError> {
        result.map_err(|e| {
            let prefix = if section.is_empty() { String::new() } else { format!("[{section}] ") };
            self.error_at(section, e.field().as_deref(), format!("{prefix}{e}"))
        })
    }

    fn index(&mut self, table: &toml::de::DeTable<'_>, prefix: &str) {
        for (key, value) in table.iter() {
            let name = format!("{prefix}{}", key.get_ref());
            self.lines.insert(name.clone(), line_of(&self.text, key.span().start));
            let span = value.span();
            self.spans.push((key.span().start.min(span.start)..span.end.max(key.span().end), name.clone()));
            if let toml::de::DeValue::Table(inner) = value.get_ref() {
                self.tables.push(name.clone());
                self.index(inner, &format!("{name}."));
            }
        }
    }

    /// The line of key `path` (`log.queue`), if it is in the file.
    pub fn line(&self, path: &str) -> Option<usize> {
        self.lines.get(path).copied()
    }

    /// The innermost key whose span (key and value) contains `offset`.
    fn at(&self, offset: usize) -> Option<&str> {
        self.spans.iter().filter(|(r, _)| r.contains(&offset)).min_by_key(|(r, _)| r.len()).map(|(_, n)| n.as_str())
    }
}

/// The 1-based line of byte `offset` of `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Default, serde::Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct Log {
        queue: usize,
        flush_every_s: f64,
    }

    #[derive(Debug, Default, serde::Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct File {
        log: Log,
        factor: f64,
    }

    #[test]
    fn a_wrong_type_is_placed_at_its_line_with_its_path() {
        let src = ConfigText::new("factor = 0.5\n\n[log]\nqueue = 4\nflush_every_s = \"x\"\n", "car.toml");
        let e = src.parse::<File>().unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (Some(5), "log.flush_every_s"), "{e}");
        assert!(e.to_string().starts_with("car.toml:5: [log] flush_every_s: invalid type"), "{e}");
    }

    #[test]
    fn an_unknown_field_is_placed_at_its_line() {
        let src = ConfigText::new("[log]\nqueue = 4\nqeue = 5\n", "car.toml");
        let e = src.parse::<File>().unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        assert!(e.message.contains("unknown field `qeue`"), "{e}");
    }

    #[test]
    fn a_validate_error_is_placed_at_the_field_it_names_as_data() {
        let src = ConfigText::new("[vehicle]\nmu = 1.0\nlf_m = -1.0\n", "car.toml");
        let e = src.check("vehicle", Err(crate::vehicle::DynamicParamsError::NotPositive("lf_m"))).unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (Some(3), "vehicle.lf_m"));
        assert!(e.to_string().starts_with("car.toml:3: [vehicle] dynamic vehicle parameter `lf_m`"), "{e}");
        // A field not in the file: the section's line.
        let e = src.check("vehicle", Err(crate::vehicle::DynamicParamsError::NotPositive("mass_kg"))).unwrap_err();
        assert_eq!(e.line, Some(1));
    }
}
