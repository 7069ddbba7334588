//! `dodger.toml` through `services::config::Layers`, as `dodger run --config`
//! reads it: the file, then `DODGER_*` variables, then `--set` flags. The
//! input is split at NUL bytes into the file's text, flag lines and
//! `NAME=VALUE` environment lines. It must build or fail with an error,
//! never panic.

#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use services::config::Layers;

/// `Layers::file` reads a path: one file per fuzzing process, rewritten each run.
fn config_path() -> &'static PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| std::env::temp_dir().join(format!("dodger-fuzz-{}.toml", std::process::id())))
}

fuzz_target!(|data: &[u8]| {
    let mut parts = data.splitn(3, |&byte| byte == 0);
    let file = parts.next().unwrap_or_default();
    let flags = String::from_utf8_lossy(parts.next().unwrap_or_default()).into_owned();
    let env = String::from_utf8_lossy(parts.next().unwrap_or_default()).into_owned();
    let path = config_path();
    if std::fs::write(path, file).is_err() {
        return;
    }
    let vars = env.lines().filter_map(|line| {
        let (name, value) = line.split_once('=')?;
        Some((format!("DODGER_{name}"), value.to_string()))
    });
    let built = Layers::new()
        .file(path)
        .map(|layers| layers.environment(vars))
        .and_then(|layers| layers.flags(flags.lines()))
        .and_then(Layers::build);
    match built {
        Ok(config) => assert!(config.validate().is_ok()),
        Err(error) => {
            let _ = error.to_string();
        }
    }
});
