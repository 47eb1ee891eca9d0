//! CMS against direct assembly (issue: "park a container vehicle on the
//! bridge; the lowest 10 coupled frequencies from CMS must agree within
//! 0.5 % with those of the directly assembled full finite-element model,
//! where the suspensions are springs to the rail").
//!
//! The vehicle stands still, undamped. On the CMS side the bridge is in its
//! free-interface modal coordinates q (Λ = diag ω²) and the vehicle in its
//! physical coordinates v; the wheelset coordinates w (per wheelset the mean
//! vertical and lateral rail displacement and the roll (y_L − y_R)/2b, as in
//! the stepper's `wheelset_rows`) follow the rails through the Hermite
//! interpolation weights W (w = W u):
//!
//! - (a) modal only: w = A q with A = W Φ;
//! - (b) the stepper's form: w = η, η = A q + G_r f with the static residual
//!   flexibility G_r = W (K⁻¹ − Φ Λ⁻¹ Φᵀ) Wᵀ, i.e. the strain energy
//!   ½ qᵀΛq + ½ (η − Aq)ᵀ G_r⁻¹ (η − Aq), DOFs [q, η, v];
//! - (c) dual-compatible Ritz basis [Φ, Ψ], Ψ = (K⁻¹ − ΦΛ⁻¹Φᵀ) Wᵀ: the
//!   residual attachment modes (M-orthogonal to Φ by construction) with
//!   their inertia kept, DOFs [q, p, v], w = A q + G_r p.
//!
//! The full model is the bridge FE model with the vehicle added as elements
//! (see [`add_container_vehicle`]); its lowest modes come from the sparse
//! Lanczos solver. A second, cheaper test does the same for a sprung mass
//! at mid-span of the verification beam, where the full model is the beam
//! plus one mass node on a spring link to the mid-span node (the massless
//! wheel is the rail point itself).
//!
//! The eigen forms above restate the coupling in matrix form; the
//! time-domain test at the end runs the real stepper (`CoupledStepper`)
//! with the same parked vehicle under support pulses against the same full
//! model integrated by a separately written Newmark
//! (`tests/support/full_coupled_reference.rs`), so that the stepper's own
//! coupling code is what is checked.

use faer::Mat;
use nalgebra::DMatrix;
use vbcv::input::BridgeSpec;
use vbcv::model::act_truss::ActTrussParams;
use vbcv::model::assembly::{Assembled, assemble, sparse_mul};
use vbcv::model::beam::BeamParams;
use vbcv::model::fe::{
    Element, ElementKind, FeModel, LumpedMass, Material, RailSide, Section, Support,
};
use vbcv::model::rail::interpolate;
use vbcv::model::vehicle::ContainerVehicleParams;
use vbcv::model::vehicle_matrices::VehicleMatrices;
use vbcv::prepare::{PreparedBridge, prepare_bridge};
use vbcv::reduction::eigen::{
    LanczosOptions, SpdSolver, lowest_eigenpairs_dense, lowest_eigenpairs_sparse,
};
use vbcv::reduction::modal::{ModeRequest, modal_analysis};
use vbcv::solver::coupled::bridge_modal;

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;
const G: f64 = 9.80665;

/// Interpolation rows W of the wheelset coordinates (one row per entry of
/// `w`, as (equation, weight) pairs), exactly as the stepper forms them.
fn contact_rows(
    bridge: &PreparedBridge,
    veh: &VehicleMatrices,
    line: u32,
    centre: f64,
) -> Vec<Vec<(usize, f64)>> {
    let (model, map) = (&bridge.model, &bridge.assembled.dof_map);
    let rail = |side| model.rail(line, side).expect("line has both rails");
    let mut rows = vec![Vec::new(); veh.n_wheel()];
    let b = veh.half_contact;
    for ws in &veh.wheelsets {
        let x = centre + ws.offset;
        let il = interpolate(model, map, rail(RailSide::Left), x);
        let ir = interpolate(model, map, rail(RailSide::Right), x);
        assert!(!il.is_off_bridge() && !ir.is_off_bridge());
        il.add_vertical(0.5, &mut rows[ws.y]);
        ir.add_vertical(0.5, &mut rows[ws.y]);
        if let Some(z) = ws.z {
            il.add_lateral(0.5, &mut rows[z]);
            ir.add_lateral(0.5, &mut rows[z]);
        }
        if let Some(r) = ws.roll {
            il.add_vertical(0.5 / b, &mut rows[r]);
            ir.add_vertical(-0.5 / b, &mut rows[r]);
        }
    }
    rows
}

/// Coupled frequencies (Hz) of the three CMS variants for one cut-off.
struct CmsResult {
    modes: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
}

fn dense_frequencies(k: &DMatrix<f64>, m: &DMatrix<f64>, count: usize) -> Vec<f64> {
    let n = k.nrows();
    // Exact symmetry for the solver's check.
    let kf = Mat::from_fn(n, n, |i, j| 0.5 * (k[(i, j)] + k[(j, i)]));
    let mf = Mat::from_fn(n, n, |i, j| 0.5 * (m[(i, j)] + m[(j, i)]));
    let with_mass = (0..n).filter(|&i| m[(i, i)] > 0.0).count();
    let pairs = lowest_eigenpairs_dense(kf.as_ref(), mf.as_ref(), count.min(with_mass))
        .expect("dense eigen");
    pairs
        .eigenvalues
        .iter()
        .map(|w2| w2.max(0.0).sqrt() / TWO_PI)
        .collect()
}

/// Place block `b` at (r, c) of `a`, adding.
fn add_block(a: &mut DMatrix<f64>, r: usize, c: usize, b: &DMatrix<f64>) {
    let mut v = a.view_mut((r, c), (b.nrows(), b.ncols()));
    v += b;
}

fn cms(
    bridge: &PreparedBridge,
    veh: &VehicleMatrices,
    line: u32,
    centre: f64,
    request: ModeRequest,
    count: usize,
) -> CmsResult {
    let (model, asm) = (&bridge.model, &bridge.assembled);
    let basis = modal_analysis(model, asm, request).expect("bridge modes");
    let bm = bridge_modal(model, asm, &basis, true).expect("bridge modal data");
    let k = bm.k;
    let lam: Vec<f64> = bm.omega.iter().map(|w| w * w).collect();
    let rows = contact_rows(bridge, veh, line, centre);
    let (nv, nw) = (veh.n_free(), veh.n_wheel());
    // A = W Φ and G_r = W G_r,bridge Wᵀ, from the library's interface data.
    let mut a = DMatrix::zeros(nw, k);
    let mut gr = DMatrix::zeros(nw, nw);
    for i in 0..nw {
        for &(e, w) in &rows[i] {
            let phi = bm.phi_row(e).expect("rail equation is an interface row");
            for s in 0..k {
                a[(i, s)] += w * phi[s];
            }
        }
        for j in 0..nw {
            let mut g = 0.0;
            for &(ea, wa) in &rows[i] {
                for &(eb, wb) in &rows[j] {
                    g += wa * wb * bm.residual_between(ea, eb);
                }
            }
            gr[(i, j)] = g;
        }
    }
    let gr = 0.5 * (&gr + gr.transpose());
    let lam_m = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(lam.clone()));
    let k_wv = veh.k_vw.transpose();

    // (a) modal only, DOFs [q, v].
    let fa = {
        let n = k + nv;
        let mut kk = DMatrix::zeros(n, n);
        let mut mm = DMatrix::zeros(n, n);
        add_block(&mut kk, 0, 0, &(&lam_m + a.transpose() * &veh.k_ww * &a));
        add_block(&mut kk, 0, k, &(a.transpose() * &k_wv));
        add_block(&mut kk, k, 0, &(&veh.k_vw * &a));
        add_block(&mut kk, k, k, &veh.k_vv);
        add_block(
            &mut mm,
            0,
            0,
            &(DMatrix::identity(k, k) + a.transpose() * &veh.m_ww * &a),
        );
        add_block(&mut mm, k, k, &veh.m_vv);
        dense_frequencies(&kk, &mm, count)
    };

    // (b) static residual flexibility, DOFs [q, η, v].
    let fb = {
        let h = gr
            .clone()
            .cholesky()
            .expect("residual flexibility is positive definite")
            .inverse();
        let n = k + nw + nv;
        let mut kk = DMatrix::zeros(n, n);
        let mut mm = DMatrix::zeros(n, n);
        add_block(&mut kk, 0, 0, &(&lam_m + a.transpose() * &h * &a));
        add_block(&mut kk, 0, k, &(-(a.transpose() * &h)));
        add_block(&mut kk, k, 0, &(-(&h * &a)));
        add_block(&mut kk, k, k, &(&h + &veh.k_ww));
        add_block(&mut kk, k, k + nw, &k_wv);
        add_block(&mut kk, k + nw, k, &veh.k_vw);
        add_block(&mut kk, k + nw, k + nw, &veh.k_vv);
        add_block(&mut mm, 0, 0, &DMatrix::identity(k, k));
        add_block(&mut mm, k, k, &veh.m_ww);
        add_block(&mut mm, k + nw, k + nw, &veh.m_vv);
        dense_frequencies(&kk, &mm, count)
    };

    // (c) residual attachment modes Ψ = (K⁻¹ − ΦΛ⁻¹Φᵀ) Wᵀ as Ritz vectors,
    // with their inertia. ΦᵀMΨ = 0 and ΨᵀKΨ = W Ψ = G_r by construction.
    let fc = {
        let n = asm.dof_map.len();
        let solver = SpdSolver::factor(asm.stiffness.as_ref()).expect("bridge K is SPD");
        let mut psi = vec![vec![0.0; n]; nw];
        for c in 0..nw {
            let col = &mut psi[c];
            for &(e, w) in &rows[c] {
                col[e] += w;
            }
            solver.solve_in_place(col);
            for (i, x) in col.iter_mut().enumerate() {
                let mut s = 0.0;
                for j in 0..k {
                    s += basis.shapes[(i, j)] * a[(c, j)] / lam[j];
                }
                *x -= s;
            }
        }
        // Cross-check W Ψ against the library's residual flexibility.
        for i in 0..nw {
            for j in 0..nw {
                let wpsi: f64 = rows[i].iter().map(|&(e, w)| w * psi[j][e]).sum();
                let scale = (gr[(i, i)] * gr[(j, j)]).sqrt();
                assert!(
                    (wpsi - gr[(i, j)]).abs() <= 1e-6 * scale,
                    "W Ψ ≠ G_r at ({i}, {j}): {wpsi:e} vs {:e}",
                    gr[(i, j)]
                );
            }
        }
        let mut mpsi = vec![vec![0.0; n]; nw];
        for c in 0..nw {
            sparse_mul(&asm.mass, &psi[c], &mut mpsi[c]);
        }
        let mut m_res = DMatrix::<f64>::zeros(nw, nw);
        for i in 0..nw {
            for j in 0..nw {
                m_res[(i, j)] = psi[i].iter().zip(&mpsi[j]).map(|(x, y)| x * y).sum();
            }
            // M-orthogonality to the retained modes.
            for s in 0..k {
                let d: f64 = (0..n).map(|r| basis.shapes[(r, s)] * mpsi[i][r]).sum();
                assert!(d.abs() <= 1e-6 * m_res[(i, i)].sqrt(), "ΦᵀMΨ = {d:e}");
            }
        }
        // Scale Ψ to unit generalized mass for conditioning.
        let sc = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            nw,
            (0..nw).map(|i| 1.0 / m_res[(i, i)].sqrt()),
        ));
        let k_res = &sc * &gr * &sc;
        let m_res = &sc * &m_res * &sc;
        let nb = k + nw;
        let mut t = DMatrix::zeros(nw, nb);
        add_block(&mut t, 0, 0, &a);
        add_block(&mut t, 0, k, &(&gr * &sc));
        let n = nb + nv;
        let mut kk = DMatrix::zeros(n, n);
        let mut mm = DMatrix::zeros(n, n);
        add_block(&mut kk, 0, 0, &lam_m);
        add_block(&mut kk, k, k, &k_res);
        add_block(&mut kk, 0, 0, &(t.transpose() * &veh.k_ww * &t));
        add_block(&mut kk, 0, nb, &(t.transpose() * &k_wv));
        add_block(&mut kk, nb, 0, &(&veh.k_vw * &t));
        add_block(&mut kk, nb, nb, &veh.k_vv);
        add_block(&mut mm, 0, 0, &DMatrix::identity(k, k));
        add_block(&mut mm, k, k, &m_res);
        add_block(&mut mm, 0, 0, &(t.transpose() * &veh.m_ww * &t));
        add_block(&mut mm, nb, nb, &veh.m_vv);
        dense_frequencies(&kk, &mm, count)
    };
    CmsResult {
        modes: k,
        a: fa,
        b: fb,
        c: fc,
    }
}

/// Lowest `count` frequencies (Hz) of an assembled model, sparse Lanczos.
fn full_frequencies(asm: &Assembled, count: usize) -> Vec<f64> {
    let pairs = lowest_eigenpairs_sparse(
        asm.stiffness.as_ref(),
        asm.mass.as_ref(),
        count,
        // The default tol = 1e-9 (relative to ‖Kφ‖) lies below the round-off
        // floor of Kφ for a model with near-rigid arms (the attained
        // residuals are ≈ 0.3–1 ε‖|K||φ|‖, i.e. 2e-9 to 7e-8 of ‖Kφ‖), and
        // the solver would report NoConvergence; 1e-7 is still far tighter
        // than needed for frequencies (their error is of order tol²).
        &LanczosOptions {
            tol: 1e-7,
            ..LanczosOptions::default()
        },
    )
    .expect("full-model eigen");
    pairs
        .eigenvalues
        .iter()
        .map(|w2| w2.max(0.0).sqrt() / TWO_PI)
        .collect()
}

fn max_rel(a: &[f64], reference: &[f64], n: usize) -> f64 {
    (0..n)
        .map(|i| (a[i] - reference[i]).abs() / reference[i])
        .fold(0.0, f64::max)
}

/// Helper that adds the vehicle elements to a cloned bridge model.
struct Builder<'a> {
    m: &'a mut FeModel,
    arm_section: usize,
    arm_material: usize,
}

impl Builder<'_> {
    fn node(&mut self, p: [f64; 3]) -> usize {
        self.m.add_node(p)
    }

    /// A massless, practically rigid frame member.
    fn arm(&mut self, a: usize, b: usize) {
        let (pa, pb) = (self.m.nodes[a].position, self.m.nodes[b].position);
        let d = [pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]];
        // Orientation: global y unless the arm is (nearly) vertical.
        let horizontal = (d[0] * d[0] + d[2] * d[2]).sqrt();
        let orientation = if horizontal > 1e-3 * d[1].abs() {
            [0.0, 1.0, 0.0]
        } else {
            [1.0, 0.0, 0.0]
        };
        self.m.elements.push(Element {
            nodes: [a, b],
            kind: ElementKind::Frame {
                section: self.arm_section,
                material: self.arm_material,
                orientation,
            },
            group: "vehicle-arm".into(),
        });
    }

    fn link(&mut self, a: usize, b: usize, k: [f64; 3], group: &str) {
        self.m.elements.push(Element {
            nodes: [a, b],
            kind: ElementKind::Link {
                stiffness: [k[0], k[1], k[2], 0.0, 0.0, 0.0],
                damping: [0.0; 6],
            },
            group: group.into(),
        });
    }

    fn fix(&mut self, node: usize, fixed: [bool; 6]) {
        self.m.supports.push(Support { node, fixed });
    }

    fn mass(&mut self, node: usize, mass: f64, inertia: [f64; 3]) {
        self.m.masses.push(LumpedMass {
            node,
            mass,
            inertia,
        });
    }
}

/// The rail node of `line`/`side` at x (must be a node: the Hermite
/// interpolation is then exact and both models see the same kinematics).
fn rail_node_at(model: &FeModel, line: u32, side: RailSide, x: f64) -> usize {
    let rail = model.rail(line, side).expect("rail");
    let n = *rail
        .nodes
        .iter()
        .min_by(|&&a, &&b| {
            let da = (model.nodes[a].position[0] - x).abs();
            let db = (model.nodes[b].position[0] - x).abs();
            da.total_cmp(&db)
        })
        .expect("rail has nodes");
    let dx = (model.nodes[n].position[0] - x).abs();
    assert!(
        dx < 1e-9,
        "axle at x = {x} is {dx} m off the nearest rail node"
    );
    n
}

/// The container vehicle as finite elements on a copy of the bridge.
///
/// - Body and bogie CG nodes carry the mass and the inertias (about x, y,
///   z = roll, yaw, pitch); their ux is fixed (the vehicle model has no
///   longitudinal DOF), leaving y, z, roll, yaw, pitch.
/// - Massless rigid arms (E·A, E·I 10⁴ × the stiffest bridge member's) join
///   each CG node to its spring attachment points; the secondary (body ↔
///   bogie) and primary (bogie ↔ axle) springs are translational links
///   (kx, ky, kz) between coincident attachment nodes, at the heights of
///   [`VehicleMatrices::container_vehicle`] above the rail top.
/// - Wheelset: a node at the axle centre (height r₀) with the wheelset mass
///   and roll inertia, ux, yaw and pitch fixed (the vehicle model's
///   wheelset has only y, z, roll; its points have u_x = 0), so it has no
///   spin mechanism. Rigid arms to the primary points (±half_primary_spacing)
///   and to two wheel points at ±b (b = half contact distance) at axle
///   height; each wheel point is joined to the rail node below by a stiff
///   vertical-only link: y = (y_L + y_R)/2, φ = (y_L − y_R)/2b.
/// - The lateral coordinate must be the mean of the two rails' lateral
///   displacements (not a constraint z_L = z_R, which two stiff lateral
///   links would impose): a massless rigid lever along x (mid node with ux,
///   uy, rx, rz fixed, so only uz and yaw are free) has its ends linked
///   laterally to the left and the right rail node and its middle linked
///   laterally to the axle centre: z = (z_L + z_R)/2.
///
/// No DOF the CMS model lacks carries mass, so no extra low mode appears.
fn add_container_vehicle(
    model: &mut FeModel,
    p: &ContainerVehicleParams,
    half_contact: f64,
    line: u32,
    centre: f64,
    penalty: f64,
) {
    let (mut ea, mut ei, mut gj) = (0.0f64, 0.0f64, 0.0f64);
    for el in &model.elements {
        if let ElementKind::Frame {
            section, material, ..
        } = el.kind
        {
            let (s, m) = (&model.sections[section], &model.materials[material]);
            ea = ea.max(m.youngs_modulus * s.area);
            ei = ei.max(m.youngs_modulus * s.iy.max(s.iz));
            gj = gj.max(m.shear_modulus * s.j);
        }
    }
    let boost = 1.0e4;
    let e_arm = 2.0e11;
    let g_arm = 8.0e10;
    model.materials.push(Material {
        name: "vehicle-rigid".into(),
        youngs_modulus: e_arm,
        shear_modulus: g_arm,
        density: 0.0,
    });
    model.sections.push(Section {
        name: "vehicle-rigid".into(),
        area: boost * ea / e_arm,
        iy: boost * ei / e_arm,
        iz: boost * ei / e_arm,
        j: boost * gj / g_arm,
        extra_mass_per_length: 0.0,
    });
    let arm_material = model.materials.len() - 1;
    let arm_section = model.sections.len() - 1;
    // Rail geometry under the vehicle.
    let xs = p.axle_offsets().map(|o| centre + o);
    let left0 = rail_node_at(model, line, RailSide::Left, xs[0]);
    let right0 = rail_node_at(model, line, RailSide::Right, xs[0]);
    let y_rail = model.nodes[left0].position[1];
    let zc = 0.5 * (model.nodes[left0].position[2] + model.nodes[right0].position[2]);
    let gauge_half = 0.5 * (model.nodes[right0].position[2] - model.nodes[left0].position[2]);
    assert!((gauge_half - half_contact).abs() < 1e-9);
    let mut b = Builder {
        m: model,
        arm_section,
        arm_material,
    };
    let free_x = [true, false, false, false, false, false];
    let h = |height: f64| y_rail + height;
    let body = b.node([centre, h(p.body_cg_height), zc]);
    b.fix(body, free_x);
    b.mass(
        body,
        p.car_body_mass + p.container_mass,
        [
            p.body_roll_inertia,
            p.body_yaw_inertia,
            p.body_pitch_inertia,
        ],
    );
    let ks = [p.secondary_kx, p.secondary_ky, p.secondary_kz];
    let kp = [p.primary_kx, p.primary_ky, p.primary_kz];
    for xb in [p.half_bogie_distance, -p.half_bogie_distance] {
        let bx = centre + xb;
        let bogie = b.node([bx, h(p.bogie_cg_height), zc]);
        b.fix(bogie, free_x);
        b.mass(
            bogie,
            p.bogie_mass,
            [
                p.bogie_roll_inertia,
                p.bogie_yaw_inertia,
                p.bogie_pitch_inertia,
            ],
        );
        for side in [-1.0, 1.0] {
            let pos = [
                bx,
                h(p.secondary_height),
                zc + side * p.half_secondary_spacing,
            ];
            let on_body = b.node(pos);
            let on_bogie = b.node(pos);
            b.arm(body, on_body);
            b.arm(bogie, on_bogie);
            b.link(on_body, on_bogie, ks, "secondary");
        }
        for xa in [p.half_wheelbase, -p.half_wheelbase] {
            let ax = bx + xa;
            let ya = h(p.wheel_radius);
            let axle = b.node([ax, ya, zc]);
            // ux, yaw (ry) and pitch/spin (rz) fixed.
            b.fix(axle, [true, false, false, false, true, true]);
            b.mass(axle, p.wheelset_mass, [p.wheelset_roll_inertia, 0.0, 0.0]);
            for side in [-1.0, 1.0] {
                let pos = [ax, ya, zc + side * p.half_primary_spacing];
                let on_bogie = b.node(pos);
                let on_axle = b.node(pos);
                b.arm(bogie, on_bogie);
                b.arm(axle, on_axle);
                b.link(on_bogie, on_axle, kp, "primary");
            }
            let rail_l = rail_node_at(b.m, line, RailSide::Left, ax);
            let rail_r = rail_node_at(b.m, line, RailSide::Right, ax);
            // Vertical: wheel points at ±b on the axle.
            for (side, rail) in [(-1.0, rail_l), (1.0, rail_r)] {
                let wheel = b.node([ax, ya, zc + side * half_contact]);
                b.arm(axle, wheel);
                b.link(wheel, rail, [0.0, penalty, 0.0], "wheel-rail-vertical");
            }
            // Lateral: averaging lever.
            let mid = b.node([ax, ya, zc]);
            b.fix(mid, [true, true, false, true, false, true]);
            let ends = [b.node([ax - 0.5, ya, zc]), b.node([ax + 0.5, ya, zc])];
            for (end, rail) in ends.into_iter().zip([rail_l, rail_r]) {
                b.arm(mid, end);
                b.link(end, rail, [0.0, 0.0, penalty], "wheel-rail-lateral");
            }
            b.link(mid, axle, [0.0, 0.0, penalty], "wheel-rail-lateral");
        }
    }
}

fn print_table(title: &str, full: &[f64], cms: &[(&str, &[f64])], n: usize) {
    println!("{title}");
    let mut head = format!("{:>4} {:>10}", "#", "full (Hz)");
    for (name, _) in cms {
        head += &format!(" {:>10} {:>9}", format!("{name} (Hz)"), "Δ (%)");
    }
    println!("{head}");
    let n = cms
        .iter()
        .fold(n.min(full.len()), |n, (_, f)| n.min(f.len()));
    for i in 0..n {
        let mut line = format!("{:>4} {:>10.5}", i + 1, full[i]);
        for (_, f) in cms {
            line += &format!(
                " {:>10.5} {:>+9.4}",
                f[i],
                100.0 * (f[i] - full[i]) / full[i]
            );
        }
        println!("{line}");
    }
}

#[test]
fn container_vehicle_on_act_truss_cms_matches_full_fe_model() {
    const MATCH: usize = 10;
    const COUNT: usize = 20;
    let bridge =
        prepare_bridge(&BridgeSpec::ActTruss(Box::<ActTrussParams>::default())).expect("act-truss");
    // Axles on rail nodes (panel points, 2.7 m apart): 10.8, 13.5, 18.9, 21.6.
    let p = ContainerVehicleParams {
        half_bogie_distance: 4.05,
        half_wheelbase: 1.35,
        ..ContainerVehicleParams::default()
    };
    let (line, centre) = (1u32, 16.2);
    let veh = VehicleMatrices::container_vehicle(&p, G);

    let mut full_model = bridge.model.clone();
    add_container_vehicle(&mut full_model, &p, veh.half_contact, line, centre, 1.0e12);
    let full_asm = assemble(&full_model).expect("full model assembles");
    // The vehicle adds exactly its 27 DOFs with mass (15 free, 12 wheelset
    // coordinates); everything else it adds is massless.
    let with_mass = |a: &Assembled| {
        vbcv::model::assembly::diagonal(&a.mass)
            .iter()
            .filter(|&&m| m > 0.0)
            .count()
    };
    assert_eq!(
        with_mass(&full_asm),
        with_mass(&bridge.assembled) + veh.n_free() + veh.n_wheel()
    );
    let full = full_frequencies(&full_asm, COUNT);

    let mut summary = Vec::new();
    let mut at_40 = None;
    for f_cut in [20.0, 40.0, 80.0] {
        let r = cms(
            &bridge,
            &veh,
            line,
            centre,
            ModeRequest::MaxFrequency(f_cut),
            COUNT,
        );
        let errs = [
            max_rel(&r.a, &full, MATCH),
            max_rel(&r.b, &full, MATCH),
            max_rel(&r.c, &full, MATCH),
        ];
        summary.push((f_cut, r.modes, errs));
        if f_cut == 40.0 {
            at_40 = Some(r);
        }
    }
    let r = at_40.expect("40 Hz run");
    print_table(
        &format!(
            "container vehicle on the act-truss, CMS with {} modes (≤ 40 Hz) vs full FE ({} DOFs)",
            r.modes,
            full_asm.dof_map.len()
        ),
        &full,
        &[("a", &r.a), ("b", &r.b), ("c", &r.c)],
        COUNT,
    );
    println!("max |Δ| over the lowest {MATCH}, by cut-off:");
    for (f, k, e) in &summary {
        println!(
            "  {f:>5.1} Hz ({k:>3} modes): a {:.4} %, b {:.4} %, c {:.4} %",
            100.0 * e[0],
            100.0 * e[1],
            100.0 * e[2]
        );
    }
    let (_, _, e40) = summary[1];
    assert!(
        e40[1] < 0.005,
        "variant (b) differs by {:.4} %",
        100.0 * e40[1]
    );
    assert!(e40[1] <= e40[0], "(b) is not at least as close as (a)");
    assert!(
        e40[2] < 0.005,
        "variant (c) differs by {:.4} %",
        100.0 * e40[2]
    );
    // The bogie modes above the lowest ten pair up as well.
    let all = max_rel(&r.b, &full, COUNT);
    assert!(all < 0.005, "(b) over {COUNT} modes: {:.4} %", 100.0 * all);
}

#[test]
fn sprung_mass_at_midspan_of_beam_cms_matches_full_fe_model() {
    const MATCH: usize = 5;
    let spec = BridgeSpec::Beam(BeamParams {
        span: 25.0,
        ei: 8.535e10,
        ei_lateral: None,
        mass_per_length: 2303.0,
        elements: 20,
        damping_ratio: 0.0,
    });
    let bridge = prepare_bridge(&spec).expect("beam");
    // A heavy sprung mass (10 % of the beam) tuned near the first bending
    // mode (15.3 Hz), so the two couple strongly.
    let (mass, k) = (5750.0, 5.0e7);
    let veh = VehicleMatrices::sprung_mass(mass, k, 0.0, G);
    let centre = 12.5;
    let mut full_model = bridge.model.clone();
    let mid = rail_node_at(&full_model, 1, RailSide::Left, centre);
    assert_eq!(mid, full_model.midspan_nodes[0]);
    let body = full_model.add_node([centre, 1.0, 0.0]);
    full_model.supports.push(Support {
        node: body,
        fixed: [true, false, true, false, false, false],
    });
    full_model.masses.push(LumpedMass {
        node: body,
        mass,
        inertia: [0.0; 3],
    });
    full_model.elements.push(Element {
        nodes: [mid, body],
        kind: ElementKind::Link {
            stiffness: [0.0, k, 0.0, 0.0, 0.0, 0.0],
            damping: [0.0; 6],
        },
        group: "suspension".into(),
    });
    let full_asm = assemble(&full_model).expect("full model assembles");
    let full = full_frequencies(&full_asm, 8);
    let r = cms(
        &bridge,
        &veh,
        1,
        centre,
        ModeRequest::MaxFrequency(150.0),
        8,
    );
    print_table(
        &format!(
            "sprung mass on the beam, CMS with {} modes (≤ 150 Hz)",
            r.modes
        ),
        &full,
        &[("a", &r.a), ("b", &r.b), ("c", &r.c)],
        8,
    );
    let ea = max_rel(&r.a, &full, MATCH);
    let eb = max_rel(&r.b, &full, MATCH);
    let ec = max_rel(&r.c, &full, MATCH);
    println!(
        "max |Δ| over the lowest {MATCH}: a {:.5} %, b {:.5} %, c {:.5} %",
        100.0 * ea,
        100.0 * eb,
        100.0 * ec
    );
    assert!(eb < 0.001, "variant (b) differs by {:.5} %", 100.0 * eb);
    assert!(eb <= ea);
    assert!(ec < 0.001, "variant (c) differs by {:.5} %", 100.0 * ec);
}

/// Support motion (vertical, lateral) as a function of time.
struct Shaking<'a>(&'a dyn Fn(f64) -> [f64; 2]);

impl vbcv::solver::coupled::EnvironmentInput for Shaking<'_> {
    fn ground_acceleration(&self, t: f64) -> [f64; 2] {
        (self.0)(t)
    }
    fn add_bridge_modal_force(&self, _: f64, _: &mut [f64]) {}
    fn add_vehicle_force(&self, _: usize, _: f64, _: f64, _: f64, _: &mut [f64]) {}
}

/// The parked container vehicle of the frequency test, in the time domain
/// and through the real stepper (`CoupledStepper`, kinematic contact,
/// modes plus static residual flexibility), against the same directly
/// assembled full FE model (vehicle as elements, stiff contact links)
/// integrated by a separately written average-acceleration Newmark
/// (`newmark_base_excited`): both undamped, shaken by two support pulses
/// (vertical, lateral) from rest and then vibrating freely.
#[test]
fn parked_container_vehicle_through_the_stepper_matches_the_full_fe_model() {
    use crate::support::full_coupled_reference::newmark_base_excited;
    use vbcv::response::HistoryRecorder;
    use vbcv::solver::coupled::{
        ApproachJoint, CoupledProblem, CoupledStepper, Kinematics, PlacedVehicle, RunStatus,
        SmoothTrack,
    };
    use vbcv::solver::newmark::Newmark;
    let bridge = prepare_bridge(&BridgeSpec::ActTruss(Box::new(ActTrussParams {
        damping_ratio: 0.0,
        ..ActTrussParams::default()
    })))
    .expect("act-truss");
    let p = ContainerVehicleParams {
        half_bogie_distance: 4.05,
        half_wheelbase: 1.35,
        primary_cx: 0.0,
        primary_cy: 0.0,
        primary_cz: 0.0,
        secondary_cx: 0.0,
        secondary_cy: 0.0,
        secondary_cz: 0.0,
        ..ContainerVehicleParams::default()
    };
    let (line, centre) = (1u32, 16.2);
    let veh = VehicleMatrices::container_vehicle(&p, G);
    assert!(veh.c_vv.iter().all(|&c| c == 0.0));
    // Pulses A sin(2πt/T) sin²(πt/T) for t ≤ T: vertical 0.8 m/s², T =
    // 0.2 s (near the first vertical mode); lateral 1.5 m/s², T = 0.5 s.
    let pulse = |t: f64, a: f64, tp: f64| {
        if t >= tp {
            0.0
        } else {
            let s = (std::f64::consts::PI * t / tp).sin();
            a * (TWO_PI * t / tp).sin() * s * s
        }
    };
    let ground = |t: f64| [pulse(t, 0.8, 0.2), pulse(t, 1.5, 0.5)];
    let (dt, steps) = (0.001, 2500);
    // The full model.
    let mut full_model = bridge.model.clone();
    let body = full_model.nodes.len();
    add_container_vehicle(&mut full_model, &p, veh.half_contact, line, centre, 1.0e12);
    let full_asm = assemble(&full_model).expect("full model assembles");
    let map = &full_asm.dof_map;
    let mid = bridge.model.midspan_nodes[0];
    let wheels: Vec<(usize, usize, f64)> = full_model
        .elements
        .iter()
        .filter(|e| e.group == "wheel-rail-vertical")
        .map(|e| match e.kind {
            ElementKind::Link { stiffness, .. } => (e.nodes[0], e.nodes[1], stiffness[1]),
            _ => unreachable!(),
        })
        .collect();
    assert_eq!(wheels.len(), 8);
    // Per step: mid-span (vertical, lateral) displacement, body (vertical,
    // lateral) absolute acceleration, the 8 dynamic wheel loads (down).
    let mut full: Vec<Vec<f64>> = Vec::new();
    newmark_base_excited(&full_asm, dt, steps, &ground, &mut |t, u, ua| {
        let at = |v: &[f64], n: usize, d: usize| map.eq(n, d).map_or(0.0, |e| v[e]);
        let ag = ground(t);
        let mut row = vec![
            at(u, mid, 1),
            at(u, mid, 2),
            at(ua, body, 1) + ag[0],
            at(ua, body, 2) + ag[1],
        ];
        // Link force on the rail node (upward) k (u_wheel − u_rail).
        row.extend(
            wheels
                .iter()
                .map(|&(w, r, k)| -k * (at(u, w, 1) - at(u, r, 1))),
        );
        full.push(row);
    });
    let mut summary = Vec::new();
    for fmax in [20.0, 40.0, 80.0] {
        let basis = modal_analysis(
            &bridge.model,
            &bridge.assembled,
            ModeRequest::MaxFrequency(fmax),
        )
        .expect("modes");
        let modal = bridge_modal(&bridge.model, &bridge.assembled, &basis, true).expect("modal");
        let vehicles = [PlacedVehicle {
            matrices: veh.clone(),
            // Parked: a creeping speed that moves it 2.5 nm in the run.
            kinematics: Kinematics {
                entry: centre,
                speed: 1e-9,
                sign: 1.0,
                stop: None,
                start_fade: 0.0,
            },
            line,
            hunting_index: None,
        }];
        let problem = CoupledProblem {
            model: &bridge.model,
            assembled: &bridge.assembled,
            bridge: &modal,
            vehicles: &vehicles,
            newmark: Newmark::new(dt, 0.5, 0.25),
            steps,
            approach: ApproachJoint {
                transition: 3.0,
                rail_bending: 2.0,
            },
            initial_modal_state: None,
        };
        let mut rec = HistoryRecorder::default();
        let status =
            CoupledStepper::new(&problem).run(&problem, &SmoothTrack, &Shaking(&ground), &mut rec);
        assert_eq!(status, RunStatus::Ok);
        assert_eq!(rec.steps.len(), full.len());
        let s0 = &rec.steps[0];
        let st: Vec<Vec<f64>> = rec
            .steps
            .iter()
            .map(|s| {
                let mut row = vec![
                    s.midspan_vert_disp[0] - s0.midspan_vert_disp[0],
                    s.midspan_lat_disp[0] - s0.midspan_lat_disp[0],
                    s.body_vert_acc[0],
                    s.body_lat_acc[0],
                ];
                for (i, c) in s.contact.iter().enumerate() {
                    let p0 = 0.5 * veh.wheelsets[i].static_load;
                    row.push(c.1 - p0);
                    row.push(c.2 - p0);
                }
                row
            })
            .collect();
        // max |Δ| / peak per quantity (the wheel loads together).
        let err = |cols: std::ops::Range<usize>| {
            let (mut d, mut pk) = (0.0f64, 0.0f64);
            for (a, b) in st.iter().zip(&full) {
                for c in cols.clone() {
                    d = d.max((a[c] - b[c]).abs());
                    pk = pk.max(b[c].abs());
                }
            }
            d / pk
        };
        let e = [err(0..1), err(1..2), err(2..3), err(3..4), err(4..12)];
        println!(
            "parked vehicle, stepper with modes to {fmax} Hz ({} modes) vs full FE: history \
             difference / peak: mid-span vertical {:.2e}, lateral {:.2e}; body vertical acc \
             {:.2e}, lateral {:.2e}; wheel loads {:.2e}",
            basis.len(),
            e[0],
            e[1],
            e[2],
            e[3],
            e[4]
        );
        summary.push(e);
    }
    // Measured (history difference / peak), modes to 20, 40, 80 Hz:
    // mid-span vertical 2.6e-3, 4.5e-4, 1.4e-5; lateral 1.1e-4, 1.4e-5,
    // 1.1e-5; body vertical acceleration 2.9e-3, 3.1e-4, 3.5e-5; lateral
    // 3.8e-5, 1.0e-5, 8.5e-6; wheel loads 5.6e-3, 4.4e-3, 4.2e-3 (their
    // floor: the full model's wheelsets on the 10¹² N/m contact links
    // vibrate at kHz, undamped by the trapezoidal rule at 1 ms).
    let tol = [
        [8e-3, 4e-4, 9e-3, 1.2e-4, 1.7e-2],
        [1.5e-3, 5e-5, 1e-3, 3e-5, 1.3e-2],
        [5e-5, 4e-5, 1.2e-4, 3e-5, 1.3e-2],
    ];
    for (e, t) in summary.iter().zip(&tol) {
        for (q, (&eq, &tq)) in e.iter().zip(t).enumerate() {
            assert!(eq < tq, "quantity {q}: {eq:.3e} (tolerance {tq:.1e})");
        }
    }
    for (q, (&e40, &e20)) in summary[1].iter().zip(&summary[0]).take(4).enumerate() {
        assert!(e40 < 0.4 * e20, "quantity {q} must converge with modes");
    }
}
