//! Faults around a sweep folder: a writer killed (SIGKILL, SIGTERM,
//! SIGINT) at different moments and resumed, a full disk (a small tmpfs),
//! two writers on one folder, a stale lock. After each fault the folder
//! holds either the old complete set or the new complete set, never a mix.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::cli::{bin, scratch, vbcv};
use crate::support::folders::{FAST_GRID, arg, assert_complete_set, snapshot, write};

/// The new grid: slower (more samples, a finer step), so that a kill finds
/// it at work.
fn new_grid() -> String {
    FAST_GRID
        .replace("samples = 2", "samples = 30")
        .replace("seed = 5", "seed = 7")
        .replace("dt = 0.002", "dt = 0.001")
}

fn spawn(args: &[&str]) -> Child {
    Command::new(bin())
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn")
}

fn hash_of(dir: &Path) -> String {
    assert_complete_set(dir)["results_hash"]
        .as_str()
        .expect("hash")
        .to_string()
}

fn parts(dir: &Path) -> usize {
    std::fs::read_dir(dir.join(".parts"))
        .map(|r| {
            r.flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with("part-"))
                .count()
        })
        .unwrap_or(0)
}

/// Only the result files (what a reader of the set sees).
fn result_files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    snapshot(dir)
        .into_iter()
        .filter(|(k, _)| crate::support::folders::is_result_file(k))
        .collect()
}

#[test]
fn a_killed_writer_leaves_the_old_or_the_new_set_and_resume_completes_it() {
    let d = scratch("faults", "kill");
    let old_grid = write(&d, "old.toml", FAST_GRID);
    let grid = write(&d, "new.toml", &new_grid());
    let reference = d.join("ref");
    let (code, _, err) = vbcv(&["sweep", arg(&grid), "--out", arg(&reference)]);
    assert_eq!(code, 0, "{err}");
    let new_hash = hash_of(&reference);
    let out = d.join("out");
    // (signal, when): after n parts, or as soon as the staging folder appears.
    let trials: Vec<(&str, Option<usize>)> = vec![
        ("KILL", Some(1)),
        ("TERM", Some(3)),
        ("INT", Some(8)),
        ("KILL", Some(20)),
        ("KILL", None),
        ("TERM", None),
        ("KILL", Some(40)),
    ];
    let mut outcomes = Vec::new();
    for (t, (signal, at)) in trials.iter().enumerate() {
        // The old set.
        let (code, _, err) = vbcv(&["sweep", arg(&old_grid), "--out", arg(&out)]);
        assert_eq!(code, 0, "trial {t}: {err}");
        let old_hash = hash_of(&out);
        let old_files = result_files(&out);
        let mut child = spawn(&["sweep", arg(&grid), "--out", arg(&out), "--threads", "1"]);
        let t0 = Instant::now();
        loop {
            let hit = match at {
                Some(n) => parts(&out) >= *n,
                None => out.join(".staging").exists(),
            };
            if hit
                || t0.elapsed() > Duration::from_secs(120)
                || child.try_wait().expect("wait").is_some()
            {
                break;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        let _ = Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status();
        let status = child.wait().expect("wait");
        // Old set or new set, each complete.
        let state = if out.join("manifest.json").exists() {
            let h = crate::support::folders::assert_set(&out)["results_hash"]
                .as_str()
                .expect("hash")
                .to_string();
            if h == old_hash {
                assert_eq!(result_files(&out), old_files, "trial {t}: old set intact");
                "old set"
            } else {
                assert_eq!(h, new_hash, "trial {t}: the new set is the reference's");
                "new set"
            }
        } else {
            // Killed inside the swap: the staged set waits, complete.
            assert!(
                out.join(".staging/manifest.json").is_file(),
                "trial {t}: no manifest and nothing staged"
            );
            "mid-swap"
        };
        let (code, _, err) = vbcv(&[
            "sweep",
            arg(&grid),
            "--out",
            arg(&out),
            "--resume",
            "--threads",
            "2",
        ]);
        assert_eq!(code, 0, "trial {t}: resume: {err}");
        assert_eq!(
            hash_of(&out),
            new_hash,
            "trial {t}: resumed to the reference"
        );
        assert!(!out.join(".vbcv.lock").exists(), "trial {t}: lock released");
        assert!(!out.join(".parts").exists(), "trial {t}: parts removed");
        outcomes.push(format!(
            "SIG{signal} at {} ({}): {state}, resumed bit-identical",
            at.map(|n| format!("{n} parts"))
                .unwrap_or_else(|| "staging".into()),
            if status.success() {
                "had finished"
            } else {
                "killed"
            }
        ));
    }
    println!(
        "{} kill trials:\n  {}",
        outcomes.len(),
        outcomes.join("\n  ")
    );
}

/// Unmounts on drop.
struct Mount(std::path::PathBuf);

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_leaves_the_old_set_untouched() {
    let d = scratch("faults", "diskfull");
    let mnt = d.join("mnt");
    std::fs::create_dir_all(&mnt).expect("mkdir");
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=3m", "tmpfs", arg(&mnt)])
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !mounted {
        println!("note: cannot mount a tmpfs here (not root?); disk-full test skipped");
        return;
    }
    let _guard = Mount(mnt.clone());
    let old_grid = write(&d, "old.toml", FAST_GRID);
    let grid = write(
        &d,
        "new.toml",
        &new_grid().replace("batch = 1", "batch = 8"),
    );
    let reference = d.join("ref");
    let (code, _, err) = vbcv(&["sweep", arg(&grid), "--out", arg(&reference)]);
    assert_eq!(code, 0, "{err}");
    let new_hash = hash_of(&reference);
    let out = mnt.join("out");
    let filler = mnt.join("filler");
    let mut outcomes = Vec::new();
    for free_kib in [0u64, 4, 12, 24, 48, 96, 160, 240, 400] {
        let (code, _, err) = vbcv(&["sweep", arg(&old_grid), "--out", arg(&out)]);
        assert_eq!(code, 0, "old set: {err}");
        let old_files = result_files(&out);
        // Fill the disk, then give back `free_kib`.
        {
            use std::io::Write;
            let mut f = std::fs::File::create(&filler).expect("filler");
            let block = vec![0u8; 64 * 1024];
            while f.write_all(&block).is_ok() {}
            let _ = f.flush();
            let len = f.metadata().expect("meta").len();
            f.set_len(len.saturating_sub(free_kib * 1024))
                .expect("trim");
        }
        let (code, _, err) = vbcv(&["sweep", arg(&grid), "--out", arg(&out)]);
        let state = match code {
            3 => {
                assert_eq!(
                    result_files(&out),
                    old_files,
                    "{free_kib} KiB free: old set intact"
                );
                assert_complete_set(&out);
                assert!(!out.join(".vbcv.lock").exists(), "lock released");
                assert!(err.contains("No space") || err.contains("space"), "{err}");
                "exit 3, old set intact"
            }
            0 => {
                assert_eq!(hash_of(&out), new_hash);
                "exit 0, new set complete"
            }
            other => panic!("{free_kib} KiB free: exit {other}: {err}"),
        };
        std::fs::remove_file(&filler).expect("rm filler");
        outcomes.push(format!("{free_kib} KiB free: {state}"));
    }
    println!(
        "{} disk-full trials:\n  {}",
        outcomes.len(),
        outcomes.join("\n  ")
    );
    assert!(
        outcomes.iter().any(|o| o.contains("exit 3")),
        "at least one trial ran out of space: {outcomes:?}"
    );
}

#[test]
fn a_second_writer_is_refused_while_the_first_runs() {
    let d = scratch("faults", "two");
    let first_grid = write(&d, "first.toml", &new_grid());
    let second_grid = write(&d, "second.toml", FAST_GRID);
    let reference = d.join("ref");
    let (code, _, err) = vbcv(&["sweep", arg(&first_grid), "--out", arg(&reference)]);
    assert_eq!(code, 0, "{err}");
    let first_hash = hash_of(&reference);
    let out = d.join("out");
    let mut first = spawn(&[
        "sweep",
        arg(&first_grid),
        "--out",
        arg(&out),
        "--threads",
        "1",
    ]);
    let t0 = Instant::now();
    while !out.join(".vbcv.lock").exists() && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(2));
    }
    let (code, _, err) = vbcv(&["sweep", arg(&second_grid), "--out", arg(&out)]);
    let first_status = first.wait().expect("wait");
    assert!(first_status.success(), "the first writer finishes");
    assert_eq!(code, 3, "the second writer is refused: {err}");
    assert!(err.contains("in use by another vbcv process"), "{err}");
    assert!(err.contains(&format!("pid {}", first.id())), "{err}");
    assert_eq!(
        hash_of(&out),
        first_hash,
        "the folder holds the first grid only"
    );

    // Started together: each either runs or is refused; the folder ends
    // with one complete set.
    let second_hash = {
        let r = d.join("ref2");
        let (code, _, err) = vbcv(&["sweep", arg(&second_grid), "--out", arg(&r)]);
        assert_eq!(code, 0, "{err}");
        hash_of(&r)
    };
    let mut outcomes = Vec::new();
    for t in 0..3 {
        let a = spawn(&[
            "sweep",
            arg(&first_grid),
            "--out",
            arg(&out),
            "--threads",
            "1",
        ]);
        let b = spawn(&[
            "sweep",
            arg(&second_grid),
            "--out",
            arg(&out),
            "--threads",
            "1",
        ]);
        let (ra, rb) = (
            a.wait_with_output().expect("a"),
            b.wait_with_output().expect("b"),
        );
        let codes = (ra.status.code(), rb.status.code());
        for (c, o) in [(codes.0, &ra), (codes.1, &rb)] {
            assert!(
                c == Some(0) || c == Some(3),
                "trial {t}: exit {c:?}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        assert!(
            codes.0 == Some(0) || codes.1 == Some(0),
            "trial {t}: one ran"
        );
        let h = hash_of(&out);
        assert!(
            h == first_hash || h == second_hash,
            "trial {t}: one grid's set"
        );
        outcomes.push(format!("{codes:?}"));
    }
    println!("concurrent starts (exit codes): {}", outcomes.join(", "));
}

#[test]
fn a_stale_lock_is_broken_with_a_note() {
    let d = scratch("faults", "stale");
    let grid = write(&d, "grid.toml", FAST_GRID);
    let out = d.join("out");
    std::fs::create_dir_all(&out).expect("mkdir");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    std::fs::write(
        out.join(".vbcv.lock"),
        format!("pid=4999999\nhost={host}\nproc_start=1\nstarted_unix_s=1\ncommand=vbcv sweep killed.toml\n"),
    )
    .expect("lock");
    let (code, _, err) = vbcv(&["sweep", arg(&grid), "--out", arg(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("stale lock") && err.contains("4999999"),
        "{err}"
    );
    assert_complete_set(&out);
    assert!(!out.join(".vbcv.lock").exists());
    // A lock of a live process (this test's) is respected.
    let me = std::process::id();
    let start = std::fs::read_to_string(format!("/proc/{me}/stat"))
        .ok()
        .and_then(|s| {
            let rest = s[s.rfind(')')? + 1..].to_string();
            rest.split_whitespace().nth(19).map(str::to_string)
        })
        .unwrap_or_default();
    std::fs::write(
        out.join(".vbcv.lock"),
        format!("pid={me}\nhost={host}\nproc_start={start}\nstarted_unix_s=1\ncommand=test\n"),
    )
    .expect("lock");
    let before = snapshot(&out);
    let (code, _, err) = vbcv(&["sweep", arg(&grid), "--out", arg(&out)]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("in use"), "{err}");
    assert_eq!(snapshot(&out), before);
}
