//! The folder around the results and late validation (one test per
//! defect): all-diverged zone slices, stale files, resume of another
//! grid's results, merge's manifest and bytes, zero-PGA cells with
//! `seismic.*` axes, array axis values, the dt warning, and limits judged
//! by each cell's own span.

use std::path::Path;

use crate::support::cli::{scratch, vbcv};
use crate::support::folders::{FAST_GRID, arg, assert_complete_set, write};
use vbcv::io::table::{ColumnData, read_parquet};

/// Speed × wind over a beam, one force so large that its slice diverges.
const DIVERGING_SLICE: &str = r#"
[sweep]
samples = 2
speed = [10.0, 20.0]
wind = [10.0, 20.0]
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

[case.wind]
mean_speed = 10.0
pre_run = 5.0

[case.solver]
dt = 0.002
modes = 4
"#;

#[test]
fn an_all_diverged_zone_slice_is_a_note_not_a_failure() {
    let d = scratch("folders", "diverged");
    let grid = write(&d, "grid.toml", DIVERGING_SLICE);
    let out = d.join("out");
    let (code, _, err) = vbcv(&["sweep", arg(&grid), "--out", arg(&out)]);
    assert_eq!(code, 0, "{err}");
    assert_complete_set(&out);
    let note = std::fs::read_to_string(
        out.join("zone_bridge_lat_acc_mps2_p95_wind_rigid_single_vehicles_force-1e308.svg"),
    )
    .expect("the slice's plot is a note");
    assert!(note.contains("every cell of this slice failed"), "{note}");
    let plot = std::fs::read_to_string(
        out.join("zone_bridge_lat_acc_mps2_p95_wind_rigid_single_vehicles_force-100000.svg"),
    )
    .expect("the other slice is drawn");
    assert!(!plot.contains("every cell of this slice failed"));
    // `--resume` on the finished folder and `report` work too.
    let (code, _, err) = vbcv(&["sweep", arg(&grid), "--out", arg(&out), "--resume"]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = vbcv(&["report", arg(&out)]);
    assert_eq!(code, 0, "{err}");
    assert_complete_set(&out);
}

#[test]
fn sweep_prints_the_dt_warning_that_run_prints() {
    let d = scratch("folders", "dt");
    let grid = write(&d, "grid.toml", DIVERGING_SLICE);
    let (code, _, err) = vbcv(&["sweep", arg(&grid), "--dry-run"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: dt = 0.002 s gives only"),
        "the coarse-step warning: {err}"
    );
    assert!(err.contains("estimate:"), "{err}");
}

#[test]
fn a_reused_folder_keeps_no_stale_files() {
    let d = scratch("folders", "stale");
    let zones = write(&d, "zones.toml", DIVERGING_SLICE);
    let plain = write(&d, "plain.toml", FAST_GRID);
    let out = d.join("out");
    let (code, _, err) = vbcv(&["sweep", arg(&zones), "--out", arg(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        std::fs::read_dir(&out)
            .expect("dir")
            .flatten()
            .any(|e| e.file_name().to_string_lossy().starts_with("zone_"))
    );
    // Leftovers of a run killed in its final join (older layout) and of a
    // killed staging.
    std::fs::write(out.join(".samples.parquet.tmp-4242-0"), "half").expect("w");
    std::fs::create_dir_all(out.join(".staging")).expect("mk");
    std::fs::write(out.join(".staging/samples.parquet"), "half").expect("w");
    // --resume of another grid onto these finished results is refused...
    let (code, _, err) = vbcv(&["sweep", arg(&plain), "--out", arg(&out), "--resume"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("finished results of another grid"), "{err}");
    // ...a plain run replaces the set: the old zone plots go, and so do
    // the leftovers.
    let (code, _, err) = vbcv(&["sweep", arg(&plain), "--out", arg(&out)]);
    assert_eq!(code, 0, "{err}");
    let m = assert_complete_set(&out);
    assert_eq!(m["grid"], "plain");
    let names: Vec<String> = std::fs::read_dir(&out)
        .expect("dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        !names
            .iter()
            .any(|n| n.starts_with("zone_") || n.contains(".tmp-") || n == ".staging"),
        "{names:?}"
    );
    // A later --resume of the same grid, with a leftover temporary, cleans it.
    std::fs::write(out.join(".samples.parquet.tmp-4243-0"), "half").expect("w");
    let (code, _, err) = vbcv(&["sweep", arg(&plain), "--out", arg(&out), "--resume"]);
    assert_eq!(code, 0, "{err}");
    assert_complete_set(&out);
}

#[test]
fn merge_sums_the_shards_and_writes_the_unsharded_bytes() {
    let d = scratch("folders", "merge");
    let grid = write(
        &d,
        "grid.toml",
        &FAST_GRID.replace("samples = 2", "samples = 5"),
    );
    let run = |out: &str, shard: &str| {
        let (code, _, err) = vbcv(&[
            "sweep",
            arg(&grid),
            "--out",
            arg(&d.join(out)),
            "--shard",
            shard,
            "--threads",
            "1",
        ]);
        assert_eq!(code, 0, "{err}");
    };
    run("full", "0/1");
    run("s0", "0/3");
    run("s1", "1/3");
    run("s2", "2/3");
    let merged = d.join("merged");
    let (code, _, err) = vbcv(&[
        "merge",
        arg(&d.join("s2")),
        arg(&d.join("s0")),
        arg(&d.join("s1")),
        "--out",
        arg(&merged),
    ]);
    assert_eq!(code, 0, "{err}");
    let m = assert_complete_set(&merged);
    for f in [
        "samples.parquet",
        "cells.parquet",
        "speed_limits.csv",
        "speed_limits.md",
    ] {
        assert_eq!(
            std::fs::read(merged.join(f)).expect("merged"),
            std::fs::read(d.join("full").join(f)).expect("full"),
            "{f} is byte-identical to the unsharded run's"
        );
    }
    let (_, meta) = read_parquet(&merged.join("samples.parquet")).expect("read");
    assert!(
        meta.iter().any(|(k, v)| k == "grid" && v == "grid"),
        "{meta:?}"
    );
    assert_eq!(m["samples_run"], 10, "the shards' counts are summed");
    assert_eq!(m["samples_failed"], 0);
    assert_eq!(m["shards"].as_array().expect("shards").len(), 3);
    let shard_wall: f64 = m["shards"]
        .as_array()
        .expect("shards")
        .iter()
        .map(|s| s["wall_time_s"].as_f64().expect("wall"))
        .sum();
    // The sum of the shards' times, up to the order of the additions.
    let wall = m["wall_time_s"].as_f64().expect("wall");
    assert!(
        (wall - shard_wall).abs() <= 1e-12 * shard_wall,
        "{wall} vs {shard_wall}"
    );
}

#[test]
fn zero_pga_cells_with_seismic_axes_and_array_axis_values() {
    let d = scratch("folders", "pga0");
    let record = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2");
    let text = FAST_GRID
        .replace("samples = 2", "samples = 1")
        .replace(
            "batch = 1\n",
            "batch = 1\npga = [0.0, 0.1]\n[sweep.axes]\n\"seismic.onset\" = [\"peak-on-span\", \"random\"]\n\"track.band_wavelength_m\" = [[1.0, 30.0], [2.0, 30.0]]\n",
        )
        + &format!(
            "[case.seismic]\nrecord = \"{}\"\npga_g = 0.1\nonset = \"peak-on-span\"\n",
            record.display()
        );
    let grid = write(&d, "grid.toml", &text);
    let out = d.join("out");
    let (code, _, err) = vbcv(&["sweep", arg(&grid), "--out", arg(&out)]);
    assert_eq!(code, 0, "{err}");
    let (t, _) = read_parquet(&out.join("samples.parquet")).expect("read");
    let Some(ColumnData::Str(band)) = t.column("axis_track_band_wavelength_m") else {
        panic!("the array axis is a text column")
    };
    assert!(
        band.iter()
            .all(|b| b == "[1.0, 30.0]" || b == "[2.0, 30.0]"),
        "{band:?}"
    );
    let Some(ColumnData::Str(status)) = t.column("status") else {
        panic!("status")
    };
    assert!(status.iter().all(|s| s == "ok"), "{status:?}");
    assert_eq!(t.rows(), 16);
}

/// Two spans, one moving force heavy enough that the long span's
/// deflection lies between the short span's L/900 and its own.
#[test]
fn each_cell_is_judged_by_its_own_span() {
    let d = scratch("folders", "spans");
    let text = r#"
[sweep]
samples = 1
speed = [10.0, 20.0]
[sweep.axes]
"bridge.span" = [20.0, 40.0]

[case.bridge]
model = "beam"
span = 20.0
EI = 8.535e10
mass_per_length = 2303.0
elements = 20

[[case.vehicles]]
model = "moving-force"
force = 1.9e6
speed = 10.0

[case.solver]
dt = 0.002
modes = 4
"#;
    let grid = write(&d, "grid.toml", text);
    let out = d.join("out");
    let (code, _, err) = vbcv(&["sweep", arg(&grid), "--out", arg(&out)]);
    assert_eq!(code, 0, "{err}");
    let m = assert_complete_set(&out);
    let groups = m["cell_limits"].as_array().expect("limits differ by cell");
    assert_eq!(groups.len(), 2);
    let (cells, _) = read_parquet(&out.join("cells.parquet")).expect("cells");
    let span = cells.f64_column("axis_bridge_span").expect("span");
    let p95 = cells
        .f64_column("bridge_vert_deflection_m_p95")
        .expect("p95");
    let exceed = cells
        .f64_column("bridge_vert_deflection_m_exceed")
        .expect("exceed");
    let mut long = 0;
    for r in 0..cells.rows() {
        let own = span[r] / 900.0;
        assert_eq!(exceed[r], if p95[r] > own { 1.0 } else { 0.0 }, "row {r}");
        if span[r] == 40.0 {
            long += 1;
            assert!(
                p95[r] > 20.0 / 900.0 && p95[r] < own,
                "the 40 m span's deflection {} lies between L/900 of 20 m and of 40 m",
                p95[r]
            );
        }
    }
    assert_eq!(long, 2);
    // `report` reads the per-cell limits back and gives the same cells.
    let before = std::fs::read(out.join("cells.parquet")).expect("read");
    let (code, _, err) = vbcv(&["report", arg(&out)]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(out.join("cells.parquet")).expect("read"),
        before
    );
}
