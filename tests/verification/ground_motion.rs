//! Ground-motion variability (docs/DESIGN.md §4.4, §4.5, §10.1): a record
//! list draws one entry per sample from its own stream, with each entry's
//! share; synthetic motions have the cell's PGA exactly and the
//! Clough–Penzien spectrum; distinct samples get distinct motions; the
//! draw of sample k does not depend on threads or sharding; a one-entry
//! list changes nothing but the `record` column.
//!
//! The second real record is El Centro's other horizontal component
//! (RSN6 component 270, `grids/records`), so no test-only record is needed.

use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use vbcv::excitation::psd::welch;
use vbcv::excitation::seeding::SampleKey;
use vbcv::excitation::seismic::{G, SyntheticParams, clough_penzien_psd};
use vbcv::input::case_from_str;
use vbcv::io::table::{ColumnData, Table, read_parquet};
use vbcv::sample::{ExcitationGeometry, draw_excitations, record_label};
use vbcv::sweep::plan_sweep;

use crate::support::cli::{scratch, vbcv};

fn record(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("grids/records")
        .join(name)
        .display()
        .to_string()
}

const E180: &str = "RSN6_IMPVALL.I_I-ELC180-hor1.AT2";
const E270: &str = "RSN6_IMPVALL.I_I-ELC270-hor2.AT2";
const EUP: &str = "RSN6_IMPVALL.I_I-ELC-UP.AT2";

/// A small beam case (moving force, smooth track, calm) whose vertical
/// ground motion is `record` (TOML value text).
fn beam_case(record: &str) -> String {
    format!(
        "[case]\nseed = 3\n[case.bridge]\nmodel = \"beam\"\nspan = 25.0\nEI = 8.535e10\n\
         mass_per_length = 2303.0\nelements = 10\n[[case.vehicles]]\nmodel = \"moving-force\"\n\
         force = 1.0e5\nspeed = 10.0\n[case.solver]\ndt = 0.002\nmodes = 4\n\
         [case.seismic]\nrecord = {record}\npga_g = 0.1\ndirection = \"vertical\"\n"
    )
}

/// A grid around [`beam_case`]: `speed` × `pga` axes, `samples` per cell.
fn beam_grid(record: &str, samples: usize) -> String {
    format!(
        "[sweep]\nsamples = {samples}\nseed = 11\nspeed = [10.0, 20.0]\npga = [0.1, 0.2]\nbatch = 3\n\
         {}",
        beam_case(record).replace("[case]\nseed = 3\n", "[case]\n")
    )
}

fn strs<'a>(t: &'a Table, name: &str) -> &'a [String] {
    match t.column(name) {
        Some(ColumnData::Str(v)) => v,
        _ => panic!("{name} missing"),
    }
}

fn u64s<'a>(t: &'a Table, name: &str) -> &'a [u64] {
    match t.column(name) {
        Some(ColumnData::U64(v)) => v,
        _ => panic!("{name} missing"),
    }
}

#[test]
fn each_record_of_a_list_is_drawn_with_its_share() {
    // ["180", "270", "180", "UP"]: shares 1/2, 1/4, 1/4 (a repeat weights
    // an entry). N = 40 000 keys over 400 cells × 100 samples; each count
    // is Binomial(N, p): |count − Np| < 4 √(Np(1 − p)) (two-sided 6e-5 per
    // entry).
    let list = format!(
        "[\"{}\", \"{}\", \"{}\", \"{}\"]",
        record(E180),
        record(E270),
        record(E180),
        record(EUP)
    );
    let case = case_from_str(&beam_case(&list), "t.toml").expect("case");
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let n = 40_000u64;
    for k in 0..n {
        let key = SampleKey {
            base_seed: 9,
            cell: k / 100,
            sample: k % 100,
        };
        *counts.entry(record_label(&case, &key)).or_default() += 1;
    }
    assert_eq!(counts.len(), 3, "{counts:?}");
    for (name, p) in [(E180, 0.5), (E270, 0.25), (EUP, 0.25)] {
        let c = counts[name] as f64;
        let (mean, sd) = (n as f64 * p, (n as f64 * p * (1.0 - p)).sqrt());
        println!(
            "{name}: {c} draws, expected {mean} ± {sd:.1} ({:+.2} σ)",
            (c - mean) / sd
        );
        assert!((c - mean).abs() < 4.0 * sd, "{name}: {c} vs {mean} ± {sd}");
    }
    // The label is the record the sample actually runs: the drawn motion's
    // name is the label's file stem, for the first 12 keys.
    let geometry = ExcitationGeometry::from_case(&case).expect("geometry");
    for s in 0..12 {
        let key = SampleKey {
            base_seed: 9,
            cell: 0,
            sample: s,
        };
        let label = record_label(&case, &key);
        let g = draw_excitations(&case, &geometry, key)
            .expect("draw")
            .ground
            .expect("ground");
        assert_eq!(format!("{}.AT2", g.motion.name), label, "sample {s}");
        assert_eq!(g.motion.pga(), 0.1 * G, "scaled to the PGA");
    }
    // A single string draws nothing: the same record for every key.
    let one = case_from_str(&beam_case(&format!("\"{}\"", record(E270))), "t.toml").unwrap();
    for k in 0..50 {
        assert_eq!(record_label(&one, &SampleKey::single(1, k)), E270);
    }
}

#[test]
fn synthetic_motions_have_the_cells_pga_the_clough_penzien_spectrum_and_differ() {
    // Through the planner: every cell of a synthetic grid, 3 samples each,
    // drawn as the sweep draws them.
    let d = scratch("gm", "synthetic");
    let grid = d.join("grid.toml");
    std::fs::write(
        &grid,
        beam_grid("\"synthetic\"", 3).replace("pga = [0.1, 0.2]", "pga = [0.05, 0.15, 0.35]"),
    )
    .unwrap();
    let plan = plan_sweep(&grid).expect("plan");
    let mut seen: BTreeSet<Vec<u64>> = BTreeSet::new();
    let mut n = 0;
    for cell in &plan.cells {
        let geometry = ExcitationGeometry::from_case(&cell.case).expect("geometry");
        let pga = cell.case.seismic.as_ref().expect("seismic").pga_g;
        for s in 0..3 {
            let key = SampleKey {
                base_seed: plan.seed,
                cell: cell.index,
                sample: s,
            };
            let g = draw_excitations(&cell.case, &geometry, key)
                .expect("draw")
                .ground
                .expect("ground");
            assert_eq!(g.motion.pga(), pga * G, "cell {} sample {s}", cell.index);
            assert_eq!(record_label(&cell.case, &key), "synthetic");
            seen.insert(g.motion.acceleration.iter().map(|a| a.to_bits()).collect());
            n += 1;
        }
    }
    assert_eq!(seen.len(), n, "every (cell, sample) has its own motion");

    // Ensemble spectrum on the envelope's plateau (2–10 s, envelope 1, so
    // each motion is stationary there up to its PGA scale): N = 200
    // samples of one case; Welch (Hann, 256 samples = 2.56 s, 50 %
    // overlap) of the 800 plateau samples; in log bands (3 per octave) over
    // 1–15 Hz, each sample's share of its 1–15 Hz power (the PGA scaling
    // cancels) against the Clough–Penzien share at the same bins. The
    // tolerance is 4 standard errors of the mean share, σ/√N with σ the
    // measured spread of the per-sample shares.
    let p = SyntheticParams::default();
    let case = case_from_str(&beam_case("\"synthetic\""), "t.toml").expect("case");
    let geometry = ExcitationGeometry::from_case(&case).expect("geometry");
    let n_samples = 200;
    let (i0, i1) = (
        (p.rise_time / p.dt) as usize,
        (p.plateau_end / p.dt) as usize,
    );
    let bands = {
        let r = 2f64.powf(1.0 / 3.0);
        let mut b = Vec::new();
        let mut lo = 1.0;
        while lo < 15.0 - 1e-9 {
            let hi = (lo * r).min(15.0);
            b.push((lo, hi));
            lo = hi;
        }
        b
    };
    let mut shares: Vec<Vec<f64>> = vec![Vec::new(); bands.len()];
    let mut freq = Vec::new();
    let mut prev: Option<Vec<f64>> = None;
    let mut corr = 0.0;
    for s in 0..n_samples {
        let g = draw_excitations(&case, &geometry, SampleKey::single(21, s))
            .expect("draw")
            .ground
            .expect("ground")
            .motion;
        let x = &g.acceleration[i0..i1];
        let w = welch(x, 1.0 / p.dt, 256).expect("welch");
        freq = w.frequency.clone();
        let in_band = |lo: f64, hi: f64| -> f64 {
            (0..freq.len())
                .filter(|&k| freq[k] >= lo && freq[k] < hi)
                .map(|k| w.density[k])
                .sum()
        };
        let total = in_band(1.0, 15.0);
        for (b, &(lo, hi)) in bands.iter().enumerate() {
            shares[b].push(in_band(lo, hi) / total);
        }
        if let Some(q) = &prev {
            let (sxy, sxx, syy) = x.iter().zip(q).fold((0.0, 0.0, 0.0), |a, (u, v)| {
                (a.0 + u * v, a.1 + u * u, a.2 + v * v)
            });
            corr += (sxy / (sxx * syy).sqrt()).abs() / (n_samples - 1) as f64;
        }
        prev = Some(x.to_vec());
    }
    // Neighbouring samples are independent draws: mean |r| over 199 pairs
    // of plateau segments; identical or shared phases would give 1.
    println!("mean |correlation| of neighbouring samples' plateaus: {corr:.3}");
    assert!(corr < 0.2, "{corr}");
    let target_share = |params: &SyntheticParams, lo: f64, hi: f64| -> f64 {
        let sum = |a: f64, b: f64| -> f64 {
            (0..freq.len())
                .filter(|&k| freq[k] >= a && freq[k] < b)
                .map(|k| clough_penzien_psd(params, 2.0 * PI * freq[k], 1.0))
                .sum()
        };
        sum(lo, hi) / sum(1.0, 15.0)
    };
    let mut worst: f64 = 0.0;
    let mut wrong_worst: f64 = 0.0;
    // A planted error: the ground frequency 30 % higher must be rejected.
    let wrong = SyntheticParams {
        omega_g: 1.3 * p.omega_g,
        ..p
    };
    for (b, &(lo, hi)) in bands.iter().enumerate() {
        let v = &shares[b];
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        let se = sd / (v.len() as f64).sqrt();
        let t = target_share(&p, lo, hi);
        let z = (m - t) / se;
        let z_wrong = (m - target_share(&wrong, lo, hi)) / se;
        println!(
            "band {lo:5.2}-{hi:5.2} Hz: share {m:.4} ± {se:.4} (σ/√N), Clough–Penzien {t:.4}: {z:+.2} SE (ω_g × 1.3: {z_wrong:+.1} SE)"
        );
        worst = worst.max(z.abs());
        wrong_worst = wrong_worst.max(z_wrong.abs());
    }
    println!("worst band {worst:.2} SE; with ω_g × 1.3 {wrong_worst:.1} SE");
    assert!(worst < 4.0, "ensemble spectrum off by {worst} SE");
    assert!(wrong_worst > 4.0, "the check cannot tell ω_g from 1.3 ω_g");
    let _ = std::fs::remove_dir_all(&d);
}

/// `vbcv sweep GRID --out DIR ARGS`, must succeed.
fn sweep(grid: &Path, out: &Path, args: &[&str]) {
    let mut a = vec![
        "sweep",
        grid.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    a.extend_from_slice(args);
    let (code, _, err) = vbcv(&a);
    assert_eq!(code, 0, "{err}");
}

fn results_hash(dir: &Path) -> String {
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    m["results_hash"].as_str().expect("hash").to_string()
}

fn samples(dir: &Path) -> Table {
    read_parquet(&dir.join("samples.parquet"))
        .expect("samples")
        .0
}

#[test]
fn the_record_of_sample_k_is_the_same_for_any_threads_or_shards() {
    // A three-record list on 4 cells × 6 samples: 1 and 2 threads, and two
    // shards merged, give the same results_hash, and every row's `record`
    // is the library's draw for its (seed, cell, sample).
    let d = scratch("gm", "threads");
    let list = format!(
        "[\"{}\", \"{}\", \"{}\"]",
        record(E180),
        record(E270),
        record(EUP)
    );
    let grid = d.join("grid.toml");
    std::fs::write(&grid, beam_grid(&list, 6)).unwrap();
    let (one, two, s0, s1, merged): (PathBuf, PathBuf, PathBuf, PathBuf, PathBuf) = (
        d.join("t1"),
        d.join("t2"),
        d.join("s0"),
        d.join("s1"),
        d.join("m"),
    );
    sweep(&grid, &one, &["--threads", "1"]);
    sweep(&grid, &two, &["--threads", "2"]);
    sweep(&grid, &s0, &["--shard", "0/2", "--threads", "1"]);
    sweep(&grid, &s1, &["--shard", "1/2", "--threads", "2"]);
    let (code, _, err) = vbcv(&[
        "merge",
        s0.to_str().unwrap(),
        s1.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let h = results_hash(&one);
    assert_eq!(results_hash(&two), h, "threads");
    assert_eq!(results_hash(&merged), h, "shards");
    let plan = plan_sweep(&grid).expect("plan");
    let t = samples(&one);
    let (cell, sample, rec) = (u64s(&t, "cell"), u64s(&t, "sample"), strs(&t, "record"));
    assert_eq!(t.rows(), 24);
    let mut used = BTreeSet::new();
    for i in 0..t.rows() {
        let key = SampleKey {
            base_seed: plan.seed,
            cell: cell[i],
            sample: sample[i],
        };
        assert_eq!(
            rec[i],
            record_label(&plan.cells[cell[i] as usize].case, &key)
        );
        used.insert(rec[i].clone());
    }
    assert_eq!(strs(&samples(&merged), "record"), rec);
    println!("records drawn: {used:?}");
    assert!(used.len() >= 2, "24 draws of 3 records: {used:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_single_record_grid_is_unchanged_by_the_list_machinery() {
    // The same grid with `record = "180"` and with `record = ["180"]`:
    // every column but the new `record` is bit-identical (the list's draw
    // has its own stream, so no other draw moves), and the single-record
    // grid keeps the schema without `record` (its results_hash, e.g. the
    // nightly grid's, does not move).
    let d = scratch("gm", "single");
    let (g1, g2) = (d.join("one.toml"), d.join("list.toml"));
    std::fs::write(&g1, beam_grid(&format!("\"{}\"", record(E180)), 3)).unwrap();
    std::fs::write(&g2, beam_grid(&format!("[\"{}\"]", record(E180)), 3)).unwrap();
    let (o1, o2) = (d.join("one"), d.join("list"));
    sweep(&g1, &o1, &["--threads", "2"]);
    sweep(&g2, &o2, &["--threads", "2"]);
    let (a, b) = (samples(&o1), samples(&o2));
    assert!(a.column("record").is_none(), "single record: no column");
    assert!(strs(&b, "record").iter().all(|r| r == E180));
    let mut checked = 0;
    for (name, _) in a.schema() {
        let bits = |t: &Table| match t.column(&name) {
            Some(ColumnData::F64(v)) => {
                format!("{:?}", v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            }
            other => format!("{other:?}"),
        };
        assert_eq!(bits(&a), bits(&b), "column {name}");
        checked += 1;
    }
    assert!(checked > 15, "{checked} columns");
    // And the ground motion acts: the PGA 0.2 cells differ from the 0.1
    // cells in the bridge's vertical acceleration.
    let acc = a.f64_column("bridge_vert_acc_mps2").unwrap();
    let pga = a.f64_column("pga_g").unwrap();
    let mean = |p: f64| {
        let v: Vec<f64> = (0..acc.len())
            .filter(|&i| pga[i] == p)
            .map(|i| acc[i])
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    println!(
        "mean bridge vertical acceleration: 0.1 g {}, 0.2 g {}",
        mean(0.1),
        mean(0.2)
    );
    assert!(mean(0.2) > 1.2 * mean(0.1));
    let _ = std::fs::remove_dir_all(&d);
}
