//! One Monte Carlo sample of all excitations of a case and its report
//! (`vbcv::sample`, `vbcv::io::excitation_report`): seeding,
//! PGA scaling and onset, independence of the streams, the files written and
//! read back, and refusal of an unwritable output directory.

use crate::support::cli::scratch;
use std::path::{Path, PathBuf};

use vbcv::VbcvError;
use vbcv::excitation::seeding::SampleKey;
use vbcv::excitation::seismic::G;
use vbcv::input::{Case, load_case};
use vbcv::io::excitation_report::write_excitation_report;
use vbcv::io::table::read_parquet;
use vbcv::sample::{ExcitationGeometry, ExcitationSample, draw_excitations};

/// The El Centro 1940 record, component 180 (peak 0.2808 g at 2.18 s).
fn el_centro() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2")
}

/// The reference case: the default act-truss (2 lines, L = 32.4 m), two
/// default container vehicles at 4 m/s, one per line, entering with the
/// leading axle at x = 0; 12 s run, track irregularity, wind with
/// Ū(10) = 30 m/s (600 s stationary start), El Centro at 0.34 g.
fn case_text(record: &Path, extra_wind: &str, onset: &str) -> String {
    format!(
        r#"
[case]
name = "excitation-test"
seed = 7

[case.bridge]
model = "act-truss"

[[case.vehicles]]
model = "container-vehicle"
speed = 4.0
entry_position = -5.0
line = 1

[[case.vehicles]]
model = "container-vehicle"
speed = 4.0
entry_position = -5.0
line = 2

[case.solver]
duration = 12.0

[case.track]

[case.wind]
mean_speed = 30.0
{extra_wind}

[case.seismic]
record = "{}"
pga_g = 0.34
{onset}
"#,
        record.display()
    )
}

/// Writes `text` as `case.toml` in `dir` and loads it.
fn load(dir: &Path, text: &str) -> Case {
    let file = dir.join("case.toml");
    std::fs::write(&file, text).expect("write case");
    load_case(&file).expect("valid case")
}

fn reference(dir: &Path) -> Case {
    load(dir, &case_text(&el_centro(), "", ""))
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The rail profiles of every line, as bits.
fn rail_bits(s: &ExcitationSample) -> Vec<Vec<u64>> {
    s.rails
        .iter()
        .flat_map(|r| r.profiles.iter().map(|p| bits(p)))
        .collect()
}

fn hunting_bits(s: &ExcitationSample) -> Vec<[u64; 3]> {
    s.hunting
        .iter()
        .map(|h| {
            [
                h.amplitude.to_bits(),
                h.phase.to_bits(),
                h.wavelength.to_bits(),
            ]
        })
        .collect()
}

fn wind_bits(s: &ExcitationSample) -> Vec<Vec<u64>> {
    let w = s.wind.as_ref().expect("wind");
    w.lateral
        .iter()
        .chain(&w.vertical)
        .map(|v| bits(v))
        .collect()
}

#[test]
fn geometry_of_the_reference_case() {
    let dir = scratch("excite", "geometry");
    let case = reference(&dir);
    let g = ExcitationGeometry::from_case(&case).expect("geometry");
    assert_eq!(g.lines, 2);
    assert_eq!(g.span, 32.4);
    assert_eq!(g.t_range, (0.0, 12.0));
    // Axles at −5 + [5, 3, −3, −5] m, 48 m travelled: x from −10 to 48 m.
    assert!((g.x_range.0 + 10.0).abs() < 1e-12, "{:?}", g.x_range);
    assert!((g.x_range.1 - 48.0).abs() < 1e-12, "{:?}", g.x_range);
    // First wheel on at t = 0; the last (x0 = −10 m) leaves 32.4 m at 10.6 s.
    assert!(g.on_span_window.0.abs() < 1e-12);
    assert!(
        (g.on_span_window.1 - 10.6).abs() < 1e-12,
        "{:?}",
        g.on_span_window
    );
    // ⌈32.4 / 2.7⌉ = 12 intervals: 13 deck points and 13 at vehicle height.
    assert_eq!(g.wind_points.len(), 26);
    assert!(g.wind_points[..13].iter().all(|p| p.height == 13.0));
    assert!(g.wind_points[13..].iter().all(|p| p.height == 15.5));
    assert!((g.wind_points[12].x - 32.4).abs() < 1e-12);
    // 2 vehicles × 4 wheelsets; L_w = 15.734 m, L_t = 26.302 m (hunting.rs).
    assert_eq!(g.wheelsets.len(), 8);
    for w in &g.wheelsets {
        assert!((w.klingel_wavelength - 15.733_828_695_8).abs() < 1e-9);
        assert!((w.bogie_wavelength - 26.301_800_741_8).abs() < 1e-9);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn same_key_is_bit_identical_and_another_sample_differs() {
    let dir = scratch("excite", "determinism");
    let case = reference(&dir);
    let g = ExcitationGeometry::from_case(&case).expect("geometry");
    let key = SampleKey::single(case.seed, 3);
    let a = draw_excitations(&case, &g, key).expect("a");
    let b = draw_excitations(&case, &g, key).expect("b");
    assert_eq!(rail_bits(&a), rail_bits(&b));
    assert_eq!(hunting_bits(&a), hunting_bits(&b));
    assert_eq!(wind_bits(&a), wind_bits(&b));
    let (ga, gb) = (
        a.ground.as_ref().expect("ga"),
        b.ground.as_ref().expect("gb"),
    );
    assert_eq!(bits(&ga.motion.acceleration), bits(&gb.motion.acceleration));
    assert_eq!(ga.onset.to_bits(), gb.onset.to_bits());

    let c = draw_excitations(&case, &g, SampleKey::single(case.seed, 4)).expect("c");
    let (ra, rc) = (rail_bits(&a), rail_bits(&c));
    for (p, q) in ra.iter().zip(&rc) {
        assert_ne!(p, q, "every rail profile differs between samples");
    }
    for (h, k) in a.hunting.iter().zip(&c.hunting) {
        assert_ne!(h.phase, k.phase);
    }
    let (wa, wc) = (wind_bits(&a), wind_bits(&c));
    for (p, q) in wa.iter().zip(&wc) {
        assert_ne!(p, q, "every wind series differs between samples");
    }
    // The two lines are independent, too.
    assert_ne!(ra[0], ra[4]);

    // Shapes: 2 lines of 4 profiles over the wheels' −10…48 m and 0.2 m
    // beyond each end (the stepper's ±0.1 m differences and two samples)
    // at 0.05 m (1169 samples); 8 hunting draws in their ranges; 612 s of
    // wind at 0.05 s (12241).
    assert_eq!(a.rails.len(), 2);
    for r in &a.rails {
        assert_eq!(r.len(), 1169);
        assert!((r.x0 + 10.2).abs() < 1e-9);
        assert!((r.x_end() - 48.2).abs() < 1e-9);
    }
    assert_eq!(a.hunting.len(), 8);
    for (h, w) in a.hunting.iter().zip(&g.wheelsets) {
        assert!((2.5e-3..12.5e-3).contains(&h.amplitude), "{h:?}");
        assert!((0.0..std::f64::consts::TAU).contains(&h.phase));
        assert!((w.klingel_wavelength..w.bogie_wavelength).contains(&h.wavelength));
    }
    let w = a.wind.as_ref().expect("wind");
    assert_eq!(w.len(), 12241);
    assert_eq!(w.t0, -600.0);
    assert!((w.t_end() - 12.0).abs() < 1e-9);
    assert_eq!(w.points.len(), 26);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn pga_is_exact_and_peak_meets_the_window_centre() {
    let dir = scratch("excite", "seismic");
    let case = reference(&dir);
    let g = ExcitationGeometry::from_case(&case).expect("geometry");
    let s = draw_excitations(&case, &g, SampleKey::single(case.seed, 0)).expect("sample");
    let gm = s.ground.as_ref().expect("ground motion");
    assert_eq!(gm.motion.pga(), 0.34 * G, "PGA to the last bit");
    assert_eq!(gm.motion.acceleration.len(), 5372);
    // Peak of the record at 2.18 s; window (0, 10.6) s, centre 5.3 s.
    let centre = 0.5 * (g.on_span_window.0 + g.on_span_window.1);
    assert!((gm.peak_run_time() - centre).abs() < 1e-9);
    assert!((gm.onset - (5.3 - 2.18)).abs() < 1e-9, "onset {}", gm.onset);
    assert_eq!(gm.acceleration_at(gm.peak_run_time()).abs(), 0.34 * G);
    // Zero outside the record.
    assert_eq!(gm.acceleration_at(gm.onset - 0.5), 0.0);
    assert_eq!(gm.acceleration_at(gm.end_run_time() + 0.5), 0.0);
    // The scaling is linear: one sample checked against the raw record.
    let raw = vbcv::excitation::seismic::read_at2(&el_centro()).expect("raw");
    let factor = 0.34 * G / raw.pga();
    assert!((gm.motion.acceleration[100] - factor * raw.acceleration[100]).abs() < 1e-12);

    // Random onset: the peak falls inside the on-span window, reproducibly,
    // and differs between samples.
    let case_r = load(&dir, &case_text(&el_centro(), "", "onset = \"random\""));
    let peaks: Vec<f64> = (0..20)
        .map(|i| {
            let s = draw_excitations(&case_r, &g, SampleKey::single(7, i)).expect("random");
            s.ground.expect("gm").peak_run_time()
        })
        .collect();
    for &p in &peaks {
        assert!(p >= g.on_span_window.0 && p <= g.on_span_window.1, "{p}");
    }
    assert!(peaks.windows(2).any(|w| w[0] != w[1]));
    let again = draw_excitations(&case_r, &g, SampleKey::single(7, 0)).expect("again");
    assert_eq!(again.ground.expect("gm").peak_run_time(), peaks[0]);

    // Fixed onset: the record's t = 0 at run time −1.5 s.
    let case_t = load(&dir, &case_text(&el_centro(), "", "onset = -1.5"));
    let s = draw_excitations(&case_t, &g, SampleKey::single(7, 0)).expect("fixed");
    let gm = s.ground.expect("gm");
    assert_eq!(gm.onset, -1.5);
    assert!((gm.peak_run_time() - (2.18 - 1.5)).abs() < 1e-9);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn changing_the_wind_leaves_the_other_draws_bit_identical() {
    let dir = scratch("excite", "independence");
    let case = reference(&dir);
    let g = ExcitationGeometry::from_case(&case).expect("geometry");
    let key = SampleKey::single(case.seed, 1);
    let a = draw_excitations(&case, &g, key).expect("a");
    // Another mean speed, coherence, time step and cut-off: a different
    // number of wind draws.
    let other = load(
        &dir,
        &case_text(
            &el_centro(),
            "coherence_decay_lateral = 7.0\ndt = 0.1\ncutoff_frequency_hz = 5.0",
            "",
        )
        .replace("mean_speed = 30.0", "mean_speed = 20.0"),
    );
    let b = draw_excitations(&other, &g, key).expect("b");
    assert_eq!(rail_bits(&a), rail_bits(&b), "rails unchanged");
    assert_eq!(hunting_bits(&a), hunting_bits(&b), "hunting unchanged");
    let (ga, gb) = (
        a.ground.as_ref().expect("ga"),
        b.ground.as_ref().expect("gb"),
    );
    assert_eq!(bits(&ga.motion.acceleration), bits(&gb.motion.acceleration));
    assert_eq!(ga.onset.to_bits(), gb.onset.to_bits());
    let (wa, wb) = (a.wind.as_ref().expect("wa"), b.wind.as_ref().expect("wb"));
    assert_ne!(wa.len(), wb.len());
    assert_ne!(wa.mean[0], wb.mean[0]);

    // And the other way round: a different track band leaves wind and hunting.
    let track = load(
        &dir,
        &case_text(&el_centro(), "", "").replace(
            "[case.track]",
            "[case.track]\nband_wavelength_m = [2.0, 25.0]",
        ),
    );
    let c = draw_excitations(&track, &g, key).expect("c");
    assert_ne!(rail_bits(&a), rail_bits(&c));
    let a2 = draw_excitations(&case, &g, key).expect("a2");
    assert_eq!(wind_bits(&a2), wind_bits(&c));
    assert_eq!(hunting_bits(&a2), hunting_bits(&c));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn report_files_exist_and_read_back() {
    let dir = scratch("excite", "report");
    let case = reference(&dir);
    let g = ExcitationGeometry::from_case(&case).expect("geometry");
    let s = draw_excitations(&case, &g, SampleKey::single(case.seed, 2)).expect("sample");
    let out = dir.join("out/nested");
    let written = write_excitation_report(&case, &g, &s, &out).expect("report");
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "irregularity.parquet",
            "irregularity.svg",
            "irregularity_psd.svg",
            "wind.parquet",
            "wind.svg",
            "wind_psd.svg",
            "wind_coherence.svg",
            "ground_motion.parquet",
            "ground_motion.svg",
            "hunting.parquet",
        ]
    );
    for p in &written {
        assert!(p.is_file(), "{}", p.display());
        if p.extension().is_some_and(|e| e == "svg") {
            let text = std::fs::read_to_string(p).expect("svg");
            assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
            assert!(!text.contains("NaN"), "{}", p.display());
        }
    }
    // Nothing else (no temporaries) in the directory.
    assert_eq!(std::fs::read_dir(&out).expect("dir").count(), written.len());

    // Irregularity: x_m + 2 lines × 4 rails, 1161 rows, in mm.
    let (t, meta) = read_parquet(&out.join("irregularity.parquet")).expect("read");
    let cols: Vec<&str> = t.columns.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        cols,
        [
            "x_m",
            "line1_left_vertical_mm",
            "line1_right_vertical_mm",
            "line1_left_lateral_mm",
            "line1_right_lateral_mm",
            "line2_left_vertical_mm",
            "line2_right_vertical_mm",
            "line2_left_lateral_mm",
            "line2_right_lateral_mm",
        ]
    );
    assert_eq!(t.rows(), 1169);
    let x = t.f64_column("x_m").expect("x");
    assert!((x[0] + 10.2).abs() < 1e-9);
    assert!((x[1168] - 48.2).abs() < 1e-9);
    let lv2 = t.f64_column("line2_left_lateral_mm").expect("col");
    for j in [0, 500, 1160] {
        assert_eq!(lv2[j], s.rails[1].profiles[2][j] * 1e3);
    }
    // σ of the default band is 1.3–1.6 mm; a 58 m sample is within ±50 %.
    let sd = {
        let m = lv2.iter().sum::<f64>() / lv2.len() as f64;
        (lv2.iter().map(|v| (v - m).powi(2)).sum::<f64>() / lv2.len() as f64).sqrt()
    };
    assert!(sd > 0.7 && sd < 2.2, "σ = {sd} mm");
    assert!(meta.iter().any(|(k, v)| k == "sample" && v == "2"));
    assert!(meta.iter().any(|(k, v)| k == "base_seed" && v == "7"));

    // Wind: t_s + (lateral, vertical) at 4 points, 12241 rows from −600 s.
    let (t, meta) = read_parquet(&out.join("wind.parquet")).expect("read");
    assert_eq!(t.rows(), 12241);
    assert_eq!(t.columns.len(), 1 + 2 * 4);
    assert_eq!(t.columns[0].0, "t_s");
    let ts = t.f64_column("t_s").expect("t");
    assert_eq!(ts[0], -600.0);
    assert!((ts[12240] - 12.0).abs() < 1e-9);
    // The first point is the mid-span deck point (x = 16.2 m: index 6).
    assert_eq!(t.columns[1].0, "lateral_m_s_p6");
    assert_eq!(t.columns[2].0, "vertical_m_s_p6");
    let w = s.wind.as_ref().expect("wind");
    assert_eq!(
        bits(t.f64_column("lateral_m_s_p6").expect("w")),
        bits(&w.lateral[6])
    );
    assert!(
        meta.iter()
            .any(|(k, v)| k == "point_p6" && v.contains("x_m=16.2"))
    );
    // The vehicle-height point at mid-span is 13 + 6 = 19.
    assert!(t.f64_column("vertical_m_s_p19").is_some());

    // Ground motion: 5372 samples, peak exactly 0.34 g.
    let (t, _) = read_parquet(&out.join("ground_motion.parquet")).expect("read");
    let cols: Vec<&str> = t.columns.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        cols,
        [
            "t_run_s",
            "t_record_s",
            "acceleration_m_s2",
            "acceleration_g"
        ]
    );
    assert_eq!(t.rows(), 5372);
    let a = t.f64_column("acceleration_m_s2").expect("a");
    assert_eq!(a.iter().fold(0.0f64, |m, v| m.max(v.abs())), 0.34 * G);
    let tr = t.f64_column("t_run_s").expect("t");
    let gm = s.ground.as_ref().expect("gm");
    assert_eq!(tr[0], gm.onset);
    assert!(
        (tr[218] - 5.3).abs() < 1e-9,
        "peak sample at the window centre"
    );

    // Hunting: 8 wheelsets.
    let (t, _) = read_parquet(&out.join("hunting.parquet")).expect("read");
    let cols: Vec<&str> = t.columns.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        cols,
        [
            "wheelset",
            "draw_wheelset",
            "amplitude_m",
            "phase_rad",
            "wavelength_m",
            "klingel_wavelength_m",
            "bogie_wavelength_m"
        ]
    );
    assert_eq!(t.rows(), 8);
    // Each row holds the draw that acts: a bogie's trailing wheelset
    // (odd index) follows its leading one's, the one RunInputs applies.
    let amp = t.f64_column("amplitude_m").expect("a");
    let phase = t.f64_column("phase_rad").expect("p");
    let length = t.f64_column("wavelength_m").expect("L");
    let draw = match t.column("draw_wheelset") {
        Some(vbcv::io::table::ColumnData::U64(v)) => v.clone(),
        other => panic!("draw_wheelset: {other:?}"),
    };
    for i in 0..s.hunting.len() {
        let lead = i - i % 2;
        assert_eq!(draw[i], lead as u64);
        let h = &s.hunting[lead];
        assert_eq!(
            (amp[i], phase[i], length[i]),
            (h.amplitude, h.phase, h.wavelength)
        );
    }
    assert_ne!(
        amp[1], s.hunting[1].amplitude,
        "the trailing draw does not act"
    );

    // Writing again over an existing report replaces it.
    let again = write_excitation_report(&case, &g, &s, &out).expect("again");
    assert_eq!(again, written);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn only_the_excitations_the_case_has() {
    let dir = scratch("excite", "subset");
    let text = case_text(&el_centro(), "", "");
    let cut = text.find("[case.wind]").expect("wind section");
    // No wind, no earthquake, hunting off: only the track files.
    let case = load(
        &dir,
        &format!("{}\n[case.hunting]\nenabled = false\n", &text[..cut]),
    );
    let g = ExcitationGeometry::from_case(&case).expect("geometry");
    assert!(g.wind_points.is_empty());
    let s = draw_excitations(&case, &g, SampleKey::single(1, 0)).expect("sample");
    assert!(s.wind.is_none() && s.ground.is_none());
    assert!(s.hunting.iter().all(|h| h.amplitude == 0.0));
    let out = dir.join("out");
    let written = write_excitation_report(&case, &g, &s, &out).expect("report");
    let names: Vec<_> = written
        .iter()
        .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "irregularity.parquet",
            "irregularity.svg",
            "irregularity_psd.svg"
        ]
    );
    // A smooth track ("none"): profiles of zeros, no PSD figure.
    let smooth = load(
        &dir,
        &text[..cut].replace("[case.track]", "[case.track]\nirregularity = \"none\""),
    );
    let s = draw_excitations(&smooth, &g, SampleKey::single(1, 0)).expect("smooth");
    assert!(
        s.rails
            .iter()
            .all(|r| r.profiles.iter().flatten().all(|&v| v == 0.0))
    );
    let out = dir.join("smooth");
    let written = write_excitation_report(&smooth, &g, &s, &out).expect("report");
    assert!(written.iter().all(|p| !p.ends_with("irregularity_psd.svg")));
    assert!(written.iter().any(|p| p.ends_with("hunting.parquet")));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unwritable_out_dir_is_an_error_and_writes_nothing() {
    let dir = scratch("excite", "unwritable");
    let case = reference(&dir);
    let g = ExcitationGeometry::from_case(&case).expect("geometry");
    let s = draw_excitations(&case, &g, SampleKey::single(case.seed, 0)).expect("sample");
    let blocker = dir.join("blocker");
    std::fs::write(&blocker, b"a regular file").expect("blocker");
    let out = blocker.join("report");
    let err = write_excitation_report(&case, &g, &s, &out).expect_err("must fail");
    match &err {
        VbcvError::Io { path, .. } => assert_eq!(path, &out),
        other => panic!("expected an I/O error, got {other:?}"),
    }
    assert!(err.to_string().contains("blocker"), "{err}");
    assert_eq!(err.exit_code(), 3);
    assert_eq!(std::fs::read(&blocker).expect("read"), b"a regular file");
    let mut left: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["blocker", "case.toml"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn generator_errors_name_the_key() {
    let dir = scratch("excite", "errors");
    let bad = dir.join("bad.AT2");
    std::fs::write(
        &bad,
        "title\nevent\nunits\nNPTS= 3, DT= 0.01 SEC\n0.1 0.2\n",
    )
    .expect("bad");
    let case = load(&dir, &case_text(&bad, "", ""));
    let g = ExcitationGeometry::from_case(&case).expect("geometry");
    let e = draw_excitations(&case, &g, SampleKey::single(1, 0)).expect_err("bad record");
    match &e {
        VbcvError::Invalid { file, key, .. } => {
            assert_eq!(key, "case.seismic.record");
            assert!(file.ends_with("case.toml"));
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("NPTS = 3"), "{e}");

    // A geometry with an inverted on-span window cannot place the record.
    let case = reference(&dir);
    let mut g = ExcitationGeometry::from_case(&case).expect("geometry");
    g.on_span_window = (5.0, 1.0);
    let e = draw_excitations(&case, &g, SampleKey::single(1, 0)).expect_err("window");
    assert!(e.to_string().contains("geometry.on_span_window"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
