//! Deterministic track shapes (`[[case.track.shapes]]`): a sprung mass
//! crossing a (1 − cos) bump on a practically rigid beam against the
//! closed-form base-excited oscillator, and the shapes' bad-input errors.

use vbcv::input::case_from_str;
use vbcv::run::{RunInputs, RunOptions, execute, setup_run};

const M: f64 = 5750.0;
const K: f64 = 1595e3;

fn case(shapes: &str) -> String {
    format!(
        r#"
        [case.bridge]
        model = "beam"
        span = 25.0
        EI = 8.535e14
        mass_per_length = 2303.0
        elements = 20
        damping_ratio = 0.0
        [[case.vehicles]]
        model = "sprung-mass"
        mass = {M}
        stiffness = {K}
        damping = 0.0
        speed = 10.0
        [case.track]
        irregularity = "none"
        {shapes}
        [case.solver]
        dt = 1e-4
        modes = 1
        approach_transition_m = 0.0
        "#
    )
}

/// Base motion y_b = h/2 (1 − cos ωt) on 0 ≤ t ≤ T (ω = 2πv/L_b, T = L_b/v)
/// under x'' + ω_n² x = ω_n² y_b from rest: during the bump
/// x = h/2 [1 − r cos ωt + (r − 1) cos ω_n t], r = ω_n²/(ω_n² − ω²); free
/// vibration about the base after it. Returns the absolute acceleration.
fn exact_acc(t: f64, h: f64, lb: f64, v: f64) -> f64 {
    let wn = (K / M).sqrt();
    let w = std::f64::consts::TAU * v / lb;
    let r = wn * wn / (wn * wn - w * w);
    let tb = lb / v;
    let x = |t: f64| 0.5 * h * (1.0 - r * (w * t).cos() + (r - 1.0) * (wn * t).cos());
    let xd = |t: f64| 0.5 * h * (r * w * (w * t).sin() - (r - 1.0) * wn * (wn * t).sin());
    if t < 0.0 {
        0.0
    } else if t <= tb {
        0.5 * h * (r * w * w * (w * t).cos() - (r - 1.0) * wn * wn * (wn * t).cos())
    } else {
        // Free vibration about y_b = 0 from the state at T.
        let (x0, v0, tau) = (x(tb), xd(tb), t - tb);
        -wn * wn * (x0 * (wn * tau).cos() + v0 / wn * (wn * tau).sin())
    }
}

#[test]
fn sprung_mass_over_a_bump_matches_the_base_excited_oscillator() {
    let (h_mm, lb, centre, v) = (5.0, 2.0, 12.5, 10.0);
    let toml = case(&format!(
        "[[case.track.shapes]]\nrails = [\"left-vertical\", \"right-vertical\"]\nbump = {{ centre_m = {centre}, length_m = {lb}, height_mm = {h_mm} }}"
    ));
    let case = case_from_str(&toml, "t.toml").expect("valid");
    let bridge = vbcv::prepare::prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let inputs = RunInputs::draw(
        &case,
        &bridge,
        &setup,
        vbcv::excitation::seeding::SampleKey::single(1, 0),
    )
    .expect("inputs");
    let r = execute(&case, &bridge, &setup, &inputs, true).expect("runs");
    let t0 = (centre - 0.5 * lb) / v;
    let h = h_mm * 1e-3;
    let mut peak: f64 = 0.0;
    let mut err: f64 = 0.0;
    for s in &r.history {
        let e = exact_acc(s.t - t0, h, lb, v);
        peak = peak.max(e.abs());
        err = err.max((s.body_vert_acc[0] - e).abs());
    }
    println!(
        "bump: peak body acceleration {peak:.4} m/s² (closed form), vbcv {:.4}; max difference {:.3} % of peak",
        r.envelope.vehicle_vert_acc_mps2,
        100.0 * err / peak
    );
    assert!(peak > 1.0, "the bump must excite the body: {peak}");
    assert!(err < 0.02 * peak);
    // A bump on one rail only is half the vertical input (and a roll input
    // the sprung mass does not have).
    let half = case_from_str(&case_toml_one_rail(h_mm, lb, centre), "t.toml").expect("valid");
    let setup = setup_run(&half, &bridge, RunOptions::default()).expect("setup");
    let inputs = RunInputs::draw(
        &half,
        &bridge,
        &setup,
        vbcv::excitation::seeding::SampleKey::single(1, 0),
    )
    .expect("inputs");
    let rh = execute(&half, &bridge, &setup, &inputs, false).expect("runs");
    let ratio = rh.envelope.vehicle_vert_acc_mps2 / r.envelope.vehicle_vert_acc_mps2;
    assert!((ratio - 0.5).abs() < 1e-6, "{ratio}");
}

fn case_toml_one_rail(h_mm: f64, lb: f64, centre: f64) -> String {
    case(&format!(
        "[[case.track.shapes]]\nrails = [\"left-vertical\"]\nbump = {{ centre_m = {centre}, length_m = {lb}, height_mm = {h_mm} }}"
    ))
}

#[test]
fn bad_shapes_name_the_key() {
    for (shape, key) in [
        (
            "rails = [\"left-vertical\"]\nbump = { centre_m = 1.0, length_m = 0.0, height_mm = 1.0 }",
            "case.track.shapes[0].bump.length_m",
        ),
        (
            "rails = [\"left-vertical\"]\nramp = { start_m = 1.0, length_m = -1.0, height_mm = 1.0 }",
            "case.track.shapes[0].ramp.length_m",
        ),
        (
            "rails = []\nramp = { start_m = 1.0, length_m = 1.0, height_mm = 1.0 }",
            "case.track.shapes[0].rails",
        ),
        ("rails = [\"left-vertical\"]", "case.track.shapes[0].ramp"),
        (
            "rails = [\"left-vertical\"]\nramp = { start_m = 1.0, length_m = 1.0, height_mm = 1.0 }\nbump = { centre_m = 1.0, length_m = 1.0, height_mm = 1.0 }",
            "case.track.shapes[0].ramp",
        ),
        (
            "rails = [\"middle\"]\nramp = { start_m = 1.0, length_m = 1.0, height_mm = 1.0 }",
            "middle",
        ),
        (
            "rails = [\"left-vertical\"]\nramp = { start_m = 1.0, lenght_m = 1.0, height_mm = 1.0 }",
            "lenght_m",
        ),
    ] {
        let err = case_from_str(&case(&format!("[[case.track.shapes]]\n{shape}")), "t.toml")
            .expect_err("refused")
            .to_string();
        assert!(err.contains(key) && err.contains("t.toml"), "{key}: {err}");
    }
}
