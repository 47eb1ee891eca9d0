//! Bad inputs, as a new user would write them, at the grid, case and
//! command-line levels (and for `merge` and `report`). For each input:
//! exit code 2; a message that names the file, the key and the value; no
//! output folder created; an earlier result in the folder left as it was.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::support::cli::{scratch, vbcv};
use crate::support::folders::{FAST_GRID, arg, assert_complete_set, snapshot, write};

/// Earlier results of the fast grid (unsharded and its two shards), made
/// once and copied into each case's folder.
struct Fixture {
    good: PathBuf,
    shard0: PathBuf,
    shard1: PathBuf,
    other_shard: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let d = scratch("bad", "fixture");
        let grid = write(&d, "grid.toml", FAST_GRID);
        let run = |out: &Path, extra: &[&str]| {
            let mut a = vec!["sweep", arg(&grid), "--out", arg(out), "--threads", "2"];
            a.extend_from_slice(extra);
            let (code, _, err) = vbcv(&a);
            assert_eq!(code, 0, "fixture: {err}");
        };
        let good = d.join("good");
        run(&good, &[]);
        if std::env::var_os("VBCV_BIN").is_none() {
            assert_complete_set(&good);
        }
        let (shard0, shard1) = (d.join("s0"), d.join("s1"));
        run(&shard0, &["--shard", "0/2"]);
        run(&shard1, &["--shard", "1/2"]);
        let other = write(&d, "other.toml", &FAST_GRID.replace("seed = 5", "seed = 6"));
        let other_shard = d.join("o1");
        let (code, _, err) = vbcv(&[
            "sweep",
            arg(&other),
            "--out",
            arg(&other_shard),
            "--shard",
            "1/2",
        ]);
        assert_eq!(code, 0, "{err}");
        Fixture {
            good,
            shard0,
            shard1,
            other_shard,
        }
    })
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read").flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).expect("copy");
        }
    }
}

/// A bad grid or command line for `vbcv sweep`.
struct Bad<'a> {
    name: &'a str,
    /// The grid text (written as `grid.toml`).
    grid: String,
    /// Extra files beside the grid.
    files: Vec<(&'a str, Vec<u8>)>,
    /// Extra arguments after `--out DIR`.
    args: Vec<&'a str>,
    /// Fragments the message must contain (the key and the value).
    expect: Vec<&'a str>,
    /// Whether a fresh `--out` must not be created (false where the
    /// refusal depends on what the folder holds, e.g. `--resume`).
    fresh: bool,
    /// Prepare the earlier result before the run (e.g. plant parts).
    setup: Option<fn(&Path)>,
}

impl<'a> Bad<'a> {
    fn new(name: &'a str, grid: String, expect: &[&'a str]) -> Self {
        Bad {
            name,
            grid,
            files: Vec::new(),
            args: Vec::new(),
            expect: expect.to_vec(),
            fresh: true,
            setup: None,
        }
    }
}

/// Run every case; return the failures (so that one report lists them all).
fn check_all(cases: Vec<Bad<'_>>) -> usize {
    let mut failures = Vec::new();
    let n = cases.len();
    for c in cases {
        let d = scratch("bad", c.name);
        let grid = write(&d, "grid.toml", &c.grid);
        for (f, bytes) in &c.files {
            std::fs::write(d.join(f), bytes).expect("write");
        }
        // 1. A fresh output folder: refused, and not created.
        let check = |out: &Path, what: &str, failures: &mut Vec<String>| {
            let mut a = vec!["sweep", arg(&grid), "--out", arg(out)];
            a.extend(c.args.iter().copied());
            let (code, _, err) = vbcv(&a);
            let mut why = Vec::new();
            if code != 2 {
                why.push(format!("exit {code}"));
            }
            if !err.contains("grid.toml") {
                why.push("the message does not name the file".to_string());
            }
            for e in &c.expect {
                if !err.contains(e) {
                    why.push(format!("no `{e}` in the message"));
                }
            }
            if err.contains("Array(") || err.contains("Float(") || err.contains("String(") {
                why.push("Rust debug text in the message".into());
            }
            if !why.is_empty() {
                failures.push(format!(
                    "{} ({what}): {}; stderr: {err}",
                    c.name,
                    why.join(", ")
                ));
            }
        };
        if c.fresh {
            let fresh = d.join("fresh");
            check(&fresh, "fresh folder", &mut failures);
            if fresh.exists() {
                failures.push(format!("{}: the output folder was created", c.name));
            }
        }
        // 2. Aimed at an earlier result: refused, and the folder unchanged.
        let good = d.join("good");
        copy_dir(&fixture().good, &good);
        if let Some(s) = c.setup {
            s(&good);
        }
        let before = snapshot(&good);
        check(&good, "earlier result", &mut failures);
        if snapshot(&good) != before {
            failures.push(format!("{}: the earlier result was changed", c.name));
        }
        let _ = std::fs::remove_dir_all(&d);
    }
    assert!(
        failures.is_empty(),
        "{} of {n} bad inputs not refused cleanly:\n{}",
        failures.len(),
        failures.join("\n")
    );
    println!("{n} bad inputs refused cleanly");
    n
}

fn with_axes(axes: &str) -> String {
    FAST_GRID.replace("batch = 1\n", &format!("batch = 1\n[sweep.axes]\n{axes}\n"))
}

fn with_sweep(line: &str) -> String {
    FAST_GRID.replace("batch = 1\n", &format!("batch = 1\n{line}\n"))
}

const ACT: &str = r#"
[sweep]
samples = 1
speed = [4.0, 8.0]
running = ["single"]

[case.bridge]
model = "act-truss"

[[case.vehicles]]
model = "container-vehicle"
speed = 4.0
entry_position = -6.0

[case.solver]
dt = 0.002
duration = 0.5
max_frequency_hz = 12.0
"#;

/// An LRB bearing so soft in cell 2 that the bridge is a mechanism.
const SOFT: &str = r#"
[sweep]
samples = 1
speed = [4.0, 8.0]
[sweep.axes]
"bridge.lrb.characteristic_strength" = [20e3, 1e-6]
"bridge.lrb.post_yield_stiffness" = [1e-6]

[case.bridge]
model = "act-truss"
support = "lrb"
lrb = { model = "equivalent-linear" }

[[case.vehicles]]
model = "container-vehicle"
speed = 4.0
entry_position = -6.0

[case.solver]
dt = 0.002
duration = 0.5
max_frequency_hz = 12.0
"#;

/// A one-cell LRB grid whose bearing is `LRB_LINE`.
const BAD_LRB: &str = r#"
[sweep]
samples = 1
speed = [4.0]

[case.bridge]
model = "act-truss"
support = "lrb"
lrb = { LRB_LINE }

[[case.vehicles]]
model = "container-vehicle"
speed = 4.0
entry_position = -6.0

[case.solver]
dt = 0.002
duration = 0.5
max_frequency_hz = 12.0
"#;

#[test]
fn bad_bilinear_bearings_are_refused_naming_key_and_value() {
    let g = |line: &str| BAD_LRB.replace("LRB_LINE", line);
    let cases = vec![
        Bad::new(
            "lrb-qd-zero",
            g("characteristic_strength = 0.0"),
            &["case.bridge.lrb.characteristic_strength", "0"],
        ),
        Bad::new(
            "lrb-kd-above-ku",
            g("post_yield_stiffness = 2.0e7"),
            &["case.bridge.lrb.elastic_stiffness", "post_yield_stiffness"],
        ),
        Bad::new(
            "lrb-kd-negative",
            g("post_yield_stiffness = -1.0"),
            &["case.bridge.lrb.post_yield_stiffness", "-1"],
        ),
        Bad::new(
            "lrb-non-finite",
            g("elastic_stiffness = inf"),
            &["case.bridge.lrb.elastic_stiffness", "inf"],
        ),
        Bad::new(
            "lrb-unknown-model",
            g("model = \"bouc-wen\""),
            &["model", "bouc-wen"],
        ),
    ];
    check_all(cases);
}

#[test]
fn bad_grids_are_refused_before_anything_runs() {
    let five: String = (1..=4)
        .map(|i| {
            let v: Vec<String> = (0..8192).map(|k| k.to_string()).collect();
            format!("\"solver.x{i}\" = [{}]", v.join(", "))
        })
        .collect::<Vec<_>>()
        .join("\n");
    let speeds: Vec<String> = (0..8192).map(|k| format!("{}.0", k + 1)).collect();
    let cases = vec![
        Bad::new(
            "duplicate-speed",
            FAST_GRID.replace("speed = [10.0, 20.0]", "speed = [10.0, 20.0, 10.0]"),
            &["sweep.speed", "10.0", "twice"],
        ),
        Bad::new(
            "duplicate-axis",
            with_axes("\"vehicles.force\" = [1.0e5, 2.0e5, 1.0e5]"),
            &["sweep.axes.\"vehicles.force\"", "100000.0", "twice"],
        ),
        Bad::new(
            "duplicate-support",
            ACT.replace("running = [\"single\"]", "support = [\"lrb\", \"lrb\"]"),
            &["sweep.support", "\"lrb\"", "twice"],
        ),
        Bad::new(
            "fraction-above-one",
            with_sweep("rule = { rule = \"exceedance-below\", fraction = 1.5 }"),
            &["sweep.rule.fraction", "1.5"],
        ),
        Bad::new(
            "confidence-one",
            with_sweep("confidence = 1.0"),
            &["sweep.confidence", "1"],
        ),
        Bad::new(
            "confidence-zero",
            with_sweep("confidence = 0.0"),
            &["sweep.confidence", "0"],
        ),
        Bad::new(
            "confidence-negative",
            with_sweep("confidence = -0.5"),
            &["sweep.confidence", "-0.5"],
        ),
        Bad::new(
            "fraction-zero",
            with_sweep("rule = { rule = \"exceedance-below\", fraction = 0.0 }"),
            &["sweep.rule.fraction", "0"],
        ),
        Bad::new(
            "tolerance-zero",
            with_sweep("convergence_tolerance = 0.0"),
            &["sweep.convergence_tolerance", "0"],
        ),
        Bad::new(
            "tolerance-negative",
            with_sweep("convergence_tolerance = -0.02"),
            &["sweep.convergence_tolerance", "-0.02"],
        ),
        Bad::new(
            "tolerance-nan",
            with_sweep("convergence_tolerance = nan"),
            &["sweep.convergence_tolerance", "NaN"],
        ),
        Bad::new(
            "tolerance-infinite",
            with_sweep("convergence_tolerance = inf"),
            &["sweep.convergence_tolerance", "inf"],
        ),
        Bad::new(
            "zero-convergence-samples",
            with_sweep("convergence_samples = 0"),
            &["sweep.convergence_samples", "0"],
        ),
        Bad::new(
            "unknown-rule",
            with_sweep("rule = { rule = \"mean-below-limit\" }"),
            &["mean-below-limit"],
        ),
        Bad::new(
            "no-vehicles",
            FAST_GRID.replace(
                "[[case.vehicles]]\nmodel = \"moving-force\"\nforce = 1.0e5\nspeed = 10.0\n",
                "",
            ),
            &["case.vehicles", "[]"],
        ),
        Bad::new(
            "line-3-single",
            format!(
                "{ACT}[[case.vehicles]]\nmodel = \"container-vehicle\"\nspeed = 4.0\nentry_position = -30.0\nline = 3\n"
            ),
            &["case.vehicles[1].line", "3"],
        ),
        Bad::new(
            "tiny-step",
            FAST_GRID.replace(
                "speed = [10.0, 20.0]",
                "speed = {start = 10.0, stop = 20.0, step = 1e-300}",
            ),
            &["sweep.speed", "1e-300", "values"],
        ),
        Bad::new(
            "five-axes-of-8192",
            FAST_GRID.replace(
                "speed = [10.0, 20.0]\nbatch = 1\n",
                &format!(
                    "speed = [{}]\nbatch = 1\n[sweep.axes]\n{five}\n",
                    speeds.join(", ")
                ),
            ),
            &["sweep", "8192", "cells"],
        ),
        Bad::new(
            "samples-zero",
            FAST_GRID.replace("samples = 2", "samples = 0"),
            &["sweep.samples", "0"],
        ),
        Bad::new(
            "adaptive-min-above-max",
            FAST_GRID.replace("samples = 2", "samples = {min = 20, max = 10}"),
            &["sweep.samples.min", "20", "max = 10"],
        ),
        Bad::new(
            "adaptive-min-one",
            FAST_GRID.replace("samples = 2", "samples = {min = 1, max = 10}"),
            &["sweep.samples.min", "1", "at least 2"],
        ),
        Bad::new(
            "adaptive-max-huge",
            FAST_GRID.replace("samples = 2", "samples = {min = 10, max = 10000000}"),
            &["sweep.samples.max", "10000000"],
        ),
        Bad::new(
            "adaptive-unknown-key",
            FAST_GRID.replace("samples = 2", "samples = {min = 10, maximum = 20}"),
            &["sweep.samples", "maximum"],
        ),
        Bad::new(
            "adaptive-min-missing",
            FAST_GRID.replace("samples = 2", "samples = {max = 20}"),
            &["sweep.samples", "min"],
        ),
        Bad::new(
            "samples-text",
            FAST_GRID.replace("samples = 2", "samples = \"many\""),
            &["sweep.samples", "many"],
        ),
        Bad::new(
            "speed-limit-one-speed",
            FAST_GRID.replace(
                "speed = [10.0, 20.0]\n",
                "speed = [10.0]\nmode = \"speed-limit\"\n",
            ),
            &["sweep.mode", "speed-limit", "has 1"],
        ),
        Bad::new(
            "speed-limit-no-speed-axis",
            FAST_GRID.replace("speed = [10.0, 20.0]\n", "mode = \"speed-limit\"\n"),
            &["sweep.mode", "speed-limit", "has 0"],
        ),
        Bad::new(
            "mode-unknown",
            with_sweep("mode = \"bisect\""),
            &["mode", "bisect"],
        ),
        Bad::new(
            "samples-1e12",
            FAST_GRID.replace("samples = 2", "samples = 1000000000000"),
            &["sweep.samples", "1000000000000"],
        ),
        Bad::new(
            "samples-1e9",
            FAST_GRID.replace("samples = 2", "samples = 1000000000"),
            &["sweep.samples", "1000000000"],
        ),
        Bad::new(
            "samples-in-all",
            FAST_GRID
                .replace("samples = 2", "samples = 1000000")
                .replace(
                    "speed = [10.0, 20.0]",
                    "speed = {start = 1.0, stop = 20.0, step = 1.0}",
                ),
            &["sweep.samples", "1000000", "in all"],
        ),
        Bad::new(
            "batch-zero",
            FAST_GRID.replace("batch = 1", "batch = 0"),
            &["sweep.batch", "0"],
        ),
        Bad::new("unknown-sweep-key", with_sweep("sampels = 3"), &["sampels"]),
        Bad::new(
            "unknown-zone-indicator",
            with_sweep("zone_indicators = [\"bridge_acc\"]"),
            &["sweep.zone_indicators", "bridge_acc"],
        ),
        Bad::new(
            "empty-axis",
            FAST_GRID.replace("speed = [10.0, 20.0]", "speed = []"),
            &["sweep.speed", "[]"],
        ),
        Bad::new(
            "range-backwards",
            FAST_GRID.replace(
                "speed = [10.0, 20.0]",
                "speed = {start = 20.0, stop = 10.0, step = 1.0}",
            ),
            &["sweep.speed", "start = 20.0"],
        ),
        Bad::new(
            "speed-text",
            FAST_GRID.replace("speed = [10.0, 20.0]", "speed = [\"fast\"]"),
            &["sweep.speed", "\"fast\""],
        ),
        Bad::new(
            "running-triple",
            ACT.replace("running = [\"single\"]", "running = [\"triple\"]"),
            &["sweep.running", "triple"],
        ),
        Bad::new(
            "pga-without-seismic",
            with_sweep("pga = [0.1]"),
            &["sweep.pga", "0.1"],
        ),
        Bad::new(
            "axis-path-through-a-number",
            with_axes("\"bridge.span.x\" = [1.0]"),
            &["sweep.axes.\"bridge.span.x\"", "1.0"],
        ),
        Bad::new(
            "negative-limit",
            format!("{FAST_GRID}[limits]\nbridge_lat_acc_mps2 = -1.0\n"),
            &["limits.bridge_lat_acc_mps2", "-1"],
        ),
        Bad::new(
            "zero-bearing-limit",
            format!("{FAST_GRID}[limits]\nbearing_disp_m = 0.0\n"),
            &["limits.bearing_disp_m", "0"],
        ),
        Bad::new(
            "negative-deck-acceleration-band",
            FAST_GRID.replace(
                "modes = 4\n",
                "modes = 4\ndeck_acceleration_band_hz = -30.0\n",
            ),
            &["case.solver.deck_acceleration_band_hz", "-30"],
        ),
        Bad::new(
            "negative-start-fade",
            FAST_GRID.replace("modes = 4\n", "modes = 4\nstart_fade_m = -2.0\n"),
            &["case.solver.start_fade_m", "-2"],
        ),
        Bad::new(
            "zero-step-travel",
            FAST_GRID.replace("modes = 4\n", "modes = 4\nstep_travel_m = 0.0\n"),
            &["case.solver.step_travel_m", "0"],
        ),
        Bad::new(
            "negative-step-travel",
            FAST_GRID.replace("modes = 4\n", "modes = 4\nstep_travel_m = -0.02\n"),
            &["case.solver.step_travel_m", "-0.02"],
        ),
        Bad::new(
            "mode-participation-of-one",
            FAST_GRID.replace("modes = 4\n", "modes = 4\nmin_mode_participation = 1.0\n"),
            &["case.solver.min_mode_participation", "1"],
        ),
        Bad::new(
            "negative-mode-participation",
            FAST_GRID.replace("modes = 4\n", "modes = 4\nmin_mode_participation = -0.01\n"),
            &["case.solver.min_mode_participation", "-0.01"],
        ),
        Bad::new(
            "unknown-limit",
            format!("{FAST_GRID}[limits]\nbridge_lat_acc = 1.0\n"),
            &["bridge_lat_acc"],
        ),
        Bad::new(
            "array-axis-value",
            with_axes("\"bridge.span\" = [[1.0, 2.0]]"),
            &["bridge.span", "[1.0, 2.0]"],
        ),
        Bad::new(
            "unknown-case-key",
            FAST_GRID.replace("elements = 10", "elements = 10\ncolour = \"red\""),
            &["colour"],
        ),
        Bad::new(
            "negative-speed",
            FAST_GRID.replace("speed = [10.0, 20.0]", "speed = [10.0, -1.0]"),
            &["case.vehicles[0].speed", "-1"],
        ),
        Bad::new(
            "negative-wind",
            with_sweep("wind = [-5.0]"),
            &["mean_speed", "-5"],
        ),
        Bad::new(
            "nan-force",
            with_axes("\"vehicles.force\" = [nan]"),
            &["case.vehicles[0].force", "NaN"],
        ),
        Bad::new(
            "odd-elements-axis",
            with_axes("\"bridge.elements\" = [10, 7]"),
            &["case.bridge.elements", "7"],
        ),
    ];
    check_all(cases);
}

#[test]
fn cases_refused_in_any_cell_are_refused_before_the_first_sample() {
    let record = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2"),
    )
    .expect("record");
    let seismic = |rec: &str| {
        format!(
            "{}[case.seismic]\nrecord = \"{rec}\"\npga_g = 0.1\nonset = \"peak-on-span\"\n",
            FAST_GRID
        )
    };
    let mut cases = vec![
        Bad::new(
            "coarse-dt-in-cell-2",
            with_axes("\"solver.dt\" = [0.002, 0.05]"),
            &["case.solver.dt", "0.05", "too coarse"],
        ),
        Bad::new(
            "corrupt-record-in-cell-2",
            seismic("good.AT2").replace(
                "batch = 1\n",
                "batch = 1\n[sweep.axes]\n\"seismic.record\" = [\"good.AT2\", \"bad.AT2\"]\n",
            ),
            &["case.seismic.record", "bad.AT2"],
        ),
        Bad::new(
            "missing-record",
            seismic("nope.AT2"),
            &["case.seismic.record", "nope.AT2", "no such file"],
        ),
        Bad::new(
            "corrupt-profile",
            FAST_GRID.replace(
                "irregularity = \"china-60kg-seamless\"",
                "irregularity = \"none\"\nprofile_csv = \"p.csv\"",
            ),
            &["case.track.profile_csv", "p.csv", "oops"],
        ),
        Bad::new(
            "vehicle-never-on-the-bridge-in-cell-2",
            with_axes("\"vehicles.entry_position\" = [0.0, -100.0]")
                .replace("modes = 4", "modes = 4\nduration = 0.5"),
            &["case.vehicles[0].entry_position", "-100"],
        ),
        Bad::new(
            "soft-bearing-in-cell-2",
            SOFT.into(),
            &[
                "sweep.axes.\"bridge.lrb.characteristic_strength\"",
                "0.000001",
                "cannot be analysed",
            ],
        ),
    ];
    // Record lists (docs/DESIGN.md §4.4): an empty list; a list whose
    // second entry is unreadable or missing, in the PGA 0.1 cells only (the
    // PGA 0 cells have no earthquake), each refused before any sample.
    let listed = |entries: &str| {
        seismic("good.AT2")
            .replace("record = \"good.AT2\"", &format!("record = {entries}"))
            .replace("batch = 1\n", "batch = 1\npga = [0.0, 0.1]\n")
    };
    cases.extend([
        Bad::new(
            "empty-record-list",
            listed("[]"),
            &["case.seismic.record", "[]", "empty list"],
        ),
        Bad::new(
            "unreadable-record-in-a-list",
            listed("[\"good.AT2\", \"bad.AT2\"]"),
            &["case.seismic.record[1]", "bad.AT2", "cell 1"],
        ),
        Bad::new(
            "missing-record-in-a-list",
            listed("[\"good.AT2\", \"nope.AT2\"]"),
            &["case.seismic.record[1]", "nope.AT2", "no such file"],
        ),
        Bad::new(
            "record-list-of-numbers",
            listed("[1, 2]"),
            &["case.seismic.record", "a record file"],
        ),
    ]);
    let files = vec![
        ("good.AT2", record.clone()),
        ("bad.AT2", b"garbage\n1 2 3\n".to_vec()),
    ];
    for c in cases.iter_mut().skip(6) {
        c.files = files.clone();
    }
    cases[1].files = files;
    cases[3].files = vec![(
        "p.csv",
        b"x_m,left_vertical_mm,right_vertical_mm,left_lateral_mm,right_lateral_mm\n0,0,0,0,0\n1,oops,0,0,0\n"
            .to_vec(),
    )];
    check_all(cases);
}

#[test]
fn bad_command_lines_are_refused() {
    let mut cases = vec![
        Bad::new("threads-zero", FAST_GRID.into(), &["--threads", "0"]),
        Bad::new("shard-out-of-range", FAST_GRID.into(), &["--shard", "2/2"]),
        Bad::new("shard-text", FAST_GRID.into(), &["--shard", "x"]),
        Bad::new("shard-of-zero", FAST_GRID.into(), &["--shard", "0/0"]),
        Bad::new(
            "resume-parts-of-another-grid",
            FAST_GRID.into(),
            &["--resume", "another grid"],
        ),
        Bad::new(
            "resume-finished-results-of-another-grid",
            FAST_GRID.replace("seed = 5", "seed = 9"),
            &["--resume", "finished results of another grid"],
        ),
    ];
    cases[0].args = vec!["--threads", "0"];
    cases[1].args = vec!["--shard", "2/2"];
    cases[2].args = vec!["--shard", "x"];
    cases[3].args = vec!["--shard", "0/0"];
    cases[4].args = vec!["--resume"];
    cases[4].fresh = false;
    cases[4].setup = Some(|d: &Path| {
        std::fs::create_dir_all(d.join(".parts")).expect("mkdir");
        std::fs::write(d.join(".parts/grid_hash"), "0123456789abcdef 0/1").expect("w");
    });
    cases[5].args = vec!["--resume"];
    cases[5].fresh = false;
    check_all(cases);
}

/// `merge` and `report` on bad inputs: exit 2, the file and key named,
/// nothing written, the inputs unchanged.
#[test]
fn bad_merge_and_report_inputs_are_refused() {
    let f = fixture();
    let mut failures = Vec::new();
    let mut n = 0;
    let mut expect = |name: &str, args: Vec<String>, frags: &[&str], watch: &[&Path]| {
        n += 1;
        let before: Vec<_> = watch.iter().map(|d| snapshot(d)).collect();
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, _, err) = vbcv(&a);
        let mut why = Vec::new();
        if code != 2 {
            why.push(format!("exit {code}"));
        }
        for e in frags {
            if !err.contains(e) {
                why.push(format!("no `{e}`"));
            }
        }
        for (d, b) in watch.iter().zip(&before) {
            if &snapshot(d) != b {
                why.push(format!("{} changed", d.display()));
            }
        }
        if !why.is_empty() {
            failures.push(format!("{name}: {}; stderr: {err}", why.join(", ")));
        }
    };
    let d = scratch("bad", "merge");
    let out = d.join("merged");
    let s = |p: &Path| p.display().to_string();
    let o = s(&out);
    let s0 = s(&f.shard0);
    let s1 = s(&f.shard1);
    expect(
        "merge-missing-dir",
        vec![
            "merge".into(),
            s0.clone(),
            s(&d.join("nope")),
            "--out".into(),
            o.clone(),
        ],
        &["nope", "manifest.json", "cannot read"],
        &[&f.shard0],
    );
    expect(
        "merge-no-dirs",
        vec!["merge".into(), "--out".into(), o.clone()],
        &["DIR", "at least one shard"],
        &[],
    );
    expect(
        "merge-other-grid",
        vec![
            "merge".into(),
            s0.clone(),
            s(&f.other_shard),
            "--out".into(),
            o.clone(),
        ],
        &["grid_hash", "another grid"],
        &[&f.shard0, &f.other_shard],
    );
    expect(
        "merge-shard-twice",
        vec![
            "merge".into(),
            s0.clone(),
            s0.clone(),
            "--out".into(),
            o.clone(),
        ],
        &["duplicate sample", "given twice"],
        &[&f.shard0],
    );
    expect(
        "merge-shard-missing",
        vec!["merge".into(), s1.clone(), "--out".into(), o.clone()],
        &["a shard is missing"],
        &[&f.shard1],
    );
    // Folders whose manifest or samples were damaged.
    let damaged = |name: &str, edit: &dyn Fn(&Path)| -> PathBuf {
        let p = d.join(name);
        copy_dir(&f.good, &p);
        edit(&p);
        p
    };
    let edit_manifest = |p: &Path, change: &dyn Fn(&mut serde_json::Value)| {
        let mp = p.join("manifest.json");
        let mut m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&mp).expect("r")).expect("json");
        change(&mut m);
        std::fs::write(&mp, serde_json::to_string(&m).expect("s")).expect("w");
    };
    let no_rule = damaged("no-rule", &|p| {
        edit_manifest(p, &|m| {
            m.as_object_mut().expect("obj").remove("rule");
        })
    });
    let bad_rule = damaged("bad-rule", &|p| {
        edit_manifest(p, &|m| m["rule"] = serde_json::json!({"rule": "bogus"}))
    });
    let bad_fraction = damaged("bad-fraction", &|p| {
        edit_manifest(p, &|m| {
            m["rule"] = serde_json::json!({"rule": "exceedance-below", "fraction": 2.0})
        })
    });
    let no_limit = damaged("no-limit", &|p| {
        edit_manifest(p, &|m| {
            m["limits"]
                .as_object_mut()
                .expect("obj")
                .remove("bridge_lat_acc_mps2");
        })
    });
    let not_json = damaged("not-json", &|p| {
        std::fs::write(p.join("manifest.json"), "{ this is not json").expect("w")
    });
    let bad_samples = damaged("bad-samples", &|p| {
        std::fs::write(p.join("samples.parquet"), "PAR1 not really").expect("w")
    });
    for (name, dir, frags) in [
        ("report-no-rule", &no_rule, &["manifest.json", "rule"][..]),
        (
            "report-bad-rule",
            &bad_rule,
            &["manifest.json", "bogus"][..],
        ),
        (
            "report-bad-fraction",
            &bad_fraction,
            &["manifest.json", "rule", "2"][..],
        ),
        (
            "report-no-limit",
            &no_limit,
            &["manifest.json", "limits.bridge_lat_acc_mps2"][..],
        ),
        (
            "report-not-json",
            &not_json,
            &["manifest.json", "not JSON"][..],
        ),
        ("report-bad-samples", &bad_samples, &["samples.parquet"][..]),
    ] {
        expect(name, vec!["report".into(), s(dir)], frags, &[dir]);
        expect(
            &name.replace("report", "merge"),
            vec!["merge".into(), s(dir), "--out".into(), o.clone()],
            frags,
            &[dir],
        );
    }
    expect(
        "report-missing-dir",
        vec!["report".into(), s(&d.join("nope"))],
        &["nope", "manifest.json", "cannot read"],
        &[],
    );
    assert!(!out.exists(), "merge created its output folder");
    assert!(
        failures.is_empty(),
        "{} of {n} bad merge/report inputs not refused cleanly:\n{}",
        failures.len(),
        failures.join("\n")
    );
    println!("{n} bad merge/report inputs refused cleanly");
}

/// Input files that cannot be read: missing, a directory, not UTF-8,
/// malformed. Exit 2, the file named, nothing created.
#[test]
fn unreadable_grid_files_are_input_errors() {
    let d = scratch("bad", "files");
    let out = d.join("out");
    let non_utf8 = d.join("latin1.toml");
    std::fs::write(&non_utf8, b"[sweep]\nsamples = 2 # \xe9\xe8\n").expect("w");
    let malformed = write(&d, "malformed.toml", "[sweep\nsamples = 2\n");
    for (name, path, frag) in [
        ("missing", d.join("nope.toml"), "nope.toml"),
        ("directory", d.clone(), "cannot read"),
        ("not-utf8", non_utf8, "latin1.toml"),
        ("malformed", malformed, "line 1"),
    ] {
        for cmd in [&["sweep"][..], &["check"][..], &["run"][..]] {
            let mut a: Vec<&str> = cmd.to_vec();
            a.push(arg(&path));
            if cmd[0] != "check" {
                a.extend(["--out", arg(&out)]);
            }
            let (code, _, err) = vbcv(&a);
            assert_eq!(code, 2, "{name} ({}): {err}", cmd[0]);
            assert!(err.contains(frag), "{name} ({}): {err}", cmd[0]);
            assert!(err.contains(arg(&path)) || err.contains(frag), "{err}");
            assert!(!out.exists(), "{name}: output created");
        }
    }
}
