//! Scale invariance of the eigensolvers: the 1:30 similitude model of the
//! act-truss (paper Table 2) has the prototype's frequencies times √30, and
//! an arbitrary symmetric diagonal rescaling of K and M (a change of DOF
//! units) leaves the eigenvalues unchanged.

use std::path::Path;

use faer::Mat;
use faer::sparse::SparseColMat;
use vbcv::input::load_case;
use vbcv::model::assembly::Assembled;
use vbcv::prepare::{PreparedBridge, prepare_bridge};
use vbcv::reduction::eigen::{
    LanczosOptions, eigenpairs_below_sparse, lowest_eigenpairs_dense, lowest_eigenpairs_sparse,
};
use vbcv::reduction::modal::{ModeRequest, modal_analysis};

fn prototype() -> PreparedBridge {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/reference_crossing.toml");
    let case = load_case(&path).expect("reference crossing");
    prepare_bridge(&case.bridge).expect("act-truss builds")
}

/// `c · D A D` for a diagonal `D` (one factor per equation).
fn scaled(a: &SparseColMat<usize, f64>, d: &[f64], c: f64) -> SparseColMat<usize, f64> {
    let mut s = a.clone();
    let (col_ptr, row_idx) = {
        let sym = a.symbolic();
        (sym.col_ptr().to_vec(), sym.row_idx().to_vec())
    };
    let val = s.val_mut();
    for j in 0..a.ncols() {
        for p in col_ptr[j]..col_ptr[j + 1] {
            val[p] *= c * d[row_idx[p]] * d[j];
        }
    }
    s
}

/// max |ΦᵀMΦ − I|.
fn orth_error(m: &SparseColMat<usize, f64>, phi: &Mat<f64>) -> f64 {
    let (n, k) = (phi.nrows(), phi.ncols());
    let sym = m.symbolic();
    let mut mphi = Mat::<f64>::zeros(n, k);
    for c in 0..k {
        for j in 0..n {
            for p in sym.col_ptr()[j]..sym.col_ptr()[j + 1] {
                mphi[(sym.row_idx()[p], c)] += m.val()[p] * phi[(j, c)];
            }
        }
    }
    let mut e = 0.0_f64;
    for a in 0..k {
        for b in 0..k {
            let g: f64 = (0..n).map(|i| phi[(i, a)] * mphi[(i, b)]).sum();
            e = e.max((g - if a == b { 1.0 } else { 0.0 }).abs());
        }
    }
    e
}

/// Deterministic factor in `[10^-4, 10^4]`, log-uniform-ish (SplitMix64).
fn factor(i: usize) -> f64 {
    let mut z = (i as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    let u = (z >> 11) as f64 / (1u64 << 53) as f64; // [0, 1)
    10f64.powf(8.0 * u - 4.0)
}

#[test]
fn similitude_model_has_prototype_frequencies_times_sqrt_scale() {
    let b = prototype();
    let proto = modal_analysis(&b.model, &b.assembled, ModeRequest::MaxFrequency(40.0))
        .expect("prototype modes");
    assert_eq!(proto.len(), 81);
    // Table 2 with c_l = 1/30, c_E = 1: translational stiffness × c_l,
    // rotational × c_l³ (coupling × c_l²); mass × c_l², rotational inertia
    // × c_l⁴ (coupling × c_l³). That is K' = c_l D K D, M' = c_l² D M D
    // with D = 1 on translations and c_l on rotations; ω'² = ω² / c_l.
    let cl = 1.0 / 30.0;
    let d: Vec<f64> = b
        .assembled
        .dof_map
        .dofs
        .iter()
        .map(|&(_, dof)| if dof < 3 { 1.0 } else { cl })
        .collect();
    assert!(d.iter().any(|&x| x != 1.0), "model has rotational DOFs");
    let model = Assembled {
        dof_map: b.assembled.dof_map.clone(),
        stiffness: scaled(&b.assembled.stiffness, &d, cl),
        mass: scaled(&b.assembled.mass, &d, cl * cl),
        link_damping: b.assembled.link_damping.clone(),
    };
    let sqrt_scale = 30f64.sqrt();
    let basis = modal_analysis(
        &b.model,
        &model,
        ModeRequest::MaxFrequency(40.0 * sqrt_scale),
    )
    .expect("scale-model modes (this failed with NoConvergence before)");
    assert_eq!(basis.len(), 81);
    for (p, m) in proto.modes.iter().zip(&basis.modes) {
        let rel = (m.frequency_hz / sqrt_scale - p.frequency_hz).abs() / p.frequency_hz;
        assert!(
            rel <= 1e-9,
            "mode {}: {} Hz (model) / √30 vs {} Hz (prototype): {rel:e}",
            p.index,
            m.frequency_hz,
            p.frequency_hz
        );
    }
    assert!(orth_error(&model.mass, &basis.shapes) < 1e-9);
}

#[test]
fn diagonal_rescaling_leaves_eigenvalues_unchanged() {
    let b = prototype();
    let (k, m) = (&b.assembled.stiffness, &b.assembled.mass);
    let n = k.nrows();
    let d: Vec<f64> = (0..n).map(factor).collect();
    let (lo, hi) = d
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(l, h), &x| (l.min(x), h.max(x)));
    assert!(lo < 2e-4 && hi > 5e3, "factors span {lo:e} … {hi:e}");
    let (ks, ms) = (scaled(k, &d, 1.0), scaled(m, &d, 1.0));
    let opts = LanczosOptions::default();
    let w2 = (2.0 * std::f64::consts::PI * 40.0f64).powi(2);
    let a = eigenpairs_below_sparse(k.as_ref(), m.as_ref(), w2, &opts).expect("original");
    let s = eigenpairs_below_sparse(ks.as_ref(), ms.as_ref(), w2, &opts).expect("rescaled");
    assert_eq!(a.eigenvalues.len(), 81);
    assert_eq!(s.eigenvalues.len(), a.eigenvalues.len());
    for (j, (x, y)) in a.eigenvalues.iter().zip(&s.eigenvalues).enumerate() {
        assert!((x - y).abs() <= 1e-9 * x, "mode {j}: {x} vs {y}");
    }
    assert!(orth_error(&ms, &s.vectors) < 1e-9);
    // Same for a fixed count, and for the dense path on a leading block.
    let a = lowest_eigenpairs_sparse(k.as_ref(), m.as_ref(), 30, &opts).expect("original");
    let s = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 30, &opts).expect("rescaled");
    for (j, (x, y)) in a.eigenvalues.iter().zip(&s.eigenvalues).enumerate() {
        assert!((x - y).abs() <= 1e-9 * x, "count mode {j}: {x} vs {y}");
    }
    let nd = 300;
    let dense = |a: &SparseColMat<usize, f64>| {
        let mut out = Mat::<f64>::zeros(nd, nd);
        let sym = a.symbolic();
        for j in 0..nd {
            for p in sym.col_ptr()[j]..sym.col_ptr()[j + 1] {
                let i = sym.row_idx()[p];
                if i < nd {
                    out[(i, j)] += a.val()[p];
                }
            }
        }
        out
    };
    let (kd, md, ksd, msd) = (dense(k), dense(m), dense(&ks), dense(&ms));
    let a = lowest_eigenpairs_dense(kd.as_ref(), md.as_ref(), 20).expect("dense original");
    let s = lowest_eigenpairs_dense(ksd.as_ref(), msd.as_ref(), 20).expect("dense rescaled");
    for (j, (x, y)) in a.eigenvalues.iter().zip(&s.eigenvalues).enumerate() {
        assert!((x - y).abs() <= 1e-9 * x, "dense mode {j}: {x} vs {y}");
    }
}
