//! The directly assembled full FE model of a bridge coupled with container
//! vehicles on the elastic wheel–rail contact, integrated by its own
//! average-acceleration Newmark with Newton on the bilinear bearing forces
//! (docs/DESIGN.md §3.1–§3.3, §5, §8.2): the independent reference of
//! `tests/verification/full_coupled.rs`.
//!
//! Nothing of the stepper's coupling is used. From the library come only
//! the assembled K, M and link dampers of the bridge (verified in §8.1),
//! the vehicles' own M, C, K (`VehicleMatrices`, kinematic-contact form,
//! verified in §8.2), the sparse Cholesky solver, and the excitations
//! (irregularity and hunting through `TrackInput`, the ground
//! acceleration as a function). Written here again:
//!
//! - the rails at the moving wheels: Hermite cubics of the rail frame
//!   elements, and beyond a deck end the approach joint
//!   u = s(d) u_e + r(d) θ_e (x − x_e) with the C² fade ξ³(10 − 15ξ + 6ξ²);
//! - the wheelset coordinates (η_y = (v_L + v_R)/2, η_z = (w_L + w_R)/2,
//!   η_φ = (v_L − v_R)/2b) and Eq. 3's contact points u_c = η + r, with
//!   ṙ = ẋ r′ by central differences over ±0.1 m (the model's definition,
//!   §3.3);
//! - the elastic contact: the wheelsets are free DOFs with their mass; per
//!   wheel a Hertz spring k_H = 3 P₀^{1/3}/(2G), G = 4.57·10⁻⁸ R^{−0.149}
//!   (2 k_H on η_y, 2 k_H b² on η_φ); laterally the gravitational
//!   stiffness W ε / b and Kalker's creep dashpot 2 f₂₂ / v;
//! - the bridge: every DOF, C = αM + βK + C_links, K_eff = a₀M + a₁C + K
//!   factorised once. Its compliance at the rail DOFs and the bearing
//!   pairs (K_eff⁻¹ columns, computed once) condenses the bridge exactly
//!   onto the contact coordinates and the bearing pseudo-forces — a Schur
//!   complement, no modes — so each step is one dense system over the
//!   vehicles' DOFs, the contact coordinates and the bearing pseudo-forces
//!   r = f(δ) − K_u δ, solved by Newton with its exact Jacobian; then one
//!   sparse solve gives the whole bridge.

use faer::sparse::{SparseColMat, Triplet};
use nalgebra::{DMatrix, DVector};
use vbcv::model::assembly::sparse_mul;
use vbcv::model::bearing::LrbParams;
use vbcv::model::fe::{FeModel, Rail, RailSide};
use vbcv::model::vehicle_matrices::VehicleMatrices;
use vbcv::prepare::PreparedBridge;
use vbcv::reduction::eigen::SpdSolver;
use vbcv::solver::coupled::TrackInput;

/// The bearing deformation rows B (δ = B u) over equations, two per
/// bearing (x, then z): the upper node minus the column top.
pub fn bearing_rows(
    model: &FeModel,
    a: &vbcv::model::assembly::Assembled,
) -> Vec<Vec<(usize, f64)>> {
    let mut brows = Vec::new();
    for b in &model.bearings {
        let el = &model.elements[b.element];
        for d in [0usize, 2] {
            let mut row = Vec::new();
            if let Some(e) = a.dof_map.eq(el.nodes[1], d) {
                row.push((e, 1.0));
            }
            if let Some(e) = a.dof_map.eq(el.nodes[0], d) {
                row.push((e, -1.0));
            }
            brows.push(row);
        }
    }
    brows
}

/// The bilinear law with a circular yield surface (docs/DESIGN.md §3.1),
/// written again for the full-model references: radial return from the
/// plastic deformation `up` to the deformation `d`; (force, tangent, new
/// up).
pub fn law_again(p: &LrbParams, up: [f64; 2], d: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2], [f64; 2]) {
    let (ku, kd, qd) = (
        p.elastic_stiffness,
        p.post_yield_stiffness,
        p.characteristic_strength,
    );
    let k1 = ku - kd;
    let tr = [k1 * (d[0] - up[0]), k1 * (d[1] - up[1])];
    let nrm = (tr[0] * tr[0] + tr[1] * tr[1]).sqrt();
    if nrm <= qd {
        return (
            [kd * d[0] + tr[0], kd * d[1] + tr[1]],
            [[ku, 0.0], [0.0, ku]],
            up,
        );
    }
    let n = [tr[0] / nrm, tr[1] / nrm];
    let s = k1 * qd / nrm;
    let lam = (nrm - qd) / k1;
    (
        [kd * d[0] + qd * n[0], kd * d[1] + qd * n[1]],
        [
            [kd + s * (1.0 - n[0] * n[0]), -s * n[0] * n[1]],
            [-s * n[0] * n[1], kd + s * (1.0 - n[1] * n[1])],
        ],
        [up[0] + lam * n[0], up[1] + lam * n[1]],
    )
}

/// The elastic contact of one vehicle, per wheel and per wheelset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactSprings {
    /// Linearised Hertz stiffness of one wheel (N/m).
    pub hertz: f64,
    /// Kalker's lateral creep coefficient f₂₂ of one wheel (N).
    pub creep: f64,
    /// Lateral gravitational stiffness of one wheelset (N/m).
    pub gravitational: f64,
}

impl ContactSprings {
    /// The springs of docs/DESIGN.md §3.3 from the axle load W (N), the
    /// wheel radius R (m), the half contact distance b (m), f₂₂ (N) and
    /// the contact-angle parameter ε: k_H = 3 P₀^{1/3}/(2G) at the static
    /// wheel load P₀ = W/2, G = 4.57·10⁻⁸ R^{−0.149}; k_g = W ε / b.
    pub fn from_formulas(axle_load: f64, radius: f64, b: f64, f22: f64, eps: f64) -> Self {
        let g = 4.57e-8 * radius.powf(-0.149);
        Self {
            hertz: 3.0 * (0.5 * axle_load).powf(1.0 / 3.0) / (2.0 * g),
            creep: f22,
            gravitational: axle_load * eps / b,
        }
    }
}

/// One vehicle of the reference.
#[derive(Clone, Debug)]
pub struct RefVehicle {
    /// Its matrices in the kinematic-contact form (free DOFs v, wheelset
    /// coordinates w), from the library.
    pub matrices: VehicleMatrices,
    /// Its contact.
    pub springs: ContactSprings,
    /// Line (1-based), centre at t = 0 (m), speed (m/s), direction (±1).
    pub line: u32,
    /// Centre at t = 0 (m).
    pub entry: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// +1 running towards +x, −1 towards −x.
    pub sign: f64,
    /// Global index of its first wheelset for the hunting draws.
    pub hunting: Option<usize>,
    /// Travel (m) over which each wheelset's prescribed r fades in from
    /// zero (the case's `start_fade_m`; 0: none).
    pub start_fade: f64,
}

/// The reference problem.
pub struct FullCoupled<'a> {
    /// The bridge (bearings, if any, are links at K_u in its K).
    pub bridge: &'a PreparedBridge,
    /// Rayleigh α, β of the modal model (the same damping matrix).
    pub rayleigh: (f64, f64),
    /// Whether the bearings follow the bilinear law (else linear links).
    pub bilinear: bool,
    /// The vehicles.
    pub vehicles: Vec<RefVehicle>,
    /// The approach joint's load-sharing and rail bending lengths (m).
    pub joint: (f64, f64),
    /// Step (s) and number of steps.
    pub dt: f64,
    /// Number of steps after t = 0.
    pub steps: usize,
    /// Rows ρ (length: the bridge's equations) whose products ρ·ü with
    /// the relative acceleration are reported per step (e.g. a modal
    /// projection φ_midᵀ Φᵀ M of the acceleration).
    pub acc_rows: Vec<Vec<f64>>,
}

/// One step's outputs (same meaning as the stepper's `StepOutput`).
#[derive(Clone, Debug, Default)]
pub struct RefStep {
    /// Time (s).
    pub t: f64,
    /// Per line: mid-span vertical and lateral displacement relative to
    /// the ground (m).
    pub mid_disp: Vec<[f64; 2]>,
    /// Per line: mid-span absolute vertical and lateral acceleration.
    pub mid_acc: Vec<[f64; 2]>,
    /// Per bearing: horizontal deformation (x, z) (m).
    pub bearing: Vec<[f64; 2]>,
    /// Per vehicle: car-body absolute vertical and lateral acceleration.
    pub body_acc: Vec<[f64; 2]>,
    /// Per wheelset: wheel loads P_L, P_R (N, down) and lateral force Q.
    pub contact: Vec<[f64; 3]>,
    /// Per wheelset: (|vertical| + |roll·b|, |lateral|) wheel–rail
    /// relative displacement (m).
    pub wheel_rail: Vec<[f64; 2]>,
    /// Per wheelset: on the deck.
    pub on_deck: Vec<bool>,
    /// ρ·ü for each of [`FullCoupled::acc_rows`].
    pub acc_rows: Vec<f64>,
}

/// Average-acceleration Newmark coefficients (β = 1/4, γ = 1/2).
#[derive(Clone, Copy)]
struct Nm {
    a0: f64,
    a1: f64,
    a2: f64,
    a3: f64,
    a4: f64,
    a5: f64,
}

impl Nm {
    fn new(dt: f64) -> Self {
        let (b, g) = (0.25, 0.5);
        Self {
            a0: 1.0 / (b * dt * dt),
            a1: g / (b * dt),
            a2: 1.0 / (b * dt),
            a3: 0.5 / b - 1.0,
            a4: g / b - 1.0,
            a5: dt * (0.5 * g / b - 1.0),
        }
    }
    fn hist(&self, u: f64, v: f64, a: f64) -> (f64, f64) {
        (
            self.a0 * u + self.a2 * v + self.a3 * a,
            self.a1 * u + self.a4 * v + self.a5 * a,
        )
    }
}

/// A vehicle's physical model on the elastic contact: DOFs x = [v, s]
/// (s the wheelsets' own coordinates, in the order of w), contact points
/// u_c = η + r massless.
struct VehModel {
    nv: usize,
    nw: usize,
    m: DMatrix<f64>,
    c: DMatrix<f64>,
    k: DMatrix<f64>,
    /// Contact stiffness and dashpot per wheelset coordinate.
    kc: Vec<f64>,
    cc: Vec<f64>,
    /// Static load on each coordinate (N, down; vertical only).
    weight: Vec<f64>,
    /// Mass times the rigid-translation influence (vertical, lateral).
    m_iota: [Vec<f64>; 2],
}

fn veh_model(rv: &RefVehicle) -> VehModel {
    let mm = &rv.matrices;
    let (nv, nw) = (mm.n_free(), mm.n_wheel());
    let n = nv + nw;
    let (mut kc, mut cc, mut weight) = (vec![0.0; nw], vec![0.0; nw], vec![0.0; nw]);
    let b = mm.half_contact;
    for ws in &mm.wheelsets {
        kc[ws.y] = 2.0 * rv.springs.hertz;
        weight[ws.y] = ws.static_load;
        if let Some(z) = ws.z {
            kc[z] = rv.springs.gravitational;
            cc[z] = 2.0 * rv.springs.creep / rv.speed;
        }
        if let Some(r) = ws.roll {
            kc[r] = 2.0 * rv.springs.hertz * b * b;
        }
    }
    let full = |vv: &DMatrix<f64>, vw: &DMatrix<f64>, ww: &DMatrix<f64>, extra: &[f64]| {
        let mut out = DMatrix::zeros(n, n);
        for i in 0..nv {
            for j in 0..nv {
                out[(i, j)] = vv[(i, j)];
            }
            for j in 0..nw {
                out[(i, nv + j)] = vw[(i, j)];
                out[(nv + j, i)] = vw[(i, j)];
            }
        }
        for i in 0..nw {
            for j in 0..nw {
                out[(nv + i, nv + j)] = ww[(i, j)];
            }
            out[(nv + i, nv + i)] += extra[i];
        }
        out
    };
    let zero = DMatrix::zeros(nv, nw);
    let m = full(&mm.m_vv, &zero, &mm.m_ww, &vec![0.0; nw]);
    let c = full(&mm.c_vv, &mm.c_vw, &mm.c_ww, &cc);
    let k = full(&mm.k_vv, &mm.k_vw, &mm.k_ww, &kc);
    // Rigid translation: every free DOF's own influence, the wheelsets'
    // vertical and lateral coordinates 1.
    let mut iota = [vec![0.0; n], vec![0.0; n]];
    for (io, infl) in iota.iter_mut().zip(&mm.influence) {
        if !infl.is_empty() {
            io[..nv].copy_from_slice(infl);
        }
    }
    for ws in &mm.wheelsets {
        iota[0][nv + ws.y] = 1.0;
        if let Some(z) = ws.z {
            iota[1][nv + z] = 1.0;
        }
    }
    let m_iota = [
        (&m * DVector::from_column_slice(&iota[0]))
            .as_slice()
            .to_vec(),
        (&m * DVector::from_column_slice(&iota[1]))
            .as_slice()
            .to_vec(),
    ];
    VehModel {
        nv,
        nw,
        m,
        c,
        k,
        kc,
        cc,
        weight,
        m_iota,
    }
}

/// Displacement weights of one rail point over the rail DOFs: (vertical,
/// lateral) lists of (equation, weight); empty on rigid ground.
type Weights = (Vec<(usize, f64)>, Vec<(usize, f64)>);

/// The C² fade ξ³(10 − 15ξ + 6ξ²), ξ = 1 − d/len, zero from d ≥ len.
fn fade(d: f64, len: f64) -> f64 {
    if d >= len {
        return 0.0;
    }
    let xi = 1.0 - d / len;
    xi * xi * xi * (10.0 - 15.0 * xi + 6.0 * xi * xi)
}

/// The rail point at x: Hermite cubics on the deck (v = N₀u_y1 + N₁θ_z1 +
/// N₂u_y2 + N₃θ_z2, w = N₀u_z1 − N₁θ_y1 + N₂u_z2 − N₃θ_y2), the approach
/// joint beyond a deck end.
fn rail_point(pb: &PreparedBridge, rail: &Rail, x: f64, joint: (f64, f64)) -> Weights {
    let model: &FeModel = &pb.model;
    let map = &pb.assembled.dof_map;
    let xs: Vec<f64> = rail
        .nodes
        .iter()
        .map(|&n| model.nodes[n].position[0])
        .collect();
    let (mut vert, mut lat) = (Vec::new(), Vec::new());
    let push = |list: &mut Vec<(usize, f64)>, node: usize, dof: usize, w: f64| {
        if w != 0.0
            && let Some(e) = map.eq(node, dof)
        {
            list.push((e, w));
        }
    };
    let nn = xs.len();
    let (x0, x1) = (xs[0], xs[nn - 1]);
    if x >= x0 && x <= x1 {
        let k = (0..nn - 1)
            .find(|&i| x <= xs[i + 1])
            .expect("x within the rail");
        let l = xs[k + 1] - xs[k];
        let xi = (x - xs[k]) / l;
        let n = [
            1.0 - 3.0 * xi * xi + 2.0 * xi * xi * xi,
            l * (xi - 2.0 * xi * xi + xi * xi * xi),
            3.0 * xi * xi - 2.0 * xi * xi * xi,
            l * (xi * xi * xi - xi * xi),
        ];
        let (a, b) = (rail.nodes[k], rail.nodes[k + 1]);
        for (node, wu, wt) in [(a, n[0], n[1]), (b, n[2], n[3])] {
            push(&mut vert, node, 1, wu);
            push(&mut vert, node, 5, wt);
            push(&mut lat, node, 2, wu);
            push(&mut lat, node, 4, -wt);
        }
    } else {
        let (node, d) = if x < x0 {
            (rail.nodes[0], x0 - x)
        } else {
            (rail.nodes[nn - 1], x - x1)
        };
        let xe = if x < x0 { x0 } else { x1 };
        let s = fade(d, joint.0);
        let r = fade(d, joint.1) * (x - xe);
        push(&mut vert, node, 1, s);
        push(&mut vert, node, 5, r);
        push(&mut lat, node, 2, s);
        push(&mut lat, node, 4, -r);
    }
    (vert, lat)
}

/// Per contact coordinate of a wheelset (index in w): its row over the
/// bridge equations; and per coordinate its prescribed r.
type WheelsetRows = (Vec<(usize, Vec<(usize, f64)>)>, Vec<(usize, f64)>);

/// The contact coordinates' rows of a wheelset at x (in the vehicle's w
/// order) and their prescribed relative displacements r.
fn wheelset(
    pb: &PreparedBridge,
    rv: &RefVehicle,
    j: usize,
    x: f64,
    joint: (f64, f64),
    track: &dyn TrackInput,
) -> WheelsetRows {
    let mm = &rv.matrices;
    let ws = &mm.wheelsets[j];
    let b = mm.half_contact;
    let rail = |side| pb.model.rail(rv.line, side).expect("line has both rails");
    let (vl, ll) = rail_point(pb, rail(RailSide::Left), x, joint);
    let (vr, lr) = rail_point(pb, rail(RailSide::Right), x, joint);
    let comb = |a: &[(usize, f64)], fa: f64, c: &[(usize, f64)], fc: f64| {
        a.iter()
            .map(|&(e, w)| (e, w * fa))
            .chain(c.iter().map(|&(e, w)| (e, w * fc)))
            .collect::<Vec<_>>()
    };
    let hunt = |x: f64| rv.hunting.map_or(0.0, |h| track.hunting(h + j, x));
    // The start fade, written here on its own: the smoothstep of degree
    // five in the distance this wheelset has run.
    let x_start = rv.entry + rv.sign * ws.offset;
    let fade = |x: f64| {
        if rv.start_fade <= 0.0 || rv.speed <= 0.0 {
            return 1.0;
        }
        let u = (rv.sign * (x - x_start) / rv.start_fade).clamp(0.0, 1.0);
        6.0 * u.powi(5) - 15.0 * u.powi(4) + 10.0 * u.powi(3)
    };
    let r_at = |x: f64| {
        let [a, bb, c, d] = track.rails(rv.line, x);
        let f = fade(x);
        (
            f * (0.5 * (a + bb)),
            f * (0.5 * (c + d) + hunt(x)),
            f * ((a - bb) / (2.0 * b)),
        )
    };
    let mut rows = vec![(ws.y, comb(&vl, 0.5, &vr, 0.5))];
    let r0 = r_at(x);
    let mut r = vec![(ws.y, r0.0)];
    if let Some(z) = ws.z {
        rows.push((z, comb(&ll, 0.5, &lr, 0.5)));
        r.push((z, r0.1));
    }
    if let Some(c) = ws.roll {
        rows.push((c, comb(&vl, 0.5 / b, &vr, -0.5 / b)));
        r.push((c, r0.2));
    }
    (rows, r)
}

/// The prescribed r of a wheelset's coordinates at x, in w order (a
/// vector of length n_wheel with only this wheelset's entries set).
fn r_vector(
    pb: &PreparedBridge,
    rv: &RefVehicle,
    x_of: &dyn Fn(usize) -> f64,
    joint: (f64, f64),
    track: &dyn TrackInput,
) -> Vec<f64> {
    let mut r = vec![0.0; rv.matrices.n_wheel()];
    for j in 0..rv.matrices.wheelsets.len() {
        for (c, v) in wheelset(pb, rv, j, x_of(j), joint, track).1 {
            r[c] = v;
        }
    }
    r
}

fn lu(a: DMatrix<f64>, b: DVector<f64>) -> DVector<f64> {
    a.lu()
        .solve(&b)
        .expect("the reference's step system is regular")
}

/// The bridge condensed on the rail DOFs and the bearing pairs for one
/// step size: K_eff (and K for the static start) factorised, and the
/// compliances H_rr = E_rᵀ K_eff⁻¹ E_r, H_rB = E_rᵀ K_eff⁻¹ Bᵀ and G_BB =
/// B K_eff⁻¹ Bᵀ.
struct Condensed {
    solver: SpdSolver,
    stat: SpdSolver,
    /// Rail DOFs (uy, uz, ry, rz of every rail node) and each equation's
    /// index among them.
    rail_eq: Vec<usize>,
    local: Vec<usize>,
    /// Bearing rows B (δ = B u), two per bearing, and how many take part
    /// in the iteration (0 without bilinear bearings).
    brows: Vec<Vec<(usize, f64)>>,
    nb2: usize,
    h_rr: Vec<f64>,
    h_rb: Vec<f64>,
    g_bb: Vec<f64>,
    /// M ι of a rigid ground translation (vertical, lateral).
    m_iota: [Vec<f64>; 2],
}

fn dotrow(row: &[(usize, f64)], u: &[f64]) -> f64 {
    row.iter().map(|&(e, w)| w * u[e]).sum::<f64>()
}

/// K_eff = a₀M + a₁(αM + βK + C_l) + K.
fn keff_matrix(
    a: &vbcv::model::assembly::Assembled,
    nm: &Nm,
    (alpha, beta): (f64, f64),
) -> SparseColMat<usize, f64> {
    let n = a.dof_map.len();
    let mut trip = Vec::new();
    for (mat, f) in [
        (&a.stiffness, 1.0 + nm.a1 * beta),
        (&a.mass, nm.a0 + nm.a1 * alpha),
        (&a.link_damping, nm.a1),
    ] {
        let s = mat.symbolic();
        for j in 0..n {
            let r = s.col_range(j);
            for (&i, &v) in s.row_idx()[r.clone()].iter().zip(&mat.val()[r]) {
                trip.push(Triplet::new(i, j, f * v));
            }
        }
    }
    SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip).expect("K_eff")
}

/// Where the dense step unknowns z = [x (every vehicle), η, r_p] are.
struct Layout {
    xoff: Vec<usize>,
    coff: Vec<usize>,
    nxv: Vec<usize>,
    nv: Vec<usize>,
    nx: usize,
    m: usize,
    nz: usize,
}

impl Layout {
    /// The index in z of the wheelset DOF behind contact coordinate `gc`.
    fn sidx(&self, gc: usize) -> usize {
        let vi = self.coff.iter().rposition(|&o| o <= gc).expect("vehicle");
        self.xoff[vi] + self.nv[vi] + (gc - self.coff[vi])
    }
}

/// The state: bridge (u, u̇, ü), per vehicle its DOFs and its contact
/// coordinates η (each as [value, velocity, acceleration]), the bearings'
/// plastic deformations.
struct State {
    u: Vec<f64>,
    ud: Vec<f64>,
    ua: Vec<f64>,
    x: Vec<[Vec<f64>; 3]>,
    eta: Vec<[Vec<f64>; 3]>,
    up: Vec<[f64; 2]>,
}

/// One step's contact rows over the rail DOFs (local indices), r and ṙ.
struct Contacts {
    wrows: Vec<Vec<(usize, f64)>>,
    r: Vec<f64>,
    rdot: Vec<f64>,
}

/// One step's dense system: the linear rows A z = b, the contact force
/// f_r = f_c + kce (s − η) (linear in z), and what the bearing rows need.
struct StepSystem {
    am: DMatrix<f64>,
    bv: DVector<f64>,
    kce: Vec<f64>,
    fc: Vec<f64>,
    g_wb: Vec<f64>,
    delta0: Vec<f64>,
}

impl FullCoupled<'_> {
    fn condense(&self, nm: &Nm) -> Condensed {
        let (model, a) = (&self.bridge.model, &self.bridge.assembled);
        let n = a.dof_map.len();
        let solver =
            SpdSolver::factor(keff_matrix(a, nm, self.rayleigh).as_ref()).expect("factor K_eff");
        let stat = SpdSolver::factor(a.stiffness.as_ref()).expect("factor K");
        let mut rail_eq = Vec::new();
        let mut local = vec![usize::MAX; n];
        for rail in &model.rails {
            for &node in &rail.nodes {
                for d in [1usize, 2, 4, 5] {
                    if let Some(e) = a.dof_map.eq(node, d)
                        && local[e] == usize::MAX
                    {
                        local[e] = rail_eq.len();
                        rail_eq.push(e);
                    }
                }
            }
        }
        let nr = rail_eq.len();
        let brows = bearing_rows(model, a);
        let nb2 = if self.bilinear { brows.len() } else { 0 };
        let mut h_rr = vec![0.0; nr * nr];
        let mut col = vec![0.0; n];
        for j in 0..nr {
            col.fill(0.0);
            col[rail_eq[j]] = 1.0;
            solver.solve_in_place(&mut col);
            for i in 0..nr {
                h_rr[i * nr + j] = col[rail_eq[i]];
            }
        }
        let mut h_rb = vec![0.0; nr * nb2];
        let mut g_bb = vec![0.0; nb2 * nb2];
        for j in 0..nb2 {
            col.fill(0.0);
            for &(e, w) in &brows[j] {
                col[e] += w;
            }
            solver.solve_in_place(&mut col);
            for i in 0..nr {
                h_rb[i * nb2 + j] = col[rail_eq[i]];
            }
            for i in 0..nb2 {
                g_bb[i * nb2 + j] = dotrow(&brows[i], &col);
            }
        }
        let mut m_iota = [vec![0.0; n], vec![0.0; n]];
        for (slot, d) in [(0usize, 1usize), (1, 2)] {
            let iota: Vec<f64> = a
                .dof_map
                .dofs
                .iter()
                .map(|&(_, dd)| if dd == d { 1.0 } else { 0.0 })
                .collect();
            sparse_mul(&a.mass, &iota, &mut m_iota[slot]);
        }
        Condensed {
            solver,
            stat,
            rail_eq,
            local,
            brows,
            nb2,
            h_rr,
            h_rb,
            g_bb,
            m_iota,
        }
    }

    /// Position of wheelset `j` of vehicle `vi` at t.
    fn wx(&self, vi: usize, j: usize, t: f64) -> f64 {
        let rv = &self.vehicles[vi];
        rv.entry + rv.sign * rv.speed * t + rv.sign * rv.matrices.wheelsets[j].offset
    }

    /// The static state at t = 0: the bridge under −M ι a_g(0) alone, each
    /// vehicle on rigid ground under its r(0) and −M ι a_g(0).
    fn static_start(
        &self,
        cb: &Condensed,
        vm: &[VehModel],
        st: &mut State,
        track: &dyn TrackInput,
        ag: [f64; 2],
    ) {
        let pb = self.bridge;
        for e in 0..st.u.len() {
            st.u[e] = -cb.m_iota[0][e] * ag[0] - cb.m_iota[1][e] * ag[1];
        }
        cb.stat.solve_in_place(&mut st.u);
        for (vi, v) in vm.iter().enumerate() {
            let rv = &self.vehicles[vi];
            for j in 0..rv.matrices.wheelsets.len() {
                let (rows, _) = wheelset(pb, rv, j, self.wx(vi, j, 0.0), self.joint, track);
                assert!(
                    rows.iter().all(|(_, r)| r.is_empty()),
                    "a wheel touches the bridge at t = 0"
                );
            }
            let r = r_vector(pb, rv, &|j| self.wx(vi, j, 0.0), self.joint, track);
            let mut rhs = DVector::zeros(v.nv + v.nw);
            for i in 0..v.nv + v.nw {
                rhs[i] = -v.m_iota[0][i] * ag[0] - v.m_iota[1][i] * ag[1];
            }
            for c in 0..v.nw {
                rhs[v.nv + c] += v.kc[c] * r[c];
            }
            st.x[vi][0] = lu(v.k.clone(), rhs).as_slice().to_vec();
        }
        if let Some(p) = pb.model.bearings.first().map(|b| b.params)
            && self.bilinear
        {
            for (bi, pair) in cb.brows.chunks(2).enumerate() {
                let d = [dotrow(&pair[0], &st.u), dotrow(&pair[1], &st.u)];
                let (_, _, upn) = law_again(&p, st.up[bi], d);
                assert_eq!(upn, st.up[bi], "a bearing yields in the static state");
            }
        }
    }

    /// The contact rows, r and ṙ = ẋ r′ (central differences over ±0.1 m,
    /// docs/DESIGN.md §3.3) of every wheelset at t.
    fn contacts(&self, cb: &Condensed, lay: &Layout, t: f64, track: &dyn TrackInput) -> Contacts {
        const H: f64 = 0.1;
        let m = lay.m;
        let mut c = Contacts {
            wrows: vec![Vec::new(); m],
            r: vec![0.0; m],
            rdot: vec![0.0; m],
        };
        for (vi, rv) in self.vehicles.iter().enumerate() {
            let xdot = rv.sign * rv.speed;
            for j in 0..rv.matrices.wheelsets.len() {
                let xw = self.wx(vi, j, t);
                let (rows, r0) = wheelset(self.bridge, rv, j, xw, self.joint, track);
                let (_, rm) = wheelset(self.bridge, rv, j, xw - H, self.joint, track);
                let (_, rp) = wheelset(self.bridge, rv, j, xw + H, self.joint, track);
                let co = lay.coff[vi];
                for (k, row) in rows {
                    c.wrows[co + k] = row.iter().map(|&(e, w)| (cb.local[e], w)).collect();
                }
                for ((&(k, v0), &(_, vm_)), &(_, vp)) in r0.iter().zip(&rm).zip(&rp) {
                    c.r[co + k] = v0;
                    c.rdot[co + k] = xdot * (vp - vm_) / (2.0 * H);
                }
            }
        }
        c
    }

    /// The step's dense system over z = [x, η, r_p]: vehicle rows Ŝ x −
    /// E kce η = b_x + E[K_c r + C_c (ṙ − h_c,η)] and contact rows η − G f_r
    /// + G_WB r_p = η₀ with G = W H_rr Wᵀ, G_WB = W H_rB, η₀ = W u₀.
    #[allow(clippy::too_many_arguments)]
    fn step_system(
        &self,
        nm: &Nm,
        cb: &Condensed,
        lay: &Layout,
        vm: &[VehModel],
        st: &State,
        ct: &Contacts,
        u0: &[f64],
        ag: [f64; 2],
    ) -> StepSystem {
        let (m, nb2, nr, nx) = (lay.m, cb.nb2, cb.rail_eq.len(), lay.nx);
        let w = &ct.wrows;
        let mut g = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                let mut s = 0.0;
                for &(p, wp) in &w[i] {
                    for &(q, wq) in &w[j] {
                        s += wp * wq * cb.h_rr[p * nr + q];
                    }
                }
                g[i * m + j] = s;
            }
        }
        let mut g_wb = vec![0.0; m * nb2];
        for i in 0..m {
            for bb in 0..nb2 {
                g_wb[i * nb2 + bb] = w[i].iter().map(|&(p, wt)| wt * cb.h_rb[p * nb2 + bb]).sum();
            }
        }
        let eta0: Vec<f64> = (0..m)
            .map(|i| w[i].iter().map(|&(p, wt)| wt * u0[cb.rail_eq[p]]).sum())
            .collect();
        let delta0: Vec<f64> = (0..nb2).map(|i| dotrow(&cb.brows[i], u0)).collect();
        let mut am = DMatrix::<f64>::zeros(lay.nz, lay.nz);
        let mut bv = DVector::<f64>::zeros(lay.nz);
        let mut kce = vec![0.0; m];
        let mut fc = vec![0.0; m];
        for (vi, v) in vm.iter().enumerate() {
            let (xo, co, nxv) = (lay.xoff[vi], lay.coff[vi], lay.nxv[vi]);
            let x = &st.x[vi];
            let mut hmx = vec![0.0; nxv];
            let mut hcx = vec![0.0; nxv];
            for i in 0..nxv {
                (hmx[i], hcx[i]) = nm.hist(x[0][i], x[1][i], x[2][i]);
            }
            let s = &v.m * nm.a0 + &v.c * nm.a1 + &v.k;
            let bx =
                &v.m * DVector::from_column_slice(&hmx) + &v.c * DVector::from_column_slice(&hcx);
            for i in 0..nxv {
                for j in 0..nxv {
                    am[(xo + i, xo + j)] = s[(i, j)];
                }
                bv[xo + i] = bx[i] - v.m_iota[0][i] * ag[0] - v.m_iota[1][i] * ag[1];
            }
            let eta = &st.eta[vi];
            for c in 0..v.nw {
                let gc = co + c;
                let (_, hce) = nm.hist(eta[0][c], eta[1][c], eta[2][c]);
                kce[gc] = v.kc[c] + nm.a1 * v.cc[c];
                // Wheelset row: + K_c u_c + C_c u̇_c, u̇_c = a₁η − h_c,η + ṙ.
                am[(xo + v.nv + c, nx + gc)] -= kce[gc];
                bv[xo + v.nv + c] += v.kc[c] * ct.r[gc] + v.cc[c] * (ct.rdot[gc] - hce);
                fc[gc] = -v.weight[c] - v.kc[c] * ct.r[gc] - v.cc[c] * (hcx[v.nv + c] - hce)
                    + -v.cc[c] * ct.rdot[gc];
            }
        }
        for i in 0..m {
            let row = nx + i;
            am[(row, row)] += 1.0;
            bv[row] = eta0[i];
            for j in 0..m {
                let gij = g[i * m + j];
                if gij == 0.0 {
                    continue;
                }
                am[(row, nx + j)] += gij * kce[j];
                am[(row, lay.sidx(j))] -= gij * kce[j];
                bv[row] += gij * fc[j];
            }
            for bb in 0..nb2 {
                am[(row, nx + m + bb)] += g_wb[i * nb2 + bb];
            }
        }
        StepSystem {
            am,
            bv,
            kce,
            fc,
            g_wb,
            delta0,
        }
    }

    /// Newton on the bearing rows r_p − g(δ) = 0 with δ = δ₀ + G_BW f_r −
    /// G_BB r_p and g(δ) = f(δ) − K_u δ, the exact Jacobian (one solve
    /// without bilinear bearings); z and the new plastic deformations.
    #[allow(clippy::needless_range_loop)]
    fn newton(
        &self,
        cb: &Condensed,
        lay: &Layout,
        sys: &StepSystem,
        up: &[[f64; 2]],
        t: f64,
    ) -> (DVector<f64>, Vec<[f64; 2]>) {
        let (m, nb2, nx, nz) = (lay.m, cb.nb2, lay.nx, lay.nz);
        let lrb = self.bridge.model.bearings.first().map(|b| b.params);
        let (kce, g_wb, g_bb) = (&sys.kce, &sys.g_wb, &cb.g_bb);
        let mut z = DVector::<f64>::zeros(nz);
        let mut new_up = up.to_vec();
        for bi in 0..nb2 / 2 {
            let p = lrb.expect("bearings");
            for c in 0..2 {
                z[nx + m + 2 * bi + c] =
                    -(p.elastic_stiffness - p.post_yield_stiffness) * up[bi][c];
            }
        }
        if nb2 == 0 {
            let dz = lu(sys.am.clone(), &sys.am * &z - &sys.bv);
            return (z - dz, new_up);
        }
        let p = lrb.expect("bearings");
        for it in 0..60 {
            let mut jac = sys.am.clone();
            let mut res = &sys.am * &z - &sys.bv;
            let fr: Vec<f64> = (0..m)
                .map(|j| sys.fc[j] + kce[j] * (z[lay.sidx(j)] - z[nx + j]))
                .collect();
            let delta: Vec<f64> = (0..nb2)
                .map(|i| {
                    sys.delta0[i] + (0..m).map(|j| g_wb[j * nb2 + i] * fr[j]).sum::<f64>()
                        - (0..nb2)
                            .map(|j| g_bb[i * nb2 + j] * z[nx + m + j])
                            .sum::<f64>()
                })
                .collect();
            let mut worst = 0.0f64;
            for bi in 0..nb2 / 2 {
                let (f, kt, upn) = law_again(&p, up[bi], [delta[2 * bi], delta[2 * bi + 1]]);
                new_up[bi] = upn;
                for c in 0..2 {
                    let row = nx + m + 2 * bi + c;
                    res[row] = z[row] - (f[c] - p.elastic_stiffness * delta[2 * bi + c]);
                    worst = worst.max(res[row].abs());
                    jac.row_mut(row).fill(0.0);
                    jac[(row, row)] = 1.0;
                    for c2 in 0..2 {
                        let kk = kt[c][c2] - if c == c2 { p.elastic_stiffness } else { 0.0 };
                        let i2 = 2 * bi + c2;
                        // ∂δ_{i2}/∂z: G_BW kce on s (+), on η (−); −G_BB on r_p.
                        for j in 0..m {
                            let gk = g_wb[j * nb2 + i2] * kce[j];
                            jac[(row, lay.sidx(j))] -= kk * gk;
                            jac[(row, nx + j)] += kk * gk;
                        }
                        for j in 0..nb2 {
                            jac[(row, nx + m + j)] += kk * g_bb[i2 * nb2 + j];
                        }
                    }
                }
            }
            if it > 0 && worst <= 1e-9 * p.characteristic_strength {
                return (z, new_up);
            }
            z -= lu(jac, res);
        }
        panic!("the reference's Newton did not converge at t = {t}");
    }

    /// Integrate from the static state at t = 0 (no wheel may touch the
    /// bridge then) over `steps` steps; `ground` gives the (vertical,
    /// lateral) ground acceleration.
    pub fn run(&self, track: &dyn TrackInput, ground: &dyn Fn(f64) -> [f64; 2]) -> Vec<RefStep> {
        let a = &self.bridge.assembled;
        let n = a.dof_map.len();
        let nm = Nm::new(self.dt);
        let (alpha, beta) = self.rayleigh;
        let cb = self.condense(&nm);
        let vm: Vec<VehModel> = self.vehicles.iter().map(veh_model).collect();
        let mut lay = Layout {
            xoff: Vec::new(),
            coff: Vec::new(),
            nxv: vm.iter().map(|v| v.nv + v.nw).collect(),
            nv: vm.iter().map(|v| v.nv).collect(),
            nx: 0,
            m: 0,
            nz: 0,
        };
        for v in &vm {
            lay.xoff.push(lay.nx);
            lay.coff.push(lay.m);
            lay.nx += v.nv + v.nw;
            lay.m += v.nw;
        }
        lay.nz = lay.nx + lay.m + cb.nb2;
        let (m, nx) = (lay.m, lay.nx);
        let mut st = State {
            u: vec![0.0; n],
            ud: vec![0.0; n],
            ua: vec![0.0; n],
            x: vm
                .iter()
                .map(|v| std::array::from_fn(|_| vec![0.0; v.nv + v.nw]))
                .collect(),
            eta: vm
                .iter()
                .map(|v| std::array::from_fn(|_| vec![0.0; v.nw]))
                .collect(),
            up: vec![[0.0; 2]; cb.brows.len() / 2],
        };
        self.static_start(&cb, &vm, &mut st, track, ground(0.0));
        let mut fr_all = vec![0.0; m];
        let mut out = Vec::with_capacity(self.steps + 1);
        out.push(self.output(0.0, ground(0.0), &st, &fr_all, &cb.brows, &vm));
        let (mut hm, mut hc, mut rhs_b, mut tmp) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for step in 1..=self.steps {
            let t = step as f64 * self.dt;
            let ag = ground(t);
            // Bridge right-hand side F + M h_m + C h_c and u₀ = K_eff⁻¹ of it.
            for e in 0..n {
                (hm[e], hc[e]) = nm.hist(st.u[e], st.ud[e], st.ua[e]);
            }
            sparse_mul(&a.mass, &hm, &mut rhs_b);
            sparse_mul(&a.mass, &hc, &mut tmp);
            for e in 0..n {
                rhs_b[e] += alpha * tmp[e] - cb.m_iota[0][e] * ag[0] - cb.m_iota[1][e] * ag[1];
            }
            sparse_mul(&a.stiffness, &hc, &mut tmp);
            for e in 0..n {
                rhs_b[e] += beta * tmp[e];
            }
            sparse_mul(&a.link_damping, &hc, &mut tmp);
            for e in 0..n {
                rhs_b[e] += tmp[e];
            }
            let mut u0 = rhs_b.clone();
            cb.solver.solve_in_place(&mut u0);
            let ct = self.contacts(&cb, &lay, t, track);
            let sys = self.step_system(&nm, &cb, &lay, &vm, &st, &ct, &u0, ag);
            let (z, new_up) = self.newton(&cb, &lay, &sys, &st.up, t);
            st.up = new_up;
            // The contact forces, then the whole bridge.
            for j in 0..m {
                fr_all[j] = sys.fc[j] + sys.kce[j] * (z[lay.sidx(j)] - z[nx + j]);
            }
            let mut un = rhs_b.clone();
            for (row, f) in ct.wrows.iter().zip(&fr_all) {
                for &(p, w) in row {
                    un[cb.rail_eq[p]] += w * f;
                }
            }
            for (bb, row) in cb.brows.iter().take(cb.nb2).enumerate() {
                for &(e, w) in row {
                    un[e] -= w * z[nx + m + bb];
                }
            }
            cb.solver.solve_in_place(&mut un);
            for e in 0..n {
                st.ua[e] = nm.a0 * un[e] - hm[e];
                st.ud[e] = nm.a1 * un[e] - hc[e];
                st.u[e] = un[e];
            }
            self.correct_vehicles(&nm, &lay, &ct, &z, &mut st);
            out.push(self.output(t, ag, &st, &fr_all, &cb.brows, &vm));
        }
        out
    }

    /// Newmark's corrector for the vehicles' DOFs and contact coordinates
    /// (on rigid ground the rail does not move: η = 0 with its rates).
    fn correct_vehicles(
        &self,
        nm: &Nm,
        lay: &Layout,
        ct: &Contacts,
        z: &DVector<f64>,
        st: &mut State,
    ) {
        for vi in 0..self.vehicles.len() {
            let x = &mut st.x[vi];
            for i in 0..lay.nxv[vi] {
                let zn = z[lay.xoff[vi] + i];
                let (p, q) = nm.hist(x[0][i], x[1][i], x[2][i]);
                x[2][i] = nm.a0 * zn - p;
                x[1][i] = nm.a1 * zn - q;
                x[0][i] = zn;
            }
            let eta = &mut st.eta[vi];
            for c in 0..lay.nxv[vi] - lay.nv[vi] {
                let gc = lay.coff[vi] + c;
                if ct.wrows[gc].is_empty() {
                    for s in eta.iter_mut() {
                        s[c] = 0.0;
                    }
                    continue;
                }
                let zn = z[lay.nx + gc];
                let (p, q) = nm.hist(eta[0][c], eta[1][c], eta[2][c]);
                eta[2][c] = nm.a0 * zn - p;
                eta[1][c] = nm.a1 * zn - q;
                eta[0][c] = zn;
            }
        }
    }

    fn output(
        &self,
        t: f64,
        ag: [f64; 2],
        st: &State,
        fr: &[f64],
        brows: &[Vec<(usize, f64)>],
        vm: &[VehModel],
    ) -> RefStep {
        let (u, ua, x, eta) = (&st.u, &st.ua, &st.x, &st.eta);
        let pb = self.bridge;
        let (model, map) = (&pb.model, &pb.assembled.dof_map);
        let mut o = RefStep {
            t,
            ..RefStep::default()
        };
        for &node in &model.midspan_nodes {
            let at = |d: usize, v: &[f64]| map.eq(node, d).map_or(0.0, |e| v[e]);
            o.mid_disp.push([at(1, u), at(2, u)]);
            o.mid_acc.push([at(1, ua) + ag[0], at(2, ua) + ag[1]]);
        }
        let dot = |row: &[(usize, f64)]| row.iter().map(|&(e, w)| w * u[e]).sum::<f64>();
        o.acc_rows = self
            .acc_rows
            .iter()
            .map(|r| r.iter().zip(ua).map(|(a, b)| a * b).sum())
            .collect();
        for pair in brows.chunks(2) {
            o.bearing.push([dot(&pair[0]), dot(&pair[1])]);
        }
        let mut base = 0;
        for (vi, rv) in self.vehicles.iter().enumerate() {
            let mm = &rv.matrices;
            let v = &vm[vi];
            let xa = &x[vi][2];
            o.body_acc.push([
                mm.body_vertical.map_or(f64::NAN, |i| xa[i] + ag[0]),
                mm.body_lateral.map_or(f64::NAN, |i| xa[i] + ag[1]),
            ]);
            let rail = pb.model.rail(rv.line, RailSide::Left).expect("rail");
            let (x0, x1) = (
                model.nodes[rail.nodes[0]].position[0],
                model.nodes[*rail.nodes.last().expect("nodes")].position[0],
            );
            let b = mm.half_contact;
            for ws in &mm.wheelsets {
                let fy = fr[base + ws.y];
                let mx = ws.roll.map_or(0.0, |c| fr[base + c]);
                let fz = ws.z.map_or(0.0, |c| fr[base + c]);
                o.contact
                    .push([-0.5 * (fy + mx / b), -0.5 * (fy - mx / b), fz]);
                let rel = |c: usize| x[vi][0][v.nv + c] - eta[vi][0][c];
                o.wheel_rail.push([
                    rel(ws.y).abs() + ws.roll.map_or(0.0, |c| (rel(c) * b).abs()),
                    ws.z.map_or(0.0, |c| rel(c).abs()),
                ]);
                let xw = rv.entry + rv.sign * (rv.speed * t + ws.offset);
                o.on_deck.push(x0 <= xw && xw <= x1);
            }
            base += mm.n_wheel();
        }
        o
    }
}

/// Sees (t, u, ü) of every step of [`newmark_base_excited`].
pub type StepObserver<'a> = dyn FnMut(f64, &[f64], &[f64]) + 'a;

/// Average-acceleration Newmark of an undamped assembled linear model
/// under uniform support motion, M ü + K u = −M (ι_y a_y + ι_z a_z), from
/// rest at t = 0 (a_g(0) must vanish); `each(t, u, ü)` sees every step,
/// t = 0 included, ü relative to the ground.
pub fn newmark_base_excited(
    asm: &vbcv::model::assembly::Assembled,
    dt: f64,
    steps: usize,
    ground: &dyn Fn(f64) -> [f64; 2],
    each: &mut StepObserver<'_>,
) {
    let n = asm.dof_map.len();
    let nm = Nm::new(dt);
    assert!(ground(0.0).iter().all(|&g| g == 0.0), "a_g(0) must be 0");
    let mut trip = Vec::new();
    for (mat, f) in [(&asm.stiffness, 1.0), (&asm.mass, nm.a0)] {
        let s = mat.symbolic();
        for j in 0..n {
            let r = s.col_range(j);
            for (&i, &v) in s.row_idx()[r.clone()].iter().zip(&mat.val()[r]) {
                trip.push(Triplet::new(i, j, f * v));
            }
        }
    }
    let keff = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip).expect("K_eff");
    let solver = SpdSolver::factor(keff.as_ref()).expect("factor K_eff");
    let mut m_iota = [vec![0.0; n], vec![0.0; n]];
    for (slot, d) in [(0usize, 1usize), (1, 2)] {
        let iota: Vec<f64> = asm
            .dof_map
            .dofs
            .iter()
            .map(|&(_, dd)| if dd == d { 1.0 } else { 0.0 })
            .collect();
        sparse_mul(&asm.mass, &iota, &mut m_iota[slot]);
    }
    let (mut u, mut ud, mut ua) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut hm, mut rhs) = (vec![0.0; n], vec![0.0; n]);
    let mut hc = vec![0.0; n];
    each(0.0, &u, &ua);
    for step in 1..=steps {
        let t = step as f64 * dt;
        let ag = ground(t);
        for e in 0..n {
            let (p, q) = nm.hist(u[e], ud[e], ua[e]);
            hm[e] = p;
            hc[e] = q;
        }
        sparse_mul(&asm.mass, &hm, &mut rhs);
        for e in 0..n {
            rhs[e] -= m_iota[0][e] * ag[0] + m_iota[1][e] * ag[1];
        }
        solver.solve_in_place(&mut rhs);
        for e in 0..n {
            ua[e] = nm.a0 * rhs[e] - hm[e];
            ud[e] = nm.a1 * rhs[e] - hc[e];
            u[e] = rhs[e];
        }
        each(t, &u, &ua);
    }
}
