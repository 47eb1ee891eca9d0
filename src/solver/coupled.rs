//! The coupled vehicle–bridge stepper (paper Eqs. 5–12, docs/DESIGN.md §3.3, §5).
//!
//! The bridge is kept in its free-interface modal coordinates q (Eq. 2, a
//! diagonal block), each vehicle in physical coordinates. At every step the
//! wheelsets' rail coordinates η (vertical, lateral and roll of the rail
//! under each wheelset) couple the two through the compatibility of Eq. 3,
//! u_w = η + r (r: irregularity and hunting), and the equal and opposite
//! interface forces of Eq. 6. The second coordinate transformation is done
//! numerically: with Newmark's relations every unknown is affine in η, so
//! one small dense system (I + G Z) η = η₀ + G f₁ of the size of the contact
//! coordinates is solved per step, where
//!
//! - G = A D⁻¹ Aᵀ + G_r: the compliance of the rail under the wheelsets,
//!   modal part (A: mode shapes at the moving contact points, interpolated
//!   with the rail elements' Hermite functions; D: the diagonal Newmark
//!   matrix of the modes) plus the static residual flexibility of the
//!   truncated modes (the residual attachment modes in their static form);
//! - Z: the vehicles' dynamic stiffness seen from their wheelsets, constant
//!   over the run and precomputed.
//!
//! A step therefore costs O(k·m + m³) for k modes and m contact
//! coordinates, not O((k + n_v)³). The constant part is kept small by
//! precomputing what does not move: the rails' compliance H in
//! generalised interface coordinates (once per structure and step size),
//! each rail element's generalised contact rows (`ContactTemplate`: a
//! wheelset's rows are then its four Hermite values placed on known
//! coordinates), and the vehicles' condensed step matrices; per step, G is
//! contracted from H by wheelset blocks and the contact system solved by
//! a small Cholesky.

use nalgebra::{DMatrix, DVector};

use super::kernels::{axpy, dot};

use super::newmark::Newmark;
use crate::model::assembly::{Assembled, sparse_mul};
use crate::model::fe::{FeModel, RailSide};
use crate::model::rail::{RailInterpolation, interpolate_into, rail_extent};
use crate::model::vehicle_matrices::VehicleMatrices;
use crate::reduction::eigen::SpdSolver;
use crate::reduction::modal::ModalBasis;

/// Mode shapes at the rail DOFs and the modal damping of the bridge.
#[derive(Clone, Debug)]
pub struct BridgeModal {
    /// Number of retained modes k.
    pub k: usize,
    /// Circular frequencies ω_s (rad/s).
    pub omega: Vec<f64>,
    /// Diagonal modal damping c_s = 2ξ_sω_s + (ΦᵀC_bΦ)_ss (1/s).
    pub damping: Vec<f64>,
    /// Off-diagonal part of ΦᵀC_bΦ (bearing dashpots), applied explicitly
    /// with the predicted velocities, in low-rank form; None when
    /// negligible.
    pub off_diagonal: Option<BearingDamping>,
    /// Modal participation Γ = Φᵀ M r of a rigid vertical (0) and lateral
    /// (1) translation: the modal loads of uniform support excitation.
    pub participation: [Vec<f64>; 2],
    /// Index of each equation among the interface rows, or `usize::MAX`.
    row_of_eq: Vec<usize>,
    /// Φ rows of the interface equations (rails and mid-span nodes),
    /// row-major, k per row.
    rows: Vec<f64>,
    /// The generalised interface coordinates u_g in which the contacts are
    /// evaluated: where the two rails of a line have nodes at the same
    /// stations, each pair of like rail DOFs (u_y, θ_z, u_z, θ_y) becomes
    /// its mean and its half-difference over the half gauge b, so that a
    /// wheelset's vertical, lateral and roll coordinates each touch four
    /// coordinates instead of eight; every other interface row is its own
    /// coordinate. For each interface row: u_row = Σ c·u_g over (g, c).
    gen_of_row: Vec<Vec<(usize, f64)>>,
    /// Number of generalised interface coordinates.
    n_gen: usize,
    /// The leading ones a wheel contact can touch.
    n_contact_gen: usize,
    /// Φ in generalised coordinates (C⁻¹ Φ), row-major, k per row.
    phi_gen: Vec<f64>,
    /// Static residual flexibility G_r = K⁻¹ − Φ Λ⁻¹ Φᵀ in generalised
    /// coordinates (C⁻¹ G_r C⁻ᵀ), row-major; None when residual modes are
    /// switched off.
    residual_gen: Option<Vec<f64>>,
    /// The rails' dynamic compliance for the first integrator that asked
    /// ([`BridgeModal::compliance`]): derived data, computed once and
    /// shared by every run on this structure.
    compliance: std::sync::OnceLock<std::sync::Arc<RailCompliance>>,
    /// Per line whose rails share stations: the generalised coordinates
    /// each rail element's contact rows touch, so that a wheelset on the
    /// deck (or on an approach transition) gets its rows from the Hermite
    /// functions directly.
    contact_templates: Vec<ContactTemplate>,
    /// The bearings and the spans' chord supports (docs/DESIGN.md §5, §6);
    /// None when there are neither.
    pub support: Option<super::bearings::SupportModal>,
    /// The leading modes (ω ascending) whose accelerations make up the
    /// recorded bridge (deck) accelerations: those up to the band of
    /// EN 1990 A2.4.4.2.1(4)P by default ([`deck_acceleration_band_hz`],
    /// docs/DESIGN.md §6), or up to `[case.solver]
    /// deck_acceleration_band_hz` ([`BridgeModal::with_acceleration_band`]).
    pub acceleration_modes: usize,
    /// The deck-acceleration band (Hz) set by
    /// [`BridgeModal::with_acceleration_band`]; None (modes up to the
    /// EN 1990 band, no filter) for a bridge built directly.
    pub acceleration_band_hz: Option<f64>,
}

/// The bearing dashpots' modal damping ΦᵀC_bΦ without its diagonal (the
/// diagonal is implicit, in [`BridgeModal::damping`]), in the low-rank
/// form U Λ Uᵀ − diag: C_b has rank at most the number of bearing dashpot
/// directions, so its modal image does too, and the explicit coupling
/// costs 2rk + k per step instead of k². Λ may be negative: a bilinear
/// bearing's dashpot −β K_u cancels its share of the Rayleigh damping
/// (docs/DESIGN.md §3.1).
#[derive(Clone, Debug)]
pub struct BearingDamping {
    /// U (k × r, column j contiguous): the eigenvectors of ΦᵀC_bΦ whose
    /// eigenvalues exceed 10⁻¹² of the largest in magnitude.
    u: Vec<f64>,
    /// Λ: those eigenvalues (1/s).
    lambda: Vec<f64>,
    k: usize,
    /// The diagonal of U Λ Uᵀ, which the explicit part leaves out.
    diag: Vec<f64>,
}

impl BearingDamping {
    /// From the dense ΦᵀC_bΦ (k × k, symmetric).
    fn from_modal(full: DMatrix<f64>) -> Self {
        let k = full.nrows();
        let eig = nalgebra::SymmetricEigen::new(full);
        let top = eig.eigenvalues.iter().fold(0.0f64, |m, &l| m.max(l.abs()));
        let (mut u, mut lambda) = (Vec::new(), Vec::new());
        for (j, &l) in eig.eigenvalues.iter().enumerate() {
            if l.abs() > 1e-12 * top {
                u.extend(eig.eigenvectors.column(j).iter());
                lambda.push(l);
            }
        }
        let diag = (0..k)
            .map(|s| {
                (0..lambda.len())
                    .map(|j| lambda[j] * u[j * k + s] * u[j * k + s])
                    .sum()
            })
            .collect();
        Self { u, lambda, k, diag }
    }

    /// The rank r kept.
    pub fn rank(&self) -> usize {
        self.lambda.len()
    }

    /// b −= (U Λ Uᵀ − diag) v, with `z` (length r) as scratch.
    #[inline(always)]
    fn subtract_from(&self, b: &mut [f64], v: &[f64], z: &mut [f64]) {
        let k = self.k;
        for (j, zj) in z.iter_mut().enumerate() {
            *zj = self.lambda[j] * dot(&self.u[j * k..(j + 1) * k], v);
        }
        for s in 0..k {
            b[s] += self.diag[s] * v[s];
        }
        for (j, &zj) in z.iter().enumerate() {
            axpy(b, -zj, &self.u[j * k..(j + 1) * k]);
        }
    }
}

/// The frequency band (Hz) of the deck accelerations by EN 1990
/// A2.4.4.2.1(4)P: the modes up to the greatest of 30 Hz, 1.5 × the
/// fundamental frequency and the third mode's frequency count (the codes'
/// limits on deck acceleration are calibrated on that band; the modes above
/// it add content the limits never saw). `omega`: the bridge's circular
/// frequencies, ascending; the rule needs the first three, so a shorter
/// list gives what it can.
pub fn deck_acceleration_band_hz(omega: &[f64]) -> f64 {
    let hz = |w: f64| w / (2.0 * std::f64::consts::PI);
    let f1 = omega.first().copied().map(hz).unwrap_or(0.0);
    let f3 = omega.get(2).copied().map(hz).unwrap_or(0.0);
    30f64.max(1.5 * f1).max(f3)
}

/// The number of leading modes of `omega` (ascending) at or below `f_hz`.
fn modes_up_to(omega: &[f64], f_hz: f64) -> usize {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    omega.iter().take_while(|&&o| o <= w).count()
}

/// The generalised contact rows of one line's rail elements, precomputed.
///
/// With paired rails (see [`BridgeModal`]) a wheelset at ξ in element e
/// has the rows vertical = Σ N_p ū_p, lateral = Σ ±N_p z̄_p and roll =
/// Σ 2(N_p/2b_w)·b δu_p over the element's four Hermite slots p: the mean
/// or half-difference coordinate of each slot, weighted by its shape
/// function (on an approach transition: the end node's displacement and
/// slope, faded). [`ContactTemplate::rows`] writes them with the very
/// operations [`BridgeModal::generalise`] performs on the rows over
/// equations, so both paths give bit-identical weights; an element whose
/// DOFs are not all paired (a restrained or unpaired rail DOF) has no
/// template and takes the general path.
#[derive(Clone, Debug)]
struct ContactTemplate {
    /// The line.
    line: u32,
    /// Station positions x (m) of the left rail's nodes (the right rail's
    /// are bitwise equal).
    xs: Vec<f64>,
    /// Per element, per slot (u_a, θ_a, u_b, θ_b): the vertical mean, the
    /// vertical half-difference with its factor b, and the lateral mean.
    elements: Vec<Option<[SlotCoordinates; 4]>>,
    /// Per element: the first of its twelve generalised coordinates when
    /// they are contiguous in the station layout [ū_y, θ̄_z, δu_y, δθ_z,
    /// ū_z, θ̄_y] × 2 inside the compliance H (the wheelset-block kernel
    /// of the step's G).
    block_base: Vec<Option<usize>>,
}

/// Local offsets, inside a wheelset's twelve contiguous generalised
/// coordinates, of the four Hermite slots of its vertical, lateral and
/// roll rows.
const BLOCK_OFFSETS: [[usize; 4]; 3] = [[0, 1, 6, 7], [4, 5, 10, 11], [2, 3, 8, 9]];

/// A wheelset whose three contact rows lie on one templated element with
/// contiguous coordinates: its rows' indices among the contact
/// coordinates (vertical, lateral, roll), the first coordinate and the
/// rows' slot weights (zeros kept).
#[derive(Clone, Copy, Debug)]
struct WheelsetBlock {
    rows: [usize; 3],
    base: usize,
    weights: [[f64; 4]; 3],
}

impl WheelsetBlock {
    /// The rail compliance between this wheelset's rows a and `other`'s
    /// rows b, G_ab = w_aᵀ H w_b: for each row a, its compliance against
    /// the other's twelve coordinates (four contiguous stretches of H,
    /// vectorised), then the other's rows. With `upper` only b ≥ a is
    /// computed (the block with itself; the rest stays zero).
    #[inline(always)]
    fn compliance_with(
        &self,
        other: &WheelsetBlock,
        h: &[f64],
        nh: usize,
        upper: bool,
    ) -> [[f64; 3]; 3] {
        let mut g = [[0.0; 3]; 3];
        for a in 0..3 {
            let mut u = [0.0; 12];
            for p in 0..4 {
                let wp = self.weights[a][p];
                let o = (self.base + BLOCK_OFFSETS[a][p]) * nh + other.base;
                for (uq, &hq) in u.iter_mut().zip(&h[o..o + 12]) {
                    *uq += wp * hq;
                }
            }
            for b in if upper { a..3 } else { 0..3 } {
                let (o, w) = (&BLOCK_OFFSETS[b], &other.weights[b]);
                g[a][b] = (w[0] * u[o[0]] + w[1] * u[o[1]]) + (w[2] * u[o[2]] + w[3] * u[o[3]]);
            }
        }
        g
    }
}

/// The generalised coordinates of one Hermite slot of a rail element.
#[derive(Clone, Copy, Debug)]
struct SlotCoordinates {
    vertical_mean: usize,
    vertical_difference: usize,
    /// The half gauge b of the slot's station (u_L = ū + b δu).
    half_gauge: f64,
    lateral_mean: usize,
}

impl ContactTemplate {
    /// Build the template of a line, or None when its rails do not share
    /// stations bitwise.
    fn build(
        model: &FeModel,
        a: &Assembled,
        row_of_eq: &[usize],
        gen_of_row: &[Vec<(usize, f64)>],
        n_contact_gen: usize,
        line: u32,
    ) -> Option<Self> {
        let left = model.rail(line, RailSide::Left)?;
        let right = model.rail(line, RailSide::Right)?;
        let x = |n: usize| model.nodes[n].position[0];
        if left.nodes.len() != right.nodes.len()
            || left.nodes.len() < 2
            || left
                .nodes
                .iter()
                .zip(&right.nodes)
                .any(|(&l, &r)| l == r || x(l).to_bits() != x(r).to_bits())
        {
            return None;
        }
        let xs: Vec<f64> = left.nodes.iter().map(|&n| x(n)).collect();
        // The (mean, half-difference, b) of a DOF pair, when it is paired
        // exactly as `generalised_coordinates` pairs it.
        let pair = |nl: usize, nr: usize, d: usize| -> Option<(usize, usize, f64)> {
            let row = |n: usize| {
                let e = a.dof_map.eq(n, d)?;
                let r = row_of_eq[e];
                (r != usize::MAX).then_some(r)
            };
            let (el, er) = (&gen_of_row[row(nl)?], &gen_of_row[row(nr)?]);
            match (&el[..], &er[..]) {
                (&[(gm, cl), (gd, b)], &[(gm2, cr), (gd2, mb)])
                    if cl == 1.0
                        && cr == 1.0
                        && gm == gm2
                        && gd == gd2
                        && mb == -b
                        && b > 0.0
                        && gm < n_contact_gen =>
                {
                    Some((gm, gd, b))
                }
                _ => None,
            }
        };
        let elements = (0..xs.len() - 1)
            .map(|k| {
                let slot = |p: usize| -> Option<SlotCoordinates> {
                    let i = k + p / 2;
                    let (nl, nr) = (left.nodes[i], right.nodes[i]);
                    // Slots u (p even) and θ (p odd): vertical u_y, θ_z;
                    // lateral u_z, θ_y.
                    let (dv, dl) = if p.is_multiple_of(2) { (1, 2) } else { (5, 4) };
                    let (vm, vd, b) = pair(nl, nr, dv)?;
                    let (lm, _, _) = pair(nl, nr, dl)?;
                    (vd < n_contact_gen).then_some(SlotCoordinates {
                        vertical_mean: vm,
                        vertical_difference: vd,
                        half_gauge: b,
                        lateral_mean: lm,
                    })
                };
                Some([slot(0)?, slot(1)?, slot(2)?, slot(3)?])
            })
            .collect::<Vec<_>>();
        let block_base = elements
            .iter()
            .map(|e| {
                let sl = e.as_ref()?;
                let base = sl[0].vertical_mean;
                let fits = (0..4).all(|p| {
                    sl[p].vertical_mean == base + BLOCK_OFFSETS[0][p]
                        && sl[p].lateral_mean == base + BLOCK_OFFSETS[1][p]
                        && sl[p].vertical_difference == base + BLOCK_OFFSETS[2][p]
                });
                (fits && base + 12 <= n_contact_gen).then_some(base)
            })
            .collect();
        Some(Self {
            line,
            xs,
            elements,
            block_base,
        })
    }

    /// The generalised rows (vertical, then lateral and roll as `coords`
    /// asks) of a wheelset at x, with half contact distance `half`: on
    /// the deck from the element's Hermite functions; on the approach
    /// within the joint's reach of a deck end from the end node's
    /// displacement and slope, weighted as [`ApproachJoint`] says; beyond
    /// it, none. Some(on
    /// the bridge), or None, with `rows` untouched, when x's element has
    /// no template (the caller takes the general path).
    ///
    /// With both lateral and roll rows and contiguous coordinates, `block`
    /// gets the wheelset's base coordinate and slot weights (the caller
    /// sets the rows' indices).
    fn rows(
        &self,
        x: f64,
        half: f64,
        coords: (bool, bool),
        joint: ApproachJoint,
        rows: &mut [Vec<(usize, f64)>],
        block: &mut Option<WheelsetBlock>,
    ) -> Option<bool> {
        let xs = &self.xs;
        let n = xs.len();
        let (x0, x1) = (xs[0], xs[n - 1]);
        // The element, and the weights of its slots (u_a, θ_a, u_b, θ_b):
        // Hermite's N(ξ) on the deck; on the approach s·(u_e + θ_e·Δx) at
        // the end node e (N and N' there are unit vectors).
        let (k, nh) = if x < x0 || x > x1 {
            let (dist, dx) = if x < x0 {
                (x0 - x, x - x0)
            } else {
                (x - x1, x - x1)
            };
            if dist >= joint.reach() {
                for row in rows.iter_mut() {
                    row.clear();
                }
                *block = None;
                return Some(false);
            }
            // The approach rail (see `ApproachJoint`): a share s on the
            // end node's displacement, r·Δx on its slope.
            let (s, sl) = joint.weights(dist, dx);
            if x < x0 {
                (0, [s, sl, 0.0, 0.0])
            } else {
                (n - 2, [0.0, 0.0, s, sl])
            }
        } else {
            // Element k with xs(k) ≤ x ≤ xs(k+1), as `interpolate_into`
            // finds it.
            let k = match xs.partition_point(|&s| s <= x) {
                0 => 0,
                p if p >= n => n - 2,
                p => p - 1,
            };
            let l = xs[k + 1] - xs[k];
            let xi = ((x - xs[k]) / l).clamp(0.0, 1.0);
            (k, crate::model::elements::hermite(xi, l))
        };
        let slots = self.elements[k].as_ref()?;
        for row in rows.iter_mut() {
            row.clear();
        }
        let mut weights = [[0.0; 4]; 3];
        // Vertical: each rail carries N_p/2 on its DOF, whose mean gets
        // N_p/2 + N_p/2 and whose half-difference N_p/2·b − N_p/2·b = 0.
        for (p, sl) in slots.iter().enumerate() {
            if nh[p] != 0.0 {
                let w = nh[p] * 0.5;
                weights[0][p] = w + w;
                rows[0].push((sl.vertical_mean, w + w));
            }
        }
        let mut c = 1;
        if coords.0 {
            // Lateral: w = N₀u_z − N₁θ_y + N₂u_z − N₃θ_y.
            for (p, sl) in slots.iter().enumerate() {
                let np = if p.is_multiple_of(2) { nh[p] } else { -nh[p] };
                if np != 0.0 {
                    let w = np * 0.5;
                    weights[1][p] = w + w;
                    rows[c].push((sl.lateral_mean, w + w));
                }
            }
            c += 1;
        }
        if coords.1 {
            // Roll: ±N_p/2b_w on the two rails; their means cancel and the
            // half-difference gets 2·(N_p/2b_w)·b.
            let s = 0.5 / half;
            for (p, sl) in slots.iter().enumerate() {
                if nh[p] != 0.0 {
                    let t = (nh[p] * s) * sl.half_gauge;
                    weights[2][p] = t + t;
                    rows[c].push((sl.vertical_difference, t + t));
                }
            }
        }
        *block = match self.block_base[k] {
            Some(base) if coords.0 && coords.1 => Some(WheelsetBlock {
                rows: [0; 3],
                base,
                weights,
            }),
            _ => None,
        };
        Some(true)
    }
}

/// The joint between a deck end and its approach (docs/DESIGN.md §3.3).
///
/// The rail is continuous over the joint; beyond the deck end it runs on
/// the abutment. A wheel at distance d beyond the deck end rides on
///
///   u(d) = s(d)·u_e + r(d)·θ_e·Δx,   Δx = x − x_e (±d),
///
/// with u_e, θ_e the displacement and slope of the deck end's rail node,
/// s a C² fade from 1 to 0 over `transition` and r one over
/// `rail_bending`. By virtue of work the wheel's load P goes where the
/// rail takes it: s·P onto the deck end's node, (1 − s)·P onto the
/// abutment, and the moment P·r·Δx that the rail's bending carries into
/// the deck end. The second term keeps the path's slope continuous at
/// the joint (u'(x_e) = θ_e), so a kinematically guided wheel meets no
/// kink; its length is the rail's own bending length, short beside the
/// span, so the moment it carries is small (a wheel beyond a deck end
/// does not lift the span as an overhang would).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachJoint {
    /// Load-sharing length of the approach rail (m).
    pub transition: f64,
    /// Bending length of the rail over the joint (m).
    pub rail_bending: f64,
}

impl ApproachJoint {
    /// How far beyond a deck end a wheel still touches the deck (m).
    pub fn reach(&self) -> f64 {
        self.transition.max(self.rail_bending)
    }

    /// The weights (on u_e, on θ_e) of a wheel at `dist` > 0 beyond the
    /// deck end, at `dx` = x − x_e.
    fn weights(&self, dist: f64, dx: f64) -> (f64, f64) {
        let fade = |len: f64| {
            if dist < len {
                approach_fade(dist, len)
            } else {
                0.0
            }
        };
        (fade(self.transition), fade(self.rail_bending) * dx)
    }
}

/// The C² smooth fade s = ξ³(10 − 15ξ + 6ξ²), ξ = 1 − dist/len: one at
/// the deck end, zero with zero slope and curvature at `len`.
fn approach_fade(dist: f64, len: f64) -> f64 {
    c2_fade(1.0 - dist / len)
}

/// ξ³(10 − 15ξ + 6ξ²) for ξ in [0, 1]: 0 and 1 at the ends, with zero slope
/// and curvature there (the joint's fades and the start fade).
fn c2_fade(xi: f64) -> f64 {
    xi * xi * xi * (10.0 - 15.0 * xi + 6.0 * xi * xi)
}

/// H = Φ_g D⁻¹ Φ_gᵀ + G_r over the contact coordinates: the dynamic
/// compliance of the rails in generalised interface coordinates for one
/// Newmark step (D = a₀ + a₁c_s + ω_s², constant over a run). A step's G
/// is its bilinear form with the contact rows.
#[derive(Debug)]
pub struct RailCompliance {
    /// The integrator it was built for.
    pub newmark: Newmark,
    /// Its order (the contact coordinates).
    pub n: usize,
    /// Row-major n × n.
    pub h: Vec<f64>,
}

impl BridgeModal {
    /// The same bridge with its recorded accelerations in the band up to
    /// `f_hz` (Hz): the modes up to it, low-pass filtered at 2 `f_hz` (the
    /// code's "frequencies up to" the band, docs/DESIGN.md §6). The run
    /// path passes [`deck_acceleration_band_hz`] or `[case.solver]
    /// deck_acceleration_band_hz`.
    pub fn with_acceleration_band(mut self, f_hz: f64) -> Self {
        self.acceleration_modes = modes_up_to(&self.omega, f_hz);
        self.acceleration_band_hz = Some(f_hz);
        self
    }

    /// The corner (Hz) of the low-pass filter on the recorded deck
    /// accelerations ([`super::filter::Butterworth4`], docs/DESIGN.md §6):
    /// twice the band, so that the band's frequencies pass (gain ≥ 0.9976
    /// up to it) and the wheelsets' contact resonance does not. None (no
    /// filter) without a band set.
    pub fn acceleration_lowpass_hz(&self) -> Option<f64> {
        self.acceleration_band_hz.map(|b| 2.0 * b)
    }

    /// Index of an equation among the interface rows.
    pub fn interface_index(&self, eq: usize) -> Option<usize> {
        self.row_of_eq.get(eq).copied().filter(|&r| r != usize::MAX)
    }

    /// Φ row (length k) of an equation, if it is an interface equation.
    pub fn phi_row(&self, eq: usize) -> Option<&[f64]> {
        let r = *self.row_of_eq.get(eq)?;
        (r != usize::MAX).then(|| &self.rows[r * self.k..(r + 1) * self.k])
    }

    /// Residual flexibility between two interface equations.
    pub fn residual_between(&self, a: usize, b: usize) -> f64 {
        let (Some(g), Some(ra), Some(rb)) = (
            &self.residual_gen,
            self.interface_index(a),
            self.interface_index(b),
        ) else {
            return 0.0;
        };
        let mut s = 0.0;
        for &(ga, ca) in &self.gen_of_row[ra] {
            for &(gb, cb) in &self.gen_of_row[rb] {
                s += ca * cb * g[ga * self.n_gen + gb];
            }
        }
        s
    }

    /// Whether the static residual flexibility of the truncated modes is
    /// kept.
    pub fn has_residual_flexibility(&self) -> bool {
        self.residual_gen.is_some()
    }

    /// Number of generalised interface coordinates.
    pub fn generalised_len(&self) -> usize {
        self.n_gen
    }

    /// Express a contact row given over equations, Σ w·u_e, over the
    /// generalised interface coordinates (w_g = Cᵀ w), merging repeated
    /// coordinates and dropping exact cancellations. `acc` (length
    /// [`Self::generalised_len`], zero) and `touched` (false) are scratch,
    /// left as they came.
    fn generalise(
        &self,
        row: &[(usize, f64)],
        acc: &mut [f64],
        touched: &mut [bool],
        out: &mut Vec<(usize, f64)>,
    ) {
        out.clear();
        for &(e, w) in row {
            let Some(r) = self.interface_index(e) else {
                continue;
            };
            for &(g, c) in &self.gen_of_row[r] {
                if !touched[g] {
                    touched[g] = true;
                    out.push((g, 0.0));
                }
                acc[g] += w * c;
            }
        }
        for slot in out.iter_mut() {
            slot.1 = acc[slot.0];
            acc[slot.0] = 0.0;
            touched[slot.0] = false;
        }
        out.retain(|&(_, v)| v != 0.0);
    }

    /// The rails' dynamic compliance for a Newmark step: computed on the
    /// first call and shared by every later run with the same step (the
    /// sweep's samples); another step gets a fresh, uncached one.
    pub fn compliance(&self, newmark: Newmark) -> std::sync::Arc<RailCompliance> {
        let build = || std::sync::Arc::new(self.build_compliance(newmark));
        let cached = self.compliance.get_or_init(build);
        if cached.newmark == newmark {
            cached.clone()
        } else {
            build()
        }
    }

    /// Newmark's diagonal D = a₀ + a₁c_s + ω_s² of the modes.
    fn newmark_diagonal(&self, nm: Newmark) -> Vec<f64> {
        (0..self.k)
            .map(|s| nm.a0 + nm.a1 * self.damping[s] + self.omega[s] * self.omega[s])
            .collect()
    }

    fn build_compliance(&self, nm: Newmark) -> RailCompliance {
        let (k, ng, n) = (self.k, self.n_gen, self.n_contact_gen);
        let d = self.newmark_diagonal(nm);
        let mut h = vec![0.0; n * n];
        if let Some(gr) = &self.residual_gen {
            for i in 0..n {
                h[i * n..(i + 1) * n].copy_from_slice(&gr[i * ng..i * ng + n]);
            }
        }
        let mut scaled = vec![0.0; k];
        for gi in 0..n {
            let pi = self.phi_gen_row(gi);
            for s in 0..k {
                scaled[s] = pi[s] / d[s];
            }
            for gj in gi..n {
                let v = dot(&scaled, self.phi_gen_row(gj));
                h[gi * n + gj] += v;
                if gj != gi {
                    h[gj * n + gi] += v;
                }
            }
        }
        RailCompliance { newmark: nm, n, h }
    }

    /// Φ row (length k) of a generalised coordinate.
    fn phi_gen_row(&self, g: usize) -> &[f64] {
        &self.phi_gen[g * self.k..(g + 1) * self.k]
    }
}

/// Pair the like DOFs of each line's two rails where their nodes share
/// stations (see [`BridgeModal`]). Returns, per generalised coordinate,
/// its definition over interface rows (u_g = Σ d·u_row); per interface
/// row, its expansion over generalised coordinates; and the number of
/// leading coordinates a wheel contact can touch. Those come first, line
/// by line and station by station ([ū_y, θ̄_z, δu_y, δθ_z, ū_z, θ̄_y] per
/// station, so that a wheelset's twelve are contiguous); the lateral
/// half-differences, which no wheelset coordinate sees, and the rows off
/// the rails come last.
#[allow(clippy::type_complexity)]
fn generalised_coordinates(
    model: &FeModel,
    a: &Assembled,
    row_of_eq: &[usize],
    n_rows: usize,
    n_rail_rows: usize,
) -> (Vec<Vec<(usize, f64)>>, Vec<Vec<(usize, f64)>>, usize) {
    let mut defs: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut expand: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n_rows];
    // Lateral half-differences, placed after the contact coordinates.
    let mut deferred: Vec<(usize, usize, f64)> = Vec::new();
    let row = |node: usize, d: usize| {
        a.dof_map
            .eq(node, d)
            .map(|e| row_of_eq[e])
            .filter(|&r| r != usize::MAX)
    };
    let mut lines: Vec<u32> = model.rails.iter().map(|r| r.line).collect();
    lines.sort_unstable();
    lines.dedup();
    for line in lines {
        let (Some(left), Some(right)) = (
            model.rail(line, RailSide::Left),
            model.rail(line, RailSide::Right),
        ) else {
            continue;
        };
        if left.nodes.len() != right.nodes.len() {
            continue;
        }
        for (&nl, &nr) in left.nodes.iter().zip(&right.nodes) {
            let (pl, pr) = (model.nodes[nl].position, model.nodes[nr].position);
            let b = 0.5 * (pl[2] - pr[2]).abs();
            let tol = 1e-9 * (1.0 + pl[0].abs());
            if nl == nr || (pl[0] - pr[0]).abs() > tol || !(b > 0.0) {
                continue;
            }
            let mut pairs = Vec::with_capacity(4);
            for d in [1usize, 5, 2, 4] {
                let (Some(rl), Some(rr)) = (row(nl, d), row(nr, d)) else {
                    continue;
                };
                if !expand[rl].is_empty() || !expand[rr].is_empty() || rl == rr {
                    continue;
                }
                pairs.push((d, rl, rr));
            }
            // Mean m = (u_L + u_R)/2, half-difference δ = (u_L − u_R)/2b;
            // u_L = m + b δ, u_R = m − b δ.
            let vertical = |d: usize| d == 1 || d == 5;
            for &(_, rl, rr) in pairs.iter().filter(|p| vertical(p.0)) {
                let g = defs.len();
                defs.push(vec![(rl, 0.5), (rr, 0.5)]);
                expand[rl].push((g, 1.0));
                expand[rr].push((g, 1.0));
            }
            for &(_, rl, rr) in pairs.iter().filter(|p| vertical(p.0)) {
                let g = defs.len();
                defs.push(vec![(rl, 0.5 / b), (rr, -0.5 / b)]);
                expand[rl].push((g, b));
                expand[rr].push((g, -b));
            }
            for &(_, rl, rr) in pairs.iter().filter(|p| !vertical(p.0)) {
                let g = defs.len();
                defs.push(vec![(rl, 0.5), (rr, 0.5)]);
                expand[rl].push((g, 1.0));
                expand[rr].push((g, 1.0));
                deferred.push((rl, rr, b));
            }
        }
    }
    let identity = |r: usize, defs: &mut Vec<Vec<(usize, f64)>>, ex: &mut Vec<(usize, f64)>| {
        ex.push((defs.len(), 1.0));
        defs.push(vec![(r, 1.0)]);
    };
    for (r, ex) in expand.iter_mut().enumerate().take(n_rail_rows) {
        if ex.is_empty() {
            identity(r, &mut defs, ex);
        }
    }
    let n_contact = defs.len();
    for (rl, rr, b) in deferred {
        let g = defs.len();
        defs.push(vec![(rl, 0.5 / b), (rr, -0.5 / b)]);
        expand[rl].push((g, b));
        expand[rr].push((g, -b));
    }
    for (r, ex) in expand.iter_mut().enumerate().skip(n_rail_rows) {
        if ex.is_empty() {
            identity(r, &mut defs, ex);
        }
    }
    (defs, expand, n_contact)
}

/// Build the modal interface data of a bridge: Φ at every rail and
/// mid-span DOF, modal damping (Rayleigh plus bearing dashpots), modal
/// participation and, if `residual`, the static residual flexibility.
pub fn bridge_modal(
    model: &FeModel,
    a: &Assembled,
    basis: &ModalBasis,
    residual: bool,
) -> crate::Result<BridgeModal> {
    let k = basis.len();
    let (interface_eqs, row_of_eq, n_rail_rows) = interface_dofs(model, a);
    let mut rows = vec![0.0; interface_eqs.len() * k];
    for (r, &e) in interface_eqs.iter().enumerate() {
        for s in 0..k {
            rows[r * k + s] = basis.shapes[(e, s)];
        }
    }
    let omega = basis.omegas();
    let (damping, off_diagonal) = modal_damping(a, basis, &omega);
    let participation = modal_participation(a, basis);
    let solver = if residual {
        Some(
            SpdSolver::factor(a.stiffness.as_ref())
                .map_err(|_| crate::reduction::modal::diagnose_mechanism(model, a))?,
        )
    } else {
        None
    };
    let residual = solver
        .as_ref()
        .map(|solver| residual_flexibility(solver, &interface_eqs, &rows, &omega, k));
    let (defs, gen_of_row, n_contact_gen) =
        generalised_coordinates(model, a, &row_of_eq, interface_eqs.len(), n_rail_rows);
    let n_gen = defs.len();
    let phi_gen = combine_rows(&defs, &rows, k);
    let support = super::bearings::SupportModal::build(
        model,
        a,
        basis,
        solver.as_ref(),
        &super::bearings::InterfaceView {
            interface_eqs: &interface_eqs,
            defs: &defs,
            phi_gen: &phi_gen,
        },
    );
    // C⁻¹ G_r C⁻ᵀ: rows, then columns.
    let residual_gen = residual.map(|g| {
        let nj = interface_eqs.len();
        let half = combine_rows(&defs, &g, nj);
        let mut out = vec![0.0; n_gen * n_gen];
        for gi in 0..n_gen {
            for (gj, def) in defs.iter().enumerate() {
                out[gi * n_gen + gj] = def.iter().map(|&(r, c)| c * half[gi * nj + r]).sum();
            }
        }
        out
    });
    let mut lines: Vec<u32> = model.rails.iter().map(|r| r.line).collect();
    lines.sort_unstable();
    lines.dedup();
    let contact_templates = lines
        .into_iter()
        .filter_map(|line| {
            ContactTemplate::build(model, a, &row_of_eq, &gen_of_row, n_contact_gen, line)
        })
        .collect();
    debug_assert!(
        omega.windows(2).all(|w| w[0] <= w[1]),
        "modes in ascending frequency"
    );
    Ok(BridgeModal {
        k,
        damping,
        off_diagonal,
        participation,
        row_of_eq,
        rows,
        gen_of_row,
        n_gen,
        n_contact_gen,
        phi_gen,
        residual_gen,
        compliance: std::sync::OnceLock::new(),
        contact_templates,
        support,
        acceleration_modes: modes_up_to(&omega, deck_acceleration_band_hz(&omega)),
        acceleration_band_hz: None,
        omega,
    })
}

/// The deck accelerations' filters of a run: per line (vertical,
/// lateral) at the bridge's corner, or none when it has no corner or the
/// step cannot resolve it ([`super::filter::Butterworth4::new`]).
fn deck_filters(p: &CoupledProblem<'_>) -> Vec<[super::filter::Butterworth4; 2]> {
    let lines = p.model.midspan_nodes.len();
    p.bridge
        .acceleration_lowpass_hz()
        .and_then(|fc| super::filter::Butterworth4::new(fc, p.newmark.dt))
        .map(|f| vec![[f; 2]; lines])
        .unwrap_or_default()
}

/// The interface equations: the vertical, lateral and two rotational DOFs
/// (uy, uz, ry, rz) of every rail node, then of every mid-span node, each
/// once. Returns them, the row of each equation (`usize::MAX` off the
/// interface) and the number of rail rows.
fn interface_dofs(model: &FeModel, a: &Assembled) -> (Vec<usize>, Vec<usize>, usize) {
    let mut interface_eqs: Vec<usize> = Vec::new();
    let mut row_of_eq = vec![usize::MAX; a.dof_map.len()];
    let mut add = |node: usize, eqs: &mut Vec<usize>| {
        for d in [1usize, 2, 4, 5] {
            if let Some(e) = a.dof_map.eq(node, d)
                && row_of_eq[e] == usize::MAX
            {
                row_of_eq[e] = eqs.len();
                eqs.push(e);
            }
        }
    };
    for rail in &model.rails {
        for &nd in &rail.nodes {
            add(nd, &mut interface_eqs);
        }
    }
    let n_rail_rows = interface_eqs.len();
    for &nd in &model.midspan_nodes {
        add(nd, &mut interface_eqs);
    }
    (interface_eqs, row_of_eq, n_rail_rows)
}

/// The modes of `basis` that take part in a coupled run, by their
/// participation (docs/DESIGN.md §3.3, "Participating modes"): mode s is
/// kept when, at one of the places where the run loads or reads the
/// bridge, it carries at least `min_share` of
///
/// * the static flexibility of the retained modes, (φ_is²/ω_s²) / Σ_t φ_it²/ω_t²,
///   or of their high-frequency accelerance, φ_is² / Σ_t φ_it²; the places
///   are the interface DOFs (every rail node's and mid-span node's u_y,
///   u_z, θ_y, θ_z: the wheels, the wind and the recorded deck response),
///   every bearing's deformation in each of its six directions, and the
///   chord supports' u_y, u_z (the recorded deflections);
/// * or the effective mass Γ_s² / Σ_t Γ_t² of a vertical or lateral ground
///   motion.
///
/// A truss's members have local bending modes (the `act-truss` at 40 Hz:
/// 47 of its 81 modes lie at 28.0–28.4 Hz, most with under 10⁻⁴ of any of
/// these shares; 39 are under the default 10⁻³) that no wheel, wind or
/// earthquake excites and no indicator reads; dropping them leaves their
/// static part to the residual flexibility. Returns the kept indices, ascending; a
/// `min_share` of 0 keeps every mode, and a mode of zero frequency is
/// always kept.
pub fn participating_modes(
    model: &FeModel,
    a: &Assembled,
    basis: &ModalBasis,
    min_share: f64,
) -> Vec<usize> {
    let k = basis.len();
    if !(min_share > 0.0) {
        return (0..k).collect();
    }
    let omega = basis.omegas();
    // The places, as combinations of equations.
    let (interface_eqs, _, _) = interface_dofs(model, a);
    let mut places: Vec<Vec<(usize, f64)>> =
        interface_eqs.iter().map(|&e| vec![(e, 1.0)]).collect();
    for bl in &model.bearings {
        let el = &model.elements[bl.element];
        for d in 0..6 {
            places.push(super::bearings::deformation_combination(a, el.nodes, d));
        }
    }
    for &(node, _) in model.chord_supports.iter().flatten() {
        for d in [1usize, 2] {
            if let Some(e) = a.dof_map.eq(node, d) {
                places.push(vec![(e, 1.0)]);
            }
        }
    }
    let mut share = vec![0.0f64; k];
    let mut phi = vec![0.0; k];
    for c in &places {
        for s in 0..k {
            phi[s] = c.iter().map(|&(e, w)| w * basis.shapes[(e, s)]).sum();
        }
        let flex: f64 = (0..k).map(|s| (phi[s] / omega[s]).powi(2)).sum();
        let acc: f64 = phi.iter().map(|p| p * p).sum();
        for s in 0..k {
            if flex > 0.0 {
                share[s] = share[s].max((phi[s] / omega[s]).powi(2) / flex);
            }
            if acc > 0.0 {
                share[s] = share[s].max(phi[s] * phi[s] / acc);
            }
        }
    }
    for gamma in modal_participation(a, basis) {
        let total: f64 = gamma.iter().map(|g| g * g).sum();
        if total > 0.0 {
            for s in 0..k {
                share[s] = share[s].max(gamma[s] * gamma[s] / total);
            }
        }
    }
    (0..k)
        .filter(|&s| !(omega[s] > 0.0) || share[s] >= min_share)
        .collect()
}

/// Modal damping 2ξω = α + βω² (Rayleigh), plus the bearing dashpots in
/// modal coordinates ΦᵀC_bΦ: their diagonal added to it, the rest returned
/// as the off-diagonal coupling (`None` without dashpots).
fn modal_damping(
    a: &Assembled,
    basis: &ModalBasis,
    omega: &[f64],
) -> (Vec<f64>, Option<BearingDamping>) {
    let n = a.dof_map.len();
    let k = basis.len();
    let (alpha, beta) = basis.rayleigh;
    let mut damping: Vec<f64> = omega.iter().map(|w| alpha + beta * w * w).collect();
    let mut off_diagonal = None;
    if a.link_damping.compute_nnz() > 0 {
        let mut cphi = DMatrix::zeros(k, k);
        let mut col = vec![0.0; n];
        let mut out = vec![0.0; n];
        for j in 0..k {
            for r in 0..n {
                col[r] = basis.shapes[(r, j)];
            }
            sparse_mul(&a.link_damping, &col, &mut out);
            for i in 0..k {
                let mut s = 0.0;
                for r in 0..n {
                    s += basis.shapes[(r, i)] * out[r];
                }
                cphi[(i, j)] = s;
            }
        }
        for s in 0..k {
            damping[s] += cphi[(s, s)];
        }
        off_diagonal = Some(BearingDamping::from_modal(cphi));
    }
    (damping, off_diagonal)
}

/// Modal participation Γ = Φᵀ M r for a unit ground motion in y (slot 0)
/// and z (slot 1).
fn modal_participation(a: &Assembled, basis: &ModalBasis) -> [Vec<f64>; 2] {
    let n = a.dof_map.len();
    let k = basis.len();
    let mut participation = [vec![0.0; k], vec![0.0; k]];
    for (slot, d) in [(0usize, 1usize), (1, 2)] {
        let mut r = vec![0.0; n];
        for (e, &(_, dof)) in a.dof_map.dofs.iter().enumerate() {
            if dof == d {
                r[e] = 1.0;
            }
        }
        let mut mr = vec![0.0; n];
        sparse_mul(&a.mass, &r, &mut mr);
        for s in 0..k {
            participation[slot][s] = (0..n).map(|i| basis.shapes[(i, s)] * mr[i]).sum();
        }
    }
    participation
}

/// The static residual flexibility at the interface, K⁻¹ − Φ Ω⁻² Φᵀ
/// (row-major, interface × interface, symmetrised), from the factored
/// stiffness and the interface rows of Φ (`k` modes).
fn residual_flexibility(
    solver: &SpdSolver,
    interface_eqs: &[usize],
    rows: &[f64],
    omega: &[f64],
    k: usize,
) -> Vec<f64> {
    let nj = interface_eqs.len();
    let mut g = vec![0.0; nj * nj];
    let mut rhs = vec![0.0; solver.dim()];
    for (cj, &ej) in interface_eqs.iter().enumerate() {
        rhs.iter_mut().for_each(|v| *v = 0.0);
        rhs[ej] = 1.0;
        solver.solve_in_place(&mut rhs);
        for (ri, &ei) in interface_eqs.iter().enumerate() {
            let mut modal = 0.0;
            for s in 0..k {
                modal += rows[ri * k + s] * rows[cj * k + s] / (omega[s] * omega[s]);
            }
            g[ri * nj + cj] = rhs[ei] - modal;
        }
    }
    // Symmetrise the round-off.
    for i in 0..nj {
        for j in 0..i {
            let m = 0.5 * (g[i * nj + j] + g[j * nj + i]);
            g[i * nj + j] = m;
            g[j * nj + i] = m;
        }
    }
    g
}

/// Rows of a row-major matrix (`width` columns) combined by the
/// generalised-coordinate definitions u_g = Σ d·u_row: the left factor C⁻¹.
fn combine_rows(defs: &[Vec<(usize, f64)>], src: &[f64], width: usize) -> Vec<f64> {
    let mut out = vec![0.0; defs.len() * width];
    for (g, def) in defs.iter().enumerate() {
        for &(r, c) in def {
            axpy(
                &mut out[g * width..(g + 1) * width],
                c,
                &src[r * width..(r + 1) * width],
            );
        }
    }
    out
}

/// How a vehicle moves along its line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Position of the vehicle centre at t = 0 (m).
    pub entry: f64,
    /// Speed (m/s), > 0.
    pub speed: f64,
    /// +1 for "+x", −1 for "−x".
    pub sign: f64,
    /// Optional stop: (position of the centre where it stops, deceleration
    /// m/s²).
    pub stop: Option<(f64, f64)>,
    /// Travel (m) over which the prescribed relative displacements of each
    /// wheelset (irregularity and hunting, Eq. 3) fade in from zero, by
    /// the C² fade ξ³(10 − 15ξ + 6ξ²) of the distance it has run: the run
    /// starts from the static state, which is consistent with a moving
    /// wheel only on a smooth track (docs/DESIGN.md §3.3, "A consistent
    /// start"). 0: no fade (and none for a vehicle at rest).
    pub start_fade: f64,
}

impl Kinematics {
    /// The fade factor of the prescribed inputs at position `x` of a
    /// wheelset that started at `x0` (see [`Kinematics::start_fade`]).
    pub fn prescribed_fade(&self, x0: f64, x: f64) -> f64 {
        if self.start_fade <= 0.0 || self.speed <= 0.0 {
            return 1.0;
        }
        let xi = self.sign * (x - x0) / self.start_fade;
        if xi <= 0.0 {
            0.0
        } else if xi >= 1.0 {
            1.0
        } else {
            c2_fade(xi)
        }
    }

    /// Centre position at time t (m) and velocity dx/dt (m/s).
    pub fn at(&self, t: f64) -> (f64, f64) {
        let free = (
            self.entry + self.sign * self.speed * t,
            self.sign * self.speed,
        );
        let Some((stop, decel)) = self.stop else {
            return free;
        };
        let brake_dist = self.speed * self.speed / (2.0 * decel);
        let brake_start = stop - self.sign * brake_dist;
        let t_b = (brake_start - self.entry) * self.sign / self.speed;
        if t < t_b {
            return free;
        }
        let tau = t - t_b;
        let t_stop = self.speed / decel;
        if tau >= t_stop {
            return (stop, 0.0);
        }
        let s = self.speed * tau - 0.5 * decel * tau * tau;
        (
            brake_start + self.sign * s,
            self.sign * (self.speed - decel * tau),
        )
    }
}

/// A vehicle placed on a line.
#[derive(Clone, Debug)]
pub struct PlacedVehicle {
    /// Its matrices.
    pub matrices: VehicleMatrices,
    /// How it moves.
    pub kinematics: Kinematics,
    /// Line, 1-based.
    pub line: u32,
    /// Index of its first wheelset among all container wheelsets (for
    /// hunting draws), if it has hunting.
    pub hunting_index: Option<usize>,
}

/// Irregularity and hunting seen by the wheels: prescribed displacements of
/// the wheel relative to the rail (Eq. 3).
pub trait TrackInput {
    /// Vertical irregularity (m, up) of a rail of a line at x.
    fn vertical(&self, line: u32, side: RailSide, x: f64) -> f64;
    /// Lateral irregularity (m, +z) of a rail of a line at x.
    fn lateral(&self, line: u32, side: RailSide, x: f64) -> f64;
    /// Hunting displacement (m, +z) of a wheelset (global index) at x.
    fn hunting(&self, wheelset: usize, x: f64) -> f64;
    /// The four irregularities of a line's rails at x: [left vertical,
    /// right vertical, left lateral, right lateral] (m). The stepper asks
    /// for them three times per wheelset and step, so an implementation
    /// may answer in one look-up; by default, the four methods.
    fn rails(&self, line: u32, x: f64) -> [f64; 4] {
        [
            self.vertical(line, RailSide::Left, x),
            self.vertical(line, RailSide::Right, x),
            self.lateral(line, RailSide::Left, x),
            self.lateral(line, RailSide::Right, x),
        ]
    }
}

/// A smooth track without hunting.
pub struct SmoothTrack;

impl TrackInput for SmoothTrack {
    fn vertical(&self, _: u32, _: RailSide, _: f64) -> f64 {
        0.0
    }
    fn lateral(&self, _: u32, _: RailSide, _: f64) -> f64 {
        0.0
    }
    fn hunting(&self, _: usize, _: f64) -> f64 {
        0.0
    }
    fn rails(&self, _: u32, _: f64) -> [f64; 4] {
        [0.0; 4]
    }
}

/// Environmental loads at a time.
pub trait EnvironmentInput {
    /// Ground acceleration (m/s²) in (vertical, lateral) at run time t.
    fn ground_acceleration(&self, t: f64) -> [f64; 2];
    /// Add the modal wind force on the bridge at t to `f` (length k).
    fn add_bridge_modal_force(&self, t: f64, f: &mut [f64]);
    /// Wind force on vehicle `i`'s free DOFs at t (added to `f`); the
    /// vehicle's body position x and speed are given.
    fn add_vehicle_force(&self, i: usize, t: f64, x: f64, speed: f64, f: &mut [f64]);
}

/// No wind, no earthquake.
pub struct Calm;

impl EnvironmentInput for Calm {
    fn ground_acceleration(&self, _: f64) -> [f64; 2] {
        [0.0, 0.0]
    }
    fn add_bridge_modal_force(&self, _: f64, _: &mut [f64]) {}
    fn add_vehicle_force(&self, _: usize, _: f64, _: f64, _: f64, _: &mut [f64]) {}
}

/// One step's outputs, handed to the recorders.
#[derive(Clone, Debug, Default)]
pub struct StepOutput {
    /// Time (s).
    pub t: f64,
    /// Mid-span vertical displacement of each line relative to the ground
    /// (m, up).
    pub midspan_vert_disp: Vec<f64>,
    /// Mid-span lateral displacement of each line relative to the ground
    /// (m).
    pub midspan_lat_disp: Vec<f64>,
    /// The span's own vertical deflection at mid-span of each line: the
    /// displacement relative to the chord through the line's support
    /// points (m, docs/DESIGN.md §6).
    pub midspan_vert_defl: Vec<f64>,
    /// The span's own lateral deflection at mid-span of each line (m).
    pub midspan_lat_defl: Vec<f64>,
    /// Each bearing's horizontal deformation (x, z), upper node relative
    /// to its column top (m); empty on rigid supports.
    pub bearing_deformation: Vec<[f64; 2]>,
    /// Each bilinear bearing's horizontal force (x, z) on its upper node's
    /// support (N); NaN for a linear link.
    pub bearing_force: Vec<[f64; 2]>,
    /// Mid-span absolute vertical acceleration of each line (m/s²).
    pub midspan_vert_acc: Vec<f64>,
    /// Mid-span absolute lateral acceleration of each line (m/s²).
    pub midspan_lat_acc: Vec<f64>,
    /// Body vertical displacement of each vehicle (m, up, from static
    /// equilibrium; for a moving force NaN).
    pub body_vert_disp: Vec<f64>,
    /// Body absolute vertical acceleration of each vehicle (m/s²).
    pub body_vert_acc: Vec<f64>,
    /// Body absolute lateral acceleration of each vehicle (m/s²).
    pub body_lat_acc: Vec<f64>,
    /// Per wheelset of every vehicle: (vehicle, P_left, P_right, Q), wheel
    /// loads downward (N) and the lateral force on the rails (N).
    pub contact: Vec<(usize, f64, f64, f64)>,
    /// Largest |vertical wheel–rail relative displacement| this step (m).
    pub wheel_rail_vert: f64,
    /// Largest |lateral wheel–rail relative displacement| this step (m).
    pub wheel_rail_lat: f64,
    /// Per wheelset of every vehicle (in `contact` order): its own
    /// (|vertical|, |lateral|) wheel–rail relative displacement this step
    /// (m); the vertical one includes the roll at the wheel, |u_y| + |φ b|.
    pub wheel_rail: Vec<(f64, f64)>,
    /// Whether each wheelset is coupled to the bridge (on the deck or on
    /// an approach transition).
    pub on_bridge: Vec<bool>,
    /// Whether each wheelset is on the deck itself, between the deck ends
    /// of its line: the window of the wheel indicators.
    pub on_deck: Vec<bool>,
    /// Whether each vehicle has a wheelset on the deck: the window of the
    /// car-body indicators.
    pub vehicle_on_deck: Vec<bool>,
}

/// Receives every recorded step.
pub trait Recorder {
    /// Called after each recorded step.
    fn record(&mut self, out: &StepOutput);
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum RunStatus {
    /// Ran to the end.
    Ok,
    /// The state became non-finite at time `t`.
    Diverged {
        /// Time (s).
        t: f64,
        /// What was found.
        reason: String,
    },
}

/// Per-vehicle step matrices, precomputed once: the free DOFs condensed
/// onto the wheelset coordinates for Newmark's a₀, a₁ (a₀ = a₁ = 0 for the
/// static solve at t = 0).
struct VehicleStep {
    /// S⁻¹, S = a₀M_vv + a₁C_vv + K_vv.
    s_inv: DMatrix<f64>,
    /// Yᵀ S⁻¹.
    xs: DMatrix<f64>,
    /// Z = a₀M_ww + a₁C_ww + K_ww − Yᵀ S⁻¹ Y: the vehicle's dynamic
    /// stiffness seen from its wheelsets.
    z: DMatrix<f64>,
    /// The step's known terms of f₁ in one product, over x = [h_mv; h_cv;
    /// h_cw; r; h_mw]: [−X M_vv | C_wv − X C_vv | C_ww − X C_vw |
    /// −K_ww + X K_vw | M_ww] with X = Yᵀ S⁻¹.
    e: DMatrix<f64>,
    /// Those of v = S⁻¹ (b_v − Y η), over x's first 2n_v + 2n_w entries:
    /// S⁻¹ [M_vv | C_vv | C_vw | −K_vw].
    pv: DMatrix<f64>,
    /// S⁻¹ Y.
    sy: DMatrix<f64>,
}

impl VehicleStep {
    fn new(mm: &VehicleMatrices, a0: f64, a1: f64) -> Self {
        let nv = mm.n_free();
        let s = &mm.m_vv * a0 + &mm.c_vv * a1 + &mm.k_vv;
        let s_inv = if nv > 0 {
            s.try_inverse().unwrap_or_else(|| DMatrix::zeros(nv, nv))
        } else {
            DMatrix::zeros(0, 0)
        };
        let y = &mm.c_vw * a1 + &mm.k_vw;
        let xs = y.transpose() * &s_inv;
        let pm = &mm.m_ww * a0 + &mm.c_ww * a1 + &mm.k_ww;
        let z = &pm - &xs * &y;
        let nw = mm.n_wheel();
        // b_v = F_v + B_v x, B_v = [M_vv | C_vv | C_vw | −K_vw | 0], and
        // f₁ = … + [0 | C_wv | C_ww | −K_ww | M_ww] x − X b_v.
        let mut bv = DMatrix::zeros(nv, 2 * nv + 3 * nw);
        bv.view_mut((0, 0), (nv, nv)).copy_from(&mm.m_vv);
        bv.view_mut((0, nv), (nv, nv)).copy_from(&mm.c_vv);
        bv.view_mut((0, 2 * nv), (nv, nw)).copy_from(&mm.c_vw);
        bv.view_mut((0, 2 * nv + nw), (nv, nw))
            .copy_from(&(-&mm.k_vw));
        let mut e = DMatrix::zeros(nw, 2 * nv + 3 * nw);
        e.view_mut((0, nv), (nw, nv))
            .copy_from(&mm.c_vw.transpose());
        e.view_mut((0, 2 * nv), (nw, nw)).copy_from(&mm.c_ww);
        e.view_mut((0, 2 * nv + nw), (nw, nw))
            .copy_from(&(-&mm.k_ww));
        e.view_mut((0, 2 * nv + 2 * nw), (nw, nw))
            .copy_from(&mm.m_ww);
        e -= &xs * &bv;
        let pv = (&s_inv * &bv).columns(0, 2 * nv + 2 * nw).into_owned();
        let sy = &s_inv * &y;
        Self {
            s_inv,
            xs,
            z,
            e,
            pv,
            sy,
        }
    }
}

/// A vehicle's compliance Z_OO⁻¹ over its on-bridge coordinates O.
#[derive(Default)]
struct CompliancePattern {
    /// Which wheelset coordinates are on the bridge.
    pattern: Vec<bool>,
    /// Their indices.
    idx: Vec<usize>,
    /// Z_OO⁻¹, None when Z_OO is not positive definite (a moving force).
    inv: Option<DMatrix<f64>>,
}

/// The factor of the contact system a step keeps for its solves.
#[derive(Clone, Copy, Debug, PartialEq)]
enum ContactFactor {
    /// Cholesky of Z_OO⁻¹ + G_OO (in `chol`).
    Symmetric,
    /// LU of I + G Z (in `lhs`, with `lu_pivots`).
    General,
    /// Neither factors: the step's solution is NaN (a divergence).
    Singular,
}

/// Per-vehicle scratch vectors.
struct VehicleScratch {
    /// x = [h_mv; h_cv; h_cw; r; h_mw] (see [`VehicleStep::e`]).
    x: Vec<f64>,
    fv: Vec<f64>,
    /// Whether F_v has a non-zero entry this step.
    loaded: bool,
    vnew: Vec<f64>,
    /// P x of this step (see [`VehicleStep::pv`]), and whether it is
    /// computed yet.
    px: Vec<f64>,
    px_ready: bool,
    /// M_vv ι for a rigid vertical (0) and lateral (1) translation (empty
    /// when the model has no such influence vector).
    m_infl_v: [Vec<f64>; 2],
    /// M_ww ι of the wheelset coordinates.
    m_infl_w: [Vec<f64>; 2],
}

impl VehicleScratch {
    fn new(mm: &VehicleMatrices) -> Self {
        let (nv, nw) = (mm.n_free(), mm.n_wheel());
        let m_infl_v = std::array::from_fn(|dir| {
            let infl = &mm.influence[dir];
            if infl.is_empty() {
                Vec::new()
            } else {
                (&mm.m_vv * DVector::from_column_slice(infl))
                    .as_slice()
                    .to_vec()
            }
        });
        let m_infl_w = std::array::from_fn(|dir| {
            let mut iw = DVector::zeros(nw);
            for ws in &mm.wheelsets {
                match dir {
                    0 => iw[ws.y] = 1.0,
                    _ => {
                        if let Some(z) = ws.z {
                            iw[z] = 1.0;
                        }
                    }
                }
            }
            (&mm.m_ww * iw).as_slice().to_vec()
        });
        Self {
            x: vec![0.0; 2 * nv + 3 * nw],
            fv: vec![0.0; nv],
            loaded: false,
            vnew: vec![0.0; nv],
            px: vec![0.0; nv],
            px_ready: false,
            m_infl_v,
            m_infl_w,
        }
    }
}

/// y += α·A·x for a column-major nalgebra matrix A.
#[inline(always)]
fn gemv_add(y: &mut [f64], alpha: f64, a: &DMatrix<f64>, x: &[f64]) {
    let (nr, nc) = a.shape();
    debug_assert!(y.len() == nr && x.len() == nc);
    let data = a.as_slice();
    for (j, &xj) in x.iter().enumerate().take(nc) {
        let s = alpha * xj;
        if s == 0.0 {
            continue;
        }
        for (yi, &aij) in y.iter_mut().zip(&data[j * nr..(j + 1) * nr]) {
            *yi += aij * s;
        }
    }
}

/// wᵢᵀ H wⱼ for two sparse rows over generalised coordinates and a dense
/// row-major H of order n. Rows of four (a wheelset coordinate on one
/// rail element) are summed as trees, so that the sixteen products do not
/// wait on one another.
#[inline(always)]
fn bilinear(ri: &[(usize, f64)], rj: &[(usize, f64)], h: &[f64], n: usize) -> f64 {
    let contract = |g: usize| -> f64 {
        let row = &h[g * n..(g + 1) * n];
        if let [a, b, c, d] = rj {
            (a.1 * row[a.0] + b.1 * row[b.0]) + (c.1 * row[c.0] + d.1 * row[d.0])
        } else {
            rj.iter().map(|&(q, wq)| wq * row[q]).sum()
        }
    };
    if let [a, b, c, d] = ri {
        (a.1 * contract(a.0) + b.1 * contract(b.0)) + (c.1 * contract(c.0) + d.1 * contract(d.0))
    } else {
        ri.iter().map(|&(g, wg)| wg * contract(g)).sum()
    }
}

/// Factorise A = P L U in place by Gaussian elimination with partial
/// pivoting (A row-major of order n): U on and above the diagonal, L's
/// multipliers below it, rows swapped whole as LAPACK's getrf does, and
/// `piv[c]` the row swapped with row c at column c. False when A is
/// singular or not finite.
#[inline(always)]
fn lu_factor_in_place(a: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    for c in 0..n {
        let mut p = c;
        let mut best = a[c * n + c].abs();
        for r in c + 1..n {
            let v = a[r * n + c].abs();
            if v > best {
                best = v;
                p = r;
            }
        }
        if !(best > 0.0 && best.is_finite()) {
            return false;
        }
        piv[c] = p;
        if p != c {
            for j in 0..n {
                a.swap(c * n + j, p * n + j);
            }
        }
        let (top, bottom) = a.split_at_mut((c + 1) * n);
        let pivot_row = &top[c * n..(c + 1) * n];
        let pv = pivot_row[c];
        for row in bottom.chunks_exact_mut(n) {
            let f = row[c] / pv;
            row[c] = f;
            if f != 0.0 {
                for j in c + 1..n {
                    row[j] -= f * pivot_row[j];
                }
            }
        }
    }
    true
}

/// Solve A x = b with the factors of [`lu_factor_in_place`] (b becomes
/// x): the swaps, L y = P b, then U x = y. Each entry of b sees the same
/// operations in the same order as when it is eliminated alongside A (the
/// multipliers travel with their rows), so the result is bit-identical to
/// a one-pass elimination of [A | b] — and the factor can be kept for
/// further right-hand sides.
#[inline(always)]
fn lu_solve_factored(a: &[f64], n: usize, piv: &[usize], b: &mut [f64]) {
    for c in 0..n {
        b.swap(c, piv[c]);
    }
    for i in 1..n {
        let row = &a[i * n..i * n + i];
        let mut s = b[i];
        for (c, &f) in row.iter().enumerate() {
            if f != 0.0 {
                s -= f * b[c];
            }
        }
        b[i] = s;
    }
    for c in (0..n).rev() {
        let row = &a[c * n..(c + 1) * n];
        let mut s = b[c];
        for j in c + 1..n {
            s -= row[j] * b[j];
        }
        b[c] = s / row[c];
    }
}

/// Factorise A = L Lᵀ in place by Cholesky (A symmetric positive definite
/// of order n, row-major with row stride `ld` ≥ n; only its lower triangle
/// is read, and it is overwritten by the factor L with 1/L_jj on the
/// diagonal). False when a pivot is not positive and finite.
///
/// Left-looking by rows: L_ij = (a_ij − L_i,<j · L_j,<j) / L_jj, two rows
/// i at a time so that they share the loads of row j (the contact systems
/// are small, n ≈ 24, where loop overhead, not arithmetic, sets the
/// cost).
#[inline(always)]
fn cholesky_factor_in_place(a: &mut [f64], n: usize, ld: usize) -> bool {
    debug_assert!(ld >= n && a.len() >= n * ld);
    for j in 0..n {
        let (top, rest) = a.split_at_mut((j + 1) * ld);
        let rj = &mut top[j * ld..];
        let djj = rj[j] - dot(&rj[..j], &rj[..j]);
        if !(djj > 0.0 && djj.is_finite()) {
            return false;
        }
        // The diagonal keeps 1/L_jj: one division per column, not per
        // entry.
        let r = 1.0 / djj.sqrt();
        rj[j] = r;
        let rj = &top[j * ld..j * ld + j];
        let mut rows = rest.chunks_mut(ld).take(n - j - 1);
        loop {
            match (rows.next(), rows.next()) {
                (Some(r0), Some(r1)) => {
                    let (d0, d1) = dot2(&r0[..j], &r1[..j], rj);
                    r0[j] = (r0[j] - d0) * r;
                    r1[j] = (r1[j] - d1) * r;
                }
                (Some(r0), None) => {
                    r0[j] = (r0[j] - dot(&r0[..j], rj)) * r;
                    break;
                }
                _ => break,
            }
        }
    }
    true
}

/// Solve A x = b with the factor of [`cholesky_factor_in_place`] (b
/// becomes x): L y = b by rows of L, then Lᵀ x = y by columns of Lᵀ (rows
/// of L).
#[inline(always)]
fn cholesky_solve_factored(a: &[f64], n: usize, ld: usize, b: &mut [f64]) {
    debug_assert!(ld >= n && a.len() >= n * ld && b.len() >= n);
    for i in 0..n {
        b[i] = (b[i] - dot(&a[i * ld..i * ld + i], &b[..i])) * a[i * ld + i];
    }
    for i in (0..n).rev() {
        let xi = b[i] * a[i * ld + i];
        b[i] = xi;
        axpy(&mut b[..i], -xi, &a[i * ld..i * ld + i]);
    }
}

/// (x₀·y, x₁·y) in one pass over y, four partial sums each.
#[inline(always)]
fn dot2(x0: &[f64], x1: &[f64], y: &[f64]) -> (f64, f64) {
    let n = y.len();
    let (x0, x1) = (&x0[..n], &x1[..n]);
    let (mut a0, mut a1) = ([0.0; 4], [0.0; 4]);
    let mut c = 0;
    while c + 4 <= n {
        for l in 0..4 {
            a0[l] += x0[c + l] * y[c + l];
            a1[l] += x1[c + l] * y[c + l];
        }
        c += 4;
    }
    let mut s0 = (a0[0] + a0[1]) + (a0[2] + a0[3]);
    let mut s1 = (a1[0] + a1[1]) + (a1[2] + a1[3]);
    while c < n {
        s0 += x0[c] * y[c];
        s1 += x1[c] * y[c];
        c += 1;
    }
    (s0, s1)
}

/// The coupled problem: plain data.
pub struct CoupledProblem<'a> {
    /// The bridge model (rails, mid-span nodes).
    pub model: &'a FeModel,
    /// Its assembly (DOF numbering).
    pub assembled: &'a Assembled,
    /// Modal interface data.
    pub bridge: &'a BridgeModal,
    /// Vehicles.
    pub vehicles: &'a [PlacedVehicle],
    /// Integration settings.
    pub newmark: Newmark,
    /// Number of steps.
    pub steps: usize,
    /// The joint between each deck end and its approach.
    pub approach: ApproachJoint,
    /// Bridge modal state (q, q̇, q̈) added at t = 0 (the wind pre-run).
    pub initial_modal_state: Option<&'a (Vec<f64>, Vec<f64>, Vec<f64>)>,
}

/// Scratch buffers and state of the stepper (owns nothing else: every
/// buffer is sized once in [`CoupledStepper::new`], so a step allocates
/// nothing).
pub struct CoupledStepper {
    q: Vec<f64>,
    qd: Vec<f64>,
    qa: Vec<f64>,
    v: Vec<Vec<f64>>,
    vd: Vec<Vec<f64>>,
    va: Vec<Vec<f64>>,
    w: Vec<Vec<f64>>,
    wd: Vec<Vec<f64>>,
    wa: Vec<Vec<f64>>,
    /// Per-vehicle step matrices: `[dynamic, static]`, indexed by
    /// `stat as usize`.
    steps: [Vec<VehicleStep>; 2],
    scratch: Vec<VehicleScratch>,
    /// Newmark's diagonal D = a₀ + a₁c_s + ω_s² of the modes, and ω_s².
    d_dyn: Vec<f64>,
    d_static: Vec<f64>,
    /// Their reciprocals (a step multiplies instead of dividing).
    d_dyn_inv: Vec<f64>,
    d_static_inv: Vec<f64>,
    /// The rails' dynamic compliance (shared with other runs).
    flex: std::sync::Arc<RailCompliance>,
    /// Residual flexibility rows of the mid-span DOFs (per line, vertical
    /// and lateral) against the generalised coordinates.
    mid_resid: Vec<[Option<Vec<f64>>; 2]>,
    /// The deck accelerations' low-pass filters (per line, vertical and
    /// lateral), when the bridge asks for them.
    deck_filters: Vec<[super::filter::Butterworth4; 2]>,
    /// Contact rows over equations, and over generalised coordinates.
    rows: Vec<Vec<(usize, f64)>>,
    grow: Vec<Vec<(usize, f64)>>,
    /// Whether each contact row touches any equation (false: the wheel is
    /// on rigid ground).
    row_on: Vec<bool>,
    /// This step's wheelset blocks, and whether each row is in one.
    blocks: Vec<WheelsetBlock>,
    in_block: Vec<bool>,
    /// The rows outside every block.
    loose: Vec<usize>,
    /// Scratch of [`BridgeModal::generalise`].
    gacc: Vec<f64>,
    gtouched: Vec<bool>,
    /// Per vehicle: the inverse of its dynamic stiffness Z restricted to
    /// its on-bridge coordinates, cached for the current on-bridge pattern.
    zinv: Vec<CompliancePattern>,
    /// Contact rows of four packed as (row offsets in H, coordinates,
    /// weights), and the rows that need the direct sums.
    #[allow(clippy::type_complexity)]
    packed: Vec<Option<([usize; 4], [usize; 4], [f64; 4])>>,
    direct: Vec<bool>,
    /// On-bridge contact coordinates, and the symmetric solve's scratch.
    active: Vec<usize>,
    psi: Vec<f64>,
    /// The Cholesky factor (row stride `chol_ld`), and a vehicle's η_O.
    chol: Vec<f64>,
    chol_ld: usize,
    eta_o: Vec<f64>,
    /// Rail interpolation scratch (left, right, end of deck).
    interp: [RailInterpolation; 3],
    a: Vec<f64>,
    /// The bridge's modal right-hand side without the bearing
    /// pseudo-forces, wind and dashpot coupling (stage (a) of a step), and
    /// with them.
    b0: Vec<f64>,
    b: Vec<f64>,
    bd: Vec<f64>,
    /// η₀ = A D⁻¹ b of this step, kept for the iteration's re-solves when
    /// b does not change between them (no bilinear bearings: the flanges'
    /// pseudo-forces act on the vehicles, not on b); `eta0_ready` says it
    /// holds this step's.
    eta0: Vec<f64>,
    eta0_ready: bool,
    fa: Vec<f64>,
    qn: Vec<f64>,
    qd_pred: Vec<f64>,
    /// Scratch of the bearing dashpots' low-rank product (rank r).
    off_scratch: Vec<f64>,
    r: Vec<f64>,
    r_dot: Vec<f64>,
    r_acc: Vec<f64>,
    rm: Vec<f64>,
    rp: Vec<f64>,
    g: Vec<f64>,
    lhs: Vec<f64>,
    /// Row swaps of the general form's LU factor (in `lhs`).
    lu_pivots: Vec<usize>,
    /// Which factor of the contact system this step keeps.
    factor: ContactFactor,
    eta: Vec<f64>,
    f1: Vec<f64>,
    /// G f₁ over the contact coordinates (stage (a)).
    gf1: Vec<f64>,
    f: Vec<f64>,
    on: Vec<bool>,
    veh_x: Vec<(f64, f64)>,
    /// Per vehicle: the deck ends (x₀, x₁) of its line's rails (m), or
    /// None when the line has no rail.
    deck: Vec<Option<(f64, f64)>>,
    out: StepOutput,
    /// The bearings' state and iteration (docs/DESIGN.md §5), with the
    /// modal load of their pseudo-forces (empty without bilinear
    /// bearings), the state saved at the start of a step for the
    /// iteration's re-solves, and the first failure to converge.
    support: Option<super::bearings::SupportStepper>,
    bearing_load: Vec<f64>,
    saved: Vec<Vec<f64>>,
    /// The first failure of a step's iteration (bearings or flanges) to
    /// converge: its time and reason.
    iteration_failure: Option<(f64, String)>,
    /// The flange contacts' state and iteration (docs/DESIGN.md §3.3, §5;
    /// None without flanges).
    flange: Option<super::flange::FlangeStepper>,
    /// The step's f₁, G f₁ and vehicle loads without the flange
    /// pseudo-forces, kept while an iterate has them added.
    flange_base: FlangeBase,
}

/// Scratch of the flange pseudo-forces (see [`CoupledStepper::add_flange_loads`]).
#[derive(Default)]
struct FlangeBase {
    f1: Vec<f64>,
    gf1: Vec<f64>,
    fv: Vec<Vec<f64>>,
    loaded: Vec<bool>,
    /// The change of f₁ by the pseudo-forces, and the compliance
    /// columns' solve vectors (η, G Δf₁).
    df1: Vec<f64>,
    eta: Vec<f64>,
    gdf1: Vec<f64>,
}

/// A wheelset's (vertical, lateral) wheel–rail relative displacement (m)
/// this step, from its vehicle's free DOFs `v` and wheelset coordinates
/// `w`, the vertical one with the roll at the wheel, |u_y| + |φ b|:
/// with the elastic contact the wheelset's own DOFs minus the rail
/// coordinates η (stored in `w`) — a response of the contact dynamics
/// (docs/DESIGN.md §3.3). The kinematic contact prescribes it (Eq. 3: the
/// irregularity and hunting r), so it is not a response and is not
/// computed: NaN.
fn wheel_rail_relative(
    (v, w): (&[f64], &[f64]),
    mm: &VehicleMatrices,
    ws: &crate::model::vehicle_matrices::WheelsetLayout,
) -> (f64, f64) {
    let Some(off) = mm.elastic_wheelsets else {
        return (f64::NAN, f64::NAN);
    };
    let rel = |c: usize| v[off + c] - w[c];
    let vert = rel(ws.y).abs()
        + ws.roll
            .map(|c| (rel(c) * mm.half_contact).abs())
            .unwrap_or(0.0);
    let lat = ws.z.map(|z| rel(z).abs()).unwrap_or(0.0);
    (vert, lat)
}

/// The rail displacement weights at x of one rail of a line, into `out`
/// (`tmp`: scratch). Beyond the deck the rail runs on the approach, as
/// [`ApproachJoint`] describes: a share of the deck end's displacement
/// and the rail's bending from the deck end's slope.
fn rail_weights(
    p: &CoupledProblem<'_>,
    line: u32,
    side: RailSide,
    x: f64,
    out: &mut RailInterpolation,
    tmp: &mut RailInterpolation,
) {
    out.clear();
    let Some(rail) = p.model.rail(line, side) else {
        return;
    };
    let (x0, x1) = rail_extent(p.model, rail);
    let (xe, dist) = if x < x0 {
        (x0, x0 - x)
    } else if x > x1 {
        (x1, x - x1)
    } else {
        (x, 0.0)
    };
    if dist == 0.0 {
        interpolate_into(p.model, &p.assembled.dof_map, rail, x, out);
    } else if dist < p.approach.reach() {
        // u(x) = s·u(x_e) + r·u'(x_e)·(x − x_e) (see `ApproachJoint`).
        let (sfac, slope) = p.approach.weights(dist, x - xe);
        interpolate_into(p.model, &p.assembled.dof_map, rail, xe, tmp);
        out.vertical
            .extend(tmp.vertical.iter().map(|&(q, v)| (q, v * sfac)));
        out.vertical
            .extend(tmp.vertical_slope.iter().map(|&(q, v)| (q, v * slope)));
        out.lateral
            .extend(tmp.lateral.iter().map(|&(q, v)| (q, v * sfac)));
        out.lateral
            .extend(tmp.lateral_slope.iter().map(|&(q, v)| (q, v * slope)));
    }
}

/// The contact coordinates' interpolation weights of one wheelset and its
/// prescribed relative displacements; false when both rails under it are
/// off the bridge.
#[allow(clippy::too_many_arguments)]
fn wheelset_rows(
    p: &CoupledProblem<'_>,
    veh: &PlacedVehicle,
    x: f64,
    half: f64,
    coords: (bool, bool),
    track: &dyn TrackInput,
    hunting: Option<usize>,
    fade: f64,
    interp: &mut [RailInterpolation; 3],
    rows: &mut [Vec<(usize, f64)>],
    r: &mut [f64],
) -> bool {
    let [il, ir, tmp] = interp;
    rail_weights(p, veh.line, RailSide::Left, x, il, tmp);
    rail_weights(p, veh.line, RailSide::Right, x, ir, tmp);
    for row in rows.iter_mut() {
        row.clear();
    }
    il.add_vertical(0.5, &mut rows[0]);
    ir.add_vertical(0.5, &mut rows[0]);
    let mut k = 1;
    if coords.0 {
        il.add_lateral(0.5, &mut rows[k]);
        ir.add_lateral(0.5, &mut rows[k]);
        k += 1;
    }
    if coords.1 {
        // Roll φ = (y_L − y_R) / (2b): z points right, so +φ lowers the
        // right rail.
        il.add_vertical(0.5 / half, &mut rows[k]);
        ir.add_vertical(-0.5 / half, &mut rows[k]);
    }
    prescribed(veh.line, x, half, coords, track, hunting, fade, r);
    !(il.is_off_bridge() && ir.is_off_bridge())
}

/// The step (m) of the central differences that give the prescribed
/// relative displacements' rates, ṙ = v (r(x + h) − r(x − h)) / 2h and
/// r̈ = v² (r(x + h) − 2r(x) + r(x − h)) / h² (Eq. 3): a rail profile must
/// extend this far (and its interpolation's two samples) beyond every
/// wheel position of a run (they are drawn so in `src/sample.rs`), or the
/// last step's r̈ reads the profile's clamped end.
pub const PRESCRIBED_DIFFERENCE_STEP_M: f64 = 0.1;

/// The prescribed relative displacements of one wheelset's coordinates
/// (as in [`wheelset_rows`], without the interpolation).
#[allow(clippy::too_many_arguments)]
fn prescribed(
    line: u32,
    x: f64,
    half: f64,
    coords: (bool, bool),
    track: &dyn TrackInput,
    hunting: Option<usize>,
    fade: f64,
    r: &mut [f64],
) {
    let [vl, vr, ll, lr] = track.rails(line, x);
    r[0] = 0.5 * (vl + vr);
    let mut k = 1;
    if coords.0 {
        r[k] = 0.5 * (ll + lr) + hunting.map(|h| track.hunting(h, x)).unwrap_or(0.0);
        k += 1;
    }
    if coords.1 {
        r[k] = (vl - vr) / (2.0 * half);
    }
    if fade != 1.0 {
        let n = 1 + coords.0 as usize + coords.1 as usize;
        for rc in &mut r[..n] {
            *rc *= fade;
        }
    }
}

impl CoupledStepper {
    /// Scratch for a problem, and the run's constant matrices: the
    /// vehicles' condensed step matrices and the rails' dynamic compliance
    /// H in generalised interface coordinates.
    pub fn new(p: &CoupledProblem<'_>) -> Self {
        let br = p.bridge;
        let k = br.k;
        let m: usize = p.vehicles.iter().map(|v| v.matrices.n_wheel()).sum();
        let nb = |f: &dyn Fn(&VehicleMatrices) -> usize| {
            p.vehicles
                .iter()
                .map(|v| vec![0.0; f(&v.matrices)])
                .collect::<Vec<_>>()
        };
        let nm = p.newmark;
        let steps = [(nm.a0, nm.a1), (0.0, 0.0)].map(|(a0, a1)| {
            p.vehicles
                .iter()
                .map(|veh| VehicleStep::new(&veh.matrices, a0, a1))
                .collect()
        });
        let scratch = p
            .vehicles
            .iter()
            .map(|veh| VehicleScratch::new(&veh.matrices))
            .collect();
        let d_dyn = br.newmark_diagonal(nm);
        let d_static: Vec<f64> = br.omega.iter().map(|w| w * w).collect();
        let ng = br.n_gen;
        let flex = br.compliance(nm);
        let mid_resid = p
            .model
            .midspan_nodes
            .iter()
            .map(|&node| {
                std::array::from_fn(|slot| {
                    let gr = br.residual_gen.as_ref()?;
                    let eq = p.assembled.dof_map.eq(node, [1usize, 2][slot])?;
                    let r = br.interface_index(eq)?;
                    let mut row = vec![0.0; ng];
                    for &(h, c) in &br.gen_of_row[r] {
                        axpy(&mut row, c, &gr[h * ng..(h + 1) * ng]);
                    }
                    Some(row)
                })
            })
            .collect();
        Self {
            q: vec![0.0; k],
            qd: vec![0.0; k],
            qa: vec![0.0; k],
            v: nb(&|m| m.n_free()),
            vd: nb(&|m| m.n_free()),
            va: nb(&|m| m.n_free()),
            w: nb(&|m| m.n_wheel()),
            wd: nb(&|m| m.n_wheel()),
            wa: nb(&|m| m.n_wheel()),
            steps,
            scratch,
            d_dyn_inv: d_dyn.iter().map(|d| 1.0 / d).collect(),
            d_static_inv: d_static.iter().map(|d| 1.0 / d).collect(),
            d_dyn,
            d_static,
            flex,
            deck_filters: deck_filters(p),
            mid_resid,
            rows: vec![Vec::new(); m],
            grow: vec![Vec::new(); m],
            row_on: vec![false; m],
            blocks: Vec::with_capacity(m),
            in_block: vec![false; m],
            loose: Vec::with_capacity(m),
            gacc: vec![0.0; br.n_gen],
            gtouched: vec![false; br.n_gen],
            zinv: p
                .vehicles
                .iter()
                .map(|_| CompliancePattern::default())
                .collect(),
            packed: vec![None; m],
            direct: vec![false; m],
            active: Vec::with_capacity(m),
            psi: vec![0.0; m],
            chol: vec![0.0; m * m.next_multiple_of(4)],
            chol_ld: m.next_multiple_of(4),
            eta_o: vec![0.0; m],
            interp: Default::default(),
            a: vec![0.0; m * k],
            b0: vec![0.0; k],
            b: vec![0.0; k],
            bd: vec![0.0; k],
            eta0: vec![0.0; m],
            eta0_ready: false,
            fa: vec![0.0; k],
            qn: vec![0.0; k],
            qd_pred: vec![0.0; k],
            off_scratch: vec![
                0.0;
                p.bridge
                    .off_diagonal
                    .as_ref()
                    .map_or(0, BearingDamping::rank)
            ],
            r: vec![0.0; m],
            r_dot: vec![0.0; m],
            r_acc: vec![0.0; m],
            rm: vec![0.0; m],
            rp: vec![0.0; m],
            g: vec![0.0; m * m],
            lhs: vec![0.0; m * m],
            lu_pivots: vec![0; m],
            factor: ContactFactor::Singular,
            eta: vec![0.0; m],
            f1: vec![0.0; m],
            gf1: vec![0.0; m],
            f: vec![0.0; m],
            on: Vec::with_capacity(m),
            veh_x: Vec::with_capacity(p.vehicles.len()),
            deck: p
                .vehicles
                .iter()
                .map(|v| {
                    let rail = p
                        .model
                        .rail(v.line, RailSide::Left)
                        .or_else(|| p.model.rail(v.line, RailSide::Right))?;
                    Some(rail_extent(p.model, rail))
                })
                .collect(),
            out: StepOutput::default(),
            support: br
                .support
                .as_ref()
                .map(|sm| super::bearings::SupportStepper::new(sm, nm, &br.omega, &br.damping)),
            bearing_load: if br.support.as_ref().is_some_and(|s| s.has_hysteresis()) {
                vec![0.0; k]
            } else {
                Vec::new()
            },
            saved: Vec::new(),
            iteration_failure: None,
            flange: super::flange::FlangeStepper::new(
                &p.vehicles.iter().map(|v| &v.matrices).collect::<Vec<_>>(),
            ),
            flange_base: FlangeBase {
                f1: vec![0.0; m],
                gf1: vec![0.0; m],
                fv: nb(&|m| m.n_free()),
                loaded: vec![false; p.vehicles.len()],
                df1: vec![0.0; m],
                eta: vec![0.0; m],
                gdf1: vec![0.0; m],
            },
        }
    }

    /// Run the problem from rest (static equilibrium at t = 0), handing
    /// every step to `recorder` (thinning a history is the recorder's
    /// business, so that no maximum can fall between recorded steps).
    pub fn run(
        &mut self,
        p: &CoupledProblem<'_>,
        track: &dyn TrackInput,
        env: &dyn EnvironmentInput,
        recorder: &mut dyn Recorder,
    ) -> RunStatus {
        if let Some(s) = self.start(p, track, env, recorder) {
            return s;
        }
        for n in 1..=p.steps {
            let t = n as f64 * p.newmark.dt;
            self.step(p, track, env, t, false, false);
            if let Some(s) = self.after_step(p, n, t, recorder) {
                return s;
            }
        }
        RunStatus::Ok
    }

    /// Run several samples of one problem in lockstep (docs/DESIGN.md §5):
    /// `problems` differ only in their initial modal state (the same
    /// bridge, vehicles, step and run length), each with its own inputs and
    /// recorder. Their wheels stand at the same positions at every step,
    /// so the position-only part of each step — the contact rows over the
    /// modes A, the rails' compliance G and the contact system's factor —
    /// is formed once, by the first sample still running (the leader), and
    /// lent to the others for their solves. Each sample's arithmetic is
    /// that of [`Self::run`] (the lent values are the ones it would have
    /// formed), so every status and recorded step is bit-identical to a
    /// run of its own. A sample that ends (diverges) leaves the group.
    pub fn run_lockstep(
        steppers: &mut [CoupledStepper],
        problems: &[CoupledProblem<'_>],
        inputs: &[(&dyn TrackInput, &dyn EnvironmentInput)],
        recorders: &mut [&mut dyn Recorder],
    ) -> Vec<RunStatus> {
        let n = steppers.len();
        assert!(problems.len() == n && inputs.len() == n && recorders.len() == n);
        let mut ended: Vec<Option<RunStatus>> = vec![None; n];
        for i in 0..n {
            let (track, env) = inputs[i];
            ended[i] = steppers[i].start(&problems[i], track, env, &mut *recorders[i]);
        }
        let (steps, dt) = (problems[0].steps, problems[0].newmark.dt);
        for k in 1..=steps {
            let t = k as f64 * dt;
            let Some(lead) = ended.iter().position(|e| e.is_none()) else {
                break;
            };
            let (head, tail) = steppers.split_at_mut(lead + 1);
            let leader = &mut head[lead];
            let (track, env) = inputs[lead];
            leader.step(&problems[lead], track, env, t, false, false);
            for (j, follower) in tail.iter_mut().enumerate() {
                let i = lead + 1 + j;
                if ended[i].is_some() {
                    continue;
                }
                let (track, env) = inputs[i];
                follower.swap_position_part(leader);
                follower.step(&problems[i], track, env, t, false, true);
                follower.swap_position_part(leader);
            }
            for i in lead..n {
                if ended[i].is_none() {
                    ended[i] = steppers[i].after_step(&problems[i], k, t, &mut *recorders[i]);
                }
            }
        }
        ended
            .into_iter()
            .map(|e| e.unwrap_or(RunStatus::Ok))
            .collect()
    }

    /// The step's position-only part (A, G, the contact factor and what it
    /// is made of) exchanged with `other`'s: buffers swapped, not copied.
    /// Twice is the identity.
    fn swap_position_part(&mut self, other: &mut CoupledStepper) {
        use std::mem::swap;
        swap(&mut self.a, &mut other.a);
        swap(&mut self.g, &mut other.g);
        swap(&mut self.chol, &mut other.chol);
        swap(&mut self.active, &mut other.active);
        swap(&mut self.zinv, &mut other.zinv);
        swap(&mut self.lhs, &mut other.lhs);
        swap(&mut self.lu_pivots, &mut other.lu_pivots);
        swap(&mut self.factor, &mut other.factor);
    }

    /// The static equilibrium at t = 0 and the run's start: its status if
    /// it ended there, else None with step 0 recorded.
    fn start(
        &mut self,
        p: &CoupledProblem<'_>,
        track: &dyn TrackInput,
        env: &dyn EnvironmentInput,
        recorder: &mut dyn Recorder,
    ) -> Option<RunStatus> {
        // Static equilibrium at t = 0: the step equations with a₀ = a₁ = 0.
        self.step(p, track, env, 0.0, true, false);
        if let Some((_, qd0, qa0)) = p.initial_modal_state {
            // The bridge-alone stationary wind state: its displacement took
            // part in the static solve, its motion starts the run.
            let n = self.q.len().min(qd0.len());
            self.qd[..n].copy_from_slice(&qd0[..n]);
            self.qa[..n].copy_from_slice(&qa0[..n]);
        }
        if let Some(s) = self.check(0.0) {
            return Some(s);
        }
        recorder.record(&self.out);
        None
    }

    /// After step n (time t): the divergence check (every 16 steps and at
    /// the last) and the record; the status if the run ended.
    fn after_step(
        &mut self,
        p: &CoupledProblem<'_>,
        n: usize,
        t: f64,
        recorder: &mut dyn Recorder,
    ) -> Option<RunStatus> {
        if (n.is_multiple_of(16) || n == p.steps)
            && let Some(s) = self.check(t)
        {
            return Some(s);
        }
        recorder.record(&self.out);
        None
    }

    /// A state that is not finite, or so large that no physical response
    /// can be meant (|x| > 1e30 in m, rad or modal units), is divergence.
    fn check(&self, t: f64) -> Option<RunStatus> {
        if let Some((tf, reason)) = &self.iteration_failure {
            return Some(RunStatus::Diverged {
                t: *tf,
                reason: reason.clone(),
            });
        }
        const HUGE: f64 = 1e30;
        let bad = |x: &f64| !x.is_finite() || x.abs() > HUGE;
        let nonfinite = self.q.iter().chain(self.qa.iter()).any(|x| !x.is_finite())
            || self.v.iter().flatten().any(|x| !x.is_finite())
            || self.w.iter().flatten().any(|x| !x.is_finite());
        let huge = self.q.iter().any(bad)
            || self.v.iter().flatten().any(bad)
            || self.w.iter().flatten().any(bad);
        (nonfinite || huge).then(|| RunStatus::Diverged {
            t,
            reason: if nonfinite {
                "the state became non-finite (NaN or infinite)".into()
            } else {
                "the state grew beyond 1e30 (unbounded, non-finite in effect)".into()
            },
        })
    }

    /// Advance to time t (or, with `stat`, solve the static state at t).
    ///
    /// A step is linear in the loads on its right-hand side, so it is done
    /// in two stages (docs/DESIGN.md §5): [`Self::assemble`] forms and
    /// factorises what depends only on the positions and the step's start
    /// (contact rows, compliance, the vehicles' known forces, the contact
    /// system's factor), and [`Self::solve_step`] forms the right-hand
    /// side, solves with the kept factor and updates the state. The
    /// bilinear bearings' iteration repeats only the second stage.
    fn step(
        &mut self,
        p: &CoupledProblem<'_>,
        track: &dyn TrackInput,
        env: &dyn EnvironmentInput,
        t: f64,
        stat: bool,
        lent: bool,
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { self.step_avx2(p, track, env, t, stat, lent) };
        }
        self.step_body(p, track, env, t, stat, lent)
    }

    /// [`Self::step`] compiled for AVX2: four lanes instead of SSE2's two
    /// in every loop. No FMA is enabled, so the operations and their order
    /// are those of the portable build and results are bit-identical on
    /// every x86-64 CPU.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_avx2(
        &mut self,
        p: &CoupledProblem<'_>,
        track: &dyn TrackInput,
        env: &dyn EnvironmentInput,
        t: f64,
        stat: bool,
        lent: bool,
    ) {
        self.step_body(p, track, env, t, stat, lent)
    }

    /// The step: assembly once, then the solve, repeated by the iteration
    /// when the bridge has bilinear bearings or the wheelsets flanges.
    /// `lent`: the position-only part is a lockstep leader's
    /// ([`Self::run_lockstep`]), so the assembly leaves it out.
    #[inline(always)]
    fn step_body(
        &mut self,
        p: &CoupledProblem<'_>,
        track: &dyn TrackInput,
        env: &dyn EnvironmentInput,
        t: f64,
        stat: bool,
        lent: bool,
    ) {
        let ag = env.ground_acceleration(t);
        let support = p.bridge.support.as_ref().zip(self.support.take());
        let flange = self.flange.take();
        self.assemble(p, track, env, t, stat, ag, lent);
        if support.is_none() && flange.is_none() {
            self.solve_step(p, env, t, stat, None, None);
            self.fill_output(p, t, ag);
            return;
        }
        let (support, flange) = self.iterate(p, env, (t, stat), support, flange);
        self.fill_output(p, t, ag);
        if let Some((sm, sup)) = support {
            self.bearing_outputs(sm, &sup);
            self.support = Some(sup);
        }
        self.flange = flange;
    }

    /// Solve the assembled step, iterating on the bilinear bearings' and
    /// the flanges' pseudo-forces until both converge (docs/DESIGN.md §5;
    /// `super::bearings`, `super::flange`): each iterate re-solves the same
    /// factorised system with the new pseudo-forces, from the step's start.
    /// Each has its own Newton update; a step that has not converged in
    /// the solves allowed ends the run as diverged.
    #[inline(always)]
    fn iterate<'s>(
        &mut self,
        p: &CoupledProblem<'_>,
        env: &dyn EnvironmentInput,
        (t, stat): (f64, bool),
        mut support: Option<(
            &'s super::bearings::SupportModal,
            super::bearings::SupportStepper,
        )>,
        mut flange: Option<super::flange::FlangeStepper>,
    ) -> (
        Option<(
            &'s super::bearings::SupportModal,
            super::bearings::SupportStepper,
        )>,
        Option<super::flange::FlangeStepper>,
    ) {
        let hysteretic = support.is_some() && !self.bearing_load.is_empty();
        if hysteretic && let Some((sm, sup)) = support.as_mut() {
            sup.predict(sm, &mut self.bearing_load);
        }
        if let Some(fl) = flange.as_mut() {
            fl.predict(stat);
        }
        if hysteretic || flange.is_some() {
            self.save_state();
        }
        let mut solves = 0;
        loop {
            let pseudo = support
                .as_ref()
                .filter(|_| hysteretic)
                .map(|(sm, sup)| (*sm, sup.pseudo_forces()));
            self.solve_step(p, env, t, stat, flange.as_ref(), pseudo);
            solves += 1;
            let mut bearings_done = true;
            if hysteretic && let Some((sm, sup)) = support.as_mut() {
                let qd = (!stat).then_some(&self.qd[..]);
                sup.observe(sm, &self.q, qd, &self.grow, &self.f);
                bearings_done = sup.update(sm, stat, &mut self.bearing_load);
            }
            let mut flanges_done = true;
            if let Some(fl) = flange.as_mut() {
                flanges_done = fl.observe(&self.v, &self.w, &self.r);
                if !flanges_done {
                    fl.newton_sites();
                    self.flange_compliance(p, stat, fl);
                    fl.newton();
                }
            }
            if bearings_done && flanges_done {
                break;
            }
            if solves >= super::bearings::BEARING_MAX_ITERATIONS {
                if self.iteration_failure.is_none() {
                    let reason = match (&support, &flange) {
                        (Some((_, sup)), _) if !bearings_done => format!(
                            "the bearing iteration did not converge in {} solves (residual {:.3e} Q_d)",
                            sup.iterations, sup.residual
                        ),
                        (_, Some(fl)) => format!(
                            "the flange contact iteration did not converge in {solves} solves (residual {:.3e} × its tolerance of {:.0e} axle loads)",
                            fl.residual,
                            super::flange::FLANGE_TOLERANCE
                        ),
                        _ => format!("the step's iteration did not converge in {solves} solves"),
                    };
                    self.iteration_failure = Some((t, reason));
                }
                break;
            }
            self.restore_state();
        }
        if !hysteretic && let Some((sm, sup)) = support.as_mut() {
            // Linear bearings only report their deformations: observed
            // once, at the converged iterate (the state the loop ends on).
            let qd = (!stat).then_some(&self.qd[..]);
            sup.observe(sm, &self.q, qd, &self.grow, &self.f);
        }
        if let Some((_, sup)) = support.as_mut() {
            sup.commit();
        }
        if let Some(fl) = flange.as_mut() {
            fl.commit();
        }
        (support, flange)
    }

    /// Add the flange pseudo-forces p to the step's known loads, keeping
    /// the loads without them: on the wheelset's lateral DOF F_v −= p, on
    /// its contact coordinate F_w += p, so f₁ += F_w − X F_v (X = Yᵀ S⁻¹,
    /// [`VehicleStep::xs`]) and G f₁ with it.
    #[inline(always)]
    fn add_flange_loads(
        &mut self,
        p: &CoupledProblem<'_>,
        stat: bool,
        fl: &super::flange::FlangeStepper,
    ) {
        let m = self.rows.len();
        let fb = &mut self.flange_base;
        fb.f1.copy_from_slice(&self.f1);
        fb.gf1.copy_from_slice(&self.gf1);
        for (vi, sc) in self.scratch.iter().enumerate() {
            fb.fv[vi].copy_from_slice(&sc.fv);
            fb.loaded[vi] = sc.loaded;
        }
        fb.df1.fill(0.0);
        for (s, &ps) in fl.sites.iter().zip(&fl.p) {
            if ps == 0.0 {
                continue;
            }
            let st = &self.steps[stat as usize][s.vehicle];
            let sc = &mut self.scratch[s.vehicle];
            sc.loaded = true;
            for &(c, wt) in s.terms() {
                let (pc, dof) = (wt * ps, s.offset + c);
                sc.fv[dof] -= pc;
                fb.df1[s.base + c] += pc;
                for c2 in 0..p.vehicles[s.vehicle].matrices.n_wheel() {
                    fb.df1[s.base + c2] += pc * st.xs[(c2, dof)];
                }
            }
        }
        axpy(&mut self.f1, 1.0, &fb.df1);
        for i in 0..m {
            if !self.grow[i].is_empty() {
                self.gf1[i] += dot(&self.g[i * m..(i + 1) * m], &fb.df1);
            }
        }
    }

    /// Return to the loads kept by [`Self::add_flange_loads`].
    #[inline(always)]
    fn remove_flange_loads(&mut self) {
        let fb = &self.flange_base;
        self.f1.copy_from_slice(&fb.f1);
        self.gf1.copy_from_slice(&fb.gf1);
        for (vi, sc) in self.scratch.iter_mut().enumerate() {
            sc.fv.copy_from_slice(&fb.fv[vi]);
            sc.loaded = fb.loaded[vi];
        }
    }

    /// The step's compliance of the contact sites, C_ij = −∂s_i/∂p_j, into
    /// `fl`, for the columns j of its Newton sites not yet computed this
    /// step: for a unit pseudo-force pair at site j (direction d_j),
    /// Δf₁ = d_j + X d_j on its vehicle, the contact solve with the kept
    /// factor for (η₀ = 0, G Δf₁), and the relative displacements
    /// Δs_i = d_iᵀ(Δv − Δη) with Δv = −S⁻¹ d_j − S⁻¹ Y Δη (the vehicles and
    /// the rails together: the Jacobian of the iteration is exact).
    #[inline(always)]
    fn flange_compliance(
        &mut self,
        p: &CoupledProblem<'_>,
        stat: bool,
        fl: &mut super::flange::FlangeStepper,
    ) {
        let m = self.rows.len();
        let n = fl.sites.len();
        if fl.active.iter().all(|&j| fl.column_ready[j]) {
            return;
        }
        std::mem::swap(&mut self.eta, &mut self.flange_base.eta);
        std::mem::swap(&mut self.gf1, &mut self.flange_base.gdf1);
        for a in 0..fl.active.len() {
            let j = fl.active[a];
            if fl.column_ready[j] {
                continue;
            }
            let sj = fl.sites[j];
            let st = &self.steps[stat as usize][sj.vehicle];
            let base = sj.base;
            let nw = p.vehicles[sj.vehicle].matrices.n_wheel();
            let df1 = &mut self.flange_base.df1;
            df1.fill(0.0);
            for &(cj, wj) in sj.terms() {
                for c in 0..nw {
                    df1[base + c] += wj * st.xs[(c, sj.offset + cj)];
                }
            }
            for &(cj, wj) in sj.terms() {
                df1[base + cj] += wj;
            }
            for i in 0..m {
                self.gf1[i] = if self.grow[i].is_empty() {
                    0.0
                } else {
                    dot(
                        &self.g[i * m + base..i * m + base + nw],
                        &df1[base..base + nw],
                    )
                };
            }
            self.eta.fill(0.0);
            match self.factor {
                ContactFactor::Symmetric => self.solve_symmetric(p),
                ContactFactor::General => self.solve_general(),
                ContactFactor::Singular => self.eta.fill(f64::NAN),
            }
            for (i, si) in fl.sites.iter().enumerate() {
                let sti = &self.steps[stat as usize][si.vehicle];
                let bi = si.base;
                let nwi = p.vehicles[si.vehicle].matrices.n_wheel();
                let mut cij = 0.0;
                for &(ci, wi) in si.terms() {
                    let dof = si.offset + ci;
                    let mut dv = 0.0;
                    for c in 0..nwi {
                        dv -= sti.sy[(dof, c)] * self.eta[bi + c];
                    }
                    if si.vehicle == sj.vehicle {
                        for &(cj, wj) in sj.terms() {
                            dv -= wj * sti.s_inv[(dof, sj.offset + cj)];
                        }
                    }
                    let dw = if self.row_on[bi + ci] {
                        self.eta[bi + ci]
                    } else {
                        0.0
                    };
                    cij += wi * (dw - dv);
                }
                fl.compliance[i * n + j] = cij;
            }
            fl.column_ready[j] = true;
        }
        std::mem::swap(&mut self.eta, &mut self.flange_base.eta);
        std::mem::swap(&mut self.gf1, &mut self.flange_base.gdf1);
    }

    /// The outputs of the support points: the absolute mid-span
    /// displacement gains its residual part under the bearing
    /// pseudo-forces; the deflection is taken against the chord; the
    /// bearings' deformations and forces.
    fn bearing_outputs(
        &mut self,
        sm: &super::bearings::SupportModal,
        sup: &super::bearings::SupportStepper,
    ) {
        let o = &mut self.out;
        for l in 0..o.midspan_vert_disp.len() {
            let corr = sup.midspan_correction(sm, l);
            o.midspan_vert_disp[l] += corr[0];
            o.midspan_lat_disp[l] += corr[1];
            let chord = sup.chord(sm, l).unwrap_or([0.0; 2]);
            o.midspan_vert_defl[l] = o.midspan_vert_disp[l] - chord[0];
            o.midspan_lat_defl[l] = o.midspan_lat_disp[l] - chord[1];
        }
        o.bearing_deformation.clear();
        o.bearing_force.clear();
        for b in 0..sm.bearing_count() {
            o.bearing_deformation.push(sup.bearing_deformation(b));
            o.bearing_force.push(sup.bearing_force(b));
        }
    }

    /// Keep the state at the start of a step, for the bearing iteration.
    fn save_state(&mut self) {
        let mut i = 0;
        let mut put = |saved: &mut Vec<Vec<f64>>, x: &[f64]| {
            if saved.len() <= i {
                saved.push(Vec::new());
            }
            saved[i].clear();
            saved[i].extend_from_slice(x);
            i += 1;
        };
        put(&mut self.saved, &self.q);
        put(&mut self.saved, &self.qd);
        put(&mut self.saved, &self.qa);
        for vi in 0..self.v.len() {
            for x in [
                &self.v[vi],
                &self.vd[vi],
                &self.va[vi],
                &self.w[vi],
                &self.wd[vi],
                &self.wa[vi],
            ] {
                put(&mut self.saved, x);
            }
        }
    }

    /// Return to the state kept by [`Self::save_state`].
    fn restore_state(&mut self) {
        let s = &self.saved;
        self.q.copy_from_slice(&s[0]);
        self.qd.copy_from_slice(&s[1]);
        self.qa.copy_from_slice(&s[2]);
        for vi in 0..self.v.len() {
            let o = 3 + 6 * vi;
            self.v[vi].copy_from_slice(&s[o]);
            self.vd[vi].copy_from_slice(&s[o + 1]);
            self.va[vi].copy_from_slice(&s[o + 2]);
            self.w[vi].copy_from_slice(&s[o + 3]);
            self.wd[vi].copy_from_slice(&s[o + 4]);
            self.wa[vi].copy_from_slice(&s[o + 5]);
        }
    }

    /// Stage (a) of a step: everything that does not depend on the
    /// bearings' pseudo-forces — the bridge's history terms, the contact
    /// rows at the wheels' positions, the compliance G, the vehicles'
    /// known forces f₁, and the contact system's factor.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        &mut self,
        p: &CoupledProblem<'_>,
        track: &dyn TrackInput,
        env: &dyn EnvironmentInput,
        t: f64,
        stat: bool,
        ag: [f64; 2],
        lent: bool,
    ) {
        self.eta0_ready = false;
        self.bridge_history(p, stat, ag);
        self.contact_rows(p, track, t, stat);
        if !lent {
            self.modal_rows(p);
            self.contact_compliance(p, stat);
        }
        self.vehicle_loads(p, env, t, stat, ag);
        self.contact_known_loads();
        if !lent {
            self.factor_contact(p, stat);
        }
    }

    /// The bridge's known modal load without the bearing pseudo-forces,
    /// wind and bearing dashpots (Eq. 2 with Newmark's relations:
    /// D q = b + Aᵀ f), into `b0`; and the predicted modal velocities for
    /// the dashpots' coupling. (The pseudo-forces come before the wind and
    /// the dashpots in b's sums, as they always have, so that the results
    /// stay bit-identical: [`Self::solve_step`] adds all three.)
    #[inline(always)]
    fn bridge_history(&mut self, p: &CoupledProblem<'_>, stat: bool, ag: [f64; 2]) {
        let br = p.bridge;
        let nm = p.newmark;
        for s in 0..br.k {
            let w = br.omega[s];
            let c = br.damping[s];
            let mut bs = 0.0;
            if !stat {
                let (hm, hc) = nm.history(self.q[s], self.qd[s], self.qa[s]);
                bs = hm + c * hc;
            }
            bs -= br.participation[0][s] * ag[0] + br.participation[1][s] * ag[1];
            if stat && let Some((q0, _, _)) = p.initial_modal_state {
                // The wind-displaced bridge (stationary start) carries the
                // vehicles at t = 0.
                bs += w * w * q0[s];
            }
            self.b0[s] = bs;
        }
        if !stat && br.off_diagonal.is_some() {
            for s in 0..br.k {
                self.qd_pred[s] = nm.predicted_velocity(self.qd[s], self.qa[s]);
            }
        }
    }

    /// Contact coordinates of every wheelset: their rows over generalised
    /// coordinates (by template where the rail has one), the wheelset
    /// blocks, and the prescribed relative displacements r (irregularity,
    /// hunting) at x(t) and, for their velocity and acceleration, at x ± h:
    /// ṙ = ẋ r', r̈ = ẋ² r''. The spatial step h = 0.1 m smooths the kinks
    /// of the sampled profile (the simulated band has wavelengths ≥ 1 m;
    /// r'' is then within 3 %) which would otherwise spike the wheels'
    /// inertia forces.
    #[inline(always)]
    fn contact_rows(&mut self, p: &CoupledProblem<'_>, track: &dyn TrackInput, t: f64, stat: bool) {
        let br = p.bridge;
        self.r_dot.fill(0.0);
        self.r_acc.fill(0.0);
        self.on.clear();
        self.veh_x.clear();
        self.blocks.clear();
        self.in_block.fill(false);
        const H: f64 = PRESCRIBED_DIFFERENCE_STEP_M;
        let mut base = 0;
        for veh in p.vehicles.iter() {
            let mm = &veh.matrices;
            let template = br.contact_templates.iter().find(|t| t.line == veh.line);
            let (xc, xdot) = veh.kinematics.at(t);
            self.veh_x.push((xc, xdot));
            for (j, ws) in mm.wheelsets.iter().enumerate() {
                let coords = (ws.z.is_some(), ws.roll.is_some());
                let nco = 1 + coords.0 as usize + coords.1 as usize;
                let hunt = veh.hunting_index.map(|h| h + j);
                let first = base + ws.y;
                let x = xc + veh.kinematics.sign * ws.offset;
                let x0 = veh.kinematics.entry + veh.kinematics.sign * ws.offset;
                let fade = |x: f64| veh.kinematics.prescribed_fade(x0, x);
                let span = first..first + nco;
                let mut block = None;
                let fast = template.and_then(|t| {
                    t.rows(
                        x,
                        mm.half_contact,
                        coords,
                        p.approach,
                        &mut self.grow[span.clone()],
                        &mut block,
                    )
                });
                let on_b = if let Some(on_b) = fast {
                    if let Some(mut b) = block
                        && !stat
                    {
                        b.rows = [first, first + 1, first + 2];
                        for c in span.clone() {
                            self.in_block[c] = true;
                        }
                        self.blocks.push(b);
                    }
                    // Over a templated element (or its approach): the rows
                    // over generalised coordinates directly.
                    prescribed(
                        veh.line,
                        x,
                        mm.half_contact,
                        coords,
                        track,
                        hunt,
                        fade(x),
                        &mut self.r[span.clone()],
                    );
                    self.row_on[span.clone()].fill(on_b);
                    on_b
                } else {
                    let on_b = wheelset_rows(
                        p,
                        veh,
                        x,
                        mm.half_contact,
                        coords,
                        track,
                        hunt,
                        fade(x),
                        &mut self.interp,
                        &mut self.rows[span.clone()],
                        &mut self.r[span.clone()],
                    );
                    for c in span.clone() {
                        br.generalise(
                            &self.rows[c],
                            &mut self.gacc,
                            &mut self.gtouched,
                            &mut self.grow[c],
                        );
                        self.row_on[c] = !self.rows[c].is_empty();
                    }
                    on_b
                };
                self.on.push(on_b);
                if !stat {
                    // r at x itself is in `r` already (wheelset_rows).
                    for (dx, out) in [(-H, &mut self.rm), (H, &mut self.rp)] {
                        prescribed(
                            veh.line,
                            x + dx,
                            mm.half_contact,
                            coords,
                            track,
                            hunt,
                            fade(x + dx),
                            &mut out[first..first + nco],
                        );
                    }
                    for c in first..first + nco {
                        let (rm, r0, rp) = (self.rm[c], self.r[c], self.rp[c]);
                        self.r_dot[c] = xdot * (rp - rm) / (2.0 * H);
                        self.r_acc[c] = xdot * xdot * (rp - 2.0 * r0 + rm) / (H * H);
                    }
                }
            }
            base += mm.n_wheel();
        }
    }

    /// The rows over generalised coordinates as mode shapes: A = W Φ
    /// (m × k).
    #[inline(always)]
    fn modal_rows(&mut self, p: &CoupledProblem<'_>) {
        let br = p.bridge;
        let k = br.k;
        for c in 0..self.rows.len() {
            let row = &mut self.a[c * k..(c + 1) * k];
            if let [(g0, w0), (g1, w1), (g2, w2), (g3, w3)] = self.grow[c][..] {
                // One pass over the four mode-shape rows.
                let (p0, p1, p2, p3) = (
                    br.phi_gen_row(g0),
                    br.phi_gen_row(g1),
                    br.phi_gen_row(g2),
                    br.phi_gen_row(g3),
                );
                for s in 0..k {
                    row[s] = (w0 * p0[s] + w1 * p1[s]) + (w2 * p2[s] + w3 * p3[s]);
                }
            } else {
                row.fill(0.0);
                for &(g, w) in &self.grow[c] {
                    axpy(row, w, br.phi_gen_row(g));
                }
            }
        }
    }

    /// The rails' compliance at the contact coordinates, G = W H Wᵀ
    /// (dynamic) or A Λ⁻¹ Aᵀ + W G_r Wᵀ (static).
    #[inline(always)]
    fn contact_compliance(&mut self, p: &CoupledProblem<'_>, stat: bool) {
        let br = p.bridge;
        let k = br.k;
        let m = self.rows.len();
        let d: &[f64] = if stat { &self.d_static } else { &self.d_dyn };
        let ng = br.n_gen;
        let nh = self.flex.n;
        // Rows of four inside H packed for the 4 × 4 kernel; a row on a
        // coordinate outside H (not expected: the lateral half-differences
        // cancel exactly) takes the direct sums.
        for c in 0..m {
            let row = &self.grow[c];
            self.packed[c] = match row[..] {
                [(g0, w0), (g1, w1), (g2, w2), (g3, w3)]
                    if !stat && g0.max(g1).max(g2).max(g3) < nh =>
                {
                    Some((
                        [g0 * nh, g1 * nh, g2 * nh, g3 * nh],
                        [g0, g1, g2, g3],
                        [w0, w1, w2, w3],
                    ))
                }
                _ => None,
            };
            self.direct[c] = stat || row.iter().any(|&(g, _)| g >= nh);
        }
        let h = &self.flex.h[..];
        // Pairs of wheelset blocks: for each row of the first, its
        // compliance against the second's twelve coordinates (four
        // contiguous rows of H, vectorised), then the second's rows.
        for (bi, wi) in self.blocks.iter().enumerate() {
            for (bj, wj) in self.blocks.iter().enumerate().skip(bi) {
                let same = bi == bj;
                let gb = wi.compliance_with(wj, h, nh, same);
                for a in 0..3 {
                    for b in if same { a..3 } else { 0..3 } {
                        let (ri, rj) = (wi.rows[a], wj.rows[b]);
                        self.g[ri * m + rj] = gb[a][b];
                        self.g[rj * m + ri] = gb[a][b];
                    }
                }
            }
        }
        // The remaining pairs: every pair with a row outside the blocks
        // (each pair of such rows once).
        self.loose.clear();
        self.loose.extend((0..m).filter(|&c| !self.in_block[c]));
        for &i in &self.loose {
            if self.grow[i].is_empty() {
                for j in 0..m {
                    self.g[i * m + j] = 0.0;
                    self.g[j * m + i] = 0.0;
                }
                continue;
            }
            let direct_i = self.direct[i];
            for j in 0..m {
                if j < i && !self.in_block[j] {
                    continue;
                }
                let sum = if self.grow[j].is_empty() {
                    0.0
                } else if let (Some((oi, _, wi)), Some((_, gj, wj))) =
                    (&self.packed[i], &self.packed[j])
                {
                    let c = |p: usize| {
                        let o = oi[p];
                        (wj[0] * h[o + gj[0]] + wj[1] * h[o + gj[1]])
                            + (wj[2] * h[o + gj[2]] + wj[3] * h[o + gj[3]])
                    };
                    (wi[0] * c(0) + wi[1] * c(1)) + (wi[2] * c(2) + wi[3] * c(3))
                } else if direct_i || self.direct[j] {
                    let (ai, aj) = (&self.a[i * k..(i + 1) * k], &self.a[j * k..(j + 1) * k]);
                    let mut s = 0.0;
                    for q in 0..k {
                        s += ai[q] * aj[q] / d[q];
                    }
                    if let Some(gr) = &br.residual_gen {
                        s += bilinear(&self.grow[i], &self.grow[j], gr, ng);
                    }
                    s
                } else {
                    bilinear(&self.grow[i], &self.grow[j], &self.flex.h, nh)
                };
                self.g[i * m + j] = sum;
                self.g[j * m + i] = sum;
            }
        }
    }

    /// Vehicles: their Newmark history x, environmental loads F_v, and f₁,
    /// the wheel forces without the rails' motion.
    #[inline(always)]
    fn vehicle_loads(
        &mut self,
        p: &CoupledProblem<'_>,
        env: &dyn EnvironmentInput,
        t: f64,
        stat: bool,
        ag: [f64; 2],
    ) {
        let nm = p.newmark;
        let mut base = 0;
        for (vi, veh) in p.vehicles.iter().enumerate() {
            let mm = &veh.matrices;
            let (nv, nw) = (mm.n_free(), mm.n_wheel());
            let st = &self.steps[stat as usize][vi];
            let sc = &mut self.scratch[vi];
            let rv = &self.r[base..base + nw];
            let (o_cw, o_r, o_mw) = (2 * nv, 2 * nv + nw, 2 * nv + 2 * nw);
            if stat {
                sc.x.fill(0.0);
            } else {
                for c in 0..nw {
                    // Newmark history of the rail coordinate η (the wheel
                    // minus its prescribed relative displacement r).
                    let (hm, hc) = nm.history(self.w[vi][c], self.wd[vi][c], self.wa[vi][c]);
                    sc.x[o_mw + c] = hm - self.r_acc[base + c];
                    sc.x[o_cw + c] = hc - self.r_dot[base + c];
                }
                for c in 0..nv {
                    let (hm, hc) = nm.history(self.v[vi][c], self.vd[vi][c], self.va[vi][c]);
                    sc.x[c] = hm;
                    sc.x[nv + c] = hc;
                }
            }
            sc.x[o_r..o_r + nw].copy_from_slice(rv);
            sc.px_ready = false;
            // Environmental loads on the vehicle: seismic inertia (relative
            // coordinates) and wind.
            sc.fv.fill(0.0);
            for dir in 0..2 {
                if ag[dir] != 0.0 && !sc.m_infl_v[dir].is_empty() {
                    axpy(&mut sc.fv, -ag[dir], &sc.m_infl_v[dir]);
                }
            }
            let (xc, sp) = self.veh_x[vi];
            env.add_vehicle_force(vi, t, xc, sp, &mut sc.fv);
            sc.loaded = sc.fv.iter().any(|&v| v != 0.0);
            // With u̇_w = a₁ η − h_c, ü_w = a₀ η − h_m, and
            // b_v = F_v + M_vv h_mv + C_vv h_cv + C_vw h_cw − K_vw r:
            // f₁ = −W − M_ww ι a_g + M_ww h_mw + C_ww h_cw − K_ww r
            //      + C_wv h_cv − Yᵀ S⁻¹ b_v = −W − M_ww ι a_g − X F_v + E x.
            let f1 = &mut self.f1[base..base + nw];
            f1.fill(0.0);
            for ws in &mm.wheelsets {
                f1[ws.y] -= ws.static_load;
            }
            for dir in 0..2 {
                if ag[dir] != 0.0 {
                    axpy(f1, -ag[dir], &sc.m_infl_w[dir]);
                }
            }
            gemv_add(f1, 1.0, &st.e, &sc.x);
            if sc.loaded {
                gemv_add(f1, -1.0, &st.xs, &sc.fv);
            }
            base += nw;
        }
    }

    /// G f₁, the rails' displacement under the vehicles' known forces, for
    /// the right-hand side.
    #[inline(always)]
    fn contact_known_loads(&mut self) {
        let m = self.rows.len();
        for i in 0..m {
            self.gf1[i] = if self.grow[i].is_empty() {
                0.0
            } else {
                dot(&self.g[i * m..(i + 1) * m], &self.f1)
            };
        }
    }

    /// Factorise the contact system — in its symmetric form where it can,
    /// else the general one.
    #[inline(always)]
    fn factor_contact(&mut self, p: &CoupledProblem<'_>, stat: bool) {
        self.factor = if !stat && self.factor_symmetric(p) {
            ContactFactor::Symmetric
        } else if self.factor_general(p, stat) {
            ContactFactor::General
        } else {
            ContactFactor::Singular
        };
    }

    /// Stage (b) of a step: the bridge's right-hand side with the bearing
    /// pseudo-force load (and the flanges' on the vehicles), η₀ = A D⁻¹ b
    /// plus the rails' static residual part under the bilinear bearings'
    /// pseudo-forces (`bearing_pseudo_forces`: the support data and the
    /// iterate's r), the contact solve with the kept factor, the contact
    /// forces and the new state.
    #[inline(always)]
    fn solve_step(
        &mut self,
        p: &CoupledProblem<'_>,
        env: &dyn EnvironmentInput,
        t: f64,
        stat: bool,
        flange: Option<&super::flange::FlangeStepper>,
        bearing_pseudo_forces: Option<(&super::bearings::SupportModal, &[f64])>,
    ) {
        let flanged = flange.filter(|f| f.loaded());
        if let Some(fl) = flanged {
            self.add_flange_loads(p, stat, fl);
        }
        if self.eta0_ready {
            self.eta.copy_from_slice(&self.eta0);
        } else {
            self.rails_without_contact(p, env, t, stat, bearing_pseudo_forces);
        }
        match self.factor {
            ContactFactor::Symmetric => self.solve_symmetric(p),
            ContactFactor::General => self.solve_general(),
            ContactFactor::Singular => self.eta.fill(f64::NAN),
        }
        self.update_bridge(p, stat);
        self.update_vehicles(p, stat);
        if flanged.is_some() {
            self.remove_flange_loads();
        }
    }

    /// η₀, the rails' motion without contact forces, into `eta` (which the
    /// contact solve overwrites with η): A D⁻¹ b for the step's modal
    /// right-hand side b (with the bearing pseudo-force load, the wind and
    /// the dashpots' coupling), plus the rails' static residual part under
    /// the bilinear bearings' pseudo-forces. Kept in `eta0` for the
    /// iteration's re-solves when b cannot change between them.
    #[inline(always)]
    fn rails_without_contact(
        &mut self,
        p: &CoupledProblem<'_>,
        env: &dyn EnvironmentInput,
        t: f64,
        stat: bool,
        bearing_pseudo_forces: Option<(&super::bearings::SupportModal, &[f64])>,
    ) {
        let k = p.bridge.k;
        self.b.copy_from_slice(&self.b0);
        if !self.bearing_load.is_empty() {
            // The bilinear bearings' pseudo-forces (docs/DESIGN.md §5).
            for s in 0..k {
                self.b[s] += self.bearing_load[s];
            }
        }
        if !stat {
            env.add_bridge_modal_force(t, &mut self.b);
            if let Some(off) = &p.bridge.off_diagonal {
                // Bearing dashpots' modal coupling, with the predicted
                // velocities.
                off.subtract_from(&mut self.b, &self.qd_pred, &mut self.off_scratch);
            }
        }
        // η₀ = A D⁻¹ b (the rails' motion without contact forces) goes into
        // `eta`, which the solve overwrites with η.
        let d_inv: &[f64] = if stat {
            &self.d_static_inv
        } else {
            &self.d_dyn_inv
        };
        for s in 0..k {
            self.bd[s] = self.b[s] * d_inv[s];
        }
        for c in 0..self.rows.len() {
            self.eta[c] = dot(&self.a[c * k..(c + 1) * k], &self.bd);
        }
        if let Some((sm, r)) = bearing_pseudo_forces
            && r.iter().any(|&r| r != 0.0)
        {
            // The rails' static residual part under the bearing
            // pseudo-forces (the truncated modes' share of their static
            // response, by G_r's symmetry the bearings' residual under a
            // rail load, which `SupportStepper::observe` counts).
            for c in 0..self.rows.len() {
                for &(g, w) in &self.grow[c] {
                    self.eta[c] += w * sm.rail_residual(g, r);
                }
            }
        }
        if self.bearing_load.is_empty() && bearing_pseudo_forces.is_none() {
            self.eta0.copy_from_slice(&self.eta);
            self.eta0_ready = true;
        }
    }

    /// The contact forces f = f₁ − Z η, and the bridge's modal update
    /// q = D⁻¹ (b + Aᵀ f) with Newmark's correctors.
    #[inline(always)]
    fn update_bridge(&mut self, p: &CoupledProblem<'_>, stat: bool) {
        let k = p.bridge.k;
        let m = self.rows.len();
        let nm = p.newmark;
        let mut base = 0;
        for (vi, veh) in p.vehicles.iter().enumerate() {
            let nw = veh.matrices.n_wheel();
            let z = &self.steps[stat as usize][vi].z;
            let f = &mut self.f[base..base + nw];
            f.copy_from_slice(&self.f1[base..base + nw]);
            gemv_add(f, -1.0, z, &self.eta[base..base + nw]);
            base += nw;
        }
        // Rows of A four at a time: one pass over Aᵀ f per four rows
        // (rows off the bridge are zero).
        self.fa.fill(0.0);
        let mut c = 0;
        while c + 4 <= m {
            let (f0, f1, f2, f3) = (self.f[c], self.f[c + 1], self.f[c + 2], self.f[c + 3]);
            let rows = &self.a[c * k..(c + 4) * k];
            let (a0, rest) = rows.split_at(k);
            let (a1, rest) = rest.split_at(k);
            let (a2, a3) = rest.split_at(k);
            for (s, fs) in self.fa.iter_mut().enumerate() {
                *fs += (f0 * a0[s] + f1 * a1[s]) + (f2 * a2[s] + f3 * a3[s]);
            }
            c += 4;
        }
        for c in c..m {
            axpy(&mut self.fa, self.f[c], &self.a[c * k..(c + 1) * k]);
        }
        let d_inv: &[f64] = if stat {
            &self.d_static_inv
        } else {
            &self.d_dyn_inv
        };
        for s in 0..k {
            self.qn[s] = self.bd[s] + self.fa[s] * d_inv[s];
        }
        if stat {
            self.q.copy_from_slice(&self.qn);
            self.qd.fill(0.0);
            self.qa.fill(0.0);
        } else {
            for s in 0..k {
                let (vn, an) = nm.correct(self.qn[s], self.q[s], self.qd[s], self.qa[s]);
                self.q[s] = self.qn[s];
                self.qd[s] = vn;
                self.qa[s] = an;
            }
        }
    }

    /// The vehicles' free DOFs v = S⁻¹ (b_v − Y η) and wheelset
    /// coordinates, with Newmark's correctors.
    #[inline(always)]
    fn update_vehicles(&mut self, p: &CoupledProblem<'_>, stat: bool) {
        let nm = p.newmark;
        let mut base = 0;
        for (vi, veh) in p.vehicles.iter().enumerate() {
            let mm = &veh.matrices;
            let (nv, nw) = (mm.n_free(), mm.n_wheel());
            let st = &self.steps[stat as usize][vi];
            let sc = &mut self.scratch[vi];
            let eta_v = &self.eta[base..base + nw];
            if nv > 0 {
                // v = S⁻¹ (b_v − Y η) = S⁻¹ F_v + P x − S⁻¹ Y η; P x is
                // the same for every iterate of the step.
                if !sc.px_ready {
                    sc.px.fill(0.0);
                    gemv_add(&mut sc.px, 1.0, &st.pv, &sc.x[..2 * nv + 2 * nw]);
                    sc.px_ready = true;
                }
                sc.vnew.copy_from_slice(&sc.px);
                if sc.loaded {
                    gemv_add(&mut sc.vnew, 1.0, &st.s_inv, &sc.fv);
                }
                gemv_add(&mut sc.vnew, -1.0, &st.sy, eta_v);
                for c in 0..nv {
                    let un = sc.vnew[c];
                    if stat {
                        self.v[vi][c] = un;
                        self.vd[vi][c] = 0.0;
                        self.va[vi][c] = 0.0;
                    } else {
                        let (vn, an) =
                            nm.correct(un, self.v[vi][c], self.vd[vi][c], self.va[vi][c]);
                        self.v[vi][c] = un;
                        self.vd[vi][c] = vn;
                        self.va[vi][c] = an;
                    }
                }
            }
            for c in 0..nw {
                let un = eta_v[c];
                if !self.row_on[base + c] {
                    // On rigid ground: the rail does not move.
                    self.w[vi][c] = 0.0;
                    self.wd[vi][c] = 0.0;
                    self.wa[vi][c] = 0.0;
                    continue;
                }
                if stat {
                    self.w[vi][c] = un;
                    self.wd[vi][c] = 0.0;
                    self.wa[vi][c] = 0.0;
                } else {
                    let (vn, an) = nm.correct(un, self.w[vi][c], self.wd[vi][c], self.wa[vi][c]);
                    self.w[vi][c] = un;
                    self.wd[vi][c] = vn;
                    self.wa[vi][c] = an;
                }
            }
            base += nw;
        }
    }

    /// Factorise the contact system in its general form, I + G Z, by LU
    /// (Z block-diagonal by vehicle): used for the static solve and for
    /// vehicles whose Z is singular. False when it is singular.
    #[inline(always)]
    fn factor_general(&mut self, p: &CoupledProblem<'_>, stat: bool) -> bool {
        let m = self.rows.len();
        self.lhs.fill(0.0);
        for i in 0..m {
            self.lhs[i * m + i] = 1.0;
        }
        let mut base = 0;
        for (vi, veh) in p.vehicles.iter().enumerate() {
            let nw = veh.matrices.n_wheel();
            let z = &self.steps[stat as usize][vi].z;
            let zs = z.as_slice();
            for i in 0..m {
                if self.grow[i].is_empty() {
                    continue;
                }
                let gi = &self.g[i * m + base..i * m + base + nw];
                for jj in 0..nw {
                    self.lhs[i * m + base + jj] += dot(gi, &zs[jj * nw..(jj + 1) * nw]);
                }
            }
            base += nw;
        }
        lu_factor_in_place(&mut self.lhs, m, &mut self.lu_pivots)
    }

    /// The contact solve in its general form, (I + G Z) η = η₀ + G f₁
    /// (`eta` holds η₀ on entry, η on exit), with the factor of
    /// [`Self::factor_general`].
    #[inline(always)]
    fn solve_general(&mut self) {
        let m = self.rows.len();
        for i in 0..m {
            if !self.grow[i].is_empty() {
                self.eta[i] += self.gf1[i];
            }
        }
        lu_solve_factored(&self.lhs, m, &self.lu_pivots, &mut self.eta);
    }

    /// Factorise the contact system in symmetric form over the on-bridge
    /// coordinates O: with ψ = Z_OO η_O, (Z_OO⁻¹ + G_OO) ψ = η₀ + G f₁,
    /// whose matrix is symmetric positive definite (the vehicles' dynamic
    /// compliance plus the rails'), by Cholesky; off the bridge η = 0
    /// (rigid ground). Half the work of the general form. False when a
    /// vehicle's Z_OO is not positive definite or the matrix fails to
    /// factor.
    #[inline(always)]
    fn factor_symmetric(&mut self, p: &CoupledProblem<'_>) -> bool {
        let m = self.rows.len();
        let mut base = 0;
        for (vi, veh) in p.vehicles.iter().enumerate() {
            let nw = veh.matrices.n_wheel();
            let cache = &mut self.zinv[vi];
            let on = |c: usize| !self.grow[base + c].is_empty();
            let same = cache.pattern.len() == nw && (0..nw).all(|c| cache.pattern[c] == on(c));
            if !same {
                cache.pattern = (0..nw).map(on).collect();
                cache.idx = (0..nw).filter(|&c| cache.pattern[c]).collect();
                let z = &self.steps[0][vi].z;
                let idx = &cache.idx;
                let zoo = DMatrix::from_fn(idx.len(), idx.len(), |i, j| z[(idx[i], idx[j])]);
                cache.inv = if idx.is_empty() {
                    Some(zoo)
                } else {
                    zoo.cholesky().map(|c| c.inverse())
                };
            }
            if cache.inv.is_none() {
                return false;
            }
            base += nw;
        }
        self.active.clear();
        self.active
            .extend((0..m).filter(|&c| !self.grow[c].is_empty()));
        let n = self.active.len();
        let ld = self.chol_ld;
        let a = &mut self.chol[..];
        if n == m {
            // Every coordinate on the bridge: G's lower triangle as it is.
            for i in 0..m {
                a[i * ld..i * ld + i + 1].copy_from_slice(&self.g[i * m..i * m + i + 1]);
            }
        } else {
            // The lower triangle over the active coordinates.
            for (ii, &i) in self.active.iter().enumerate() {
                for (jj, &j) in self.active[..=ii].iter().enumerate() {
                    a[ii * ld + jj] = self.g[i * m + j];
                }
            }
        }
        // Vehicles are contiguous in the coordinates, so each one's active
        // coordinates are contiguous among the active ones.
        let mut off = 0;
        for cache in &self.zinv {
            if let Some(inv) = &cache.inv {
                let nv = cache.idx.len();
                for j in 0..nv {
                    // Column j of the symmetric Z_OO⁻¹ is its row j.
                    let cj = &inv.as_slice()[j * nv..(j + 1) * nv];
                    for i in j..nv {
                        a[(off + i) * ld + off + j] += cj[i];
                    }
                }
                off += nv;
            }
        }
        cholesky_factor_in_place(a, n, ld)
    }

    /// The contact solve in symmetric form with the factor of
    /// [`Self::factor_symmetric`]: ψ, then η_O = Z_OO⁻¹ ψ per vehicle
    /// (`eta` holds η₀ on entry, η on exit; zero off the bridge).
    #[inline(always)]
    fn solve_symmetric(&mut self, p: &CoupledProblem<'_>) {
        let n = self.active.len();
        for (ii, &i) in self.active.iter().enumerate() {
            self.psi[ii] = self.eta[i] + self.gf1[i];
        }
        cholesky_solve_factored(&self.chol, n, self.chol_ld, &mut self.psi[..n]);
        // η_O = Z_OO⁻¹ ψ per vehicle (by columns), zero off the bridge.
        self.eta.fill(0.0);
        let (mut base, mut off) = (0, 0);
        for (vi, veh) in p.vehicles.iter().enumerate() {
            let cache = &self.zinv[vi];
            if let Some(inv) = &cache.inv {
                let nv = cache.idx.len();
                let eta_o = &mut self.eta_o[..nv];
                eta_o.fill(0.0);
                gemv_add(eta_o, 1.0, inv, &self.psi[off..off + nv]);
                for (i, &ci) in cache.idx.iter().enumerate() {
                    self.eta[base + ci] = eta_o[i];
                }
                off += nv;
            }
            base += veh.matrices.n_wheel();
        }
    }

    fn fill_output(&mut self, p: &CoupledProblem<'_>, t: f64, ag: [f64; 2]) {
        self.fill_bridge_output(p, t, ag);
        self.fill_vehicle_output(p, ag);
    }

    /// The bridge's outputs: mid-span displacements and deck accelerations.
    fn fill_bridge_output(&mut self, p: &CoupledProblem<'_>, t: f64, ag: [f64; 2]) {
        let k = p.bridge.k;
        let o = &mut self.out;
        o.t = t;
        let lines = p.model.midspan_nodes.len();
        o.midspan_vert_disp.resize(lines, 0.0);
        o.midspan_lat_disp.resize(lines, 0.0);
        o.midspan_vert_defl.resize(lines, 0.0);
        o.midspan_lat_defl.resize(lines, 0.0);
        o.midspan_vert_acc.resize(lines, 0.0);
        o.midspan_lat_acc.resize(lines, 0.0);
        for (l, &node) in p.model.midspan_nodes.iter().enumerate() {
            for (d, slot) in [(1usize, 0usize), (2, 1)] {
                let Some(eq) = p.assembled.dof_map.eq(node, d) else {
                    continue;
                };
                let Some(phi) = p.bridge.phi_row(eq) else {
                    continue;
                };
                let mut u = dot(&phi[..k], &self.q);
                // The deck acceleration as the codes define it: the modes
                // within the band (docs/DESIGN.md §6).
                let ka = p.bridge.acceleration_modes;
                let acc = dot(&phi[..ka], &self.qa[..ka]);
                // Quasi-static residual part under the contact forces.
                if let Some(rrow) = &self.mid_resid[l][slot] {
                    for (c, grow) in self.grow.iter().enumerate() {
                        let fc = self.f[c];
                        if fc != 0.0 {
                            // Each row's sum first: the rows' sums are
                            // independent, only their total is a chain.
                            let s: f64 = grow.iter().map(|&(g, w)| w * rrow[g]).sum();
                            u += fc * s;
                        }
                    }
                }
                let mut acc = acc + ag[slot];
                if let Some(f) = self.deck_filters.get_mut(l) {
                    acc = f[slot].next(acc);
                }
                if slot == 0 {
                    o.midspan_vert_defl[l] = u;
                    o.midspan_vert_disp[l] = u;
                    o.midspan_vert_acc[l] = acc;
                } else {
                    o.midspan_lat_defl[l] = u;
                    o.midspan_lat_disp[l] = u;
                    o.midspan_lat_acc[l] = acc;
                }
            }
        }
    }

    /// The vehicles' outputs: body motions and contact forces.
    fn fill_vehicle_output(&mut self, p: &CoupledProblem<'_>, ag: [f64; 2]) {
        let o = &mut self.out;
        let nveh = p.vehicles.len();
        o.body_vert_disp.resize(nveh, f64::NAN);
        o.body_vert_acc.resize(nveh, f64::NAN);
        o.body_lat_acc.resize(nveh, f64::NAN);
        o.contact.clear();
        o.wheel_rail.clear();
        o.on_deck.clear();
        o.vehicle_on_deck.clear();
        o.wheel_rail_vert = 0.0;
        o.wheel_rail_lat = 0.0;
        let f = &self.f;
        let mut base = 0;
        for (vi, veh) in p.vehicles.iter().enumerate() {
            let mm = &veh.matrices;
            let xc = self.veh_x[vi].0;
            let mut any_on_deck = false;
            for ws in &mm.wheelsets {
                let x = xc + veh.kinematics.sign * ws.offset;
                let on = self.deck[vi].is_some_and(|(x0, x1)| x0 <= x && x <= x1);
                any_on_deck |= on;
                o.on_deck.push(on);
            }
            o.vehicle_on_deck.push(any_on_deck);
            if let Some(y) = mm.body_vertical {
                o.body_vert_disp[vi] = self.v[vi][y];
                o.body_vert_acc[vi] = self.va[vi][y] + ag[0];
            }
            if let Some(z) = mm.body_lateral {
                o.body_lat_acc[vi] = self.va[vi][z] + ag[1];
            }
            for ws in &mm.wheelsets {
                let fy = f[base + ws.y];
                let mx = ws.roll.map(|c| f[base + c]).unwrap_or(0.0);
                let fz = ws.z.map(|c| f[base + c]).unwrap_or(0.0);
                // Generalised forces on the bridge → rail forces:
                // f_L = (F_y + M_x / b) / 2, f_R = (F_y − M_x / b) / 2.
                let fl = 0.5 * (fy + mx / mm.half_contact);
                let fr = 0.5 * (fy - mx / mm.half_contact);
                o.contact.push((vi, -fl, -fr, fz));
                let (vert, lat) = wheel_rail_relative((&self.v[vi], &self.w[vi]), mm, ws);
                o.wheel_rail.push((vert, lat));
                // NaN (not computed) stays NaN: f64::max would drop it.
                let most = |m: f64, x: f64| {
                    if m.is_nan() || x.is_nan() {
                        f64::NAN
                    } else {
                        m.max(x)
                    }
                };
                o.wheel_rail_vert = most(o.wheel_rail_vert, vert);
                o.wheel_rail_lat = most(o.wheel_rail_lat, lat);
            }
            base += mm.n_wheel();
        }
        o.on_bridge.clear();
        o.on_bridge.extend_from_slice(&self.on);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_start_fade_is_a_c2_ramp_of_the_distance_run() {
        let k = |sign: f64, speed: f64, start_fade: f64| Kinematics {
            entry: 3.0,
            speed,
            sign,
            stop: None,
            start_fade,
        };
        let fwd = k(1.0, 20.0, 2.0);
        let x0 = 3.0 - 1.5;
        assert_eq!(fwd.prescribed_fade(x0, x0), 0.0);
        assert_eq!(fwd.prescribed_fade(x0, x0 - 0.1), 0.0);
        assert_eq!(fwd.prescribed_fade(x0, x0 + 2.0), 1.0);
        assert_eq!(fwd.prescribed_fade(x0, x0 + 7.0), 1.0);
        assert!((fwd.prescribed_fade(x0, x0 + 1.0) - 0.5).abs() < 1e-15);
        // C²: first and second differences vanish at both ends like h³.
        let f = |x: f64| fwd.prescribed_fade(x0, x);
        for (end, h) in [(x0, 1e-3), (x0 + 2.0, 1e-3)] {
            let d1 = (f(end + h) - f(end - h)) / (2.0 * h);
            let d2 = (f(end + h) - 2.0 * f(end) + f(end - h)) / (h * h);
            assert!(d1.abs() < 1e-5 && d2.abs() < 1e-2, "{end}: {d1:e} {d2:e}");
        }
        // Monotone in between.
        let mut last = 0.0;
        for i in 0..=200 {
            let v = f(x0 + 2.0 * i as f64 / 200.0);
            assert!(v >= last);
            last = v;
        }
        // Running towards −x the distance is measured the other way.
        let back = k(-1.0, 20.0, 2.0);
        assert_eq!(back.prescribed_fade(x0, x0 + 0.5), 0.0);
        assert!((back.prescribed_fade(x0, x0 - 1.0) - 0.5).abs() < 1e-15);
        // No fade: none asked for, or a vehicle at rest.
        assert_eq!(k(1.0, 20.0, 0.0).prescribed_fade(x0, x0), 1.0);
        assert_eq!(k(1.0, 0.0, 2.0).prescribed_fade(x0, x0), 1.0);
    }

    /// The reference crossing's bridge and vehicles.
    fn reference() -> (crate::prepare::PreparedBridge, crate::run::RunSetup) {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/reference_crossing.toml");
        let case = crate::input::load_case(&path).expect("reference case");
        let bridge = crate::prepare::prepare_bridge(&case.bridge).expect("bridge");
        let setup = crate::run::setup_run(&case, &bridge, crate::run::RunOptions::default())
            .expect("setup");
        (bridge, setup)
    }

    /// The bearing dashpots' low-rank coupling equals ΦᵀC_bΦ applied
    /// directly through the sparse dashpot matrix (without its diagonal),
    /// for random velocities on the act-truss on LRB with modes to 40 Hz;
    /// its rank is at most three per bearing.
    #[test]
    fn bearing_damping_low_rank_equals_the_dashpot_matrix() {
        use crate::model::assembly::sparse_mul;
        use crate::reduction::modal::{ModeRequest, modal_analysis};
        use rand::{RngExt, SeedableRng};
        // Bilinear bearings' dashpots −β K_u are negative, the
        // equivalent-linear ones positive.
        use crate::model::bearing::LrbModel;
        for (model, sign) in [
            (LrbModel::Bilinear, -1.0),
            (LrbModel::EquivalentLinear, 1.0),
        ] {
            let file = format!("act_truss_lrb.toml, {model:?}");
            let path =
                std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/act_truss_lrb.toml");
            let mut case = crate::input::load_case(&path).expect("LRB case");
            if let crate::input::BridgeSpec::ActTruss(p) = &mut case.bridge {
                p.lrb.model = model;
            }
            let bridge = crate::prepare::prepare_bridge(&case.bridge).expect("bridge");
            let basis = modal_analysis(
                &bridge.model,
                &bridge.assembled,
                ModeRequest::MaxFrequency(40.0),
            )
            .expect("modes");
            let modal =
                bridge_modal(&bridge.model, &bridge.assembled, &basis, false).expect("modal");
            let off = modal.off_diagonal.as_ref().expect("bearing dashpots");
            let k = basis.len();
            assert!(off.rank() >= 1 && off.rank() <= 3 * bridge.model.bearings.len());
            assert!(
                off.lambda.iter().all(|&l| l * sign > 0.0),
                "{file}: {:?}",
                off.lambda
            );
            let n = bridge.assembled.dof_map.len();
            // The diagonal (φᵢᵀ C_b φᵢ), once: the explicit part leaves it out.
            let diag: Vec<f64> = (0..k)
                .map(|i| {
                    let col: Vec<f64> = (0..n).map(|r| basis.shapes[(r, i)]).collect();
                    let mut ci = vec![0.0; n];
                    sparse_mul(&bridge.assembled.link_damping, &col, &mut ci);
                    (0..n).map(|r| col[r] * ci[r]).sum()
                })
                .collect();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            let mut worst = 0.0f64;
            for _ in 0..5 {
                let v: Vec<f64> = (0..k).map(|_| rng.random::<f64>() - 0.5).collect();
                // Direct: Φᵀ C_b Φ v, minus its diagonal's share.
                let mut u = vec![0.0; n];
                for (s, &vs) in v.iter().enumerate() {
                    for r in 0..n {
                        u[r] += basis.shapes[(r, s)] * vs;
                    }
                }
                let mut cu = vec![0.0; n];
                sparse_mul(&bridge.assembled.link_damping, &u, &mut cu);
                let direct: Vec<f64> = (0..k)
                    .map(|i| {
                        let full: f64 = (0..n).map(|r| basis.shapes[(r, i)] * cu[r]).sum();
                        full - diag[i] * v[i]
                    })
                    .collect();
                let mut b = vec![0.0; k];
                let mut z = vec![0.0; off.rank()];
                off.subtract_from(&mut b, &v, &mut z);
                let scale = direct.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                for i in 0..k {
                    worst = worst.max((b[i] + direct[i]).abs() / scale);
                }
            }
            eprintln!("{file}: rank {}, worst {worst:.2e}", off.rank());
            // Measured 2e-15 (round-off of the eigen-decomposition).
            assert!(
                worst < 1e-12,
                "{file}: low-rank coupling differs by {worst:.2e}"
            );
        }
    }

    /// The templated rows equal the general path's (interpolation over
    /// equations, then generalisation) entry by entry and bit by bit, on
    /// the deck, at every station, on the approach transitions and beyond
    /// them; the block weights are the rows' weights in slot order.
    #[test]
    fn contact_templates_reproduce_the_general_rows() {
        let (bridge, setup) = reference();
        let br = &setup.modal;
        assert_eq!(br.contact_templates.len(), 2, "both lines templated");
        let p = CoupledProblem {
            model: &bridge.model,
            assembled: &bridge.assembled,
            bridge: br,
            vehicles: &setup.vehicles,
            newmark: setup.newmark,
            steps: 0,
            approach: setup.approach,
            initial_modal_state: None,
        };
        assert!(p.approach.transition > 0.0 && p.approach.rail_bending > 0.0);
        let veh = &setup.vehicles[0];
        let half = veh.matrices.half_contact;
        let mut interp: [RailInterpolation; 3] = Default::default();
        let mut rows = vec![Vec::new(); 3];
        let mut grow = vec![Vec::new(); 3];
        let mut fast = vec![Vec::new(); 3];
        let (mut acc, mut touched) = (vec![0.0; br.n_gen], vec![false; br.n_gen]);
        let mut r = [0.0; 3];
        let (mut checked, mut blocks) = (0, 0);
        for tpl in &br.contact_templates {
            let placed = PlacedVehicle {
                line: tpl.line,
                ..veh.clone()
            };
            let (x0, x1) = (tpl.xs[0], *tpl.xs.last().unwrap());
            let lt = p.approach.reach();
            // A fine sweep plus every station exactly.
            let mut xs: Vec<f64> = (0..=4000)
                .map(|i| x0 - lt - 1.0 + (x1 - x0 + 2.0 * lt + 2.0) * i as f64 / 4000.0)
                .collect();
            xs.extend_from_slice(&tpl.xs);
            for x in xs {
                let on = wheelset_rows(
                    &p,
                    &placed,
                    x,
                    half,
                    (true, true),
                    &SmoothTrack,
                    None,
                    1.0,
                    &mut interp,
                    &mut rows,
                    &mut r,
                );
                for c in 0..3 {
                    br.generalise(&rows[c], &mut acc, &mut touched, &mut grow[c]);
                }
                let mut block = None;
                let got = tpl.rows(x, half, (true, true), p.approach, &mut fast, &mut block);
                assert_eq!(got, Some(on), "x = {x}");
                for c in 0..3 {
                    assert_eq!(fast[c].len(), grow[c].len(), "x = {x}, row {c}");
                    for (f, g) in fast[c].iter().zip(&grow[c]) {
                        assert_eq!(f.0, g.0, "x = {x}, row {c}");
                        assert_eq!(f.1.to_bits(), g.1.to_bits(), "x = {x}, row {c}");
                    }
                }
                if let Some(b) = block {
                    blocks += 1;
                    for c in 0..3 {
                        let nz: Vec<(usize, f64)> = (0..4)
                            .filter(|&s| b.weights[c][s] != 0.0)
                            .map(|s| (b.base + BLOCK_OFFSETS[c][s], b.weights[c][s]))
                            .collect();
                        assert_eq!(nz, fast[c], "x = {x}, row {c}");
                    }
                }
                checked += on as usize;
            }
        }
        assert!(
            checked > 7000 && blocks == checked,
            "{checked} on, {blocks} blocks"
        );
    }

    /// The wheelset-block compliance equals the pairwise bilinear form
    /// wᵢᵀ H wⱼ on the rows it stands for.
    #[test]
    fn block_compliance_matches_the_bilinear_form() {
        let (_, setup) = reference();
        let br = &setup.modal;
        let flex = br.compliance(setup.newmark);
        let tpl = &br.contact_templates[0];
        let half = setup.vehicles[0].matrices.half_contact;
        let place = |x: f64| {
            let mut rows = vec![Vec::new(); 3];
            let mut block = None;
            tpl.rows(
                x,
                half,
                (true, true),
                ApproachJoint {
                    transition: 3.0,
                    rail_bending: 0.5,
                },
                &mut rows,
                &mut block,
            );
            (rows, block.expect("block"))
        };
        let mut worst: f64 = 0.0;
        for (xa, xb) in [(3.3, 3.3), (3.3, 17.9), (11.05, 0.4), (25.0, 29.75)] {
            let ((ra, ba), (rb, bb)) = (place(xa), place(xb));
            for (upper, gb) in [
                (false, ba.compliance_with(&bb, &flex.h, flex.n, false)),
                (true, ba.compliance_with(&bb, &flex.h, flex.n, true)),
            ] {
                for a in 0..3 {
                    for b in 0..3 {
                        if upper && b < a {
                            assert_eq!(gb[a][b], 0.0);
                            continue;
                        }
                        let want = bilinear(&ra[a], &rb[b], &flex.h, flex.n);
                        let scale = bilinear(&ra[a], &ra[a], &flex.h, flex.n).abs();
                        worst = worst.max((gb[a][b] - want).abs() / scale);
                    }
                }
            }
        }
        assert!(worst < 1e-13, "worst relative difference {worst:e}");
    }

    /// The one-pass elimination of [A | b] the stepper used before the
    /// factor was kept (the reference of the split's bit-identity).
    fn lu_one_pass(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
        for c in 0..n {
            let mut p = c;
            let mut best = a[c * n + c].abs();
            for r in c + 1..n {
                let v = a[r * n + c].abs();
                if v > best {
                    best = v;
                    p = r;
                }
            }
            if !(best > 0.0 && best.is_finite()) {
                return false;
            }
            if p != c {
                for j in 0..n {
                    a.swap(c * n + j, p * n + j);
                }
                b.swap(c, p);
            }
            for r in c + 1..n {
                let f = a[r * n + c] / a[c * n + c];
                if f != 0.0 {
                    for j in c + 1..n {
                        a[r * n + j] -= f * a[c * n + j];
                    }
                    b[r] -= f * b[c];
                }
            }
        }
        for c in (0..n).rev() {
            let mut s = b[c];
            for j in c + 1..n {
                s -= a[c * n + j] * b[j];
            }
            b[c] = s / a[c * n + c];
        }
        true
    }

    /// The kept LU factor solves bit-identically to the one-pass
    /// elimination, for several right-hand sides of one factor, on random
    /// non-symmetric systems that need row swaps (and with exact zeros in
    /// the matrix, whose multipliers are skipped).
    #[test]
    fn kept_lu_factor_solves_bit_identically() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for n in [1usize, 2, 7, 24, 31] {
            let mut a: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
            for v in a.iter_mut().step_by(5) {
                *v = 0.0;
            }
            a[0] = 1e-3; // a small first pivot: a swap is needed (n > 1)
            let mut factor = a.clone();
            let mut piv = vec![0; n];
            assert!(lu_factor_in_place(&mut factor, n, &mut piv));
            assert!(n < 2 || piv.iter().enumerate().any(|(c, &p)| p != c));
            for _ in 0..3 {
                let b: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let (mut x_ref, mut x) = (b.clone(), b.clone());
                assert!(lu_one_pass(&mut a.clone(), n, &mut x_ref));
                lu_solve_factored(&factor, n, &piv, &mut x);
                for (c, (xr, xk)) in x_ref.iter().zip(&x).enumerate() {
                    assert_eq!(xr.to_bits(), xk.to_bits(), "n = {n}, entry {c}");
                }
            }
        }
        let mut singular = vec![1.0, 2.0, 2.0, 4.0];
        assert!(!lu_factor_in_place(&mut singular, 2, &mut [0; 2]));
    }

    /// The Cholesky solve (strided storage) agrees with Gaussian
    /// elimination on random SPD systems and refuses an indefinite one.
    #[test]
    fn cholesky_solve_matches_lu() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for (n, ld) in [(1usize, 1usize), (5, 8), (24, 24), (23, 28)] {
            let b0: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let f: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
            // A = F Fᵀ + n I.
            let mut dense = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    dense[i * n + j] = (0..n).map(|q| f[i * n + q] * f[j * n + q]).sum::<f64>()
                        + if i == j { n as f64 } else { 0.0 };
                }
            }
            let mut strided = vec![f64::NAN; n * ld];
            for i in 0..n {
                // Only the lower triangle is given (the rest is poison).
                strided[i * ld..i * ld + i + 1].copy_from_slice(&dense[i * n..i * n + i + 1]);
            }
            let (mut x_chol, mut x_lu) = (b0.clone(), b0.clone());
            assert!(cholesky_factor_in_place(&mut strided, n, ld));
            cholesky_solve_factored(&strided, n, ld, &mut x_chol);
            let mut piv = vec![0; n];
            assert!(lu_factor_in_place(&mut dense, n, &mut piv));
            lu_solve_factored(&dense, n, &piv, &mut x_lu);
            for (c, l) in x_chol.iter().zip(&x_lu) {
                assert!(
                    (c - l).abs() < 1e-12 * l.abs().max(1e-3),
                    "n = {n}: {c} vs {l}"
                );
            }
        }
        let mut indefinite = vec![1.0, 0.0, 2.0, 1.0];
        assert!(!cholesky_factor_in_place(&mut indefinite, 2, 2));
    }
}
