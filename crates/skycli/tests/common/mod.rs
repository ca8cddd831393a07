//! Shared by the CLI tests: run the binary, make a scratch directory, find an asset, and the
//! two checks of a run that must fail.

#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `skycli` with `args`: (exit status, stdout, stderr).
pub fn skycli<S: AsRef<OsStr>>(args: &[S]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_skycli"))
        .args(args)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .expect("run skycli");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A fresh scratch directory for one test of one suite.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skycli-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Path of a file in the workspace's `assets/`, as a string for an argument list.
pub fn asset(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(name)
        .display()
        .to_string()
}

/// A run that must fail as the CLI's own checks fail it: exit 1, one line on stderr starting
/// `skycli: error: ` and containing `needle` (case-insensitive).
pub fn fails(args: &[&str], needle: &str) {
    let (code, out, err) = skycli(args);
    assert_eq!(code, 1, "{args:?}: {out} {err}");
    assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    assert!(err.starts_with("skycli: error: "), "{args:?}: {err}");
    assert!(
        err.to_lowercase().contains(&needle.to_lowercase()),
        "{args:?}: '{err}' lacks '{needle}'"
    );
}

/// A run that must fail, by the CLI's checks or by clap's: exit 1 (or 2 from clap), one line on
/// stderr (clap's usage errors aside) containing `needle`, no panic, and `output` not created.
pub fn refuse(args: Vec<String>, needle: &str, output: &Path) {
    let (code, out, err) = skycli(&args);
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(
        code == 1 || code == 2,
        "{args:?}: exit {code}\n{out}\n{err}"
    );
    if code == 1 {
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
    assert!(
        err.to_lowercase().contains(&needle.to_lowercase()),
        "{args:?}: expected '{needle}' in: {err}"
    );
    assert!(!output.exists(), "{args:?} left {}", output.display());
}
