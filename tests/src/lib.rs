//! Integration tests across crates live in `tests/`; this library holds what they share.

use std::path::{Path, PathBuf};

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .canonicalize()
        .unwrap_or_else(|_| Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
}

/// The cargo target directory (`CARGO_TARGET_DIR` or `target/`).
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join("target"))
}

/// A binary of the workspace that the tests drive: `$ENV` if set, else the one `cargo test`
/// built (optimised test profile, `target/debug`), else a release build; panics with the
/// command that builds it.
pub fn binary(env: &str, name: &str) -> PathBuf {
    if let Some(p) = std::env::var_os(env) {
        return PathBuf::from(p);
    }
    let t = target_dir();
    for p in [t.join("debug").join(name), t.join("release").join(name)] {
        if p.is_file() {
            return p;
        }
    }
    panic!(
        "{name} not found in {}/{{debug,release}}: build it with `cargo build --release -p twin_node --bins` (or set {env})",
        t.display()
    );
}

/// The `twin` binary (`TWIN_BIN`).
pub fn twin_bin() -> PathBuf {
    binary("TWIN_BIN", "twin")
}
