//! Verification of the bridge finite-element model against closed forms
//! (docs/DESIGN.md §8): beam and cantilever frequencies, static deflections, a hand-
//! computed 3D truss, LRB properties, effective-mass completeness and the
//! act-truss calibration targets.

use std::f64::consts::PI;

use vbcv::input::case_from_str;
use vbcv::model::assembly::assemble;
use vbcv::model::fe::ElementKind;
use vbcv::prepare::prepare_bridge;
use vbcv::reduction::modal::{Direction, ModeRequest, modal_analysis};
use vbcv::reduction::statics::{RailPointLoad, rail_load_vector, solve_static};

fn beam_case(elements: usize) -> String {
    format!(
        r#"
        [case.bridge]
        model = "beam"
        span = 25.0
        EI = 8.535e10
        EI_lateral = 2.0e11
        mass_per_length = 2303.0
        elements = {elements}
        damping_ratio = 0.02
        "#
    )
}

/// Vertical bending frequencies of the simply supported beam,
/// f_n = (n²π / 2L²)·√(EI/m).
fn beam_exact(n: usize) -> f64 {
    (n * n) as f64 * PI / (2.0 * 25.0f64.powi(2)) * (8.535e10f64 / 2303.0).sqrt()
}

fn vertical_frequencies(elements: usize, count: usize) -> Vec<f64> {
    let case = case_from_str(&beam_case(elements), "beam.toml").expect("valid case");
    let b = prepare_bridge(&case.bridge).expect("builds");
    let basis =
        modal_analysis(&b.model, &b.assembled, ModeRequest::Count(3 * count + 6)).expect("modes");
    basis
        .modes
        .iter()
        .filter(|m| m.direction == Direction::Vertical)
        .take(count)
        .map(|m| m.frequency_hz)
        .collect()
}

#[test]
fn beam_frequencies_match_closed_form_and_converge() {
    let f20 = vertical_frequencies(20, 5);
    assert_eq!(f20.len(), 5);
    for (i, f) in f20.iter().enumerate() {
        let exact = beam_exact(i + 1);
        let err = (f - exact).abs() / exact;
        println!(
            "mode {}: {f:.5} Hz vs {exact:.5} Hz, error {:.2e}",
            i + 1,
            err
        );
        // Consistent-mass Hermite elements: the error grows as (i h)⁴;
        // measured 4.2e-7 · i⁴ (20 elements).
        let tol = 1.5e-6 * ((i + 1) as f64).powi(4);
        assert!(err < tol, "mode {}: error {err} > {tol}", i + 1);
    }
    // Refinement: the error of the 5th mode falls by about 2⁴ per halving
    // (consistent-mass Hermite elements converge at O(h⁴)).
    let e = |n: usize| {
        let f = vertical_frequencies(n, 5);
        (f[4] - beam_exact(5)).abs() / beam_exact(5)
    };
    let (e10, e20, e40) = (e(10), e(20), e(40));
    println!("5th-mode errors: 10 el {e10:.2e}, 20 el {e20:.2e}, 40 el {e40:.2e}");
    assert!(e20 < e10 / 8.0 && e40 < e20 / 8.0, "{e10} {e20} {e40}");
}

#[test]
fn beam_lateral_modes_use_the_lateral_rigidity() {
    let case = case_from_str(&beam_case(20), "beam.toml").expect("valid");
    let b = prepare_bridge(&case.bridge).expect("builds");
    let basis = modal_analysis(&b.model, &b.assembled, ModeRequest::Count(4)).expect("modes");
    let lat = basis
        .modes
        .iter()
        .find(|m| m.direction == Direction::Lateral)
        .expect("a lateral mode");
    let exact = PI / (2.0 * 625.0) * (2.0e11f64 / 2303.0).sqrt();
    println!(
        "first lateral {:.6} Hz vs {exact:.6} Hz, error {:.2e}",
        lat.frequency_hz,
        (lat.frequency_hz - exact).abs() / exact
    );
    assert!(
        (lat.frequency_hz - exact).abs() / exact < 1.5e-6,
        "{} vs {exact}",
        lat.frequency_hz
    );
    // Rayleigh damping hits 2 % at the first two vertical modes.
    let v: Vec<_> = basis
        .modes
        .iter()
        .filter(|m| m.direction == Direction::Vertical)
        .collect();
    assert!((v[0].damping_ratio - 0.02).abs() < 1e-12);
}

#[test]
fn beam_midspan_deflection_matches_pl3_over_48ei() {
    let case = case_from_str(&beam_case(20), "beam.toml").expect("valid");
    let b = prepare_bridge(&case.bridge).expect("builds");
    let p = 100e3;
    let loads: Vec<RailPointLoad> = [
        vbcv::model::fe::RailSide::Left,
        vbcv::model::fe::RailSide::Right,
    ]
    .iter()
    .map(|&side| RailPointLoad {
        line: 1,
        side,
        x: 12.5,
        vertical: p / 2.0,
        lateral: 0.0,
    })
    .collect();
    let f = rail_load_vector(&b.model, &b.assembled, &loads).expect("on the bridge");
    let r = solve_static(&b.model, &b.assembled, &f).expect("solves");
    let exact = -p * 25.0f64.powi(3) / (48.0 * 8.535e10);
    let err = (r.midspan_vert_disp_m[0] - exact).abs() / exact.abs();
    println!(
        "mid-span {:.6e} m vs {exact:.6e} m, error {err:.2e}",
        r.midspan_vert_disp_m[0]
    );
    // Measured 5.5e-13: Hermite elements are exact at the nodes.
    assert!(err < 1e-10);
    // A load between nodes (x = 7.3 m) is distributed with the Hermite
    // shape functions: mid-span deflection by the Maxwell–Betti closed form
    // δ(L/2) = P a (3L² − 4a²) / (48 EI) for a ≤ L/2.
    let a = 7.3;
    let loads = [RailPointLoad {
        line: 1,
        side: vbcv::model::fe::RailSide::Left,
        x: a,
        vertical: p,
        lateral: 0.0,
    }];
    let f = rail_load_vector(&b.model, &b.assembled, &loads).expect("on the bridge");
    let r = solve_static(&b.model, &b.assembled, &f).expect("solves");
    let exact = -p * a * (3.0 * 625.0 - 4.0 * a * a) / (48.0 * 8.535e10);
    let err = (r.midspan_vert_disp_m[0] - exact).abs() / exact.abs();
    println!("load between nodes: error {err:.2e}");
    assert!(err < 1e-10);
}

/// A cantilever frame along x, built with the explicit model.
fn cantilever_toml(elements: usize) -> String {
    let l = 6.0;
    let mut s = String::from(
        r#"
        [case.bridge]
        model = "explicit"
        span = 6.0
        damping_ratio = 0.0
        midspan_nodes = [1]
        [[case.bridge.materials]]
        name = "steel"
        E = 2.0e11
        G = 8.0e10
        density = 7850.0
        [[case.bridge.sections]]
        name = "box"
        A = 0.01
        Iy = 4.0e-5
        Iz = 9.0e-5
        J = 6.0e-5
        [[case.bridge.supports]]
        node = 1
        fixed = ["all"]
        "#,
    );
    for i in 0..=elements {
        s += &format!(
            "[[case.bridge.nodes]]\nid = {}\nx = {}\ny = 0.0\n",
            i + 1,
            l * i as f64 / elements as f64
        );
    }
    for i in 0..elements {
        s += &format!(
            "[[case.bridge.elements]]\ntype = \"frame\"\nnodes = [{}, {}]\nsection = \"box\"\nmaterial = \"steel\"\n",
            i + 1,
            i + 2
        );
    }
    s
}

#[test]
fn cantilever_frequencies_match_closed_forms_in_both_planes_and_torsion() {
    let case = case_from_str(&cantilever_toml(24), "cantilever.toml").expect("valid");
    let b = prepare_bridge(&case.bridge).expect("builds");
    let basis = modal_analysis(&b.model, &b.assembled, ModeRequest::Count(12)).expect("modes");
    let (l, e, g, rho, a) = (6.0f64, 2.0e11f64, 8.0e10f64, 7850.0f64, 0.01f64);
    let m = rho * a;
    // ω_n = (β_n L)² √(EI / (m L⁴)); β₁L = 1.875104, β₂L = 4.694091.
    let bending = |ei: f64, bl: f64| bl * bl * (ei / (m * l.powi(4))).sqrt() / (2.0 * PI);
    // Torsion: ω_n = (2n − 1)π / (2L) · √(GJ / (ρ I_p)), I_p = I_y + I_z.
    let torsion = |n: f64| {
        (2.0 * n - 1.0) * PI / (2.0 * l) * (g * 6.0e-5 / (rho * 1.3e-4)).sqrt() / (2.0 * PI)
    };
    let find = |dir: Direction, k: usize| {
        basis
            .modes
            .iter()
            .filter(|md| md.direction == dir)
            .nth(k)
            .map(|md| md.frequency_hz)
            .expect("mode present")
    };
    let checks = [
        (
            "vertical 1 (E·I_z)",
            find(Direction::Vertical, 0),
            bending(e * 9.0e-5, 1.875_104_07),
        ),
        (
            "vertical 2",
            find(Direction::Vertical, 1),
            bending(e * 9.0e-5, 4.694_091_13),
        ),
        (
            "lateral 1 (E·I_y)",
            find(Direction::Lateral, 0),
            bending(e * 4.0e-5, 1.875_104_07),
        ),
        (
            "lateral 2",
            find(Direction::Lateral, 1),
            bending(e * 4.0e-5, 4.694_091_13),
        ),
        ("torsion 1", find(Direction::Torsion, 0), torsion(1.0)),
    ];
    for (name, f, exact) in checks {
        let err = (f - exact).abs() / exact;
        println!("{name}: {f:.5} Hz vs {exact:.5} Hz, error {err:.2e}");
        // Measured: 2.5e-8 (first bending modes), 1.0e-6 (second), 1.8e-4
        // (torsion, a lumped polar inertia).
        let tol = match name {
            "torsion 1" => 6e-4,
            "vertical 2" | "lateral 2" => 4e-6,
            _ => 1e-7,
        };
        assert!(err < tol, "{name}: {f} vs {exact}, error {err:.2e} > {tol}");
    }
}

#[test]
fn tripod_truss_displacements_match_hand_computation() {
    // Three bars from supports at 120° around the apex (0, 3, 0), each of
    // length √13, cos θ = 3/√13 with the vertical. By hand:
    // k_vertical = 3 (EA/L) cos²θ, k_horizontal = (3/2)(EA/L) sin²θ.
    let s3 = 3.0f64.sqrt();
    let toml = format!(
        r#"
        [case.bridge]
        model = "explicit"
        span = 4.0
        [[case.bridge.nodes]]
        id = 1
        x = 0.0
        y = 3.0
        [[case.bridge.nodes]]
        id = 2
        x = 2.0
        y = 0.0
        [[case.bridge.nodes]]
        id = 3
        x = -1.0
        y = 0.0
        z = {s3}
        [[case.bridge.nodes]]
        id = 4
        x = -1.0
        y = 0.0
        z = -{s3}
        [[case.bridge.materials]]
        name = "steel"
        E = 2.0e11
        G = 8.0e10
        density = 7850.0
        [[case.bridge.sections]]
        name = "bar"
        A = 0.002
        [[case.bridge.elements]]
        type = "truss"
        nodes = [1, 2]
        section = "bar"
        material = "steel"
        [[case.bridge.elements]]
        type = "truss"
        nodes = [1, 3]
        section = "bar"
        material = "steel"
        [[case.bridge.elements]]
        type = "truss"
        nodes = [1, 4]
        section = "bar"
        material = "steel"
        [[case.bridge.supports]]
        node = 2
        fixed = ["pin"]
        [[case.bridge.supports]]
        node = 3
        fixed = ["pin"]
        [[case.bridge.supports]]
        node = 4
        fixed = ["pin"]
        "#
    );
    let case = case_from_str(&toml, "tripod.toml").expect("valid");
    let b = prepare_bridge(&case.bridge).expect("builds");
    // Only the apex translations are free (truss nodes carry no rotations).
    assert_eq!(b.assembled.dof_map.len(), 3);
    let ea_l = 2.0e11 * 0.002 / 13.0f64.sqrt();
    let cos2 = 9.0 / 13.0;
    let sin2 = 4.0 / 13.0;
    let (p, h) = (-50e3, 20e3);
    let mut f = vec![0.0; 3];
    f[b.assembled.dof_map.eq(0, 1).expect("uy free")] = p;
    f[b.assembled.dof_map.eq(0, 0).expect("ux free")] = h;
    let r = solve_static(&b.model, &b.assembled, &f).expect("solves");
    let uy = r.displacement[b.assembled.dof_map.eq(0, 1).expect("free")];
    let ux = r.displacement[b.assembled.dof_map.eq(0, 0).expect("free")];
    let uz = r.displacement[b.assembled.dof_map.eq(0, 2).expect("free")];
    let uy_hand = p / (3.0 * ea_l * cos2);
    let ux_hand = h / (1.5 * ea_l * sin2);
    println!("uy {uy:.6e} (hand {uy_hand:.6e}), ux {ux:.6e} (hand {ux_hand:.6e}), uz {uz:.2e}");
    assert!((uy - uy_hand).abs() < 1e-9 * uy_hand.abs());
    assert!((ux - ux_hand).abs() < 1e-9 * ux_hand.abs());
    assert!(uz.abs() < 1e-12 * ux_hand.abs());
    // Bar forces by hand under the vertical load alone: N = P / (3 cos θ).
    let n_bar = p / (3.0 * (cos2).sqrt());
    let elongation = n_bar / ea_l;
    // Elongation of bar 1 from the apex displacement: e·u with e the unit
    // vector from the support to the apex.
    let e = [-2.0 / 13.0f64.sqrt(), 3.0 / 13.0f64.sqrt(), 0.0];
    let mut f = vec![0.0; 3];
    f[b.assembled.dof_map.eq(0, 1).expect("free")] = p;
    let r = solve_static(&b.model, &b.assembled, &f).expect("solves");
    let du: f64 = (0..3)
        .map(|d| e[d] * r.displacement[b.assembled.dof_map.eq(0, d).expect("free")])
        .sum();
    assert!(
        (du - elongation).abs() < 1e-9 * elongation.abs(),
        "{du} vs {elongation}"
    );
}

#[test]
fn effective_masses_over_all_modes_sum_to_the_total_mass() {
    for toml in [beam_case(10), cantilever_toml(8)] {
        let case = case_from_str(&toml, "m.toml").expect("valid");
        let b = prepare_bridge(&case.bridge).expect("builds");
        let n = b.assembled.dof_map.len();
        let basis =
            modal_analysis(&b.model, &b.assembled, ModeRequest::Count(n)).expect("all modes");
        for d in 0..3 {
            let sum: f64 = basis.modes.iter().map(|m| m.effective_mass[d]).sum();
            let total = basis.total_mass[d];
            println!("direction {d}: Σ Γ² = {sum:.6} kg, rᵀMr = {total:.6} kg");
            assert!(
                (sum - total).abs() < 1e-8 * total,
                "direction {d}: {sum} vs {total}"
            );
        }
    }
}

fn act_truss(support: &str) -> String {
    format!(
        r#"
        [case.bridge]
        model = "act-truss"
        support = "{support}"
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 4.0
        line = 1
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 4.0
        line = 2
        "#
    )
}

/// The case's two default vehicles parked at mid-span, one per line, as
/// axle loads (the library's static load case, as `vbcv static` uses it).
fn parked_vehicle_loads(case: &vbcv::input::Case, span: f64) -> Vec<RailPointLoad> {
    let b = prepare_bridge(&case.bridge).expect("builds");
    assert_eq!(b.model.span, span);
    vbcv::loads::parked_vehicle_loads(case, &b.model, None)
}

#[test]
fn act_truss_meets_its_calibration_targets() {
    let case = case_from_str(&act_truss("rigid"), "act.toml").expect("valid");
    let b = prepare_bridge(&case.bridge).expect("builds");
    let loads = parked_vehicle_loads(&case, b.model.span);
    // 16 wheel loads (two vehicles, four axles, two rails), at the axle
    // positions 16.2 ± 5 and ± 3 m, summing to the two vehicles' weight.
    assert_eq!(loads.len(), 16);
    let mut xs: Vec<f64> = loads.iter().map(|l| l.x).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    assert_eq!(xs, vec![11.2, 13.2, 19.2, 21.2]);
    let total: f64 = loads.iter().map(|l| l.vertical).sum();
    assert!((total - 2.0 * 54_500.0 * 9.80665).abs() < 1e-6 * total);
    let f = rail_load_vector(&b.model, &b.assembled, &loads).expect("on the bridge");
    let r = solve_static(&b.model, &b.assembled, &f).expect("solves");
    let y = -r.midspan_vert_disp_m[0] * 1e3;
    println!("static mid-span deflection {y:.3} mm (target ≈ 10.1 mm)");
    // The calibration target (Table 4: y_s = 10.1 mm); achieved 10.088 mm.
    assert!((y - 10.1).abs() < 0.02, "{y} mm");
    let basis = modal_analysis(&b.model, &b.assembled, ModeRequest::Count(20)).expect("modes");
    let lat = basis
        .modes
        .iter()
        .find(|m| m.direction == Direction::Lateral)
        .expect("lateral");
    let ver = basis
        .modes
        .iter()
        .find(|m| m.direction == Direction::Vertical)
        .expect("vertical");
    println!(
        "first lateral {:.3} Hz, first vertical {:.3} Hz",
        lat.frequency_hz, ver.frequency_hz
    );
    // Targets: sway mode at 2 Hz (achieved 2.004 Hz); the first vertical
    // bending mode in 4–8 Hz, at the calibrated 5.664 Hz.
    assert!(
        (lat.frequency_hz - 2.0).abs() < 0.01,
        "{}",
        lat.frequency_hz
    );
    assert!((4.0..8.0).contains(&ver.frequency_hz));
    assert!(
        (ver.frequency_hz - 5.664).abs() < 0.002,
        "{}",
        ver.frequency_hz
    );
    // The lateral sway mode carries most of the lateral mass.
    assert!(lat.effective_mass[2] > 0.8 * basis.total_mass[2]);
}

#[test]
fn lrb_bridge_is_isolated_and_its_dashpots_follow_the_equivalent_model() {
    let rigid = prepare_bridge(
        &case_from_str(&act_truss("rigid"), "r.toml")
            .expect("valid")
            .bridge,
    )
    .expect("builds");
    let lrb = prepare_bridge(
        &case_from_str(
            &act_truss("lrb").replace(
                "support = \"lrb\"",
                "support = \"lrb\"\n        lrb = { model = \"equivalent-linear\" }",
            ),
            "l.toml",
        )
        .expect("valid")
        .bridge,
    )
    .expect("builds");
    let modes = |b: &vbcv::prepare::PreparedBridge| {
        modal_analysis(&b.model, &b.assembled, ModeRequest::Count(12)).expect("modes")
    };
    let (mr, ml) = (modes(&rigid), modes(&lrb));
    let lat = |m: &vbcv::reduction::modal::ModalBasis| {
        m.modes
            .iter()
            .find(|x| x.direction == Direction::Lateral)
            .expect("lateral")
            .omega
    };
    let (wr, wl) = (lat(&mr), lat(&ml));
    assert!(
        wl < 0.7 * wr,
        "isolation lowers the sway frequency: {wl} vs {wr}"
    );
    let p = vbcv::model::bearing::LrbParams::default();
    let e = p.equivalent();
    let mut links = 0;
    for el in &lrb.model.elements {
        if let ElementKind::Link { stiffness, damping } = &el.kind {
            links += 1;
            assert!((stiffness[0] - e.effective_stiffness).abs() < 1e-6);
            assert!((stiffness[2] - e.effective_stiffness).abs() < 1e-6);
            // c = 2 ξ_eff K_eff / ω at the isolated mode.
            let c = 2.0 * e.effective_damping_ratio * e.effective_stiffness / wl;
            assert!((damping[2] - c).abs() < 1e-9 * c, "{} vs {c}", damping[2]);
        }
    }
    assert_eq!(links, 4);
    // LRB raises the static vertical deflection a little (bearing
    // compliance is in series): compare.
    let case = case_from_str(&act_truss("rigid"), "act.toml").expect("valid");
    let loads = parked_vehicle_loads(&case, 32.4);
    let d = |b: &vbcv::prepare::PreparedBridge| {
        let f = rail_load_vector(&b.model, &b.assembled, &loads).expect("on");
        -solve_static(&b.model, &b.assembled, &f)
            .expect("solves")
            .midspan_vert_disp_m[0]
    };
    assert!(d(&lrb) > d(&rigid));
    let _ = assemble(&lrb.model).expect("assembles");
}
