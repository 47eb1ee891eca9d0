//! Modal analysis of the bridge: the lowest free-interface modes Φ_k
//! (mass-normalised, docs/DESIGN.md §3.3), their dominant directions, effective
//! modal masses and the Rayleigh damping of Eq. 2.

use faer::Mat;
use serde::Serialize;

use super::eigen::{self, EigenError, EigenPairs, LanczosOptions};
use crate::error::{Result, VbcvError};
use crate::model::assembly::{Assembled, dof_label, sparse_mul};
use crate::model::fe::{DampingAnchor, FeModel};

/// Models with at most this many DOFs are solved densely.
pub const DENSE_LIMIT: usize = 600;

/// Which modes to compute.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModeRequest {
    /// The lowest N modes.
    Count(usize),
    /// All modes up to a cut-off frequency (Hz).
    MaxFrequency(f64),
}

/// Dominant direction of a mode, by where its kinetic energy goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Direction {
    /// Vertical (y) translation of the cross-section.
    Vertical,
    /// Lateral (z) translation of the cross-section.
    Lateral,
    /// Longitudinal (x) translation.
    Longitudinal,
    /// Twist of the cross-section about x.
    Torsion,
}

impl Direction {
    /// Lower-case name, as in `vbcv modes --json`.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Vertical => "vertical",
            Direction::Lateral => "lateral",
            Direction::Longitudinal => "longitudinal",
            Direction::Torsion => "torsion",
        }
    }
}

/// One mode's description.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModeInfo {
    /// 1-based index.
    pub index: usize,
    /// Natural frequency (Hz).
    pub frequency_hz: f64,
    /// Circular frequency ω (rad/s).
    pub omega: f64,
    /// Dominant direction.
    pub direction: Direction,
    /// Kinetic-energy fractions (vertical, lateral, longitudinal, torsion).
    pub energy_fractions: [f64; 4],
    /// Effective modal masses in x, y, z (kg): Γ² with Γ = φᵀ M r.
    pub effective_mass: [f64; 3],
    /// Modal damping ratio from Rayleigh damping.
    pub damping_ratio: f64,
}

/// The retained modes of a bridge.
#[derive(Clone, Debug)]
pub struct ModalBasis {
    /// Mode descriptions, ascending frequency.
    pub modes: Vec<ModeInfo>,
    /// Mode shapes, n_eq × k, mass-normalised (ΦᵀMΦ = I).
    pub shapes: Mat<f64>,
    /// Rayleigh coefficients (α in 1/s, β in s): c = α m + β k.
    pub rayleigh: (f64, f64),
    /// Total mass in x, y, z over the free DOFs, rᵀ M r (kg).
    pub total_mass: [f64; 3],
}

impl ModalBasis {
    /// Number of retained modes.
    pub fn len(&self) -> usize {
        self.modes.len()
    }

    /// True when no mode is retained.
    pub fn is_empty(&self) -> bool {
        self.modes.is_empty()
    }

    /// Circular frequencies ω_s (rad/s).
    pub fn omegas(&self) -> Vec<f64> {
        self.modes.iter().map(|m| m.omega).collect()
    }

    /// The basis of the modes `keep` (indices into this one, ascending, so
    /// the frequencies stay ascending), with the same Rayleigh damping and
    /// total mass: the Rayleigh coefficients belong to the structure, not to
    /// the modes a run keeps.
    pub fn select(&self, keep: &[usize]) -> ModalBasis {
        debug_assert!(keep.windows(2).all(|w| w[0] < w[1]), "ascending");
        ModalBasis {
            modes: keep.iter().map(|&s| self.modes[s].clone()).collect(),
            shapes: Mat::from_fn(self.shapes.nrows(), keep.len(), |i, j| {
                self.shapes[(i, keep[j])]
            }),
            rayleigh: self.rayleigh,
            total_mass: self.total_mass,
        }
    }
}

fn to_vbcv(e: EigenError) -> VbcvError {
    match e {
        EigenError::TooManyModes {
            requested,
            available,
        } => VbcvError::TooManyModes {
            requested,
            available,
        },
        other => VbcvError::eigen(other.to_string()),
    }
}

/// Fault injection for tests of the error path: when this environment
/// variable is set (to anything), [`eigenpairs`] fails as a Lanczos run that
/// did not converge would, before any work.
pub const FORCE_EIGEN_FAILURE_ENV: &str = "VBCV_FORCE_EIGEN_FAILURE";

/// Solve for the requested eigenpairs: dense for small models, sparse
/// shift-invert Lanczos for large ones.
pub fn eigenpairs(
    a: &Assembled,
    request: ModeRequest,
    opts: &LanczosOptions,
) -> std::result::Result<EigenPairs, EigenError> {
    if std::env::var_os(FORCE_EIGEN_FAILURE_ENV).is_some() {
        return Err(EigenError::NoConvergence {
            converged: 0,
            requested: match request {
                ModeRequest::Count(c) => c,
                ModeRequest::MaxFrequency(_) => 0,
            },
            iterations: opts.max_iterations,
        });
    }
    let n = a.dof_map.len();
    let dense = n <= DENSE_LIMIT && opts.shift == 0.0;
    match request {
        ModeRequest::Count(c) => {
            if c > n {
                return Err(EigenError::TooManyModes {
                    requested: c,
                    available: n,
                });
            }
            if dense {
                eigen::lowest_eigenpairs_dense(
                    a.stiffness.to_dense().as_ref(),
                    a.mass.to_dense().as_ref(),
                    c,
                )
            } else {
                eigen::lowest_eigenpairs_sparse(a.stiffness.as_ref(), a.mass.as_ref(), c, opts)
            }
        }
        ModeRequest::MaxFrequency(f) => {
            let w2 = (2.0 * std::f64::consts::PI * f).powi(2);
            eigen::eigenpairs_below_sparse(a.stiffness.as_ref(), a.mass.as_ref(), w2, opts)
        }
    }
}

/// Name the free DOFs of a mechanism: with a negative shift K + M is
/// positive definite, and the zero-energy modes show which DOFs move.
pub fn diagnose_mechanism(model: &FeModel, a: &Assembled) -> VbcvError {
    let n = a.dof_map.len();
    let opts = LanczosOptions {
        shift: -1.0,
        ..LanczosOptions::default()
    };
    let count = n.min(12);
    match eigen::lowest_eigenpairs_sparse(a.stiffness.as_ref(), a.mass.as_ref(), count, &opts) {
        Ok(pairs) => {
            let zero: Vec<usize> = (0..pairs.eigenvalues.len())
                .filter(|&i| pairs.eigenvalues[i].abs() < 1e-6)
                .collect();
            let mut named: Vec<(usize, f64)> = Vec::new();
            for &i in &zero {
                let col = pairs.vectors.col(i);
                let max = (0..n).map(|r| col[r].abs()).fold(0.0, f64::max);
                for r in 0..n {
                    if col[r].abs() >= 0.5 * max && !named.iter().any(|(e, _)| *e == r) {
                        named.push((r, col[r].abs() / max));
                    }
                }
            }
            let total = named.len();
            let mut free: Vec<String> = named
                .iter()
                .take(24)
                .map(|(e, _)| dof_label(model, &a.dof_map, *e))
                .collect();
            if total > 24 {
                free.push(format!("… and {} more", total - 24));
            }
            VbcvError::Singular {
                detail: format!(
                    "{} zero-energy (rigid-body or mechanism) mode(s)",
                    zero.len()
                ),
                free_dofs: free,
            }
        }
        Err(e) => VbcvError::Singular {
            detail: format!("the stiffness could not be factorised: {e}"),
            free_dofs: vec![],
        },
    }
}

/// Kinetic-energy split of a mode by direction: at each x-station (nodes
/// with the same x within 1 mm) the mass-weighted mean vertical and lateral
/// translations are the cross-section's translation; the remainder, with the
/// rx rotations, is twist.
fn energy_fractions(model: &FeModel, a: &Assembled, mdiag: &[f64], phi: &[f64]) -> [f64; 4] {
    use std::collections::BTreeMap;
    let mut stations: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
    for (i, nd) in model.nodes.iter().enumerate() {
        stations
            .entry((nd.position[0] * 1000.0).round() as i64)
            .or_default()
            .push(i);
    }
    let (mut ev, mut el, mut ex, mut et) = (0.0, 0.0, 0.0, 0.0);
    let val = |node: usize, d: usize| -> (f64, f64) {
        match a.dof_map.eq(node, d) {
            Some(e) => (phi[e], mdiag[e]),
            None => (0.0, 0.0),
        }
    };
    for nodes in stations.values() {
        for d in [1usize, 2] {
            let (mut sm, mut smu) = (0.0, 0.0);
            for &nd in nodes {
                let (u, m) = val(nd, d);
                sm += m;
                smu += m * u;
            }
            let mean = if sm > 0.0 { smu / sm } else { 0.0 };
            let mut trans = 0.0;
            let mut resid = 0.0;
            for &nd in nodes {
                let (u, m) = val(nd, d);
                trans += m * mean * mean;
                resid += m * (u - mean).powi(2);
            }
            if d == 1 {
                ev += trans;
            } else {
                el += trans;
            }
            et += resid;
        }
        for &nd in nodes {
            let (u, m) = val(nd, 0);
            ex += m * u * u;
            let (r, j) = val(nd, 3);
            et += j * r * r;
        }
    }
    let s = ev + el + ex + et;
    if s > 0.0 {
        [ev / s, el / s, ex / s, et / s]
    } else {
        [0.0; 4]
    }
}

/// Rayleigh coefficients giving damping ratio ξ at ω_a and ω_b:
/// α = 2ξ ω_a ω_b / (ω_a + ω_b), β = 2ξ / (ω_a + ω_b).
pub fn rayleigh_coefficients(xi: f64, wa: f64, wb: f64) -> (f64, f64) {
    if wa <= 0.0 || wb <= 0.0 {
        return (0.0, 0.0);
    }
    (2.0 * xi * wa * wb / (wa + wb), 2.0 * xi / (wa + wb))
}

/// Modal analysis: the requested modes with directions, effective masses and
/// Rayleigh damping ratios. A singular stiffness is reported with the free
/// DOFs named.
pub fn modal_analysis(model: &FeModel, a: &Assembled, request: ModeRequest) -> Result<ModalBasis> {
    let n = a.dof_map.len();
    if let ModeRequest::Count(c) = request {
        if c == 0 {
            return Err(VbcvError::eigen("at least one mode must be requested"));
        }
        if c > n {
            return Err(VbcvError::TooManyModes {
                requested: c,
                available: n,
            });
        }
    }
    let pairs = match eigenpairs(a, request, &LanczosOptions::default()) {
        Ok(p) => p,
        Err(EigenError::NotPositiveDefinite { .. }) => return Err(diagnose_mechanism(model, a)),
        Err(e) => return Err(to_vbcv(e)),
    };
    let k = pairs.eigenvalues.len();
    let mdiag = crate::model::assembly::diagonal(&a.mass);
    // Influence vectors of rigid translation in x, y, z.
    let mut r = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    for (e, &(_, d)) in a.dof_map.dofs.iter().enumerate() {
        if d < 3 {
            r[d][e] = 1.0;
        }
    }
    let mut mr = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    let mut total_mass = [0.0; 3];
    for d in 0..3 {
        sparse_mul(&a.mass, &r[d], &mut mr[d]);
        total_mass[d] = r[d].iter().zip(&mr[d]).map(|(x, y)| x * y).sum();
    }
    let mut modes = Vec::with_capacity(k);
    let mut phi = vec![0.0; n];
    for i in 0..k {
        for (row, v) in phi.iter_mut().enumerate() {
            *v = pairs.vectors[(row, i)];
        }
        let fr = energy_fractions(model, a, &mdiag, &phi);
        let dir_idx = (0..4).max_by(|&p, &q| fr[p].total_cmp(&fr[q])).unwrap_or(0);
        let direction = [
            Direction::Vertical,
            Direction::Lateral,
            Direction::Longitudinal,
            Direction::Torsion,
        ][dir_idx];
        let mut eff = [0.0; 3];
        for d in 0..3 {
            let g: f64 = phi.iter().zip(&mr[d]).map(|(x, y)| x * y).sum();
            eff[d] = g * g;
        }
        let w2 = pairs.eigenvalues[i].max(0.0);
        let omega = w2.sqrt();
        modes.push(ModeInfo {
            index: i + 1,
            frequency_hz: omega / (2.0 * std::f64::consts::PI),
            omega,
            direction,
            energy_fractions: fr,
            effective_mass: eff,
            damping_ratio: 0.0,
        });
    }
    let rayleigh = rayleigh_for(model, &modes);
    for m in &mut modes {
        m.damping_ratio = if m.omega > 0.0 {
            rayleigh.0 / (2.0 * m.omega) + rayleigh.1 * m.omega / 2.0
        } else {
            0.0
        };
    }
    Ok(ModalBasis {
        modes,
        shapes: pairs.vectors,
        rayleigh,
        total_mass,
    })
}

/// Rayleigh coefficients of the model from its anchor rule.
fn rayleigh_for(model: &FeModel, modes: &[ModeInfo]) -> (f64, f64) {
    let xi = model.damping_ratio;
    if xi == 0.0 || modes.is_empty() {
        return (0.0, 0.0);
    }
    let vertical: Vec<f64> = modes
        .iter()
        .filter(|m| m.direction == Direction::Vertical)
        .map(|m| m.omega)
        .collect();
    let (wa, wb) = match model.damping_anchor {
        DampingAnchor::Frequencies([fa, fb]) => (
            2.0 * std::f64::consts::PI * fa,
            2.0 * std::f64::consts::PI * fb,
        ),
        DampingAnchor::FirstTwoVertical => match vertical.as_slice() {
            [a, b, ..] => (*a, *b),
            _ => fallback(modes),
        },
        DampingAnchor::LowestAndFirstVertical => {
            let lowest = modes[0].omega;
            match vertical.as_slice() {
                [a, ..] if (*a - lowest).abs() > 1e-9 * lowest => (lowest, *a),
                [a, b, ..] => (*a, *b),
                _ => fallback(modes),
            }
        }
    };
    rayleigh_coefficients(xi, wa, wb)
}

fn fallback(modes: &[ModeInfo]) -> (f64, f64) {
    let a = modes[0].omega;
    let b = modes.get(1).map(|m| m.omega).unwrap_or(a);
    (a, b)
}
