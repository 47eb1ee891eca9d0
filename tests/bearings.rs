//! Bilinear hysteretic lead rubber bearings in the coupled stepper
//! (docs/DESIGN.md §3.1, §5, §8): a mass on one bearing against an
//! independent event-located Runge–Kutta integrator, with the stepper's
//! order of convergence; the two linear limits of the law on the whole
//! act-truss against the linear solver.

#[path = "support/bilinear_reference.rs"]
mod bilinear_reference;

use bilinear_reference::{Oscillator, Reference};
use vbcv::excitation::seismic::read_at2;
use vbcv::model::assembly::assemble;
use vbcv::model::bearing::LrbParams;
use vbcv::model::fe::{
    BearingLink, DampingAnchor, Element, ElementKind, FeModel, LumpedMass, Support,
};
use vbcv::reduction::modal::{ModeRequest, modal_analysis};
use vbcv::response::HistoryRecorder;
use vbcv::solver::coupled::{
    ApproachJoint, CoupledProblem, CoupledStepper, EnvironmentInput, RunStatus, SmoothTrack,
    StepOutput, bridge_modal,
};
use vbcv::solver::newmark::Newmark;

const G: f64 = 9.80665;

/// Lateral ground acceleration as a function of time.
struct Ground<'a>(&'a dyn Fn(f64) -> f64);

impl EnvironmentInput for Ground<'_> {
    fn ground_acceleration(&self, t: f64) -> [f64; 2] {
        [0.0, (self.0)(t)]
    }
    fn add_bridge_modal_force(&self, _: f64, _: &mut [f64]) {}
    fn add_vehicle_force(&self, _: usize, _: f64, _: f64, _: f64, _: &mut [f64]) {}
}

/// A mass m on one bilinear bearing, free only laterally (z), through the
/// coupled stepper (one mode, no vehicle).
fn stepper_sdof(
    p: &LrbParams,
    mass: f64,
    ag: &dyn Fn(f64) -> f64,
    dt: f64,
    t_end: f64,
) -> Vec<StepOutput> {
    let mut m = FeModel {
        span: 1.0,
        damping_ratio: 0.0,
        damping_anchor: DampingAnchor::Frequencies([1.0, 2.0]),
        ..FeModel::default()
    };
    let ground = m.add_node([0.0, 0.0, 0.0]);
    let top = m.add_node([0.0, 0.0, 0.0]);
    m.supports.push(Support {
        node: ground,
        fixed: [true; 6],
    });
    m.supports.push(Support {
        node: top,
        fixed: [true, true, false, true, true, true],
    });
    let k = p.linear_horizontal_stiffness();
    m.elements.push(Element {
        nodes: [ground, top],
        kind: ElementKind::Link {
            stiffness: [k, p.vertical_stiffness, k, 1.0, 1.0, 1.0],
            damping: [0.0; 6],
        },
        group: "lrb-1".into(),
    });
    m.bearings.push(BearingLink {
        element: 0,
        params: *p,
    });
    m.masses.push(LumpedMass {
        node: top,
        mass,
        inertia: [0.0; 3],
    });
    let a = assemble(&m).expect("assemble");
    let basis = modal_analysis(&m, &a, ModeRequest::Count(1)).expect("modes");
    let modal = bridge_modal(&m, &a, &basis, true).expect("modal");
    let steps = (t_end / dt).round() as usize;
    let problem = CoupledProblem {
        model: &m,
        assembled: &a,
        bridge: &modal,
        vehicles: &[],
        newmark: Newmark::new(dt, 0.5, 0.25),
        steps,
        output_every: 1,
        approach: ApproachJoint {
            transition: 0.0,
            rail_bending: 0.0,
        },
        initial_modal_state: None,
    };
    let mut rec = HistoryRecorder::default();
    let status = CoupledStepper::new(&problem).run(&problem, &SmoothTrack, &Ground(ag), &mut rec);
    assert_eq!(status, RunStatus::Ok);
    rec.steps
}

/// Peak deformation, peak force and plastic work of a stepper history:
/// W_p = ∫ f dδ (trapezoidal) minus the elastic energy stored at the end.
fn stepper_measures(p: &LrbParams, h: &[StepOutput]) -> (f64, f64, f64) {
    let (mut du, mut fm, mut w) = (0.0f64, 0.0f64, 0.0);
    for (i, s) in h.iter().enumerate() {
        let (d, f) = (s.bearing_deformation[0][1], s.bearing_force[0][1]);
        du = du.max(d.abs());
        fm = fm.max(f.abs());
        if i > 0 {
            let (d0, f0) = (
                h[i - 1].bearing_deformation[0][1],
                h[i - 1].bearing_force[0][1],
            );
            w += 0.5 * (f + f0) * (d - d0);
        }
    }
    let last = h.last().expect("steps");
    let (d, f) = (last.bearing_deformation[0][1], last.bearing_force[0][1]);
    let fh = f - p.post_yield_stiffness * d;
    let stored = 0.5 * p.post_yield_stiffness * d * d
        + 0.5 * fh * fh / (p.elastic_stiffness - p.post_yield_stiffness);
    (du, fm, w - stored)
}

/// Relative errors (peak deformation, peak force, dissipated energy) of
/// the stepper at `dt` against the reference.
fn errors(
    p: &LrbParams,
    mass: f64,
    ag: &dyn Fn(f64) -> f64,
    t_end: f64,
    r: &Reference,
    dt: f64,
) -> [f64; 3] {
    let h = stepper_sdof(p, mass, ag, dt, t_end);
    let (du, fm, w) = stepper_measures(p, &h);
    [
        (du - r.peak_deformation).abs() / r.peak_deformation,
        (fm - r.peak_force).abs() / r.peak_force,
        (w - r.dissipated).abs() / r.dissipated,
    ]
}

fn osc(p: &LrbParams, mass: f64) -> Oscillator {
    Oscillator {
        mass,
        ku: p.elastic_stiffness,
        kd: p.post_yield_stiffness,
        qd: p.characteristic_strength,
    }
}

#[test]
fn mass_on_bilinear_bearing_matches_event_located_reference() {
    let p = LrbParams::default();
    let mass = 1.0e5;
    // Harmonic base motion: 2.5 m/s² at 0.8 Hz for 8 s, many loops.
    let harmonic = |t: f64| 2.5 * (std::f64::consts::TAU * 0.8 * t).sin();
    let t_h = 8.0;
    let breaks_h: Vec<f64> = Vec::new();
    let r_h = osc(&p, mass).integrate(&harmonic, t_h, &breaks_h, &[]);
    // El Centro, 0.35 g, the first 12 s.
    let rec_path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2");
    let gm = read_at2(&rec_path)
        .expect("El Centro")
        .scaled_to_pga(0.35)
        .expect("scale");
    let t_e = 12.0;
    let elcentro = |t: f64| gm.at(t);
    let breaks_e: Vec<f64> = (1..=(t_e / gm.dt).round() as usize)
        .map(|i| i as f64 * gm.dt)
        .collect();
    let r_e = osc(&p, mass).integrate(&elcentro, t_e, &breaks_e, &[]);
    assert!(r_h.events > 10 && r_e.events > 10, "{} {}", r_h.events, r_e.events);
    assert!(r_e.peak_deformation > 5.0 * p.law().yield_displacement());
    let mut table = Vec::new();
    for (name, ag, t_end, r) in [
        ("harmonic", &harmonic as &dyn Fn(f64) -> f64, t_h, &r_h),
        ("El Centro 0.35 g", &elcentro, t_e, &r_e),
    ] {
        let dts = [0.004, 0.002, 0.001, 0.0005];
        let errs: Vec<[f64; 3]> = dts
            .iter()
            .map(|&dt| errors(&p, mass, ag, t_end, r, dt))
            .collect();
        for (dt, e) in dts.iter().zip(&errs) {
            println!(
                "{name}: dt = {dt}: peak deformation {:.3e}, peak force {:.3e}, dissipated energy {:.3e} \
                 (reference {:.5e} m, {:.5e} N, {:.5e} J, {} events)",
                e[0], e[1], e[2], r.peak_deformation, r.peak_force, r.dissipated, r.events
            );
        }
        // Order of convergence over the three halvings 4 → 0.5 ms.
        for q in 0..3 {
            let order = (errs[0][q] / errs[3][q]).log2() / 3.0;
            println!("{name}: measure {q}: observed order {order:.2}");
            table.push((name, q, order));
        }
        // Measured (relative): at dt = 2 ms ≤ 5.3e-5 (harmonic) and
        // ≤ 3.3e-5 (El Centro); at 0.5 ms ≤ 3.0e-6 and ≤ 2.4e-6.
        let (e2, e05) = (errs[1], errs[3]);
        for q in 0..3 {
            assert!(e2[q] < 2e-4, "{name} dt = 2 ms, measure {q}: {}", e2[q]);
            assert!(e05[q] < 1e-5, "{name} dt = 0.5 ms, measure {q}: {}", e05[q]);
        }
    }
    // Average acceleration is second order, and the exact radial return
    // keeps it through the yield events (measured 1.99–2.05 for the
    // harmonic case, 2.05 for El Centro's energy).
    for (name, q, order) in table {
        assert!(order > 1.7, "{name} measure {q}: order {order:.2}");
    }
}
