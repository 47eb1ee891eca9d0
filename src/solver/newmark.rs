//! Newmark-β time integration (docs/DESIGN.md §5): the integrator supplies the
//! coefficients, the history (predictor) terms and the corrector; the
//! equations it integrates never know which scheme runs.

/// Newmark-β coefficients for a fixed step.
///
/// With u̇ₙ₊₁ = a₁ uₙ₊₁ − h_c and üₙ₊₁ = a₀ uₙ₊₁ − h_m, the equation
/// M ü + C u̇ + K u = F at tₙ₊₁ becomes (a₀M + a₁C + K) uₙ₊₁ = F + M h_m + C h_c.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Newmark {
    /// Time step (s).
    pub dt: f64,
    /// γ.
    pub gamma: f64,
    /// β.
    pub beta: f64,
    /// a₀ = 1/(β Δt²).
    pub a0: f64,
    /// a₁ = γ/(β Δt).
    pub a1: f64,
    a2: f64,
    a3: f64,
    a4: f64,
    a5: f64,
}

impl Newmark {
    /// Coefficients for step `dt` and parameters γ, β (average acceleration:
    /// γ = 1/2, β = 1/4).
    pub fn new(dt: f64, gamma: f64, beta: f64) -> Self {
        Self {
            dt,
            gamma,
            beta,
            a0: 1.0 / (beta * dt * dt),
            a1: gamma / (beta * dt),
            a2: 1.0 / (beta * dt),
            a3: 1.0 / (2.0 * beta) - 1.0,
            a4: gamma / beta - 1.0,
            a5: dt * (gamma / (2.0 * beta) - 1.0),
        }
    }

    /// The history terms (h_m, h_c) of a DOF in state (u, u̇, ü) at tₙ.
    #[inline]
    pub fn history(&self, u: f64, v: f64, a: f64) -> (f64, f64) {
        (
            self.a0 * u + self.a2 * v + self.a3 * a,
            self.a1 * u + self.a4 * v + self.a5 * a,
        )
    }

    /// The corrector: velocity and acceleration at tₙ₊₁ from the new
    /// displacement and the state at tₙ.
    #[inline]
    pub fn correct(&self, u_new: f64, u: f64, v: f64, a: f64) -> (f64, f64) {
        let a_new = self.a0 * (u_new - u) - self.a2 * v - self.a3 * a;
        let v_new = v + self.dt * ((1.0 - self.gamma) * a + self.gamma * a_new);
        (v_new, a_new)
    }

    /// The explicit predictor of the velocity, u̇ₙ + (1 − γ) Δt üₙ, used for
    /// the small terms treated explicitly.
    #[inline]
    pub fn predicted_velocity(&self, v: f64, a: f64) -> f64 {
        v + (1.0 - self.gamma) * self.dt * a
    }
}

/// Relative period elongation of the average-acceleration rule for a mode
/// of circular frequency ω: T̄/T − 1 = (ωΔt/2)/atan(ωΔt/2) − 1.
pub fn period_elongation(omega: f64, dt: f64) -> f64 {
    let h = omega * dt / 2.0;
    if h == 0.0 { 0.0 } else { h / h.atan() - 1.0 }
}
