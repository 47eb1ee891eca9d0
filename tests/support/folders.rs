//! Helpers of the output-folder tests (bad inputs, faults): running the
//! binary, scratch folders, folder snapshots and the complete-set check.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Every file under `dir` (relative path → bytes); folders as empty
/// entries ending in `/`.
pub fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        let Ok(rd) = std::fs::read_dir(d) else { return };
        for e in rd.flatten() {
            let p = e.path();
            let rel = p
                .strip_prefix(root)
                .expect("under root")
                .to_string_lossy()
                .into_owned();
            if p.is_dir() {
                out.insert(format!("{rel}/"), Vec::new());
                walk(root, &p, out);
            } else {
                out.insert(rel, std::fs::read(&p).unwrap_or_default());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// The result files vbcv writes into a sweep folder.
pub fn is_result_file(name: &str) -> bool {
    matches!(
        name,
        "samples.parquet"
            | "cells.parquet"
            | "reliability.parquet"
            | "speed_limits.md"
            | "speed_limits.csv"
            | "manifest.json"
    ) || (name.starts_with("zone_") && name.ends_with(".svg"))
}

/// The folder holds one complete result set: a manifest whose `files` are
/// exactly the result files present, whose `results_hash` is that of
/// `samples.parquet`, and no staging folder or temporary. Returns the
/// manifest.
pub fn assert_complete_set(dir: &Path) -> serde_json::Value {
    let m = assert_set(dir);
    let stray: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| n == ".staging" || n.contains(".tmp-"))
        .collect();
    assert!(stray.is_empty(), "{}: leftovers {stray:?}", dir.display());
    m
}

/// [`assert_complete_set`] without the leftover check: what a reader sees
/// right after a writer was killed (its staging folder or temporaries,
/// which the next writer removes, may still be there).
pub fn assert_set(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("manifest.json"))
        .unwrap_or_else(|e| panic!("{}: no manifest: {e}", dir.display()));
    let m: serde_json::Value = serde_json::from_str(&text).expect("manifest is JSON");
    let mut listed: Vec<String> = m["files"]
        .as_array()
        .expect("manifest lists its files")
        .iter()
        .map(|v| v.as_str().expect("name").to_string())
        .collect();
    listed.sort();
    let mut present: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| is_result_file(n))
        .collect();
    present.sort();
    assert_eq!(
        listed,
        present,
        "{}: the set is the listed one",
        dir.display()
    );
    let (t, _) = vbcv::io::table::read_parquet(&dir.join("samples.parquet")).expect("samples");
    assert_eq!(
        m["results_hash"].as_str().expect("hash"),
        format!("{:016x}", t.content_hash()),
        "{}: samples.parquet belongs to the manifest",
        dir.display()
    );
    m
}

/// A fast grid: a beam crossed by a moving force, 2 speeds × 2 samples.
pub const FAST_GRID: &str = r#"
[sweep]
samples = 2
seed = 5
speed = [10.0, 20.0]
batch = 1

[case.bridge]
model = "beam"
span = 25.0
EI = 8.535e10
mass_per_length = 2303.0
elements = 10

[[case.vehicles]]
model = "moving-force"
force = 1.0e5
speed = 10.0

[case.track]
irregularity = "china-60kg-seamless"

[case.solver]
dt = 0.002
modes = 4
"#;

/// Write `text` as `name` in `dir`.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

/// `s` as an argument.
pub fn arg(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}
