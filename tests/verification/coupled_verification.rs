//! Verification of the coupled stepper (docs/DESIGN.md §8): moving force against
//! Frýba's series solution, sprung mass against an independent modal
//! reference integrated by adaptive Runge–Kutta, Newmark against exact SDOF
//! responses, statics and convergence.

use crate::support::references as refs;
use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::response::HistoryRecorder;
use vbcv::run::{RunOptions, setup_run, simulate};
use vbcv::solver::coupled::{Calm, RunStatus, SmoothTrack};

const L: f64 = 25.0;
const EI: f64 = 8.535e10;
const MPL: f64 = 2303.0;

fn beam_toml(xi: f64, vehicle: &str, solver: &str) -> String {
    format!(
        r#"
        [case.bridge]
        model = "beam"
        span = {L}
        EI = {EI}
        mass_per_length = {MPL}
        elements = 20
        damping_ratio = {xi}
        [[case.vehicles]]
        {vehicle}
        [case.solver]
        approach_transition_m = 0.0
        {solver}
        "#
    )
}

/// Run a case and return (t, mid-span deflection downward, body
/// acceleration downward).
fn run(toml: &str, residual: bool) -> Vec<(f64, f64, f64)> {
    crate::support::cases::smooth_history(toml, residual)
        .iter()
        .map(|s| {
            (
                s.t,
                -s.midspan_vert_disp[0],
                -s.body_vert_acc.first().copied().unwrap_or(f64::NAN),
            )
        })
        .collect()
}

fn peak(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn moving_force_matches_fryba_undamped_and_damped() {
    let f1 = refs::beam_natural_frequency(L, EI, MPL, 1);
    let force = 1.0e5;
    for xi in [0.0, 0.02] {
        for alpha in [0.05, 0.1, 0.2, 0.3, 0.5] {
            let v = refs::fryba_speed_for_alpha(L, EI, MPL, alpha);
            let t_end = 2.0 * L / v;
            let dt = 1.0 / (f1 * 400.0);
            let toml = beam_toml(
                xi,
                &format!("model = \"moving-force\"\nforce = {force}\nspeed = {v}"),
                &format!("dt = {dt}\nduration = {t_end}\nmodes = 20"),
            );
            let hist = run(&toml, true);
            let reference: Vec<f64> = hist
                .iter()
                .map(|&(t, _, _)| {
                    refs::fryba_moving_force(L, EI, MPL, xi, force, v, L / 2.0, t, 40)
                })
                .collect();
            let p_ref = peak(reference.iter().copied());
            let p_sim = peak(hist.iter().map(|h| h.1));
            let rms = (hist
                .iter()
                .zip(&reference)
                .map(|(h, r)| (h.1 - r).powi(2))
                .sum::<f64>()
                / hist.len() as f64)
                .sqrt();
            println!(
                "ξ = {xi}, α = {alpha}: peak {p_sim:.6e} vs {p_ref:.6e} ({:+.3} %), RMS diff {:.3} % of peak",
                100.0 * (p_sim / p_ref - 1.0),
                100.0 * rms / p_ref
            );
            // Measured: peak ≤ 1.2e-4, RMS ≤ 2.5e-4 of the peak (the damped
            // runs; the undamped ones agree to 1e-5).
            assert!(
                (p_sim / p_ref - 1.0).abs() < 5e-4,
                "peak: α = {alpha}, ξ = {xi}"
            );
            assert!(rms < 1e-3 * p_ref, "RMS: α = {alpha}, ξ = {xi}");
        }
    }
}

fn sprung_case(speed: f64, k: f64, c: f64, mass: f64, modes: usize) -> refs::SprungMassCase {
    refs::SprungMassCase {
        span: L,
        ei: EI,
        mass_per_length: MPL,
        damping_ratio: 0.0,
        body_mass: mass,
        stiffness: k,
        damping: c,
        speed,
        gravity: 9.80665,
        n_modes: modes,
    }
}

fn compare_sprung(speed: f64, k: f64, c: f64, mass: f64) {
    let t_end = L / speed;
    let f1 = refs::beam_natural_frequency(L, EI, MPL, 1);
    let dt = 1.0 / (f1 * 400.0);
    let toml = beam_toml(
        0.0,
        &format!(
            "model = \"sprung-mass\"\nmass = {mass}\nstiffness = {k}\ndamping = {c}\nspeed = {speed}"
        ),
        &format!("dt = {dt}\nduration = {t_end}\nmodes = 20"),
    );
    let hist = run(&toml, true);
    let r = refs::sprung_mass_history(&sprung_case(speed, k, c, mass, 10), t_end, dt);
    let n = hist.len().min(r.len());
    let pd = peak(r[..n].iter().map(|s| s.midspan_deflection));
    let pa = peak(r[..n].iter().map(|s| s.body_acceleration));
    let ed = peak((0..n).map(|i| hist[i].1 - r[i].midspan_deflection));
    let ea = peak((0..n).map(|i| hist[i].2 - r[i].body_acceleration));
    println!(
        "v = {speed}: deflection peak {:.4e} (ref {pd:.4e}), max diff {:.2} % of peak; body acc peak {:.4e} (ref {pa:.4e}), max diff {:.2} % of peak",
        peak(hist[..n].iter().map(|h| h.1)),
        100.0 * ed / pd,
        peak(hist[..n].iter().map(|h| h.2)),
        100.0 * ea / pa
    );
    // Measured: deflection 0.02 %, body acceleration ≤ 0.08 % of the peak.
    assert!(ed < 1e-3 * pd, "deflection");
    assert!(ea < 3e-3 * pa, "acceleration");
}

#[test]
fn sprung_mass_matches_the_runge_kutta_modal_reference() {
    // The classic benchmark: M = 5750 kg, k = 1595 kN/m at 100 km/h.
    compare_sprung(100.0 / 3.6, 1595e3, 0.0, 5750.0);
    // A case of our own: a heavier, damped, softer vehicle at 40 m/s that
    // bounces near the beam's first mode.
    compare_sprung(40.0, 4.0e6, 2.0e4, 20_000.0);
}

#[test]
fn newmark_matches_exact_sdof_responses() {
    use vbcv::solver::newmark::Newmark;
    let (omega, zeta, mass) = (2.0 * std::f64::consts::PI * 1.5, 0.03, 10.0);
    let (k, c) = (mass * omega * omega, 2.0 * zeta * omega * mass);
    for (f0, wf) in [(0.0, 0.0), (50.0, 0.7 * omega), (50.0, omega)] {
        let (u0, v0) = if f0 == 0.0 { (0.01, -0.02) } else { (0.0, 0.0) };
        let dt = 2.0 * std::f64::consts::PI / omega / 400.0;
        let nm = Newmark::new(dt, 0.5, 0.25);
        let (mut u, mut v) = (u0, v0);
        let mut a = (0.0 - c * v - k * u) / mass;
        let mut max_err: f64 = 0.0;
        let mut max_u: f64 = 0.0;
        for n in 1..=4000 {
            let t = n as f64 * dt;
            let f = f0 * (wf * t).sin();
            let (hm, hc) = nm.history(u, v, a);
            let un = (f + mass * hm + c * hc) / (nm.a0 * mass + nm.a1 * c + k);
            let (vn, an) = nm.correct(un, u, v, a);
            (u, v, a) = (un, vn, an);
            let exact = if f0 == 0.0 {
                refs::sdof_free(omega, zeta, u0, v0, t).0
            } else {
                refs::sdof_harmonic(omega, zeta, mass, f0, wf, 0.0, 0.0, t).0
            };
            max_err = max_err.max((u - exact).abs());
            max_u = max_u.max(exact.abs());
        }
        println!(
            "f0 = {f0}, ω_f/ω = {:.2}: max error {:.3e} of peak",
            wf / omega,
            max_err / max_u
        );
        // Average acceleration: period error (ωΔt)²/12 ≈ 2e-5 per cycle,
        // accumulating over 10 cycles; measured ≤ 4.4e-4 of the peak.
        assert!(max_err < 1.2e-3 * max_u);
    }
    // The period elongation formula.
    let e = vbcv::solver::newmark::period_elongation(1.0, 0.3);
    let r = refs::newmark_average_acceleration_period_error(0.3) - 1.0;
    assert!((e - r).abs() < 1e-12);
}

#[test]
fn parked_vehicle_loads_sum_to_its_weight_and_a_stopping_vehicle_settles_to_static() {
    // Container vehicle on the default act-truss that brakes to a stop at
    // mid-span: the run ends at rest, at the static deflection.
    let toml = r#"
        [case.bridge]
        model = "act-truss"
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 4.0
        entry_position = -8.0
        line = 1
        stop_position = 16.2
        deceleration = 1.0
        [case.solver]
        dt = 0.002
        duration = 30.0
        max_frequency_hz = 30.0
    "#;
    let case = case_from_str(toml, "stop.toml").expect("valid");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let mut rec = HistoryRecorder::default();
    assert_eq!(
        simulate(&bridge, &setup, &SmoothTrack, &Calm, None, &mut rec),
        RunStatus::Ok
    );
    let last = rec.steps.last().expect("steps");
    let weight = 54_500.0 * 9.80665;
    let sum: f64 = last.contact.iter().map(|c| c.1 + c.2).sum();
    println!("wheel loads at rest: {sum:.6} N vs weight {weight:.6} N");
    assert!((sum - weight).abs() < 1e-9 * weight, "{sum} vs {weight}");
    // Static deflection of the same axle loads by the direct FE solve.
    use vbcv::model::fe::RailSide;
    use vbcv::reduction::statics::{RailPointLoad, rail_load_vector, solve_static};
    let p = vbcv::model::vehicle::ContainerVehicleParams::default();
    let loads: Vec<RailPointLoad> = p
        .axle_offsets()
        .iter()
        .flat_map(|&o| {
            [RailSide::Left, RailSide::Right].map(|side| RailPointLoad {
                line: 1,
                side,
                x: 16.2 + o,
                vertical: p.axle_load(9.80665) / 2.0,
                lateral: 0.0,
            })
        })
        .collect();
    let f = rail_load_vector(&bridge.model, &bridge.assembled, &loads).expect("on");
    let st = solve_static(&bridge.model, &bridge.assembled, &f).expect("static");
    let dyn_end = last.midspan_vert_disp[0];
    println!(
        "settled {dyn_end:.6e} m vs static {:.6e} m",
        st.midspan_vert_disp_m[0]
    );
    // Measured: 1.2e-4 of the static deflection.
    assert!((dyn_end - st.midspan_vert_disp_m[0]).abs() < 5e-4 * st.midspan_vert_disp_m[0].abs());
}

#[test]
fn results_converge_with_dt_and_residual_flexibility_reduces_the_modes_needed() {
    // Sprung mass at 100 km/h, peak mid-span deflection.
    let v = 100.0 / 3.6;
    let base = |dt: f64, modes: usize| {
        beam_toml(
            0.0,
            &format!("model = \"sprung-mass\"\nmass = 5750\nstiffness = 1595e3\nspeed = {v}"),
            &format!("dt = {dt}\nduration = {}\nmodes = {modes}", L / v),
        )
    };
    let pk = |toml: &str, residual: bool| peak(run(toml, residual).iter().map(|h| h.1));
    let (p1, p2, p3) = (
        pk(&base(1e-3, 6), true),
        pk(&base(5e-4, 6), true),
        pk(&base(2.5e-4, 6), true),
    );
    println!("dt convergence: {p1:.6e}, {p2:.6e}, {p3:.6e}");
    assert!((p2 - p3).abs() < (p1 - p2).abs() + 1e-15 && (p2 - p3).abs() < 1e-3 * p3);
    // Modes: with residual flexibility, 2 modes (one vertical) reach what
    // 12 modes give, far closer than without it.
    let exact = pk(&base(2e-4, 12), true);
    let with = pk(&base(2e-4, 2), true);
    let without = pk(&base(2e-4, 2), false);
    println!("2 modes: with residual {with:.6e}, without {without:.6e}, 12 modes {exact:.6e}");
    assert!((with - exact).abs() < 0.5 * (without - exact).abs());
    // Measured: 3.5e-5 of the 12-mode peak.
    assert!((with - exact).abs() < 2e-4 * exact);
}

/// `output_every` thins the history only: the maxima see every step.
#[test]
fn envelope_sees_every_step_whatever_output_every() {
    let toml = |every: usize| {
        beam_toml(
            0.02,
            "model = \"sprung-mass\"\nmass = 5750\nstiffness = 1595e3\ndamping = 2e3\nspeed = 20.0",
            &format!("dt = 0.001\nmodes = 6\noutput_every = {every}"),
        )
    };
    let go = |every: usize| {
        let case = case_from_str(&toml(every), "t.toml").expect("valid case");
        let bridge = prepare_bridge(&case.bridge).expect("bridge");
        let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
        let inputs = vbcv::run::RunInputs::draw(
            &case,
            &bridge,
            &setup,
            vbcv::excitation::seeding::SampleKey::single(1, 0),
        )
        .expect("inputs");
        vbcv::run::execute(&case, &bridge, &setup, &inputs, true).expect("runs")
    };
    let (all, thinned) = (go(1), go(7));
    // Bit for bit (the kinematic contact's wheel–rail indicators are NaN,
    // not computed, and NaN ≠ NaN).
    assert_eq!(
        all.envelope.values().map(f64::to_bits),
        thinned.envelope.values().map(f64::to_bits)
    );
    assert_eq!(thinned.history.len(), all.history.len().div_ceil(7));
    assert!(
        thinned
            .history
            .iter()
            .zip(all.history.iter().step_by(7))
            .all(|(a, b)| a.t == b.t)
    );
}
