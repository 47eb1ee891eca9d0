//! The elastic wheel–rail contact (docs/DESIGN.md §3.3, beyond the paper's
//! kinematic Eq. 3): linearised Hertz springs vertically, Kalker creep and
//! gravitational stiffness laterally. Checked against closed forms (the
//! static Hertz compression, springs in series) and an independent
//! adaptive Runge–Kutta reference, and against the kinematic contact in
//! the stiff limit.

use crate::support::references as refs;
use vbcv::excitation::seeding::SampleKey;
use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::response::HistoryRecorder;
use vbcv::run::{RunInputs, RunOptions, execute, setup_run, simulate};
use vbcv::solver::coupled::{Calm, RunStatus, SmoothTrack, StepOutput};

const L: f64 = 25.0;
const EI: f64 = 8.535e10;
const MPL: f64 = 2303.0;
const G: f64 = 9.80665;

fn peak(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, |m, x| m.max(x.abs()))
}

fn history(toml: &str) -> Vec<StepOutput> {
    let case = case_from_str(toml, "t.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let mut rec = HistoryRecorder::default();
    let status = simulate(&bridge, &setup, &SmoothTrack, &Calm, None, &mut rec);
    assert_eq!(status, RunStatus::Ok);
    rec.steps
}

/// A massless wheel between the suspension spring k and the two wheels'
/// Hertz springs 2k_H is a spring k k_eq-in-series: the elastic sprung
/// mass must equal the kinematic one with k_eq = 2k_H k / (k + 2k_H), and
/// both the independent DOPRI5 modal reference with k_eq.
#[test]
fn massless_wheel_on_hertz_springs_is_a_spring_in_series() {
    let (mass, k, kh, v) = (5750.0, 1595e3, 2.0e6, 100.0 / 3.6);
    let keq = 2.0 * kh * k / (k + 2.0 * kh);
    let f1 = refs::beam_natural_frequency(L, EI, MPL, 1);
    let dt = 1.0 / (f1 * 400.0);
    let t_end = L / v;
    let toml = |stiffness: f64, contact: &str| {
        format!(
            r#"
            [case.bridge]
            model = "beam"
            span = {L}
            EI = {EI}
            mass_per_length = {MPL}
            elements = 20
            damping_ratio = 0.0
            [[case.vehicles]]
            model = "sprung-mass"
            mass = {mass}
            stiffness = {stiffness}
            damping = 0.0
            speed = {v}
            [case.solver]
            approach_transition_m = 0.0
            dt = {dt}
            duration = {t_end}
            modes = 10
            contact = "{contact}"
            [case.solver.elastic]
            hertz_stiffness = {kh}
            "#
        )
    };
    let elastic = history(&toml(k, "elastic"));
    let series = history(&toml(keq, "kinematic"));
    let reference = refs::sprung_mass_history(
        &refs::SprungMassCase {
            span: L,
            ei: EI,
            mass_per_length: MPL,
            damping_ratio: 0.0,
            body_mass: mass,
            stiffness: keq,
            damping: 0.0,
            speed: v,
            gravity: G,
            n_modes: 10,
        },
        t_end,
        dt,
    );
    let n = elastic.len().min(series.len()).min(reference.len());
    let pd = peak(series[..n].iter().map(|s| s.midspan_vert_disp[0]));
    let pa = peak(series[..n].iter().map(|s| s.body_vert_acc[0]));
    let dd = peak((0..n).map(|i| elastic[i].midspan_vert_disp[0] - series[i].midspan_vert_disp[0]));
    let da = peak((0..n).map(|i| elastic[i].body_vert_acc[0] - series[i].body_vert_acc[0]));
    let rd =
        peak((0..n).map(|i| -elastic[i].midspan_vert_disp[0] - reference[i].midspan_deflection));
    let ra = peak((0..n).map(|i| -elastic[i].body_vert_acc[0] - reference[i].body_acceleration));
    println!(
        "elastic vs series spring: deflection {:.2e}, body acc {:.2e} of peak; vs DOPRI5: {:.2e}, {:.2e}",
        dd / pd,
        da / pa,
        rd / pd,
        ra / pa
    );
    assert!(dd < 1e-6 * pd && da < 1e-6 * pa, "series spring");
    assert!(rd < 0.02 * pd && ra < 0.02 * pa, "DOPRI5 reference");
    // The series spring is soft enough here to matter: k_eq = 0.71 k.
    let stiff = history(&toml(k, "kinematic"));
    let diff = peak((0..n).map(|i| stiff[i].body_vert_acc[0] - series[i].body_vert_acc[0]));
    assert!(diff > 0.05 * pa, "the test would not see a missing spring");
}

fn truss_case(contact: &str, elastic: &str, entry: f64, speed: f64, extra: &str) -> String {
    format!(
        r#"
        [case]
        seed = 3
        [case.bridge]
        model = "act-truss"
        [[case.vehicles]]
        model = "container-vehicle"
        speed = {speed}
        entry_position = {entry}
        line = 1
        [case.hunting]
        enabled = false
        [case.solver]
        max_frequency_hz = 20.0
        contact = "{contact}"
        {extra}
        [case.solver.elastic]
        {elastic}
        "#
    )
}

fn run_truss(toml: &str) -> vbcv::run::RunResult {
    let case = case_from_str(toml, "t.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let inputs = RunInputs::draw(&case, &bridge, &setup, SampleKey::single(3, 0)).expect("inputs");
    let r = execute(&case, &bridge, &setup, &inputs, true).expect("runs");
    assert_eq!(r.status, RunStatus::Ok);
    r
}

/// At rest the Hertz springs carry the weight: the wheel loads sum to it,
/// and the bridge deflects as with the kinematic contact up to the small
/// change the series springs make to how the four wheelsets of the
/// (statically indeterminate) vehicle share the load. Displacements are
/// from static equilibrium, so the static compression P/(2k_H) itself is
/// in the reference state, not in the indicators.
#[test]
fn static_state_carries_the_weight_on_the_hertz_springs() {
    let kh = 1.2e9;
    let extra = "dt = 0.001\nduration = 0.002";
    let el = format!("hertz_stiffness = {kh}");
    let mid = 16.2;
    let e = run_truss(&truss_case("elastic", &el, mid, 1.0, extra));
    let k = run_truss(&truss_case("kinematic", &el, mid, 1.0, extra));
    let (e0, k0) = (&e.history[0], &k.history[0]);
    let p = vbcv::model::vehicle::ContainerVehicleParams::default();
    let weight = p.total_mass() * G;
    let dd = (e0.midspan_vert_disp[0] - k0.midspan_vert_disp[0]).abs();
    let loads: f64 = e0.contact.iter().map(|c| c.1 + c.2).sum();
    println!(
        "mid-span {:.6e} vs {:.6e}; loads {loads:.6e} of {weight:.6e}; wheel–rail {:.3e} m",
        e0.midspan_vert_disp[0], k0.midspan_vert_disp[0], e0.wheel_rail_vert
    );
    assert!((loads - weight).abs() < 1e-9 * weight);
    assert!(dd < 1e-4 * k0.midspan_vert_disp[0].abs());
    // Any static relative displacement is only the redistribution's
    // compression, far below the full P/(2k_H) = 56 µm.
    assert!(e0.wheel_rail_vert < 0.05 * weight / 4.0 / (2.0 * kh));
}

/// Stiff contact springs and creep tend to the kinematic contact. The
/// realistic ones (the defaults: Hertz linearised at the static wheel
/// load, f₂₂ = 10 MN) let the wheelsets vibrate on the rails, at about
/// 200 Hz; on a track-only case the wheel unloading ΔP/P is then close to
/// the kinematic contact's, and converges as dt halves. (The stiff case's own ΔP/P is not asserted: its 6 kHz contact
/// vibration is far beyond any step used here.)
#[test]
fn stiff_contact_tends_to_the_kinematic_one_and_real_contact_unloads_wheels() {
    let track = "[case.track]\nirregularity = \"china-60kg-seamless\"";
    let at = |dt: f64| format!("dt = {dt}\n{track}");
    let kin = run_truss(&truss_case("kinematic", "", -6.0, 8.0, &at(1e-3)));
    let stiff = run_truss(&truss_case(
        "elastic",
        "hertz_stiffness = 1.2e12\nlateral_creep_coefficient = 1.0e11\ngravitational_stiffness = 1.0e11",
        -6.0,
        8.0,
        &at(1e-3),
    ));
    let (a, b) = (&kin.envelope, &stiff.envelope);
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
    println!(
        "stiff limit: bridge defl {:.4e} / {:.4e}; vehicle vert acc {:.4e} / {:.4e}; lat acc {:.4e} / {:.4e}",
        a.bridge_vert_deflection_m,
        b.bridge_vert_deflection_m,
        a.vehicle_vert_acc_mps2,
        b.vehicle_vert_acc_mps2,
        a.vehicle_lat_acc_mps2,
        b.vehicle_lat_acc_mps2,
    );
    assert!(rel(b.bridge_vert_deflection_m, a.bridge_vert_deflection_m) < 1e-3);
    assert!(rel(b.vehicle_vert_acc_mps2, a.vehicle_vert_acc_mps2) < 0.02);
    assert!(rel(b.vehicle_lat_acc_mps2, a.vehicle_lat_acc_mps2) < 0.02);
    let kin_fine = run_truss(&truss_case("kinematic", "", -6.0, 8.0, &at(2e-4)));
    let real = run_truss(&truss_case("elastic", "", -6.0, 8.0, &at(2e-4)));
    let real_fine = run_truss(&truss_case("elastic", "", -6.0, 8.0, &at(1e-4)));
    let (k, r, rf) = (
        kin_fine.envelope.wheel_load_reduction,
        real.envelope.wheel_load_reduction,
        real_fine.envelope.wheel_load_reduction,
    );
    println!("ΔP/P: kinematic {k:.4}, elastic {r:.4} (dt 0.2 ms), {rf:.4} (dt 0.1 ms)");
    // On this track-only case at 8 m/s the wheelsets' contact vibration
    // adds little to the wheel unloading (0.0916 against 0.0909). The
    // 2.4 × once measured here (0.222) came from the linearly interpolated
    // profile's kinks at v/Δx = 160 Hz, beside the 203 Hz contact
    // frequency; the profile is now a cubic at the wheels
    // (docs/DESIGN.md §3.3).
    assert!(rel(r, k) < 0.05, "close to the kinematic one: {r} vs {k}");
    assert!(rel(r, rf) < 0.01, "converged in dt: {r} vs {rf}");
}

#[test]
fn elastic_contact_refuses_braking_and_bad_parameters() {
    let err = |toml: &str| {
        let case = match case_from_str(toml, "t.toml") {
            Ok(c) => c,
            Err(e) => return e.to_string(),
        };
        let bridge = prepare_bridge(&case.bridge).expect("bridge");
        match setup_run(&case, &bridge, RunOptions::default()) {
            Ok(_) => String::from("accepted"),
            Err(e) => e.to_string(),
        }
    };
    let braking = truss_case("elastic", "", -6.0, 8.0, "")
        .replace("line = 1", "line = 1\nstop_position = 16.2");
    let e = err(&braking);
    assert!(e.contains("stop_position") && e.contains("t.toml"), "{e}");
    for (key, value) in [
        ("hertz_stiffness", "-1.0"),
        ("lateral_creep_coefficient", "0.0"),
        ("contact_angle_parameter", "nan"),
        ("flange_clearance", "0.0"),
        ("flange_clearance", "inf"),
        ("flange_stiffness", "-1.0"),
        ("flange_stiffness", "nan"),
    ] {
        let e = err(&truss_case(
            "elastic",
            &format!("{key} = {value}"),
            -6.0,
            8.0,
            "",
        ));
        assert!(
            e.contains(&format!("case.solver.elastic.{key}")),
            "{key}: {e}"
        );
    }
    let e = err(&truss_case(
        "elastic",
        "hertz_stifness = 1e9",
        -6.0,
        8.0,
        "",
    ));
    assert!(e.contains("hertz_stifness"), "unknown key: {e}");
}
