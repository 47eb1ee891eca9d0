//! Generalised symmetric eigenproblems `K φ = ω² M φ` for structural dynamics.
//!
//! * [`lowest_eigenpairs_sparse`] / [`eigenpairs_below_sparse`]: shift-invert
//!   Lanczos (single vector, full M-reorthogonalisation with DGKS correction,
//!   thick restart) on sparse matrices. The operator `(K − σM)⁻¹ M` is applied
//!   through a sparse Cholesky factorisation with a fill-reducing ordering
//!   (AMD, or reverse Cuthill–McKee when that gives a smaller factor); no
//!   dense `n × n` matrix is ever formed. The Krylov dimension is
//!   `min(2·count + 20, #DOFs with mass)`; a thick restart keeps the `count`
//!   wanted Ritz vectors plus 80 % of the others. Converged Ritz vectors
//!   are purified (one more application of the operator) and refined by a
//!   final Rayleigh–Ritz step, then accepted only if the *true* residual
//!   `‖S(Kφ − ω²Mφ)‖ ≤ tol · ‖S(Kφ − σMφ)‖` holds. The iteration runs on
//!   the Jacobi-scaled pencil `(SKS, SMS)`, `S = diag(K − σM)^{-1/2}`, so
//!   results do not depend on the units of the DOFs (any symmetric diagonal
//!   rescaling of `K` and `M` gives the same eigenvalues up to rounding).
//! * Wide windows and large counts, whose top modes one shift at the bottom
//!   of the spectrum cannot resolve (their `θ = 1/(ω² − σ)` crowd near
//!   zero), are sliced: one `LDLᵀ` factorisation of the indefinite `K − σM`
//!   per slice of about [`SLICE_MODES`] modes, each slice checked by the
//!   Sturm count of its shifts ([`eigenvalue_count_below`]: the negative
//!   pivots of `K − σM` are the eigenvalues below `σ`).
//! * [`lowest_eigenpairs_dense`]: dense reference path for small models
//!   (`K = LLᵀ`, symmetric eigen-decomposition of `L⁻¹ M L⁻ᵀ`).
//! * [`SpdSolver`]: reusable sparse SPD factorisation for static solves.
//!
//! Conventions shared by all paths: eigenvalues are `ω²` in rad²/s² sorted
//! ascending, eigenvectors are the columns of an `n × k` matrix normalised so
//! that `ΦᵀMΦ = I`. Degrees of freedom without mass have an infinite
//! eigenvalue and are never returned. Input matrices are symmetric and stored
//! with both triangles (full compressed-sparse-column storage); `M` must be
//! positive semi-definite.
//!
//! Everything is sequential and deterministic (no random numbers, `Par::Seq`),
//! so results are bit-reproducible on a given machine.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::supernodal::SupernodalLltRef;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Accum, Conj, Mat, MatMut, MatRef, Par, Side, Spec};

/// Relative pivot threshold of the Cholesky factorisations (dimensionless).
///
/// A pivot `d_j` of the Jacobi-scaled matrix (i.e. `d_j / a_jj` of the
/// original one) below this value is treated as a numerically singular
/// matrix (mechanism) rather than accepted as a round-off-sized pivot.
const PIVOT_TOL: f64 = 1e-14;

/// Relative size of a new Lanczos direction (after reorthogonalisation,
/// compared with `‖(K − σM)⁻¹ M v‖_M`) below which the Krylov space is
/// considered invariant and a fresh deterministic direction is injected.
const BREAKDOWN_TOL: f64 = 1e-10;

/// Relative tolerance of the symmetry check of the input matrices.
const SYMMETRY_RTOL: f64 = 1e-10;

/// Absolute symmetry tolerance, relative to the largest entry of the matrix.
const SYMMETRY_ATOL: f64 = 1e-14;

/// Number of times the true-residual check may fail (with the cheap
/// estimate tightened 100× each time) before giving up with `NoConvergence`.
const MAX_FAILED_CHECKS: usize = 5;

/// Below this dimension only AMD is tried as fill-reducing ordering.
const RCM_MIN_DIM: usize = 200;

/// Generalised symmetric eigenpairs of `K φ = ω² M φ`.
#[derive(Clone, Debug)]
pub struct EigenPairs {
    /// Eigenvalues `ω²` in rad²/s², sorted ascending (angular frequency
    /// `ω = √ω²` in rad/s).
    pub eigenvalues: Vec<f64>,
    /// Mode shapes, `n × k` (one column per eigenvalue, same order), in the
    /// units of the degrees of freedom, normalised to unit modal mass:
    /// `ΦᵀMΦ = I` (so `ΦᵀKΦ = diag(ω²)`).
    pub vectors: Mat<f64>,
}

/// Errors of the eigen-solvers and of [`SpdSolver`].
#[derive(Debug, thiserror::Error)]
pub enum EigenError {
    /// `K − σM` (or `K`, or the matrix given to [`SpdSolver::factor`]) could
    /// not be Cholesky-factorised: it is singular (e.g. a mechanism /
    /// missing supports with `σ = 0`), indefinite (e.g. `σ` above the lowest
    /// eigenvalue), or `M` has a negative diagonal entry. `detail` says what
    /// failed and where.
    #[error("matrix is not positive definite: {detail}")]
    NotPositiveDefinite {
        /// Human-readable description of the failure.
        detail: String,
    },
    /// More modes were requested than can be returned: `available` counts the
    /// degrees of freedom that carry mass (modes of massless DOFs are
    /// infinite and never returned), or, if that is smaller, the numerical
    /// rank of the mass matrix found by the solver.
    #[error("{requested} modes requested but only {available} finite modes are available")]
    TooManyModes {
        /// Number of modes asked for.
        requested: usize,
        /// Number of finite modes that exist.
        available: usize,
    },
    /// Lanczos did not converge within `max_iterations` restart cycles.
    #[error(
        "Lanczos did not converge: {converged} of {requested} eigenpairs converged after {iterations} restart cycles"
    )]
    NoConvergence {
        /// Eigenpairs that met the tolerance in the last cycle.
        converged: usize,
        /// Eigenpairs that were asked for.
        requested: usize,
        /// Restart cycles performed.
        iterations: usize,
    },
    /// Spectrum slicing could not find every eigenvalue that the Sturm
    /// count puts below the cut-off, even with larger requests.
    #[error(
        "only {found} of the {expected} eigenvalues below ω² = {omega2:e} rad²/s² (Sturm count) \
         were found and verified"
    )]
    MissedModes {
        /// Eigenpairs found and verified, from the bottom of the window.
        found: usize,
        /// Eigenvalues in the window, by the Sturm count.
        expected: usize,
        /// Cut-off `ω²` (rad²/s²).
        omega2: f64,
    },
    /// Malformed input: non-square or inconsistent matrix sizes, non-finite
    /// entries, a matrix that is not stored symmetrically (both triangles
    /// are required), or invalid [`LanczosOptions`]. `detail` explains.
    #[error("invalid input: {detail}")]
    DimensionMismatch {
        /// Human-readable description of the problem.
        detail: String,
    },
}

/// Options of the shift-invert Lanczos solver.
///
/// Defaults (`LanczosOptions::default()`): `shift = 0.0`, `tol = 1e-9`,
/// `max_iterations = 300`.
#[derive(Clone, Copy, Debug)]
pub struct LanczosOptions {
    /// Spectral shift `σ` in rad²/s² (default `0.0`). The solver factorises
    /// `K − σM` with Cholesky, so `σ` must lie *below* the lowest eigenvalue.
    /// Use a negative shift (of the order of minus the lowest flexible `ω²`)
    /// when `K` is singular (rigid-body modes / mechanisms): `K − σM` is then
    /// SPD as long as `M` is positive definite on the rigid-body modes, and
    /// the near-zero eigenvalues are returned.
    pub shift: f64,
    /// Relative residual tolerance (dimensionless, default `1e-9`): a pair is
    /// accepted when `‖S(Kφ − ω²Mφ)‖₂ ≤ tol · ‖S(Kφ − σMφ)‖₂` (for `σ = 0`
    /// this is `tol · ‖SKφ‖₂`), with the Jacobi scaling
    /// `S = diag(K − σM)^{-1/2}` that makes the 2-norm independent of the
    /// units of the DOFs (translations vs rotations), or when the residual
    /// is at the round-off floor `64ε (‖S|K||φ|‖₂ + |ω²| ‖S|M||φ|‖₂)`.
    pub tol: f64,
    /// Maximum number of Lanczos restart cycles (default `300`; at least one
    /// cycle is always run). Each cycle costs at most `2·count + 20` sparse
    /// triangular solve pairs.
    pub max_iterations: usize,
}

impl Default for LanczosOptions {
    fn default() -> Self {
        Self {
            shift: 0.0,
            tol: 1e-9,
            max_iterations: 300,
        }
    }
}

/// A reusable sparse symmetric positive definite factorisation
/// `P D A D Pᵀ = LLᵀ` (Jacobi scaling `D = diag(a_jj)^{-1/2}`, fill-reducing
/// permutation `P` = AMD or reverse Cuthill–McKee, whichever gives the
/// smaller factor; simplicial or supernodal Cholesky chosen by faer), for
/// repeated static solves `A x = b` (units of `x` = units of `b` / units of
/// `A`).
#[derive(Debug)]
pub struct SpdSolver {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    /// `1/√|a_jj|` (Jacobi scaling).
    scale: Vec<f64>,
    /// `true` for an `LDLᵀ` factorisation of a symmetric indefinite matrix
    /// (the shifted operators of spectrum slicing); `false` for `LLᵀ`.
    indefinite: bool,
    /// Number of negative pivots of `D` (always 0 for `LLᵀ`): by Sylvester's
    /// law of inertia, the number of eigenvalues of `(K, M)` below `σ` when
    /// the matrix is `K − σM`.
    negative_pivots: usize,
}

impl SpdSolver {
    /// Factorises the symmetric positive definite sparse matrix `a`
    /// (`n × n`). Only the lower triangle of `a` is read (full storage is
    /// accepted); duplicate entries are summed.
    ///
    /// Errors: [`EigenError::DimensionMismatch`] if `a` is not square or has
    /// non-finite entries, [`EigenError::NotPositiveDefinite`] if a diagonal
    /// entry or a pivot is not (numerically) positive.
    pub fn factor(a: SparseColMatRef<'_, usize, f64>) -> Result<Self, EigenError> {
        if a.nrows() != a.ncols() {
            return Err(EigenError::DimensionMismatch {
                detail: format!("matrix is {} × {}, must be square", a.nrows(), a.ncols()),
            });
        }
        check_finite_sparse(a, "A")?;
        let (col_ptr, row_idx, val) = lower_triangle(a, None);
        Self::from_lower(a.nrows(), col_ptr, row_idx, val, "A", false)
    }

    /// Solves `A x = b` in place: on entry `rhs` holds `b`, on exit `x`.
    ///
    /// `rhs.len()` must equal [`dim`](Self::dim); otherwise (a programming
    /// error) `rhs` is filled with `NaN` instead of panicking.
    pub fn solve_in_place(&self, rhs: &mut [f64]) {
        if rhs.len() != self.dim() {
            rhs.fill(f64::NAN);
            return;
        }
        let mut buf = self.solve_buffer(1);
        self.solve_slice(rhs, &mut buf);
    }

    /// Solves `A X = B` in place for all columns: on entry `rhs` holds `B`
    /// (`n × k`), on exit `X`.
    ///
    /// `rhs.nrows()` must equal [`dim`](Self::dim); otherwise (a programming
    /// error) `rhs` is filled with `NaN` instead of panicking.
    pub fn solve_columns(&self, rhs: &mut Mat<f64>) {
        if rhs.nrows() != self.dim() {
            rhs.fill(f64::NAN);
            return;
        }
        if rhs.ncols() == 0 {
            return;
        }
        for c in 0..rhs.ncols() {
            scale_in_place(rhs.col_as_slice_mut(c), &self.scale);
        }
        let mut buf = self.solve_buffer(rhs.ncols());
        self.solve_factored(rhs.as_mut(), &mut buf);
        for c in 0..rhs.ncols() {
            scale_in_place(rhs.col_as_slice_mut(c), &self.scale);
        }
    }

    /// Number of unknowns `n` of the factorised matrix.
    pub fn dim(&self) -> usize {
        self.scale.len()
    }

    fn solve_buffer(&self, ncols: usize) -> MemBuffer {
        MemBuffer::new(
            self.symbolic
                .solve_in_place_scratch::<f64>(ncols.max(1), Par::Seq),
        )
    }

    /// Solves in place for one right-hand side of length `dim()`, with a
    /// caller-provided scratch buffer from `solve_buffer(1)`.
    fn solve_slice(&self, x: &mut [f64], buf: &mut MemBuffer) {
        scale_in_place(x, &self.scale);
        self.solve_jacobi_slice(x, buf);
        scale_in_place(x, &self.scale);
    }

    /// Solves the Jacobi-scaled system `(D A D) y = c` in place for one
    /// right-hand side (no scaling by `D` on either side), with a scratch
    /// buffer from `solve_buffer(1)`.
    fn solve_jacobi_slice(&self, y: &mut [f64], buf: &mut MemBuffer) {
        let n = y.len();
        self.solve_factored(MatMut::from_column_major_slice_mut(y, n, 1), buf);
    }

    /// Applies the inverse of the factorised (Jacobi-scaled) matrix to the
    /// columns of `rhs`, with the `LLᵀ` or the `LDLᵀ` factor.
    fn solve_factored(&self, rhs: MatMut<'_, f64>, buf: &mut MemBuffer) {
        if self.indefinite {
            LdltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
                Conj::No,
                rhs,
                Par::Seq,
                MemStack::new(buf),
            );
        } else {
            LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
                Conj::No,
                rhs,
                Par::Seq,
                MemStack::new(buf),
            );
        }
    }

    /// Solves `(D A D) Y = C` in place for all columns (no scaling by `D`).
    fn solve_jacobi_columns(&self, rhs: &mut Mat<f64>) {
        if rhs.ncols() == 0 {
            return;
        }
        let mut buf = self.solve_buffer(rhs.ncols());
        self.solve_factored(rhs.as_mut(), &mut buf);
    }

    /// Factorises a matrix given by its lower triangle (sorted rows, diagonal
    /// present and first in every column): `LLᵀ` of an SPD matrix, or, with
    /// `indefinite`, `LDLᵀ` (no pivoting) of a symmetric indefinite one.
    fn from_lower(
        n: usize,
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        mut val: Vec<f64>,
        what: &str,
        indefinite: bool,
    ) -> Result<Self, EigenError> {
        let mut scale = vec![0.0; n];
        for j in 0..n {
            let d = val[col_ptr[j]];
            let ok = if indefinite {
                d != 0.0 && d.is_finite()
            } else {
                d > 0.0 && d.is_finite()
            };
            if !ok {
                return Err(EigenError::NotPositiveDefinite {
                    detail: format!(
                        "diagonal entry {j} of {what} is {d:e}, must be {}",
                        if indefinite { "non-zero" } else { "> 0" }
                    ),
                });
            }
            // A congruence by a positive diagonal keeps the inertia, so the
            // scaled LDLᵀ counts the same negative pivots.
            scale[j] = 1.0 / d.abs().sqrt();
        }
        for j in 0..n {
            for p in col_ptr[j]..col_ptr[j + 1] {
                val[p] *= scale[row_idx[p]] * scale[j];
            }
        }
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let analyse = |ord: SymmetricOrdering<'_, usize>| {
            factorize_symbolic_cholesky(sym, Side::Lower, ord, CholeskySymbolicParams::default())
                .map_err(|e| EigenError::NotPositiveDefinite {
                    detail: format!("symbolic Cholesky analysis of {what} failed: {e:?}"),
                })
        };
        // Fill-reducing ordering: AMD, or reverse Cuthill–McKee when that
        // gives a smaller factor (long, slender, banded models).
        let mut symbolic = analyse(SymmetricOrdering::Amd)?;
        if n >= RCM_MIN_DIM {
            let (fwd, inv) = rcm_ordering(n, &col_ptr, &row_idx);
            let rcm = analyse(SymmetricOrdering::Custom(PermRef::new_checked(
                &fwd, &inv, n,
            )))?;
            if rcm.len_val() < symbolic.len_val() {
                symbolic = rcm;
            }
        }
        let mut values = vec![0.0; symbolic.len_val()];
        if indefinite {
            return Self::ldlt_numeric(symbolic, values, sym, &val, scale, what);
        }
        let req = symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Spec::default());
        let mut buf = MemBuffer::try_new(req).map_err(|_| EigenError::NotPositiveDefinite {
            detail: format!("out of memory while factorising {what}"),
        })?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                SparseColMatRef::new(sym, &val),
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut buf),
                Spec::default(),
            )
            .map_err(|e| EigenError::NotPositiveDefinite {
                detail: format!(
                    "sparse Cholesky of {what} failed ({e:?} in the reordered matrix): the \
                     matrix is singular or indefinite (mechanism / missing supports, or a \
                     shift above the lowest eigenvalue)"
                ),
            })?;
        // Pivot check: round-off sized pivots mean a numerically singular
        // matrix that faer accepted only because the rounding was positive.
        let diag = factor_diagonal(&symbolic, &values);
        let (mut worst, mut worst_p) = (f64::INFINITY, 0);
        for (p, &l) in diag.iter().enumerate() {
            let piv = l * l;
            if piv.is_nan() || piv < worst {
                worst = piv;
                worst_p = p;
            }
        }
        if n > 0 && !is_at_least(worst, PIVOT_TOL) {
            let dof = symbolic
                .perm()
                .map_or(worst_p, |perm| perm.arrays().0[worst_p]);
            return Err(EigenError::NotPositiveDefinite {
                detail: format!(
                    "{what} is numerically singular: relative Cholesky pivot {worst:.3e} \
                     (< {PIVOT_TOL:e}) at DOF {dof} (mechanism / missing supports?)"
                ),
            });
        }
        Ok(Self {
            symbolic,
            values,
            scale,
            indefinite: false,
            negative_pivots: 0,
        })
    }

    /// Numeric `LDLᵀ` of the Jacobi-scaled symmetric matrix `val` (pattern
    /// `sym`, lower triangle) and its count of negative pivots. A pivot
    /// below [`PIVOT_TOL`] in magnitude means the matrix is numerically
    /// singular (for `K − σM`: `σ` is, to working precision, an eigenvalue),
    /// and is refused so that the caller can move the shift.
    fn ldlt_numeric(
        symbolic: SymbolicCholesky<usize>,
        mut values: Vec<f64>,
        sym: SymbolicSparseColMatRef<'_, usize>,
        val: &[f64],
        scale: Vec<f64>,
        what: &str,
    ) -> Result<Self, EigenError> {
        let req = symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Spec::default());
        let mut buf = MemBuffer::try_new(req).map_err(|_| EigenError::NotPositiveDefinite {
            detail: format!("out of memory while factorising {what}"),
        })?;
        symbolic
            .factorize_numeric_ldlt(
                &mut values,
                SparseColMatRef::new(sym, val),
                Side::Lower,
                LdltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut buf),
                Spec::default(),
            )
            .map_err(|e| EigenError::NotPositiveDefinite {
                detail: format!("sparse LDLᵀ of {what} failed ({e:?}): the matrix is singular"),
            })?;
        let diag = factor_diagonal(&symbolic, &values);
        let worst = diag.iter().map(|d| d.abs()).fold(f64::INFINITY, f64::min);
        if !diag.is_empty() && !is_at_least(worst, PIVOT_TOL) {
            return Err(EigenError::NotPositiveDefinite {
                detail: format!(
                    "{what} is numerically singular: relative LDLᵀ pivot {worst:.3e} \
                     (< {PIVOT_TOL:e})"
                ),
            });
        }
        let negative_pivots = diag.iter().filter(|&&d| d < 0.0).count();
        Ok(Self {
            symbolic,
            values,
            scale,
            indefinite: true,
            negative_pivots,
        })
    }
}

/// Reverse Cuthill–McKee ordering of the symmetric pattern given by its
/// lower triangle; returns `(fwd, inv)` with `fwd[new] = old`. Each
/// connected component starts from a pseudo-peripheral node (George–Liu).
fn rcm_ordering(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> (Vec<usize>, Vec<usize>) {
    // Adjacency (both directions, no diagonal) in CSR form.
    let mut ptr = vec![0usize; n + 1];
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            if i != j {
                ptr[i + 1] += 1;
                ptr[j + 1] += 1;
            }
        }
    }
    for i in 0..n {
        ptr[i + 1] += ptr[i];
    }
    let mut adj = vec![0usize; ptr[n]];
    let mut next = ptr.clone();
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            if i != j {
                adj[next[i]] = j;
                next[i] += 1;
                adj[next[j]] = i;
                next[j] += 1;
            }
        }
    }
    let deg = |i: usize| ptr[i + 1] - ptr[i];
    let mut stamp = vec![0usize; n];
    let mut cur = 0usize;
    let mut level_queue: Vec<usize> = Vec::with_capacity(n);
    // BFS from `s` over unnumbered nodes; returns (eccentricity, start
    // index of the last level in `level_queue`).
    let mut bfs = |s: usize, numbered: &[bool], stamp: &mut [usize], queue: &mut Vec<usize>| {
        cur += 1;
        queue.clear();
        queue.push(s);
        stamp[s] = cur;
        let (mut head, mut levels, mut last_start) = (0, 0, 0);
        while head < queue.len() {
            let end = queue.len();
            last_start = head;
            while head < end {
                let v = queue[head];
                head += 1;
                for &w in &adj[ptr[v]..ptr[v + 1]] {
                    if !numbered[w] && stamp[w] != cur {
                        stamp[w] = cur;
                        queue.push(w);
                    }
                }
            }
            levels += 1;
        }
        (levels, last_start)
    };
    let mut numbered = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut nbrs: Vec<usize> = Vec::new();
    for seed in 0..n {
        if numbered[seed] {
            continue;
        }
        // Component of `seed`: start from its minimum-degree node.
        bfs(seed, &numbered, &mut stamp, &mut level_queue);
        let mut start = level_queue
            .iter()
            .copied()
            .min_by_key(|&v| (deg(v), v))
            .unwrap_or(seed);
        let (mut ecc, mut last) = bfs(start, &numbered, &mut stamp, &mut level_queue);
        for _ in 0..8 {
            let cand = level_queue[last..]
                .iter()
                .copied()
                .min_by_key(|&v| (deg(v), v))
                .unwrap_or(start);
            let (e2, l2) = bfs(cand, &numbered, &mut stamp, &mut level_queue);
            if e2 > ecc {
                start = cand;
                ecc = e2;
                last = l2;
            } else {
                break;
            }
        }
        // Cuthill–McKee from `start`.
        let first = order.len();
        order.push(start);
        numbered[start] = true;
        let mut head = first;
        while head < order.len() {
            let v = order[head];
            head += 1;
            nbrs.clear();
            for &w in &adj[ptr[v]..ptr[v + 1]] {
                if !numbered[w] {
                    numbered[w] = true;
                    nbrs.push(w);
                }
            }
            nbrs.sort_unstable_by_key(|&w| (deg(w), w));
            order.extend_from_slice(&nbrs);
        }
    }
    order.reverse();
    let mut inv = vec![0usize; n];
    for (p, &v) in order.iter().enumerate() {
        inv[v] = p;
    }
    (order, inv)
}

/// Diagonal of the Cholesky factor `L`, in the permuted order.
fn factor_diagonal(symbolic: &SymbolicCholesky<usize>, values: &[f64]) -> Vec<f64> {
    let n = symbolic.nrows();
    let mut d = vec![0.0; n];
    match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => {
            let f = s.factor();
            for (j, dj) in d.iter_mut().enumerate() {
                for p in f.col_range(j) {
                    if f.row_idx()[p] == j {
                        *dj = values[p];
                        break;
                    }
                }
            }
        }
        SymbolicCholeskyRaw::Supernodal(s) => {
            let l = SupernodalLltRef::new(s, values);
            for si in 0..s.n_supernodes() {
                let sn = l.supernode(si);
                let start = sn.start();
                let v = sn.val();
                for c in 0..v.ncols() {
                    d[start + c] = v[(c, c)];
                }
            }
        }
    }
    d
}

fn scale_in_place(x: &mut [f64], s: &[f64]) {
    for (xi, si) in x.iter_mut().zip(s) {
        *xi *= si;
    }
}

/// Lower triangle (rows `i ≥ j`, sorted, duplicates summed, diagonal always
/// present) of `a − σ m`, or of `a` when `shifted` is `None`.
fn lower_triangle(
    a: SparseColMatRef<'_, usize, f64>,
    shifted: Option<(SparseColMatRef<'_, usize, f64>, f64)>,
) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
    let n = a.ncols();
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(a.compute_nnz() / 2 + n);
    let mut val = Vec::with_capacity(a.compute_nnz() / 2 + n);
    let mut work = vec![0.0; n];
    let mut mark = vec![usize::MAX; n];
    let mut rows: Vec<usize> = Vec::new();
    col_ptr.push(0);
    for j in 0..n {
        rows.clear();
        mark[j] = j;
        work[j] = 0.0;
        rows.push(j);
        let mut add = |i: usize, v: f64, rows: &mut Vec<usize>| {
            if i >= j {
                if mark[i] != j {
                    mark[i] = j;
                    work[i] = 0.0;
                    rows.push(i);
                }
                work[i] += v;
            }
        };
        let (ri, vi) = col(a, j);
        for (&i, &v) in ri.iter().zip(vi) {
            add(i, v, &mut rows);
        }
        if let Some((m, sigma)) = shifted
            && sigma != 0.0
        {
            let (ri, vi) = col(m, j);
            for (&i, &v) in ri.iter().zip(vi) {
                add(i, -sigma * v, &mut rows);
            }
        }
        rows.sort_unstable();
        for &i in rows.iter() {
            row_idx.push(i);
            val.push(work[i]);
        }
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx, val)
}

/// Row indices and values of column `j`.
fn col<'a>(a: SparseColMatRef<'a, usize, f64>, j: usize) -> (&'a [usize], &'a [f64]) {
    let s = a.symbolic();
    let r = s.col_range(j);
    (&s.row_idx()[r.clone()], &a.val()[r])
}

fn check_finite_sparse(a: SparseColMatRef<'_, usize, f64>, name: &str) -> Result<(), EigenError> {
    for j in 0..a.ncols() {
        let (ri, vi) = col(a, j);
        for (&i, &v) in ri.iter().zip(vi) {
            if !v.is_finite() {
                return Err(EigenError::DimensionMismatch {
                    detail: format!("{name} has a non-finite entry {v} at ({i}, {j})"),
                });
            }
        }
    }
    Ok(())
}

/// Checks that `a` is finite and stored symmetrically (both triangles).
fn check_symmetric_sparse(
    a: SparseColMatRef<'_, usize, f64>,
    name: &str,
) -> Result<(), EigenError> {
    check_finite_sparse(a, name)?;
    let n = a.ncols();
    let mut max_abs = 0.0_f64;
    // Transpose by counting sort: row i of `a` becomes column i of `t`.
    let mut t_ptr = vec![0usize; n + 1];
    for j in 0..n {
        let (ri, vi) = col(a, j);
        for (&i, &v) in ri.iter().zip(vi) {
            t_ptr[i + 1] += 1;
            max_abs = max_abs.max(v.abs());
        }
    }
    for i in 0..n {
        t_ptr[i + 1] += t_ptr[i];
    }
    let nnz = t_ptr[n];
    let mut next = t_ptr.clone();
    let mut t_col = vec![0usize; nnz];
    let mut t_val = vec![0.0; nnz];
    for j in 0..n {
        let (ri, vi) = col(a, j);
        for (&i, &v) in ri.iter().zip(vi) {
            t_col[next[i]] = j;
            t_val[next[i]] = v;
            next[i] += 1;
        }
    }
    let mut colv = vec![0.0; n];
    let mut rowv = vec![0.0; n];
    let mut mark = vec![usize::MAX; n];
    let mut touched = Vec::new();
    let atol = SYMMETRY_ATOL * max_abs;
    for j in 0..n {
        touched.clear();
        let (ri, vi) = col(a, j);
        for (&i, &v) in ri.iter().zip(vi) {
            if mark[i] != j {
                mark[i] = j;
                colv[i] = 0.0;
                rowv[i] = 0.0;
                touched.push(i);
            }
            colv[i] += v;
        }
        for q in t_ptr[j]..t_ptr[j + 1] {
            let i = t_col[q];
            if mark[i] != j {
                mark[i] = j;
                colv[i] = 0.0;
                rowv[i] = 0.0;
                touched.push(i);
            }
            rowv[i] += t_val[q];
        }
        for &i in touched.iter() {
            let (x, y) = (colv[i], rowv[i]);
            if (x - y).abs() > SYMMETRY_RTOL * (x.abs() + y.abs()) + atol {
                return Err(EigenError::DimensionMismatch {
                    detail: format!(
                        "{name} is not symmetric: entry ({i}, {j}) = {x:e} but ({j}, {i}) = \
                         {y:e}; both triangles must be stored"
                    ),
                });
            }
        }
    }
    Ok(())
}

/// `y = A x` for a symmetric matrix in full storage (gather form, `Aᵀx`).
fn spmv(a: SparseColMatRef<'_, usize, f64>, x: &[f64], y: &mut [f64]) {
    for (j, yj) in y.iter_mut().enumerate() {
        let (ri, vi) = col(a, j);
        let mut s = 0.0;
        for (&i, &v) in ri.iter().zip(vi) {
            s += v * x[i];
        }
        *yj = s;
    }
}

/// `Y = A X` for a symmetric sparse `A` (full storage) and dense `X`, reading
/// `A` only once (row-major work copies of `X` and `Y`).
fn spmm(a: SparseColMatRef<'_, usize, f64>, x: MatRef<'_, f64>) -> Mat<f64> {
    let (n, c) = (x.nrows(), x.ncols());
    if c == 0 {
        return Mat::zeros(n, 0);
    }
    let mut xt = vec![0.0; n * c];
    for k in 0..c {
        for i in 0..n {
            xt[i * c + k] = x[(i, k)];
        }
    }
    let mut yt = vec![0.0; n * c];
    for (j, yrow) in yt.chunks_exact_mut(c).enumerate() {
        let (ri, vi) = col(a, j);
        for (&i, &v) in ri.iter().zip(vi) {
            let xrow = &xt[i * c..(i + 1) * c];
            for (yk, xk) in yrow.iter_mut().zip(xrow) {
                *yk += v * xk;
            }
        }
    }
    Mat::from_fn(n, c, |i, k| yt[i * c + k])
}

/// `a > b`; `false` if either is NaN.
fn is_above(a: f64, b: f64) -> bool {
    a.partial_cmp(&b) == Some(std::cmp::Ordering::Greater)
}

/// `a ≥ b`; `false` if either is NaN.
fn is_at_least(a: f64, b: f64) -> bool {
    matches!(
        a.partial_cmp(&b),
        Some(std::cmp::Ordering::Greater | std::cmp::Ordering::Equal)
    )
}

/// `a ≤ b`; `false` if either is NaN.
/// ‖ |A| |x| ‖₂ for a sparse matrix (the scale of round-off in A x).
fn abs_spmv_norm(a: SparseColMatRef<'_, usize, f64>, x: &[f64]) -> f64 {
    let n = a.nrows();
    let mut y = vec![0.0; n];
    let cp = a.symbolic().col_ptr();
    let ri = a.symbolic().row_idx();
    let v = a.val();
    for j in 0..a.ncols() {
        let xj = x[j].abs();
        for p in cp[j]..cp[j + 1] {
            y[ri[p]] += v[p].abs() * xj;
        }
    }
    norm2(&y)
}

fn is_at_most(a: f64, b: f64) -> bool {
    is_at_least(b, a)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm2(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Deterministic pseudo-random number in `[-1, 1)` (SplitMix64 hash of
/// `(i, seed)`); used instead of an RNG so that results are reproducible.
fn hash_unit(i: usize, seed: u64) -> f64 {
    let mut z = (i as u64)
        .wrapping_add(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn invalid(detail: String) -> EigenError {
    EigenError::DimensionMismatch { detail }
}

/// Validated sparse problem with the factorised shifted operator, in
/// Jacobi-scaled coordinates `ψ = S⁻¹ φ`, `S = diag(K − σM)^{-1/2}` (the
/// scaling [`SpdSolver`] applies anyway): the solver works on
/// `(S K S) ψ = λ (S M S) ψ`, whose eigenvalues are those of the original
/// problem and whose `S M S`-normalised vectors map to `M`-normalised `φ`.
/// Every Lanczos quantity (start vectors, norms, residual checks) is then
/// invariant to a symmetric diagonal rescaling of the DOFs (change of units,
/// similitude scaling), up to rounding.
struct ShiftInvert<'a> {
    k_sym: SymbolicSparseColMatRef<'a, usize>,
    m_sym: SymbolicSparseColMatRef<'a, usize>,
    /// Values of `S K S` (pattern of `K`).
    k_val: Vec<f64>,
    /// Values of `S M S` (pattern of `M`).
    m_val: Vec<f64>,
    sigma: f64,
    /// Factor of `S (K − σM) S`; `solver.scale` is `S`.
    solver: SpdSolver,
    /// Number of DOFs with `M_jj > 0`.
    mass_dofs: usize,
}

impl<'a> ShiftInvert<'a> {
    /// Validates the inputs (without factorising).
    fn validate(
        k: SparseColMatRef<'a, usize, f64>,
        m: SparseColMatRef<'a, usize, f64>,
        opts: &LanczosOptions,
    ) -> Result<usize, EigenError> {
        if k.nrows() != k.ncols() || m.nrows() != m.ncols() || k.nrows() != m.nrows() {
            return Err(invalid(format!(
                "K is {} × {} and M is {} × {}; both must be square and of equal size",
                k.nrows(),
                k.ncols(),
                m.nrows(),
                m.ncols()
            )));
        }
        if !opts.shift.is_finite() {
            return Err(invalid(format!("shift must be finite, got {}", opts.shift)));
        }
        if !(opts.tol > 0.0 && opts.tol.is_finite()) {
            return Err(invalid(format!(
                "tol must be positive and finite, got {}",
                opts.tol
            )));
        }
        check_symmetric_sparse(k, "K")?;
        check_symmetric_sparse(m, "M")?;
        let mut mass_dofs = 0;
        for j in 0..m.ncols() {
            let (ri, vi) = col(m, j);
            let d: f64 = ri
                .iter()
                .zip(vi)
                .filter(|(i, _)| **i == j)
                .map(|(_, v)| *v)
                .sum();
            if d < 0.0 {
                return Err(EigenError::NotPositiveDefinite {
                    detail: format!("mass matrix M has a negative diagonal entry {d:e} at DOF {j}"),
                });
            }
            if d > 0.0 {
                mass_dofs += 1;
            }
        }
        Ok(mass_dofs)
    }

    /// Factorises `K − σM` with Cholesky (`σ` below the spectrum).
    fn factor(
        k: SparseColMatRef<'a, usize, f64>,
        m: SparseColMatRef<'a, usize, f64>,
        sigma: f64,
        mass_dofs: usize,
    ) -> Result<Self, EigenError> {
        Self::factor_kind(k, m, sigma, mass_dofs, false)
    }

    /// Factorises `K − σM` with `LDLᵀ` (`σ` anywhere, not an eigenvalue);
    /// `solver.negative_pivots` is then the number of eigenvalues below `σ`.
    fn factor_indefinite(
        k: SparseColMatRef<'a, usize, f64>,
        m: SparseColMatRef<'a, usize, f64>,
        sigma: f64,
        mass_dofs: usize,
    ) -> Result<Self, EigenError> {
        Self::factor_kind(k, m, sigma, mass_dofs, true)
    }

    fn factor_kind(
        k: SparseColMatRef<'a, usize, f64>,
        m: SparseColMatRef<'a, usize, f64>,
        sigma: f64,
        mass_dofs: usize,
        indefinite: bool,
    ) -> Result<Self, EigenError> {
        let (col_ptr, row_idx, val) = lower_triangle(k, Some((m, sigma)));
        let what = if sigma == 0.0 {
            "K".to_string()
        } else {
            format!("K − σM (σ = {sigma:e})")
        };
        let solver = SpdSolver::from_lower(k.nrows(), col_ptr, row_idx, val, &what, indefinite)?;
        let scaled = |a: SparseColMatRef<'_, usize, f64>| -> Vec<f64> {
            let s = &solver.scale;
            let mut v = Vec::with_capacity(a.val().len());
            for j in 0..a.ncols() {
                let (ri, vi) = col(a, j);
                v.extend(ri.iter().zip(vi).map(|(&i, &x)| x * s[i] * s[j]));
            }
            v
        };
        let (k_val, m_val) = (scaled(k), scaled(m));
        Ok(Self {
            k_sym: k.symbolic(),
            m_sym: m.symbolic(),
            k_val,
            m_val,
            sigma,
            solver,
            mass_dofs,
        })
    }

    fn n(&self) -> usize {
        self.k_sym.nrows()
    }

    /// `S K S`.
    fn k(&self) -> SparseColMatRef<'_, usize, f64> {
        SparseColMatRef::new(self.k_sym, &self.k_val)
    }

    /// `S M S`.
    fn m(&self) -> SparseColMatRef<'_, usize, f64> {
        SparseColMatRef::new(self.m_sym, &self.m_val)
    }
}

/// Lowest `count` eigenpairs of `K φ = ω² M φ` (ω² in rad²/s²) for sparse
/// symmetric `K` and positive semi-definite `M`, both `n × n` in full CSC
/// storage, by shift-invert Lanczos about `opts.shift` (see
/// [`LanczosOptions`]). More precisely: the `count` eigenvalues closest to
/// and above the shift, which are the lowest ones since `K − σM` must be SPD.
///
/// A Sturm count in the widest gap of the upper half of the modes found
/// checks that none below it was missed. When one shift does not resolve all `count` modes within
/// [`SINGLE_SHIFT_CYCLES`] restart cycles, or misses one, the spectrum is
/// sliced as in [`eigenpairs_below_sparse`].
///
/// Errors: [`EigenError::NotPositiveDefinite`] if `K − σM` cannot be
/// Cholesky-factorised (singular `K` with `σ = 0`, shift too high),
/// [`EigenError::TooManyModes`] if `count` exceeds the number of DOFs with
/// mass, [`EigenError::NoConvergence`], [`EigenError::DimensionMismatch`]
/// for malformed input. `count == 0` returns an empty result.
pub fn lowest_eigenpairs_sparse(
    k: SparseColMatRef<'_, usize, f64>,
    m: SparseColMatRef<'_, usize, f64>,
    count: usize,
    opts: &LanczosOptions,
) -> Result<EigenPairs, EigenError> {
    let mass_dofs = ShiftInvert::validate(k, m, opts)?;
    let n = k.nrows();
    if count > mass_dofs {
        return Err(EigenError::TooManyModes {
            requested: count,
            available: mass_dofs,
        });
    }
    if count == 0 {
        return Ok(EigenPairs {
            eigenvalues: Vec::new(),
            vectors: Mat::zeros(n, 0),
        });
    }
    let op = ShiftInvert::factor(k, m, opts.shift, mass_dofs)?;
    let capped = LanczosOptions {
        max_iterations: opts.max_iterations.min(SINGLE_SHIFT_CYCLES),
        ..*opts
    };
    match lanczos(&op, count, &capped) {
        Ok(pairs) => {
            if none_missed(k, m, &pairs.eigenvalues, 0, mass_dofs)? {
                return Ok(pairs);
            }
        }
        // One shift cannot resolve the top of a wide spectrum: slice it.
        Err(EigenError::NoConvergence { .. }) => {}
        Err(e) => return Err(e),
    }
    slice_window(k, m, op, count, None, opts)
}

/// Whether `found` (ascending, all above a shift with `below` eigenvalues
/// under it) holds every eigenvalue between that shift and a probe placed
/// in the widest relative gap of its upper half: the Sturm count at the
/// probe must equal `below` plus the found values under it. A wide gap
/// keeps the probe clear of the backward error of the factorisation, which
/// for models with near-rigid members is far above `ε` relative to a mode.
fn none_missed(
    k: SparseColMatRef<'_, usize, f64>,
    m: SparseColMatRef<'_, usize, f64>,
    found: &[f64],
    below: usize,
    mass_dofs: usize,
) -> Result<bool, EigenError> {
    let len = found.len();
    if len < 2 {
        return Ok(true);
    }
    let gap = |i: usize| (found[i] - found[i - 1]) / found[i].abs().max(f64::MIN_POSITIVE);
    let j = ((len / 2).max(1)..len)
        .max_by(|&a, &b| gap(a).total_cmp(&gap(b)).then(b.cmp(&a)))
        .unwrap_or(len - 1);
    let probe = 0.5 * (found[j - 1] + found[j]);
    Ok(sturm_count(k, m, probe, mass_dofs)? == below + j)
}

/// All eigenpairs with `ω² ≤ omega2_max` (rad²/s²) of the sparse problem,
/// ascending. Only eigenvalues above `opts.shift` exist for this solver
/// (see [`LanczosOptions::shift`]).
///
/// How many eigenvalues the window holds is known beforehand from a Sturm
/// count (the negative pivots of an `LDLᵀ` factorisation of
/// `K − omega2_max·M`, Sylvester's law of inertia), and the result is
/// checked against it, so no mode inside the window is missed. Small
/// windows are solved with the one shift `opts.shift`, requesting 16, 32, 64
/// or 128 modes (the smallest of these above the count, as the window
/// growth has always done, so their results are unchanged). Wider windows, and
/// small ones that this does not resolve, are cut into slices of about
/// [`SLICE_MODES`] modes: shift-invert Lanczos about a shift at the bottom
/// of each slice (`LDLᵀ` of the indefinite `K − σM`), the next shift placed
/// in the widest relative gap near the top of the modes found, where its
/// Sturm count checks that every eigenvalue below it was found. With one
/// shift only, the modes near the top of a wide window have nearly equal
/// `θ = 1/(ω² − σ)` and converge too slowly.
///
/// Errors as [`lowest_eigenpairs_sparse`] (never `TooManyModes`);
/// a non-finite `omega2_max` is a [`EigenError::DimensionMismatch`];
/// [`EigenError::NoConvergence`] also when the Sturm count shows that modes
/// were missed and repeated attempts did not find them.
pub fn eigenpairs_below_sparse(
    k: SparseColMatRef<'_, usize, f64>,
    m: SparseColMatRef<'_, usize, f64>,
    omega2_max: f64,
    opts: &LanczosOptions,
) -> Result<EigenPairs, EigenError> {
    let mass_dofs = ShiftInvert::validate(k, m, opts)?;
    if !omega2_max.is_finite() {
        return Err(invalid(format!(
            "omega2_max must be finite, got {omega2_max}"
        )));
    }
    let n = k.nrows();
    let empty = || EigenPairs {
        eigenvalues: Vec::new(),
        vectors: Mat::zeros(n, 0),
    };
    if mass_dofs == 0 || omega2_max < opts.shift {
        // Still report a singular/indefinite K − σM as such.
        ShiftInvert::factor(k, m, opts.shift, mass_dofs)?;
        return Ok(empty());
    }
    let op = ShiftInvert::factor(k, m, opts.shift, mass_dofs)?;
    let total = sturm_count(k, m, omega2_max, mass_dofs)?;
    if total == 0 {
        return Ok(empty());
    }
    let within = |pairs: EigenPairs| -> Option<EigenPairs> {
        let keep = pairs
            .eigenvalues
            .iter()
            .take_while(|&&l| l <= omega2_max)
            .count();
        (keep == total).then(|| truncated(pairs, keep))
    };
    // The single-shift request of the old window growth: 16 modes, doubled
    // until more than the window holds (or all modes).
    let mut count = mass_dofs.min(16);
    while count <= total && count < mass_dofs {
        count = (2 * count).min(mass_dofs);
    }
    if count <= SINGLE_SHIFT_MODES {
        let capped = LanczosOptions {
            max_iterations: opts.max_iterations.min(SINGLE_SHIFT_CYCLES),
            ..*opts
        };
        let mut attempt = lanczos(&op, count, &capped);
        if let Err(EigenError::TooManyModes { available, .. }) = attempt
            && available < count
            && available >= total
        {
            // M is rank-deficient: fewer finite modes than DOFs with mass.
            attempt = lanczos(&op, available, &capped);
        }
        match attempt {
            Ok(pairs) => {
                if let Some(p) = within(pairs) {
                    return Ok(p);
                }
            }
            Err(EigenError::NoConvergence { .. } | EigenError::TooManyModes { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    slice_window(k, m, op, total, Some(omega2_max), opts)
}

/// Modes requested per slice of the spectrum-slicing path.
pub const SLICE_MODES: usize = 32;

/// Largest single-shift request of [`eigenpairs_below_sparse`] before it
/// slices the window.
const SINGLE_SHIFT_MODES: usize = 128;

/// Restart cycles allowed to a single-shift attempt before the spectrum is
/// sliced instead (the converging cases of the project's models need at
/// most about 20; the cap only decides how soon a slow one gives way).
pub const SINGLE_SHIFT_CYCLES: usize = 40;

/// Residual tolerance of the slices relative to `opts.tol`.
const SLICE_TOL_FACTOR: f64 = 1e-3;

/// Attempts per slice (each with a larger request) before giving up.
const SLICE_ATTEMPTS: usize = 4;

/// The first `keep` pairs.
fn truncated(pairs: EigenPairs, keep: usize) -> EigenPairs {
    let vectors = pairs.vectors.as_ref().subcols(0, keep).to_owned();
    let mut eigenvalues = pairs.eigenvalues;
    eigenvalues.truncate(keep);
    EigenPairs {
        eigenvalues,
        vectors,
    }
}

/// Number of eigenvalues of `(K, M)` below `sigma` (rad²/s²): the negative
/// pivots of an `LDLᵀ` factorisation of `K − σM` (Sylvester's law of
/// inertia; degrees of freedom without mass have infinite eigenvalues and
/// are never counted). A `sigma` that is, to working precision, an
/// eigenvalue is moved up by a relative `1e-10` (up to three times), so an
/// eigenvalue within that distance of `sigma` may or may not be counted.
///
/// Errors: [`EigenError::DimensionMismatch`] for malformed input or a
/// non-finite `sigma`, [`EigenError::NotPositiveDefinite`] if `M` has a
/// negative diagonal entry or `K − σM` stays singular.
pub fn eigenvalue_count_below(
    k: SparseColMatRef<'_, usize, f64>,
    m: SparseColMatRef<'_, usize, f64>,
    sigma: f64,
) -> Result<usize, EigenError> {
    let opts = LanczosOptions {
        shift: sigma,
        ..LanczosOptions::default()
    };
    let mass_dofs = ShiftInvert::validate(k, m, &opts)?;
    sturm_count(k, m, sigma, mass_dofs)
}

/// [`eigenvalue_count_below`] on validated input.
fn sturm_count(
    k: SparseColMatRef<'_, usize, f64>,
    m: SparseColMatRef<'_, usize, f64>,
    sigma: f64,
    mass_dofs: usize,
) -> Result<usize, EigenError> {
    if k.nrows() == 0 {
        return Ok(0);
    }
    let step = 1e-10 * sigma.abs().max(f64::MIN_POSITIVE);
    factor_near(k, m, sigma, step, mass_dofs).map(|op| op.solver.negative_pivots)
}

/// `LDLᵀ` of `K − σM`, moving `σ` up by `step` (up to three times) while
/// the matrix is numerically singular.
fn factor_near<'a>(
    k: SparseColMatRef<'a, usize, f64>,
    m: SparseColMatRef<'a, usize, f64>,
    sigma: f64,
    step: f64,
    mass_dofs: usize,
) -> Result<ShiftInvert<'a>, EigenError> {
    let mut s = sigma;
    let mut tries = 0;
    loop {
        match ShiftInvert::factor_indefinite(k, m, s, mass_dofs) {
            Err(EigenError::NotPositiveDefinite { .. }) if tries < 3 => {
                tries += 1;
                s += step;
            }
            other => return other,
        }
    }
}

/// Spectrum slicing for the lowest `total` eigenpairs above the shift of
/// the factorised operator `first` (all eigenvalues lie above it): the
/// window `(first.sigma, cutoff]` when a cut-off is given (it then holds
/// `total` eigenvalues by the Sturm count), else simply the lowest `total`.
fn slice_window<'a>(
    k: SparseColMatRef<'a, usize, f64>,
    m: SparseColMatRef<'a, usize, f64>,
    first: ShiftInvert<'a>,
    total: usize,
    cutoff: Option<f64>,
    opts: &LanczosOptions,
) -> Result<EigenPairs, EigenError> {
    let omega2_max = cutoff.unwrap_or(f64::INFINITY);
    let n = k.nrows();
    let mass_dofs = first.mass_dofs;
    let mut eigenvalues = Vec::with_capacity(total);
    let mut vectors = Mat::zeros(n, total);
    let mut op = first;
    // Eigenvalues below the current shift (all found).
    let mut below = 0usize;
    let mut block = SLICE_MODES;
    let mut extra = 0usize;
    let mut attempts = 0;
    let mut last_failure: Option<EigenError> = None;
    let mut store = |pairs: &EigenPairs, keep: usize, eigenvalues: &mut Vec<f64>| {
        let at = eigenvalues.len();
        vectors
            .as_mut()
            .subcols_mut(at, keep)
            .copy_from(pairs.vectors.as_ref().subcols(0, keep));
        eigenvalues.extend_from_slice(&pairs.eigenvalues[..keep]);
    };
    while eigenvalues.len() < total {
        if attempts >= SLICE_ATTEMPTS {
            return Err(last_failure.unwrap_or(EigenError::NoConvergence {
                converged: eigenvalues.len(),
                requested: total,
                iterations: attempts,
            }));
        }
        attempts += 1;
        let remaining = total - eigenvalues.len();
        let last = remaining <= block;
        let want = if last { remaining } else { block };
        // A retry asks for more modes: a different Krylov space.
        let c = (want + extra).min(mass_dofs - below);
        // Slices are new results (no earlier ones to reproduce): converge
        // them further, to the round-off floor where that comes within
        // reach, else to `opts.tol` (clusters of near-equal modes).
        let tight = LanczosOptions {
            tol: opts.tol * SLICE_TOL_FACTOR,
            max_iterations: opts.max_iterations.min(SINGLE_SHIFT_CYCLES),
            ..*opts
        };
        let attempt = match lanczos(&op, c, &tight) {
            Err(EigenError::NoConvergence { .. }) => lanczos(&op, c, opts),
            other => other,
        };
        let pairs = match attempt {
            Ok(p) => p,
            Err(e @ (EigenError::NoConvergence { .. } | EigenError::TooManyModes { .. })) => {
                // A smaller slice converges more easily.
                last_failure = Some(match e {
                    EigenError::NoConvergence { iterations, .. } => EigenError::NoConvergence {
                        converged: eigenvalues.len(),
                        requested: total,
                        iterations,
                    },
                    other => other,
                });
                block = (block / 2).max(4);
                continue;
            }
            Err(e) => return Err(e),
        };
        let lam = &pairs.eigenvalues;
        if last {
            let keep = lam.iter().take_while(|&&l| l <= omega2_max).count();
            // With a cut-off the Sturm count of the window proves the set
            // complete; for a count, check just below the highest.
            if keep >= remaining
                && (cutoff.is_some() || none_missed(k, m, &lam[..remaining], below, mass_dofs)?)
            {
                store(&pairs, remaining, &mut eigenvalues);
                break;
            }
        } else {
            // Split in the widest relative gap of the upper half, so that a
            // cluster of near-equal modes is not cut.
            let j = (want / 2..c)
                .max_by(|&a, &b| {
                    let g = |i: usize| (lam[i] - lam[i - 1]) / lam[i].abs().max(f64::MIN_POSITIVE);
                    g(a).total_cmp(&g(b)).then(b.cmp(&a))
                })
                .unwrap_or(want - 1)
                .max(1);
            let tau = 0.5 * (lam[j - 1] + lam[j]);
            if tau < omega2_max {
                let next = factor_near(k, m, tau, 1e-3 * (lam[j] - lam[j - 1]), mass_dofs)?;
                if next.solver.negative_pivots == below + j {
                    store(&pairs, j, &mut eigenvalues);
                    below = next.solver.negative_pivots;
                    op = next;
                    attempts = 0;
                    extra = 0;
                    block = SLICE_MODES;
                    continue;
                }
            } else {
                // Everything up to the cut-off was in this request.
                let keep = lam.iter().take_while(|&&l| l <= omega2_max).count();
                if keep == remaining {
                    store(&pairs, keep, &mut eigenvalues);
                    break;
                }
            }
        }
        // The Sturm count shows modes the Krylov space missed (copies in a
        // cluster): try again with a larger request.
        last_failure = Some(EigenError::MissedModes {
            found: eigenvalues.len(),
            expected: total,
            omega2: omega2_max,
        });
        extra = (2 * extra).max(8);
    }
    Ok(EigenPairs {
        eigenvalues,
        vectors,
    })
}

/// Lanczos workspace: M-orthonormal basis `V`, the M-images of its two most
/// recent columns, the projected matrix `H = VᵀM·Op·V` (upper triangle
/// used), the current residual `r` and `Mr`.
struct Krylov {
    v: Mat<f64>,
    /// `M v_j` for the last two basis columns, stored at column `j % 2`.
    w: Mat<f64>,
    h: Mat<f64>,
    r: Mat<f64>,
    mr: Mat<f64>,
    coef: Mat<f64>,
    coef2: Mat<f64>,
    buf: MemBuffer,
}

impl Krylov {
    /// Classical Gram–Schmidt passes of `r` against columns `0..j` of `V` in
    /// the M-inner product, repeated per DGKS (at least `min_passes`, and
    /// again while a pass shrinks `‖r‖_M` by more than 1/√2, at most four).
    /// `mr` must hold `M r` and `nrm_in = ‖r‖_M` on entry; both are updated.
    /// Coefficients are accumulated into `coef[0..j]`; returns `‖r‖_M`.
    fn full_passes(
        &mut self,
        m: SparseColMatRef<'_, usize, f64>,
        j: usize,
        min_passes: usize,
        nrm_in: f64,
    ) -> f64 {
        if j == 0 {
            return nrm_in;
        }
        let mut prev = nrm_in;
        let mut nrm = nrm_in;
        for pass in 0..4 {
            let vj = self.v.as_ref().subcols(0, j);
            matmul(
                self.coef2.as_mut().subrows_mut(0, j),
                Accum::Replace,
                vj.transpose(),
                self.mr.as_ref(),
                1.0,
                Par::Seq,
            );
            matmul(
                self.r.as_mut(),
                Accum::Add,
                vj,
                self.coef2.as_ref().subrows(0, j),
                -1.0,
                Par::Seq,
            );
            for i in 0..j {
                self.coef[(i, 0)] += self.coef2[(i, 0)];
            }
            nrm = self.update_mr(m);
            if pass + 1 >= min_passes && nrm > std::f64::consts::FRAC_1_SQRT_2 * prev {
                break;
            }
            prev = nrm;
        }
        nrm
    }

    /// `mr = M r`; returns `‖r‖_M`.
    fn update_mr(&mut self, m: SparseColMatRef<'_, usize, f64>) -> f64 {
        spmv(m, self.r.col_as_slice(0), self.mr.col_as_slice_mut(0));
        dot(self.r.col_as_slice(0), self.mr.col_as_slice(0))
            .max(0.0)
            .sqrt()
    }

    /// One Lanczos step from basis column `j`: `r = Op v_j`, M-orthogonalised
    /// against columns `0..=j`. For `j > j_start` the three-term recurrence
    /// is applied first (local orthogonalisation against `v_j`, `v_{j−1}`)
    /// followed by one full reorthogonalisation pass (plus DGKS
    /// corrections); the first step after a restart, where `Op v_j` couples
    /// to all kept Ritz vectors, uses two full passes. Column `j` of `H`
    /// receives the coefficients. Returns `(‖Op v_j‖_M, ‖r‖_M)`.
    fn step(&mut self, op: &ShiftInvert<'_>, j: usize, j_start: usize) -> (f64, f64) {
        {
            let (w, r) = (self.w.col_as_slice(j % 2), self.r.col_as_slice_mut(0));
            r.copy_from_slice(w);
            op.solver.solve_jacobi_slice(r, &mut self.buf);
        }
        for i in 0..=j {
            self.coef[(i, 0)] = 0.0;
        }
        let (nrm0, nrm) = if j > j_start {
            let cj = dot(self.r.col_as_slice(0), self.w.col_as_slice(j % 2));
            let cp = dot(self.r.col_as_slice(0), self.w.col_as_slice((j + 1) % 2));
            {
                let r = self.r.col_as_slice_mut(0);
                let (vj, vp) = (self.v.col_as_slice(j), self.v.col_as_slice(j - 1));
                for ((ri, a), b) in r.iter_mut().zip(vj).zip(vp) {
                    *ri -= cj * a + cp * b;
                }
            }
            self.coef[(j, 0)] = cj;
            self.coef[(j - 1, 0)] = cp;
            let nrm_local = self.update_mr(op.m());
            let nrm = self.full_passes(op.m(), j + 1, 1, nrm_local);
            ((cj * cj + cp * cp + nrm_local * nrm_local).sqrt(), nrm)
        } else {
            let nrm0 = self.update_mr(op.m());
            (nrm0, self.full_passes(op.m(), j + 1, 2, nrm0))
        };
        for i in 0..=j {
            self.h[(i, j)] = self.coef[(i, 0)];
        }
        (nrm0, nrm)
    }

    /// Stores `r / β` as basis column `j` (and `Mr / β` as its M-image).
    fn push_residual(&mut self, j: usize, beta: f64) {
        let inv = 1.0 / beta;
        for (dst, src) in self
            .v
            .col_as_slice_mut(j)
            .iter_mut()
            .zip(self.r.col_as_slice(0))
        {
            *dst = src * inv;
        }
        for (dst, src) in self
            .w
            .col_as_slice_mut(j % 2)
            .iter_mut()
            .zip(self.mr.col_as_slice(0))
        {
            *dst = src * inv;
        }
    }

    /// Puts `Op u = (K − σM)⁻¹ M u` for a deterministic `u` (seeded) into
    /// `r`, M-orthogonalises it against columns `0..j` and, if a significant
    /// part survives, stores it as column `j`. Returns `false` if the
    /// operator's range is exhausted.
    fn inject(&mut self, op: &ShiftInvert<'_>, j: usize, first_seed: u64) -> bool {
        let n = op.n();
        for seed in first_seed..first_seed + 3 {
            let u: Vec<f64> = if seed == 0 {
                (0..n).map(|i| 1.0 + 0.25 * hash_unit(i, 0)).collect()
            } else {
                (0..n).map(|i| hash_unit(i, seed)).collect()
            };
            {
                let r = self.r.col_as_slice_mut(0);
                spmv(op.m(), &u, r);
                op.solver.solve_jacobi_slice(r, &mut self.buf);
            }
            let nrm0 = self.update_mr(op.m());
            let nrm = self.full_passes(op.m(), j, 2, nrm0);
            if nrm > 0.0 && nrm.is_finite() && nrm > 1e-8 * nrm0 {
                self.push_residual(j, nrm);
                return true;
            }
        }
        false
    }
}

/// Thick-restart shift-invert Lanczos for the `count` largest eigenvalues
/// `θ = 1/(λ − σ)` of `Op = (K − σM)⁻¹ M`, self-adjoint in the M-inner
/// product.
fn lanczos(
    op: &ShiftInvert<'_>,
    count: usize,
    opts: &LanczosOptions,
) -> Result<EigenPairs, EigenError> {
    let n = op.n();
    let m_max = (2 * count + 20).min(op.mass_dofs);
    // Thick restart keeps the wanted Ritz vectors plus 80 % of the others.
    let keep = (count + (m_max - count) * 4 / 5).min(m_max.saturating_sub(1));
    let mut kr = Krylov {
        v: Mat::zeros(n, m_max),
        w: Mat::zeros(n, 2),
        h: Mat::zeros(m_max, m_max),
        r: Mat::zeros(n, 1),
        mr: Mat::zeros(n, 1),
        coef: Mat::zeros(m_max, 1),
        coef2: Mat::zeros(m_max, 1),
        buf: op.solver.solve_buffer(1),
    };
    let mut next_seed = 3u64;
    if !kr.inject(op, 0, 0) {
        // M u = 0 for all tried u: no finite mode reachable.
        return Err(EigenError::TooManyModes {
            requested: count,
            available: 0,
        });
    }
    let mut j_start = 0;
    let mut est_factor = 1.0;
    let mut converged = 0;
    let mut failed_checks = 0;
    let max_cycles = opts.max_iterations.max(1);
    for cycle in 1..=max_cycles {
        // Extend the basis to m_max columns (or until the range is exhausted).
        let mut m_cur = m_max;
        let mut beta_last = 0.0;
        for j in j_start..m_max {
            let (nrm0, beta) = kr.step(op, j, j_start);
            let broke = !is_above(beta, BREAKDOWN_TOL * nrm0);
            if j + 1 < m_max {
                if !broke {
                    kr.push_residual(j + 1, beta);
                } else {
                    let ok = kr.inject(op, j + 1, next_seed);
                    next_seed += 3;
                    if !ok {
                        m_cur = j + 1;
                        break;
                    }
                }
            } else {
                beta_last = if broke { 0.0 } else { beta };
            }
        }
        let exhausted = m_cur < m_max || m_max == op.mass_dofs;
        if m_cur < count {
            return Err(EigenError::TooManyModes {
                requested: count,
                available: m_cur,
            });
        }
        // Rayleigh–Ritz on the projected matrix.
        let evd =
            kr.h.as_ref()
                .submatrix(0, 0, m_cur, m_cur)
                .self_adjoint_eigen(Side::Upper)
                .map_err(|_| EigenError::NoConvergence {
                    converged,
                    requested: count,
                    iterations: cycle,
                })?;
        let theta_all = evd.S().column_vector();
        let u = evd.U();
        // Descending θ: Ritz pair c is eigen-column m_cur - 1 - c.
        let theta: Vec<f64> = (0..m_cur).map(|c| theta_all[m_cur - 1 - c]).collect();
        let ucol = |c: usize| m_cur - 1 - c;
        let est_tol = opts.tol * est_factor;
        converged = 0;
        for (c, &th) in theta.iter().enumerate().take(count) {
            let est = (beta_last * u[(m_cur - 1, ucol(c))]).abs() / th;
            if th > 0.0 && est <= est_tol {
                converged += 1;
            } else {
                break;
            }
        }
        if converged == count || exhausted {
            if let Some(pairs) = finalize(op, &kr, u, &theta, m_cur, count, opts.tol)? {
                return Ok(pairs);
            }
            failed_checks += 1;
            if exhausted || failed_checks >= MAX_FAILED_CHECKS {
                return Err(EigenError::NoConvergence {
                    converged,
                    requested: count,
                    iterations: cycle,
                });
            }
            est_factor = (est_factor * 1e-2).max(1e-6);
        }
        if cycle == max_cycles {
            break;
        }
        // Thick restart: keep the `keep` Ritz vectors with largest θ.
        let y = Mat::from_fn(m_cur, keep, |i, c| u[(i, ucol(c))]);
        let mut tmp = Mat::zeros(n, keep);
        matmul(
            tmp.as_mut(),
            Accum::Replace,
            kr.v.as_ref().subcols(0, m_cur),
            y.as_ref(),
            1.0,
            Par::Seq,
        );
        kr.v.as_mut().subcols_mut(0, keep).copy_from(tmp.as_ref());
        drop(tmp);
        kr.h.fill(0.0);
        for (c, &th) in theta.iter().enumerate().take(keep) {
            kr.h[(c, c)] = th;
        }
        if beta_last > 0.0 {
            // The residual r is M-orthogonal to all kept Ritz vectors.
            kr.push_residual(keep, beta_last);
        } else if !kr.inject(op, keep, next_seed) {
            return Err(EigenError::NoConvergence {
                converged,
                requested: count,
                iterations: cycle,
            });
        } else {
            next_seed += 3;
        }
        j_start = keep;
    }
    Err(EigenError::NoConvergence {
        converged,
        requested: count,
        iterations: max_cycles,
    })
}

/// Purifies the `count` leading Ritz vectors (one more application of the
/// operator), refines them by Rayleigh–Ritz in the purified subspace and
/// checks the true residuals (in the scaled coordinates of [`ShiftInvert`];
/// the returned vectors are mapped back to `φ = S ψ`). Returns `None` if
/// some residual is above `tol`.
fn finalize(
    op: &ShiftInvert<'_>,
    kr: &Krylov,
    u: MatRef<'_, f64>,
    theta: &[f64],
    m_cur: usize,
    count: usize,
    tol: f64,
) -> Result<Option<EigenPairs>, EigenError> {
    let n = op.n();
    let y = Mat::from_fn(m_cur, count, |i, c| u[(i, m_cur - 1 - c)]);
    // MΦ with Φ = V Y, scaled by 1/θ = λ − σ so that Ψ = A⁻¹ MΦ/θ ≈ Φ.
    let mut phi0 = Mat::zeros(n, count);
    matmul(
        phi0.as_mut(),
        Accum::Replace,
        kr.v.as_ref().subcols(0, m_cur),
        y.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut mphi = spmm(op.m(), phi0.as_ref());
    drop(phi0);
    for (c, &th) in theta.iter().enumerate().take(count) {
        if !is_above(th, 0.0) {
            return Ok(None);
        }
        let s = 1.0 / th;
        for x in mphi.col_as_slice_mut(c) {
            *x *= s;
        }
    }
    let mut psi = mphi.clone();
    op.solver.solve_jacobi_columns(&mut psi);
    let mpsi = spmm(op.m(), psi.as_ref());
    // Reduced pencil: Ψᵀ(K − σM)Ψ = Ψᵀ MΦ/θ, ΨᵀMΨ.
    let mut ar = Mat::zeros(count, count);
    matmul(
        ar.as_mut(),
        Accum::Replace,
        psi.as_ref().transpose(),
        mphi.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut mr = Mat::zeros(count, count);
    matmul(
        mr.as_mut(),
        Accum::Replace,
        psi.as_ref().transpose(),
        mpsi.as_ref(),
        1.0,
        Par::Seq,
    );
    symmetrise(&mut ar);
    symmetrise(&mut mr);
    let Some((mu, z)) = reduced_eigen(ar.as_ref(), mr.as_ref()) else {
        return Ok(None);
    };
    let mut phi = Mat::zeros(n, count);
    matmul(
        phi.as_mut(),
        Accum::Replace,
        psi.as_ref(),
        z.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut mphi_f = Mat::zeros(n, count);
    matmul(
        mphi_f.as_mut(),
        Accum::Replace,
        mpsi.as_ref(),
        z.as_ref(),
        1.0,
        Par::Seq,
    );
    let kphi = spmm(op.k(), phi.as_ref());
    let sigma = op.sigma;
    let mut eigenvalues = Vec::with_capacity(count);
    for (c, &muc) in mu.iter().enumerate() {
        let lambda = sigma + muc;
        let (kc, mc) = (kphi.col_as_slice(c), mphi_f.col_as_slice(c));
        let res: Vec<f64> = kc.iter().zip(mc).map(|(k, m)| k - lambda * m).collect();
        let shifted: Vec<f64> = kc.iter().zip(mc).map(|(k, m)| k - sigma * m).collect();
        let (rn, sn) = (norm2(&res), norm2(&shifted));
        // All in scaled coordinates: `res` = S(Kφ − λMφ), `shifted` =
        // S(Kφ − σMφ). Accept a residual at the round-off floor of forming
        // Kφ − λMφ (‖S|K||φ|‖ + |λ|‖S|M||φ|‖ times a few ε): models with
        // stiff members next to soft ones cannot reach a relative `tol`
        // below it.
        if !is_at_most(rn, tol * sn)
            && !is_at_most(
                rn,
                64.0 * f64::EPSILON
                    * (abs_spmv_norm(op.k(), phi.col_as_slice(c))
                        + lambda.abs() * abs_spmv_norm(op.m(), phi.col_as_slice(c))),
            )
        {
            return Ok(None);
        }
        eigenvalues.push(lambda);
    }
    // Back to the original coordinates: φ = S ψ.
    for c in 0..count {
        scale_in_place(phi.col_as_slice_mut(c), &op.solver.scale);
    }
    Ok(Some(EigenPairs {
        eigenvalues,
        vectors: phi,
    }))
}

fn symmetrise(a: &mut Mat<f64>) {
    let n = a.nrows();
    for j in 0..n {
        for i in (j + 1)..n {
            let s = 0.5 * (a[(i, j)] + a[(j, i)]);
            a[(i, j)] = s;
            a[(j, i)] = s;
        }
    }
}

/// Solves the small dense pencil `A z = μ B z` (`B` SPD) by Cholesky of `B`;
/// returns ascending `μ` and `B`-orthonormal `Z`.
fn reduced_eigen(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Option<(Vec<f64>, Mat<f64>)> {
    let llt = b.llt(Side::Lower).ok()?;
    let l = llt.L();
    let mut x = a.to_owned();
    solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
    let mut c = x.transpose().to_owned();
    solve_lower_triangular_in_place(l, c.as_mut(), Par::Seq);
    symmetrise(&mut c);
    let evd = c.self_adjoint_eigen(Side::Lower).ok()?;
    let mu: Vec<f64> = evd.S().column_vector().iter().copied().collect();
    let mut z = evd.U().to_owned();
    solve_upper_triangular_in_place(l.transpose(), z.as_mut(), Par::Seq);
    Some((mu, z))
}

/// Lowest `count` eigenpairs of `K φ = ω² M φ` (ω² in rad²/s², ascending;
/// `ΦᵀMΦ = I`) for small dense models: Cholesky `K = LLᵀ`, symmetric
/// eigen-decomposition of `L⁻¹ M L⁻ᵀ` (eigenvalues `1/ω²`), so a singular
/// (semi-definite) `M` is fine. Cost `O(n³)`, memory `O(n²)`.
///
/// Errors: [`EigenError::NotPositiveDefinite`] if `K` is singular or
/// indefinite, [`EigenError::TooManyModes`] if `count` exceeds the number of
/// DOFs with mass (or the numerical rank of `M`),
/// [`EigenError::DimensionMismatch`] for non-square / mismatched /
/// non-finite / asymmetric input. `count == 0` returns an empty result.
pub fn lowest_eigenpairs_dense(
    k: MatRef<'_, f64>,
    m: MatRef<'_, f64>,
    count: usize,
) -> Result<EigenPairs, EigenError> {
    let n = k.nrows();
    if k.ncols() != n || m.nrows() != n || m.ncols() != n {
        return Err(invalid(format!(
            "K is {} × {} and M is {} × {}; both must be square and of equal size",
            k.nrows(),
            k.ncols(),
            m.nrows(),
            m.ncols()
        )));
    }
    check_symmetric_dense(k, "K")?;
    check_symmetric_dense(m, "M")?;
    let mut mass_dofs = 0;
    for j in 0..n {
        let d = m[(j, j)];
        if d < 0.0 {
            return Err(EigenError::NotPositiveDefinite {
                detail: format!("mass matrix M has a negative diagonal entry {d:e} at DOF {j}"),
            });
        }
        if d > 0.0 {
            mass_dofs += 1;
        }
    }
    if count > mass_dofs {
        return Err(EigenError::TooManyModes {
            requested: count,
            available: mass_dofs,
        });
    }
    if count == 0 {
        return Ok(EigenPairs {
            eigenvalues: Vec::new(),
            vectors: Mat::zeros(n, 0),
        });
    }
    let llt = k
        .llt(Side::Lower)
        .map_err(|e| EigenError::NotPositiveDefinite {
            detail: format!(
                "dense Cholesky of K failed ({e:?}): K is singular or indefinite \
                 (mechanism / missing supports?)"
            ),
        })?;
    let l = llt.L();
    for j in 0..n {
        let piv = l[(j, j)] * l[(j, j)] / k[(j, j)];
        if !is_at_least(piv, PIVOT_TOL) {
            return Err(EigenError::NotPositiveDefinite {
                detail: format!(
                    "K is numerically singular: relative Cholesky pivot {piv:.3e} \
                     (< {PIVOT_TOL:e}) at DOF {j} (mechanism / missing supports?)"
                ),
            });
        }
    }
    let mut x = m.to_owned();
    solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
    let mut c = x.transpose().to_owned();
    solve_lower_triangular_in_place(l, c.as_mut(), Par::Seq);
    symmetrise(&mut c);
    let evd = c
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| EigenError::NoConvergence {
            converged: 0,
            requested: count,
            iterations: 1,
        })?;
    let mu = evd.S().column_vector();
    let mu_max = mu[n - 1];
    let floor = (n as f64) * f64::EPSILON * mu_max.abs() * 10.0;
    let numeric_rank = (0..n).filter(|&i| mu[i] > floor).count();
    if count > numeric_rank {
        return Err(EigenError::TooManyModes {
            requested: count,
            available: numeric_rank,
        });
    }
    let mut phi = Mat::from_fn(n, count, |i, c| evd.U()[(i, n - 1 - c)]);
    solve_upper_triangular_in_place(l.transpose(), phi.as_mut(), Par::Seq);
    let mut mphi = Mat::zeros(n, count);
    matmul(
        mphi.as_mut(),
        Accum::Replace,
        m,
        phi.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut eigenvalues = Vec::with_capacity(count);
    for c in 0..count {
        let mass = dot(phi.col_as_slice(c), mphi.col_as_slice(c));
        let s = 1.0 / mass.sqrt();
        for x in phi.col_as_slice_mut(c) {
            *x *= s;
        }
        eigenvalues.push(1.0 / mu[n - 1 - c]);
    }
    Ok(EigenPairs {
        eigenvalues,
        vectors: phi,
    })
}

fn check_symmetric_dense(a: MatRef<'_, f64>, name: &str) -> Result<(), EigenError> {
    let n = a.nrows();
    let mut max_abs = 0.0_f64;
    for j in 0..n {
        for i in 0..n {
            let v = a[(i, j)];
            if !v.is_finite() {
                return Err(invalid(format!(
                    "{name} has a non-finite entry {v} at ({i}, {j})"
                )));
            }
            max_abs = max_abs.max(v.abs());
        }
    }
    let atol = SYMMETRY_ATOL * max_abs;
    for j in 0..n {
        for i in (j + 1)..n {
            let (x, y) = (a[(i, j)], a[(j, i)]);
            if (x - y).abs() > SYMMETRY_RTOL * (x.abs() + y.abs()) + atol {
                return Err(invalid(format!(
                    "{name} is not symmetric: entry ({i}, {j}) = {x:e} but ({j}, {i}) = {y:e}"
                )));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::sparse::{SparseColMat, Triplet};
    use std::f64::consts::PI;

    fn sparse(n: usize, t: &[Triplet<usize, usize, f64>]) -> SparseColMat<usize, f64> {
        SparseColMat::try_new_from_triplets(n, n, t).expect("valid triplets")
    }

    fn dense(a: SparseColMatRef<'_, usize, f64>) -> Mat<f64> {
        let mut d = Mat::zeros(a.nrows(), a.ncols());
        for j in 0..a.ncols() {
            let (ri, vi) = col(a, j);
            for (&i, &v) in ri.iter().zip(vi) {
                d[(i, j)] += v;
            }
        }
        d
    }

    /// Spring–mass chain: `n` masses `mass`, springs `k`; `fixed` adds the
    /// two end springs to ground (fixed–fixed), otherwise free–free.
    fn chain(
        n: usize,
        k: f64,
        mass: &[f64],
        fixed: bool,
    ) -> (SparseColMat<usize, f64>, SparseColMat<usize, f64>) {
        let mut kt = Vec::new();
        for i in 0..n {
            let ends = usize::from(i == 0) + usize::from(i == n - 1);
            let d = if fixed {
                2.0 * k
            } else {
                (2 - ends) as f64 * k
            };
            kt.push(Triplet::new(i, i, d));
            if i + 1 < n {
                kt.push(Triplet::new(i, i + 1, -k));
                kt.push(Triplet::new(i + 1, i, -k));
            }
        }
        let mt: Vec<_> = (0..n).map(|i| Triplet::new(i, i, mass[i])).collect();
        (sparse(n, &kt), sparse(n, &mt))
    }

    /// Deterministic sparse SPD "FE-like" pair: springs between DOF pairs
    /// (neighbours and longer links), a few ground springs, a diagonal mass
    /// with zero entries at every 6th DOF.
    fn random_pair(n: usize) -> (SparseColMat<usize, f64>, SparseColMat<usize, f64>) {
        let mut kt = Vec::new();
        let spring = |i: usize, j: usize, s: f64, kt: &mut Vec<Triplet<usize, usize, f64>>| {
            kt.push(Triplet::new(i, i, s));
            kt.push(Triplet::new(j, j, s));
            kt.push(Triplet::new(i, j, -s));
            kt.push(Triplet::new(j, i, -s));
        };
        for i in 0..n {
            let s = 1000.0 * (1.5 + hash_unit(i, 11));
            spring(i, (i + 1) % n, s, &mut kt);
            let s2 = 300.0 * (1.2 + hash_unit(i, 12));
            spring(i, (i + 7 + (i % 5)) % n, s2, &mut kt);
            if i % 17 == 0 {
                kt.push(Triplet::new(i, i, 500.0 * (1.1 + hash_unit(i, 13))));
            }
        }
        let mt: Vec<_> = (0..n)
            .map(|i| {
                let v = if i % 6 == 0 {
                    0.0
                } else {
                    2.0 + hash_unit(i, 14)
                };
                Triplet::new(i, i, v)
            })
            .collect();
        (sparse(n, &kt), sparse(n, &mt))
    }

    fn orth_error(m: MatRef<'_, f64>, phi: MatRef<'_, f64>) -> f64 {
        let g = phi.transpose() * m * phi;
        let mut e = 0.0_f64;
        for j in 0..g.ncols() {
            for i in 0..g.nrows() {
                let d = if i == j { 1.0 } else { 0.0 };
                e = e.max((g[(i, j)] - d).abs());
            }
        }
        e
    }

    fn max_residual(k: MatRef<'_, f64>, m: MatRef<'_, f64>, p: &EigenPairs) -> f64 {
        let kp = k * p.vectors.as_ref();
        let mp = m * p.vectors.as_ref();
        let mut worst = 0.0_f64;
        for (c, &l) in p.eigenvalues.iter().enumerate() {
            let r: Vec<f64> = (0..kp.nrows())
                .map(|i| kp[(i, c)] - l * mp[(i, c)])
                .collect();
            let kn: Vec<f64> = (0..kp.nrows()).map(|i| kp[(i, c)]).collect();
            worst = worst.max(norm2(&r) / norm2(&kn));
        }
        worst
    }

    #[test]
    fn fixed_fixed_chain_matches_closed_form() {
        let (n, k, mass) = (500, 2.5e5, 3.0);
        let (ks, ms) = chain(n, k, &vec![mass; n], true);
        let sp = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 10, &LanczosOptions::default())
            .expect("sparse");
        let (kd, md) = (dense(ks.as_ref()), dense(ms.as_ref()));
        let de = lowest_eigenpairs_dense(kd.as_ref(), md.as_ref(), 10).expect("dense");
        for p in [&sp, &de] {
            assert_eq!(p.eigenvalues.len(), 10);
            assert_eq!(p.vectors.ncols(), 10);
            for (j, &l) in p.eigenvalues.iter().enumerate() {
                let s = ((j + 1) as f64 * PI / (2.0 * (n + 1) as f64)).sin();
                let exact = 4.0 * k / mass * s * s;
                assert!(
                    (l - exact).abs() <= 1e-9 * exact,
                    "mode {j}: {l} vs {exact}"
                );
            }
            assert!(orth_error(md.as_ref(), p.vectors.as_ref()) < 1e-9);
            assert!(max_residual(kd.as_ref(), md.as_ref(), p) < 1e-8);
        }
    }

    #[test]
    fn sparse_matches_dense_with_massless_dofs() {
        let n = 150;
        let (ks, ms) = random_pair(n);
        let (kd, md) = (dense(ks.as_ref()), dense(ms.as_ref()));
        let count = 12;
        let sp =
            lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), count, &LanczosOptions::default())
                .expect("sparse");
        let de = lowest_eigenpairs_dense(kd.as_ref(), md.as_ref(), count).expect("dense");
        for (a, b) in sp.eigenvalues.iter().zip(&de.eigenvalues) {
            assert!((a - b).abs() <= 1e-8 * b.abs(), "{a} vs {b}");
        }
        for w in sp.eigenvalues.windows(2) {
            assert!(w[0] <= w[1]);
        }
        for p in [&sp, &de] {
            assert!(orth_error(md.as_ref(), p.vectors.as_ref()) < 1e-9);
            assert!(max_residual(kd.as_ref(), md.as_ref(), p) < 1e-8);
        }
        // Same mode shapes (up to sign) where the eigenvalues are separated.
        let cross = sp.vectors.transpose() * md.as_ref() * de.vectors.as_ref();
        for c in 0..count {
            let gap_ok = (c == 0 || de.eigenvalues[c] > 1.001 * de.eigenvalues[c - 1])
                && (c + 1 == count || de.eigenvalues[c + 1] > 1.001 * de.eigenvalues[c]);
            if gap_ok {
                assert!(
                    (cross[(c, c)].abs() - 1.0).abs() < 1e-7,
                    "mode {c}: {}",
                    cross[(c, c)]
                );
            }
        }
    }

    #[test]
    fn all_finite_modes_with_massless_dofs() {
        // 12 DOFs, 4 massless: exactly 8 finite modes; the Krylov space is
        // exhausted and must not produce spurious (infinite) modes.
        let n = 12;
        let mass: Vec<f64> = (0..n)
            .map(|i| {
                if i % 3 == 1 {
                    0.0
                } else {
                    1.0 + 0.1 * i as f64
                }
            })
            .collect();
        let (ks, ms) = chain(n, 7.0, &mass, true);
        let (kd, md) = (dense(ks.as_ref()), dense(ms.as_ref()));
        let sp = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 8, &LanczosOptions::default())
            .expect("sparse");
        let de = lowest_eigenpairs_dense(kd.as_ref(), md.as_ref(), 8).expect("dense");
        for (a, b) in sp.eigenvalues.iter().zip(&de.eigenvalues) {
            assert!((a - b).abs() <= 1e-9 * b.abs(), "{a} vs {b}");
        }
        assert!(orth_error(md.as_ref(), sp.vectors.as_ref()) < 1e-9);
        assert!(max_residual(kd.as_ref(), md.as_ref(), &sp) < 1e-8);
    }

    #[test]
    fn eigenpairs_below_returns_exactly_the_modes_under_the_cutoff() {
        let (n, k, mass) = (200, 1.0e4, 2.0);
        let (ks, ms) = chain(n, k, &vec![mass; n], true);
        let exact = |j: usize| {
            let s = (j as f64 * PI / (2.0 * (n + 1) as f64)).sin();
            4.0 * k / mass * s * s
        };
        let cut = 0.5 * (exact(23) + exact(24));
        let p = eigenpairs_below_sparse(ks.as_ref(), ms.as_ref(), cut, &LanczosOptions::default())
            .expect("below");
        assert_eq!(p.eigenvalues.len(), 23);
        assert_eq!(p.vectors.ncols(), 23);
        for (j, &l) in p.eigenvalues.iter().enumerate() {
            assert!((l - exact(j + 1)).abs() <= 1e-9 * exact(j + 1));
        }
        let none = eigenpairs_below_sparse(
            ks.as_ref(),
            ms.as_ref(),
            0.5 * exact(1),
            &LanczosOptions::default(),
        )
        .expect("below");
        assert!(none.eigenvalues.is_empty());
        // A cut-off above everything returns all n modes.
        let all =
            eigenpairs_below_sparse(ks.as_ref(), ms.as_ref(), 1e9, &LanczosOptions::default())
                .expect("all");
        assert_eq!(all.eigenvalues.len(), n);
        assert!((all.eigenvalues[n - 1] - exact(n)).abs() <= 1e-9 * exact(n));
    }

    #[test]
    fn free_free_chain_needs_negative_shift() {
        let (n, k, mass) = (60, 1.0, 1.0);
        let (ks, ms) = chain(n, k, &vec![mass; n], false);
        let err = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 6, &LanczosOptions::default());
        assert!(
            matches!(err, Err(EigenError::NotPositiveDefinite { .. })),
            "{err:?}"
        );
        let (kd, md) = (dense(ks.as_ref()), dense(ms.as_ref()));
        let err = lowest_eigenpairs_dense(kd.as_ref(), md.as_ref(), 6);
        assert!(
            matches!(err, Err(EigenError::NotPositiveDefinite { .. })),
            "{err:?}"
        );

        let opts = LanczosOptions {
            shift: -1.0,
            ..LanczosOptions::default()
        };
        let p = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 6, &opts).expect("shifted");
        assert!(
            p.eigenvalues[0].abs() < 1e-8,
            "rigid mode {}",
            p.eigenvalues[0]
        );
        for (j, &l) in p.eigenvalues.iter().enumerate().skip(1) {
            let s = (j as f64 * PI / (2.0 * n as f64)).sin();
            let exact = 4.0 * k / mass * s * s;
            assert!(
                (l - exact).abs() <= 1e-9 * exact,
                "mode {j}: {l} vs {exact}"
            );
        }
        // The rigid-body mode is the uniform translation, unit modal mass.
        let v0: Vec<f64> = (0..n).map(|i| p.vectors[(i, 0)]).collect();
        let expect = 1.0 / (n as f64 * mass).sqrt();
        for x in v0 {
            assert!((x.abs() - expect).abs() < 1e-8);
        }
        assert!(orth_error(md.as_ref(), p.vectors.as_ref()) < 1e-9);
    }

    #[test]
    fn too_many_modes() {
        let n = 10;
        let (ks, ms) = chain(n, 1.0, &vec![1.0; n], true);
        let (kd, md) = (dense(ks.as_ref()), dense(ms.as_ref()));
        let o = LanczosOptions::default();
        let e = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 11, &o);
        assert!(
            matches!(
                e,
                Err(EigenError::TooManyModes {
                    requested: 11,
                    available: 10
                })
            ),
            "{e:?}"
        );
        let e = lowest_eigenpairs_dense(kd.as_ref(), md.as_ref(), 11);
        assert!(
            matches!(
                e,
                Err(EigenError::TooManyModes {
                    requested: 11,
                    available: 10
                })
            ),
            "{e:?}"
        );
        // All 10 is fine.
        let p = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 10, &o).expect("all modes");
        assert_eq!(p.eigenvalues.len(), 10);

        let mass: Vec<f64> = (0..n).map(|i| if i % 3 == 0 { 0.0 } else { 1.0 }).collect();
        let (ks, ms) = chain(n, 1.0, &mass, true);
        let (kd, md) = (dense(ks.as_ref()), dense(ms.as_ref()));
        // DOFs 0, 3, 6, 9 are massless: 6 finite modes.
        let e = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 7, &o);
        assert!(
            matches!(
                e,
                Err(EigenError::TooManyModes {
                    requested: 7,
                    available: 6
                })
            ),
            "{e:?}"
        );
        let e = lowest_eigenpairs_dense(kd.as_ref(), md.as_ref(), 7);
        assert!(
            matches!(
                e,
                Err(EigenError::TooManyModes {
                    requested: 7,
                    available: 6
                })
            ),
            "{e:?}"
        );
        let sp = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 6, &o).expect("sparse");
        let de = lowest_eigenpairs_dense(kd.as_ref(), md.as_ref(), 6).expect("dense");
        for (a, b) in sp.eigenvalues.iter().zip(&de.eigenvalues) {
            assert!((a - b).abs() <= 1e-9 * b, "{a} vs {b}");
        }
    }

    #[test]
    fn spd_solver_solves_to_tight_residual() {
        // 2D grid Laplacian (30 × 30) plus a small diagonal.
        let (nx, ny) = (30, 30);
        let n = nx * ny;
        let id = |x: usize, y: usize| x + nx * y;
        let mut t = Vec::new();
        for y in 0..ny {
            for x in 0..nx {
                let i = id(x, y);
                t.push(Triplet::new(i, i, 4.0 + 1e-3));
                if x + 1 < nx {
                    t.push(Triplet::new(i, id(x + 1, y), -1.0));
                    t.push(Triplet::new(id(x + 1, y), i, -1.0));
                }
                if y + 1 < ny {
                    t.push(Triplet::new(i, id(x, y + 1), -1.0));
                    t.push(Triplet::new(id(x, y + 1), i, -1.0));
                }
            }
        }
        let a = sparse(n, &t);
        let s = SpdSolver::factor(a.as_ref()).expect("factor");
        assert_eq!(s.dim(), n);
        let b: Vec<f64> = (0..n).map(|i| hash_unit(i, 5) + 0.5).collect();
        let mut x = b.clone();
        s.solve_in_place(&mut x);
        let mut ax = vec![0.0; n];
        spmv(a.as_ref(), &x, &mut ax);
        let r: Vec<f64> = ax.iter().zip(&b).map(|(p, q)| p - q).collect();
        assert!(
            norm2(&r) <= 1e-10 * norm2(&b),
            "residual {}",
            norm2(&r) / norm2(&b)
        );

        let bm = Mat::from_fn(n, 3, |i, c| hash_unit(i, 20 + c as u64));
        let mut xm = bm.clone();
        s.solve_columns(&mut xm);
        let axm = spmm(a.as_ref(), xm.as_ref());
        for c in 0..3 {
            let r: Vec<f64> = (0..n).map(|i| axm[(i, c)] - bm[(i, c)]).collect();
            let bn: Vec<f64> = (0..n).map(|i| bm[(i, c)]).collect();
            assert!(norm2(&r) <= 1e-10 * norm2(&bn));
        }
        // Wrong length: poisoned, no panic.
        let mut bad = vec![1.0; n + 1];
        s.solve_in_place(&mut bad);
        assert!(bad.iter().all(|v| v.is_nan()));

        // Singular (pure Neumann Laplacian) → NotPositiveDefinite.
        let (kf, _) = chain(20, 1.0, &[1.0; 20], false);
        assert!(matches!(
            SpdSolver::factor(kf.as_ref()),
            Err(EigenError::NotPositiveDefinite { .. })
        ));
    }

    #[test]
    fn malformed_input_is_rejected() {
        let o = LanczosOptions::default();
        let (k5, m5) = chain(5, 1.0, &[1.0; 5], true);
        let (_, m6) = chain(6, 1.0, &[1.0; 6], true);
        let e = lowest_eigenpairs_sparse(k5.as_ref(), m6.as_ref(), 2, &o);
        assert!(
            matches!(e, Err(EigenError::DimensionMismatch { .. })),
            "{e:?}"
        );
        // Lower triangle only: not symmetric storage.
        let lower: Vec<_> = (0..5)
            .flat_map(|i| {
                let mut v = vec![Triplet::new(i, i, 2.0)];
                if i + 1 < 5 {
                    v.push(Triplet::new(i + 1, i, -1.0));
                }
                v
            })
            .collect();
        let kl = sparse(5, &lower);
        let e = lowest_eigenpairs_sparse(kl.as_ref(), m5.as_ref(), 2, &o);
        assert!(
            matches!(e, Err(EigenError::DimensionMismatch { .. })),
            "{e:?}"
        );
        let bad_tol = LanczosOptions { tol: 0.0, ..o };
        let e = lowest_eigenpairs_sparse(k5.as_ref(), m5.as_ref(), 2, &bad_tol);
        assert!(
            matches!(e, Err(EigenError::DimensionMismatch { .. })),
            "{e:?}"
        );
        // Shift above the lowest eigenvalue: K − σM indefinite.
        let high = LanczosOptions { shift: 1.0, ..o };
        let e = lowest_eigenpairs_sparse(k5.as_ref(), m5.as_ref(), 2, &high);
        assert!(
            matches!(e, Err(EigenError::NotPositiveDefinite { .. })),
            "{e:?}"
        );
        let p = lowest_eigenpairs_sparse(k5.as_ref(), m5.as_ref(), 0, &o).expect("empty");
        assert!(p.eigenvalues.is_empty() && p.vectors.nrows() == 5 && p.vectors.ncols() == 0);
        let kd = Mat::<f64>::zeros(3, 4);
        let e = lowest_eigenpairs_dense(kd.as_ref(), kd.as_ref(), 1);
        assert!(
            matches!(e, Err(EigenError::DimensionMismatch { .. })),
            "{e:?}"
        );
    }

    #[test]
    fn results_are_bit_reproducible() {
        let (ks, ms) = random_pair(200);
        let o = LanczosOptions::default();
        let a = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 15, &o).expect("a");
        let b = lowest_eigenpairs_sparse(ks.as_ref(), ms.as_ref(), 15, &o).expect("b");
        assert_eq!(a.eigenvalues, b.eigenvalues);
        for c in 0..15 {
            assert_eq!(a.vectors.col_as_slice(c), b.vectors.col_as_slice(c));
        }
    }

    #[test]
    fn roundoff_singular_stiffness_is_detected() {
        // Free–free chains with irregular stiffnesses: the last pivot is a
        // rounding residue of either sign, which must not be accepted.
        for seed in 0..8u64 {
            let n = 40 + seed as usize;
            let mut kt = Vec::new();
            for i in 0..n - 1 {
                let s = 1.0 + 0.37 * hash_unit(i, 100 + seed);
                kt.push(Triplet::new(i, i, s));
                kt.push(Triplet::new(i + 1, i + 1, s));
                kt.push(Triplet::new(i, i + 1, -s));
                kt.push(Triplet::new(i + 1, i, -s));
            }
            let k = sparse(n, &kt);
            let mt: Vec<_> = (0..n).map(|i| Triplet::new(i, i, 1.0)).collect();
            let m = sparse(n, &mt);
            let e = lowest_eigenpairs_sparse(k.as_ref(), m.as_ref(), 3, &LanczosOptions::default());
            assert!(
                matches!(e, Err(EigenError::NotPositiveDefinite { .. })),
                "seed {seed}: {e:?}"
            );
            let (kd, md) = (dense(k.as_ref()), dense(m.as_ref()));
            let e = lowest_eigenpairs_dense(kd.as_ref(), md.as_ref(), 3);
            assert!(
                matches!(e, Err(EigenError::NotPositiveDefinite { .. })),
                "seed {seed}: {e:?}"
            );
            assert!(SpdSolver::factor(k.as_ref()).is_err());
        }
    }

    #[test]
    fn repeated_eigenvalues_are_all_found() {
        // Two identical, uncoupled fixed–fixed chains: every eigenvalue is
        // double; a single-vector Krylov space must still find both copies.
        let n = 150;
        let mut kt = Vec::new();
        for c in 0..2 {
            for i in 0..n {
                let o = c * n;
                kt.push(Triplet::new(o + i, o + i, 2.0));
                if i + 1 < n {
                    kt.push(Triplet::new(o + i, o + i + 1, -1.0));
                    kt.push(Triplet::new(o + i + 1, o + i, -1.0));
                }
            }
        }
        let k = sparse(2 * n, &kt);
        let mt: Vec<_> = (0..2 * n).map(|i| Triplet::new(i, i, 1.0)).collect();
        let m = sparse(2 * n, &mt);
        let p = lowest_eigenpairs_sparse(k.as_ref(), m.as_ref(), 10, &LanczosOptions::default())
            .expect("sparse");
        for (j, &l) in p.eigenvalues.iter().enumerate() {
            let s = ((j / 2 + 1) as f64 * PI / (2.0 * (n + 1) as f64)).sin();
            let exact = 4.0 * s * s;
            assert!(
                (l - exact).abs() <= 1e-9 * exact,
                "value {j}: {l} vs {exact}"
            );
        }
        assert!(orth_error(dense(m.as_ref()).as_ref(), p.vectors.as_ref()) < 1e-9);
    }

    #[test]
    fn empty_problem_does_not_panic() {
        let k = sparse(0, &[]);
        let o = LanczosOptions::default();
        let p = lowest_eigenpairs_sparse(k.as_ref(), k.as_ref(), 0, &o).expect("empty");
        assert!(p.eigenvalues.is_empty());
        let e = lowest_eigenpairs_sparse(k.as_ref(), k.as_ref(), 1, &o);
        assert!(matches!(
            e,
            Err(EigenError::TooManyModes {
                requested: 1,
                available: 0
            })
        ));
        let p = eigenpairs_below_sparse(k.as_ref(), k.as_ref(), 1.0, &o).expect("empty");
        assert!(p.eigenvalues.is_empty());
        let s = SpdSolver::factor(k.as_ref()).expect("empty factor");
        assert_eq!(s.dim(), 0);
        let z = Mat::<f64>::zeros(0, 0);
        let e = lowest_eigenpairs_dense(z.as_ref(), z.as_ref(), 1);
        assert!(matches!(e, Err(EigenError::TooManyModes { .. })));
    }
}
