//! The wheelsets' flange contact in the coupled step (docs/DESIGN.md §3.3,
//! §5): the dead-band spring of [`FlangeLaw`] between each wheelset's
//! lateral DOF and its contact point, with the elastic contact.
//!
//! The flange force is not in the step matrices: it acts as a pair of
//! pseudo-forces p per wheelset, −p on the wheelset's lateral DOF and +p on
//! its lateral contact coordinate, so that it is part of the lateral
//! wheel–rail force Q and reaches the rail (the bridge) through the
//! contact solve. The step is linear in p, and p = k_f g(Δy(p)) is solved
//! by Newton on the step's exact compliance C = −∂Δy/∂p (the coupled
//! system's, vehicles and rails together, from the step's kept factor):
//! (I + K_t C) Δp = p̂ − p with K_t = k_f on the engaged wheelsets. The law
//! is piecewise linear, so once the engaged set is right one Newton step
//! is exact; a step starts from the previous step's forces, and the static
//! start (no creep dashpot, where a fixed point would diverge: k_f ≫ k_g)
//! goes through the same iteration from p = 0.

use crate::model::vehicle_matrices::{FlangeLaw, VehicleMatrices};

/// Convergence tolerance of the flange iteration: |p̂ − p| at most this
/// fraction of the wheelset's static axle load W (1 × 10⁻⁶ W: 0.13 N for
/// the container vehicle, a relative displacement of 9·10⁻⁹ m at the
/// default k_f).
pub const FLANGE_TOLERANCE: f64 = 1e-6;

/// At most this many coupled solves per step (the bearings' limit, which
/// the combined iteration shares).
pub const FLANGE_MAX_ITERATIONS: usize = super::bearings::BEARING_MAX_ITERATIONS;

/// One wheelset's flange.
#[derive(Clone, Copy, Debug)]
pub struct FlangeSite {
    /// Vehicle index.
    pub vehicle: usize,
    /// The lateral contact coordinate in the vehicle's `w`.
    pub coordinate: usize,
    /// The wheelset's lateral DOF in the vehicle's `v`.
    pub dof: usize,
    /// The contact coordinate among all vehicles' (the stepper's rows).
    pub row: usize,
    /// Its law.
    pub law: FlangeLaw,
    /// The iteration's absolute tolerance on p (N).
    pub tolerance: f64,
}

/// The flanges' state in a run and the iteration's scratch.
#[derive(Clone, Debug)]
pub struct FlangeStepper {
    /// Every wheelset with a flange, vehicle by vehicle.
    pub sites: Vec<FlangeSite>,
    /// The pseudo-forces of this iterate (N, on the contact point; the
    /// wheelset takes −p).
    pub p: Vec<f64>,
    /// The forces of the last accepted step.
    committed: Vec<f64>,
    /// This iterate's relative displacements Δy (m) and laws' forces p̂.
    dy: Vec<f64>,
    p_hat: Vec<f64>,
    /// The step's compliance C (row-major, sites × sites), and whether it
    /// is computed for this step.
    pub compliance: Vec<f64>,
    pub compliance_ready: bool,
    jac: Vec<f64>,
    rhs: Vec<f64>,
    /// The largest |p̂ − p| / tolerance of the last iterate.
    pub residual: f64,
}

impl FlangeStepper {
    /// The flanges of the vehicles (their contact coordinates numbered
    /// vehicle after vehicle, as the stepper's rows are); None when no
    /// vehicle has one.
    pub fn new(vehicles: &[&VehicleMatrices]) -> Option<Self> {
        let mut sites = Vec::new();
        let mut base = 0;
        for (vi, mm) in vehicles.iter().enumerate() {
            if let (Some(law), Some(off)) = (mm.flange, mm.elastic_wheelsets) {
                for ws in &mm.wheelsets {
                    if let Some(z) = ws.z {
                        sites.push(FlangeSite {
                            vehicle: vi,
                            coordinate: z,
                            dof: off + z,
                            row: base + z,
                            law,
                            tolerance: FLANGE_TOLERANCE * ws.static_load.abs().max(1.0),
                        });
                    }
                }
            }
            base += mm.n_wheel();
        }
        if sites.is_empty() {
            return None;
        }
        let n = sites.len();
        Some(Self {
            sites,
            p: vec![0.0; n],
            committed: vec![0.0; n],
            dy: vec![0.0; n],
            p_hat: vec![0.0; n],
            compliance: vec![0.0; n * n],
            compliance_ready: false,
            jac: vec![0.0; n * n],
            rhs: vec![0.0; n],
            residual: 0.0,
        })
    }

    /// Start a step from the last accepted forces (the static start from
    /// none).
    pub fn predict(&mut self, stat: bool) {
        if stat {
            self.committed.fill(0.0);
        }
        self.p.copy_from_slice(&self.committed);
        self.compliance_ready = false;
    }

    /// Whether any pseudo-force is non-zero (the step's loads need them).
    pub fn loaded(&self) -> bool {
        self.p.iter().any(|&p| p != 0.0)
    }

    /// Observe the iterate's state (`v`, `w`: every vehicle's free DOFs
    /// and contact coordinates) and evaluate the laws: true when p̂ = p
    /// within the tolerance at every wheelset.
    pub fn observe(&mut self, v: &[Vec<f64>], w: &[Vec<f64>]) -> bool {
        let mut worst = 0.0f64;
        for (i, s) in self.sites.iter().enumerate() {
            let dy = v[s.vehicle][s.dof] - w[s.vehicle][s.coordinate];
            self.dy[i] = dy;
            self.p_hat[i] = s.law.force(dy);
            worst = worst.max((self.p_hat[i] - self.p[i]).abs() / s.tolerance);
        }
        self.residual = worst;
        // A non-finite state is a divergence, which the stepper's check
        // reports: nothing to iterate on.
        worst <= 1.0 || self.dy.iter().any(|d| !d.is_finite())
    }

    /// A Newton step on p with the step's compliance (which must be
    /// ready): (I + K_t C) Δp = p̂ − p. A singular Jacobian (not expected:
    /// C is a compliance) falls back to the fixed point p = p̂.
    pub fn newton(&mut self) {
        let n = self.sites.len();
        for i in 0..n {
            let kt = self.sites[i].law.tangent(self.dy[i]);
            for j in 0..n {
                self.jac[i * n + j] =
                    kt * self.compliance[i * n + j] + if i == j { 1.0 } else { 0.0 };
            }
            self.rhs[i] = self.p_hat[i] - self.p[i];
        }
        if super::bearings::solve_dense(&mut self.jac, n, &mut self.rhs) {
            for (p, d) in self.p.iter_mut().zip(&self.rhs) {
                *p += d;
            }
        } else {
            self.p.copy_from_slice(&self.p_hat);
        }
    }

    /// Accept the converged step.
    pub fn commit(&mut self) {
        self.committed.copy_from_slice(&self.p);
    }
}
