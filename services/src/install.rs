//! `dodger install`: puts the binary, the scenarios, the configuration and
//! the systemd units in place, for running the set as system services.

use std::path::{Path, PathBuf};

/// The units, as in `services/systemd/`, written for the default paths.
const UNITS: [(&str, &str); 7] = [
    (
        "dodger-plan.service",
        include_str!("../systemd/dodger-plan.service"),
    ),
    (
        "dodger-lidar.service",
        include_str!("../systemd/dodger-lidar.service"),
    ),
    (
        "dodger-tracker.service",
        include_str!("../systemd/dodger-tracker.service"),
    ),
    (
        "dodger-fuzzy-controller.service",
        include_str!("../systemd/dodger-fuzzy-controller.service"),
    ),
    (
        "dodger-actuator.service",
        include_str!("../systemd/dodger-actuator.service"),
    ),
    (
        "dodger-monitor.service",
        include_str!("../systemd/dodger-monitor.service"),
    ),
    ("dodger.target", include_str!("../systemd/dodger.target")),
];

/// The example scenarios, installed for the sim driver.
const SCENARIOS: [(&str, &str); 6] = [
    (
        "paper-crossing.toml",
        include_str!("../../scenarios/paper-crossing.toml"),
    ),
    ("head-on.toml", include_str!("../../scenarios/head-on.toml")),
    (
        "overtaken-from-behind.toml",
        include_str!("../../scenarios/overtaken-from-behind.toml"),
    ),
    (
        "two-crossing.toml",
        include_str!("../../scenarios/two-crossing.toml"),
    ),
    (
        "corridor-5-people.toml",
        include_str!("../../scenarios/corridor-5-people.toml"),
    ),
    (
        "plaza-20.toml",
        include_str!("../../scenarios/plaza-20.toml"),
    ),
];

/// The configuration file installed when none exists.
const CONFIG: &str = include_str!("../../dodger.toml");

/// Where the units' default paths point.
const DEFAULT_BIN: &str = "/usr/local/bin/dodger";
const DEFAULT_SHARE: &str = "/usr/local/share/dodger";
const DEFAULT_CONFIG: &str = "/etc/dodger/dodger.toml";

/// Where to install.
#[derive(Debug, Clone)]
pub struct InstallOptions {
    /// The `dodger` binary to install (usually the running one); the
    /// `dodger-service` beside it is installed with it.
    pub executable: PathBuf,
    /// Installation prefix: `<prefix>/bin/dodger` and
    /// `<prefix>/bin/dodger-service`, `<prefix>/share/dodger`.
    pub prefix: PathBuf,
    /// Folder of the configuration file.
    pub config_dir: PathBuf,
    /// Folder of the systemd units.
    pub unit_dir: PathBuf,
}

impl Default for InstallOptions {
    fn default() -> Self {
        Self {
            executable: PathBuf::from("dodger"),
            prefix: PathBuf::from("/usr/local"),
            config_dir: PathBuf::from("/etc/dodger"),
            unit_dir: PathBuf::from("/etc/systemd/system"),
        }
    }
}

/// Why the installation failed.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {source}")]
pub struct InstallError {
    /// The file.
    pub path: String,
    /// What the system said.
    pub source: std::io::Error,
}

fn write(path: &Path, contents: &[u8]) -> Result<(), InstallError> {
    let error = |source| InstallError {
        path: path.display().to_string(),
        source,
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(error)?;
    }
    std::fs::write(path, contents).map_err(error)
}

/// Copies the executable `source` to `target`, mode 0755.
fn install_executable(source: &Path, target: &Path) -> Result<(), InstallError> {
    let binary = std::fs::read(source).map_err(|source_error| InstallError {
        path: source.display().to_string(),
        source: source_error,
    })?;
    write(target, &binary)?;
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(target, std::fs::Permissions::from_mode(0o755)).map_err(|source| {
        InstallError {
            path: target.display().to_string(),
            source,
        }
    })
}

/// Installs everything; returns the files written. An existing
/// configuration file is kept.
pub fn install(options: &InstallOptions) -> Result<Vec<PathBuf>, InstallError> {
    let mut written = Vec::new();
    let bin = options.prefix.join("bin/dodger");
    let share = options.prefix.join("share/dodger");
    let config = options.config_dir.join("dodger.toml");

    let service_bin = bin.with_file_name(crate::process::SERVICE_EXECUTABLE);
    let service_source = options
        .executable
        .with_file_name(crate::process::SERVICE_EXECUTABLE);
    for (source, target) in [(&options.executable, &bin), (&service_source, &service_bin)] {
        install_executable(source, target)?;
        written.push(target.clone());
    }
    for (name, text) in SCENARIOS {
        let path = share.join("scenarios").join(name);
        write(&path, text.as_bytes())?;
        written.push(path);
    }
    if !config.exists() {
        write(&config, CONFIG.as_bytes())?;
        written.push(config.clone());
    }
    for (name, text) in UNITS {
        let unit = text
            .replace(DEFAULT_BIN, &bin.display().to_string())
            .replace(DEFAULT_SHARE, &share.display().to_string())
            .replace(DEFAULT_CONFIG, &config.display().to_string());
        let path = options.unit_dir.join(name);
        write(&path, unit.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}
