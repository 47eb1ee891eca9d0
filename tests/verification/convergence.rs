//! The discretisation probe (docs/DESIGN.md §7.1) on a deliberately
//! under-resolved case (it must flag it) and on a resolved one, and in a
//! sweep (probed cells, warning, manifest); and the elastic wheel–rail
//! contact at the sweeps' step against the same contact at dt = 0.1 ms
//! (docs/DESIGN.md §3.3).

use vbcv::convergence::{ConvergenceReport, probe_case, relative_change};
use vbcv::excitation::seeding::SampleKey;
use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::safety::INDICATORS;

/// The act-truss on LRBs, two container vehicles at 12 m/s, track
/// irregularity, hunting and turbulent wind; `solver` is the
/// `[case.solver]` body.
fn truss_case(solver: &str) -> String {
    format!(
        r#"
        [case]
        name = "probe"
        seed = 7
        [case.bridge]
        model = "act-truss"
        support = "lrb"
        # The probe's own test: the bearing model it was measured with.
        # Bilinear bearings (the default) move the bridge's vertical
        # acceleration by 10 % when this case's 20 Hz cut-off is doubled.
        [case.bridge.lrb]
        model = "equivalent-linear"
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 12.0
        entry_position = -10.0
        line = 1
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 12.0
        entry_position = -10.0
        line = 2
        [case.track]
        irregularity = "china-60kg-seamless"
        [case.wind]
        mean_speed = 30.0
        pre_run = 60.0
        [case.solver]
        {solver}
        "#
    )
}

/// The elastic contact at dt = 1 ms with modes to 20 Hz, and the El
/// Centro record at 0.15 g, peak on the span: every excitation acts.
const SEISMIC_ELASTIC_1MS: &str = r#"
max_frequency_hz = 20.0
dt = 0.001
contact = "elastic"
[case.seismic]
record = "grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2"
pga_g = 0.15
onset = "peak-on-span"
"#;

fn probe(text: &str) -> ConvergenceReport {
    let case = case_from_str(text, "probe.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    probe_case(&case, &bridge, None, SampleKey::single(case.seed, 0)).expect("probe")
}

fn index(name: &str) -> usize {
    INDICATORS
        .iter()
        .position(|n| *n == name)
        .expect("indicator")
}

#[test]
fn the_probe_flags_an_under_resolved_case_and_passes_a_resolved_one() {
    // Under-resolved: modes to 8 Hz (the truss's first few) at dt = 5 ms.
    let coarse = probe(&truss_case("max_frequency_hz = 8.0\ndt = 0.005"));
    println!("{}", coarse.table());
    assert!(coarse.runs.iter().all(|r| r.failure.is_empty()));
    assert!(coarse.runs[1].modes > coarse.runs[0].modes);
    assert_eq!(coarse.runs[2].dt, 0.0025);
    let ch = coarse.changes();
    let acc = index("bridge_lat_acc_mps2");
    assert!(
        ch[acc][0] > 0.1,
        "doubling an 8 Hz cut-off changes the bridge's lateral acceleration: {}",
        ch[acc][0]
    );
    assert!(!coarse.exceedances(0.02).is_empty());
    assert!(coarse.worst() > 0.1);
    // The changes are those of the printed values.
    let b = coarse.runs[0].values[acc];
    assert_eq!(ch[acc][0], relative_change(b, coarse.runs[1].values[acc]));
    // Resolved: every excitation, the elastic contact at 1 ms with modes
    // to 20 Hz; every indicator moves by under 2 % (1.4 % measured) when
    // either is refined.
    let fine = probe(&truss_case(SEISMIC_ELASTIC_1MS));
    println!("{}", fine.table());
    assert!(fine.runs.iter().all(|r| r.failure.is_empty()));
    assert!(
        fine.exceedances(0.02).is_empty(),
        "{:?}",
        fine.exceedances(0.02)
    );
    // Every indicator is computed with the elastic contact.
    assert!(fine.runs[0].values.iter().all(|v| v.is_finite()));
}

/// The envelope of sample 0 of a case.
fn envelope(text: &str) -> vbcv::response::Envelope {
    use vbcv::run::{RunInputs, RunOptions, execute, setup_run};
    let case = case_from_str(text, "contact.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let inputs =
        RunInputs::draw(&case, &bridge, &setup, SampleKey::single(case.seed, 0)).expect("draw");
    let r = execute(&case, &bridge, &setup, &inputs, false).expect("run");
    assert_eq!(r.status, vbcv::solver::coupled::RunStatus::Ok);
    r.envelope
}

/// Every excitation (track, hunting, wind, El Centro) on the LRB truss at
/// 12 m/s with modes to 20 Hz, the contact and dt given.
fn every_excitation(contact: &str, dt: f64) -> String {
    truss_case(&format!(
        "max_frequency_hz = 20.0\ndt = {dt}\ncontact = \"{contact}\"\n{}",
        &SEISMIC_ELASTIC_1MS[SEISMIC_ELASTIC_1MS.find("[case.seismic]").expect("seismic")..]
    ))
}

/// The elastic contact at the sweeps' step (docs/DESIGN.md §3.3): its
/// wheelsets' ~200 Hz vibration on the Hertz springs is not resolved at
/// 1–2 ms, but nothing excites it (modes to 20 Hz, track to 12 Hz), and
/// Newmark's rule reproduces the forced response below it at any step.
/// Against the same contact at dt = 0.1 ms on a case with every
/// excitation, the wheel–rail displacements, ΔP/P and Q/P agree within
/// 2 % at 1 ms (measured: Q/P 0.22 %, ΔP/P 0.003 %, the displacements
/// 0.14 % and 0.03 %), and the error falls as dt does (Q/P 0.70 → 0.22 →
/// 0.05 % over 2 → 0.5 ms, about second order).
#[test]
fn elastic_contact_at_the_sweep_step_matches_dt_0_1_ms() {
    let reference = envelope(&every_excitation("elastic", 1e-4));
    let pick = |e: &vbcv::response::Envelope| {
        [
            e.wheel_rail_vert_rel_disp_m,
            e.wheel_rail_lat_rel_disp_m,
            e.wheel_load_reduction,
            e.derailment_coefficient,
        ]
    };
    let r = pick(&reference);
    let mut worst = Vec::new();
    for dt in [2e-3, 1e-3, 5e-4] {
        let v = pick(&envelope(&every_excitation("elastic", dt)));
        let err: Vec<f64> = v
            .iter()
            .zip(&r)
            .map(|(a, b)| relative_change(*b, *a))
            .collect();
        println!(
            "dt = {dt:.1e}: wheel–rail vert {:.3} %, lat {:.3} %, ΔP/P {:.3} %, Q/P {:.3} %",
            100.0 * err[0],
            100.0 * err[1],
            100.0 * err[2],
            100.0 * err[3]
        );
        worst.push(err.iter().fold(0.0_f64, |m, &e| m.max(e)));
    }
    println!(
        "largest error 2 → 1 → 0.5 ms: {:?}; observed order {:.2} over 2 → 0.5 ms",
        worst,
        (worst[0] / worst[2]).log2() / 2.0
    );
    assert!(worst[1] < 0.02, "within 2 % at 1 ms: {}", worst[1]);
    assert!(worst[2] < worst[0] / 2.0, "converges in dt: {worst:?}");
    // The indicators are responses: finite, and the kinematic contact's
    // prescribed relative displacements are not computed.
    assert!(r.iter().all(|v| v.is_finite() && *v > 0.0));
    let kin = envelope(&every_excitation("kinematic", 1e-3));
    assert!(kin.wheel_rail_vert_rel_disp_m.is_nan() && kin.wheel_rail_lat_rel_disp_m.is_nan());
    assert!(kin.geometric_derailment_utilisation.is_nan());
    assert!(kin.wheel_load_reduction.is_finite() && kin.derailment_coefficient.is_finite());
}

/// With the elastic contact the wheel–rail relative displacements, ΔP/P
/// and Q/P respond to wind, support and speed (with the kinematic one the
/// displacements were the prescribed input, identical for LRB and rigid
/// and at every wind speed). Checked without the flange, whose dead band
/// caps the lateral drift near the clearance and so shrinks the support's
/// share (with it: support 0.5 %, ΔP/P 1.5 %); the flange itself is
/// checked in `flange.rs`, and here it lowers the lateral displacement.
#[test]
fn elastic_wheel_rail_indicators_respond_to_wind_support_and_speed() {
    let flanged = every_excitation("elastic", 1e-3);
    let base = format!("{flanged}\n[case.solver.elastic]\nflange_stiffness = 0.0\n");
    let cases = [
        ("base", base.clone()),
        (
            "calm",
            base.replace("mean_speed = 30.0", "mean_speed = 5.0"),
        ),
        (
            "rigid",
            base.replace("support = \"lrb\"", "support = \"rigid\""),
        ),
        ("8 m/s", base.replace("speed = 12.0", "speed = 8.0")),
    ];
    let e: Vec<_> = cases.iter().map(|(_, t)| envelope(t)).collect();
    for ((name, _), e) in cases.iter().zip(&e) {
        println!(
            "{name}: wheel–rail vert {:.4e} lat {:.4e}, ΔP/P {:.4}, Q/P {:.4}",
            e.wheel_rail_vert_rel_disp_m,
            e.wheel_rail_lat_rel_disp_m,
            e.wheel_load_reduction,
            e.derailment_coefficient
        );
    }
    for (i, (name, _)) in cases.iter().enumerate().skip(1) {
        let lat = relative_change(
            e[0].wheel_rail_lat_rel_disp_m,
            e[i].wheel_rail_lat_rel_disp_m,
        );
        let dp = relative_change(e[0].wheel_load_reduction, e[i].wheel_load_reduction);
        let q = relative_change(e[0].derailment_coefficient, e[i].derailment_coefficient);
        println!("{name}: changes lateral {lat:.4}, ΔP/P {dp:.4}, Q/P {q:.4}");
        assert!(dp > 0.02 && q > 0.02, "{name}: ΔP/P {dp}, Q/P {q}");
        // The lateral displacement follows the lateral loads: wind (43 %
        // measured) and support (2.4 %); the speed moves it by 0.3 % only.
        if i < 3 {
            assert!(lat > 0.01, "{name}: lateral {lat}");
        }
    }
    let with_flange = envelope(&flanged);
    println!(
        "with the flange: lateral {:.4e} (without {:.4e})",
        with_flange.wheel_rail_lat_rel_disp_m, e[0].wheel_rail_lat_rel_disp_m
    );
    assert!(with_flange.wheel_rail_lat_rel_disp_m < 0.9 * e[0].wheel_rail_lat_rel_disp_m);
}
