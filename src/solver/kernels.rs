//! Small dense kernels shared by the coupled step and the support points:
//! the step's dot products and updates over the k modes, written so that
//! they vectorise (four independent partial sums) while staying
//! deterministic (a fixed summation order, no FMA).

/// y += α·x.
#[inline(always)]
pub(crate) fn axpy(y: &mut [f64], alpha: f64, x: &[f64]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// x·y, in four independent partial sums so that it vectorises.
#[inline(always)]
pub(crate) fn dot(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    let mut acc = [0.0; 4];
    let (xc, yc) = (x.chunks_exact(4), y.chunks_exact(4));
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (a, b) in xc.zip(yc) {
        for l in 0..4 {
            acc[l] += a[l] * b[l];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (a, b) in xr.iter().zip(yr) {
        s += a * b;
    }
    s
}

/// out[t·k + s] = Σ_j (x[t·n_j + j]·a[j·k + s] + y[t·n_j + j]·b[j·k + s]),
/// the sum taken over j ascending from 0.0, each term formed as
/// (x·a + y·b) before it is added: for n_t rows of two load histories x,
/// y (n_t × n_j) and two influence matrices a, b (n_j × k). The wind's
/// modal load history is this product (docs/DESIGN.md §4.3).
///
/// Tiles of 4 rows × 8 columns keep their sums in registers over the whole
/// j loop; the order of every operation is that of the plain triple loop,
/// so the result is bit for bit the same (no FMA).
pub(crate) fn rank2_product(
    x: &[f64],
    y: &[f64],
    a: &[f64],
    b: &[f64],
    (nt, nj, k): (usize, usize, usize),
    out: &mut [f64],
) {
    assert!(x.len() >= nt * nj && y.len() >= nt * nj);
    assert!(a.len() >= nj * k && b.len() >= nj * k && out.len() >= nt * k);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { rank2_product_avx2(x, y, a, b, (nt, nj, k), out) };
    }
    rank2_product_body(x, y, a, b, (nt, nj, k), out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn rank2_product_avx2(
    x: &[f64],
    y: &[f64],
    a: &[f64],
    b: &[f64],
    dims: (usize, usize, usize),
    out: &mut [f64],
) {
    rank2_product_body(x, y, a, b, dims, out)
}

#[inline(always)]
fn rank2_product_body(
    x: &[f64],
    y: &[f64],
    a: &[f64],
    b: &[f64],
    (nt, nj, k): (usize, usize, usize),
    out: &mut [f64],
) {
    const R: usize = 4;
    const C: usize = 8;
    let mut t0 = 0;
    while t0 + R <= nt {
        let mut s0 = 0;
        while s0 + C <= k {
            let mut acc = [[0.0f64; C]; R];
            for j in 0..nj {
                let aj: &[f64; C] = a[j * k + s0..j * k + s0 + C].try_into().unwrap();
                let bj: &[f64; C] = b[j * k + s0..j * k + s0 + C].try_into().unwrap();
                for (r, acc_r) in acc.iter_mut().enumerate() {
                    let (xr, yr) = (x[(t0 + r) * nj + j], y[(t0 + r) * nj + j]);
                    for c in 0..C {
                        acc_r[c] += xr * aj[c] + yr * bj[c];
                    }
                }
            }
            for (r, acc_r) in acc.iter().enumerate() {
                out[(t0 + r) * k + s0..(t0 + r) * k + s0 + C].copy_from_slice(acc_r);
            }
            s0 += C;
        }
        for t in t0..t0 + R {
            rank2_row(x, y, a, b, (t, nj, k), s0, out);
        }
        t0 += R;
    }
    for t in t0..nt {
        rank2_row(x, y, a, b, (t, nj, k), 0, out);
    }
}

/// Row t of [`rank2_product`] from column `s0` on, plainly.
#[inline(always)]
fn rank2_row(
    x: &[f64],
    y: &[f64],
    a: &[f64],
    b: &[f64],
    (t, nj, k): (usize, usize, usize),
    s0: usize,
    out: &mut [f64],
) {
    let row = &mut out[t * k + s0..(t + 1) * k];
    row.fill(0.0);
    for j in 0..nj {
        let (xt, yt) = (x[t * nj + j], y[t * nj + j]);
        let (aj, bj) = (&a[j * k + s0..(j + 1) * k], &b[j * k + s0..(j + 1) * k]);
        for ((o, &ai), &bi) in row.iter_mut().zip(aj).zip(bj) {
            *o += xt * ai + yt * bi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank2_product_is_the_plain_triple_loop_bit_for_bit() {
        // Sizes with remainders in both tile directions.
        for &(nt, nj, k) in &[(0, 3, 5), (1, 1, 1), (7, 5, 19), (9, 31, 81), (4, 2, 8)] {
            let f = |i: usize, s: f64| (i as f64 * s).sin() * 1e3;
            let x: Vec<f64> = (0..nt * nj).map(|i| f(i, 0.37) - 3.0).collect();
            let y: Vec<f64> = (0..nt * nj).map(|i| f(i, 1.13) * 0.7).collect();
            let a: Vec<f64> = (0..nj * k).map(|i| (i as f64 * 0.71).cos()).collect();
            let b: Vec<f64> = (0..nj * k)
                .map(|i| (i as f64 * 0.29).sin() * 1e-3)
                .collect();
            let mut want = vec![0.0; nt * k];
            for t in 0..nt {
                for j in 0..nj {
                    for s in 0..k {
                        want[t * k + s] +=
                            x[t * nj + j] * a[j * k + s] + y[t * nj + j] * b[j * k + s];
                    }
                }
            }
            let mut got = vec![f64::NAN; nt * k];
            rank2_product(&x, &y, &a, &b, (nt, nj, k), &mut got);
            let same = want
                .iter()
                .zip(&got)
                .all(|(w, g)| w.to_bits() == g.to_bits());
            assert!(same, "nt {nt} nj {nj} k {k}");
            if nt * k > 0 {
                // A planted change of one term is seen.
                let mut a2 = a.clone();
                a2[0] *= 1.0 + 1e-9;
                let mut got2 = vec![0.0; nt * k];
                rank2_product(&x, &y, &a2, &b, (nt, nj, k), &mut got2);
                assert!(got2.iter().zip(&got).any(|(p, q)| p != q));
            }
        }
    }
}
