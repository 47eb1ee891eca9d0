//! Verification of the statistics behind the verdicts (docs/DESIGN.md §7,
//! "Confidence and reliability"; §8.5): on known distributions, over many
//! repeats, the actual coverage of the quantile and exceedance intervals,
//! and the recovery of known GEV/Gumbel parameters by the MLE fits.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp, Gumbel, Normal};
use vbcv::aggregate::{Z95, wilson_interval};
use vbcv::reliability::{
    anderson_darling, fit_gev, fit_gumbel, normal_quantile, quantile_ci, quantile_ci_coverage,
};

/// Repeats of every coverage experiment.
const REPEATS: usize = 4000;

/// A GEV draw by inversion: x = μ + σ((−ln U)^(−ξ) − 1)/ξ.
fn gev_draw(rng: &mut ChaCha8Rng, mu: f64, sigma: f64, xi: f64) -> f64 {
    let u: f64 = rng.random::<f64>().clamp(1e-300, 1.0 - 1e-16);
    let y = -u.ln();
    if xi.abs() < 1e-12 {
        mu - sigma * y.ln()
    } else {
        mu + sigma * (y.powf(-xi) - 1.0) / xi
    }
}

/// Coverage of the distribution-free p95 interval on three distributions
/// with closed-form quantiles, against the nominal 95 % and the exact
/// binomial coverage of the chosen ranks.
#[test]
fn quantile_interval_coverage_is_nominal() {
    let p = 0.95;
    let level = 0.95;
    // (name, sampler, true p-quantile)
    let normal = Normal::new(1.0, 0.3).unwrap();
    let exp = Exp::new(2.0).unwrap();
    let gum = Gumbel::new(0.5, 0.2).unwrap();
    let q_normal = 1.0 + 0.3 * normal_quantile(p);
    let q_exp = -(1.0f64 - p).ln() / 2.0;
    let q_gum = 0.5 - 0.2 * (-(p.ln())).ln();
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    for n in [72usize, 100, 200, 500] {
        let exact = quantile_ci_coverage(n, p, level);
        for (name, q) in [("normal", q_normal), ("exp", q_exp), ("gumbel", q_gum)] {
            let mut hit = 0usize;
            for _ in 0..REPEATS {
                let mut x: Vec<f64> = (0..n)
                    .map(|_| match name {
                        "normal" => normal.sample(&mut rng),
                        "exp" => exp.sample(&mut rng),
                        _ => gum.sample(&mut rng),
                    })
                    .collect();
                x.sort_by(f64::total_cmp);
                let (lo, hi) = quantile_ci(&x, p, level);
                assert!(
                    lo.is_finite() && hi.is_finite(),
                    "n = {n}: both bounds resolvable"
                );
                if lo <= q && q <= hi {
                    hit += 1;
                }
            }
            let cov = hit as f64 / REPEATS as f64;
            // Monte Carlo standard error of a proportion near 0.95 over
            // 4000 repeats: 0.0034.
            let se = (exact * (1.0 - exact) / REPEATS as f64).sqrt();
            println!(
                "p95 CI, {name}, n = {n}: coverage {cov:.4} (exact {exact:.4}, nominal {level})"
            );
            assert!((cov - level).abs() <= 0.02, "{name} n={n}: {cov}");
            assert!(
                (cov - exact).abs() <= 4.0 * se,
                "{name} n={n}: {cov} vs {exact}"
            );
        }
    }
}

/// With too few samples the upper bound of p95 is not resolvable (NaN),
/// never invented: below Wilks' 59 samples at 95 %.
#[test]
fn unresolvable_bounds_are_nan() {
    let x: Vec<f64> = (0..20).map(|i| i as f64).collect();
    let (lo, hi) = quantile_ci(&x, 0.95, 0.95);
    assert_eq!(lo, 16.0); // X₍₁₇₎
    assert!(hi.is_nan());
    let x: Vec<f64> = (0..59).map(|i| i as f64).collect();
    assert_eq!(quantile_ci(&x, 0.95, 0.95).1, 58.0); // the maximum
}

/// Coverage of the Wilson interval of an exceedance probability (the
/// `_exceed_lo/_hi` columns and the exceedance rule's verdict).
#[test]
fn exceedance_interval_coverage_is_nominal() {
    let mut rng = ChaCha8Rng::seed_from_u64(1404);
    for n in [100u64, 200, 500] {
        for pt in [0.05, 0.1, 0.3, 0.5] {
            let mut hit = 0usize;
            for _ in 0..REPEATS {
                let k = (0..n).filter(|_| rng.random::<f64>() < pt).count() as u64;
                let (lo, hi) = wilson_interval(k, n, Z95);
                if lo <= pt && pt <= hi {
                    hit += 1;
                }
            }
            let cov = hit as f64 / REPEATS as f64;
            println!("Wilson, n = {n}, p = {pt}: coverage {cov:.4}");
            assert!((cov - 0.95).abs() <= 0.02, "n={n} p={pt}: {cov}");
        }
    }
}

/// The GEV MLE recovers known parameters: over repeats, each estimate lies
/// within 1.96 of its own standard error of the truth about 95 % of the
/// time, the estimates are unbiased to within their spread, and the
/// standard errors match the spread of the estimates.
#[test]
fn gev_fit_recovers_known_parameters() {
    let reps = 300;
    let n = 400;
    for (mu, sigma, xi) in [(1.0, 0.5, 0.1), (0.2, 0.05, -0.2), (3.0, 1.0, 0.0)] {
        let mut rng = ChaCha8Rng::seed_from_u64(7 + (xi * 100.0) as u64);
        let truth = [mu, sigma, xi];
        let mut within = [0usize; 3];
        let mut est: Vec<[f64; 3]> = Vec::new();
        let mut ses: Vec<[f64; 3]> = Vec::new();
        for _ in 0..reps {
            let x: Vec<f64> = (0..n).map(|_| gev_draw(&mut rng, mu, sigma, xi)).collect();
            let f = fit_gev(&x);
            let th = [f.mu, f.sigma, f.xi];
            for k in 0..3 {
                assert!(f.se[k].is_finite() && f.se[k] > 0.0, "se {k}: {:?}", f.se);
                if (th[k] - truth[k]).abs() <= 1.96 * f.se[k] {
                    within[k] += 1;
                }
            }
            est.push(th);
            ses.push(f.se);
        }
        for k in 0..3 {
            let m = est.iter().map(|e| e[k]).sum::<f64>() / reps as f64;
            let sd =
                (est.iter().map(|e| (e[k] - m).powi(2)).sum::<f64>() / (reps - 1) as f64).sqrt();
            let mean_se = ses.iter().map(|s| s[k]).sum::<f64>() / reps as f64;
            let frac = within[k] as f64 / reps as f64;
            println!(
                "GEV ({mu}, {sigma}, {xi}) param {k}: mean {m:.5} (true {}), sd {sd:.5}, mean se {mean_se:.5}, within 1.96 se {frac:.3}",
                truth[k]
            );
            // 300 repeats: the binomial sd of a 95 % fraction is 0.013.
            assert!((frac - 0.95).abs() < 0.04, "param {k}: {frac}");
            // Bias below 3 standard errors of the mean of 300 estimates,
            // plus 2/n for ξ: its MLE has a known O(1/n) bias (measured
            // −0.0065 at ξ = −0.2, n = 400).
            let allowance = if k == 2 { 2.0 / n as f64 } else { 0.0 };
            assert!(
                (m - truth[k]).abs() < 3.0 * sd / (reps as f64).sqrt() + allowance,
                "param {k}: {m}"
            );
            assert!(
                (mean_se / sd - 1.0).abs() < 0.15,
                "param {k}: se {mean_se} vs sd {sd}"
            );
        }
    }
}

/// The Gumbel MLE recovers (μ, σ) with its asymptotic standard errors, and
/// the GEV fit of Gumbel data finds ξ near 0 (the ξ → 0 limit).
#[test]
fn gumbel_fit_and_the_xi_to_zero_limit() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let g = Gumbel::new(2.0, 0.3).unwrap();
    let reps = 300;
    let n = 300;
    let mut within = [0usize; 2];
    let mut xi_within = 0usize;
    for _ in 0..reps {
        let x: Vec<f64> = (0..n).map(|_| g.sample(&mut rng)).collect();
        let f = fit_gumbel(&x);
        if (f.mu - 2.0).abs() <= 1.96 * f.se[0] {
            within[0] += 1;
        }
        if (f.sigma - 0.3).abs() <= 1.96 * f.se[1] {
            within[1] += 1;
        }
        let e = fit_gev(&x);
        if e.xi.abs() <= 1.96 * e.se[2] {
            xi_within += 1;
        }
        // The GEV nests the Gumbel: its maximised likelihood is never lower.
        assert!(
            e.log_lik >= f.log_lik - 1e-6,
            "{} < {}",
            e.log_lik,
            f.log_lik
        );
    }
    for (k, w) in within.iter().enumerate() {
        let frac = *w as f64 / reps as f64;
        println!("Gumbel param {k}: within 1.96 se {frac:.3}");
        assert!((frac - 0.95).abs() < 0.04, "param {k}: {frac}");
    }
    let frac = xi_within as f64 / reps as f64;
    println!("GEV ξ of Gumbel data within 1.96 se of 0: {frac:.3}");
    assert!((frac - 0.95).abs() < 0.04, "{frac}");
}

/// The fitted exceedance probability and the Anderson–Darling statistic:
/// P(X > x) of a fit to a large sample matches the closed form, and A²
/// separates a fitting model from a wrong one.
#[test]
fn fitted_exceedance_and_goodness_of_fit() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mu, sigma, xi) = (1.0, 0.5, 0.1);
    let x: Vec<f64> = (0..20_000)
        .map(|_| gev_draw(&mut rng, mu, sigma, xi))
        .collect();
    let f = fit_gev(&x);
    let limit = 4.0;
    let exact = 1.0 - (-(1.0 + xi * (limit - mu) / sigma).powf(-1.0 / xi)).exp();
    let pf = f.exceedance(limit);
    println!("P(X > {limit}): fit {pf:.3e}, exact {exact:.3e}");
    assert!((pf / exact - 1.0).abs() < 0.15, "{pf} vs {exact}");
    // Gumbel data: A² of the Gumbel fit is small; of exponential data,
    // the Gumbel fit is rejected (A²(1 + 0.2/√n) > 0.757).
    let n = 200;
    let g: Vec<f64> = (0..n)
        .map(|_| Gumbel::new(0.0, 1.0).unwrap().sample(&mut rng))
        .collect();
    let e: Vec<f64> = (0..n)
        .map(|_| Exp::new(1.0).unwrap().sample(&mut rng))
        .collect();
    let adj = 1.0 + 0.2 / (n as f64).sqrt();
    let a_g = anderson_darling(&g, &fit_gumbel(&g)) * adj;
    let a_e = anderson_darling(&e, &fit_gumbel(&e)) * adj;
    println!("A² Gumbel data {a_g:.3}, exponential data {a_e:.3}");
    assert!(a_g < 0.757, "{a_g}");
    assert!(a_e > 0.757, "{a_e}");
}
