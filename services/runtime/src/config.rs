//! Strict TOML configuration: unknown keys, missing keys and invalid values are errors that name
//! the file and the key; nothing safety-relevant has a silent default.

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A config type with semantic checks beyond what serde enforces.
pub trait Validated {
    /// `Err(message naming the field)` when a value is unusable.
    fn validate(&self) -> Result<(), String>;
}

/// Why a configuration could not be loaded.
#[derive(Debug, Error)]
pub enum ConfigLoadError {
    #[error("{path}: cannot read")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: invalid value: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// Reads, parses (strictly) and validates a TOML config file.
pub fn load_config<T: DeserializeOwned + Validated>(path: &Path) -> Result<T, ConfigLoadError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigLoadError::Read {
        path: path.into(),
        source,
    })?;
    parse_config(&text, path)
}

/// Parses and validates TOML text; `path` is used in error messages only.
pub fn parse_config<T: DeserializeOwned + Validated>(
    text: &str,
    path: &Path,
) -> Result<T, ConfigLoadError> {
    let value: T = toml::from_str(text).map_err(|e| ConfigLoadError::Parse {
        path: path.into(),
        // toml's message names the key and the line; keep it on one line.
        message: e
            .to_string()
            .replace('\n', " ")
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" "),
    })?;
    value
        .validate()
        .map_err(|message| ConfigLoadError::Invalid {
            path: path.into(),
            message,
        })?;
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Gains {
        kp: f64,
    }
    impl Validated for Gains {
        fn validate(&self) -> Result<(), String> {
            if self.kp >= 0.0 {
                Ok(())
            } else {
                Err(format!("kp = {} must be >= 0", self.kp))
            }
        }
    }

    #[test]
    fn unknown_missing_and_invalid_keys_are_named() {
        let p = Path::new("gains.toml");
        assert_eq!(
            parse_config::<Gains>("kp = 2.0", p).map(|g| g.kp).ok(),
            Some(2.0)
        );
        let e = parse_config::<Gains>("kp = 1.0\nki = 3.0", p)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("gains.toml") && e.contains("ki"), "{e}");
        let e = parse_config::<Gains>("", p)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("kp"), "{e}");
        let e = parse_config::<Gains>("kp = -1.0", p)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("invalid value") && e.contains("kp"), "{e}");
        let e = load_config::<Gains>(Path::new("/nonexistent/x.toml"))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("/nonexistent/x.toml"), "{e}");
    }
}
