//! Indicators as the codes define them (docs/DESIGN.md §6): the deck
//! accelerations over the modes of the EN 1990 A2.4.4.2.1 band, and the
//! bearing deformation judged against the bearings' capacity.

use vbcv::excitation::seeding::SampleKey;
use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::run::{RunInputs, RunOptions, RunResult, execute, setup_run};
use vbcv::safety::verdicts;
use vbcv::solver::coupled::{RunStatus, deck_acceleration_band_hz};

/// Run sample 0 of a case, keeping the history.
fn run(text: &str) -> RunResult {
    let case = case_from_str(text, "indicators.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let inputs =
        RunInputs::draw(&case, &bridge, &setup, SampleKey::single(case.seed, 0)).expect("draw");
    let r = execute(&case, &bridge, &setup, &inputs, true).expect("run");
    assert_eq!(r.status, RunStatus::Ok);
    r
}

#[test]
fn the_en1990_band_is_the_greatest_of_30_hz_one_and_a_half_f1_and_f3() {
    let w =
        |hz: &[f64]| -> Vec<f64> { hz.iter().map(|f| 2.0 * std::f64::consts::PI * f).collect() };
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12 * b;
    // The act-truss's kind: a low fundamental, 30 Hz governs.
    assert!(close(deck_acceleration_band_hz(&w(&[2.0, 5.7, 8.0])), 30.0));
    // A stiff short span: the third mode governs.
    assert!(close(
        deck_acceleration_band_hz(&w(&[25.0, 30.0, 50.0])),
        50.0
    ));
    // 1.5 f1 governs.
    assert!(close(
        deck_acceleration_band_hz(&w(&[22.0, 24.0, 26.0])),
        33.0
    ));
}

/// A simply supported beam under a moving force (its vertical bending
/// frequencies go as n²: 15.3, 61, 138 Hz …), the deck band given in
/// `[case.solver]`.
fn beam(solver: &str) -> String {
    format!(
        r#"
        [case]
        name = "band"
        [case.bridge]
        model = "beam"
        span = 25.0
        EI = 8.535e10
        mass_per_length = 2303.0
        elements = 16
        [[case.vehicles]]
        model = "moving-force"
        force = 1.0e5
        speed = 20.0
        [case.solver]
        dt = 0.0005
        {solver}
        "#
    )
}

fn midspan_acc(r: &RunResult) -> Vec<f64> {
    r.history.iter().map(|s| s.midspan_vert_acc[0]).collect()
}

#[test]
fn deck_accelerations_count_only_the_modes_of_their_band() {
    // Under a moving force the modal equations are uncoupled, so the
    // first mode's response does not depend on which other modes are
    // retained: the acceleration counted over a band that holds the first
    // mode alone must equal the run that retains the first mode alone.
    // Both with the same band, so both through the same low-pass filter.
    let one_mode = midspan_acc(&run(&beam("modes = 1\ndeck_acceleration_band_hz = 20.0")));
    let banded = midspan_acc(&run(&beam("modes = 6\ndeck_acceleration_band_hz = 20.0")));
    let all = midspan_acc(&run(&beam("modes = 6\ndeck_acceleration_band_hz = 1000.0")));
    let peak = one_mode.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / peak
    };
    let (d_band, d_all) = (diff(&banded, &one_mode), diff(&all, &one_mode));
    println!("band of mode 1 against mode 1 alone: {d_band:.2e}; every mode: {d_all:.2e}");
    assert!(peak > 1e-3, "{peak}");
    // Measured 2.9e-11 (round-off of the six-mode solve): the band's sum
    // is the first mode's.
    assert!(d_band < 1e-10, "{d_band}");
    // The third bending mode (138 Hz, φ(L/2) = −1) adds visibly when
    // counted.
    assert!(d_all > 0.05, "{d_all}");
}

/// The LRB act-truss alone under El Centro (lateral) for 6 s, with the
/// given bearing lines and limits.
fn truss_quake(support: &str, lrb: &str, limits: &str) -> String {
    format!(
        r#"
        [case]
        name = "bearing"
        [case.bridge]
        model = "act-truss"
        support = "{support}"
        [case.bridge.lrb]
        {lrb}
        [case.seismic]
        record = "grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2"
        pga_g = 0.35
        [case.solver]
        dt = 0.002
        max_frequency_hz = 20.0
        duration = 6.0
        [limits]
        {limits}
        "#
    )
}

#[test]
fn bearing_deformation_is_judged_against_the_bearing_capacity() {
    let judged = |r: &RunResult| {
        let (list, _) = verdicts(&r.envelope, &r.limits);
        list.into_iter()
            .find(|(n, _)| *n == "bearing_disp_m")
            .expect("bearing_disp_m is an indicator")
            .1
    };
    // Default capacity: t_r γ_a = 0.1 m × 2.5.
    let lrb = run(&truss_quake("lrb", "", ""));
    let v = judged(&lrb);
    println!("bearing deformation {:.4} m, limit {} m", v.value, v.limit);
    assert_eq!(v.limit, 0.1 * 2.5);
    assert!(v.value > 0.02 && v.value < 0.25, "{}", v.value);
    assert!(v.ok);
    // A thinner rubber at a lower allowable strain: capacity 0.2 × the
    // default's height × 0.4 of its strain = 0.02 m, exceeded by the
    // same earthquake (the bearing law does not use either key).
    let thin = run(&truss_quake(
        "lrb",
        "rubber_height = 0.02\nallowable_shear_strain = 1.0",
        "",
    ));
    let t = judged(&thin);
    assert_eq!(
        t.value, v.value,
        "the capacity keys do not change the response"
    );
    assert_eq!(t.limit, 0.02);
    assert!(!t.ok);
    assert!((t.utilisation - t.value / 0.02).abs() < 1e-15);
    // `[limits]` overrides the capacity.
    let over = run(&truss_quake("lrb", "", "bearing_disp_m = 0.01"));
    let o = judged(&over);
    assert_eq!(o.limit, 0.01);
    assert!(!o.ok);
    // Rigid supports: not computed (NaN), so not judged.
    let rigid = run(&truss_quake("rigid", "", ""));
    let r = judged(&rigid);
    assert!(r.value.is_nan());
    assert!(r.ok);
    assert!(rigid.envelope.bearing_disp_m.is_none());
}
