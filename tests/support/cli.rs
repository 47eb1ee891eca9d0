//! Running the binary under test and scratch folders, shared by every
//! test that drives the command line.

use std::path::PathBuf;
use std::process::Command;

/// The binary under test; `VBCV_BIN` overrides it (to show that a test
/// fails on another build, e.g. the main branch's).
pub fn bin() -> PathBuf {
    std::env::var_os("VBCV_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_vbcv")))
}

/// Run `vbcv ARGS` with extra environment variables: (exit code, stdout,
/// stderr).
pub fn vbcv_env(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut cmd = Command::new(bin());
    cmd.args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Run `vbcv ARGS`: (exit code, stdout, stderr).
pub fn vbcv(args: &[&str]) -> (i32, String, String) {
    vbcv_env(args, &[])
}

/// Run `vbcv ARGS`: (exit code, stdout followed by stderr).
pub fn vbcv_text(args: &[&str]) -> (i32, String) {
    let (code, out, err) = vbcv(args);
    (code, out + &err)
}

/// A fresh, empty scratch folder, unique per call: tests run in parallel
/// threads of one process, and two of them may pick the same name.
pub fn scratch(prefix: &str, name: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("vbcv-{prefix}-{}-{n}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}
