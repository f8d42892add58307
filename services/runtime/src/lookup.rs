//! Where a binary finds its configuration when none is named on the command line.
//!
//! The order: the explicit `--config FILE`; `$STAIRDOG_CONFIG_DIR/<name>`; `/etc/stairdog/<name>`
//! (where `scripts/install.sh` puts the robot's files); the source tree's default. The first
//! file that exists wins; none existing is an error that lists every place looked at.

use std::path::{Path, PathBuf};
use thiserror::Error;

/// The environment variable naming a configuration directory (before `/etc/stairdog`).
pub const CONFIG_DIR_ENV: &str = "STAIRDOG_CONFIG_DIR";
/// The installed configuration directory.
pub const SYSTEM_CONFIG_DIR: &str = "/etc/stairdog";

/// No configuration file was found.
#[derive(Debug, Error)]
#[error("no configuration file {name}: looked at {}", .tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
pub struct ConfigFindError {
    pub name: String,
    pub tried: Vec<PathBuf>,
}

/// Finds the configuration file `name` (e.g. `estimator.toml`) in the order above.
pub fn find_config(
    explicit: Option<&Path>,
    name: &str,
    source_default: &Path,
) -> Result<PathBuf, ConfigFindError> {
    let env_dir = std::env::var_os(CONFIG_DIR_ENV)
        .filter(|d| !d.is_empty())
        .map(PathBuf::from);
    find_config_in(
        explicit,
        env_dir.as_deref(),
        Path::new(SYSTEM_CONFIG_DIR),
        name,
        source_default,
    )
}

/// [`find_config`] with the environment and system directory given (for tests).
pub fn find_config_in(
    explicit: Option<&Path>,
    env_dir: Option<&Path>,
    system_dir: &Path,
    name: &str,
    source_default: &Path,
) -> Result<PathBuf, ConfigFindError> {
    // An explicit file is taken as it is: loading it names it if it is missing.
    if let Some(p) = explicit {
        return Ok(p.to_path_buf());
    }
    let mut tried = Vec::new();
    for candidate in env_dir
        .map(|d| d.join(name))
        .into_iter()
        .chain([system_dir.join(name), source_default.to_path_buf()])
    {
        if candidate.is_file() {
            return Ok(candidate);
        }
        tried.push(candidate);
    }
    Err(ConfigFindError {
        name: name.to_owned(),
        tried,
    })
}

/// The repository root this crate was built from (the source tree's defaults live there).
pub fn source_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_existing_file_in_order_wins() {
        let base = std::env::temp_dir().join(format!("sd-lookup-{}", std::process::id()));
        let (env, sys, src) = (base.join("env"), base.join("etc"), base.join("src"));
        for d in [&env, &sys, &src] {
            std::fs::create_dir_all(d).unwrap();
        }
        let default = src.join("x.toml");
        std::fs::write(&default, "").unwrap();
        let find = |explicit: Option<&Path>, env_dir: Option<&Path>| {
            find_config_in(explicit, env_dir, &sys, "x.toml", &default)
        };
        // Only the source tree has it.
        assert_eq!(find(None, Some(&env)).unwrap(), default);
        std::fs::write(sys.join("x.toml"), "").unwrap();
        assert_eq!(find(None, Some(&env)).unwrap(), sys.join("x.toml"));
        std::fs::write(env.join("x.toml"), "").unwrap();
        assert_eq!(find(None, Some(&env)).unwrap(), env.join("x.toml"));
        assert_eq!(find(None, None).unwrap(), sys.join("x.toml"), "no env dir");
        // An explicit path wins even when missing (its load names it).
        let explicit = base.join("missing.toml");
        assert_eq!(find(Some(&explicit), Some(&env)).unwrap(), explicit);
        // Nothing anywhere: every place is named.
        let e = find_config_in(None, Some(&env), &sys, "y.toml", &src.join("y.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("env/y.toml") && e.contains("etc/y.toml") && e.contains("src/y.toml"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&base);
    }
}
