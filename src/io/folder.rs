//! The output folder of `sweep`, `merge` and `report`: an exclusive lock,
//! and a result set that is replaced as a whole.
//!
//! **Lock.** A writer first creates `DIR/.vbcv.lock` exclusively (written
//! to a temporary and hard-linked into place, so the file is never seen
//! half-written). It records the holder's pid, host, process start time and
//! command. A second writer finds it and is refused with
//! [`VbcvError::Locked`]. A lock whose process is gone (same host, no
//! `/proc/<pid>`, or a pid now used by a process that started at another
//! time) is stale: it is moved aside, checked to be the one inspected, and
//! removed, and the new writer proceeds. A lock from another host cannot be
//! checked and is respected.
//!
//! **Result set.** The new files are written into `DIR/.staging/`, the
//! manifest last (every file fsynced), then swapped in by renames: the old
//! `manifest.json` is removed first, the staged files are renamed into
//! `DIR`, result files of the old set that the new set does not have (e.g.
//! zone plots of another grid) are removed, and the new `manifest.json` is
//! renamed in last. The reader's guarantee: **whenever `manifest.json`
//! exists, it and every result file beside it belong to one complete set**
//! (the old one until the swap, the new one after it); during the swap,
//! which is a few renames, there is no manifest. A failure before the swap
//! (a full disk, an unwritable file) removes the staging folder and leaves
//! the old set as it was. A writer killed during the swap leaves a complete
//! staged set with its manifest; the next writer that takes the lock
//! finishes the swap before anything else.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Result, VbcvError};

/// The lock file's name inside the output folder.
pub const LOCK_NAME: &str = ".vbcv.lock";

/// The staging folder's name inside the output folder.
pub const STAGING_NAME: &str = ".staging";

/// The manifest: the last file of a set to be written and swapped in.
pub const MANIFEST_NAME: &str = "manifest.json";

static SEQ: AtomicU64 = AtomicU64::new(0);

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> VbcvError + '_ {
    move |source| VbcvError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Whether `name` is a result file that vbcv writes into a sweep folder
/// (and so may remove when a new set replaces it).
pub fn is_result_file(name: &str) -> bool {
    matches!(
        name,
        "samples.parquet"
            | "cells.parquet"
            | "reliability.parquet"
            | "speed_limits.md"
            | "speed_limits.csv"
            | MANIFEST_NAME
    ) || (name.starts_with("zone_") && name.ends_with(".svg"))
}

/// This machine's host name (for the lock record).
fn this_host() -> String {
    for p in ["/proc/sys/kernel/hostname", "/etc/hostname"] {
        if let Ok(s) = fs::read_to_string(p)
            && !s.trim().is_empty()
        {
            return s.trim().to_string();
        }
    }
    std::env::var("HOSTNAME").unwrap_or_else(|_| "unknown".into())
}

/// Start time of process `pid` in clock ticks since boot (field 22 of
/// `/proc/<pid>/stat`), which tells a live holder from a recycled pid.
fn proc_start(pid: u32) -> Option<u64> {
    let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(19)?.parse().ok()
}

/// A lock file's record.
#[derive(Clone, Debug, PartialEq)]
struct Holder {
    pid: u32,
    host: String,
    proc_start: Option<u64>,
    started_unix_s: u64,
    command: String,
}

impl Holder {
    fn this(command: &str) -> Self {
        let pid = std::process::id();
        Holder {
            pid,
            host: this_host(),
            proc_start: proc_start(pid),
            started_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            command: command.replace('\n', " "),
        }
    }

    fn text(&self) -> String {
        format!(
            "pid={}\nhost={}\nproc_start={}\nstarted_unix_s={}\ncommand={}\n",
            self.pid,
            self.host,
            self.proc_start.map(|s| s.to_string()).unwrap_or_default(),
            self.started_unix_s,
            self.command
        )
    }

    fn parse(text: &str) -> Option<Self> {
        let get = |k: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(k)?.strip_prefix('='))
                .map(str::to_string)
        };
        Some(Holder {
            pid: get("pid")?.parse().ok()?,
            host: get("host")?,
            proc_start: get("proc_start").and_then(|s| s.parse().ok()),
            started_unix_s: get("started_unix_s")?.parse().ok()?,
            command: get("command").unwrap_or_default(),
        })
    }

    /// `Some(false)` when the holder is certainly gone, `Some(true)` when it
    /// runs, `None` when this machine cannot tell (another host, no /proc).
    fn alive(&self) -> Option<bool> {
        if self.host != this_host() || !Path::new("/proc/self/stat").exists() {
            return None;
        }
        match proc_start(self.pid) {
            None => Some(false),
            Some(now) => Some(self.proc_start.is_none_or(|s| s == now)),
        }
    }

    fn describe(&self) -> String {
        format!(
            "pid {} on {}, started at {} (Unix time), `{}`",
            self.pid, self.host, self.started_unix_s, self.command
        )
    }
}

/// Write `text` to a new file at `path`, failing with `AlreadyExists` if
/// there is one. Written to a temporary and hard-linked into place, so that
/// the file is complete whenever it exists.
fn create_exclusive(path: &Path, text: &str) -> std::io::Result<()> {
    let tmp = path.with_file_name(format!(
        "{LOCK_NAME}.tmp-{}-{}",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::Relaxed)
    ));
    let mut f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
    let written = f.write_all(text.as_bytes()).and_then(|_| f.sync_all());
    drop(f);
    let linked = written.and_then(|_| fs::hard_link(&tmp, path));
    let _ = fs::remove_file(&tmp);
    match linked {
        Err(e) if e.kind() == std::io::ErrorKind::Unsupported => {
            // A file system without hard links: plain exclusive creation
            // (a holder killed in the instant between create and write
            // leaves an unreadable lock, which is refused, not broken).
            let mut f = OpenOptions::new().write(true).create_new(true).open(path)?;
            f.write_all(text.as_bytes())?;
            f.sync_all()
        }
        other => other,
    }
}

fn sync_dir(dir: &Path) {
    // Best effort: makes renames durable; they have happened either way.
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// An exclusive lock on an output folder, released (the lock file removed)
/// on drop.
#[derive(Debug)]
pub struct FolderLock {
    dir: PathBuf,
    text: String,
    /// The record of a stale lock (its holder gone) that was broken to take
    /// this one, for a note to the user.
    pub broke_stale: Option<String>,
    /// Whether taking the lock finished a swap that a killed writer had
    /// left half done.
    pub finished_swap: bool,
}

impl FolderLock {
    /// Create `dir` if needed and lock it for `command` (a short text for
    /// the record, e.g. `sweep grids/quick.toml`). Refused with
    /// [`VbcvError::Locked`] while another live process holds it; a stale
    /// lock is broken. Once locked, an interrupted swap is finished and
    /// leftovers of killed writers (staging folders, temporaries) are
    /// removed.
    pub fn acquire(dir: &Path, command: &str) -> Result<Self> {
        fs::create_dir_all(dir).map_err(io(dir))?;
        let path = dir.join(LOCK_NAME);
        let me = Holder::this(command);
        let text = me.text();
        let mut broke_stale = None;
        for _ in 0..8 {
            match create_exclusive(&path, &text) {
                Ok(()) => {
                    let mut lock = FolderLock {
                        dir: dir.to_path_buf(),
                        text,
                        broke_stale,
                        finished_swap: false,
                    };
                    lock.finished_swap = recover(dir)?;
                    return Ok(lock);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(io(&path)(e)),
            }
            let old = match fs::read_to_string(&path) {
                Ok(t) => t,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => return Err(io(&path)(e)),
            };
            let holder = Holder::parse(&old);
            let Some(h) = holder.filter(|h| h.alive() == Some(false)) else {
                return Err(VbcvError::Locked {
                    dir: dir.to_path_buf(),
                    lock: dir.join(LOCK_NAME),
                    holder: Holder::parse(&old)
                        .map(|h| h.describe())
                        .unwrap_or_else(|| format!("unreadable lock record {old:?}")),
                });
            };
            // Stale. Move it aside under a name of our own, so that of two
            // processes breaking it at once only one succeeds, and check
            // that what was moved is the record inspected (not a fresh lock
            // taken in between, which is put back).
            let aside = dir.join(format!(
                "{LOCK_NAME}.stale-{}-{}",
                std::process::id(),
                SEQ.fetch_add(1, Ordering::Relaxed)
            ));
            match fs::rename(&path, &aside) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => return Err(io(&path)(e)),
            }
            let moved = fs::read_to_string(&aside).unwrap_or_default();
            if moved != old {
                let _ = fs::hard_link(&aside, &path);
            } else {
                broke_stale = Some(h.describe());
            }
            let _ = fs::remove_file(&aside);
        }
        Err(VbcvError::Locked {
            dir: dir.to_path_buf(),
            lock: dir.join(LOCK_NAME),
            holder: "another process keeps taking the lock".into(),
        })
    }

    /// The locked folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// A fresh, empty staging folder for the new result set.
    pub fn stage(&self) -> Result<Staging<'_>> {
        let path = self.dir.join(STAGING_NAME);
        if path.exists() {
            fs::remove_dir_all(&path).map_err(io(&path))?;
        }
        fs::create_dir(&path).map_err(io(&path))?;
        Ok(Staging {
            lock: self,
            path,
            done: false,
        })
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let path = self.dir.join(LOCK_NAME);
        // Only our own record is removed.
        if fs::read_to_string(&path).is_ok_and(|t| t == self.text) {
            let _ = fs::remove_file(&path);
        }
    }
}

/// A staging folder inside a locked output folder: the new result set is
/// written here, then [`Staging::commit`] swaps it in. Dropped without a
/// commit, it is removed and the old set stays as it was.
#[derive(Debug)]
pub struct Staging<'a> {
    lock: &'a FolderLock,
    path: PathBuf,
    done: bool,
}

impl Staging<'_> {
    /// The staging folder: write every new file here, `manifest.json` last.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Swap the staged set in (see the module documentation). `set` names
    /// every file of the new set, including files already in the folder
    /// that stay (e.g. `samples.parquet` for `vbcv report`); result files
    /// not in it are removed. The staged `manifest.json` must exist.
    /// Returns the paths of the set in the output folder.
    pub fn commit(mut self, set: &[String]) -> Result<Vec<PathBuf>> {
        let staged_manifest = self.path.join(MANIFEST_NAME);
        if !staged_manifest.is_file() {
            return Err(VbcvError::Internal(format!(
                "{}: the staged set has no manifest",
                self.path.display()
            )));
        }
        swap_in(&self.lock.dir, &self.path, set)?;
        self.done = true;
        Ok(set.iter().map(|n| self.lock.dir.join(n)).collect())
    }
}

impl Drop for Staging<'_> {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_dir_all(&self.path);
        }
    }
}

/// The swap: old manifest out, staged files in, stale results out, new
/// manifest in, staging folder removed.
fn swap_in(dir: &Path, staging: &Path, set: &[String]) -> Result<()> {
    let manifest = dir.join(MANIFEST_NAME);
    match fs::remove_file(&manifest) {
        Ok(()) => sync_dir(dir),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io(&manifest)(e)),
    }
    for entry in fs::read_dir(staging).map_err(io(staging))? {
        let entry = entry.map_err(io(staging))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if name == MANIFEST_NAME || name.starts_with('.') {
            continue;
        }
        let to = dir.join(name);
        fs::rename(entry.path(), &to).map_err(io(&to))?;
    }
    for entry in fs::read_dir(dir).map_err(io(dir))? {
        let entry = entry.map_err(io(dir))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if name != MANIFEST_NAME && is_result_file(name) && !set.iter().any(|s| s == name) {
            fs::remove_file(entry.path()).map_err(io(&entry.path()))?;
        }
    }
    sync_dir(dir);
    fs::rename(staging.join(MANIFEST_NAME), &manifest).map_err(io(&manifest))?;
    sync_dir(dir);
    fs::remove_dir_all(staging).map_err(io(staging))?;
    Ok(())
}

/// Under the lock: finish a swap that a killed writer left (its staged
/// manifest exists), or drop an incomplete staging folder; remove stray
/// temporaries. Returns whether a swap was finished.
fn recover(dir: &Path) -> Result<bool> {
    let staging = dir.join(STAGING_NAME);
    let mut finished = false;
    if staging.join(MANIFEST_NAME).is_file() {
        let staged: Option<serde_json::Value> = fs::read_to_string(staging.join(MANIFEST_NAME))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let set: Vec<String> = staged
            .as_ref()
            .and_then(|m| m.get("files"))
            .and_then(|f| serde_json::from_value(f.clone()).ok())
            .unwrap_or_else(|| {
                // No list: keep every result file there is.
                fs::read_dir(dir)
                    .into_iter()
                    .flatten()
                    .chain(fs::read_dir(&staging).into_iter().flatten())
                    .filter_map(|e| e.ok()?.file_name().into_string().ok())
                    .collect()
            });
        swap_in(dir, &staging, &set)?;
        finished = true;
    } else if staging.exists() {
        fs::remove_dir_all(&staging).map_err(io(&staging))?;
    }
    // Temporaries of atomic writes (`.NAME.tmp-*`), lock records and
    // probes of killed processes: nobody else writes here while we hold
    // the lock.
    for entry in fs::read_dir(dir).map_err(io(dir))? {
        let entry = entry.map_err(io(dir))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let stray = (name.starts_with('.') && name.contains(".tmp-"))
            || name.starts_with(&format!("{LOCK_NAME}.stale-"))
            || name.starts_with(".vbcv-probe-");
        if stray && entry.file_type().is_ok_and(|t| t.is_file()) {
            let _ = fs::remove_file(entry.path());
        }
    }
    Ok(finished)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("vbcv-folder-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_second_lock_is_refused_and_released_on_drop() {
        let d = scratch("second");
        let a = FolderLock::acquire(&d, "first").expect("lock");
        let err = FolderLock::acquire(&d, "second").expect_err("refused");
        assert!(matches!(err, VbcvError::Locked { .. }), "{err}");
        assert!(err.to_string().contains("first"), "{err}");
        drop(a);
        assert!(!d.join(LOCK_NAME).exists());
        FolderLock::acquire(&d, "third").expect("free again");
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn a_stale_lock_is_broken() {
        let d = scratch("stale");
        fs::create_dir_all(&d).expect("dir");
        // A pid that cannot be running (above the kernel's pid_max).
        let dead = Holder {
            pid: 4_999_999,
            ..Holder::this("killed sweep")
        };
        fs::write(d.join(LOCK_NAME), dead.text()).expect("write");
        let l = FolderLock::acquire(&d, "new").expect("stale lock broken");
        assert!(
            l.broke_stale
                .as_deref()
                .is_some_and(|s| s.contains("4999999"))
        );
        // A live holder whose pid was recycled (another start time) is stale too.
        drop(l);
        let recycled = Holder {
            proc_start: Some(1),
            ..Holder::this("old")
        };
        fs::write(d.join(LOCK_NAME), recycled.text()).expect("write");
        assert!(FolderLock::acquire(&d, "new").is_ok());
        // Another host cannot be checked: respected.
        let remote = Holder {
            host: "elsewhere.example".into(),
            ..dead
        };
        fs::write(d.join(LOCK_NAME), remote.text()).expect("write");
        assert!(matches!(
            FolderLock::acquire(&d, "new"),
            Err(VbcvError::Locked { .. })
        ));
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn a_swap_replaces_the_set_and_an_interrupted_one_is_finished() {
        let d = scratch("swap");
        fs::create_dir_all(&d).expect("dir");
        for (n, t) in [
            ("samples.parquet", "old"),
            ("zone_a.svg", "old"),
            (MANIFEST_NAME, "old"),
            ("notes.txt", "mine"),
        ] {
            fs::write(d.join(n), t).expect("write");
        }
        let lock = FolderLock::acquire(&d, "t").expect("lock");
        let st = lock.stage().expect("stage");
        fs::write(st.path().join("samples.parquet"), "new").expect("w");
        fs::write(st.path().join(MANIFEST_NAME), "new").expect("w");
        st.commit(&["samples.parquet".into(), MANIFEST_NAME.into()])
            .expect("commit");
        assert_eq!(
            fs::read_to_string(d.join("samples.parquet")).unwrap(),
            "new"
        );
        assert_eq!(fs::read_to_string(d.join(MANIFEST_NAME)).unwrap(), "new");
        assert!(!d.join("zone_a.svg").exists(), "stale plot removed");
        assert!(d.join("notes.txt").exists(), "other files are left alone");
        assert!(!d.join(STAGING_NAME).exists());
        // A staging folder dropped without commit leaves the set alone.
        {
            let st = lock.stage().expect("stage");
            fs::write(st.path().join("samples.parquet"), "half").expect("w");
        }
        assert_eq!(
            fs::read_to_string(d.join("samples.parquet")).unwrap(),
            "new"
        );
        assert!(!d.join(STAGING_NAME).exists());
        drop(lock);
        // A writer killed mid-swap: new samples in place, no manifest, the
        // staged manifest waiting. The next lock finishes the swap.
        fs::remove_file(d.join(MANIFEST_NAME)).expect("rm");
        fs::create_dir(d.join(STAGING_NAME)).expect("mk");
        fs::write(d.join(STAGING_NAME).join("cells.parquet"), "newer").expect("w");
        fs::write(
            d.join(STAGING_NAME).join(MANIFEST_NAME),
            r#"{"files": ["samples.parquet", "cells.parquet", "manifest.json"]}"#,
        )
        .expect("w");
        fs::write(d.join(".samples.parquet.tmp-1-2"), "junk").expect("w");
        let lock = FolderLock::acquire(&d, "t").expect("lock");
        assert!(lock.finished_swap);
        assert_eq!(
            fs::read_to_string(d.join("cells.parquet")).unwrap(),
            "newer"
        );
        assert!(d.join(MANIFEST_NAME).is_file());
        assert!(!d.join(".samples.parquet.tmp-1-2").exists());
        drop(lock);
        let _ = fs::remove_dir_all(&d);
    }
}
