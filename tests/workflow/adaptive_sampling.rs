//! Adaptive sampling and the speed-limit search (docs/DESIGN.md §7): the
//! verdicts adaptive sampling decides against a large fixed-sample run of
//! the same cells; the search's table against the exhaustive grid's; and
//! bit-identical results for 1 and 2 threads, sharded and merged, killed
//! and resumed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::cli::scratch;
use vbcv::io::table::{ColumnData, Table, read_parquet};
use vbcv::sweep::{SweepOptions, merge, plan_sweep, run_sweep};

/// A beam crossed by a sprung mass on an irregular track: fast samples
/// whose vehicle acceleration spreads, judged against a tight limit so
/// that cells are safe, unsafe and close to the limit. Three dampings are
/// three groups of seven speeds.
const GRID: &str = r#"
[sweep]
samples = {min = 10, max = 160}
seed = 7
speed = [8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0]
batch = 8
[sweep.axes]
"vehicles.damping" = [1000.0, 4000.0, 16000.0]

[limits]
vehicle_vert_acc_mps2 = 1.6

[case.bridge]
model = "beam"
span = 25.0
EI = 8.535e10
mass_per_length = 2303.0
elements = 10

[[case.vehicles]]
model = "sprung-mass"
mass = 5750.0
stiffness = 1595e3
damping = 2000.0
speed = 10.0
entry_position = -5.0

[case.track]
irregularity = "china-60kg-seamless"

[case.solver]
dt = 0.001
modes = 4
"#;

fn grid_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write grid");
    p
}

fn opts(out: &Path, threads: usize, shard: (usize, usize)) -> SweepOptions {
    SweepOptions {
        out: out.to_path_buf(),
        threads: Some(threads),
        shard,
        resume: false,
        progress: false,
    }
}

fn table(dir: &Path, name: &str) -> Table {
    read_parquet(&dir.join(name)).expect("table").0
}

fn strs(t: &Table, c: &str) -> Vec<String> {
    match t.column(c) {
        Some(ColumnData::Str(v)) => v.clone(),
        _ => panic!("no text column {c}"),
    }
}

fn u64s(t: &Table, c: &str) -> Vec<u64> {
    match t.column(c) {
        Some(ColumnData::U64(v)) => v.clone(),
        _ => panic!("no u64 column {c}"),
    }
}

fn bools(t: &Table, c: &str) -> Vec<bool> {
    match t.column(c) {
        Some(ColumnData::Bool(v)) => v.clone(),
        _ => panic!("no bool column {c}"),
    }
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).expect("manifest"))
        .expect("json")
}

fn bytes(dir: &Path, f: &str) -> Vec<u8> {
    std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(f).display()))
}

#[test]
fn adaptive_verdicts_agree_with_a_large_fixed_sample_run() {
    let d = scratch("adaptive", "agree");
    let adaptive = d.join("adaptive");
    // Ten of the cells (five speeds, two dampings) keep the large run
    // short.
    let grid = GRID
        .replace(
            "speed = [8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0]",
            "speed = [8.0, 11.0, 14.0, 17.0, 20.0]",
        )
        .replace("[1000.0, 4000.0, 16000.0]", "[1000.0, 4000.0]");
    run_sweep(
        &plan_sweep(&grid_file(&d, "a.toml", &grid)).expect("plan"),
        &opts(&adaptive, 2, (0, 1)),
    )
    .expect("adaptive");
    // The same cells with 240 samples each, 1.5 times the adaptive max (the
    // adaptive cells' samples are the first of these: sample k of cell c
    // is one draw).
    let fixed = d.join("fixed");
    let text = grid.replace("samples = {min = 10, max = 160}", "samples = 240");
    run_sweep(
        &plan_sweep(&grid_file(&d, "f.toml", &text)).expect("plan"),
        &opts(&fixed, 2, (0, 1)),
    )
    .expect("fixed");
    let (a, f) = (
        table(&adaptive, "cells.parquet"),
        table(&fixed, "cells.parquet"),
    );
    let (av, fv, fsafe) = (strs(&a, "verdict"), strs(&f, "verdict"), bools(&f, "safe"));
    let n = u64s(&a, "n_samples");
    let (mut decided, mut agree, mut by_kind) = (0, 0, BTreeMap::new());
    for r in 0..a.rows() {
        *by_kind.entry((av[r].clone(), n[r])).or_insert(0) += 1;
        match av[r].as_str() {
            "undecided" => assert_eq!(n[r], 160, "an undecided cell ran to max (row {r})"),
            v => {
                decided += 1;
                // The large run's point verdict is the best estimate of
                // the truth; a decided verdict of the large run must not
                // be the opposite one.
                let truth = if fsafe[r] { "safe" } else { "unsafe" };
                if v == truth {
                    agree += 1;
                }
                assert_ne!(
                    fv[r].as_str(),
                    if v == "safe" { "unsafe" } else { "safe" },
                    "row {r}: adaptive {v} at {} samples, 240 samples decide {}",
                    n[r],
                    fv[r]
                );
            }
        }
    }
    let used: u64 = n.iter().sum();
    println!(
        "adaptive: {decided} of {} cells decided, {agree} agree with 240 samples' point verdict; {used} samples against {} fixed; (verdict, samples) → cells: {by_kind:?}",
        a.rows(),
        240 * a.rows()
    );
    assert_eq!(agree, decided, "every decided verdict agrees");
    assert!(decided >= a.rows() / 2, "most cells are decided: {decided}");
    assert!(
        by_kind.keys().any(|(v, k)| v == "unsafe" && *k == 10),
        "some cells are decided unsafe in the first round: {by_kind:?}"
    );
    assert!(
        by_kind.keys().any(|(v, k)| v == "safe" && *k < 160),
        "some cells are decided safe before max: {by_kind:?}"
    );
    assert!(used < 160 * a.rows() as u64 / 2, "{used} samples");
    let m = manifest(&adaptive);
    assert_eq!(m["adaptive"]["samples"], used);
    assert_eq!(m["samples_in_file"], used);
    assert_eq!(m["sampling"]["min"], 10);
}

/// `(max_safe_speed_mps, next_speed_mps)` of each speed-limit row, by its
/// `axis_vehicles_damping`.
fn limits(dir: &Path) -> BTreeMap<String, (String, String, String, String)> {
    let text = std::fs::read_to_string(dir.join("speed_limits.csv")).expect("csv");
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).expect(n);
    let (k, ms, nx, lv, dec) = (
        col("axis_vehicles_damping"),
        col("max_safe_speed_mps"),
        col("next_speed_mps"),
        col("limit_verdict"),
        col("limit_decided"),
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[k].to_string(),
                (
                    f[ms].to_string(),
                    f[nx].to_string(),
                    f[lv].to_string(),
                    f[dec].to_string(),
                ),
            )
        })
        .collect()
}

#[test]
fn the_speed_limit_search_gives_the_exhaustive_table_with_fewer_cells() {
    let d = scratch("adaptive", "search");
    let (grid, search) = (d.join("grid"), d.join("search"));
    run_sweep(
        &plan_sweep(&grid_file(&d, "g.toml", GRID)).expect("plan"),
        &opts(&grid, 2, (0, 1)),
    )
    .expect("grid");
    let text = GRID.replace("seed = 7\n", "seed = 7\nmode = \"speed-limit\"\n");
    run_sweep(
        &plan_sweep(&grid_file(&d, "s.toml", &text)).expect("plan"),
        &opts(&search, 2, (0, 1)),
    )
    .expect("search");
    // The visited cells are the exhaustive grid's, bit for bit.
    let (g, s) = (
        table(&grid, "cells.parquet"),
        table(&search, "cells.parquet"),
    );
    let (gc, sc) = (u64s(&g, "cell"), u64s(&s, "cell"));
    let rows: Vec<usize> = sc
        .iter()
        .map(|c| gc.iter().position(|x| x == c).expect("a grid cell"))
        .collect();
    assert_eq!(g.select_rows(&rows).content_hash(), s.content_hash());
    // The table, row by row.
    let (gl, sl) = (limits(&grid), limits(&search));
    assert_eq!(gl.len(), 3);
    let mut decided = 0;
    for (k, (g_safe, g_next, g_verdict, g_decided)) in &gl {
        let (s_safe, s_next, s_verdict, _) = &sl[k];
        assert_eq!(
            (g_safe, g_next, g_verdict),
            (s_safe, s_next, s_verdict),
            "damping {k}"
        );
        decided += usize::from(g_decided == "true");
    }
    let m = manifest(&search);
    let sr = &m["search"];
    let visited = sr["cells_visited"].as_u64().expect("visited");
    let samples = sr["samples"].as_u64().expect("samples");
    let exhaustive = manifest(&grid)["samples_in_file"].as_u64().expect("n");
    println!(
        "search: {visited} of {} cells, {samples} of the exhaustive grid's {exhaustive} samples; {decided} of 3 limits decided",
        g.rows()
    );
    assert_eq!(visited as usize, s.rows());
    assert_eq!(sr["exhaustive_cells"], 21);
    assert_eq!(sr["exhaustive_samples_max"], 21 * 160);
    assert!(sr["contradictions"].as_array().expect("list").is_empty());
    // Measured 13 of 21 (11 before an all-safe guess was checked on the
    // top two speeds instead of the top one).
    assert!(visited <= 13, "{visited} cells");
    assert!(samples < exhaustive * 2 / 3, "{samples} vs {exhaustive}");
    let md = std::fs::read_to_string(search.join("speed_limits.md")).expect("md");
    assert!(md.contains("## Speed-limit search") && md.contains("monotone in speed"));
}

/// The act-truss grid of sweep_reliability.rs (slow enough samples to kill
/// a run mid-schedule), adaptive.
const SLOW: &str = r#"
[sweep]
samples = {min = 4, max = 16}
seed = 11
speed = [4.0, 7.0, 10.0]
support = ["rigid", "lrb"]
batch = 2

[limits]
bridge_lat_acc_mps2 = 0.05

[case.bridge]
model = "act-truss"

[[case.vehicles]]
model = "container-vehicle"
speed = 4.0
entry_position = -6.0

[case.track]
irregularity = "china-60kg-seamless"

[case.solver]
dt = 0.002
duration = 0.8
max_frequency_hz = 12.0
# The run is 3.2 m of travel: with the start fade (2 m) the track hardly
# acts and every cell is decided in the first round; the schedule this
# test needs (a second round to be killed in) is the sharp start's.
start_fade_m = 0.0
"#;

#[test]
fn adaptive_results_do_not_depend_on_threads_shards_or_resume() {
    let d = scratch("adaptive", "determinism");
    // Ten cells, rounds of 5, 10, 20 and 40 samples.
    let small = GRID
        .replace(
            "speed = [8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0]",
            "speed = [8.0, 11.0, 14.0, 17.0, 20.0]",
        )
        .replace("[1000.0, 4000.0, 16000.0]", "[1000.0, 4000.0]")
        .replace("{min = 10, max = 160}", "{min = 5, max = 40}");
    for (name, text) in [
        ("grid", small.clone()),
        (
            "search",
            small.replace("seed = 7\n", "seed = 7\nmode = \"speed-limit\"\n"),
        ),
    ] {
        let plan = plan_sweep(&grid_file(&d, &format!("{name}.toml"), &text)).expect("plan");
        let (t1, t2) = (d.join(format!("{name}-t1")), d.join(format!("{name}-t2")));
        run_sweep(&plan, &opts(&t1, 1, (0, 1))).expect("1 thread");
        run_sweep(&plan, &opts(&t2, 2, (0, 1))).expect("2 threads");
        let shards: Vec<PathBuf> = (0..3).map(|i| d.join(format!("{name}-s{i}"))).collect();
        for (i, s) in shards.iter().enumerate() {
            run_sweep(&plan, &opts(s, 1 + i % 2, (i, 3))).expect("shard");
        }
        let merged = d.join(format!("{name}-merged"));
        merge(
            &[shards[2].clone(), shards[0].clone(), shards[1].clone()],
            &merged,
        )
        .expect("merge");
        for f in [
            "samples.parquet",
            "cells.parquet",
            "speed_limits.csv",
            "speed_limits.md",
            "reliability.parquet",
        ] {
            assert_eq!(bytes(&t1, f), bytes(&t2, f), "{name}: {f}, 1 vs 2 threads");
            assert_eq!(
                bytes(&t1, f),
                bytes(&merged, f),
                "{name}: {f}, merged shards"
            );
        }
        let (m1, mm) = (manifest(&t1), manifest(&merged));
        assert_eq!(m1["results_hash"], mm["results_hash"]);
        assert_eq!(m1["adaptive"]["samples"], mm["adaptive"]["samples"]);
        assert_eq!(
            m1["adaptive"]["cells_by_samples"],
            mm["adaptive"]["cells_by_samples"]
        );
        if name == "search" {
            assert_eq!(m1["search"]["cells_visited"], mm["search"]["cells_visited"]);
            assert_eq!(m1["search"]["samples"], mm["search"]["samples"]);
        }
        // Shards missing, or one given twice, are refused.
        let e = merge(&[shards[0].clone()], &d.join("bad")).expect_err("a missing shard");
        assert!(e.to_string().contains("1/3, 2/3 missing"), "{e}");
        assert!(merge(&[shards[0].clone(), shards[0].clone()], &d.join("bad")).is_err());
    }
}

#[test]
fn a_killed_adaptive_sweep_resumes_mid_schedule() {
    let d = scratch("adaptive", "resume");
    let grid = grid_file(&d, "slow.toml", SLOW);
    let reference = d.join("ref");
    run_sweep(
        &plan_sweep(&grid).expect("plan"),
        &opts(&reference, 2, (0, 1)),
    )
    .expect("ref");
    let rm = manifest(&reference);
    let total = rm["samples_in_file"].as_u64().expect("n") as usize;
    // Past the first round (6 cells × 4 samples in parts of 2) into the
    // next: the kill falls mid-schedule.
    let out = d.join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_vbcv"))
        .args([
            "sweep",
            grid.to_str().expect("utf8"),
            "--out",
            out.to_str().expect("utf8"),
            "--threads",
            "1",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    let parts = out.join(".parts");
    let t0 = std::time::Instant::now();
    loop {
        let n = std::fs::read_dir(&parts)
            .map(|r| {
                r.flatten()
                    .filter(|e| e.file_name().to_string_lossy().starts_with("part-"))
                    .count()
            })
            .unwrap_or(0);
        if n >= 14 || t0.elapsed().as_secs() > 120 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child.kill().expect("kill");
    let _ = child.wait();
    assert!(
        !out.join("samples.parquet").exists(),
        "killed before the end"
    );
    let mut o = opts(&out, 2, (0, 1));
    o.resume = true;
    let outcome = run_sweep(&plan_sweep(&grid).expect("plan"), &o).expect("resume");
    println!(
        "resumed {} samples, ran {} (of {total}; reference rounds {})",
        outcome.samples_resumed, outcome.samples_run, rm["adaptive"]["rounds"]
    );
    assert!(outcome.samples_resumed >= 26, "{}", outcome.samples_resumed);
    assert_eq!(outcome.samples_resumed + outcome.samples_run, total);
    for f in ["samples.parquet", "cells.parquet", "speed_limits.csv"] {
        assert_eq!(bytes(&out, f), bytes(&reference, f), "{f}");
    }
    assert!(
        rm["adaptive"]["cells_by_samples"]
            .as_object()
            .expect("counts")
            .iter()
            .filter(|(_, v)| v.as_u64() > Some(0))
            .count()
            >= 2,
        "cells end at different counts: {}",
        rm["adaptive"]
    );
}
