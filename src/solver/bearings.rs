//! The support points of the modal bridge (docs/DESIGN.md §5, §6): the
//! lead rubber bearings' deformation and, for the bilinear law, their
//! hysteretic force; the chord of each line's span, for the deflection.
//!
//! The modes are those of the bridge with each bilinear bearing at its
//! elastic stiffness K_u. The rest of the bearing force,
//! r = f(δ) − K_u δ = −(K_u − K_d) δ_p (the plastic deformation's share),
//! acts on the bridge as a pair of pseudo-forces at the bearing's two
//! nodes: −r on the upper node, +r on the column top, i.e. the modal load
//! −Φ_Bᵀ r with Φ_B = BΦ the modes' bearing deformation. While a bearing
//! is elastic r does not change, so the step needs no iteration; only
//! yielding steps iterate (Newton with the bridge-alone compliance of the
//! bearings as the Jacobian, each iterate re-solving the whole coupled
//! step, so the converged step is the coupled step of the true law).
//!
//! A bearing's deformation (and each chord point's displacement) is the
//! modal part plus the static residual flexibility of the truncated modes
//! under the contact forces and the bearing pseudo-forces, as the moving
//! contacts have it (§3.3): a few modes then give the local deformation
//! of a bearing right. The model is in coordinates relative to the
//! ground, so under uniform support excitation the deformation is that of
//! the truss end relative to its column top.

use crate::model::assembly::Assembled;
use crate::model::bearing::{BearingResponse, BearingState, BilinearLaw, LrbModel};
use crate::model::fe::{ElementKind, FeModel};
use crate::reduction::eigen::SpdSolver;
use crate::reduction::modal::ModalBasis;

use super::kernels::dot;
use super::newmark::Newmark;

/// Convergence tolerance of the bearing iteration: every component of the
/// pseudo-force r changes by at most this fraction of its bearing's Q_d
/// (1 × 10⁻⁶ Q_d: 0.02 N, a deformation change of 2·10⁻⁹ m at K_u for
/// the default bearing).
pub const BEARING_TOLERANCE: f64 = 1e-6;

/// At most this many coupled solves per step.
pub const BEARING_MAX_ITERATIONS: usize = 30;

/// The modal data of the support points (built once per structure).
#[derive(Clone, Debug)]
pub struct SupportModal {
    k: usize,
    /// Per bearing: its law if it is bilinear (None: a linear link whose
    /// deformation is only observed).
    laws: Vec<Option<BilinearLaw>>,
    /// Number of lines.
    lines: usize,
    /// Observation rows: 2 per bearing (x, z), then 2 per line (chord
    /// vertical, lateral); `has_chord[l]` says whether line l has one.
    n_obs: usize,
    has_chord: Vec<bool>,
    /// Modal rows of the observations (n_obs × k).
    phi: Vec<f64>,
    /// Residual flexibility of each observation against the generalised
    /// interface coordinates (n_obs × n_gen); None without residual modes.
    resid_gen: Option<Vec<f64>>,
    n_gen: usize,
    /// Residual flexibility of the observations and then of the mid-span
    /// DOFs (per line vertical, lateral) against the bearing pseudo-force
    /// pairs ((n_obs + 2·lines) × 2nb).
    resid_b: Option<Vec<f64>>,
    /// Each bearing's dashpot per direction (x, z), c (N·s/m): the
    /// equivalent-linear ξ_eff dashpot, or a bilinear bearing's −β K_u.
    /// Its force c δ̇ acts on the bearing's node pair like the pseudo-force
    /// r, so it has the same static residual part (see [`SupportStepper::
    /// observe`]).
    dashpot: Vec<f64>,
}

/// A target of the residual flexibility: its combination over equations
/// and its modal row.
type Target = (Vec<(usize, f64)>, Vec<f64>);

/// What the caller knows about its interface coordinates.
pub struct InterfaceView<'a> {
    /// Interface equations in row order.
    pub interface_eqs: &'a [usize],
    /// Definitions of the generalised coordinates over interface rows.
    pub defs: &'a [Vec<(usize, f64)>],
    /// Φ over generalised coordinates (n_gen × k, row-major).
    pub phi_gen: &'a [f64],
}

/// A bearing link's deformation in direction `d` (0…5) as a combination
/// of equations: its second node's DOF minus its first's (a fixed end has
/// no equation and drops out).
pub fn deformation_combination(a: &Assembled, nodes: [usize; 2], d: usize) -> Vec<(usize, f64)> {
    [(nodes[1], 1.0), (nodes[0], -1.0)]
        .into_iter()
        .filter_map(|(node, w)| a.dof_map.eq(node, d).map(|e| (e, w)))
        .collect()
}

impl SupportModal {
    /// Build the support data; None when the model has neither bearings nor
    /// moving chord supports. `solver` (the factorised K) gives the
    /// residual flexibility, None to go without.
    pub fn build(
        model: &FeModel,
        a: &Assembled,
        basis: &ModalBasis,
        solver: Option<&SpdSolver>,
        view: &InterfaceView<'_>,
    ) -> Option<Self> {
        let n = a.dof_map.len();
        let k = basis.len();
        let lines = model.midspan_nodes.len();
        // Observation combinations over equations.
        let mut obs: Vec<Vec<(usize, f64)>> = Vec::new();
        let mut laws = Vec::new();
        let mut dashpot = Vec::new();
        for bl in &model.bearings {
            let el = &model.elements[bl.element];
            let ElementKind::Link { damping, .. } = &el.kind else {
                continue;
            };
            dashpot.extend([damping[0], damping[2]]);
            for d in [0usize, 2] {
                obs.push(deformation_combination(a, el.nodes, d));
            }
            laws.push((bl.params.model == LrbModel::Bilinear).then(|| bl.params.law()));
        }
        let mut has_chord = vec![false; lines];
        for l in 0..lines {
            let sup = model.chord_supports.get(l);
            for d in [1usize, 2] {
                let c: Vec<(usize, f64)> = sup
                    .into_iter()
                    .flatten()
                    .filter_map(|&(node, w)| a.dof_map.eq(node, d).map(|e| (e, w)))
                    .collect();
                has_chord[l] |= !c.is_empty();
                obs.push(c);
            }
        }
        if laws.is_empty() && !has_chord.iter().any(|&h| h) {
            return None;
        }
        let n_obs = obs.len();
        let nb2 = 2 * laws.len();
        let omega = basis.omegas();
        let phi_of = |c: &[(usize, f64)]| -> Vec<f64> {
            (0..k)
                .map(|s| c.iter().map(|&(e, w)| w * basis.shapes[(e, s)]).sum())
                .collect()
        };
        let mut phi = Vec::with_capacity(n_obs * k);
        for c in &obs {
            phi.extend(phi_of(c));
        }
        let n_gen = view.defs.len();
        let (mut resid_gen, mut resid_b) = (None, None);
        if let Some(solver) = solver {
            // x_o = K⁻¹ c_o for every observation (by symmetry, also the
            // static response at o to a unit pair-load of bearing o).
            let x: Vec<Vec<f64>> = obs
                .iter()
                .map(|c| {
                    let mut rhs = vec![0.0; n];
                    for &(e, w) in c {
                        rhs[e] += w;
                    }
                    solver.solve_in_place(&mut rhs);
                    rhs
                })
                .collect();
            let modal = |pa: &[f64], pb: &[f64]| -> f64 {
                (0..k).map(|s| pa[s] * pb[s] / (omega[s] * omega[s])).sum()
            };
            let mut rg = vec![0.0; n_obs * n_gen];
            for o in 0..n_obs {
                let po = &phi[o * k..(o + 1) * k];
                for (g, def) in view.defs.iter().enumerate() {
                    let xs: f64 = def
                        .iter()
                        .map(|&(r, d)| d * x[o][view.interface_eqs[r]])
                        .sum();
                    rg[o * n_gen + g] = xs - modal(po, &view.phi_gen[g * k..(g + 1) * k]);
                }
            }
            resid_gen = Some(rg);
            // Against the bearing pairs: observations, then mid-span DOFs.
            let mut targets: Vec<Target> = obs
                .iter()
                .zip(phi.chunks(k.max(1)))
                .map(|(c, p)| (c.clone(), p.to_vec()))
                .collect();
            for &node in &model.midspan_nodes {
                for d in [1usize, 2] {
                    let c: Vec<(usize, f64)> = a
                        .dof_map
                        .eq(node, d)
                        .map(|e| (e, 1.0))
                        .into_iter()
                        .collect();
                    let p = phi_of(&c);
                    targets.push((c, p));
                }
            }
            let mut rb = vec![0.0; targets.len() * nb2];
            for (t, (c, pt)) in targets.iter().enumerate() {
                for j in 0..nb2 {
                    let xs: f64 = c.iter().map(|&(e, w)| w * x[j][e]).sum();
                    rb[t * nb2 + j] = xs - modal(pt, &phi[j * k..(j + 1) * k]);
                }
            }
            resid_b = Some(rb);
        }
        Some(Self {
            k,
            laws,
            lines,
            n_obs,
            has_chord,
            phi,
            resid_gen,
            n_gen,
            resid_b,
            dashpot,
        })
    }

    /// The static residual displacement of generalised interface
    /// coordinate `g` under the bearing pseudo-forces `r` (the pair load
    /// −r_j c_j of each bearing direction j, as [`SupportStepper`] applies
    /// it): −Σ_j G_r(g, j) r_j, by the symmetry of G_r the transposed
    /// observation rows. 0 without residual flexibility.
    pub fn rail_residual(&self, g: usize, r: &[f64]) -> f64 {
        let Some(rg) = &self.resid_gen else {
            return 0.0;
        };
        let mut u = 0.0;
        for (j, &rj) in r.iter().enumerate() {
            if rj != 0.0 {
                u -= rg[j * self.n_gen + g] * rj;
            }
        }
        u
    }

    /// Number of bearings observed.
    pub fn bearing_count(&self) -> usize {
        self.laws.len()
    }

    /// Whether any bearing follows the bilinear law.
    pub fn has_hysteresis(&self) -> bool {
        self.laws.iter().any(|l| l.is_some())
    }

    /// The compliance of the bearing pairs (2nb × 2nb) for a Newmark
    /// diagonal `d` of the modes: P + G_r,BB with P = Φ_B D⁻¹ Φ_Bᵀ — the
    /// bridge alone, the Jacobian of the bearing iteration. In a dynamic
    /// step (`a1` = ∂q̇/∂q of the integrator) the dashpots' residual part
    /// −G_r,BB c Φ_B q̇ ([`SupportStepper::observe`]) depends on r too,
    /// through q̇: it adds −a₁ G_r,BB diag(c) P.
    fn compliance(&self, d: &[f64], a1: Option<f64>) -> Vec<f64> {
        let (k, nb2) = (self.k, 2 * self.laws.len());
        let mut p = vec![0.0; nb2 * nb2];
        for i in 0..nb2 {
            for j in 0..nb2 {
                let (pi, pj) = (&self.phi[i * k..(i + 1) * k], &self.phi[j * k..(j + 1) * k]);
                p[i * nb2 + j] = (0..k).map(|q| pi[q] * pj[q] / d[q]).sum();
            }
        }
        let mut c = p.clone();
        if let Some(rb) = &self.resid_b {
            for i in 0..nb2 {
                for j in 0..nb2 {
                    let mut s = rb[i * nb2 + j];
                    if let Some(a1) = a1 {
                        for l in 0..nb2 {
                            s -= a1 * rb[i * nb2 + l] * self.dashpot[l] * p[l * nb2 + j];
                        }
                    }
                    c[i * nb2 + j] += s;
                }
            }
        }
        c
    }
}

/// The support points' state in a run: the bearings' committed states and
/// the iteration's scratch.
#[derive(Clone, Debug)]
pub struct SupportStepper {
    committed: Vec<BearingState>,
    trial: Vec<Option<BearingResponse>>,
    /// Pseudo-force amplitudes r = f − K_u δ per bearing and direction (N).
    r: Vec<f64>,
    /// The dashpots' forces c δ̇ per bearing and direction this iterate
    /// (N), from the modal velocities.
    r_dashpot: Vec<f64>,
    /// This iterate's observations: bearing deformations, chord points.
    obs: Vec<f64>,
    /// Bridge-alone bearing compliance: dynamic and static step.
    c_dyn: Vec<f64>,
    c_static: Vec<f64>,
    jac: Vec<f64>,
    rhs: Vec<f64>,
    /// Iterations of the last step.
    pub iterations: usize,
    /// The largest residual |r̂ − r| / Q_d of the last iterate.
    pub residual: f64,
}

impl SupportStepper {
    /// Fresh (virgin bearings) for a run with integrator `nm` and the
    /// modes' circular frequencies and modal damping.
    pub fn new(sm: &SupportModal, nm: Newmark, omega: &[f64], damping: &[f64]) -> Self {
        let nb = sm.laws.len();
        let d_dyn: Vec<f64> = (0..sm.k)
            .map(|s| nm.a0 + nm.a1 * damping[s] + omega[s] * omega[s])
            .collect();
        let d_st: Vec<f64> = omega.iter().map(|w| w * w).collect();
        Self {
            committed: vec![BearingState::default(); nb],
            trial: vec![None; nb],
            r: vec![0.0; 2 * nb],
            r_dashpot: vec![0.0; 2 * nb],
            obs: vec![0.0; sm.n_obs],
            c_dyn: sm.compliance(&d_dyn, Some(nm.a1)),
            c_static: sm.compliance(&d_st, None),
            jac: vec![0.0; 4 * nb * nb],
            rhs: vec![0.0; 2 * nb],
            iterations: 0,
            residual: 0.0,
        }
    }

    /// Start a step: r from the committed states (exact while the bearings
    /// stay elastic), written as the modal load −Φ_Bᵀ r into `load` (k).
    pub fn predict(&mut self, sm: &SupportModal, load: &mut [f64]) {
        for (b, law) in sm.laws.iter().enumerate() {
            let k1 = law.map(|l| l.elastic_stiffness - l.post_yield_stiffness);
            for c in 0..2 {
                self.r[2 * b + c] = k1.map_or(0.0, |k1| -k1 * self.committed[b].plastic[c]);
            }
        }
        self.iterations = 0;
        self.modal_load(sm, load);
    }

    fn modal_load(&self, sm: &SupportModal, load: &mut [f64]) {
        load.fill(0.0);
        for (j, &rj) in self.r.iter().enumerate() {
            if rj != 0.0 {
                let pj = &sm.phi[j * sm.k..(j + 1) * sm.k];
                for s in 0..sm.k {
                    load[s] -= rj * pj[s];
                }
            }
        }
    }

    /// The bilinear bearings' pseudo-forces r of this iterate (N; per
    /// bearing x then z; zero for a linear link).
    pub fn pseudo_forces(&self) -> &[f64] {
        &self.r
    }

    /// Observe the step's solution: modal state `q` and velocity `qd`
    /// (None in the static start), contact rows over the generalised
    /// coordinates `grow` and their forces on the bridge `f`.
    ///
    /// The static residual part counts every force that acts on a
    /// bearing's node pair outside the modes' stiffness: the pseudo-force
    /// r and the dashpot's c δ̇ (δ̇ = Φ_B q̇). The modes carry the dashpot
    /// through ΦᵀC_bΦ q̇ but, truncated, give a concentrated force no local
    /// deformation; without its residual the LRB span's lateral deflection
    /// under an earthquake (ξ_eff = 0.26) converged only as the cut-off
    /// rose (3.23 / 3.35 / 3.42 / 3.46 mm at 40 / 60 / 80 / 120 Hz), and
    /// with it is flat (docs/DESIGN.md §5).
    pub fn observe(
        &mut self,
        sm: &SupportModal,
        q: &[f64],
        qd: Option<&[f64]>,
        grow: &[Vec<(usize, f64)>],
        f: &[f64],
    ) {
        let (k, nb2) = (sm.k, 2 * sm.laws.len());
        for j in 0..nb2 {
            self.r_dashpot[j] = match qd {
                Some(qd) if sm.dashpot[j] != 0.0 => {
                    sm.dashpot[j] * dot(&sm.phi[j * k..(j + 1) * k], &qd[..k])
                }
                _ => 0.0,
            };
        }
        for o in 0..sm.n_obs {
            let po = &sm.phi[o * k..(o + 1) * k];
            let mut u = dot(po, &q[..k]);
            if let Some(rg) = &sm.resid_gen {
                let row = &rg[o * sm.n_gen..(o + 1) * sm.n_gen];
                for (c, gr) in grow.iter().enumerate() {
                    if f[c] != 0.0 {
                        let s: f64 = gr.iter().map(|&(g, w)| w * row[g]).sum();
                        u += f[c] * s;
                    }
                }
            }
            if let Some(rb) = &sm.resid_b {
                for j in 0..nb2 {
                    u -= rb[o * nb2 + j] * (self.r[j] + self.r_dashpot[j]);
                }
            }
            self.obs[o] = u;
        }
    }

    /// One iterate of the bearing law at the observed deformations: true
    /// when converged (the trial responses are kept for [`Self::commit`]);
    /// otherwise r takes a Newton step, (I + (K_t − K_u) C) Δr = r̂ − r, and
    /// the new modal load is in `load`.
    pub fn update(&mut self, sm: &SupportModal, stat: bool, load: &mut [f64]) -> bool {
        let nb = sm.laws.len();
        let nb2 = 2 * nb;
        let mut worst = 0.0f64;
        for (b, law) in sm.laws.iter().enumerate() {
            let Some(law) = law else {
                self.trial[b] = None;
                self.rhs[2 * b] = 0.0;
                self.rhs[2 * b + 1] = 0.0;
                continue;
            };
            let d = [self.obs[2 * b], self.obs[2 * b + 1]];
            let t = law.trial(&self.committed[b], d);
            let k1 = law.elastic_stiffness - law.post_yield_stiffness;
            for c in 0..2 {
                let r_hat = if t.yielding {
                    t.force[c] - law.elastic_stiffness * d[c]
                } else {
                    -k1 * self.committed[b].plastic[c]
                };
                self.rhs[2 * b + c] = r_hat - self.r[2 * b + c];
                worst = worst.max(self.rhs[2 * b + c].abs() / law.characteristic_strength);
            }
            self.trial[b] = Some(t);
        }
        self.residual = worst;
        self.iterations += 1;
        if worst <= BEARING_TOLERANCE {
            return true;
        }
        // J = I + (K_t − K_u) C, block rows per bearing.
        let c = if stat { &self.c_static } else { &self.c_dyn };
        self.jac.fill(0.0);
        for i in 0..nb2 {
            self.jac[i * nb2 + i] = 1.0;
        }
        for (b, t) in self.trial.iter().enumerate() {
            let (Some(t), Some(law)) = (t, sm.laws[b]) else {
                continue;
            };
            for a in 0..2 {
                for e in 0..2 {
                    let kt = t.tangent[a][e] - if a == e { law.elastic_stiffness } else { 0.0 };
                    if kt == 0.0 {
                        continue;
                    }
                    for j in 0..nb2 {
                        self.jac[(2 * b + a) * nb2 + j] += kt * c[(2 * b + e) * nb2 + j];
                    }
                }
            }
        }
        let mut rhs = self.rhs.clone();
        if solve_dense(&mut self.jac, nb2, &mut rhs) {
            for j in 0..nb2 {
                self.r[j] += rhs[j];
            }
        } else {
            for j in 0..nb2 {
                self.r[j] += self.rhs[j];
            }
        }
        self.modal_load(sm, load);
        false
    }

    /// Accept the converged step: the bearings' states advance.
    pub fn commit(&mut self) {
        for (b, t) in self.trial.iter().enumerate() {
            if let Some(t) = t {
                self.committed[b] = t.state;
            }
        }
    }

    /// Each bearing's horizontal deformation (x, z) this step (m).
    pub fn bearing_deformation(&self, b: usize) -> [f64; 2] {
        [self.obs[2 * b], self.obs[2 * b + 1]]
    }

    /// Each bearing's horizontal force (x, z) this step (N): the law's for
    /// a bilinear bearing, NaN for a linear link (its force is K δ + C δ̇,
    /// not kept here).
    pub fn bearing_force(&self, b: usize) -> [f64; 2] {
        self.trial[b].map_or([f64::NAN; 2], |t| t.force)
    }

    /// Line l's chord displacement (vertical, lateral) under its mid-span
    /// node (m), or None when the line's supports do not move.
    pub fn chord(&self, sm: &SupportModal, l: usize) -> Option<[f64; 2]> {
        let o = 2 * sm.laws.len() + 2 * l;
        sm.has_chord[l].then(|| [self.obs[o], self.obs[o + 1]])
    }

    /// The mid-span displacement's residual part under the bearing
    /// pseudo-forces and dashpot forces (vertical, lateral) of line l (m).
    pub fn midspan_correction(&self, sm: &SupportModal, l: usize) -> [f64; 2] {
        let nb2 = 2 * sm.laws.len();
        let Some(rb) = &sm.resid_b else {
            return [0.0; 2];
        };
        std::array::from_fn(|d| {
            let t = sm.n_obs + 2 * l + d;
            -(0..nb2)
                .map(|j| rb[t * nb2 + j] * (self.r[j] + self.r_dashpot[j]))
                .sum::<f64>()
        })
    }

    /// Number of lines.
    pub fn lines(sm: &SupportModal) -> usize {
        sm.lines
    }
}

/// Dense LU with partial pivoting, in place; false if singular.
pub(super) fn solve_dense(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    for col in 0..n {
        let p = (col..n)
            .max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))
            .unwrap_or(col);
        if a[p * n + col].abs() < 1e-300 {
            return false;
        }
        if p != col {
            for j in 0..n {
                a.swap(p * n + j, col * n + j);
            }
            b.swap(p, col);
        }
        for i in col + 1..n {
            let f = a[i * n + col] / a[col * n + col];
            if f != 0.0 {
                for j in col..n {
                    a[i * n + j] -= f * a[col * n + j];
                }
                b[i] -= f * b[col];
            }
        }
    }
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|j| a[i * n + j] * b[j]).sum();
        b[i] = (b[i] - s) / a[i * n + i];
    }
    true
}
