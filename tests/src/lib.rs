//! Integration tests across crates live in `tests/`; this library holds what they share.

use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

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

/// A network namespace made by `scripts/netns.sh` (loopback up, multicast routed on it) that
/// exists for the guard's lifetime: deleted on drop, also when a test panics. Every process
/// with a DDS participant runs in one (DEVELOPERS.md, Network rule).
pub struct Netns(pub String);

impl Netns {
    /// Creates `twin-TAG-PID`; panics with the reason when it cannot (root and `ip` needed).
    pub fn new(tag: &str) -> Netns {
        let name = format!("twin-{tag}-{}", std::process::id());
        let st = Command::new(workspace().join("scripts/netns.sh"))
            .args(["create", &name])
            .status()
            .expect("running scripts/netns.sh (needs bash and ip)");
        assert!(
            st.success(),
            "creating network namespace {name} (root needed)"
        );
        Netns(name)
    }

    /// `program` inside the namespace (`ip netns exec` execs it: the child's PID is its own).
    pub fn command(&self, program: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.0]).arg(program);
        c
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new(workspace().join("scripts/netns.sh"))
            .args(["delete", &self.0])
            .status();
    }
}

/// A child process killed (by its PID) if the test ends before it does.
pub struct Guard(pub Child);

impl Guard {
    /// Waits up to `limit` for the child to exit.
    pub fn wait_for(&mut self, limit: Duration) -> Option<std::process::ExitStatus> {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if let Ok(Some(s)) = self.0.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    /// Sends a signal (`-INT`, `-TERM`, ...) to the child's PID.
    pub fn signal(&self, sig: &str) {
        let _ = Command::new("kill")
            .args([sig, &self.0.id().to_string()])
            .status();
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// A fresh scratch directory `$TMPDIR/TAG-PID-NAME`: removed when the test passes, kept (and
/// its path printed) when the test panics, so a failure's files can be looked at.
pub struct Scratch(PathBuf);

impl Scratch {
    /// Creates the directory, emptying one left by an earlier run of the same PID.
    pub fn new(tag: &str, name: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("{tag}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir)
            .unwrap_or_else(|e| panic!("creating scratch dir {}: {e}", dir.display()));
        Scratch(dir)
    }
}

impl Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test failed: its files are kept in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
