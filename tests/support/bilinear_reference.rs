//! An independent reference for a mass on one bilinear bearing under base
//! acceleration: m ü + f(u) = −m a_g(t), written without any of vbcv's
//! code. Adaptive Runge–Kutta (Dormand–Prince 5(4)) inside each regime of
//! the loop, where the ODE is linear and smooth; the switches between
//! regimes are located by bisection on the step length:
//!
//! - elastic (u_p fixed): f = K_d u + k₁ (u − u_p), k₁ = K_u − K_d; it
//!   yields when |k₁ (u − u_p)| reaches Q_d;
//! - yielding in direction s = ±1: f = K_d u + s Q_d, u_p = u − s Q_d/k₁;
//!   it unloads when the velocity s·u̇ falls through zero.
//!
//! Steps never cross the `breaks` (the record's sample times, where a_g
//! has a kink), so the Runge–Kutta error estimate stays honest.

/// The bearing and mass.
#[derive(Clone, Copy, Debug)]
pub struct Oscillator {
    /// Mass (kg).
    pub mass: f64,
    /// K_u (N/m).
    pub ku: f64,
    /// K_d (N/m).
    pub kd: f64,
    /// Q_d (N).
    pub qd: f64,
}

/// The reference's results.
#[derive(Clone, Debug)]
pub struct Reference {
    /// max |u| (m).
    pub peak_deformation: f64,
    /// max |f| (N).
    pub peak_force: f64,
    /// Plastic work Q_d Σ|Δu_p| up to the end (J).
    pub dissipated: f64,
    /// (t, u) at the requested output times.
    pub samples: Vec<(f64, f64)>,
    /// Number of yield and unloading events.
    pub events: usize,
}

#[derive(Clone, Copy, PartialEq)]
enum Regime {
    Elastic { up: f64 },
    Yielding { s: f64 },
}

impl Oscillator {
    fn force(&self, u: f64, r: Regime) -> f64 {
        match r {
            Regime::Elastic { up } => self.kd * u + (self.ku - self.kd) * (u - up),
            Regime::Yielding { s } => self.kd * u + s * self.qd,
        }
    }

    fn rhs(&self, t: f64, y: [f64; 2], r: Regime, ag: &dyn Fn(f64) -> f64) -> [f64; 2] {
        [y[1], -self.force(y[0], r) / self.mass - ag(t)]
    }

    /// One Dormand–Prince step: (5th-order solution, error estimate).
    fn dp_step(
        &self,
        t: f64,
        y: [f64; 2],
        h: f64,
        r: Regime,
        ag: &dyn Fn(f64) -> f64,
    ) -> ([f64; 2], f64) {
        const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
        const A: [[f64; 6]; 7] = [
            [0.0; 6],
            [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
            [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
            [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
            [
                19372.0 / 6561.0,
                -25360.0 / 2187.0,
                64448.0 / 6561.0,
                -212.0 / 729.0,
                0.0,
                0.0,
            ],
            [
                9017.0 / 3168.0,
                -355.0 / 33.0,
                46732.0 / 5247.0,
                49.0 / 176.0,
                -5103.0 / 18656.0,
                0.0,
            ],
            [
                35.0 / 384.0,
                0.0,
                500.0 / 1113.0,
                125.0 / 192.0,
                -2187.0 / 6784.0,
                11.0 / 84.0,
            ],
        ];
        const B5: [f64; 7] = [
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
            0.0,
        ];
        const B4: [f64; 7] = [
            5179.0 / 57600.0,
            0.0,
            7571.0 / 16695.0,
            393.0 / 640.0,
            -92097.0 / 339200.0,
            187.0 / 2100.0,
            1.0 / 40.0,
        ];
        let mut k = [[0.0; 2]; 7];
        for i in 0..7 {
            let mut yi = y;
            for (j, kj) in k.iter().enumerate().take(i) {
                for c in 0..2 {
                    yi[c] += h * A[i][j] * kj[c];
                }
            }
            k[i] = self.rhs(t + C[i] * h, yi, r, ag);
        }
        let mut y5 = y;
        let mut err = 0.0f64;
        for c in 0..2 {
            let (mut s5, mut s4) = (0.0, 0.0);
            for i in 0..7 {
                s5 += B5[i] * k[i][c];
                s4 += B4[i] * k[i][c];
            }
            y5[c] += h * s5;
            let scale = [1e-12, 1e-11][c] + 1e-10 * y5[c].abs();
            err = err.max((h * (s5 - s4)).abs() / scale);
        }
        (y5, err)
    }

    /// The event function of a regime (a sign change ends it).
    fn event(&self, y: [f64; 2], r: Regime) -> f64 {
        match r {
            Regime::Elastic { up } => self.qd - ((self.ku - self.kd) * (y[0] - up)).abs(),
            Regime::Yielding { s } => s * y[1],
        }
    }

    /// Integrate to `t_end` from static equilibrium under the ground
    /// acceleration at t = 0 (as vbcv starts a run, docs/DESIGN.md §5),
    /// sampling u at `outputs` (sorted).
    pub fn integrate(
        &self,
        ag: &dyn Fn(f64) -> f64,
        t_end: f64,
        breaks: &[f64],
        outputs: &[f64],
    ) -> Reference {
        let k1 = self.ku - self.kd;
        let u0 = -self.mass * ag(0.0) / self.ku;
        assert!((k1 * u0).abs() < self.qd, "the start must be elastic");
        let (mut t, mut y) = (0.0, [u0, 0.0]);
        let mut r = Regime::Elastic { up: 0.0 };
        let mut h: f64 = 1e-4;
        let mut out = Reference {
            peak_deformation: 0.0,
            peak_force: 0.0,
            dissipated: 0.0,
            samples: Vec::with_capacity(outputs.len()),
            events: 0,
        };
        let mut next_out = 0;
        let mut next_break = 0;
        let up_of = |y: [f64; 2], r: Regime| match r {
            Regime::Elastic { up } => up,
            Regime::Yielding { s } => y[0] - s * self.qd / k1,
        };
        while t < t_end - 1e-15 {
            while next_break < breaks.len() && breaks[next_break] <= t + 1e-14 {
                next_break += 1;
            }
            let mut limit = t_end;
            if next_break < breaks.len() {
                limit = limit.min(breaks[next_break]);
            }
            if next_out < outputs.len() {
                limit = limit.min(outputs[next_out]);
            }
            let hh = h.min(limit - t);
            let (yn, err) = self.dp_step(t, y, hh, r, ag);
            if err > 1.0 {
                h = hh * (0.9 * err.powf(-0.2)).max(0.2);
                continue;
            }
            let (mut tn, mut yn) = (t + hh, yn);
            let mut switched = false;
            if self.event(yn, r) < 0.0 && self.event(y, r) >= 0.0 {
                // Locate the switch: bisection on the step length.
                let (mut lo, mut hi) = (0.0, hh);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    let (ym, _) = self.dp_step(t, y, mid, r, ag);
                    if self.event(ym, r) < 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                let (ye, _) = self.dp_step(t, y, hi, r, ag);
                tn = t + hi;
                yn = ye;
                switched = true;
            }
            let up_before = up_of(y, r);
            let up_after = up_of(yn, r);
            out.dissipated += self.qd * (up_after - up_before).abs();
            t = tn;
            y = yn;
            if switched {
                out.events += 1;
                r = match r {
                    Regime::Elastic { up } => {
                        let s = ((y[0] - up) * k1).signum();
                        Regime::Yielding { s }
                    }
                    Regime::Yielding { s } => Regime::Elastic {
                        up: y[0] - s * self.qd / k1,
                    },
                };
            }
            out.peak_deformation = out.peak_deformation.max(y[0].abs());
            out.peak_force = out.peak_force.max(self.force(y[0], r).abs());
            while next_out < outputs.len() && outputs[next_out] <= t + 1e-12 {
                out.samples.push((t, y[0]));
                next_out += 1;
            }
            if !switched {
                h = hh * (0.9 * err.max(1e-10).powf(-0.2)).min(5.0);
            }
        }
        out
    }
}
