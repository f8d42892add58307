//! Run isolation: every run (and every test) gets its own iceoryx2 prefix, so two runs on one
//! machine never see each other's services. (NOTES.md: isolation is by `global.prefix`, not by
//! `root_path`: shm names ignore the root path.)

use crate::Ipc;
use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeState};
use iceoryx2::prelude::{
    CallbackProgression, FileName, NodeName, Path, SemanticString, SignalHandlingMode,
};
use thiserror::Error;

/// Why the run's domain could not be opened or cleaned.
#[derive(Debug, Error)]
pub enum DomainError {
    #[error("invalid run prefix {prefix:?}: {reason}")]
    BadPrefix {
        prefix: String,
        reason: &'static str,
    },
    #[error("cannot create iceoryx2 node {name:?} in domain {prefix:?}: {detail}")]
    Node {
        name: String,
        prefix: String,
        detail: String,
    },
}

/// Longest accepted prefix: the event socket path must fit in 108 bytes (NOTES.md).
pub const MAX_PREFIX_LEN: usize = 24;

/// Checks a run prefix: short, `[a-z0-9_]`, ending in `_` so file names stay readable.
pub fn validate_prefix(prefix: &str) -> Result<(), DomainError> {
    let bad = |reason| {
        Err(DomainError::BadPrefix {
            prefix: prefix.into(),
            reason,
        })
    };
    if prefix.len() < 3 || prefix.len() > MAX_PREFIX_LEN {
        return bad("length must be 3..=24");
    }
    if !prefix
        .bytes()
        .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_')
    {
        return bad("only a-z, 0-9 and _ are allowed");
    }
    if !prefix.ends_with('_') {
        return bad("must end with '_'");
    }
    Ok(())
}

/// The iceoryx2 configuration of one run's domain.
pub fn domain_config(prefix: &str) -> Result<Config, DomainError> {
    validate_prefix(prefix)?;
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|_| DomainError::BadPrefix {
            prefix: prefix.into(),
            reason: "not a valid file name",
        })?;
    let root = Path::new(IOX2_ROOT_DIR.as_bytes()).map_err(|_| DomainError::BadPrefix {
        prefix: prefix.into(),
        reason: "iceoryx2 root path",
    })?;
    config.global.set_root_path(&root);
    Ok(config)
}

/// Opens a node in the run's domain with iceoryx2's signal handling disabled (we use ctrlc;
/// NOTES.md: otherwise a stuck process ignores SIGTERM).
pub fn open_node(prefix: &str, name: &str) -> Result<Node<Ipc>, DomainError> {
    open_node_as::<Ipc>(prefix, name)
}

/// [`open_node`] for any iceoryx2 service variant (e.g. [`crate::Local`]: threads of one process).
pub fn open_node_as<S: iceoryx2::service::Service>(
    prefix: &str,
    name: &str,
) -> Result<Node<S>, DomainError> {
    let config = domain_config(prefix)?;
    let err = |detail: String| DomainError::Node {
        name: name.into(),
        prefix: prefix.into(),
        detail,
    };
    let node_name = NodeName::new(name).map_err(|e| err(format!("{e:?}")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(|e| err(format!("{e:?}")))
}

/// Removes what dead processes of this domain left behind. Returns (dead nodes cleaned, failed).
pub fn cleanup_domain(prefix: &str) -> Result<(u64, u64), DomainError> {
    let config = domain_config(prefix)?;
    let mut cleaned = 0;
    let mut failed = 0;
    let _ = Node::<Ipc>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => cleaned += 1,
                Err(_) => failed += 1,
            }
        }
        CallbackProgression::Continue
    });
    Ok((cleaned, failed))
}

/// Removes a finished run's leftover files: `/dev/shm/<prefix>*` (iceoryx2 leaves a small
/// management segment per domain) and `<prefix>*` entries under iceoryx2's root directory.
/// Call only when no process of the run is alive. Returns how many files were removed.
pub fn remove_domain_files(prefix: &str) -> Result<usize, DomainError> {
    validate_prefix(prefix)?;
    let mut removed = 0;
    let root = std::path::Path::new(iceoryx2_root_dir());
    for dir in [
        std::path::PathBuf::from("/dev/shm"),
        root.join("services"),
        root.join("nodes"),
        root.to_path_buf(),
    ] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                let p = e.path();
                let ok = if p.is_dir() {
                    std::fs::remove_dir_all(&p).is_ok()
                } else {
                    std::fs::remove_file(&p).is_ok()
                };
                removed += usize::from(ok);
            }
        }
    }
    // A node's folder is named by its id, not the prefix: one whose files all belong to this
    // domain is a node of this run that died without cleaning up.
    if let Ok(nodes) = std::fs::read_dir(root.join("nodes")) {
        for node in nodes.flatten() {
            let files: Vec<String> = std::fs::read_dir(node.path())
                .map(|d| {
                    d.flatten()
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .collect()
                })
                .unwrap_or_default();
            if !files.is_empty()
                && files.iter().all(|f| f.starts_with(prefix))
                && std::fs::remove_dir_all(node.path()).is_ok()
            {
                removed += 1;
            }
        }
    }
    Ok(removed)
}

/// iceoryx2's folder (without the trailing `/`), for leak checks and cleanup.
pub fn iceoryx2_root_dir() -> &'static str {
    IOX2_ROOT_DIR.trim_end_matches('/')
}

/// iceoryx2's folder of node and service descriptions and event sockets, on tmpfs. iceoryx2's
/// default, `/tmp/iceoryx2/`, is on disk on most systems (on this machine too), and a node or a
/// port creation fsyncs ~20 small files there: with the disk busy (a build beside the stack, a
/// log flush on the robot) a restarted service took 0.37-0.57 s to come back instead of ~30 ms
/// (docs/FAULTS.md, 2026-12-22). `/dev/shm` is tmpfs wherever POSIX shared memory works, and the
/// shared-memory segments live there anyway.
pub const IOX2_ROOT_DIR: &str = "/dev/shm/iceoryx2/";

/// Shared-memory files of a domain in `/dev/shm` (for leak checks after a run).
pub fn shm_files_of_prefix(prefix: &str) -> Vec<String> {
    let Ok(dir) = std::fs::read_dir("/dev/shm") else {
        return Vec::new();
    };
    let mut v: Vec<String> = dir
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix))
        .collect();
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_are_checked() {
        assert!(validate_prefix("sd_ab12_").is_ok());
        assert!(validate_prefix("sd").is_err());
        assert!(validate_prefix("SD_x_").is_err());
        assert!(validate_prefix("sd_x").is_err());
        assert!(validate_prefix("sd_aaaaaaaaaaaaaaaaaaaaaaaaaaaa_").is_err());
    }
}
