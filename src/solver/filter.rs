//! A streaming low-pass filter for the recorded deck accelerations
//! (docs/DESIGN.md §6): a fourth-order Butterworth filter by the bilinear
//! transform, as two biquad sections in transposed direct form II.
//!
//! Why a filter on top of the modal band: EN 1990 A2.4.4.2.1(4)P counts
//! "frequencies (including associated mode shapes)" up to the band. The
//! modes within the band respond to every frequency of the forces on them;
//! above their own frequencies the response is mass-controlled, so the
//! wheelsets' contact resonance (about 150–170 Hz on the act-truss) passes
//! straight into the banded acceleration. That content lies outside the
//! code's frequencies, and it depends on the modes above the cut-off,
//! which set the rail's local flexibility at the wheel.

use std::f64::consts::PI;

/// The Q factors of the two second-order sections of a fourth-order
/// Butterworth filter: 1 / (2 cos(π/8)) and 1 / (2 cos(3π/8)).
const BUTTERWORTH4_Q: [f64; 2] = [0.541_196_100_146_197, 1.306_562_964_876_376_6];

/// One second-order low-pass section (transposed direct form II).
#[derive(Clone, Copy, Debug)]
struct Biquad {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    s1: f64,
    s2: f64,
}

impl Biquad {
    /// The low-pass section of quality `q` with the prewarped corner
    /// `kk` = tan(π f_c Δt).
    fn low_pass(kk: f64, q: f64) -> Self {
        let norm = 1.0 / (1.0 + kk / q + kk * kk);
        let b0 = kk * kk * norm;
        Self {
            b0,
            b1: 2.0 * b0,
            b2: b0,
            a1: 2.0 * (kk * kk - 1.0) * norm,
            a2: (1.0 - kk / q + kk * kk) * norm,
            s1: 0.0,
            s2: 0.0,
        }
    }

    /// The state of a section that has seen the constant `x` for ever
    /// (its DC gain is 1, so it outputs `x`).
    fn settle(&mut self, x: f64) {
        self.s2 = (self.b2 - self.a2) * x;
        self.s1 = (self.b1 - self.a1) * x + self.s2;
    }

    #[inline(always)]
    fn next(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.s1;
        self.s1 = self.b1 * x - self.a1 * y + self.s2;
        self.s2 = self.b2 * x - self.a2 * y;
        y
    }
}

/// A fourth-order Butterworth low-pass filter of one sampled signal.
#[derive(Clone, Copy, Debug)]
pub struct Butterworth4 {
    sections: [Biquad; 2],
    started: bool,
}

impl Butterworth4 {
    /// The filter with corner `corner_hz` for samples `dt` apart, or None
    /// when the corner is not below 0.45 × the Nyquist frequency 1/(2Δt)
    /// (the sampled signal then has nothing above the corner to remove).
    pub fn new(corner_hz: f64, dt: f64) -> Option<Self> {
        let nyquist = 0.5 / dt;
        if !(corner_hz > 0.0 && corner_hz < 0.45 * nyquist) {
            return None;
        }
        let kk = (PI * corner_hz * dt).tan();
        Some(Self {
            sections: BUTTERWORTH4_Q.map(|q| Biquad::low_pass(kk, q)),
            started: false,
        })
    }

    /// The next filtered sample. The first sample settles the filter as if
    /// the signal had held that value before (no start-up transient).
    #[inline(always)]
    pub fn next(&mut self, x: f64) -> f64 {
        if !self.started {
            self.started = true;
            for s in &mut self.sections {
                s.settle(x);
            }
        }
        let y = self.sections[0].next(x);
        self.sections[1].next(y)
    }

    /// The filter's gain at `f_hz` for samples `dt` apart, with its corner
    /// `corner_hz`: 1 / √(1 + (tan(π f Δt) / tan(π f_c Δt))⁸), the analogue
    /// Butterworth magnitude on the bilinear transform's warped axis.
    pub fn gain(f_hz: f64, corner_hz: f64, dt: f64) -> f64 {
        let r = (PI * f_hz * dt).tan() / (PI * corner_hz * dt).tan();
        1.0 / (1.0 + r.powi(8)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The steady amplitude of the filtered sine of frequency `f`: a
    /// least-squares fit of a sin + b cos over the last 20 periods.
    fn measured_gain(f: f64, corner: f64, dt: f64) -> f64 {
        let mut flt = Butterworth4::new(corner, dt).expect("filter");
        let w = 2.0 * PI * f;
        let n = (40.0 / (f * dt)).ceil() as usize + (2.0 / dt) as usize;
        let start = n - (20.0 / (f * dt)).ceil() as usize;
        let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let t = i as f64 * dt;
            let y = flt.next((w * t).sin());
            if i >= start {
                let (s, c) = (w * t).sin_cos();
                ss += s * s;
                sc += s * c;
                cc += c * c;
                ys += y * s;
                yc += y * c;
            }
        }
        let det = ss * cc - sc * sc;
        let a = (ys * cc - yc * sc) / det;
        let b = (yc * ss - ys * sc) / det;
        a.hypot(b)
    }

    #[test]
    fn butterworth_gain_is_the_warped_analogue_magnitude() {
        let (corner, dt) = (60.0, 1e-3);
        for f in [5.0, 20.0, 30.0, 45.0, 60.0, 90.0, 160.0] {
            let m = measured_gain(f, corner, dt);
            let g = Butterworth4::gain(f, corner, dt);
            assert!(
                (m - g).abs() < 1e-6 * g.max(1e-2),
                "f = {f}: gain {m} against {g}"
            );
        }
        // What the band needs: flat to 0.25 % at half the corner, the
        // wheelsets' contact resonance taken out.
        assert!((1.0 - Butterworth4::gain(30.0, 60.0, 1e-3)) < 2.5e-3);
        assert!(Butterworth4::gain(160.0, 60.0, 1e-3) < 0.02);
        assert!((Butterworth4::gain(60.0, 60.0, 1e-3) - 0.5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn butterworth_starts_settled_and_passes_a_constant() {
        let mut flt = Butterworth4::new(60.0, 2e-3).expect("filter");
        for _ in 0..100 {
            let y = flt.next(0.75);
            assert!((y - 0.75).abs() < 1e-14, "{y}");
        }
    }

    #[test]
    fn butterworth_refuses_a_corner_near_nyquist() {
        assert!(Butterworth4::new(120.0, 2e-3).is_none());
        assert!(Butterworth4::new(0.0, 2e-3).is_none());
        assert!(Butterworth4::new(100.0, 2e-3).is_some());
    }
}
