//! Layering: built-in defaults, then the file, then `DODGER_*`
//! environment variables, then `--set key=value` flags, merged as TOML
//! tables with where each value came from, then read and validated.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use controller::config::ConfigError;

use super::ServiceConfig;

/// Where the configuration file is looked for when none is given.
pub const DEFAULT_CONFIG_PATHS: [&str; 2] = ["dodger.toml", "/etc/dodger/dodger.toml"];

/// Prefix of the environment variables that override the file.
pub const ENV_PREFIX: &str = "DODGER_";

/// `DODGER_*` variables that are not configuration keys: the file to read,
/// the recorded data, the log level, the launcher's process id.
const RESERVED_ENV: [&str; 4] = ["CONFIG", "DATA_DIR", "LOG", "LAUNCHER_PID"];

/// The layers a configuration is built from, with where each value came from.
#[derive(Debug, Default)]
pub struct Layers {
    merged: toml::Table,
    /// Dotted key -> the label of the layer that set it last.
    origin: BTreeMap<String, String>,
}

impl Layers {
    /// Starts from the built-in defaults.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a TOML file (its path labels its values).
    pub fn file(mut self, path: &Path) -> Result<Self, ConfigError> {
        let label = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            file: label.clone(),
            source,
        })?;
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ConfigError::Parse {
                file: label.clone(),
                key: ".".to_string(),
                message: e.to_string().trim_end().to_string(),
            })?;
        self.merge(table, &label);
        Ok(self)
    }

    /// Adds the `DODGER_*` variables of `vars` (e.g. `std::env::vars()`).
    pub fn environment(mut self, vars: impl IntoIterator<Item = (String, String)>) -> Self {
        for (name, value) in vars {
            let Some(rest) = name.strip_prefix(ENV_PREFIX) else {
                continue;
            };
            if rest.is_empty() || RESERVED_ENV.contains(&rest) {
                continue;
            }
            let key = rest.to_ascii_lowercase().replace("__", ".");
            self.set(&key, &value, &format!("environment variable {name}"));
        }
        self
    }

    /// Adds `key=value` flags (`--set timing.command_timeout_ms=200`).
    pub fn flags<'a>(
        mut self,
        settings: impl IntoIterator<Item = &'a str>,
    ) -> Result<Self, ConfigError> {
        for setting in settings {
            let Some((key, value)) = setting.split_once('=') else {
                return Err(ConfigError::Parse {
                    file: "command line".to_string(),
                    key: setting.to_string(),
                    message: "expected --set key=value".to_string(),
                });
            };
            self.set(key.trim(), value.trim(), &format!("flag --set {setting}"));
        }
        Ok(self)
    }

    /// Sets one dotted key; the value is read as TOML, else kept as a string.
    pub fn set(&mut self, key: &str, value: &str, label: &str) {
        let parsed = format!("v = {value}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let mut table = toml::Table::new();
        let mut parts: Vec<&str> = key.split('.').collect();
        let last = parts.pop().unwrap_or(key);
        let mut cursor = &mut table;
        for part in parts {
            cursor = cursor
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("just inserted as a table");
        }
        cursor.insert(last.to_string(), parsed);
        self.merge(table, label);
    }

    fn merge(&mut self, table: toml::Table, label: &str) {
        merge_into(&mut self.merged, table, "", label, &mut self.origin);
    }

    /// Reads and validates the merged layers.
    pub fn build(self) -> Result<ServiceConfig, ConfigError> {
        let origin_of = |key: &str| -> String {
            // The layer that set the key, or the nearest table above it.
            let mut probe = key.to_string();
            loop {
                if let Some(label) = self.origin.get(&probe) {
                    return label.clone();
                }
                match probe.rfind(['.', '[']) {
                    Some(i) => probe.truncate(i),
                    None => return "built-in defaults".to_string(),
                }
            }
        };
        let text = toml::to_string(&self.merged).map_err(|e| ConfigError::Parse {
            file: "configuration".to_string(),
            key: ".".to_string(),
            message: e.to_string(),
        })?;
        let config: ServiceConfig = controller::config::parse_toml(&text, "configuration")
            .map_err(|e| match e {
                ConfigError::Parse { key, message, .. } => ConfigError::Parse {
                    file: origin_of(&key),
                    // The line numbers of the merged text mean nothing to the user.
                    message: message.lines().last().unwrap_or_default().to_string(),
                    key,
                },
                other => other,
            })?;
        config
            .validate()
            .map_err(|invalid| ConfigError::invalid(origin_of(&invalid.key), invalid))?;
        Ok(config)
    }
}

fn merge_into(
    target: &mut toml::Table,
    source: toml::Table,
    path: &str,
    label: &str,
    origin: &mut BTreeMap<String, String>,
) {
    for (key, value) in source {
        let dotted = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        match (target.get_mut(&key), value) {
            (Some(toml::Value::Table(existing)), toml::Value::Table(incoming)) => {
                merge_into(existing, incoming, &dotted, label, origin);
            }
            (_, value) => {
                if let toml::Value::Table(t) = &value {
                    record_origins(t, &dotted, label, origin);
                }
                origin.insert(dotted, label.to_string());
                target.insert(key, value);
            }
        }
    }
}

fn record_origins(
    table: &toml::Table,
    path: &str,
    label: &str,
    origin: &mut BTreeMap<String, String>,
) {
    for (key, value) in table {
        let dotted = format!("{path}.{key}");
        if let toml::Value::Table(t) = value {
            record_origins(t, &dotted, label, origin);
        }
        origin.insert(dotted, label.to_string());
    }
}

/// The configuration file to use: `explicit`, else `$DODGER_CONFIG`, else
/// the first of [`DEFAULT_CONFIG_PATHS`] that exists, else none.
pub fn find_config_file(explicit: Option<&Path>) -> Option<PathBuf> {
    if let Some(path) = explicit {
        return Some(path.to_path_buf());
    }
    if let Some(path) = std::env::var_os("DODGER_CONFIG") {
        return Some(PathBuf::from(path));
    }
    DEFAULT_CONFIG_PATHS
        .iter()
        .map(PathBuf::from)
        .find(|p| p.is_file())
}

/// Loads the configuration: defaults < file < environment < flags.
pub fn load(file: Option<&Path>, settings: &[String]) -> Result<ServiceConfig, ConfigError> {
    let mut layers = Layers::new();
    if let Some(path) = find_config_file(file) {
        layers = layers.file(&path)?;
    }
    layers
        .environment(std::env::vars())
        .flags(settings.iter().map(String::as_str))?
        .build()
}

/// Builds a configuration from a file's text (written to a temporary
/// folder), environment variables and flags, as [`load`] does: the way in
/// of every section's tests.
#[cfg(test)]
pub(super) fn build_from(
    file_text: Option<&str>,
    env: &[(&str, &str)],
    flags: &[&str],
) -> Result<ServiceConfig, ConfigError> {
    let mut layers = Layers::new();
    let dir = tempfile::tempdir().expect("a temporary folder");
    if let Some(text) = file_text {
        let path = dir.path().join("dodger.toml");
        std::fs::write(&path, text).expect("the file is written");
        layers = layers.file(&path)?;
    }
    layers
        .environment(env.iter().map(|(k, v)| (k.to_string(), v.to_string())))
        .flags(flags.iter().copied())?
        .build()
}

#[cfg(test)]
mod tests {
    use super::build_from as build;

    #[test]
    fn later_layers_override_earlier_ones() {
        let config = build(
            Some("[timing]\ncommand_timeout_ms = 200\ninput_deadline_scans = 4\n"),
            &[("DODGER_TIMING__COMMAND_TIMEOUT_MS", "250")],
            &["timing.input_deadline_scans=5"],
        )
        .unwrap();
        assert_eq!(config.timing.command_timeout_ms, 250.0);
        assert_eq!(config.timing.input_deadline_scans, 5.0);
        assert_eq!(config.timing.odometry_timeout_ms, 100.0);
    }

    #[test]
    fn an_unknown_key_in_the_file_names_the_file_and_the_key() {
        let err = build(Some("[timing]\ncommand_timeout = 200\n"), &[], &[]).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("dodger.toml"), "{text}");
        assert!(text.contains("timing.command_timeout"), "{text}");
    }

    #[test]
    fn an_out_of_range_value_names_the_layer_that_set_it() {
        let err = build(None, &[("DODGER_TIMING__COMMAND_TIMEOUT_MS", "1")], &[]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.starts_with("environment variable DODGER_TIMING__COMMAND_TIMEOUT_MS"),
            "{text}"
        );
        assert!(text.contains("10 <= value <= 10000"), "{text}");
    }

    #[test]
    fn a_wrong_type_from_a_flag_names_the_flag() {
        let err = build(None, &[], &["actuator.rate_hz=fast"]).unwrap_err();
        assert!(
            err.to_string().contains("flag --set actuator.rate_hz=fast"),
            "{err}"
        );
    }
}
