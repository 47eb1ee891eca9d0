//! Track irregularity (paper Sec. 3.1, Eq. 13, Table 1; docs/DESIGN.md §4).
//!
//! * [`Eq13Coefficients`] and [`CHINA_60KG_SEAMLESS`]: the rational PSD of
//!   Eq. (13), `S(f) = A (f² + B f + C) / (f⁴ + D f³ + E f² + F f + G)`, with
//!   `S` in mm²/(1/m) and the spatial frequency `f` in 1/m, and the four rows
//!   of Table 1 (China's 60 kg/m rail, seamless line).
//! * [`validate_band`]: refuses a wavelength band in which a row's PSD is not
//!   positive and finite. Three rows of Table 1 (all but the left vertical) have
//!   a real pole at f ≈ 0.0151–0.0164 1/m and are negative below it.
//! * [`simulate_rail_profiles`]: Shinozuka's spectral representation (random
//!   phases, cosine sum), evaluated with one FFT per profile.
//! * [`read_profile_csv`] and [`sample_analytic_profiles`]: measured and
//!   deterministic (ramp, bump) profiles in the same [`RailProfiles`] form.
//!
//! All output profiles are in **metres**; Eq. (13) and the CSV columns are in
//! millimetres.
//!
//! # Spectral representation and its scaling
//!
//! Eq. (13) is a one-sided PSD: the variance of the irregularity in a band of
//! spatial frequencies is `σ² = ∫ S(f) df` over the band (f > 0 only). Split the
//! band `[f_lo, f_hi] = [1/λ_max, 1/λ_min]` into `N` cells of width `Δf`
//! (the last one possibly shorter), cell `k` covering `[f_lo + kΔf,
//! min(f_lo + (k+1)Δf, f_hi)]`, and sum one cosine per cell:
//!
//! ```text
//! r(x) = Σ_k a_k cos(2π f_k x + φ_k),   f_k = f_lo + (k + ½) Δf,
//! a_k  = √(2 ∫_cell k S(f) df)  (≈ √(2 S(f_k) Δf)),   φ_k ~ U(0, 2π) independent.
//! ```
//!
//! Each term has mean square `a_k²/2 = ∫_cell S df`, and the terms are
//! uncorrelated, so `E[r²] = Σ_k a_k²/2 = ∫_band S df` exactly. Shinozuka &
//! Deodatis (1991) write the same sum as `√2 Σ √(2 S₂(ω_k) Δω) cos(…)` with a
//! two-sided `S₂(ω)`; since a one-sided density in f satisfies
//! `S(f) Δf = 2 S₂(ω) Δω`, both give the amplitude `√(2 S Δf)`. Putting the
//! one-sided `S` of Eq. (13) into the `√2 · √(2 S Δf)` form would double the
//! variance. The cell integral is done with 4-point Gauss–Legendre, so the
//! variance is right even where `S` varies strongly across a cell. The
//! one-sided density of `r` is `S` on the band and zero outside it.
//!
//! # FFT evaluation
//!
//! On the grid `x_j = x₀ + jΔx` (j = 0…M−1) choose `Δf = 1/(L Δx)` with `L` a
//! power of two. Then `2π f_k x_j = 2π f_k x₀ + jθ + 2πkj/L` with
//! `θ = 2π (f_lo + ½Δf) Δx`, so
//!
//! ```text
//! r_j = Re[ e^{i j θ} Σ_{k<N} c_k e^{+2πi kj/L} ],   c_k = a_k e^{i(φ_k + 2π f_k x₀)},
//! ```
//!
//! one inverse complex FFT of length `L` with the harmonic amplitudes placed in
//! bins `0…N−1` (zero-padded above), then a modulation by `e^{ijθ}`: cost
//! `O(L log L)`. `N ≤ L/2 + 1` because `f_hi` must not exceed the Nyquist
//! frequency `1/(2Δx)` (checked).
//!
//! `L` is the smallest power of two with `L ≥ 4M` (so `1/Δf = LΔx`, the
//! length after which the correlation structure of the harmonic sum repeats,
//! is at least four times the simulated length) and `N ≥ 512` harmonics in
//! the band (so that even a short profile has several independent harmonics
//! per resolvable frequency band and is close to Gaussian). For the default
//! band and `Δx = 0.05 m` over 0–120 m (M = 2401) this is `L = 16384`,
//! `Δf = 1.22e-3 1/m`, `N = 792`. FFT plans are cached per thread.
//!
//! The phases of profile `row` (0…3, order of [`RailProfile`]) of line `line`
//! come from the stream `Purpose::TrackIrregularity(4·line + row)`, drawn in
//! order k = 0, 1, … as `φ_k = 2π u_k`, `u_k ~ U[0, 1)`.

use std::fmt;
use std::path::{Path, PathBuf};

use rand::RngExt;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;

use super::seeding::{Purpose, SampleKey};

/// Coefficients `A … G` of the track-irregularity PSD of the paper's Eq. (13),
/// `S(f) = A (f² + B f + C) / (f⁴ + D f³ + E f² + F f + G)`, with `S` in
/// mm²/(1/m) and `f` in 1/m; the units of each coefficient follow from the
/// power of `f` it goes with.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Eq13Coefficients {
    /// `A` of Eq. (13) (overall level).
    pub a: f64,
    /// `B` of Eq. (13), 1/m.
    pub b: f64,
    /// `C` of Eq. (13), (1/m)².
    pub c: f64,
    /// `D` of Eq. (13), 1/m.
    pub d: f64,
    /// `E` of Eq. (13), (1/m)².
    pub e: f64,
    /// `F` of Eq. (13), (1/m)³.
    pub f: f64,
    /// `G` of Eq. (13), (1/m)⁴.
    pub g: f64,
}

impl Eq13Coefficients {
    /// The numerator `A (f² + B f + C)` of Eq. (13), `f` in 1/m.
    pub fn numerator(&self, f: f64) -> f64 {
        self.a * ((f + self.b) * f + self.c)
    }

    /// The denominator `f⁴ + D f³ + E f² + F f + G` of Eq. (13), `f` in 1/m.
    pub fn denominator(&self, f: f64) -> f64 {
        (((f + self.d) * f + self.e) * f + self.f) * f + self.g
    }

    /// `S(f)` of Eq. (13) in mm²/(1/m), `f` in 1/m (one-sided).
    pub fn psd(&self, f: f64) -> f64 {
        self.numerator(f) / self.denominator(f)
    }

    /// `∫ S(f) df` over `[f_lo, f_hi]` (1/m), in mm²: the variance of the
    /// irregularity in that band (Eq. 13 is one-sided). Composite 4-point
    /// Gauss–Legendre on 2000 log-spaced cells (relative error < 1e-12 for the
    /// rows of Table 1 on a positive band). The caller must make sure the band
    /// holds no pole ([`validate_band`]).
    pub fn integral(&self, f_lo: f64, f_hi: f64) -> f64 {
        if f_hi <= f_lo {
            return 0.0;
        }
        if f_lo > 0.0 {
            let n = 2000;
            let r = (f_hi / f_lo).ln() / n as f64;
            (0..n)
                .map(|i| {
                    let lo = f_lo * (r * i as f64).exp();
                    let hi = if i + 1 == n {
                        f_hi
                    } else {
                        f_lo * (r * (i + 1) as f64).exp()
                    };
                    gauss_legendre_4(|f| self.psd(f), lo, hi)
                })
                .sum()
        } else {
            let n = 2000;
            let h = (f_hi - f_lo) / n as f64;
            (0..n)
                .map(|i| {
                    gauss_legendre_4(
                        |f| self.psd(f),
                        f_lo + i as f64 * h,
                        f_lo + (i + 1) as f64 * h,
                    )
                })
                .sum()
        }
    }

    fn numerator_poly(&self) -> [f64; 3] {
        [self.a * self.c, self.a * self.b, self.a]
    }

    fn denominator_poly(&self) -> [f64; 5] {
        [self.g, self.f, self.e, self.d, 1.0]
    }
}

/// 4-point Gauss–Legendre quadrature of `g` over `[lo, hi]`.
fn gauss_legendre_4(g: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    const X: [f64; 2] = [0.339_981_043_584_856_26, 0.861_136_311_594_052_6];
    const W: [f64; 2] = [0.652_145_154_862_546_1, 0.347_854_845_137_453_85];
    let m = 0.5 * (lo + hi);
    let h = 0.5 * (hi - lo);
    h * (W[0] * (g(m - h * X[0]) + g(m + h * X[0])) + W[1] * (g(m - h * X[1]) + g(m + h * X[1])))
}

/// Table 1 of the paper: Eq. (13) coefficients for China's 60 kg/m rail on a
/// seamless line, in the order of [`RailProfile`]: left vertical, right
/// vertical, left lateral, right lateral. `S` in mm²/(1/m), `f` in 1/m.
///
/// Over the default band (wavelengths 1–30 m) the standard deviations are
/// 1.616, 1.601, 1.431 and 1.302 mm. All rows but the left vertical have
/// `G < 0` and a real pole at f = 0.01513, 0.01506 and 0.01639 1/m (wavelengths
/// 66.1, 66.4 and 61.0 m) below which `S < 0`.
pub const CHINA_60KG_SEAMLESS: [Eq13Coefficients; 4] = [
    // Vertical irregularity of the left rail.
    Eq13Coefficients {
        a: 0.1270,
        b: -2.1531,
        c: 1.5503,
        d: 4.9835,
        e: 1.3891,
        f: -0.0327,
        g: 0.0018,
    },
    // Vertical irregularity of the right rail.
    Eq13Coefficients {
        a: 0.3326,
        b: -1.3757,
        c: 0.5497,
        d: 2.4907,
        e: 0.4057,
        f: 0.0858,
        g: -0.0014,
    },
    // Lateral irregularity of the left rail.
    Eq13Coefficients {
        a: 0.0627,
        b: -1.1840,
        c: 0.6773,
        d: 2.1237,
        e: -0.0847,
        f: 0.034,
        g: -0.0005,
    },
    // Lateral irregularity of the right rail.
    Eq13Coefficients {
        a: 0.1595,
        b: -1.3853,
        c: 0.6671,
        d: 2.3331,
        e: 0.2561,
        f: 0.0928,
        g: -0.0016,
    },
];

/// One of the four irregularity profiles of a line (paper Sec. 3.1). The
/// discriminant order (0…3) is the row order of Table 1 /
/// [`CHINA_60KG_SEAMLESS`], of [`RailProfiles::profiles`] and of the stream
/// index `Purpose::TrackIrregularity(4·line + index)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RailProfile {
    /// Vertical (y) irregularity of the left rail.
    LeftVertical,
    /// Vertical (y) irregularity of the right rail.
    RightVertical,
    /// Lateral (z) irregularity of the left rail.
    LeftLateral,
    /// Lateral (z) irregularity of the right rail.
    RightLateral,
}

impl RailProfile {
    /// All four, in row order.
    pub const ALL: [RailProfile; 4] = [
        RailProfile::LeftVertical,
        RailProfile::RightVertical,
        RailProfile::LeftLateral,
        RailProfile::RightLateral,
    ];

    /// Row index 0…3 (Table 1 order).
    pub fn index(self) -> usize {
        match self {
            RailProfile::LeftVertical => 0,
            RailProfile::RightVertical => 1,
            RailProfile::LeftLateral => 2,
            RailProfile::RightLateral => 3,
        }
    }

    /// Name for messages, e.g. "lateral irregularity of the left rail".
    pub fn name(self) -> &'static str {
        match self {
            RailProfile::LeftVertical => "vertical irregularity of the left rail",
            RailProfile::RightVertical => "vertical irregularity of the right rail",
            RailProfile::LeftLateral => "lateral irregularity of the left rail",
            RailProfile::RightLateral => "lateral irregularity of the right rail",
        }
    }

    /// Column name in the profile CSV ([`read_profile_csv`]), values in mm.
    pub fn csv_column(self) -> &'static str {
        match self {
            RailProfile::LeftVertical => "left_vertical_mm",
            RailProfile::RightVertical => "right_vertical_mm",
            RailProfile::LeftLateral => "left_lateral_mm",
            RailProfile::RightLateral => "right_lateral_mm",
        }
    }
}

impl fmt::Display for RailProfile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Errors of track-irregularity set-up, simulation and input.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    /// The Eq. (13) PSD of `row` is not positive and finite somewhere in the
    /// requested band: `value` (mm²/(1/m)) at `f` (1/m) is the lowest
    /// offending frequency found; `pole` / `zero` are real roots of the
    /// denominator / numerator inside the band, if any (1/m).
    #[error(
        "{row}: S(f) = {value:.4} mm²/(1/m) at f = {f:.4} 1/m (wavelength {wl:.1} m){note}; \
         the Eq. 13 fit of Table 1 holds only above about 0.02 1/m (wavelengths under 50 m) \
         — shorten band_wavelength_m",
        wl = 1.0 / .f,
        note = singularity_note(*.pole, *.zero)
    )]
    PsdNotPositive {
        /// The offending profile (row of Table 1).
        row: RailProfile,
        /// Spatial frequency, 1/m.
        f: f64,
        /// `S(f)`, mm²/(1/m) (non-positive, infinite or NaN).
        value: f64,
        /// A real pole of Eq. (13) inside the band, 1/m.
        pole: Option<f64>,
        /// A real zero of Eq. (13) inside the band, 1/m.
        zero: Option<f64>,
    },
    /// The wavelength band is malformed.
    #[error("band_wavelength_m = [{}, {}] m is invalid: {reason}", .band[0], .band[1])]
    InvalidBand {
        /// `[λ_min, λ_max]`, m.
        band: [f64; 2],
        /// What is wrong.
        reason: &'static str,
    },
    /// A scalar parameter is out of range.
    #[error("{name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Parameter name as in the configuration.
        name: &'static str,
        /// Its value (in the parameter's own unit).
        value: f64,
        /// What is wrong.
        reason: String,
    },
    /// A profile file cannot be read.
    #[error("cannot read profile file {}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A line of a profile CSV is malformed.
    #[error("{}, line {line}: {reason}: `{text}`", .path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The offending text (the line or the field).
        text: String,
        /// What is wrong.
        reason: String,
    },
    /// The header of a profile CSV lacks a required column.
    #[error(
        "{}, line {line}: header lacks the column `{column}` \
         (required: x_m,left_vertical_mm,right_vertical_mm,left_lateral_mm,right_lateral_mm)",
        .path.display()
    )]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// 1-based line number of the header.
        line: usize,
        /// The missing column.
        column: &'static str,
    },
    /// A profile CSV has fewer than two data rows.
    #[error("{}: {rows} data row(s); a profile needs at least 2", .path.display())]
    TooFewRows {
        /// The file.
        path: PathBuf,
        /// Number of data rows found.
        rows: usize,
    },
}

fn singularity_note(pole: Option<f64>, zero: Option<f64>) -> String {
    let mut s = String::new();
    if let Some(p) = pole {
        s += &format!(
            " (Eq. 13 has a pole at f = {p:.5} 1/m, wavelength {:.1} m, inside the band)",
            1.0 / p
        );
    }
    if let Some(z) = zero {
        s += &format!(
            " (Eq. 13 has a zero at f = {z:.5} 1/m, wavelength {:.1} m, inside the band)",
            1.0 / z
        );
    }
    s
}

/// Evaluates an ascending-coefficient polynomial.
fn poly_eval(p: &[f64], x: f64) -> f64 {
    p.iter().rev().fold(0.0, |acc, &c| acc * x + c)
}

/// Real roots of the polynomial `p` (ascending coefficients) in `[lo, hi]`,
/// sorted. Exact up to bisection precision, also for close root pairs: the
/// critical points (roots of `p'`, found recursively) split the interval
/// into monotone pieces, each holding at most one root.
fn real_roots_in(p: &[f64], lo: f64, hi: f64) -> Vec<f64> {
    let mut deg = p.len();
    while deg > 0 && p[deg - 1] == 0.0 {
        deg -= 1;
    }
    let p = &p[..deg];
    match deg {
        0 | 1 => return Vec::new(),
        2 => {
            let r = -p[0] / p[1];
            return if r >= lo && r <= hi {
                vec![r]
            } else {
                Vec::new()
            };
        }
        _ => {}
    }
    let dp: Vec<f64> = (1..deg).map(|i| i as f64 * p[i]).collect();
    let mut knots = vec![lo];
    knots.extend(real_roots_in(&dp, lo, hi));
    knots.push(hi);
    let mut roots: Vec<f64> = Vec::new();
    let push = |r: f64, roots: &mut Vec<f64>| {
        if roots.last().is_none_or(|&l| r > l) {
            roots.push(r);
        }
    };
    for w in knots.windows(2) {
        let (mut u, mut v) = (w[0], w[1]);
        let (mut pu, pv) = (poly_eval(p, u), poly_eval(p, v));
        if pu == 0.0 {
            push(u, &mut roots);
            continue;
        }
        if pv == 0.0 {
            push(v, &mut roots);
            continue;
        }
        if (pu > 0.0) == (pv > 0.0) {
            continue;
        }
        for _ in 0..200 {
            let m = 0.5 * (u + v);
            if m <= u || m >= v {
                break;
            }
            let pm = poly_eval(p, m);
            if pm == 0.0 {
                u = m;
                v = m;
                break;
            }
            if (pm > 0.0) == (pu > 0.0) {
                u = m;
                pu = pm;
            } else {
                v = m;
            }
        }
        push(0.5 * (u + v), &mut roots);
    }
    roots
}

/// Checks the wavelength band `band_wavelength_m = [λ_min, λ_max]` (m) against
/// each row of `spectrum` (Eq. 13, rows in [`RailProfile`] order): every
/// row's `S(f)` must be positive and finite on `[1/λ_max, 1/λ_min]` (1/m).
///
/// Two checks per row: (1) the real roots of the numerator (quadratic) and of
/// the denominator (quartic) inside the band are located exactly (monotone
/// bracketing between critical points, then bisection), so a pole or a zero
/// cannot slip between grid points; (2) `S` is evaluated on 4096
/// log-spaced frequencies including both ends. The lowest-frequency
/// non-positive or non-finite value is reported with the row name, the
/// frequency, the wavelength and the pole/zero ([`TrackError::PsdNotPositive`]).
/// Also refuses `λ_min ≥ λ_max`, non-positive and non-finite wavelengths
/// ([`TrackError::InvalidBand`]).
pub fn validate_band(
    spectrum: &[Eq13Coefficients; 4],
    band_wavelength_m: [f64; 2],
) -> Result<(), TrackError> {
    let [l_min, l_max] = band_wavelength_m;
    let bad = |reason| {
        Err(TrackError::InvalidBand {
            band: band_wavelength_m,
            reason,
        })
    };
    if !l_min.is_finite() || !l_max.is_finite() {
        return bad("wavelengths must be finite");
    }
    if l_min <= 0.0 || l_max <= 0.0 {
        return bad("wavelengths must be positive");
    }
    if l_min >= l_max {
        return bad("the shortest wavelength must be below the longest");
    }
    let (f_lo, f_hi) = (1.0 / l_max, 1.0 / l_min);
    const GRID: usize = 4096;
    let q = ((f_hi / f_lo).ln() / (GRID - 1) as f64).exp();
    let mut grid = Vec::with_capacity(GRID);
    let mut f = f_lo;
    for _ in 0..GRID - 1 {
        grid.push(f);
        f *= q;
    }
    grid.push(f_hi);
    for (row, c) in RailProfile::ALL.iter().zip(spectrum) {
        let pole = real_roots_in(&c.denominator_poly(), f_lo, f_hi)
            .first()
            .copied();
        let zero = real_roots_in(&c.numerator_poly(), f_lo, f_hi)
            .first()
            .copied();
        let mut offending = None;
        for &f in &grid {
            let s = c.psd(f);
            if !(s > 0.0 && s.is_finite()) {
                offending = Some((f, s));
                break;
            }
        }
        if offending.is_none() {
            // A pole or zero not seen on the grid (a pole–zero pair or a
            // touching root): report the value beside it.
            if let Some(r) = pole.or(zero) {
                let below = c.psd(r * (1.0 - 1e-9));
                let above = c.psd(r * (1.0 + 1e-9));
                let s = if !(below > 0.0 && below.is_finite()) {
                    below
                } else if !(above > 0.0 && above.is_finite()) {
                    above
                } else {
                    c.psd(r)
                };
                offending = Some((r, s));
            }
        }
        if let Some((f, value)) = offending {
            return Err(TrackError::PsdNotPositive {
                row: *row,
                f,
                value,
                pole,
                zero,
            });
        }
    }
    Ok(())
}

/// Parameters of the random track irregularity (paper Sec. 3.1).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IrregularityParams {
    /// Wavelength band `[λ_min, λ_max]` simulated, m; default `[1.0, 30.0]`
    /// (spatial frequencies 1/30…1 1/m). Must pass [`validate_band`] and
    /// `λ_min ≥ 2 dx` (Nyquist).
    pub band_wavelength_m: [f64; 2],
    /// Sampling interval of the profiles along the track, m; default 0.05.
    pub dx: f64,
    /// Dimensionless factor multiplying all amplitudes (the standard deviation
    /// scales by it, the PSD by its square); default 1.0 (Table 1 as is), 0
    /// gives a smooth track.
    pub scale: f64,
}

impl Default for IrregularityParams {
    fn default() -> Self {
        Self {
            band_wavelength_m: [1.0, 30.0],
            dx: 0.05,
            scale: 1.0,
        }
    }
}

/// The four irregularity profiles of one line, sampled at `x₀ + jΔx`
/// (paper Sec. 3.1; the `u_s` of Eq. 3). Profiles are in **metres**, in
/// [`RailProfile`] order; all four have the same length.
#[derive(Clone, Debug, PartialEq)]
pub struct RailProfiles {
    /// Position of the first sample along the track, m.
    pub x0: f64,
    /// Sampling interval, m.
    pub dx: f64,
    /// Profile values, m: left vertical, right vertical, left lateral, right
    /// lateral.
    pub profiles: [Vec<f64>; 4],
}

impl RailProfiles {
    /// Number of samples per profile.
    pub fn len(&self) -> usize {
        self.profiles[0].len()
    }

    /// Whether the profiles hold no sample.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Position of the last sample, m.
    pub fn x_end(&self) -> f64 {
        self.x0 + self.len().saturating_sub(1) as f64 * self.dx
    }

    /// The irregularity `which` at position `x` (m), in m, by linear
    /// interpolation between samples. Outside `[x0, x_end]` the end values are
    /// held (clamped), so a profile never jumps at its ends (a simulated one is
    /// generated with a margin, a ramp keeps its final height, a bump is zero
    /// at both ends). Empty profiles give 0.
    pub fn value(&self, which: RailProfile, x: f64) -> f64 {
        let p = &self.profiles[which.index()];
        match p.len() {
            0 => return 0.0,
            1 => return p[0],
            _ => {}
        }
        let t = (x - self.x0) / self.dx;
        if t.is_nan() || t <= 0.0 {
            return p[0];
        }
        let last = p.len() - 1;
        if t >= last as f64 {
            return p[last];
        }
        let j = (t.floor() as usize).min(last - 1);
        let w = t - j as f64;
        p[j] + w * (p[j + 1] - p[j])
    }

    /// The irregularity `which` at `x` (m), in m, by Catmull–Rom cubic
    /// interpolation between samples: exact at the samples and C¹, for a
    /// band-limited (simulated) profile. Linear interpolation puts a kink
    /// at every sample, which a wheel meets at v/Δx (240 Hz at 12 m/s for
    /// Δx = 0.05 m, beside the ~200 Hz contact frequency of the elastic
    /// contact, docs/DESIGN.md §3.3); the cubic's kinks are in the second
    /// derivative only. Ends and empty profiles as [`Self::value`].
    pub fn smooth_value(&self, which: RailProfile, x: f64) -> f64 {
        let p = &self.profiles[which.index()];
        if p.len() < 3 {
            return self.value(which, x);
        }
        let t = (x - self.x0) / self.dx;
        let last = p.len() - 1;
        if t.is_nan() || t <= 0.0 {
            return p[0];
        }
        if t >= last as f64 {
            return p[last];
        }
        let j = (t.floor() as usize).min(last - 1);
        let w = t - j as f64;
        let (p0, p1, p2) = (p[j.saturating_sub(1)], p[j], p[j + 1]);
        let p3 = p[(j + 2).min(last)];
        let c1 = 0.5 * (p2 - p0);
        let c2 = p0 - 2.5 * p1 + 2.0 * p2 - 0.5 * p3;
        let c3 = 1.5 * (p1 - p2) + 0.5 * (p3 - p0);
        p1 + w * (c1 + w * (c2 + w * c3))
    }

    /// The four profiles at `x` by [`Self::smooth_value`] (left vertical,
    /// right vertical, left lateral, right lateral), bit for bit, with the
    /// sample index found once when they share their length (as simulated
    /// profiles do).
    pub fn smooth_values(&self, x: f64) -> [f64; 4] {
        let n = self.profiles[0].len();
        if n < 3 || self.profiles.iter().any(|p| p.len() != n) {
            return RailProfile::ALL.map(|which| self.smooth_value(which, x));
        }
        let t = (x - self.x0) / self.dx;
        let last = n - 1;
        if t.is_nan() || t <= 0.0 {
            return self.profiles.each_ref().map(|p| p[0]);
        }
        if t >= last as f64 {
            return self.profiles.each_ref().map(|p| p[last]);
        }
        let j = (t.floor() as usize).min(last - 1);
        let w = t - j as f64;
        let (jm, jp) = (j.saturating_sub(1), (j + 2).min(last));
        self.profiles.each_ref().map(|p| {
            let (p0, p1, p2, p3) = (p[jm], p[j], p[j + 1], p[jp]);
            let c1 = 0.5 * (p2 - p0);
            let c2 = p0 - 2.5 * p1 + 2.0 * p2 - 0.5 * p3;
            let c3 = 1.5 * (p1 - p2) + 0.5 * (p3 - p0);
            p1 + w * (c1 + w * (c2 + w * c3))
        })
    }
}

/// Minimum number of harmonics in the band (see the module documentation).
const MIN_HARMONICS: f64 = 512.0;
/// Minimum ratio of the FFT length (profile period) to the number of samples.
const MIN_PERIOD_RATIO: usize = 4;

/// FFT length `L` for `m` samples at `dx` over `[f_lo, f_hi]` (module docs).
fn fft_length(m: usize, f_lo: f64, f_hi: f64, dx: f64) -> usize {
    let need = (MIN_HARMONICS / ((f_hi - f_lo) * dx)).ceil() as usize;
    (MIN_PERIOD_RATIO * m).max(need).next_power_of_two()
}

thread_local! {
    static PLANNER: std::cell::RefCell<FftPlanner<f64>> = std::cell::RefCell::new(FftPlanner::new());
}
/// Largest number of samples per profile accepted (guards against typos).
const MAX_SAMPLES: usize = 1 << 27;

/// Simulates the four irregularity profiles of line `line` on
/// `[x_start, x_end]` (m) with the PSD of Eq. (13), rows of Table 1
/// ([`CHINA_60KG_SEAMLESS`]), by Shinozuka's spectral representation
/// evaluated with the FFT (module documentation). Output in metres, sampled
/// at `x_start + j·dx` up to the first sample at or beyond `x_end`. Profile
/// `row` uses the stream `key.stream(Purpose::TrackIrregularity(4·line + row))`;
/// the four profiles are independent (paper: weak correlation).
pub fn simulate_rail_profiles(
    params: &IrregularityParams,
    x_start: f64,
    x_end: f64,
    key: &SampleKey,
    line: u32,
) -> Result<RailProfiles, TrackError> {
    simulate_rail_profiles_with(&CHINA_60KG_SEAMLESS, params, x_start, x_end, key, line)
}

/// As [`simulate_rail_profiles`], for any Eq. (13) coefficient set (rows in
/// [`RailProfile`] order, mm²/(1/m)).
pub fn simulate_rail_profiles_with(
    spectrum: &[Eq13Coefficients; 4],
    params: &IrregularityParams,
    x_start: f64,
    x_end: f64,
    key: &SampleKey,
    line: u32,
) -> Result<RailProfiles, TrackError> {
    let dx = params.dx;
    if !(dx > 0.0 && dx.is_finite()) {
        return Err(TrackError::InvalidParameter {
            name: "dx",
            value: dx,
            reason: "the sampling interval must be positive and finite (m)".into(),
        });
    }
    if !(params.scale >= 0.0 && params.scale.is_finite()) {
        return Err(TrackError::InvalidParameter {
            name: "scale",
            value: params.scale,
            reason: "the amplitude scale must be non-negative and finite".into(),
        });
    }
    if !x_start.is_finite() {
        return Err(TrackError::InvalidParameter {
            name: "x_start",
            value: x_start,
            reason: "must be finite (m)".into(),
        });
    }
    if !(x_end.is_finite() && x_end > x_start) {
        return Err(TrackError::InvalidParameter {
            name: "x_end",
            value: x_end,
            reason: format!("must be finite and above x_start = {x_start} m"),
        });
    }
    validate_band(spectrum, params.band_wavelength_m)?;
    let [l_min, l_max] = params.band_wavelength_m;
    if l_min < 2.0 * dx {
        return Err(TrackError::InvalidParameter {
            name: "band_wavelength_m[0]",
            value: l_min,
            reason: format!(
                "the shortest wavelength must be at least 2·dx = {} m (Nyquist)",
                2.0 * dx
            ),
        });
    }
    let span = (x_end - x_start) / dx;
    if span >= MAX_SAMPLES as f64 {
        return Err(TrackError::InvalidParameter {
            name: "x_end",
            value: x_end,
            reason: format!("more than {MAX_SAMPLES} samples at dx = {dx} m"),
        });
    }
    let m = (span - 1e-9).ceil().max(1.0) as usize + 1;
    let (f_lo, f_hi) = (1.0 / l_max, 1.0 / l_min);
    let l = fft_length(m, f_lo, f_hi, dx);
    let amp_scale = params.scale * 1e-3; // mm → m
    let fft = PLANNER.with(|p| p.borrow_mut().plan_fft_inverse(l));
    let mut scratch = vec![Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut profiles: [Vec<f64>; 4] = Default::default();
    let mut buf = vec![Complex64::new(0.0, 0.0); l];
    // Carrier e^{ijθ}, θ = 2π (f_lo + ½Δf) Δx, shared by the four profiles.
    let theta = std::f64::consts::TAU * (f_lo + 0.5 / (l as f64 * dx)) * dx;
    let carrier: Vec<(f64, f64)> = (0..m).map(|j| (theta * j as f64).sin_cos()).collect();
    for (row, coeffs) in spectrum.iter().enumerate() {
        let mut rng = key.stream(Purpose::TrackIrregularity(4 * line + row as u32));
        profiles[row] = harmonic_sum_fft(
            coeffs,
            f_lo,
            f_hi,
            amp_scale,
            x_start,
            dx,
            &*fft,
            &mut buf,
            &mut scratch,
            &carrier,
            &mut rng,
        );
    }
    Ok(RailProfiles {
        x0: x_start,
        dx,
        profiles,
    })
}

/// One profile: `Σ_k a_k cos(2π f_k x_j + φ_k)` by one inverse FFT of length
/// `fft.len()` (module documentation).
#[allow(clippy::too_many_arguments)]
fn harmonic_sum_fft(
    coeffs: &Eq13Coefficients,
    f_lo: f64,
    f_hi: f64,
    amp_scale: f64,
    x0: f64,
    dx: f64,
    fft: &dyn rustfft::Fft<f64>,
    buf: &mut [Complex64],
    scratch: &mut [Complex64],
    carrier: &[(f64, f64)],
    rng: &mut impl RngExt,
) -> Vec<f64> {
    use std::f64::consts::TAU;
    let l = buf.len();
    let df = 1.0 / (l as f64 * dx);
    let n = (((f_hi - f_lo) / df) - 1e-9).ceil().max(1.0) as usize;
    debug_assert!(n <= l);
    buf.fill(Complex64::new(0.0, 0.0));
    for (k, slot) in buf.iter_mut().enumerate().take(n) {
        let lo = f_lo + k as f64 * df;
        let hi = (lo + df).min(f_hi);
        let var = gauss_legendre_4(|f| coeffs.psd(f), lo, hi).max(0.0);
        let a = (2.0 * var).sqrt() * amp_scale;
        let fk = f_lo + (k as f64 + 0.5) * df;
        let phi = TAU * rng.random::<f64>();
        *slot = Complex64::from_polar(a, phi + TAU * fk * x0);
    }
    fft.process_with_scratch(buf, scratch);
    buf[..carrier.len()]
        .iter()
        .zip(carrier)
        .map(|(c, &(s, co))| c.re * co - c.im * s)
        .collect()
}

/// A deterministic irregularity shape (for verification runs and local
/// defects), heights in mm.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum AnalyticProfile {
    /// 0 before `start_m`, rising linearly to `height_mm` over `length_m`,
    /// `height_mm` after (a step when `length_m` = 0).
    Ramp {
        /// Start of the ramp, m.
        start_m: f64,
        /// Length of the ramp, m (≥ 0).
        length_m: f64,
        /// Final height, mm.
        height_mm: f64,
    },
    /// A (1 − cos) bump `h/2 (1 − cos(2π (x − centre + L/2)/L))` on
    /// `|x − centre| ≤ L/2`, zero elsewhere.
    Bump {
        /// Centre of the bump, m.
        centre_m: f64,
        /// Base length `L` of the bump, m (> 0).
        length_m: f64,
        /// Peak height, mm.
        height_mm: f64,
    },
}

impl AnalyticProfile {
    /// The profile at `x` (m), in **mm**.
    pub fn value_mm(&self, x: f64) -> f64 {
        match *self {
            AnalyticProfile::Ramp {
                start_m,
                length_m,
                height_mm,
            } => {
                if x < start_m {
                    0.0
                } else if x >= start_m + length_m {
                    height_mm
                } else {
                    height_mm * (x - start_m) / length_m
                }
            }
            AnalyticProfile::Bump {
                centre_m,
                length_m,
                height_mm,
            } => {
                let u = x - centre_m + 0.5 * length_m;
                if (0.0..=length_m).contains(&u) {
                    0.5 * height_mm * (1.0 - (std::f64::consts::TAU * u / length_m).cos())
                } else {
                    0.0
                }
            }
        }
    }

    fn validate(&self) -> Result<(), TrackError> {
        let (length, height, pos, pos_name) = match *self {
            AnalyticProfile::Ramp {
                start_m,
                length_m,
                height_mm,
            } => (length_m, height_mm, start_m, "ramp start_m"),
            AnalyticProfile::Bump {
                centre_m,
                length_m,
                height_mm,
            } => {
                if length_m.is_nan() || length_m <= 0.0 {
                    return Err(TrackError::InvalidParameter {
                        name: "bump length_m",
                        value: length_m,
                        reason: "must be positive (m)".into(),
                    });
                }
                (length_m, height_mm, centre_m, "bump centre_m")
            }
        };
        if !(length >= 0.0 && length.is_finite()) {
            return Err(TrackError::InvalidParameter {
                name: "length_m",
                value: length,
                reason: "must be non-negative and finite (m)".into(),
            });
        }
        if !height.is_finite() {
            return Err(TrackError::InvalidParameter {
                name: "height_mm",
                value: height,
                reason: "must be finite (mm)".into(),
            });
        }
        if !pos.is_finite() {
            return Err(TrackError::InvalidParameter {
                name: pos_name,
                value: pos,
                reason: "must be finite (m)".into(),
            });
        }
        Ok(())
    }
}

/// Samples deterministic profiles into [`RailProfiles`] (metres) on
/// `x_start + j·dx` up to the first sample at or beyond `x_end` (m). Each
/// `(rail, shape)` entry adds `shape` (mm, converted to m) to that rail;
/// several entries on one rail are summed, rails without an entry are zero.
pub fn sample_analytic_profiles(
    shapes: &[(RailProfile, AnalyticProfile)],
    x_start: f64,
    x_end: f64,
    dx: f64,
) -> Result<RailProfiles, TrackError> {
    if !(dx > 0.0 && dx.is_finite()) {
        return Err(TrackError::InvalidParameter {
            name: "dx",
            value: dx,
            reason: "the sampling interval must be positive and finite (m)".into(),
        });
    }
    if !(x_start.is_finite() && x_end.is_finite() && x_end >= x_start) {
        return Err(TrackError::InvalidParameter {
            name: "x_end",
            value: x_end,
            reason: format!("must be finite and not below x_start = {x_start} m"),
        });
    }
    let span = (x_end - x_start) / dx;
    if span >= MAX_SAMPLES as f64 {
        return Err(TrackError::InvalidParameter {
            name: "x_end",
            value: x_end,
            reason: format!("more than {MAX_SAMPLES} samples at dx = {dx} m"),
        });
    }
    for (_, s) in shapes {
        s.validate()?;
    }
    let m = (span - 1e-9).ceil().max(0.0) as usize + 1;
    let mut profiles: [Vec<f64>; 4] = Default::default();
    for p in &mut profiles {
        *p = vec![0.0; m];
    }
    for (rail, shape) in shapes {
        for (j, v) in profiles[rail.index()].iter_mut().enumerate() {
            *v += 1e-3 * shape.value_mm(x_start + j as f64 * dx);
        }
    }
    Ok(RailProfiles {
        x0: x_start,
        dx,
        profiles,
    })
}

/// Relative tolerance on the uniform spacing of a profile CSV.
const SPACING_TOLERANCE: f64 = 1e-6;

/// Reads a measured or prescribed irregularity profile from a CSV file.
///
/// Format: blank lines and lines starting with `#` are ignored anywhere; the
/// first other line is the header, which must hold exactly the five columns
/// `x_m,left_vertical_mm,right_vertical_mm,left_lateral_mm,right_lateral_mm`
/// in any order (a missing, unknown or repeated column is an error). Each data
/// line holds five numbers: `x` in m, strictly increasing and **uniformly
/// spaced** (every `x_i` within `1e-6·Δx` of `x₀ + iΔx`, `Δx = (x_last −
/// x₀)/(n − 1)`); non-uniform data are refused, not resampled — resample
/// them beforehand, where the choice of filter is visible. Irregularities are
/// in mm and are converted to m. At least two data lines. Errors name the file,
/// the 1-based line number and the offending text.
pub fn read_profile_csv(path: &Path) -> Result<RailProfiles, TrackError> {
    let text = std::fs::read_to_string(path).map_err(|source| TrackError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_profile_csv(&text, path)
}

fn parse_profile_csv(text: &str, path: &Path) -> Result<RailProfiles, TrackError> {
    let csv_err = |line: usize, text: &str, reason: String| TrackError::Csv {
        path: path.to_path_buf(),
        line,
        text: text.to_string(),
        reason,
    };
    // Column order: x, then the four rails in RailProfile order.
    let names = [
        "x_m",
        RailProfile::LeftVertical.csv_column(),
        RailProfile::RightVertical.csv_column(),
        RailProfile::LeftLateral.csv_column(),
        RailProfile::RightLateral.csv_column(),
    ];
    let mut columns: Option<[usize; 5]> = None;
    let mut xs: Vec<f64> = Vec::new();
    let mut lines_of: Vec<usize> = Vec::new();
    let mut vals: [Vec<f64>; 4] = Default::default();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let Some(cols) = columns else {
            let mut found: [Option<usize>; 5] = [None; 5];
            for (pos, name) in fields.iter().enumerate() {
                match names.iter().position(|n| n == name) {
                    Some(c) if found[c].is_some() => {
                        return Err(csv_err(line_no, name, "repeated column".into()));
                    }
                    Some(c) => found[c] = Some(pos),
                    None => {
                        return Err(csv_err(
                            line_no,
                            name,
                            "unknown column (expected x_m, left_vertical_mm, \
                             right_vertical_mm, left_lateral_mm, right_lateral_mm)"
                                .into(),
                        ));
                    }
                }
            }
            let mut cols = [0usize; 5];
            for (c, f) in found.iter().enumerate() {
                match f {
                    Some(p) => cols[c] = *p,
                    None => {
                        return Err(TrackError::MissingColumn {
                            path: path.to_path_buf(),
                            line: line_no,
                            column: names[c],
                        });
                    }
                }
            }
            columns = Some(cols);
            continue;
        };
        if fields.len() != 5 {
            return Err(csv_err(
                line_no,
                line,
                format!("expected 5 fields, found {}", fields.len()),
            ));
        }
        let mut row = [0.0; 5];
        for (c, &pos) in cols.iter().enumerate() {
            let field = fields[pos];
            let v: f64 = field
                .parse()
                .map_err(|_| csv_err(line_no, field, format!("`{}` is not a number", names[c])))?;
            if !v.is_finite() {
                return Err(csv_err(
                    line_no,
                    field,
                    format!("`{}` is not finite", names[c]),
                ));
            }
            row[c] = v;
        }
        if let Some(&prev) = xs.last()
            && row[0] <= prev
        {
            return Err(csv_err(
                line_no,
                line,
                format!("x_m = {} is not above the previous x_m = {prev}", row[0]),
            ));
        }
        xs.push(row[0]);
        lines_of.push(line_no);
        for r in 0..4 {
            vals[r].push(row[r + 1] * 1e-3);
        }
    }
    if columns.is_none() {
        return Err(TrackError::TooFewRows {
            path: path.to_path_buf(),
            rows: 0,
        });
    }
    let n = xs.len();
    if n < 2 {
        return Err(TrackError::TooFewRows {
            path: path.to_path_buf(),
            rows: n,
        });
    }
    let x0 = xs[0];
    let dx = (xs[n - 1] - x0) / (n - 1) as f64;
    for (i, &x) in xs.iter().enumerate() {
        let expect = x0 + i as f64 * dx;
        if (x - expect).abs() > SPACING_TOLERANCE * dx {
            let line_no = lines_of[i];
            let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
            return Err(csv_err(
                line_no,
                line,
                format!(
                    "x_m = {x} is off the uniform grid x0 + i·dx = {expect} \
                     (dx = {dx} m from first and last rows); resample the profile \
                     to a uniform spacing"
                ),
            ));
        }
    }
    Ok(RailProfiles {
        x0,
        dx,
        profiles: vals,
    })
}

#[cfg(test)]
mod tests {
    use super::super::psd;
    use super::*;

    /// The cubic evaluation is exact at the samples and much closer than
    /// the linear one between them on a band-limited profile (20 samples
    /// per shortest wavelength, as the default band and Δx).
    #[test]
    fn smooth_value_is_exact_at_samples_and_closer_between_them() {
        let dx = 0.05;
        let f = |x: f64| 1e-3 * (std::f64::consts::TAU * x).sin();
        let n = 200;
        let xs: Vec<f64> = (0..n).map(|j| j as f64 * dx).collect();
        let v: Vec<f64> = xs.iter().map(|&x| f(x)).collect();
        let p = RailProfiles {
            x0: 0.0,
            dx,
            profiles: [v.clone(), v.clone(), v.clone(), v],
        };
        let which = RailProfile::LeftVertical;
        for &x in &xs[1..n - 1] {
            assert!((p.smooth_value(which, x) - f(x)).abs() < 1e-15);
        }
        let (mut lin, mut cub) = (0.0_f64, 0.0_f64);
        for k in 0..1000 {
            let x = 1.0 + k as f64 * 0.0071;
            lin = lin.max((p.value(which, x) - f(x)).abs());
            cub = cub.max((p.smooth_value(which, x) - f(x)).abs());
        }
        assert!(cub < lin / 4.0, "cubic {cub:e}, linear {lin:e}");
        assert_eq!(p.smooth_value(which, -1.0), p.value(which, -1.0));
        assert_eq!(p.smooth_value(which, 1e3), p.value(which, 1e3));
    }

    #[test]
    fn smooth_values_are_smooth_value_of_each_profile_bit_for_bit() {
        let dx = 0.05;
        let prof = |s: f64| {
            (0..97)
                .map(|j| (j as f64 * s).sin() * 1e-3)
                .collect::<Vec<_>>()
        };
        let p = RailProfiles {
            x0: -0.3,
            dx,
            profiles: [prof(0.3), prof(0.7), prof(1.1), prof(1.9)],
        };
        let xs = (0..1200)
            .map(|i| -0.5 + i as f64 * 0.0041)
            .chain([f64::NAN, -1e9, 1e9, 4.5]);
        for x in xs {
            let all = p.smooth_values(x);
            for (which, v) in RailProfile::ALL.into_iter().zip(all) {
                assert_eq!(v.to_bits(), p.smooth_value(which, x).to_bits(), "x = {x}");
            }
        }
        // Profiles of unequal lengths take the per-profile path.
        let mut q = p.clone();
        q.profiles[3].truncate(40);
        assert_eq!(
            q.smooth_values(3.0)[3],
            q.smooth_value(RailProfile::RightLateral, 3.0)
        );
        assert_eq!(
            q.smooth_values(3.0)[0],
            p.smooth_value(RailProfile::LeftVertical, 3.0)
        );
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn eq13_values_by_hand() {
        // Hand evaluation (f in 1/m, S in mm²/(1/m)), num = f² + B f + C,
        // den = f⁴ + D f³ + E f² + F f + G:
        // Left vertical, f = 0.1: num = 0.01 − 0.21531 + 1.5503 = 1.34499,
        //   den = 0.0001 + 0.0049835 + 0.013891 − 0.00327 + 0.0018 = 0.0175045,
        //   S = 0.1270 · 1.34499 / 0.0175045 = 9.758275.
        // Left vertical, f = 0.5: num = 0.72375, den = 1.0181625, S = 0.0902766.
        // Right vertical, f = 0.1: num = 0.01 − 0.13757 + 0.5497 = 0.42213,
        //   den = 0.0001 + 0.0024907 + 0.004057 + 0.00858 − 0.0014 = 0.0138277,
        //   S = 0.3326 · 0.42213 / 0.0138277 = 10.153564.
        // Right vertical, f = 0.05: num = 0.483415, den = 0.0042218375, S = 38.083851.
        // Left lateral, f = 0.1: num = 0.01 − 0.1184 + 0.6773 = 0.5689,
        //   den = 0.0001 + 0.0021237 − 0.000847 + 0.0034 − 0.0005 = 0.0042767,
        //   S = 0.0627 · 0.5689 / 0.0042767 = 8.340550.
        // Left lateral, f = 0.5: num = 0.3353, den = 0.3232875, S = 0.0650298.
        // Right lateral, f = 0.1: num = 0.01 − 0.13853 + 0.6671 = 0.53857,
        //   den = 0.0001 + 0.0023331 + 0.002561 + 0.00928 − 0.0016 = 0.0126741,
        //   S = 0.1595 · 0.53857 / 0.0126741 = 6.777753.
        // Right lateral, f = 0.05: num = 0.600335, den = 0.0039781375, S = 24.069915.
        let cases = [
            (0, 0.1, 9.758275),
            (0, 0.5, 0.0902766),
            (1, 0.1, 10.153564),
            (1, 0.05, 38.083851),
            (2, 0.1, 8.340550),
            (2, 0.5, 0.0650298),
            (3, 0.1, 6.777753),
            (3, 0.05, 24.069915),
        ];
        for (row, f, s) in cases {
            let got = CHINA_60KG_SEAMLESS[row].psd(f);
            assert!(rel(got, s) < 1e-6, "row {row}, f = {f}: {got} vs {s}");
        }
    }

    #[test]
    fn band_variance_matches_design() {
        // docs/DESIGN.md §4: σ ≈ 1.3–1.6 mm over 1–30 m. Midpoint rule with 400 000
        // cells (independent script): 2.611760, 2.562882, 2.046901, 1.693942 mm².
        let want = [2.611760, 2.562882, 2.046901, 1.693942];
        for (c, w) in CHINA_60KG_SEAMLESS.iter().zip(want) {
            let v = c.integral(1.0 / 30.0, 1.0);
            assert!(rel(v, w) < 1e-5, "{v} vs {w}");
        }
    }

    #[test]
    fn default_band_passes_long_band_refused() {
        validate_band(&CHINA_60KG_SEAMLESS, [1.0, 30.0]).expect("default band");
        // Left vertical alone (no pole) accepts 1–100 m.
        let mut only_lv = CHINA_60KG_SEAMLESS;
        for c in only_lv.iter_mut().skip(1) {
            *c = CHINA_60KG_SEAMLESS[0];
        }
        validate_band(&only_lv, [1.0, 100.0]).expect("left vertical has no pole");
        for row in [
            RailProfile::RightVertical,
            RailProfile::LeftLateral,
            RailProfile::RightLateral,
        ] {
            // Only the row under test keeps its Table 1 coefficients (the
            // others get the pole-free left vertical row), so it is the one
            // reported.
            let mut spectrum = [CHINA_60KG_SEAMLESS[0]; 4];
            spectrum[row.index()] = CHINA_60KG_SEAMLESS[row.index()];
            let err = validate_band(&spectrum, [1.0, 100.0]).expect_err("pole in band");
            let msg = err.to_string();
            match err {
                TrackError::PsdNotPositive { f, value, pole, .. } => {
                    assert!(f < 0.0165 && value <= 0.0, "{msg}");
                    let p = pole.expect("pole located");
                    assert!((0.015..0.0165).contains(&p), "{msg}");
                    // The pole is a root of the denominator.
                    let c = CHINA_60KG_SEAMLESS[row.index()];
                    assert!(c.denominator(p).abs() < 1e-12, "{msg}");
                }
                other => panic!("wrong error {other}"),
            }
            assert!(msg.contains(row.name()), "{msg}");
            assert!(msg.contains("shorten band_wavelength_m"), "{msg}");
        }
        // In Table 1 order the first offending row is the right vertical.
        let msg = validate_band(&CHINA_60KG_SEAMLESS, [1.0, 100.0])
            .expect_err("refused")
            .to_string();
        assert!(msg.starts_with("vertical irregularity of the right rail: S(f) = -357.3"));
        // Malformed bands.
        for band in [
            [30.0, 1.0],
            [1.0, 1.0],
            [0.0, 30.0],
            [-1.0, 30.0],
            [1.0, f64::NAN],
        ] {
            assert!(matches!(
                validate_band(&CHINA_60KG_SEAMLESS, band),
                Err(TrackError::InvalidBand { .. })
            ));
        }
    }

    #[test]
    fn pole_zero_pair_between_grid_points_is_caught() {
        // Numerator and denominator both vanish near f = 0.2 (roots 0.2 and
        // 0.2 + 1e-9): S stays positive on any grid but is not finite/positive
        // between the two roots.
        let r1: f64 = 0.2;
        let r2 = 0.2 + 1e-9;
        // den = (f − r1)(f − 0.5)(f² + 1), num = A (f − r2)(f − 0.6).
        // Expand den: (f² − (r1+0.5) f + 0.5 r1)(f² + 1).
        let s = r1 + 0.5;
        let p = 0.5 * r1;
        let c = Eq13Coefficients {
            a: 1.0,
            b: -(r2 + 0.6),
            c: 0.6 * r2,
            d: -s,
            e: 1.0 + p,
            f: -s,
            g: p,
        };
        let err = validate_band(&[c; 4], [1.0 / 0.3, 1.0 / 0.1]).expect_err("pole");
        match err {
            TrackError::PsdNotPositive { pole, zero, .. } => {
                assert!((pole.expect("pole") - r1).abs() < 1e-12);
                assert!((zero.expect("zero") - r2).abs() < 1e-12);
            }
            other => panic!("{other}"),
        }
    }

    fn mean(x: &[f64]) -> f64 {
        x.iter().sum::<f64>() / x.len() as f64
    }

    /// Pooled correlation coefficient of many pairs of equally long records.
    #[derive(Default)]
    struct PooledCorrelation {
        n: f64,
        sx: f64,
        sy: f64,
        sxx: f64,
        syy: f64,
        sxy: f64,
    }

    impl PooledCorrelation {
        fn add(&mut self, x: &[f64], y: &[f64]) {
            for (a, b) in x.iter().zip(y) {
                self.n += 1.0;
                self.sx += a;
                self.sy += b;
                self.sxx += a * a;
                self.syy += b * b;
                self.sxy += a * b;
            }
        }

        fn rho(&self) -> f64 {
            let cxy = self.sxy - self.sx * self.sy / self.n;
            let cxx = self.sxx - self.sx * self.sx / self.n;
            let cyy = self.syy - self.sy * self.sy / self.n;
            cxy / (cxx * cyy).sqrt()
        }
    }

    /// Welch PSD, variance and correlation checks of the simulated profiles.
    ///
    /// 50 samples of the four profiles, each 2¹⁸ points at dx = 0.05 m
    /// (13.1 km), default band 1–30 m. Welch ([`psd::welch`], fs = 1/dx):
    /// segments of 8192 points (409.6 m, bin width w = 0.00244 1/m), Hann,
    /// 50 % overlap, 63 segments per profile, averaged over the 50 samples
    /// (3150 segments). Compared, in mm²/(1/m): the Welch bins with f in
    /// [f_lo + w, f_hi − w] (the bin just inside each band edge sees the
    /// edge through the window's main lobe and reads ≈ 30 % low), grouped
    /// into log-spaced bands of 10 % width (edges f_lo·1.1ⁿ; below ≈ 0.05 1/m a
    /// band holds a single bin); in each band the summed estimate against the
    /// summed target `S(f_bin)` over the same bins. Every band must be within
    /// ±10 % (the scatter is ≈ 1.8 % per bin). Variance: the mean over the 50
    /// samples of the sample variance, against `∫ S df` over the band (±3 %).
    #[test]
    fn psd_variance_and_independence() {
        let params = IrregularityParams::default();
        let samples = 50;
        let n = 1usize << 18;
        let x_end = (n - 1) as f64 * params.dx;
        let seg = 8192;
        let fs = 1.0 / params.dx;
        let (f_lo, f_hi) = (1.0 / 30.0, 1.0);
        let mut welch_sum: [Vec<f64>; 4] = Default::default();
        let mut var_sum = [0.0; 4];
        let mut freq = Vec::new();
        let mut rails: Vec<((usize, usize), PooledCorrelation)> = (0..4)
            .flat_map(|a| (a + 1..4).map(move |b| ((a, b), PooledCorrelation::default())))
            .collect();
        let mut successive: [PooledCorrelation; 4] = Default::default();
        let mut previous: Option<RailProfiles> = None;
        for s in 0..samples {
            let key = SampleKey::single(2024, s);
            let p = simulate_rail_profiles(&params, 0.0, x_end, &key, 0).expect("simulate");
            assert_eq!(p.len(), n);
            for r in 0..4 {
                let x = &p.profiles[r];
                let est = psd::welch(x, fs, seg).expect("welch");
                if welch_sum[r].is_empty() {
                    welch_sum[r] = vec![0.0; est.density.len()];
                    freq = est.frequency.clone();
                }
                for (a, d) in welch_sum[r].iter_mut().zip(&est.density) {
                    *a += d * 1e6 / samples as f64; // m²·m → mm²/(1/m)
                }
                let m = mean(x);
                var_sum[r] +=
                    x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64 * 1e6;
            }
            for ((a, b), acc) in &mut rails {
                acc.add(&p.profiles[*a], &p.profiles[*b]);
            }
            if let Some(q) = &previous {
                for (r, acc) in successive.iter_mut().enumerate() {
                    acc.add(&q.profiles[r], &p.profiles[r]);
                }
            }
            previous = Some(p);
        }
        let w = freq[1];
        let mut worst = [0.0f64; 4];
        let mut worst_f = [0.0f64; 4];
        for r in 0..4 {
            let c = CHINA_60KG_SEAMLESS[r];
            let mut band_lo = f_lo;
            while band_lo < f_hi {
                let band_hi = band_lo * 1.1;
                let idx: Vec<usize> = (0..freq.len())
                    .filter(|&k| {
                        let f = freq[k];
                        f >= band_lo && f < band_hi && f >= f_lo + w && f <= f_hi - w
                    })
                    .collect();
                band_lo = band_hi;
                if idx.is_empty() {
                    continue;
                }
                let est: f64 = idx.iter().map(|&k| welch_sum[r][k]).sum::<f64>();
                let tgt: f64 = idx.iter().map(|&k| c.psd(freq[k])).sum::<f64>();
                let e = est / tgt - 1.0;
                if e.abs() > worst[r].abs() {
                    worst[r] = e;
                    worst_f[r] = freq[idx[0]];
                }
                assert!(
                    e.abs() < 0.10,
                    "row {r}: band at {:.4} 1/m: estimate/target − 1 = {e:.3}",
                    freq[idx[0]]
                );
            }
            let target_var = c.integral(f_lo, f_hi);
            let v = var_sum[r] / samples as f64;
            let ev = v / target_var - 1.0;
            eprintln!(
                "{}: worst PSD rel. error {:+.4} (band from {:.4} 1/m), variance {v:.5} vs \
                 {target_var:.5} mm² ({ev:+.5})",
                RailProfile::ALL[r],
                worst[r],
                worst_f[r]
            );
            assert!(ev.abs() < 0.03, "row {r}: variance error {ev}");
        }
        // Independence: correlation coefficients pooled over the 50 samples
        // (13.1 M points per profile; successive samples: 49 pairs). A single
        // short profile cannot show |ρ| < 0.05: the standard deviation of ρ̂
        // between two independent profiles of length T is about 1/√(2 B T),
        // with the effective bandwidth B = (∫S)²/∫S² ≈ 0.08 1/m, i.e. ≈ 0.25
        // for 2000 points (100 m) but ≈ 0.005 for the pooled 655 km.
        for ((a, b), acc) in &rails {
            let rho = acc.rho();
            eprintln!("rows {a},{b}: ρ = {rho:+.4}");
            assert!(rho.abs() < 0.05, "rows {a}, {b}: ρ = {rho}");
        }
        for (r, acc) in successive.iter().enumerate() {
            let rho = acc.rho();
            eprintln!("row {r}, sample s vs s+1: ρ = {rho:+.4}");
            assert!(rho.abs() < 0.05, "row {r}, successive samples: ρ = {rho}");
        }
    }

    #[test]
    fn reproducible_and_distinct() {
        let params = IrregularityParams::default();
        let key = SampleKey {
            base_seed: 7,
            cell: 3,
            sample: 11,
        };
        let a = simulate_rail_profiles(&params, -20.0, 120.0, &key, 0).expect("a");
        let b = simulate_rail_profiles(&params, -20.0, 120.0, &key, 0).expect("b");
        for r in 0..4 {
            assert!(
                a.profiles[r]
                    .iter()
                    .zip(&b.profiles[r])
                    .all(|(p, q)| p.to_bits() == q.to_bits())
            );
        }
        let c = simulate_rail_profiles(&params, -20.0, 120.0, &SampleKey { sample: 12, ..key }, 0)
            .expect("c");
        let d = simulate_rail_profiles(&params, -20.0, 120.0, &key, 1).expect("line 1");
        for r in 0..4 {
            assert_ne!(a.profiles[r], c.profiles[r]);
            assert_ne!(a.profiles[r], d.profiles[r]);
        }
        // The four rails differ from one another.
        assert_ne!(a.profiles[0], a.profiles[1]);
        assert_eq!(a.len(), 2801);
        assert!((a.x_end() - 120.0).abs() < 1e-9);
        // Scale multiplies amplitudes exactly (same phases).
        let half = IrregularityParams {
            scale: 0.5,
            ..params
        };
        let h = simulate_rail_profiles(&half, -20.0, 120.0, &key, 0).expect("h");
        for (p, q) in a.profiles[2].iter().zip(&h.profiles[2]) {
            assert!((0.5 * p - q).abs() < 1e-15);
        }
    }

    #[test]
    fn fft_matches_direct_cosine_sum() {
        // The FFT evaluation against Σ a_k cos(2π f_k x + φ_k) summed directly,
        // with the same phases, at an offset origin x0 = 1234.5 m.
        let params = IrregularityParams::default();
        let key = SampleKey::single(5, 0);
        let (x0, x1) = (1234.5, 1244.5);
        let p = simulate_rail_profiles(&params, x0, x1, &key, 2).expect("sim");
        let m = p.len();
        let dx = params.dx;
        let (f_lo, f_hi) = (1.0 / 30.0, 1.0);
        let l = fft_length(m, f_lo, f_hi, dx);
        let df = 1.0 / (l as f64 * dx);
        let n = (((f_hi - f_lo) / df) - 1e-9).ceil() as usize;
        let row = 3;
        let c = CHINA_60KG_SEAMLESS[row];
        let mut rng = key.stream(Purpose::TrackIrregularity(4 * 2 + row as u32));
        let harmonics: Vec<(f64, f64, f64)> = (0..n)
            .map(|k| {
                let lo = f_lo + k as f64 * df;
                let var = gauss_legendre_4(|f| c.psd(f), lo, (lo + df).min(f_hi));
                let a = (2.0 * var).sqrt() * 1e-3;
                let phi = std::f64::consts::TAU * rng.random::<f64>();
                (a, f_lo + (k as f64 + 0.5) * df, phi)
            })
            .collect();
        let mut worst = 0.0f64;
        for j in (0..m).step_by(7) {
            let x = x0 + j as f64 * dx;
            let direct: f64 = harmonics
                .iter()
                .map(|(a, f, phi)| a * (std::f64::consts::TAU * f * x + phi).cos())
                .sum();
            worst = worst.max((direct - p.profiles[row][j]).abs());
        }
        // Profiles are ~1.3e-3 m; round-off of the phases 2π f x (x ~ 1e3 m).
        assert!(worst < 1e-12, "max |FFT − direct| = {worst} m");
    }

    #[test]
    fn simulate_rejects_bad_parameters() {
        let key = SampleKey::single(1, 0);
        let ok = IrregularityParams::default();
        let cases = [
            IrregularityParams { dx: 0.0, ..ok },
            IrregularityParams { dx: f64::NAN, ..ok },
            IrregularityParams { scale: -1.0, ..ok },
            IrregularityParams {
                band_wavelength_m: [0.05, 30.0],
                ..ok
            },
            IrregularityParams {
                band_wavelength_m: [1.0, 100.0],
                ..ok
            },
        ];
        for p in cases {
            assert!(
                simulate_rail_profiles(&p, 0.0, 10.0, &key, 0).is_err(),
                "{p:?}"
            );
        }
        assert!(simulate_rail_profiles(&ok, 10.0, 10.0, &key, 0).is_err());
    }

    #[test]
    fn interpolation_and_clamping() {
        let p = RailProfiles {
            x0: 1.0,
            dx: 0.5,
            profiles: [vec![0.0, 1.0, 3.0], vec![], vec![2.0], vec![0.0; 3]],
        };
        assert_eq!(p.value(RailProfile::LeftVertical, 1.25), 0.5);
        assert_eq!(p.value(RailProfile::LeftVertical, 1.75), 2.0);
        assert_eq!(p.value(RailProfile::LeftVertical, 0.0), 0.0);
        assert_eq!(p.value(RailProfile::LeftVertical, 9.0), 3.0);
        assert_eq!(p.value(RailProfile::LeftVertical, 2.0), 3.0);
        assert_eq!(p.value(RailProfile::RightVertical, 1.5), 0.0);
        assert_eq!(p.value(RailProfile::LeftLateral, 7.0), 2.0);
    }

    #[test]
    fn analytic_profiles() {
        let shapes = [
            (
                RailProfile::LeftVertical,
                AnalyticProfile::Bump {
                    centre_m: 5.0,
                    length_m: 2.0,
                    height_mm: 4.0,
                },
            ),
            (
                RailProfile::RightLateral,
                AnalyticProfile::Ramp {
                    start_m: 2.0,
                    length_m: 4.0,
                    height_mm: 2.0,
                },
            ),
        ];
        let p = sample_analytic_profiles(&shapes, 0.0, 10.0, 0.1).expect("sample");
        assert_eq!(p.len(), 101);
        // Bump: peak 4 mm at 5 m, h/2 (1 − cos(π/2)) = 2 mm at 4.5 m, 0 at 4 m.
        assert!((p.value(RailProfile::LeftVertical, 5.0) - 4e-3).abs() < 1e-12);
        assert!((p.value(RailProfile::LeftVertical, 4.5) - 2e-3).abs() < 1e-12);
        assert!(p.value(RailProfile::LeftVertical, 4.0).abs() < 1e-12);
        assert_eq!(p.value(RailProfile::LeftVertical, 7.0), 0.0);
        // Ramp: 0.5 mm at 3 m, 2 mm from 6 m on (held beyond the end).
        assert!((p.value(RailProfile::RightLateral, 3.0) - 0.5e-3).abs() < 1e-12);
        assert!((p.value(RailProfile::RightLateral, 8.0) - 2e-3).abs() < 1e-12);
        assert!((p.value(RailProfile::RightLateral, 50.0) - 2e-3).abs() < 1e-12);
        assert!(p.profiles[1].iter().all(|&v| v == 0.0));
        let bad = [(
            RailProfile::LeftVertical,
            AnalyticProfile::Bump {
                centre_m: 5.0,
                length_m: 0.0,
                height_mm: 4.0,
            },
        )];
        assert!(sample_analytic_profiles(&bad, 0.0, 10.0, 0.1).is_err());
    }

    fn write_temp(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("vbcv-track-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let p = dir.join(name);
        std::fs::write(&p, text).expect("write");
        p
    }

    #[test]
    fn csv_good_file() {
        let path = write_temp(
            "good.csv",
            "# measured on span 3\n\
             x_m, right_lateral_mm,left_vertical_mm,right_vertical_mm,left_lateral_mm\n\
             10.0,1.0,2.0,3.0,4.0\n\
             \n\
             10.25,-1.0,0.5,0,4e-1\n\
             # a comment between rows\n\
             10.5,0.0,1.0,-3.0,0.0\r\n",
        );
        let p = read_profile_csv(&path).expect("parse");
        assert_eq!(p.x0, 10.0);
        assert!((p.dx - 0.25).abs() < 1e-15);
        assert_eq!(p.len(), 3);
        assert_eq!(
            p.profiles[RailProfile::LeftVertical.index()],
            vec![2e-3, 0.5e-3, 1e-3]
        );
        assert_eq!(
            p.profiles[RailProfile::RightVertical.index()],
            vec![3e-3, 0.0, -3e-3]
        );
        assert_eq!(
            p.profiles[RailProfile::LeftLateral.index()],
            vec![4e-3, 0.4e-3, 0.0]
        );
        assert_eq!(
            p.profiles[RailProfile::RightLateral.index()],
            vec![1e-3, -1e-3, 0.0]
        );
        assert!((p.value(RailProfile::LeftVertical, 10.125) - 1.25e-3).abs() < 1e-15);
    }

    #[test]
    fn csv_errors_name_file_and_line() {
        let header = "x_m,left_vertical_mm,right_vertical_mm,left_lateral_mm,right_lateral_mm\n";
        // Malformed number on line 4.
        let path = write_temp(
            "bad_number.csv",
            &format!("# c\n{header}0,1,2,3,4\n0.1,1,2,abc,4\n"),
        );
        let err = read_profile_csv(&path).expect_err("bad number");
        match &err {
            TrackError::Csv { line, text, .. } => {
                assert_eq!(*line, 4);
                assert_eq!(text, "abc");
            }
            other => panic!("{other}"),
        }
        let msg = err.to_string();
        assert!(
            msg.contains("bad_number.csv") && msg.contains("line 4"),
            "{msg}"
        );
        // Wrong field count on line 3.
        let path = write_temp("short.csv", &format!("{header}0,1,2,3\n"));
        assert!(matches!(
            read_profile_csv(&path),
            Err(TrackError::Csv { line: 2, .. })
        ));
        // Missing column.
        let path = write_temp(
            "missing.csv",
            "#\nx_m,left_vertical_mm,right_vertical_mm,right_lateral_mm\n0,1,2,3\n",
        );
        let err = read_profile_csv(&path).expect_err("missing");
        assert!(
            matches!(
                err,
                TrackError::MissingColumn {
                    line: 2,
                    column: "left_lateral_mm",
                    ..
                }
            ),
            "{err}"
        );
        // Unknown column.
        let path = write_temp(
            "unknown.csv",
            "x_m,left_vertical_m,right_vertical_mm,left_lateral_mm,right_lateral_mm\n",
        );
        let err = read_profile_csv(&path).expect_err("unknown");
        assert!(
            matches!(&err, TrackError::Csv { line: 1, text, .. } if text == "left_vertical_m"),
            "{err}"
        );
        // Non-increasing x on line 4.
        let path = write_temp(
            "order.csv",
            &format!("{header}0,1,2,3,4\n0.1,1,2,3,4\n0.1,1,2,3,4\n"),
        );
        let err = read_profile_csv(&path).expect_err("order");
        assert!(matches!(err, TrackError::Csv { line: 4, .. }), "{err}");
        // Non-uniform spacing on line 3.
        let path = write_temp(
            "spacing.csv",
            &format!("{header}0,1,2,3,4\n0.11,1,2,3,4\n0.2,1,2,3,4\n"),
        );
        let err = read_profile_csv(&path).expect_err("spacing");
        assert!(matches!(err, TrackError::Csv { line: 3, .. }), "{err}");
        // Too few rows, missing file.
        let path = write_temp("one.csv", &format!("{header}0,1,2,3,4\n"));
        assert!(matches!(
            read_profile_csv(&path),
            Err(TrackError::TooFewRows { rows: 1, .. })
        ));
        assert!(matches!(
            read_profile_csv(Path::new("/nonexistent/profile.csv")),
            Err(TrackError::Io { .. })
        ));
    }
}
