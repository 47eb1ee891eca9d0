//! Wheelset hunting (paper Sec. 2.3, Eq. 4; docs/DESIGN.md §4).
//!
//! Each wheelset carries a lateral hunting displacement
//! `z_h(x) = A_h sin(2π x / L_h + φ_h)` (Eq. 4, the `u_h` of Eq. 3) with
//! `A_h ~ U(2.5, 12.5) mm`, `φ_h ~ U(0, 2π)` and `L_h ~ U(L_w, L_t)`, where
//! `L_w = 2π √(b r₀ / λ)` is Klingel's kinematic wavelength of a free wheelset
//! and `L_t = L_w √(1 + (a/b)²)` the wavelength of a wheelset constrained in a
//! rigid bogie (b: half the lateral distance between the wheel–rail contact
//! points, r₀: wheel rolling radius, λ: effective conicity, a: half the bogie
//! wheelbase).
//!
//! # Default geometry (docs/DESIGN.md §3.2)
//!
//! Wheel radius `r₀ = 0.42 m`, effective conicity `λ = 0.05`, gauge 1.435 m,
//! bogie wheelbase 2.0 m so `a = 1.0 m`. The gauge is measured between the
//! inner faces of the rail heads (14–16 mm below the top); the wheels touch
//! the rails near the middle of the heads, so the lateral distance between the
//! two nominal contact points of a standard-gauge wheelset is about 1.493 m
//! (the value commonly used in vehicle-dynamics practice for 1435 mm gauge
//! and 60 kg/m rail: ≈ 29 mm outside each gauge line), hence `b = 0.7465 m`
//! ([`DEFAULT_HALF_CONTACT_DISTANCE_M`]). With these values
//! `L_w = 2π √(0.7465 · 0.42 / 0.05) = 2π √6.2706 = 15.734 m` and
//! `L_t = L_w √(1 + (1/0.7465)²) = 26.302 m`.

use rand::RngExt;

use super::seeding::{Purpose, SampleKey};

/// Default wheel rolling radius r₀, m (docs/DESIGN.md §3.2).
pub const DEFAULT_WHEEL_RADIUS_M: f64 = 0.42;
/// Default effective conicity λ, dimensionless (docs/DESIGN.md §3.2).
pub const DEFAULT_CONICITY: f64 = 0.05;
/// Default half distance b between the two wheel–rail contact points of a
/// wheelset, m: 1.493 m / 2 for the 1.435 m gauge (module documentation).
pub const DEFAULT_HALF_CONTACT_DISTANCE_M: f64 = 0.7465;
/// Default half bogie wheelbase a, m (wheelbase 2.0 m, docs/DESIGN.md §3.2).
pub const DEFAULT_HALF_WHEELBASE_M: f64 = 1.0;

/// Klingel's kinematic wavelength of a free wheelset,
/// `L_w = 2π √(b r₀ / λ)`, m (the `L_w` of the paper's Eq. 4).
/// `half_contact_distance_b` (b) and `wheel_radius_r0` (r₀) in m, `conicity`
/// (λ) dimensionless. Returns NaN or ∞ for non-positive inputs; use
/// [`draw_hunting`] (which validates) to turn it into a draw.
pub fn klingel_wavelength(
    half_contact_distance_b: f64,
    wheel_radius_r0: f64,
    conicity: f64,
) -> f64 {
    std::f64::consts::TAU * (half_contact_distance_b * wheel_radius_r0 / conicity).sqrt()
}

/// Kinematic hunting wavelength of a wheelset held in a rigid bogie,
/// `L_t = L_w √(1 + (a/b)²)`, m (the `L_t` of the paper's Eq. 4). `l_w` is
/// [`klingel_wavelength`] (m), `half_contact_distance_b` (b) and
/// `half_wheelbase_a` (a) in m.
pub fn bogie_hunting_wavelength(
    l_w: f64,
    half_contact_distance_b: f64,
    half_wheelbase_a: f64,
) -> f64 {
    let r = half_wheelbase_a / half_contact_distance_b;
    l_w * (1.0 + r * r).sqrt()
}

/// The wheelset whose draw drives wheelset `wheelset` (global index over the
/// container vehicles, four per vehicle, two per bogie, leading first): the
/// two wheelsets of a bogie (indices 2b and 2b + 1) both follow the leading
/// one's draw, each on the same path `z_h(x)` (Eq. 4) at its own position,
/// so the bogie yaws through the path instead of having its wheelsets
/// pushed apart by independent phases, which the primary suspension would
/// resist with forces no real bogie sees. The trailing wheelset's own
/// stream `Purpose::Hunting(2b + 1)` is still drawn (so that the streams
/// keep their indices) but never acts.
pub fn acting_draw(wheelset: usize) -> usize {
    wheelset - wheelset % 2
}

/// Parameters of the wheelset hunting of Eq. (4).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HuntingParams {
    /// Range `[A_min, A_max]` of the uniformly distributed hunting amplitude
    /// `A_h`, mm; default `[2.5, 12.5]` (paper Sec. 2.3: between the measured
    /// value and the wheel–rail clearance).
    pub amplitude_mm: [f64; 2],
    /// Whether hunting acts; default `true`. When `false`, [`draw_hunting`]
    /// still draws (and validates) but returns amplitude 0.
    pub enabled: bool,
}

impl Default for HuntingParams {
    fn default() -> Self {
        Self {
            amplitude_mm: [2.5, 12.5],
            enabled: true,
        }
    }
}

/// One wheelset's hunting motion, Eq. (4).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HuntingDraw {
    /// Amplitude `A_h`, m.
    pub amplitude: f64,
    /// Initial phase `φ_h`, rad, in [0, 2π).
    pub phase: f64,
    /// Wavelength `L_h`, m.
    pub wavelength: f64,
}

impl HuntingDraw {
    /// Lateral hunting displacement `z_h(x) = A_h sin(2π x / L_h + φ_h)` (Eq. 4),
    /// m, at the wheelset's travelled distance `x` (m; `x = V t` for a constant
    /// speed V).
    pub fn lateral_displacement(&self, x: f64) -> f64 {
        self.amplitude * (std::f64::consts::TAU * x / self.wavelength + self.phase).sin()
    }
}

/// Errors of the hunting parameters.
#[derive(Debug, thiserror::Error)]
pub enum HuntingError {
    /// A parameter is out of range.
    #[error("hunting: {name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value (in the parameter's own unit).
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
}

/// Draws the hunting of wheelset `wheelset_index` (global number over all
/// vehicles) for sample `key` (Eq. 4): `A_h ~ U(A_min, A_max)` (mm, returned
/// in m), `φ_h ~ U(0, 2π)`, `L_h ~ U(l_w, l_t)` (m), drawn in that order as
/// `lo + u (hi − lo)` with `u ~ U[0, 1)` from the stream
/// `key.stream(Purpose::Hunting(wheelset_index))`. Refuses negative,
/// non-finite or reversed amplitude ranges and wavelengths that are not
/// positive, finite, with `l_w ≤ l_t`.
pub fn draw_hunting(
    params: &HuntingParams,
    l_w: f64,
    l_t: f64,
    key: &SampleKey,
    wheelset_index: u32,
) -> Result<HuntingDraw, HuntingError> {
    let bad = |name, value, reason| {
        Err(HuntingError::InvalidParameter {
            name,
            value,
            reason,
        })
    };
    let [a_min, a_max] = params.amplitude_mm;
    for (name, v) in [("amplitude_mm[0]", a_min), ("amplitude_mm[1]", a_max)] {
        if !(v >= 0.0 && v.is_finite()) {
            return bad(name, v, "must be non-negative and finite (mm)");
        }
    }
    if a_min > a_max {
        return bad("amplitude_mm[0]", a_min, "must not exceed amplitude_mm[1]");
    }
    for (name, v) in [("L_w", l_w), ("L_t", l_t)] {
        if !(v > 0.0 && v.is_finite()) {
            return bad(
                name,
                v,
                "hunting wavelength must be positive and finite (m)",
            );
        }
    }
    if l_w > l_t {
        return bad("L_w", l_w, "must not exceed L_t");
    }
    let mut rng = key.stream(Purpose::Hunting(wheelset_index));
    let ua: f64 = rng.random();
    let up: f64 = rng.random();
    let ul: f64 = rng.random();
    let amplitude_mm = a_min + ua * (a_max - a_min);
    Ok(HuntingDraw {
        amplitude: if params.enabled {
            amplitude_mm * 1e-3
        } else {
            0.0
        },
        phase: std::f64::consts::TAU * up,
        wavelength: l_w + ul * (l_t - l_w),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn klingel_wavelengths_by_hand() {
        // b r0 / λ = 0.7465 · 0.42 / 0.05 = 6.2706, √6.2706 = 2.504116611,
        // L_w = 2π · 2.504116611 = 15.7338286958 m.
        // (a/b)² = (1/0.7465)² = 1.794487245, √2.794487245 = 1.671671991,
        // L_t = 15.7338286958 · 1.671671991 = 26.3018007418 m.
        let lw = klingel_wavelength(
            DEFAULT_HALF_CONTACT_DISTANCE_M,
            DEFAULT_WHEEL_RADIUS_M,
            DEFAULT_CONICITY,
        );
        assert!((lw - 15.733_828_695_8).abs() < 1e-9, "{lw}");
        let lt = bogie_hunting_wavelength(
            lw,
            DEFAULT_HALF_CONTACT_DISTANCE_M,
            DEFAULT_HALF_WHEELBASE_M,
        );
        assert!((lt - 26.301_800_741_8).abs() < 1e-9, "{lt}");
    }

    /// Kolmogorov–Smirnov statistic `D = sup |F_n − F|` of `xs` against the
    /// CDF `cdf`.
    fn ks(mut xs: Vec<f64>, cdf: impl Fn(f64) -> f64) -> f64 {
        xs.sort_by(f64::total_cmp);
        let n = xs.len() as f64;
        xs.iter()
            .enumerate()
            .map(|(i, &x)| {
                let f = cdf(x);
                (f - i as f64 / n).max((i + 1) as f64 / n - f)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn draws_are_uniform() {
        let p = HuntingParams::default();
        let (lw, lt) = (15.733_828_696, 26.301_800_742);
        let n = 2000;
        let key = SampleKey::single(99, 4);
        let draws: Vec<HuntingDraw> = (0..n)
            .map(|i| draw_hunting(&p, lw, lt, &key, i).expect("draw"))
            .collect();
        let crit = 1.36 / (n as f64).sqrt(); // 5 % level: 0.0304
        let uniform = |lo: f64, hi: f64| move |x: f64| ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
        let da = ks(
            draws.iter().map(|d| d.amplitude).collect(),
            uniform(2.5e-3, 12.5e-3),
        );
        let dp = ks(
            draws.iter().map(|d| d.phase).collect(),
            uniform(0.0, std::f64::consts::TAU),
        );
        let dl = ks(
            draws.iter().map(|d| d.wavelength).collect(),
            uniform(lw, lt),
        );
        eprintln!("KS D: amplitude {da:.4}, phase {dp:.4}, wavelength {dl:.4} (crit {crit:.4})");
        for d in [da, dp, dl] {
            assert!(d < crit, "D = {d}");
        }
        // Over sample indices for one wheelset, too.
        let by_sample: Vec<f64> = (0..n as u64)
            .map(|s| {
                draw_hunting(&p, lw, lt, &SampleKey::single(99, s), 3)
                    .expect("draw")
                    .phase
            })
            .collect();
        let d = ks(by_sample, uniform(0.0, std::f64::consts::TAU));
        assert!(d < crit, "D over samples = {d}");
        // A sanity check of the KS statistic itself: a shifted sample fails.
        let shifted: Vec<f64> = draws.iter().map(|d| d.amplitude + 1e-3).collect();
        assert!(ks(shifted, uniform(2.5e-3, 12.5e-3)) > 0.09);
        // Ranges.
        for d in &draws {
            assert!((2.5e-3..12.5e-3).contains(&d.amplitude));
            assert!((0.0..std::f64::consts::TAU).contains(&d.phase));
            assert!((lw..lt).contains(&d.wavelength));
        }
    }

    #[test]
    fn displacement_reproducibility_and_validation() {
        let d = HuntingDraw {
            amplitude: 0.01,
            phase: 0.5,
            wavelength: 20.0,
        };
        // x = 5 m: 0.01 sin(π/2 + 0.5) = 0.01 cos 0.5 = 0.008775826.
        assert!((d.lateral_displacement(5.0) - 0.008_775_825_6).abs() < 1e-10);
        let p = HuntingParams::default();
        let key = SampleKey::single(1, 2);
        let a = draw_hunting(&p, 15.0, 26.0, &key, 5).expect("a");
        let b = draw_hunting(&p, 15.0, 26.0, &key, 5).expect("b");
        assert_eq!(a, b);
        assert_ne!(a, draw_hunting(&p, 15.0, 26.0, &key, 6).expect("c"));
        let off = HuntingParams {
            enabled: false,
            ..p
        };
        let z = draw_hunting(&off, 15.0, 26.0, &key, 5).expect("off");
        assert_eq!(z.amplitude, 0.0);
        assert_eq!(z.phase, a.phase);
        for bad in [
            [-1.0, 2.0],
            [3.0, 2.0],
            [f64::NAN, 2.0],
            [1.0, f64::INFINITY],
        ] {
            let q = HuntingParams {
                amplitude_mm: bad,
                ..p
            };
            assert!(draw_hunting(&q, 15.0, 26.0, &key, 0).is_err());
        }
        assert!(draw_hunting(&p, 27.0, 26.0, &key, 0).is_err());
        assert!(draw_hunting(&p, 0.0, 26.0, &key, 0).is_err());
        assert!(draw_hunting(&p, 15.0, f64::NAN, &key, 0).is_err());
    }
}
