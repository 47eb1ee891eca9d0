//! Frequency windows of the sparse eigensolver on the two verification
//! models: a 40-element simply supported beam (239 DOFs) and the default
//! act-truss on rigid supports (1152 DOFs, a cluster of some forty
//! cross-beam twist modes at 28.11–28.14 Hz). Every window up to the top of
//! the spectrum must return every mode it holds: the count is checked
//! against the Sturm count and against a dense solve, the residuals and the
//! mass-orthonormality against round-off, the eigenvalues against the
//! dense solve.
//!
//! The dense reference computes `μ = 1/ω²` of `L⁻¹ M L⁻ᵀ` with an absolute
//! error of about `ε μ_max`, so its relative error grows towards the top of
//! the spectrum (even after a Rayleigh-quotient refinement); the eigenvalues
//! are compared in bands of `ω²_i / ω²_1`, each with its own tolerance.
//!
//! These tests take about 20 s in release mode on a 2-core machine (the
//! dense act-truss reference, 1152 DOFs, and its 2000 Hz window dominate).

use crate::support::cli::scratch;
use std::path::Path;

use faer::sparse::SparseColMat;
use vbcv::input::load_case;
use vbcv::prepare::{PreparedBridge, prepare_bridge};
use vbcv::reduction::eigen::{
    EigenPairs, LanczosOptions, eigenpairs_below_sparse, eigenvalue_count_below,
    lowest_eigenpairs_dense, lowest_eigenpairs_sparse,
};
use vbcv::reduction::modal::{ModeRequest, modal_analysis};

/// Bands of `ω²_i / ω²_1` for the eigenvalue comparison: the dense
/// reference loses relative accuracy towards the top of the spectrum.
const BANDS: [f64; 5] = [1e2, 1e4, 1e6, 1e8, f64::INFINITY];

/// Tolerances of one model: componentwise residual, `|ΦᵀMΦ − I|`, and the
/// relative eigenvalue difference to the dense reference in each band.
struct Tolerances {
    residual: f64,
    orthogonality: f64,
    bands: [f64; 5],
}

// Each tolerance is about 4× the worst value measured on the development
// machine (given in brackets), so a 10× larger error fails.

/// The beam [residual 3.7e-14, |ΦᵀMΦ − I| 2.3e-13; relative to the dense
/// reference by band 6.4e-12, 4.0e-14, 3.0e-11, 1.6e-6, no mode].
const BEAM_TOL: Tolerances = Tolerances {
    residual: 1.5e-13,
    orthogonality: 1e-12,
    bands: [2.5e-11, 1.6e-13, 1.2e-10, 6.4e-6, 6.4e-6],
};

/// The act-truss windows [residual 5.2e-12 (the slices of the twist
/// cluster converge to `tol`, the others to round-off), |ΦᵀMΦ − I| 2.6e-10;
/// by band 3.2e-12, 4.3e-14, 1.1e-13, no mode, no mode].
const TRUSS_WINDOW_TOL: Tolerances = Tolerances {
    residual: 2e-11,
    orthogonality: 1e-9,
    bands: [1.3e-11, 1.8e-13, 4.4e-13, 4.4e-13, 4.4e-13],
};

/// The act-truss's 300 lowest modes (one shift, as before) [residual
/// 1.9e-11, |ΦᵀMΦ − I| 5.1e-15; by band 3.2e-12, 4.6e-14, no mode].
const TRUSS_COUNT_TOL: Tolerances = Tolerances {
    residual: 8e-11,
    orthogonality: 2e-14,
    bands: [1.3e-11, 1.9e-13, 1.9e-13, 1.9e-13, 1.9e-13],
};

fn w2(hz: f64) -> f64 {
    (2.0 * std::f64::consts::PI * hz).powi(2)
}

/// The verification beam of `grids/beam.toml` with 40 elements.
fn beam40() -> PreparedBridge {
    let dir = scratch("eigwin", "beam40");
    let file = dir.join("beam40.toml");
    std::fs::write(
        &file,
        "[case.bridge]\nmodel = \"beam\"\nspan = 25.0\nEI = 8.535e10\n\
         mass_per_length = 2303.0\nelements = 40\ndamping_ratio = 0.0\n",
    )
    .expect("write beam");
    let case = load_case(&file).expect("beam case");
    let b = prepare_bridge(&case.bridge).expect("beam builds");
    let _ = std::fs::remove_dir_all(&dir);
    b
}

fn act_truss() -> PreparedBridge {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/act_truss_rigid.toml");
    let case = load_case(&path).expect("act-truss case");
    prepare_bridge(&case.bridge).expect("act-truss builds")
}

fn spmv(a: &SparseColMat<usize, f64>, x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    vbcv::model::assembly::sparse_mul(a, x, &mut y);
    y
}

/// `|A| |x|`, the scale of the round-off in `A x`.
fn abs_mul(a: &SparseColMat<usize, f64>, x: &[f64]) -> Vec<f64> {
    let sym = a.symbolic();
    let mut y = vec![0.0; x.len()];
    for (j, xj) in x.iter().enumerate() {
        for p in sym.col_ptr()[j]..sym.col_ptr()[j + 1] {
            y[sym.row_idx()[p]] += a.val()[p].abs() * xj.abs();
        }
    }
    y
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Worst componentwise residual `‖D(Kφ − ω²Mφ)‖ / (‖D|K||φ|‖ +
/// ω²‖D|M||φ|‖)` (the scale of the round-off in forming it; the Jacobi
/// scaling `D = diag(K)^{-1/2}` makes it unit-independent), and worst
/// `|ΦᵀMΦ − I|`.
fn quality(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    p: &EigenPairs,
) -> (f64, f64) {
    let n = k.nrows();
    let d: Vec<f64> = vbcv::model::assembly::diagonal(k)
        .iter()
        .map(|x| 1.0 / x.sqrt())
        .collect();
    let cols: Vec<Vec<f64>> = (0..p.vectors.ncols())
        .map(|c| (0..n).map(|i| p.vectors[(i, c)]).collect())
        .collect();
    let mcols: Vec<Vec<f64>> = cols.iter().map(|x| spmv(m, x)).collect();
    let mut res = 0.0_f64;
    for ((x, mx), &l) in cols.iter().zip(&mcols).zip(&p.eigenvalues) {
        let kx = spmv(k, x);
        let r: Vec<f64> = (0..n).map(|i| d[i] * (kx[i] - l * mx[i])).collect();
        let ak = abs_mul(k, x);
        let am = abs_mul(m, x);
        let sak: Vec<f64> = (0..n).map(|i| d[i] * ak[i]).collect();
        let sam: Vec<f64> = (0..n).map(|i| d[i] * am[i]).collect();
        res = res.max(norm(&r) / (norm(&sak) + l.abs() * norm(&sam)));
    }
    let mut orth = 0.0_f64;
    for (a, x) in cols.iter().enumerate() {
        for (b, mx) in mcols.iter().enumerate().skip(a) {
            let g: f64 = x.iter().zip(mx).map(|(u, v)| u * v).sum();
            orth = orth.max((g - if a == b { 1.0 } else { 0.0 }).abs());
        }
    }
    (res, orth)
}

/// All eigenvalues of the model, densely, each refined to the Rayleigh
/// quotient `φᵀKφ / φᵀMφ` of its dense vector (the dense `1/μ` loses
/// relative accuracy towards the top of the spectrum; the quotient's error
/// is quadratic in the vector's).
fn dense_all(b: &PreparedBridge) -> Vec<f64> {
    let (k, m) = (&b.assembled.stiffness, &b.assembled.mass);
    let n = k.nrows();
    let p = lowest_eigenpairs_dense(k.to_dense().as_ref(), m.to_dense().as_ref(), n)
        .expect("dense reference");
    let mut rq: Vec<f64> = (0..n)
        .map(|c| {
            let x: Vec<f64> = (0..n).map(|i| p.vectors[(i, c)]).collect();
            let (kx, mx) = (spmv(k, &x), spmv(m, &x));
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(u, v)| u * v).sum::<f64>();
            dot(&x, &kx) / dot(&x, &mx)
        })
        .collect();
    rq.sort_by(f64::total_cmp);
    rq
}

/// Checks one solution against the dense eigenvalues `exact` (ascending):
/// the same number of modes as the dense solve and the Sturm count put
/// below `cut` (if given), the residuals, the orthonormality and the
/// eigenvalues, each within `tol`.
fn check(
    what: &str,
    b: &PreparedBridge,
    p: &EigenPairs,
    exact: &[f64],
    cut: Option<f64>,
    tol: &Tolerances,
) {
    let (k, m) = (&b.assembled.stiffness, &b.assembled.mass);
    if let Some(c) = cut {
        let dense_count = exact.iter().filter(|&&l| l <= c).count();
        assert_eq!(p.eigenvalues.len(), dense_count, "{what}: modes vs dense");
        let sturm = eigenvalue_count_below(k.as_ref(), m.as_ref(), c).expect("Sturm count");
        assert_eq!(p.eigenvalues.len(), sturm, "{what}: modes vs Sturm count");
    }
    assert_eq!(p.vectors.ncols(), p.eigenvalues.len());
    let (res, orth) = quality(k, m, p);
    let l1 = exact[0];
    let mut worst = [0.0_f64; 5];
    for (i, (&l, &e)) in p.eigenvalues.iter().zip(exact).enumerate() {
        let rel = (l - e).abs() / e;
        let band = BANDS.iter().position(|&top| e < top * l1).unwrap_or(4);
        worst[band] = worst[band].max(rel);
        assert!(
            rel <= tol.bands[band],
            "{what}: mode {}: ω² = {l:e} vs dense {e:e} (relative {rel:e})",
            i + 1
        );
    }
    eprintln!(
        "{what}: {} modes, residual {res:.2e}, |ΦᵀMΦ − I| {orth:.2e}, relative to dense by band \
         {:?}",
        p.eigenvalues.len(),
        worst.map(|w| format!("{w:.1e}"))
    );
    assert!(res <= tol.residual, "{what}: residual {res:e}");
    assert!(orth <= tol.orthogonality, "{what}: |ΦᵀMΦ − I| = {orth:e}");
}

#[test]
fn beam_windows_up_to_the_top_of_the_spectrum() {
    let b = beam40();
    let (k, m) = (&b.assembled.stiffness, &b.assembled.mass);
    let n = k.nrows();
    assert_eq!(n, 239);
    let exact = dense_all(&b);
    let opts = LanczosOptions::default();
    // 2000 Hz, the window of the report; 5000 Hz failed before with
    // NoConvergence { converged: 33, requested: 64, .. }; the whole spectrum.
    let top = exact[n - 1];
    for (what, cut) in [
        ("beam ≤ 2000 Hz", w2(2000.0)),
        ("beam ≤ 5000 Hz", w2(5000.0)),
        ("beam, whole spectrum", 1.01 * top),
    ] {
        let p = eigenpairs_below_sparse(k.as_ref(), m.as_ref(), cut, &opts).expect(what);
        check(what, &b, &p, &exact, Some(cut), &BEAM_TOL);
    }
    assert_eq!(
        eigenpairs_below_sparse(k.as_ref(), m.as_ref(), 1.01 * top, &opts)
            .expect("all")
            .eigenvalues
            .len(),
        n
    );
    // As many modes as it has (fewer than 300), by count.
    let p = lowest_eigenpairs_sparse(k.as_ref(), m.as_ref(), n, &opts).expect("count");
    check(
        "beam, all 239 by count",
        &b,
        &p,
        &exact,
        Some(1.01 * top),
        &BEAM_TOL,
    );
    // The CLI path: modal analysis with a cut-off.
    let basis = modal_analysis(&b.model, &b.assembled, ModeRequest::MaxFrequency(2000.0))
        .expect("modal analysis up to 2000 Hz");
    assert_eq!(
        basis.len(),
        exact.iter().filter(|&&l| l <= w2(2000.0)).count()
    );
}

#[test]
fn act_truss_windows_and_the_twist_cluster() {
    let b = act_truss();
    let (k, m) = (&b.assembled.stiffness, &b.assembled.mass);
    let n = k.nrows();
    let exact = dense_all(&b);
    let top = exact[n - 1];
    assert!(top > w2(2000.0), "the spectrum reaches past 2000 Hz");
    let opts = LanczosOptions::default();
    for (what, cut) in [
        ("act-truss ≤ 120 Hz", w2(120.0)),
        ("act-truss ≤ 2000 Hz", w2(2000.0)),
    ] {
        let p = eigenpairs_below_sparse(k.as_ref(), m.as_ref(), cut, &opts).expect(what);
        check(what, &b, &p, &exact, Some(cut), &TRUSS_WINDOW_TOL);
        // Every mode of the cross-beam twist cluster.
        let in_cluster = |v: &[f64]| {
            v.iter()
                .filter(|&&l| l > w2(28.10) && l < w2(28.15))
                .count()
        };
        let cluster = in_cluster(&exact);
        assert!(cluster >= 10, "cluster of {cluster}");
        assert_eq!(in_cluster(&p.eigenvalues), cluster, "{what}: cluster");
    }
    let p = lowest_eigenpairs_sparse(k.as_ref(), m.as_ref(), 300, &opts).expect("300 modes");
    // None missed: the 300th eigenvalue is the dense one (checked in
    // `check`), and the Sturm count just above it is 300.
    check(
        "act-truss, 300 modes",
        &b,
        &p,
        &exact,
        None,
        &TRUSS_COUNT_TOL,
    );
    let cut = 0.5 * (exact[299] + exact[300]);
    assert_eq!(
        eigenvalue_count_below(k.as_ref(), m.as_ref(), cut).expect("Sturm"),
        300
    );
    let basis = modal_analysis(&b.model, &b.assembled, ModeRequest::MaxFrequency(120.0))
        .expect("modal analysis up to 120 Hz");
    assert_eq!(
        basis.len(),
        exact.iter().filter(|&&l| l <= w2(120.0)).count()
    );
}

#[test]
fn sturm_count_matches_the_dense_spectrum() {
    let b = beam40();
    let (k, m) = (&b.assembled.stiffness, &b.assembled.mass);
    let exact = dense_all(&b);
    // Midpoints between distinct eigenvalues, and the ends.
    let mut probes = vec![0.5 * exact[0], 2.0 * exact[exact.len() - 1]];
    for w in exact.windows(2) {
        if w[1] > w[0] * (1.0 + 1e-3) {
            probes.push(0.5 * (w[0] + w[1]));
        }
    }
    for s in probes {
        let expect = exact.iter().filter(|&&l| l < s).count();
        let got = eigenvalue_count_below(k.as_ref(), m.as_ref(), s).expect("Sturm count");
        assert_eq!(got, expect, "σ = {s:e}");
    }
}
