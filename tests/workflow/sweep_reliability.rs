//! Sweep reliability: thread-count and shard independence, resume after a
//! SIGKILL, a forced divergence recorded as a row, unwritable outputs, and
//! an independent Parquet reader.

use crate::support::cli::scratch;
use std::path::{Path, PathBuf};
use std::process::Command;

use vbcv::io::table::read_parquet;
use vbcv::sweep::{SweepOptions, merge, plan_sweep, run_sweep};

const GRID: &str = r#"
[sweep]
samples = 3
seed = 11
speed = [4.0, 10.0]
support = ["rigid", "lrb"]
batch = 2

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
"#;

fn grid_file(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("grid.toml");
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

fn hash(dir: &Path) -> u64 {
    read_parquet(&dir.join("samples.parquet"))
        .expect("samples")
        .0
        .content_hash()
}

#[test]
fn thread_count_and_sharding_do_not_change_the_results() {
    let d = scratch("sweep", "threads");
    let plan = plan_sweep(&grid_file(&d, GRID)).expect("plan");
    assert_eq!(plan.cells.len(), 4);
    run_sweep(&plan, &opts(&d.join("t1"), 1, (0, 1))).expect("1 thread");
    run_sweep(&plan, &opts(&d.join("t2"), 2, (0, 1))).expect("2 threads");
    let b1 = std::fs::read(d.join("t1/samples.parquet")).expect("read");
    let b2 = std::fs::read(d.join("t2/samples.parquet")).expect("read");
    assert_eq!(
        b1, b2,
        "samples.parquet is bit-identical for 1 and 2 threads"
    );
    assert_eq!(
        std::fs::read(d.join("t1/cells.parquet")).expect("r"),
        std::fs::read(d.join("t2/cells.parquet")).expect("r")
    );
    // Shards 0/2 and 1/2, merged, equal the unsharded run.
    run_sweep(&plan, &opts(&d.join("s0"), 2, (0, 2))).expect("shard 0");
    run_sweep(&plan, &opts(&d.join("s1"), 1, (1, 2))).expect("shard 1");
    merge(&[d.join("s1"), d.join("s0")], &d.join("merged")).expect("merge");
    assert_eq!(hash(&d.join("merged")), hash(&d.join("t1")));
    // The discretisation probe: one cell per structure (rigid, LRB), the
    // fastest, in the manifest (and carried into the merged one).
    for dir in ["t1", "merged"] {
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join(dir).join("manifest.json")).expect("manifest"),
        )
        .expect("json");
        let c = &m["convergence"];
        assert_eq!(c["tolerance"], 0.02, "{dir}");
        let probes = c["probes"].as_array().expect("probes");
        assert_eq!(probes.len(), 2, "{dir}");
        for p in probes {
            let cell = p["cell"].as_u64().expect("cell") as usize;
            assert_eq!(plan.cells[cell].case.vehicles[0].speed, 10.0);
            assert_eq!(p["runs"].as_array().expect("runs").len(), 3);
            let ch = &p["indicators"]["bridge_vert_acc_mps2"]["change_dt_halved"];
            assert!(
                ch.as_f64().is_some_and(|v| v.is_finite() && v >= 0.0),
                "{p}"
            );
        }
    }
    // Merging a shard twice is refused.
    assert!(merge(&[d.join("s0"), d.join("s0")], &d.join("bad")).is_err());
    // The samples differ from each other (the seeds work) and are all ok.
    let (t, _) = read_parquet(&d.join("t1/samples.parquet")).expect("read");
    assert_eq!(t.rows(), 12);
    let acc = t.f64_column("vehicle_vert_acc_mps2").expect("col");
    assert!(
        acc[0] != acc[1] && acc.iter().all(|a| a.is_finite() && *a > 0.0),
        "{acc:?}"
    );
}

#[test]
fn a_killed_sweep_resumes_without_losing_or_repeating_samples() {
    let d = scratch("sweep", "resume");
    let text = GRID
        .replace("samples = 3", "samples = 12")
        .replace("batch = 2", "batch = 1");
    let grid = grid_file(&d, &text);
    let reference = d.join("ref");
    run_sweep(
        &plan_sweep(&grid).expect("plan"),
        &opts(&reference, 2, (0, 1)),
    )
    .expect("reference");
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
    // Wait for a few finished parts, then SIGKILL.
    let parts = out.join(".parts");
    let t0 = std::time::Instant::now();
    loop {
        let n = std::fs::read_dir(&parts)
            .map(|r| {
                r.filter(|e| {
                    e.as_ref()
                        .map(|e| e.file_name().to_string_lossy().starts_with("part-"))
                        .unwrap_or(false)
                })
                .count()
            })
            .unwrap_or(0);
        if n >= 5 || t0.elapsed().as_secs() > 120 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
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
        "resumed {} samples, ran {}",
        outcome.samples_resumed, outcome.samples_run
    );
    assert!(outcome.samples_resumed >= 5);
    assert_eq!(outcome.samples_resumed + outcome.samples_run, 48);
    assert_eq!(hash(&out), hash(&reference));
}

#[test]
fn a_diverging_sample_is_a_row_and_the_sweep_completes() {
    let d = scratch("sweep", "diverge");
    let text = r#"
[sweep]
samples = 2
seed = 3
speed = [10.0]
[sweep.axes]
"vehicles.force" = [1.0e5, 1.0e308]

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

[case.solver]
dt = 0.002
modes = 4
"#;
    let plan = plan_sweep(&grid_file(&d, text)).expect("plan");
    let out = d.join("out");
    let o = run_sweep(&plan, &opts(&out, 2, (0, 1))).expect("the sweep goes on");
    assert_eq!(o.failed, 2);
    let (t, _) = read_parquet(&out.join("samples.parquet")).expect("read");
    let Some(vbcv::io::table::ColumnData::Str(status)) = t.column("status") else {
        panic!("status column")
    };
    assert_eq!(status, &["ok", "ok", "diverged", "diverged"]);
    let Some(vbcv::io::table::ColumnData::Str(reason)) = t.column("reason") else {
        panic!("reason column")
    };
    assert!(reason[2].contains("non-finite"), "{}", reason[2]);
    assert!(t.f64_column("bridge_vert_deflection_m").expect("col")[2].is_nan());
    assert!(out.join("cells.parquet").is_file() && out.join("manifest.json").is_file());
}

#[test]
fn an_unwritable_output_fails_cleanly_and_earlier_results_stay() {
    let d = scratch("sweep", "unwritable");
    let grid = grid_file(&d, GRID);
    let good = d.join("good");
    run_sweep(&plan_sweep(&grid).expect("plan"), &opts(&good, 2, (0, 1))).expect("first");
    let before = std::fs::read(good.join("samples.parquet")).expect("read");
    let blocker = d.join("file");
    std::fs::write(&blocker, "x").expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_vbcv"))
        .args([
            "sweep",
            grid.to_str().expect("utf8"),
            "--out",
            blocker.join("sub").to_str().expect("utf8"),
        ])
        .output()
        .expect("runs");
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("file"));
    // A bad grid aimed at the earlier results changes nothing there.
    let bad = grid_file(
        &d,
        &GRID.replace("speed = [4.0, 10.0]", "speed = [4.0, -1.0]"),
    );
    let out = Command::new(env!("CARGO_BIN_EXE_vbcv"))
        .args([
            "sweep",
            bad.to_str().expect("utf8"),
            "--out",
            good.to_str().expect("utf8"),
        ])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("speed"));
    assert_eq!(
        std::fs::read(good.join("samples.parquet")).expect("read"),
        before
    );
}

#[test]
fn an_independent_reader_sees_the_documented_schema() {
    // The independent reader is required, not optional: a missing pyarrow
    // fails the test (the README's test command installs it).
    let ok = Command::new("python3")
        .args(["-c", "import pyarrow"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(
        ok,
        "pyarrow is required by this test: python3 -m pip install pyarrow"
    );
    let d = scratch("sweep", "pyarrow");
    let out = d.join("out");
    run_sweep(
        &plan_sweep(&grid_file(&d, GRID)).expect("plan"),
        &opts(&out, 2, (0, 1)),
    )
    .expect("sweep");
    let script = format!(
        r#"
import pyarrow.parquet as pq, math
t = pq.read_table("{}")
s = t.schema
assert s.field("cell").type == "uint64", s.field("cell").type
assert s.field("speed_mps").type == "double"
assert s.field("support").type in ("string", "large_string")
assert s.field("bridge_lat_acc_mps2").type == "double"
d = t.to_pydict()
assert t.num_rows == 12
assert sorted(set(d["support"])) == ["lrb", "rigid"]
assert all(x == "ok" for x in d["status"])
assert all(v > 0 and math.isfinite(v) for v in d["bridge_vert_deflection_m"])
c = pq.read_table("{}")
assert c.num_rows == 4
assert "bridge_lat_acc_mps2_p95" in c.column_names and "bridge_lat_acc_mps2_exceed_hi" in c.column_names
print("pyarrow ok")
"#,
        out.join("samples.parquet").display(),
        out.join("cells.parquet").display()
    );
    let o = Command::new("python3")
        .args(["-c", &script])
        .output()
        .expect("python");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn the_probe_takes_convergence_samples_and_converge_can_probe_every_cell() {
    let d = scratch("sweep", "probe-samples");
    let text = GRID.replace("batch = 2", "batch = 2\nconvergence_samples = 2");
    let grid = grid_file(&d, &text);
    let plan = plan_sweep(&grid).expect("plan");
    assert_eq!(plan.convergence_samples, 2);
    run_sweep(&plan, &opts(&d.join("out"), 2, (0, 1))).expect("sweep");
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("out/manifest.json")).expect("manifest"),
    )
    .expect("json");
    // Samples 0 and 1 of each of the two probed cells (rigid, LRB).
    let probes = m["convergence"]["probes"].as_array().expect("probes");
    assert_eq!(probes.len(), 4);
    let mut keys: Vec<(u64, u64)> = probes
        .iter()
        .map(|p| {
            (
                p["cell"].as_u64().expect("c"),
                p["sample"].as_u64().expect("s"),
            )
        })
        .collect();
    keys.sort_unstable();
    keys.dedup();
    assert_eq!(keys.len(), 4, "{keys:?}");
    assert!(keys.iter().any(|k| k.1 == 1));
    // The same cell's two samples differ (each its own draws).
    let value = |cell: u64, sample: u64| {
        let p = probes
            .iter()
            .find(|p| p["cell"] == cell && p["sample"] == sample)
            .expect("probe");
        p["indicators"]["bridge_vert_acc_mps2"]["values"][0]
            .as_f64()
            .expect("value")
    };
    let c = keys[0].0;
    assert_ne!(value(c, 0), value(c, 1), "samples 0 and 1 differ");

    // `vbcv converge --every-cell`: one line per cell and sample, and a
    // summary; exit 1 when one is not converged (this 12 Hz, 2 ms grid is
    // not: the probe is meant to say so), and the count in the error.
    let out = Command::new(env!("CARGO_BIN_EXE_vbcv"))
        .args(["converge", grid.to_str().expect("utf8"), "--every-cell"])
        .args(["--samples", "2"])
        .output()
        .expect("converge");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines = stdout
        .lines()
        .filter(|l| l.contains("largest change"))
        .count();
    assert_eq!(lines, 4 * 2 + 1, "{stdout}");
    assert!(stdout.contains("8 probe(s)"), "{stdout}");
    let failed = stdout
        .lines()
        .filter(|l| l.contains("NOT CONVERGED"))
        .count();
    if failed > 0 {
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(
            stderr.contains(&format!("{failed} of 8 probe(s) not converged")),
            "{stderr}"
        );
    } else {
        assert!(out.status.success(), "{stderr}");
    }
    // --samples 0 is refused, naming the flag.
    let out = Command::new(env!("CARGO_BIN_EXE_vbcv"))
        .args(["converge", grid.to_str().expect("utf8"), "--samples", "0"])
        .output()
        .expect("converge");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--samples"));
}

/// `step_travel_m` gives each speed of a grid its own step (the smaller of
/// `dt` and the travel over the speed), and each distinct step its own
/// probe, taken at the fastest cell that runs at it.
#[test]
fn a_step_travel_gives_each_speed_its_step_and_each_step_its_probe() {
    let d = scratch("sweep", "step-travel");
    let text = GRID
        .replace("speed = [4.0, 10.0]", "speed = [4.0, 8.0, 10.0, 20.0]")
        .replace("dt = 0.002\n", "dt = 0.002\nstep_travel_m = 0.02\n");
    let plan = plan_sweep(&grid_file(&d, &text)).expect("plan");
    let steps: Vec<(f64, f64)> = plan
        .cells
        .iter()
        .map(|c| (c.case.vehicles[0].speed, c.case.solver.dt))
        .collect();
    for &(speed, dt) in &steps {
        let expected = if speed <= 10.0 { 0.002 } else { 0.001 };
        assert_eq!(dt, expected, "{speed} m/s");
    }
    let cases: Vec<_> = plan.cells.iter().map(|c| &c.case).collect();
    let probed: Vec<(f64, f64)> = vbcv::convergence::probe_cells(&cases)
        .into_iter()
        .map(|i| steps[i])
        .collect();
    // Two steps × two supports: 10 m/s (the fastest at 2 ms) and 20 m/s.
    assert_eq!(
        probed,
        vec![(10.0, 0.002), (10.0, 0.002), (20.0, 0.001), (20.0, 0.001)]
    );
}
