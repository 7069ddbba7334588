//! Loading and checking configuration: one error type that names the file,
//! the key and what is allowed, and the range checks every section uses.
//!
//! Configuration is read in two stages, as STYLE.md asks: a serde struct with
//! `deny_unknown_fields` (wrong types and unknown keys are rejected by the
//! parser, with the key's dotted path), then `validate`, which checks ranges
//! and cross-field rules and names the key that broke them.

use std::fmt::Display;
use std::path::Path;

use serde::de::DeserializeOwned;

/// A value outside what its key allows.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("key `{key}` = {value}: allowed {allowed}")]
pub struct InvalidValue {
    /// Dotted path of the key, e.g. `tracking.gate_m`.
    pub key: String,
    /// The value found, as written.
    pub value: String,
    /// What the key allows, e.g. `0 < value <= 5`.
    pub allowed: String,
}

impl InvalidValue {
    /// An invalid value at `prefix` + `key`.
    pub fn new(prefix: &str, key: &str, value: impl Display, allowed: impl Into<String>) -> Self {
        Self {
            key: format!("{prefix}{key}"),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// Why a configuration could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The text is not TOML, or a key is unknown, missing or of the wrong type.
    #[error("{file}: key `{key}`: {message}")]
    Parse {
        /// The file (or `<built-in>`, an environment variable, a flag).
        file: String,
        /// Dotted path of the key where parsing stopped (`.` for the document).
        key: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A value is out of range or contradicts another one.
    #[error("{file}: {invalid}")]
    Invalid {
        /// The file.
        file: String,
        /// The key, its value and what was allowed.
        invalid: InvalidValue,
    },
}

impl ConfigError {
    /// Attaches a file name to a validation failure.
    pub fn invalid(file: impl Into<String>, invalid: InvalidValue) -> Self {
        Self::Invalid {
            file: file.into(),
            invalid,
        }
    }
}

/// Parses TOML text into `T`, naming `file` and the failing key on error.
pub fn parse_toml<T: DeserializeOwned>(text: &str, file: &str) -> Result<T, ConfigError> {
    let parse_error = |key: String, message: String| ConfigError::Parse {
        file: file.to_string(),
        key,
        message,
    };
    let deserializer = toml::Deserializer::parse(text)
        .map_err(|e| parse_error(".".to_string(), e.to_string().trim_end().to_string()))?;
    serde_path_to_error::deserialize(deserializer).map_err(|e| {
        parse_error(
            e.path().to_string(),
            e.inner().to_string().trim_end().to_string(),
        )
    })
}

/// Reads and parses a TOML file into `T`.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        file: file.clone(),
        source,
    })?;
    parse_toml(&text, &file)
}

/// Checks `min <= value <= max` (false for NaN).
pub fn check_range<T: PartialOrd + Display>(
    prefix: &str,
    key: &str,
    value: T,
    min: T,
    max: T,
) -> Result<(), InvalidValue> {
    if value >= min && value <= max {
        Ok(())
    } else {
        Err(InvalidValue::new(
            prefix,
            key,
            &value,
            format!("{min} <= value <= {max}"),
        ))
    }
}

/// Checks `0 < value <= max` (false for NaN).
pub fn check_positive(prefix: &str, key: &str, value: f64, max: f64) -> Result<(), InvalidValue> {
    if value > 0.0 && value <= max {
        Ok(())
    } else {
        Err(InvalidValue::new(
            prefix,
            key,
            value,
            format!("0 < value <= {max}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Section {
        #[allow(dead_code)]
        gate_m: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Doc {
        #[allow(dead_code)]
        tracking: Section,
    }

    #[test]
    fn a_wrong_type_names_the_file_and_the_dotted_key() {
        let err = parse_toml::<Doc>("[tracking]\ngate_m = \"wide\"\n", "x.toml").unwrap_err();
        let text = err.to_string();
        assert!(text.starts_with("x.toml: key `tracking.gate_m`"), "{text}");
        assert!(text.contains("expected f64"), "{text}");
    }

    #[test]
    fn an_unknown_key_is_rejected_with_its_name() {
        let err = parse_toml::<Doc>("[tracking]\ngate_m = 1.0\ngates = 2\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("key `tracking.gates`"), "{err}");
    }

    #[test]
    fn a_range_check_names_key_value_and_range() {
        let err = check_range("tracking.", "max_misses", 0, 1, 100).unwrap_err();
        assert_eq!(
            err.to_string(),
            "key `tracking.max_misses` = 0: allowed 1 <= value <= 100"
        );
        assert!(check_positive("", "gate_m", f64::NAN, 5.0).is_err());
    }
}
