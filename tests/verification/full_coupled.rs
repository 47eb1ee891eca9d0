//! The coupled stepper with container vehicles on the elastic contact
//! against the directly assembled full FE model with the same vehicles
//! (`tests/support/full_coupled_reference.rs`: every bridge DOF, no modes,
//! its own rail kinematics, contact springs and Newton–Newmark), at the
//! same time step, so that what differs is the modal reduction
//! (docs/DESIGN.md §3.3, §5, §8.2):
//!
//! - the act-truss on rigid supports, two container vehicles over a whole
//!   crossing of an irregular track with hunting (the path every paper
//!   grid takes);
//! - the act-truss on bilinear lead-rubber bearings under El Centro
//!   (lateral) with two vehicles on the span (issue 11).

use crate::support::full_coupled_reference::{ContactSprings, FullCoupled, RefStep, RefVehicle};
use vbcv::excitation::seeding::SampleKey;
use vbcv::input::{Case, RunningDirection, VehicleModel, case_from_str};
use vbcv::model::vehicle_matrices::VehicleMatrices;
use vbcv::prepare::{PreparedBridge, prepare_bridge};
use vbcv::response::HistoryRecorder;
use vbcv::run::{RunInputs, RunOptions, setup_run, simulate};
use vbcv::solver::coupled::{EnvironmentInput, RunStatus, StepOutput};

/// A stepper step in the reference's terms.
fn view(s: &StepOutput) -> RefStep {
    RefStep {
        t: s.t,
        mid_disp: (0..s.midspan_vert_disp.len())
            .map(|l| [s.midspan_vert_disp[l], s.midspan_lat_disp[l]])
            .collect(),
        mid_acc: (0..s.midspan_vert_acc.len())
            .map(|l| [s.midspan_vert_acc[l], s.midspan_lat_acc[l]])
            .collect(),
        bearing: s.bearing_deformation.clone(),
        body_acc: (0..s.body_vert_acc.len())
            .map(|v| [s.body_vert_acc[v], s.body_lat_acc[v]])
            .collect(),
        contact: s.contact.iter().map(|&(_, l, r, q)| [l, r, q]).collect(),
        wheel_rail: s.wheel_rail.iter().map(|&(v, l)| [v, l]).collect(),
        on_deck: s.on_deck.clone(),
        acc_rows: Vec::new(),
    }
}

/// The stepper's history and the reference's for one case.
struct Pair {
    stepper: Vec<RefStep>,
    reference: Vec<RefStep>,
    modes: usize,
    /// Static wheel load per wheelset's wheel (N).
    p0: Vec<f64>,
}

/// Run a case through the library (`setup_run`, `RunInputs::draw`,
/// `simulate`) and through the full-model reference with the same
/// excitations, step and Rayleigh coefficients.
fn run_both(case: &Case, bridge: &PreparedBridge, bilinear: bool) -> Pair {
    let setup = setup_run(case, bridge, RunOptions::default()).expect("setup");
    let key = SampleKey {
        base_seed: 7,
        cell: 0,
        sample: 0,
    };
    let inputs = RunInputs::draw(case, bridge, &setup, key).expect("inputs");
    let mut rec = HistoryRecorder::default();
    let status = simulate(bridge, &setup, &inputs, &inputs, None, &mut rec);
    assert_eq!(status, RunStatus::Ok);
    let g = case.solver.gravity;
    let mut hunting = 0;
    let vehicles: Vec<RefVehicle> = case
        .vehicles
        .iter()
        .map(|v| {
            let VehicleModel::ContainerVehicle(p) = &v.model else {
                panic!("container vehicles only");
            };
            let matrices = VehicleMatrices::container_vehicle(p, g);
            let e = &case.solver.elastic;
            let springs = ContactSprings::from_formulas(
                p.axle_load(g),
                p.wheel_radius,
                matrices.half_contact,
                e.lateral_creep_coefficient,
                e.contact_angle_parameter,
            );
            // The same physical contact as the library's (its values, not
            // its matrices).
            let lib = vbcv::run::elastic_contact(&matrices, &v.model, e, v.speed);
            for (a, b) in [
                (springs.hertz, lib.hertz_stiffness),
                (springs.gravitational, lib.gravitational_stiffness),
                (springs.creep, lib.lateral_creep_coefficient),
            ] {
                assert!((a - b).abs() <= 1e-12 * b, "contact spring {a} vs {b}");
            }
            let h = case.hunting.enabled.then_some(hunting);
            hunting += matrices.wheelsets.len();
            RefVehicle {
                springs,
                line: v.line,
                entry: v.entry_position,
                speed: v.speed,
                sign: match v.direction {
                    RunningDirection::PlusX => 1.0,
                    RunningDirection::MinusX => -1.0,
                },
                hunting: h,
                start_fade: case.solver.start_fade_m,
                matrices,
            }
        })
        .collect();
    let p0 = vehicles
        .iter()
        .flat_map(|v| v.matrices.wheelsets.iter().map(|w| 0.5 * w.static_load))
        .collect();
    let full = FullCoupled {
        bridge,
        rayleigh: setup.basis.rayleigh,
        bilinear,
        vehicles,
        joint: (
            case.solver.approach_transition_m,
            case.solver.rail_bending_m(&case.bridge),
        ),
        dt: case.solver.dt,
        steps: setup.steps,
        acc_rows: modal_rows(bridge, &setup.basis),
    };
    let mut reference = full.run(&inputs, &|t| inputs.ground_acceleration(t));
    assert_eq!(reference.len(), rec.steps.len());
    // The stepper's deck accelerations are low-pass filtered at twice the
    // EN 1990 band (docs/DESIGN.md §6): the reference's get the same filter.
    if let Some(corner) = setup.modal.acceleration_lowpass_hz() {
        filter_accelerations(&mut reference, corner, case.solver.dt, &|t| {
            inputs.ground_acceleration(t)
        });
    }
    Pair {
        stepper: rec.steps.iter().map(view).collect(),
        reference,
        modes: setup.basis.len(),
        p0,
    }
}

/// The deck accelerations of a history (mid-span, and the modal rows)
/// through the stepper's low-pass filter, each series its own filter. The
/// modal rows are relative: they are filtered with the ground acceleration
/// `ag` added (as the stepper filters the absolute acceleration) and kept
/// without it, as [`measure`] adds it.
fn filter_accelerations(h: &mut [RefStep], corner: f64, dt: f64, ag: &dyn Fn(f64) -> [f64; 2]) {
    use vbcv::solver::filter::Butterworth4;
    let Some(first) = h.first() else { return };
    let Some(f) = Butterworth4::new(corner, dt) else {
        return;
    };
    let mut mid = vec![[f; 2]; first.mid_acc.len()];
    let mut rows = vec![f; first.acc_rows.len()];
    for s in h.iter_mut() {
        for (a, fl) in s.mid_acc.iter_mut().zip(&mut mid) {
            a[0] = fl[0].next(a[0]);
            a[1] = fl[1].next(a[1]);
        }
        let g = ag(s.t);
        for (i, (a, fl)) in s.acc_rows.iter_mut().zip(&mut rows).enumerate() {
            *a = fl.next(*a + g[i % 2]) - g[i % 2];
        }
    }
}

/// max over time of |stepper − reference| relative to the reference's
/// peak, and the two peaks' relative difference, of one quantity.
fn compare(p: &Pair, f: &dyn Fn(&RefStep) -> Vec<f64>) -> (f64, f64) {
    let (mut diff, mut peak, mut peak_s) = (0.0f64, 0.0f64, 0.0f64);
    for (s, r) in p.stepper.iter().zip(&p.reference) {
        assert!((s.t - r.t).abs() < 1e-9);
        for (a, b) in f(s).into_iter().zip(f(r)) {
            diff = diff.max((a - b).abs());
            peak = peak.max(b.abs());
            peak_s = peak_s.max(a.abs());
        }
    }
    assert!(peak > 0.0);
    (diff / peak, (peak_s - peak).abs() / peak)
}

/// Per wheel on the deck: the wheel-load change (P − P₀)/P₀ (both
/// wheels) or Q/P₀, NaN-free (0 off the deck).
fn wheel(p0: &[f64], s: &RefStep, which: usize) -> Vec<f64> {
    s.contact
        .iter()
        .enumerate()
        .flat_map(|(i, c)| {
            if !s.on_deck[i] {
                return Vec::new();
            }
            match which {
                0 => vec![(c[0] - p0[i]) / p0[i], (c[1] - p0[i]) / p0[i]],
                _ => vec![c[2] / p0[i]],
            }
        })
        .collect()
}

/// The indicators as `response.rs` defines them, from a history: ΔP/P =
/// max (P₀ − min(P_L, P_R))/P₀ and Q/P = max |Q|/P of the flange wheel
/// (saturated at the reported ceiling, which these cases stay far below),
/// over wheelsets on the deck.
fn wheel_indicators(p0: &[f64], h: &[RefStep]) -> (f64, f64) {
    let (mut dp, mut qp) = (0.0f64, 0.0f64);
    for s in h {
        for (i, c) in s.contact.iter().enumerate() {
            if s.on_deck[i] {
                dp = dp.max((p0[i] - c[0].min(c[1])) / p0[i]);
                let pf = if c[2] >= 0.0 { c[1] } else { c[0] };
                qp = qp.max(vbcv::response::derailment_coefficient(c[2], pf));
            }
        }
    }
    (dp, qp)
}

/// Per line, vertical then lateral: ρ = Σ_s φ_mid,s (M φ_s), so that
/// ρ·ü is the mid-span acceleration of the full model's motion projected
/// on the retained modes (Φᵀ M ü), what the stepper's modal acceleration
/// stands for.
fn modal_rows(
    bridge: &PreparedBridge,
    basis: &vbcv::reduction::modal::ModalBasis,
) -> Vec<Vec<f64>> {
    let a = &bridge.assembled;
    let n = a.dof_map.len();
    let k = basis.len();
    let mphi: Vec<Vec<f64>> = (0..k)
        .map(|s| {
            let phi: Vec<f64> = (0..n).map(|i| basis.shapes[(i, s)]).collect();
            let mut out = vec![0.0; n];
            vbcv::model::assembly::sparse_mul(&a.mass, &phi, &mut out);
            out
        })
        .collect();
    let mut rows = Vec::new();
    for &node in &bridge.model.midspan_nodes {
        for d in [1usize, 2] {
            let e = a.dof_map.eq(node, d).expect("mid-span DOF");
            let mut rho = vec![0.0; n];
            for (s, m) in mphi.iter().enumerate() {
                let w = basis.shapes[(e, s)];
                for i in 0..n {
                    rho[i] += w * m[i];
                }
            }
            rows.push(rho);
        }
    }
    rows
}

/// The measured differences of one comparison.
#[derive(Debug, Clone, Copy)]
struct Measured {
    /// History differences / peak: mid-span vertical displacement, mid-span
    /// vertical and lateral acceleration against the full model's
    /// projected on the retained modes, the same against its whole
    /// acceleration, car-body vertical and lateral acceleration, wheel
    /// loads, lateral forces, wheel–rail vertical and lateral relative
    /// displacements, bearing deformation.
    hist: [f64; 12],
    /// Peak differences, same order.
    peak: [f64; 12],
    /// ΔP/P and Q/P (the indicators' definitions): relative differences.
    ind: [f64; 2],
}

const NAMES: [&str; 12] = [
    "mid-span vertical displacement",
    "mid-span vertical acc (modal part)",
    "mid-span lateral acc (modal part)",
    "mid-span vertical acc (whole)",
    "mid-span lateral acc (whole)",
    "car-body vertical acc",
    "car-body lateral acc",
    "wheel loads (P - P0)/P0",
    "lateral forces Q/P0",
    "wheel-rail vertical",
    "wheel-rail lateral",
    "bearing deformation",
];

/// A quantity's values at one step.
type Quantity<'a> = &'a dyn Fn(&RefStep) -> Vec<f64>;

fn measure(p: &Pair, ag: &dyn Fn(f64) -> [f64; 2]) -> Measured {
    let p0 = p.p0.clone();
    let on = |s: &RefStep, i: usize| s.on_deck[i];
    // The reference's modal part is ρ·ü plus the ground; the stepper's
    // mid-span acceleration is modal already.
    let modal = |s: &RefStep, d: usize| -> Vec<f64> {
        if s.acc_rows.is_empty() {
            s.mid_acc.iter().map(|a| a[d]).collect()
        } else {
            (0..s.mid_acc.len())
                .map(|l| s.acc_rows[2 * l + d] + ag(s.t)[d])
                .collect()
        }
    };
    let qs: [Quantity; 12] = [
        &|s| s.mid_disp.iter().map(|d| d[0]).collect(),
        &|s| modal(s, 0),
        &|s| modal(s, 1),
        &|s| s.mid_acc.iter().map(|d| d[0]).collect(),
        &|s| s.mid_acc.iter().map(|d| d[1]).collect(),
        &|s| s.body_acc.iter().map(|d| d[0]).collect(),
        &|s| s.body_acc.iter().map(|d| d[1]).collect(),
        &|s| wheel(&p0, s, 0),
        &|s| wheel(&p0, s, 1),
        &|s| {
            (0..s.wheel_rail.len())
                .filter(|&i| on(s, i))
                .map(|i| s.wheel_rail[i][0])
                .collect()
        },
        &|s| {
            (0..s.wheel_rail.len())
                .filter(|&i| on(s, i))
                .map(|i| s.wheel_rail[i][1])
                .collect()
        },
        &|s| s.bearing.iter().map(|b| b[1]).collect(),
    ];
    let mut m = Measured {
        hist: [0.0; 12],
        peak: [0.0; 12],
        ind: [0.0; 2],
    };
    for (i, q) in qs.iter().enumerate() {
        if i == 11 && p.reference[0].bearing.is_empty() {
            continue;
        }
        let (h, pk) = compare(p, q);
        m.hist[i] = h;
        m.peak[i] = pk;
    }
    let (dps, qps) = wheel_indicators(&p0, &p.stepper);
    let (dpr, qpr) = wheel_indicators(&p0, &p.reference);
    m.ind = [(dps - dpr).abs() / dpr, (qps - qpr).abs() / qpr];
    m
}

fn report(title: &str, p: &Pair, m: &Measured, secs: f64) {
    println!(
        "{title}: {} modes, {} steps, stepper + reference {secs:.1} s",
        p.modes,
        p.reference.len() - 1
    );
    for (i, name) in NAMES.iter().enumerate() {
        if m.hist[i] > 0.0 {
            println!(
                "  {name:<36} history {:.2e}  peak {:.2e}",
                m.hist[i], m.peak[i]
            );
        }
    }
    let (dps, qps) = wheel_indicators(&p.p0, &p.stepper);
    let (dpr, qpr) = wheel_indicators(&p.p0, &p.reference);
    println!(
        "  ΔP/P {dps:.4} vs {dpr:.4} ({:.2e}), Q/P {qps:.4} vs {qpr:.4} ({:.2e})",
        m.ind[0], m.ind[1]
    );
}

/// The act-truss with two container vehicles, double running, on an
/// irregular track with hunting (the shipped grids' defaults), elastic
/// contact without its flange at the paper grids' dt = 1 ms.
fn crossing_case(support: &str, seismic: &str, fmax: f64, speed: f64) -> Case {
    let toml = format!(
        r#"
[case]
name = "full-coupled"
[case.bridge]
model = "act-truss"
{support}
[[case.vehicles]]
model = "container-vehicle"
speed = {speed}
entry_position = -10.0
line = 1
[[case.vehicles]]
model = "container-vehicle"
speed = {speed}
entry_position = -10.0
line = 2
[case.track]
irregularity = "china-60kg-seamless"
{seismic}
[case.solver]
dt = 0.001
max_frequency_hz = {fmax}
contact = "elastic"
# The reference's contact is the linear one: no flange (the flange has its
# own references in tests/verification/flange.rs).
[case.solver.elastic]
flange_stiffness = 0.0
"#
    );
    case_from_str(&toml, "full_coupled.toml").expect("case")
}

#[test]
fn crossing_on_rigid_supports_matches_the_full_fe_model() {
    let mut measured = Vec::new();
    let mut bridge = None;
    for fmax in [20.0, 40.0] {
        let case = crossing_case("support = \"rigid\"", "", fmax, 12.0);
        let b = bridge.get_or_insert_with(|| prepare_bridge(&case.bridge).expect("bridge"));
        let t0 = std::time::Instant::now();
        let p = run_both(&case, b, false);
        let m = measure(&p, &|_| [0.0; 2]);
        report(
            &format!("rigid supports, 12 m/s, modes to {fmax} Hz"),
            &p,
            &m,
            t0.elapsed().as_secs_f64(),
        );
        measured.push(m);
    }
    // Measured (history difference / peak, 20 Hz → 40 Hz): mid-span
    // deflection 4.5e-4 → 2.3e-4; car body vertical 4.7e-3 → 1.9e-3,
    // lateral 7.6e-4 → 4.5e-4; wheel loads 6.0e-2 → 5.7e-2 (of the peak
    // |ΔP|/P₀), Q 4.5e-3 → 4.4e-3; wheel–rail relative displacements
    // 9.2e-5, 2.7e-5 → 1.8e-5; ΔP/P 1.1 %, Q/P 0.07 %. The mid-span
    // accelerations, both sides through the deck filter (docs/DESIGN.md
    // §6): their modal part (the full model's Φᵀ M ü over every retained
    // mode, the stepper's over the band) 3.1e-2, 1.7e-2 → 0.12, 4.1e-2;
    // the whole acceleration 0.14, 0.10 → 0.12, 5.3e-2 pointwise — the
    // local deformation under the passing wheels, which the stepper keeps
    // in the displacement (static residual flexibility) but not in the
    // acceleration; unfiltered it was 0.49, 0.15 → 0.44, 0.10.
    let tol: [(usize, f64, f64); 9] = [
        (0, 1.5e-3, 8e-4),
        (1, 0.2, 0.2),
        (2, 8e-2, 8e-2),
        (5, 1.5e-2, 6e-3),
        (6, 2.5e-3, 1.5e-3),
        (7, 0.15, 0.15),
        (8, 1.5e-2, 1.5e-2),
        (9, 3e-4, 3e-4),
        (10, 1e-4, 6e-5),
    ];
    for (q, t20, t40) in tol {
        let (e20, e40) = (measured[0].hist[q], measured[1].hist[q]);
        assert!(e20 < t20, "{} at 20 Hz: {e20:.3e}", NAMES[q]);
        assert!(e40 < t40, "{} at 40 Hz: {e40:.3e}", NAMES[q]);
    }
    for m in &measured {
        assert!(
            m.peak[3] < 0.12,
            "vertical acceleration peak {:.3e}",
            m.peak[3]
        );
        assert!(
            m.peak[4] < 0.08,
            "lateral acceleration peak {:.3e}",
            m.peak[4]
        );
        assert!(m.ind[0] < 3e-2, "ΔP/P {:.3e}", m.ind[0]);
        assert!(m.ind[1] < 3e-3, "Q/P {:.3e}", m.ind[1]);
    }
    // Falls with the cut-off where the modes carry the response.
    for q in [0, 5, 6] {
        assert!(
            measured[1].hist[q] < 0.7 * measured[0].hist[q],
            "{} does not converge with modes",
            NAMES[q]
        );
    }
}

#[test]
fn bilinear_bearings_under_el_centro_with_vehicles_match_the_full_fe_model() {
    let rec = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2");
    let mut measured = Vec::new();
    let mut bridge = None;
    for (pga, fmax) in [(0.2, 20.0), (0.35, 20.0), (0.35, 30.0), (0.35, 40.0)] {
        let seismic = format!(
            "[case.seismic]\nrecord = \"{}\"\npga_g = {pga}\ndirection = \"lateral\"\nonset = \"peak-on-span\"",
            rec.display()
        );
        let case = crossing_case(
            "support = \"lrb\"\nlrb = { model = \"bilinear\" }",
            &seismic,
            fmax,
            10.0,
        );
        let b = bridge.get_or_insert_with(|| prepare_bridge(&case.bridge).expect("bridge"));
        assert_eq!(b.model.bearings.len(), 4);
        let t0 = std::time::Instant::now();
        let p = run_both(&case, b, true);
        let setup = setup_run(&case, b, RunOptions::default()).expect("setup");
        let key = SampleKey {
            base_seed: 7,
            cell: 0,
            sample: 0,
        };
        let inputs = RunInputs::draw(&case, b, &setup, key).expect("inputs");
        let m = measure(&p, &|t| inputs.ground_acceleration(t));
        let peak = |f: &dyn Fn(&RefStep) -> f64| p.reference.iter().map(f).fold(0.0, f64::max);
        let peak_d = peak(&|s| s.bearing.iter().map(|b| b[1].abs()).fold(0.0, f64::max));
        let peak_a = peak(&|s| s.mid_acc.iter().map(|a| a[1].abs()).fold(0.0, f64::max));
        report(
            &format!(
                "bilinear LRB, El Centro {pga} g, 10 m/s, modes to {fmax} Hz (full model: peak \
                 bearing deformation {:.1} mm, mid-span lateral acc {peak_a:.3} m/s²)",
                1e3 * peak_d
            ),
            &p,
            &m,
            t0.elapsed().as_secs_f64(),
        );
        // The bearings yield well beyond D_y.
        let dy = b.model.bearings[0].params.law().yield_displacement();
        assert!(peak_d > 5.0 * dy, "{peak_d} vs D_y = {dy}");
        measured.push(m);
    }
    // Measured (history difference / peak; peak difference), El Centro
    // 0.2 g and 0.35 g at 20 Hz, 0.35 g at 30 and 40 Hz: bearing
    // deformation 3.0e-3, 2.9e-3, 2.0e-3, 1.5e-3 (peaks 6.2e-4, 2.2e-4,
    // 3.6e-4, 6.1e-4; before the rails' residual part under the bearing
    // pseudo-forces, docs/DESIGN.md §5: 4.9e-3, 6.3e-3, 3.3e-3, 2.0e-3;
    // before the dashpots' residual part, §3.3: 1.03e-2, 1.16e-2, 6.8e-3,
    // 5.2e-3); mid-span lateral acceleration (filtered on both sides)
    // 9.7e-2, 0.11, 1.8e-2, 1.6e-2 (peaks 3.1e-2, 1.7e-2, 1.5e-4,
    // 6.0e-4); mid-span vertical displacement ≤ 8.3e-4; car-body vertical
    // acceleration 4.7e-3, 5.1e-3, 4.3e-3, 2.7e-3 (before: 8.3e-2, 0.15,
    // 0.14, 4.9e-2), lateral ≤ 1.5e-3 (before ≤ 6.4e-3); wheel loads ≤
    // 1.9e-2; lateral forces 7.3e-3, 6.2e-3, 6.8e-3, 2.4e-3 (before ≤
    // 2.7e-2); lateral wheel–rail displacement 1.6e-4, 4.0e-4, 3.5e-4,
    // 2.4e-4 (before 7.0e-3, 1.5e-2, 5.3e-3, 1.0e-2) of their peaks.
    let (bd, la) = (11, 4);
    for (i, m) in measured.iter().enumerate() {
        let (tb, tbp, ta, tap) = match i {
            0 | 1 => (8e-3, 3e-3, 0.3, 8e-2),
            2 => (6e-3, 2e-3, 6e-2, 2e-2),
            _ => (4.5e-3, 2e-3, 5e-2, 1.5e-2),
        };
        assert!(
            m.hist[bd] < tb,
            "case {i}: bearing deformation {:.3e}",
            m.hist[bd]
        );
        assert!(
            m.peak[bd] < tbp,
            "case {i}: bearing peak {:.3e}",
            m.peak[bd]
        );
        assert!(
            m.hist[la] < ta,
            "case {i}: lateral acceleration {:.3e}",
            m.hist[la]
        );
        assert!(
            m.peak[la] < tap,
            "case {i}: lateral peak {:.3e}",
            m.peak[la]
        );
        // ΔP/P and Q/P (0.31–0.52 and 0.89–1.85 under the earthquake):
        // measured ≤ 1.7e-3 and ≤ 3.7e-3.
        assert!(
            m.ind[0] < 5e-3 && m.ind[1] < 1.2e-2,
            "case {i}: {:?}",
            m.ind
        );
        for (q, t) in [
            (0, 3e-3),
            (5, 1.5e-2),
            (6, 5e-3),
            (7, 6e-2),
            (8, 2e-2),
            (10, 1.2e-3),
        ] {
            assert!(m.hist[q] < t, "case {i}: {} {:.3e}", NAMES[q], m.hist[q]);
        }
    }
    let (e20, e30, e40) = (measured[1], measured[2], measured[3]);
    for q in [bd, la] {
        assert!(
            e30.hist[q] < e20.hist[q] && e40.hist[q] < e30.hist[q],
            "{} must fall with the cut-off",
            NAMES[q]
        );
    }
}
