//! Dynamic similitude (paper §4.1, Table 2): a 1:30 model case built by
//! `vbcv::similitude` responds as the prototype scaled by c_a = 1,
//! c_t = c_l^{1/2}, c_l for displacements and 1/c_t for frequencies.

use crate::support::cli::vbcv_text;
use std::path::PathBuf;

use vbcv::excitation::seeding::SampleKey;
use vbcv::input::{Case, case_from_str, load_case};
use vbcv::prepare::prepare_bridge;
use vbcv::run::{RunInputs, RunOptions, RunResult, RunSetup, execute, setup_run};
use vbcv::similitude::{Similitude, scale_case, write_scaled_case};

const SCALE: f64 = 30.0;

/// A short prototype: the default act-truss, two container vehicles at
/// 8 m/s on a smooth track (hunting off: the solver's fixed 0.1 m
/// differentiation step of prescribed wheel motions does not scale, so
/// `similitude` refuses hunting), 20 Hz cut-off, dt = 2 ms, one crossing.
fn prototype(support: &str, extra: &str) -> String {
    format!(
        r#"
        [case]
        seed = 3
        [case.bridge]
        model = "act-truss"
        support = "{support}"
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 8.0
        entry_position = -6.0
        line = 1
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 8.0
        entry_position = -12.0
        line = 2
        [case.hunting]
        enabled = false
        [case.solver]
        dt = 0.002
        max_frequency_hz = 20.0
        {extra}
        "#
    )
}

fn run(case: &Case) -> (RunSetup, RunResult) {
    let b = prepare_bridge(&case.bridge).expect("bridge");
    let s = setup_run(case, &b, RunOptions::default()).expect("setup");
    let inputs = RunInputs::draw(case, &b, &s, SampleKey::single(case.seed, 0)).expect("inputs");
    let r = execute(case, &b, &s, &inputs, true).expect("run");
    (s, r)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Time of the largest |mid-span vertical deflection| of line 1.
fn peak_time(r: &RunResult) -> f64 {
    r.history
        .iter()
        .max_by(|a, b| {
            a.midspan_vert_disp[0]
                .abs()
                .total_cmp(&b.midspan_vert_disp[0].abs())
        })
        .map(|o| o.t)
        .expect("history")
}

/// Runs prototype and model and checks Table 2's scaling of every reported
/// quantity.
/// Table 2 asks for agreement within 1 %; the scaled model is the same
/// discrete system, so agreement to 1e-6 is asserted (measured ~1e-9).
const TOL: f64 = 1e-6;

fn check_similitude(proto: &Case, model: &Case, label: &str) {
    let c = Similitude::from_scale(SCALE).unwrap();
    let (sp, rp) = run(proto);
    let (sm, rm) = run(model);
    let (ep, em) = (&rp.envelope, &rm.envelope);
    // (1) accelerations: c_a = 1.
    let accs = [
        (
            "bridge vertical",
            ep.bridge_vert_acc_mps2,
            em.bridge_vert_acc_mps2,
        ),
        (
            "bridge lateral",
            ep.bridge_lat_acc_mps2,
            em.bridge_lat_acc_mps2,
        ),
        (
            "vehicle vertical",
            ep.vehicle_vert_acc_mps2,
            em.vehicle_vert_acc_mps2,
        ),
        (
            "vehicle lateral",
            ep.vehicle_lat_acc_mps2,
            em.vehicle_lat_acc_mps2,
        ),
    ];
    for (name, p, m) in accs {
        println!(
            "{label}: {name} acceleration prototype {p:.6e}, model {m:.6e}, ratio {:.9}",
            p / m
        );
        assert!(
            p > 1e-3,
            "{label}: {name} acceleration should be nonzero: {p}"
        );
        assert!(rel(m, p) < TOL, "{label}: {name}: {p} vs {m}");
    }
    // (2) time: c_t = c_l^{1/2}; same number of steps, times ×c_t.
    let tr = sm.duration / sp.duration;
    println!(
        "{label}: duration {} s / {} s, ratio {tr:.12} (c_t = {:.12}); steps {} / {}",
        sp.duration,
        sm.duration,
        c.time(),
        sp.steps,
        sm.steps
    );
    assert!(rel(tr, c.time()) < 1e-9);
    assert!(sp.steps.abs_diff(sm.steps) <= 1);
    assert!(rel(sm.newmark.dt / sp.newmark.dt, c.time()) < 1e-12);
    let (tp, tm) = (peak_time(&rp), peak_time(&rm));
    println!(
        "{label}: peak mid-span deflection at {tp} s / {tm} s, ratio {:.6}",
        tm / tp
    );
    assert!((tm - tp * c.time()).abs() <= sm.newmark.dt * 1.0001);
    assert_eq!(rp.history.len(), rm.history.len());
    // (3) displacements: c_l.
    let disps = [
        (
            "bridge vertical deflection",
            ep.bridge_vert_deflection_m,
            em.bridge_vert_deflection_m,
        ),
        (
            "bridge lateral deflection",
            ep.bridge_lat_deflection_m,
            em.bridge_lat_deflection_m,
        ),
    ];
    for (name, p, m) in disps {
        println!(
            "{label}: {name} prototype {p:.6e} model {m:.6e}, ratio {:.9}",
            p / m
        );
        assert!(p > 1e-5, "{label}: {name}: {p}");
        assert!(rel(m, p * c.length()) < TOL, "{label}: {name}: {p} vs {m}");
    }
    // Dimensionless indicators are unchanged.
    assert!(rel(em.derailment_coefficient, ep.derailment_coefficient) < TOL);
    // (4) modal frequencies ×1/c_t = √30.
    assert_eq!(sp.basis.len(), sm.basis.len());
    let mut worst: f64 = 0.0;
    for (a, b) in sp.basis.modes.iter().zip(&sm.basis.modes) {
        worst = worst.max(rel(b.frequency_hz / a.frequency_hz, c.frequency()));
        assert!((a.damping_ratio - b.damping_ratio).abs() < 1e-9);
    }
    println!(
        "{label}: {} modes, f1 {:.6} Hz / {:.6} Hz, worst relative error of f_m/f_p vs √30: {worst:.2e}",
        sp.basis.len(),
        sp.basis.modes[0].frequency_hz,
        sm.basis.modes[0].frequency_hz
    );
    assert!(worst < 1e-6);
}

fn model_of(proto: &Case) -> Case {
    let s = scale_case(proto, SCALE, "model").expect("scalable");
    assert!(s.files.is_empty());
    case_from_str(&s.toml, "model.toml").expect("the model case is valid")
}

#[test]
fn rigid_model_scales_by_table_2() {
    let proto = case_from_str(&prototype("rigid", ""), "proto.toml").unwrap();
    check_similitude(&proto, &model_of(&proto), "rigid");
}

#[test]
fn lrb_model_scales_by_table_2() {
    let proto = case_from_str(&prototype("lrb", ""), "proto.toml").unwrap();
    check_similitude(&proto, &model_of(&proto), "lrb");
}

/// The elastic contact (Hertz springs, Kalker creep) scales too: its
/// default Hertz stiffness is written out, scaled by c_k.
#[test]
fn elastic_contact_model_scales_by_table_2() {
    let proto = case_from_str(&prototype("rigid", "contact = \"elastic\""), "proto.toml").unwrap();
    check_similitude(&proto, &model_of(&proto), "rigid, elastic contact");
    let given = case_from_str(
        &prototype(
            "lrb",
            "contact = \"elastic\"\n[case.solver.elastic]\nhertz_stiffness = 9e8\ngravitational_stiffness = 5e5",
        ),
        "proto.toml",
    )
    .unwrap();
    check_similitude(
        &given,
        &model_of(&given),
        "lrb, elastic contact, given springs",
    );
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vbcv-similitude-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An El Centro record (lateral, 0.1 g, peak on the span) under LRB
/// supports: the record is written next to the model case with its time
/// axis ×c_t and the same accelerations.
#[test]
fn earthquake_record_is_scaled() {
    let dir = temp_dir("quake");
    let extra = format!(
        "[case.seismic]\nrecord = \"{}/grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2\"\npga_g = 0.1\n",
        env!("CARGO_MANIFEST_DIR")
    );
    let proto_path = dir.join("proto.toml");
    std::fs::write(&proto_path, prototype("lrb", &extra)).unwrap();
    let proto = load_case(&proto_path).unwrap();
    let out = dir.join("model.toml");
    let written = write_scaled_case(&proto, SCALE, &out).unwrap();
    assert_eq!(written, vec![out.clone(), dir.join("model.record.txt")]);
    let model = load_case(&out).unwrap();
    check_similitude(&proto, &model, "lrb + El Centro");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_scales_are_refused() {
    let proto = case_from_str(&prototype("rigid", ""), "proto.toml").unwrap();
    for s in [0.0, -30.0, f64::NAN, f64::INFINITY] {
        let e = scale_case(&proto, s, "m").unwrap_err();
        match e {
            vbcv::VbcvError::Invalid { key, .. } => assert_eq!(key, "--scale"),
            other => panic!("{other}"),
        }
    }
}

#[test]
fn unscalable_excitations_are_refused_by_key() {
    for (extra, want) in [
        (
            "[case.track]\nirregularity = \"china-60kg-seamless\"\n",
            "case.track.irregularity",
        ),
        ("[case.wind]\nmean_speed = 20.0\n", "case.wind.mean_speed"),
        (
            "[case.seismic]\nrecord = \"synthetic\"\npga_g = 0.1\n",
            "case.seismic.record",
        ),
        (
            "[case.seismic]\nrecord = [\"synthetic\", \"synthetic\"]\npga_g = 0.1\n",
            "case.seismic.record",
        ),
        (
            "[case.track]\nirregularity = \"none\"\nprofile_csv = \"Cargo.toml\"\n",
            "case.track.profile_csv",
        ),
    ] {
        let proto = case_from_str(&prototype("rigid", extra), "proto.toml").unwrap();
        match scale_case(&proto, SCALE, "m").unwrap_err() {
            vbcv::VbcvError::Invalid { key, file, .. } => {
                assert_eq!(key, want);
                assert_eq!(file, PathBuf::from("proto.toml"));
            }
            other => panic!("{other}"),
        }
    }
    // Hunting (on by default) is a prescribed wheel motion too.
    let text = prototype("rigid", "").replace("enabled = false", "enabled = true");
    let proto = case_from_str(&text, "proto.toml").unwrap();
    match scale_case(&proto, SCALE, "m").unwrap_err() {
        vbcv::VbcvError::Invalid { key, value, .. } => {
            assert_eq!(key, "case.hunting.enabled");
            assert_eq!(value, "true");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn cli_writes_a_case_that_check_accepts() {
    let dir = temp_dir("cli");
    let out = dir.join("model.toml");
    let input = concat!(env!("CARGO_MANIFEST_DIR"), "/grids/reference_crossing.toml");
    let o = out.to_str().unwrap();
    let (code, text) = vbcv_text(&["similitude", input, "--scale", "30", "--out", o]);
    assert_eq!(code, 0, "{text}");
    let (code, text) = vbcv_text(&["check", o]);
    assert_eq!(code, 0, "{text}");
    // span 32.4 m / 30, speed 20 m/s / √30.
    assert!(text.contains("span 1.07999999"), "{text}");
    assert!(text.contains("3.6514837"), "{text}");
    for bad in ["0", "-2", "NaN"] {
        let (code, text) = vbcv_text(&["similitude", input, "--scale", bad, "--out", o]);
        assert_eq!(code, 2, "{text}");
        assert!(text.contains("--scale"), "{text}");
    }
    let (code, text) = vbcv_text(&["similitude", "--help"]);
    assert_eq!(code, 0);
    assert!(text.contains("vbcv similitude grids/reference_crossing.toml --scale 30"));
    std::fs::remove_dir_all(&dir).ok();
}
