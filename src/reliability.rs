//! Statistics that let a Monte Carlo verdict say how sure it is
//! (docs/DESIGN.md §7, "Confidence and reliability"):
//!
//! * distribution-free confidence intervals of a quantile from order
//!   statistics and the binomial distribution ([`quantile_ci`]);
//! * the standard normal distribution ([`normal_cdf`], [`normal_quantile`])
//!   for Wilson intervals at any level and the reliability index
//!   β = −Φ⁻¹(P_f);
//! * maximum-likelihood fits of per-run maxima by the Gumbel and the
//!   generalised extreme value (GEV) distributions ([`fit_gumbel`],
//!   [`fit_gev`]) with the Anderson–Darling goodness-of-fit statistic
//!   ([`anderson_darling`]).
//!
//! Pure numerics on slices: nothing here depends on the rest of the crate.

/// Default confidence level of every interval behind a verdict (95 %).
pub const DEFAULT_CONFIDENCE: f64 = 0.95;

/// |ξ| below which the GEV is evaluated by its Gumbel limit (ξ → 0): the
/// terms (1 + ξz)^(−1/ξ) lose all precision there.
const XI_GUMBEL: f64 = 1e-7;

// ---------------------------------------------------------------------------
// Normal distribution
// ---------------------------------------------------------------------------

/// Complementary error function erfc(x), fractional error below 1.2e-7
/// everywhere (Chebyshev fit of Press et al., *Numerical Recipes*, §6.2).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// Standard normal distribution function Φ(x) (relative error ≲ 1e-7).
pub fn normal_cdf(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// Standard normal quantile Φ⁻¹(p) for p in [0, 1] (−∞ at 0, +∞ at 1, NaN
/// outside): Acklam's rational approximation (relative error 1.15e-9).
pub fn normal_quantile(p: f64) -> f64 {
    if !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        let q = (-2.0 * q.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    const P_LOW: f64 = 0.02425;
    if p < P_LOW {
        tail(p)
    } else if p > 1.0 - P_LOW {
        -tail(1.0 - p)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The reliability index β = −Φ⁻¹(P_f) of a failure probability P_f
/// (+∞ for P_f = 0, −∞ for P_f = 1, NaN when P_f is NaN or outside [0, 1]).
pub fn reliability_index(pf: f64) -> f64 {
    -normal_quantile(pf)
}

/// z of the two-sided normal interval at confidence `level` in (0, 1):
/// Φ⁻¹(1 − (1 − level)/2).
pub fn two_sided_z(level: f64) -> f64 {
    normal_quantile(1.0 - (1.0 - level) / 2.0)
}

// ---------------------------------------------------------------------------
// Distribution-free quantile intervals
// ---------------------------------------------------------------------------

/// Probabilities P(B = k), k = 0..=n, of B ~ Binomial(n, p), computed in
/// log space so that n up to 10⁶ neither under- nor overflows.
fn binomial_pmf(n: usize, p: f64) -> Vec<f64> {
    if p <= 0.0 || p >= 1.0 {
        let mut v = vec![0.0; n + 1];
        v[if p <= 0.0 { 0 } else { n }] = 1.0;
        return v;
    }
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let mut log_c = 0.0;
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..=n {
        if k > 0 {
            log_c += ((n - k + 1) as f64).ln() - (k as f64).ln();
        }
        out.push((log_c + k as f64 * lp + (n - k) as f64 * lq).exp());
    }
    out
}

/// 1-based ranks `(l, u)` of the order statistics that bound the
/// `p`-quantile ξ_p of any continuous distribution from `n` samples with
/// coverage at least `level`. With B ~ Binomial(n, p) the tails are
/// P(X₍ₗ₎ > ξ_p) = P(B ≤ l − 1) and P(X₍ᵤ₎ < ξ_p) = P(B ≥ u); their sum
/// must not exceed α = 1 − level, and among the pairs that satisfy this
/// the one with both bounds (if any has) whose tails lie nearest
/// (α/2, α/2) in the least-squares sense is taken: the binomial is discrete, and strictly equal tails of at most
/// α/2 each would over-cover (98 % instead of 95 % at n = 100). Either
/// bound may be dropped (`None`, tail 0). Each one-sided claim (the
/// quantile is below `X₍ᵤ₎`, or above `X₍ₗ₎`) therefore holds with
/// confidence at least `level`.
///
/// The upper bound exists only when pⁿ ≤ α (for p = 0.95 at 95 %: n ≥ 59,
/// Wilks' count, where the bound is the sample maximum), the lower one
/// only when (1 − p)ⁿ ≤ α.
pub fn quantile_ci_ranks(n: usize, p: f64, level: f64) -> (Option<usize>, Option<usize>) {
    if n == 0 || !(p > 0.0 && p < 1.0) || !(level > 0.0 && level < 1.0) {
        return (None, None);
    }
    let alpha = 1.0 - level;
    let pmf = binomial_pmf(n, p);
    // Lower candidates: (l, P(B ≤ l − 1)) with the tail at most α.
    let mut lower = vec![(None, 0.0)];
    let mut cdf = 0.0;
    for l in 1..=n {
        cdf += pmf[l - 1];
        if cdf > alpha {
            break;
        }
        lower.push((Some(l), cdf));
    }
    // Upper candidates: (u, P(B ≥ u)), summed from the top so the small
    // tail keeps its precision.
    let mut upper = vec![(None, 0.0)];
    let mut sf = 0.0;
    for u in (1..=n).rev() {
        sf += pmf[u];
        if sf > alpha {
            break;
        }
        upper.push((Some(u), sf));
    }
    let half = alpha / 2.0;
    let mut best = ((0usize, f64::INFINITY), None, None);
    for &(l, tl) in &lower {
        for &(u, tu) in &upper {
            if let (Some(l), Some(u)) = (l, u)
                && l >= u
            {
                continue;
            }
            if tl + tu > alpha {
                continue;
            }
            let missing = usize::from(l.is_none()) + usize::from(u.is_none());
            let cost = (half - tl).powi(2) + (half - tu).powi(2);
            if (missing, cost) < (best.0.0, best.0.1) || best.0.1.is_infinite() {
                best = ((missing, cost), l, u);
            }
        }
    }
    (best.1, best.2)
}

/// The exact coverage P(X₍ₗ₎ ≤ ξ_p ≤ X₍ᵤ₎) = P(l ≤ B ≤ u − 1) of the
/// interval of [`quantile_ci_ranks`] for a continuous distribution (a
/// missing bound is taken as −∞ or +∞).
pub fn quantile_ci_coverage(n: usize, p: f64, level: f64) -> f64 {
    let (l, u) = quantile_ci_ranks(n, p, level);
    let pmf = binomial_pmf(n, p);
    let lo = l.unwrap_or(0);
    let hi = u.map(|u| u - 1).unwrap_or(n);
    pmf[lo..=hi].iter().sum()
}

/// Distribution-free confidence interval `(lo, hi)` of the `p`-quantile
/// from ascending `sorted` samples at confidence `level`: the order
/// statistics of [`quantile_ci_ranks`]. A bound that the sample count
/// cannot resolve is NaN (not −∞/+∞: it is unknown, not infinite). `+∞`
/// values at the top (failed runs) are allowed and may be the upper bound.
pub fn quantile_ci(sorted: &[f64], p: f64, level: f64) -> (f64, f64) {
    let (l, u) = quantile_ci_ranks(sorted.len(), p, level);
    (
        l.map(|l| sorted[l - 1]).unwrap_or(f64::NAN),
        u.map(|u| sorted[u - 1]).unwrap_or(f64::NAN),
    )
}

// ---------------------------------------------------------------------------
// Extreme-value fits
// ---------------------------------------------------------------------------

/// A fitted extreme-value distribution of per-run maxima: location μ and
/// scale σ (in the data's unit), shape ξ (0 for Gumbel; ξ > 0 heavy upper
/// tail, ξ < 0 bounded above at μ − σ/ξ), with asymptotic standard errors
/// from the observed information (NaN where not computed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvFit {
    /// Location μ.
    pub mu: f64,
    /// Scale σ > 0.
    pub sigma: f64,
    /// Shape ξ (0 for a Gumbel fit).
    pub xi: f64,
    /// Standard errors of (μ, σ, ξ).
    pub se: [f64; 3],
    /// Maximised log-likelihood.
    pub log_lik: f64,
}

impl EvFit {
    /// The fit of nothing: every field NaN.
    pub const NAN: EvFit = EvFit {
        mu: f64::NAN,
        sigma: f64::NAN,
        xi: f64::NAN,
        se: [f64::NAN; 3],
        log_lik: f64::NAN,
    };

    /// Distribution function F(x) = exp(−(1 + ξ z)^(−1/ξ)), z = (x − μ)/σ
    /// (the Gumbel exp(−e^(−z)) for |ξ| < 1e-7).
    pub fn cdf(&self, x: f64) -> f64 {
        let z = (x - self.mu) / self.sigma;
        if self.xi.abs() < XI_GUMBEL {
            return (-(-z).exp()).exp();
        }
        let t = 1.0 + self.xi * z;
        if t <= 0.0 {
            return if self.xi > 0.0 { 0.0 } else { 1.0 };
        }
        (-t.powf(-1.0 / self.xi)).exp()
    }

    /// Exceedance probability P(X > x) = 1 − F(x), computed as
    /// −expm1(−(…)) so small tails keep their precision.
    pub fn exceedance(&self, x: f64) -> f64 {
        let z = (x - self.mu) / self.sigma;
        let y = if self.xi.abs() < XI_GUMBEL {
            (-z).exp()
        } else {
            let t = 1.0 + self.xi * z;
            if t <= 0.0 {
                return if self.xi > 0.0 { 1.0 } else { 0.0 };
            }
            t.powf(-1.0 / self.xi)
        };
        -(-y).exp_m1()
    }
}

/// GEV negative log-likelihood of standardised data `z` at (μ, ln σ, ξ);
/// +∞ outside the support. Gumbel limit for |ξ| < 1e-7 (docs/DESIGN.md §7).
fn gev_nll(z: &[f64], mu: f64, log_sigma: f64, xi: f64) -> f64 {
    let sigma = log_sigma.exp();
    let n = z.len() as f64;
    let mut s = n * log_sigma;
    if xi.abs() < XI_GUMBEL {
        for &x in z {
            let y = (x - mu) / sigma;
            s += y + (-y).exp();
        }
    } else {
        for &x in z {
            let t = 1.0 + xi * (x - mu) / sigma;
            if !(t > 0.0) {
                return f64::INFINITY;
            }
            let lt = t.ln();
            s += (1.0 + 1.0 / xi) * lt + (-lt / xi).exp();
        }
    }
    if s.is_finite() { s } else { f64::INFINITY }
}

/// Nelder–Mead minimisation of `f` from `x0` with initial steps `step`
/// (standard coefficients 1, 2, ½, ½); stops when the simplex's function
/// values agree to `tol` or after `max_iter` iterations. +∞ values (outside
/// a support) are handled: such points are simply worst.
fn nelder_mead<const D: usize>(
    f: &dyn Fn(&[f64; D]) -> f64,
    x0: [f64; D],
    step: [f64; D],
    tol: f64,
    max_iter: usize,
) -> ([f64; D], f64) {
    let mut simplex: Vec<([f64; D], f64)> = Vec::with_capacity(D + 1);
    simplex.push((x0, f(&x0)));
    for i in 0..D {
        let mut x = x0;
        x[i] += step[i];
        simplex.push((x, f(&x)));
    }
    let lerp = |a: &[f64; D], b: &[f64; D], t: f64| {
        let mut out = [0.0; D];
        for i in 0..D {
            out[i] = a[i] + t * (b[i] - a[i]);
        }
        out
    };
    for _ in 0..max_iter {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let (best, worst) = (simplex[0].1, simplex[D].1);
        if worst.is_finite() && (worst - best).abs() <= tol * (1.0 + best.abs()) {
            break;
        }
        let mut centroid = [0.0; D];
        for (x, _) in &simplex[..D] {
            for i in 0..D {
                centroid[i] += x[i] / D as f64;
            }
        }
        let xw = simplex[D].0;
        let xr = lerp(&centroid, &xw, -1.0);
        let fr = f(&xr);
        if fr < simplex[0].1 {
            let xe = lerp(&centroid, &xw, -2.0);
            let fe = f(&xe);
            simplex[D] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[D - 1].1 {
            simplex[D] = (xr, fr);
        } else {
            let (xc, fc) = if fr < simplex[D].1 {
                let xc = lerp(&centroid, &xr, 0.5);
                (xc, f(&xc))
            } else {
                let xc = lerp(&centroid, &xw, 0.5);
                (xc, f(&xc))
            };
            if fc < simplex[D].1.min(fr) {
                simplex[D] = (xc, fc);
            } else {
                let x_best = simplex[0].0;
                for s in simplex.iter_mut().skip(1) {
                    s.0 = lerp(&x_best, &s.0, 0.5);
                    s.1 = f(&s.0);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    simplex[0]
}

/// Standardises `x` to z = (x − m)/s (mean m, standard deviation s); None
/// when fewer than 3 finite values or no spread: no fit is meaningful.
fn standardise(x: &[f64]) -> Option<(Vec<f64>, f64, f64)> {
    if x.len() < 3 || x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let s = (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)).sqrt();
    if !(s > 1e-300) || !(s > 1e-12 * m.abs()) {
        return None;
    }
    Some((x.iter().map(|v| (v - m) / s).collect(), m, s))
}

/// Maximum-likelihood Gumbel fit F(x) = exp(−e^(−(x−μ)/σ)) of `x` (per-run
/// maxima). σ solves the profile equation σ = x̄ − Σ xᵢ e^(−xᵢ/σ) / Σ e^(−xᵢ/σ)
/// (by bisection, on standardised data), then μ = −σ ln(mean e^(−xᵢ/σ)).
/// Standard errors are the asymptotic ones from the Fisher information:
/// se(μ) = σ√(1.10867/n), se(σ) = σ√(0.60793/n).
/// [`EvFit::NAN`] for fewer than 3 values or no spread.
pub fn fit_gumbel(x: &[f64]) -> EvFit {
    let Some((z, m, s)) = standardise(x) else {
        return EvFit::NAN;
    };
    let n = z.len() as f64;
    let zbar = z.iter().sum::<f64>() / n;
    let zmax = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // g(σ) = σ − z̄ + Σ z e^{−(z−zmax)/σ} / Σ e^{−(z−zmax)/σ}; increasing,
    // negative at small σ, positive at large σ.
    let g = |sig: f64| {
        let (mut a, mut b) = (0.0, 0.0);
        for &v in &z {
            let w = (-(v - zmax) / sig).exp();
            a += v * w;
            b += w;
        }
        sig - zbar + a / b
    };
    let (mut lo, mut hi) = (1e-6, 10.0);
    while g(hi) < 0.0 && hi < 1e6 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
        if hi - lo < 1e-13 * hi {
            break;
        }
    }
    let sig = 0.5 * (lo + hi);
    let mean_w = z.iter().map(|v| (-(v - zmax) / sig).exp()).sum::<f64>() / n;
    let mu = zmax - sig * mean_w.ln();
    let nll = gev_nll(&z, mu, sig.ln(), 0.0) + n * s.ln();
    let (mu, sigma) = (m + s * mu, s * sig);
    EvFit {
        mu,
        sigma,
        xi: 0.0,
        se: [
            sigma * (1.108_67 / n).sqrt(),
            sigma * (0.607_93 / n).sqrt(),
            0.0,
        ],
        log_lik: -nll,
    }
}

/// Maximum-likelihood GEV fit of `x` (per-run maxima): Nelder–Mead on
/// (μ, ln σ, ξ) of the standardised data, started from the Gumbel fit and
/// from ξ = ±0.2, the best kept; ξ is confined to (−1, 1) (outside it the
/// MLE is not regular: Smith 1985). The Gumbel limit ξ → 0 is evaluated
/// by its own formula. Standard errors from the inverse of the numerical
/// Hessian of the negative log-likelihood (NaN when it is not positive
/// definite). [`EvFit::NAN`] for fewer than 3 values or no spread.
pub fn fit_gev(x: &[f64]) -> EvFit {
    let Some((z, m, s)) = standardise(x) else {
        return EvFit::NAN;
    };
    let n = z.len() as f64;
    let gum = fit_gumbel(&z);
    let f = |p: &[f64; 3]| {
        if !(p[2] > -1.0 && p[2] < 1.0) {
            return f64::INFINITY;
        }
        gev_nll(&z, p[0], p[1], p[2])
    };
    let mut best = ([gum.mu, gum.sigma.ln(), 0.0], f64::INFINITY);
    for xi0 in [0.0, 0.2, -0.2] {
        let x0 = [gum.mu, gum.sigma.ln(), xi0];
        if !f(&x0).is_finite() {
            continue;
        }
        let mut r = nelder_mead(&f, x0, [0.2, 0.2, 0.1], 1e-12, 4000);
        // A restart from the optimum guards against a collapsed simplex.
        r = nelder_mead(&f, r.0, [0.05, 0.05, 0.05], 1e-14, 4000);
        if r.1 < best.1 {
            best = r;
        }
    }
    let [mu, ls, xi] = best.0;
    let sig = ls.exp();
    // Standard errors in (μ, σ, ξ) of the standardised data: Hessian by
    // central differences in those coordinates.
    let g = |p: [f64; 3]| {
        if !(p[1] > 0.0) {
            return f64::INFINITY;
        }
        gev_nll(&z, p[0], p[1].ln(), p[2])
    };
    let p0 = [mu, sig, xi];
    let h = [1e-4, 1e-4 * sig, 1e-4];
    let mut hess = nalgebra::Matrix3::<f64>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            let at = |di: f64, dj: f64| {
                let mut p = p0;
                p[i] += di * h[i];
                p[j] += dj * h[j];
                g(p)
            };
            hess[(i, j)] = (at(1.0, 1.0) - at(1.0, -1.0) - at(-1.0, 1.0) + at(-1.0, -1.0))
                / (4.0 * h[i] * h[j]);
        }
    }
    let se = match hess.try_inverse() {
        Some(inv) if (0..3).all(|i| inv[(i, i)] > 0.0) => [
            s * inv[(0, 0)].sqrt(),
            s * inv[(1, 1)].sqrt(),
            inv[(2, 2)].sqrt(),
        ],
        _ => [f64::NAN; 3],
    };
    EvFit {
        mu: m + s * mu,
        sigma: s * sig,
        xi,
        se,
        log_lik: -(best.1 + n * s.ln()),
    }
}

/// Anderson–Darling statistic A² = −n − (1/n) Σ (2i − 1)[ln F(x₍ᵢ₎) +
/// ln(1 − F(x₍ₙ₊₁₋ᵢ₎))] of `x` against `fit`. It weighs the tails, where a
/// safety limit lies. With parameters estimated from the same data, the
/// Gumbel fit is rejected at 5 % when A²(1 + 0.2/√n) > 0.757 (Stephens
/// 1977); the same threshold is a rough guide for the GEV. NaN for no data
/// or a NaN fit.
pub fn anderson_darling(x: &[f64], fit: &EvFit) -> f64 {
    if x.is_empty() || fit.mu.is_nan() {
        return f64::NAN;
    }
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    // Clamp so a point outside a bounded fit's support gives a large but
    // finite statistic.
    let eps = 1e-300;
    let mut s = 0.0;
    for i in 0..n {
        let fi = fit.cdf(v[i]).clamp(eps, 1.0);
        let sj = fit.exceedance(v[n - 1 - i]).clamp(eps, 1.0);
        s += (2 * i + 1) as f64 * (fi.ln() + sj.ln());
    }
    -(n as f64) - s / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantile_inverts_the_cdf() {
        for &p in &[1e-9, 1e-4, 0.01, 0.025, 0.3, 0.5, 0.8, 0.975, 0.999] {
            let z = normal_quantile(p);
            assert!((normal_cdf(z) - p).abs() < 2e-7 * p.max(1e-3), "p = {p}");
        }
        assert!((two_sided_z(0.95) - 1.959_964).abs() < 1e-6);
        assert!((reliability_index(1.349_898e-3) - 3.0).abs() < 1e-5);
    }

    #[test]
    fn quantile_ranks_match_the_binomial_by_hand() {
        // Bin(20, 0.95): P(B ≤ 16) = 0.0159, P(B ≤ 17) = 0.0755 > α; no
        // upper bound (0.95^20 = 0.358 > α).
        assert_eq!(quantile_ci_ranks(20, 0.95, 0.95), (Some(17), None));
        // Bin(100, 0.95): P(B ≤ 89) = 0.0115, P(B ≥ 99) = 0.0371: total
        // 0.0486 ≤ 0.05 and nearer (0.025, 0.025) than (91, 100) with
        // tails 0.0282 and 0.0059 (values from exact binomial sums).
        assert_eq!(quantile_ci_ranks(100, 0.95, 0.95), (Some(90), Some(99)));
        let c = quantile_ci_coverage(100, 0.95, 0.95);
        assert!((c - 0.951_446_380_6).abs() < 1e-9, "{c}");
        // The median of 10: P(B ≤ 1) = 11/1024 = P(B ≥ 9); P(B ≤ 2) =
        // 56/1024 alone exceeds α.
        assert_eq!(quantile_ci_ranks(10, 0.5, 0.95), (Some(2), Some(9)));
        let c = quantile_ci_coverage(10, 0.5, 0.95);
        assert!((c - (1.0 - 22.0 / 1024.0)).abs() < 1e-12);
        // Wilks: 59 samples give an upper bound at 95 % (0.95^59 = 0.0485).
        assert_eq!(quantile_ci_ranks(58, 0.95, 0.95), (Some(52), None));
        assert_eq!(quantile_ci_ranks(59, 0.95, 0.95), (Some(50), Some(59)));
    }
}
