//! Aggregation of Monte Carlo samples into per-cell statistics, speed-limit
//! tables and safety-zone maps (paper §5, Figs. 11–14; docs/DESIGN.md §6–7).
//!
//! The flow is `samples` table → [`aggregate_cells`] → `cells` table →
//! [`speed_limit_table`] (→ [`speed_limits_markdown`]) and
//! [`safety_zone_maps`]. Aggregation returns data (tables, zone grids); the
//! io layer draws and writes it (`io::zones`, docs/DESIGN.md §9).
//!
//! # Conventions
//!
//! * **Units.** Indicator values carry the unit in their name
//!   (`_m` metres, `_mps2` m/s², Q/P and ΔP/P dimensionless); speeds and mean
//!   wind speeds Ū(10) are in m/s, PGA in g.
//! * **Coordinates.** A cell is located by its coordinate columns: whichever of
//!   `speed_mps`, `wind_mps`, `pga_g` (F64), `support`, `running` (Str) are
//!   present, plus every column whose name starts with `axis_` (any kind).
//!   They are copied from the samples to the cells table and used as grouping
//!   keys downstream.
//! * **Statistics** are taken over the samples whose `status` is `"ok"`.
//!   Samples with status `"diverged"` or `"error"` are *failed*; any other
//!   status is refused.
//! * **Failed samples count as exceedances** of every limit when a cell is
//!   judged: for the verdict a failed sample is treated as a response of +∞
//!   (a diverged run has an unbounded response, an errored run proves
//!   nothing). Hence under [`SafetyRule::MaxBelowLimit`] one failure makes a
//!   cell unsafe, under [`SafetyRule::P95BelowLimit`] the p95 used for the
//!   verdict is that of the ok values padded with +∞ per failure (with 20
//!   samples a single failure already makes it +∞; with 100 samples up to four
//!   failures can be absorbed), and under [`SafetyRule::ExceedanceBelow`] the
//!   exceedance fraction used for the verdict is
//!   (ok samples above the limit + failed samples) / all samples.
//!   The reported `_exceed` columns, however, are over the ok samples only.
//! * **Strict inequalities.** A sample exceeds a limit when its value is
//!   `> limit`; a cell is safe when every indicator's utilisation is `< 1`
//!   (e.g. p95 `<` limit). This matches the safe zone `z < limit` shaded on
//!   the drawn map (`io::svg::ContourPlot`).

use std::cmp::Ordering;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::reliability::{
    DEFAULT_CONFIDENCE, anderson_darling, fit_gev, fit_gumbel, quantile_ci, reliability_index,
    two_sided_z,
};
use crate::safety::{INDICATORS, N_INDICATORS};
use crate::table::{ColumnData, ColumnKind, Table};

/// z of the two-sided 95 % normal interval, used for the Wilson intervals of
/// the exceedance fractions.
pub const Z95: f64 = 1.959964;

/// The coordinate columns with a fixed meaning (and kind); further
/// coordinates are the `axis_*` columns.
const STANDARD_COORDINATES: [(&str, ColumnKind); 5] = [
    ("speed_mps", ColumnKind::F64),
    ("wind_mps", ColumnKind::F64),
    ("pga_g", ColumnKind::F64),
    ("support", ColumnKind::Str),
    ("running", ColumnKind::Str),
];

/// Statistic suffixes written per indicator by [`aggregate_cells`], in
/// column order.
const STAT_SUFFIXES: [&str; 8] = [
    "mean",
    "std",
    "p50",
    "p95",
    "max",
    "exceed",
    "exceed_lo",
    "exceed_hi",
];

// ---------------------------------------------------------------------------
// Public types
// ---------------------------------------------------------------------------

/// How a cell is judged safe. Every indicator of [`INDICATORS`] is judged
/// against its limit; the cell is safe when all of them pass. Failed samples
/// count as exceedances (see the module documentation).
///
/// In TOML/JSON: `{ rule = "p95-below-limit" }`, `{ rule = "max-below-limit" }`
/// or `{ rule = "exceedance-below", fraction = 0.05 }`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SafetyRule {
    /// The 95th percentile (type 7) of every indicator is below its limit.
    /// The default.
    #[default]
    P95BelowLimit,
    /// The largest sample of every indicator is below its limit.
    MaxBelowLimit,
    /// For every indicator, the fraction of samples above its limit is below
    /// `fraction` (a point estimate; dimensionless, in (0, 1]).
    ExceedanceBelow {
        /// Allowed exceedance fraction, in (0, 1].
        fraction: f64,
    },
}

impl SafetyRule {
    /// Refuses an exceedance fraction outside (0, 1] (the sweep planner
    /// calls this before anything runs).
    pub fn validate(&self) -> Result<(), AggregateError> {
        if let SafetyRule::ExceedanceBelow { fraction } = *self
            && !(fraction > 0.0 && fraction <= 1.0)
        {
            return Err(AggregateError::BadValue {
                column: "rule.fraction".into(),
                detail: format!("exceedance fraction {fraction} is not in (0, 1]"),
            });
        }
        Ok(())
    }

    /// One sentence stating the rule, for reports.
    fn sentence(&self) -> String {
        let what = match *self {
            SafetyRule::P95BelowLimit => "the 95th percentile (p95) of every safety indicator \
                 over the cell's Monte Carlo samples is below the indicator's limit \
                 (utilisation = p95 / limit)"
                .to_string(),
            SafetyRule::MaxBelowLimit => "the largest value of every safety indicator over \
                 the cell's Monte Carlo samples is below the indicator's limit \
                 (utilisation = max / limit)"
                .to_string(),
            SafetyRule::ExceedanceBelow { fraction } => format!(
                "for every safety indicator, the fraction of the cell's Monte Carlo samples \
                 above the indicator's limit is below {} % (utilisation = exceedance \
                 fraction / {} %)",
                fmt_num(fraction * 100.0),
                fmt_num(fraction * 100.0)
            ),
        };
        format!(
            "A cell (one combination of the sweep axes) is judged safe when {what}; \
             diverged or failed samples count as exceedances of every limit."
        )
    }
}

/// Errors of this module.
#[derive(Debug, thiserror::Error)]
pub enum AggregateError {
    /// A required column is absent.
    #[error("missing column {0:?}")]
    MissingColumn(String),
    /// A column has the wrong kind, or a value (or limit, or rule parameter)
    /// is unusable.
    #[error("bad value in {column:?}: {detail}")]
    BadValue {
        /// The column (or parameter) concerned.
        column: String,
        /// What is wrong, naming the cell or sample where one is involved.
        detail: String,
    },
    /// A safety-zone plot could not be rendered.
    #[error("plot failed: {0}")]
    Plot(String),
}

// ---------------------------------------------------------------------------
// Basic statistics
// ---------------------------------------------------------------------------

/// Wilson score interval `(lo, hi)` for a binomial proportion with
/// `successes` of `n` trials and normal quantile `z` (use [`Z95`] = 1.959964
/// for 95 %). Dimensionless, within [0, 1]; `lo` is exactly 0 when
/// `successes == 0` and `hi` exactly 1 when `successes == n`.
///
/// `n == 0` gives the uninformative `(0, 1)`; `successes > n` or a negative
/// or non-finite `z` gives `(NaN, NaN)`.
pub fn wilson_interval(successes: u64, n: u64, z: f64) -> (f64, f64) {
    if successes > n || !(z >= 0.0) || !z.is_finite() {
        return (f64::NAN, f64::NAN);
    }
    if n == 0 {
        return (0.0, 1.0);
    }
    let nf = n as f64;
    let p = successes as f64 / nf;
    let z2 = z * z;
    let denom = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / denom;
    let half = z / denom * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    let lo = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if successes == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (lo, hi)
}

/// The `p`-quantile (`p` in [0, 1], e.g. 0.95) of ascending `sorted` values,
/// interpolating linearly between order statistics (Hyndman–Fan type 7, the
/// default of R and NumPy): with `h = (n − 1) p`,
/// `x[⌊h⌋] + (h − ⌊h⌋) (x[⌊h⌋+1] − x[⌊h⌋])`.
///
/// Returns NaN for an empty slice or `p` outside [0, 1]. `+∞` values are
/// allowed at the top (a quantile that needs them is `+∞`). The slice must be
/// sorted ascending; this is not checked.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    let n = sorted.len();
    let h = (n - 1) as f64 * p;
    let lo = (h.floor() as usize).min(n - 1);
    let frac = h - lo as f64;
    let a = sorted[lo];
    if frac == 0.0 || lo + 1 >= n {
        return a;
    }
    let b = sorted[lo + 1];
    if a == b {
        return a;
    }
    a + frac * (b - a)
}

// ---------------------------------------------------------------------------
// Cell statistics
// ---------------------------------------------------------------------------

/// Statistics of one indicator in one cell.
struct IndicatorStats {
    mean: f64,
    std: f64,
    p50: f64,
    p95: f64,
    max: f64,
    exceed: f64,
    exceed_lo: f64,
    exceed_hi: f64,
    /// Utilisation by the rule, failures counted as +∞ responses.
    utilisation: f64,
    /// Tie-breaker between indicators: the same statistic over ok samples
    /// only (max for the exceedance rule), divided by the limit.
    secondary: f64,
    /// Confidence interval of the rule's statistic (failures counted as
    /// +∞ responses), NaN where the sample count cannot resolve a bound;
    /// both NaN under the max rule, which has no estimated quantity.
    rule_lo: f64,
    /// Upper bound, see `rule_lo`.
    rule_hi: f64,
    /// The verdict with its confidence.
    verdict: Verdict,
}

/// A verdict that says how sure it is (docs/DESIGN.md §7, "Confidence").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The rule's statistic is below the limit with the stated confidence.
    Safe,
    /// The rule's statistic is at or above the limit with the stated
    /// confidence.
    Unsafe,
    /// The confidence interval straddles the limit, or the sample count
    /// cannot resolve the bound that would decide.
    Undecided,
}

impl Verdict {
    /// `"safe"`, `"unsafe"` or `"undecided"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Safe => "safe",
            Verdict::Unsafe => "unsafe",
            Verdict::Undecided => "undecided",
        }
    }

    /// Parses [`Verdict::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "safe" => Some(Verdict::Safe),
            "unsafe" => Some(Verdict::Unsafe),
            "undecided" => Some(Verdict::Undecided),
            _ => None,
        }
    }

    /// The verdict of an interval `(lo, hi)` of a statistic judged by
    /// `statistic < threshold`: safe when `hi < threshold`, unsafe when
    /// `lo ≥ threshold`, else undecided (a NaN bound decides nothing).
    pub fn of_interval(lo: f64, hi: f64, threshold: f64) -> Self {
        if hi < threshold {
            Verdict::Safe
        } else if lo >= threshold {
            Verdict::Unsafe
        } else {
            Verdict::Undecided
        }
    }

    /// The cell's verdict from its indicators': unsafe when any is unsafe,
    /// safe when all are safe, else undecided.
    pub fn combine(vs: impl IntoIterator<Item = Verdict>) -> Self {
        let mut all_safe = true;
        for v in vs {
            match v {
                Verdict::Unsafe => return Verdict::Unsafe,
                Verdict::Undecided => all_safe = false,
                Verdict::Safe => {}
            }
        }
        if all_safe {
            Verdict::Safe
        } else {
            Verdict::Undecided
        }
    }
}

/// The suffix of the columns `{indicator}_{suffix}_lo` / `_hi` holding the
/// confidence interval of what `rule` judges: `p95` for the p95 rule,
/// `exceed_verdict` (the exceedance fraction with failures counted) for the
/// exceedance rule, none for the max rule (it judges the samples
/// themselves, nothing is estimated).
pub fn rule_interval_suffix(rule: SafetyRule) -> Option<&'static str> {
    match rule {
        SafetyRule::P95BelowLimit => Some("p95"),
        SafetyRule::MaxBelowLimit => None,
        SafetyRule::ExceedanceBelow { .. } => Some("exceed_verdict"),
    }
}

/// Statistics of the ok values `ok` (finite) of one indicator, with
/// `n_failed` failed samples, against `limit` under `rule`.
fn indicator_stats(
    ok: &mut [f64],
    n_failed: usize,
    limit: f64,
    rule: SafetyRule,
    level: f64,
) -> IndicatorStats {
    ok.sort_by(f64::total_cmp);
    let n = ok.len();
    let mean = if n == 0 {
        f64::NAN
    } else {
        ok.iter().sum::<f64>() / n as f64
    };
    let std = if n < 2 {
        f64::NAN
    } else {
        (ok.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
    };
    let p50 = percentile(ok, 0.5);
    let p95 = percentile(ok, 0.95);
    let max = ok.last().copied().unwrap_or(f64::NAN);
    let above = ok.iter().filter(|&&x| x > limit).count();
    let exceed = if n == 0 {
        f64::NAN
    } else {
        above as f64 / n as f64
    };
    let (exceed_lo, exceed_hi) = wilson_interval(above as u64, n as u64, Z95);
    let total = n + n_failed;
    let (utilisation, secondary, rule_lo, rule_hi, verdict) = match rule {
        SafetyRule::P95BelowLimit => {
            let mut padded = ok.to_vec();
            padded.resize(total, f64::INFINITY);
            let u = if n_failed == 0 {
                p95
            } else {
                percentile(&padded, 0.95)
            };
            let (lo, hi) = quantile_ci(&padded, 0.95, level);
            let v = Verdict::of_interval(lo, hi, limit);
            (u / limit, p95 / limit, lo, hi, v)
        }
        SafetyRule::MaxBelowLimit => {
            let u = if n_failed > 0 { f64::INFINITY } else { max };
            let v = if u < limit {
                Verdict::Safe
            } else {
                Verdict::Unsafe
            };
            (u / limit, max / limit, f64::NAN, f64::NAN, v)
        }
        SafetyRule::ExceedanceBelow { fraction } => {
            let e = (above + n_failed) as f64 / total as f64;
            let (lo, hi) =
                wilson_interval((above + n_failed) as u64, total as u64, two_sided_z(level));
            let v = Verdict::of_interval(lo, hi, fraction);
            (e / fraction, max / limit, lo, hi, v)
        }
    };
    IndicatorStats {
        mean,
        std,
        p50,
        p95,
        max,
        exceed,
        exceed_lo,
        exceed_hi,
        utilisation,
        secondary,
        rule_lo,
        rule_hi,
        verdict,
    }
}

/// The per-indicator verdict of an indicator the run does not compute
/// (beside `safe`, `unsafe` and `undecided`); it does not enter the cell's
/// verdict.
pub const NOT_COMPUTED: &str = "not computed";

/// Whether an indicator is not computed in a cell: NaN in every one of its
/// (at least one) ok samples.
fn not_computed(ok: &[f64]) -> bool {
    !ok.is_empty() && ok.iter().all(|x| x.is_nan())
}

/// NaN-last comparison key (NaN compares below everything).
fn nan_low(x: f64) -> f64 {
    if x.is_nan() { f64::NEG_INFINITY } else { x }
}

/// Resolves `limits` to [`INDICATORS`] order: every indicator needs exactly
/// one finite, positive limit, and every name must be an indicator.
fn resolve_limits(limits: &[(String, f64)]) -> Result<[f64; N_INDICATORS], AggregateError> {
    let mut out = [f64::NAN; N_INDICATORS];
    let mut seen = [false; N_INDICATORS];
    for (name, value) in limits {
        let Some(i) = INDICATORS.iter().position(|n| n == name) else {
            return Err(AggregateError::BadValue {
                column: name.clone(),
                detail: format!(
                    "a limit is given for {name:?}, which is not a safety indicator \
                     (expected one of {})",
                    INDICATORS.join(", ")
                ),
            });
        };
        if seen[i] {
            return Err(AggregateError::BadValue {
                column: name.clone(),
                detail: "the limit is given twice".into(),
            });
        }
        if !(*value > 0.0 && value.is_finite()) {
            return Err(AggregateError::BadValue {
                column: name.clone(),
                detail: format!("limit {value} must be positive and finite"),
            });
        }
        seen[i] = true;
        out[i] = *value;
    }
    if let Some(i) = seen.iter().position(|s| !s) {
        return Err(AggregateError::BadValue {
            column: INDICATORS[i].into(),
            detail: "no limit given for this indicator".into(),
        });
    }
    Ok(out)
}

/// Per-cell statistics of a samples table (one row per Monte Carlo sample).
///
/// Input columns: `cell` (U64), `status` (Str: `"ok"`, `"diverged"`,
/// `"error"`), the indicators of [`INDICATORS`] (F64, in their units;
/// values of failed samples are ignored, values of ok samples must be
/// finite), the coordinate columns (see the module documentation; all
/// samples of a cell must agree on them) and optionally `sample` (U64; a
/// sample index repeated within a cell is refused, which catches shards
/// merged twice). Other columns (`seed`, `reason`, `run_time_s`, …) are
/// ignored.
///
/// `limits` gives one finite, positive limit per indicator, by name, in the
/// indicator's unit (e.g. `("bridge_lat_acc_mps2", 1.4)`).
///
/// Output, one row per cell sorted by `cell`: `cell`, the coordinates (in
/// input column order), `n_samples`, `n_ok`, `n_failed` (U64), then per
/// indicator `<name>_mean`, `_std` (sample standard deviation, n − 1),
/// `_p50`, `_p95` (type 7, see [`percentile`]), `_max` (all in the
/// indicator's unit; over the ok samples; NaN when there are none, `_std`
/// also with a single ok sample), `_exceed` (fraction of ok samples above the
/// limit), `_exceed_lo`, `_exceed_hi` (its 95 % Wilson interval), then
/// `safe` (Bool, by `rule`, failed samples counted as exceedances),
/// `governing_indicator` (Str) and `governing_utilisation` (F64,
/// dimensionless): the indicator with the highest utilisation under `rule`
/// (p95 / limit, max / limit, or verdict exceedance fraction / allowed
/// fraction; `+∞` when failed samples decide it). Ties are broken by the
/// same statistic over the ok samples (max for the exceedance rule), then by
/// [`INDICATORS`] order. `safe` ⇔ `governing_utilisation < 1`.
pub fn aggregate_cells(
    samples: &Table,
    limits: &[(String, f64)],
    rule: SafetyRule,
) -> Result<Table, AggregateError> {
    samples.validate().map_err(table_err)?;
    rule.validate()?;
    resolve_limits(limits)?;
    aggregate_cells_per_cell(samples, &|_| limits.to_vec(), rule)
}

/// [`aggregate_cells`] with limits that depend on the cell: `limits_of(c)`
/// gives the limits of cell `c` (e.g. L/900 of that cell's own span when
/// the span is a sweep axis). Each cell's limits are checked as in
/// [`aggregate_cells`].
pub fn aggregate_cells_per_cell(
    samples: &Table,
    limits_of: &dyn Fn(u64) -> Vec<(String, f64)>,
    rule: SafetyRule,
) -> Result<Table, AggregateError> {
    aggregate_cells_at(samples, limits_of, rule, DEFAULT_CONFIDENCE)
}

/// Refuses a confidence level outside (0, 1).
pub fn validate_confidence(level: f64) -> Result<(), AggregateError> {
    if level > 0.0 && level < 1.0 {
        Ok(())
    } else {
        Err(AggregateError::BadValue {
            column: "confidence".into(),
            detail: format!("confidence level {level} is not in (0, 1)"),
        })
    }
}

/// [`aggregate_cells_per_cell`] with the verdicts' confidence `level` in
/// (0, 1) (e.g. 0.95). After `governing_utilisation` it appends, per
/// indicator, the interval of what the rule judges at that level
/// (`<name>_p95_lo`, `_p95_hi`: distribution-free, from order statistics,
/// see [`crate::reliability::quantile_ci`]; `<name>_exceed_verdict_lo`,
/// `_hi`: Wilson interval of the exceedance fraction with failures counted;
/// none for the max rule), NaN where the sample count cannot resolve a
/// bound, and `<name>_verdict` (Str: `safe`, `unsafe`, `undecided`); then
/// the cell's `verdict` (unsafe when an indicator is unsafe, safe when all
/// are safe, else undecided). The point verdict `safe` is kept beside it.
pub fn aggregate_cells_at(
    samples: &Table,
    limits_of: &dyn Fn(u64) -> Vec<(String, f64)>,
    rule: SafetyRule,
    level: f64,
) -> Result<Table, AggregateError> {
    samples.validate().map_err(table_err)?;
    rule.validate()?;
    validate_confidence(level)?;
    let cell = u64_col(samples, "cell")?;
    let status = str_col(samples, "status")?;
    let indicators: Vec<&[f64]> = INDICATORS
        .iter()
        .map(|n| f64_col(samples, n))
        .collect::<Result<_, _>>()?;
    let sample = match samples.column("sample") {
        None => None,
        Some(_) => Some(u64_col(samples, "sample")?),
    };
    let coords = coordinate_columns(samples)?;

    let mut groups: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for (row, &c) in cell.iter().enumerate() {
        groups.entry(c).or_default().push(row);
    }

    let mut out = CellColumns::with_capacity(groups.len());

    for (&c, rows) in &groups {
        let limit_values = resolve_limits(&limits_of(c)).map_err(|e| match e {
            AggregateError::BadValue { column, detail } => AggregateError::BadValue {
                column,
                detail: format!("cell {c}: {detail}"),
            },
            other => other,
        })?;
        let first = rows[0];
        let ok_rows = cell_ok_rows(samples, &coords, sample, status, c, rows)?;
        let n_failed = rows.len() - ok_rows.len();
        let mut best: Option<(usize, f64, f64)> = None;
        let mut verdicts = Vec::with_capacity(N_INDICATORS);
        for (i, values) in indicators.iter().enumerate() {
            let mut ok: Vec<f64> = ok_rows.iter().map(|&r| values[r]).collect();
            if not_computed(&ok) {
                // NaN in every ok sample: an indicator the run does not
                // compute (the kinematic contact's wheel–rail relative
                // displacements, docs/DESIGN.md §3.3): NaN statistics, not
                // judged.
                for k in 0..8 {
                    out.stats[i * 8 + k].push(f64::NAN);
                }
                out.ci[i][0].push(f64::NAN);
                out.ci[i][1].push(f64::NAN);
                out.ind_verdicts[i].push(NOT_COMPUTED.to_string());
                continue;
            }
            if let Some(pos) = ok.iter().position(|x| !x.is_finite()) {
                return Err(AggregateError::BadValue {
                    column: INDICATORS[i].into(),
                    detail: format!(
                        "cell {c}, row {}: value {} in a sample with status \"ok\"",
                        ok_rows[pos], ok[pos]
                    ),
                });
            }
            let s = indicator_stats(&mut ok, n_failed, limit_values[i], rule, level);
            out.ci[i][0].push(s.rule_lo);
            out.ci[i][1].push(s.rule_hi);
            out.ind_verdicts[i].push(s.verdict.as_str().to_string());
            verdicts.push(s.verdict);
            for (k, v) in [
                s.mean,
                s.std,
                s.p50,
                s.p95,
                s.max,
                s.exceed,
                s.exceed_lo,
                s.exceed_hi,
            ]
            .into_iter()
            .enumerate()
            {
                out.stats[i * 8 + k].push(v);
            }
            let better = match best {
                None => true,
                Some((_, u, sec)) => match nan_low(s.utilisation).total_cmp(&nan_low(u)) {
                    Ordering::Greater => true,
                    Ordering::Less => false,
                    Ordering::Equal => nan_low(s.secondary) > nan_low(sec),
                },
            };
            if better {
                best = Some((i, s.utilisation, s.secondary));
            }
        }
        let (gi, gu, _) = best.expect("there are indicators");
        out.cells.push(c);
        out.first_rows.push(first);
        out.n_samples.push(rows.len() as u64);
        out.n_ok.push(ok_rows.len() as u64);
        out.n_failed.push(n_failed as u64);
        // NaN utilisation (impossible: a cell has samples, and without ok
        // samples the utilisation is +∞) would fail this test too.
        out.safe.push(gu < 1.0);
        out.gov_name.push(INDICATORS[gi].to_string());
        out.gov_util.push(gu);
        out.cell_verdicts
            .push(Verdict::combine(verdicts).as_str().to_string());
    }
    out.into_table(samples, &coords, rule)
}

/// The per-cell columns of [`aggregate_cells_at`], one entry per cell in
/// cell order; [`CellColumns::into_table`] lays them out as the cells table
/// (docs/DESIGN.md §10.2).
struct CellColumns {
    cells: Vec<u64>,
    /// A sample row of each cell, for its coordinates.
    first_rows: Vec<usize>,
    n_samples: Vec<u64>,
    n_ok: Vec<u64>,
    n_failed: Vec<u64>,
    /// Per indicator, its 8 statistics in [`STAT_SUFFIXES`] order.
    stats: Vec<Vec<f64>>,
    safe: Vec<bool>,
    gov_name: Vec<String>,
    gov_util: Vec<f64>,
    /// Per indicator, the rule statistic's interval (lo, hi).
    ci: Vec<[Vec<f64>; 2]>,
    ind_verdicts: Vec<Vec<String>>,
    cell_verdicts: Vec<String>,
}

impl CellColumns {
    fn with_capacity(n_cells: usize) -> Self {
        CellColumns {
            cells: Vec::with_capacity(n_cells),
            first_rows: Vec::with_capacity(n_cells),
            n_samples: Vec::with_capacity(n_cells),
            n_ok: Vec::with_capacity(n_cells),
            n_failed: Vec::with_capacity(n_cells),
            stats: vec![Vec::with_capacity(n_cells); INDICATORS.len() * 8],
            safe: Vec::with_capacity(n_cells),
            gov_name: Vec::with_capacity(n_cells),
            gov_util: Vec::with_capacity(n_cells),
            ci: vec![[Vec::new(), Vec::new()]; N_INDICATORS],
            ind_verdicts: vec![Vec::new(); N_INDICATORS],
            cell_verdicts: Vec::with_capacity(n_cells),
        }
    }

    /// The cells table: cell, coordinates, counts, statistics, verdicts.
    fn into_table(
        self,
        samples: &Table,
        coords: &[String],
        rule: SafetyRule,
    ) -> Result<Table, AggregateError> {
        let mut out = Table::new();
        push(&mut out, "cell", ColumnData::U64(self.cells))?;
        for name in coords {
            let col = samples.column(name).expect("coordinate column exists");
            push(&mut out, name, take(col, &self.first_rows))?;
        }
        push(&mut out, "n_samples", ColumnData::U64(self.n_samples))?;
        push(&mut out, "n_ok", ColumnData::U64(self.n_ok))?;
        push(&mut out, "n_failed", ColumnData::U64(self.n_failed))?;
        let mut stats = self.stats.into_iter();
        for name in INDICATORS {
            for suffix in STAT_SUFFIXES {
                let v = stats.next().expect("one vector per statistic");
                push(&mut out, format!("{name}_{suffix}"), ColumnData::F64(v))?;
            }
        }
        push(&mut out, "safe", ColumnData::Bool(self.safe))?;
        push(
            &mut out,
            "governing_indicator",
            ColumnData::Str(self.gov_name),
        )?;
        push(
            &mut out,
            "governing_utilisation",
            ColumnData::F64(self.gov_util),
        )?;
        let suffix = rule_interval_suffix(rule);
        for ((name, [lo, hi]), v) in INDICATORS.iter().zip(self.ci).zip(self.ind_verdicts) {
            if let Some(q) = suffix {
                push(&mut out, format!("{name}_{q}_lo"), ColumnData::F64(lo))?;
                push(&mut out, format!("{name}_{q}_hi"), ColumnData::F64(hi))?;
            }
            push(&mut out, format!("{name}_verdict"), ColumnData::Str(v))?;
        }
        push(&mut out, "verdict", ColumnData::Str(self.cell_verdicts))?;
        Ok(out)
    }
}

/// The ok rows of cell `c` (sample rows `rows`), after checking that its
/// samples agree on every coordinate, that no sample number repeats, and
/// that every status is "ok", "diverged" or "error".
fn cell_ok_rows(
    samples: &Table,
    coords: &[String],
    sample: Option<&[u64]>,
    status: &[String],
    c: u64,
    rows: &[usize],
) -> Result<Vec<usize>, AggregateError> {
    let first = rows[0];
    for name in coords {
        let col = samples.column(name).expect("coordinate column exists");
        if let Some(&r) = rows
            .iter()
            .find(|&&r| value_at(col, r) != value_at(col, first))
        {
            return Err(AggregateError::BadValue {
                column: name.clone(),
                detail: format!(
                    "cell {c}: samples disagree on the coordinate ({} at row {first}, {} at row {r})",
                    value_at(col, first),
                    value_at(col, r)
                ),
            });
        }
    }
    if let Some(sample) = sample {
        let mut seen = BTreeSet::new();
        for &r in rows {
            if !seen.insert(sample[r]) {
                return Err(AggregateError::BadValue {
                    column: "sample".into(),
                    detail: format!("cell {c}: sample {} appears twice", sample[r]),
                });
            }
        }
    }
    let mut ok_rows = Vec::with_capacity(rows.len());
    for &r in rows {
        match status[r].as_str() {
            "ok" => ok_rows.push(r),
            "diverged" | "error" => {}
            other => {
                return Err(AggregateError::BadValue {
                    column: "status".into(),
                    detail: format!(
                        "cell {c}, row {r}: status {other:?} is not \"ok\", \"diverged\" or \"error\""
                    ),
                });
            }
        }
    }
    Ok(ok_rows)
}

// ---------------------------------------------------------------------------
// Reliability: extreme-value fits of the per-run maxima
// ---------------------------------------------------------------------------

/// Per-indicator columns of [`reliability_table`] after the key columns,
/// all F64.
const RELIABILITY_F64: [&str; 22] = [
    "limit",
    "exceed",
    "exceed_lo",
    "exceed_hi",
    "beta_empirical",
    "pf_resolved_min",
    "gumbel_mu",
    "gumbel_sigma",
    "gumbel_ad",
    "gumbel_pf",
    "gumbel_beta",
    "gev_mu",
    "gev_sigma",
    "gev_xi",
    "gev_mu_se",
    "gev_sigma_se",
    "gev_xi_se",
    "gev_ad",
    "gev_pf",
    "gev_beta",
    "gumbel_log_lik",
    "gev_log_lik",
];

/// Whether a fitted P_f is within what `n` samples resolve: `"sample"`
/// when P_f ≥ 1/n (an exceedance is expected among the samples), `"model
/// estimate"` below (the fit's tail beyond the data), empty when NaN.
fn pf_basis(pf: f64, n: usize) -> String {
    if pf.is_nan() || n == 0 {
        String::new()
    } else if pf >= 1.0 / n as f64 {
        "sample".into()
    } else {
        "model estimate".into()
    }
}

/// Reliability of every (cell, indicator) from a samples table (as for
/// [`aggregate_cells_at`]): one row per cell and indicator, sorted by cell
/// then [`INDICATORS`] order. Columns: `cell` (U64), the coordinates,
/// `indicator` (Str), `n_ok`, `n_failed` (U64), then (F64) `limit`;
/// `exceed` = P(max > limit) over the ok samples, `exceed_lo`, `exceed_hi`
/// its Wilson interval at `level`, `beta_empirical` = −Φ⁻¹(exceed);
/// `pf_resolved_min` = 1/n_ok, the smallest probability the samples
/// resolve; the Gumbel fit by maximum likelihood (`gumbel_mu`,
/// `gumbel_sigma` in the indicator's unit), its Anderson–Darling A²
/// (`gumbel_ad`; misfit at 5 % when A²(1 + 0.2/√n) > 0.757), `gumbel_pf`
/// = P(max > limit) of the fit, `gumbel_beta` = −Φ⁻¹(gumbel_pf); the GEV
/// fit likewise (`gev_mu`, `gev_sigma`, `gev_xi`, their standard errors
/// `_se`, `gev_ad`, `gev_pf`, `gev_beta`); the maximised log-likelihoods
/// (`gumbel_log_lik`, `gev_log_lik`: twice their difference is the
/// likelihood-ratio statistic of ξ = 0, χ²₁ with 3.84 at 5 %); then
/// `gumbel_pf_basis`, `gev_pf_basis` (Str, see [`pf_basis`]: `sample` or
/// `model estimate`). Fits need at least 3 ok values with spread, else NaN.
/// Failed samples are not in the fits; `n_failed` says how many there are.
pub fn reliability_table(
    samples: &Table,
    limits_of: &dyn Fn(u64) -> Vec<(String, f64)>,
    level: f64,
) -> Result<Table, AggregateError> {
    samples.validate().map_err(table_err)?;
    validate_confidence(level)?;
    let cell = u64_col(samples, "cell")?;
    let status = str_col(samples, "status")?;
    let values: Vec<&[f64]> = INDICATORS
        .iter()
        .map(|n| f64_col(samples, n))
        .collect::<Result<_, _>>()?;
    let coords = coordinate_columns(samples)?;
    let mut groups: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for (row, &c) in cell.iter().enumerate() {
        groups.entry(c).or_default().push(row);
    }
    let z = two_sided_z(level);
    let mut rep_rows = Vec::new();
    let (mut cells_out, mut names, mut n_ok_col, mut n_failed_col) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); RELIABILITY_F64.len()];
    let (mut gum_basis, mut gev_basis) = (Vec::new(), Vec::new());
    for (&c, rows) in &groups {
        let limit_values = resolve_limits(&limits_of(c))?;
        let ok_rows: Vec<usize> = rows
            .iter()
            .copied()
            .filter(|&r| status[r] == "ok")
            .collect();
        for (i, v) in values.iter().enumerate() {
            let x: Vec<f64> = ok_rows.iter().map(|&r| v[r]).collect();
            let limit = limit_values[i];
            let n = x.len();
            let above = x.iter().filter(|&&v| v > limit).count();
            let exceed = if n == 0 {
                f64::NAN
            } else {
                above as f64 / n as f64
            };
            let (lo, hi) = wilson_interval(above as u64, n as u64, z);
            let gum = fit_gumbel(&x);
            let gev = fit_gev(&x);
            let (gum_pf, gev_pf) = (gum.exceedance(limit), gev.exceedance(limit));
            let row = [
                limit,
                exceed,
                lo,
                hi,
                reliability_index(exceed),
                if n == 0 { f64::NAN } else { 1.0 / n as f64 },
                gum.mu,
                gum.sigma,
                anderson_darling(&x, &gum),
                gum_pf,
                reliability_index(gum_pf),
                gev.mu,
                gev.sigma,
                gev.xi,
                gev.se[0],
                gev.se[1],
                gev.se[2],
                anderson_darling(&x, &gev),
                gev_pf,
                reliability_index(gev_pf),
                gum.log_lik,
                gev.log_lik,
            ];
            for (col, v) in cols.iter_mut().zip(row) {
                col.push(v);
            }
            gum_basis.push(pf_basis(gum_pf, n));
            gev_basis.push(pf_basis(gev_pf, n));
            rep_rows.push(rows[0]);
            cells_out.push(c);
            names.push(INDICATORS[i].to_string());
            n_ok_col.push(n as u64);
            n_failed_col.push((rows.len() - n) as u64);
        }
    }
    let mut out = Table::new();
    push(&mut out, "cell", ColumnData::U64(cells_out))?;
    for name in &coords {
        let col = samples.column(name).expect("coordinate column exists");
        push(&mut out, name, take(col, &rep_rows))?;
    }
    push(&mut out, "indicator", ColumnData::Str(names))?;
    push(&mut out, "n_ok", ColumnData::U64(n_ok_col))?;
    push(&mut out, "n_failed", ColumnData::U64(n_failed_col))?;
    for (name, col) in RELIABILITY_F64.iter().zip(cols) {
        push(&mut out, *name, ColumnData::F64(col))?;
    }
    push(&mut out, "gumbel_pf_basis", ColumnData::Str(gum_basis))?;
    push(&mut out, "gev_pf_basis", ColumnData::Str(gev_basis))?;
    Ok(out)
}

// ---------------------------------------------------------------------------
// Speed limits
// ---------------------------------------------------------------------------

/// Speed-limit table from a cells table (as written by [`aggregate_cells`]).
///
/// Needs `speed_mps` (F64, m/s), `safe` (Bool), `governing_indicator` (Str),
/// `governing_utilisation` (F64); `n_failed` (U64) is used for the note when
/// present. Cells are grouped by every coordinate except the speed; one row
/// per group, sorted by `support`, `running`, the `axis_*` columns,
/// `wind_mps`, `pga_g` (those present, in that order, which is also their
/// column order). Columns:
///
/// * the group coordinates;
/// * `max_safe_speed_mps` (m/s): the highest tested speed v such that every
///   tested speed ≤ v is safe — a safe speed above an unsafe one does not
///   raise the limit; NaN when even the lowest speed is unsafe;
/// * `next_speed_mps` (m/s): the first (lowest) unsafe speed, NaN if none;
/// * `governing_indicator`, `governing_utilisation`: of the first unsafe
///   speed, or of the highest speed when all are safe;
/// * `note` (Str): `"all speeds safe"`, `"even the lowest speed is unsafe"`,
///   `"safe again at <v> m/s (not credited)"` when a higher speed is safe
///   again, `"<k> failed samples at <v> m/s"` for the governing cell; joined
///   by `"; "`, empty when there is nothing to say; plus `"built on
///   undecided cells at <v>, … m/s"` when a cell the limit rests on (every
///   speed up to the first unsafe one) has the verdict `undecided`;
/// * `limit_verdict`, `next_verdict`, `limit_decided`,
///   `max_decided_safe_speed_mps`: the confidence of the limit (the cells'
///   `verdict` column; without one, the point verdict `safe`), see
///   docs/DESIGN.md §10.3.
///
/// Refuses non-finite speeds and two cells with the same coordinates.
pub fn speed_limit_table(cells: &Table) -> Result<Table, AggregateError> {
    cells.validate().map_err(table_err)?;
    let speed = f64_col(cells, "speed_mps")?;
    let safe = bool_col(cells, "safe")?;
    let gov_name = str_col(cells, "governing_indicator")?;
    let gov_util = f64_col(cells, "governing_utilisation")?;
    let n_failed = match cells.column("n_failed") {
        None => None,
        Some(_) => Some(u64_col(cells, "n_failed")?),
    };
    let verdict = cell_verdicts(cells, safe)?;
    let group_cols = ordered_group_columns(cells, &["speed_mps"])?;
    if let Some(r) = speed.iter().position(|v| !v.is_finite()) {
        return Err(AggregateError::BadValue {
            column: "speed_mps".into(),
            detail: format!("row {r}: speed {}", speed[r]),
        });
    }

    let groups = group_rows(cells, &group_cols);
    let mut reps = Vec::with_capacity(groups.len());
    let mut max_safe = Vec::with_capacity(groups.len());
    let mut next = Vec::with_capacity(groups.len());
    let mut names = Vec::with_capacity(groups.len());
    let mut utils = Vec::with_capacity(groups.len());
    let mut notes = Vec::with_capacity(groups.len());
    let mut conf = LimitConfidence::default();
    for (key, mut rows) in groups {
        rows.sort_by(|&a, &b| speed[a].total_cmp(&speed[b]));
        if let Some(w) = rows.windows(2).find(|w| speed[w[0]] == speed[w[1]]) {
            return Err(AggregateError::BadValue {
                column: "speed_mps".into(),
                detail: format!(
                    "rows {} and {} are the same cell (speed {} m/s, {})",
                    w[0],
                    w[1],
                    fmt_num(speed[w[0]]),
                    describe_key(&group_cols, &key)
                ),
            });
        }
        reps.push(rows[0]);
        let mut note = Vec::new();
        let first_unsafe = rows.iter().position(|&r| !safe[r]);
        let gov_row = match first_unsafe {
            None => {
                let last = rows[rows.len() - 1];
                max_safe.push(speed[last]);
                next.push(f64::NAN);
                note.push("all speeds safe".to_string());
                last
            }
            Some(i) => {
                max_safe.push(if i == 0 { f64::NAN } else { speed[rows[i - 1]] });
                next.push(speed[rows[i]]);
                if i == 0 {
                    note.push("even the lowest speed is unsafe".to_string());
                }
                if let Some(&r) = rows[i + 1..].iter().find(|&&r| safe[r]) {
                    note.push(format!(
                        "safe again at {} m/s (not credited)",
                        fmt_num(speed[r])
                    ));
                }
                rows[i]
            }
        };
        if let Some(nf) = n_failed
            && nf[gov_row] > 0
        {
            note.push(format!(
                "{} failed sample{} at {} m/s",
                nf[gov_row],
                if nf[gov_row] == 1 { "" } else { "s" },
                fmt_num(speed[gov_row])
            ));
        }
        conf.push(&rows, first_unsafe, speed, &verdict, &mut note);
        names.push(gov_name[gov_row].clone());
        utils.push(gov_util[gov_row]);
        notes.push(note.join("; "));
    }

    let mut out = Table::new();
    for name in &group_cols {
        let col = cells.column(name).expect("group column exists");
        push(&mut out, name, take(col, &reps))?;
    }
    push(&mut out, "max_safe_speed_mps", ColumnData::F64(max_safe))?;
    push(&mut out, "next_speed_mps", ColumnData::F64(next))?;
    push(&mut out, "governing_indicator", ColumnData::Str(names))?;
    push(&mut out, "governing_utilisation", ColumnData::F64(utils))?;
    conf.write(&mut out)?;
    push(&mut out, "note", ColumnData::Str(notes))?;
    Ok(out)
}

/// The cells' `verdict` column, or, in a table without one, the point
/// verdict `safe` as `safe`/`unsafe`.
fn cell_verdicts(cells: &Table, safe: &[bool]) -> Result<Vec<Verdict>, AggregateError> {
    match cells.column("verdict") {
        None => Ok(safe
            .iter()
            .map(|&s| if s { Verdict::Safe } else { Verdict::Unsafe })
            .collect()),
        Some(_) => str_col(cells, "verdict")?
            .iter()
            .enumerate()
            .map(|(r, v)| {
                Verdict::parse(v).ok_or_else(|| AggregateError::BadValue {
                    column: "verdict".into(),
                    detail: format!("row {r}: {v:?} is not safe, unsafe or undecided"),
                })
            })
            .collect(),
    }
}

/// The confidence columns of a speed-limit table (docs/DESIGN.md §7,
/// "Confidence"), built group by group.
#[derive(Default)]
struct LimitConfidence {
    limit_verdict: Vec<String>,
    next_verdict: Vec<String>,
    decided: Vec<bool>,
    decided_speed: Vec<f64>,
}

impl LimitConfidence {
    /// One group: `rows` sorted by speed, `first_unsafe` the position of the
    /// first cell whose point verdict is unsafe. The limit rests on the
    /// cells up to and including the first unsafe one; the undecided ones
    /// among them are named in `note`.
    fn push(
        &mut self,
        rows: &[usize],
        first_unsafe: Option<usize>,
        speed: &[f64],
        verdict: &[Verdict],
        note: &mut Vec<String>,
    ) {
        let at_limit = match first_unsafe {
            None => Some(rows[rows.len() - 1]),
            Some(0) => None,
            Some(i) => Some(rows[i - 1]),
        };
        self.limit_verdict.push(
            at_limit
                .map(|r| verdict[r].as_str().to_string())
                .unwrap_or_default(),
        );
        self.next_verdict.push(
            first_unsafe
                .map(|i| verdict[rows[i]].as_str().to_string())
                .unwrap_or_default(),
        );
        let basis = &rows[..first_unsafe.map(|i| i + 1).unwrap_or(rows.len())];
        let undecided: Vec<String> = basis
            .iter()
            .filter(|&&r| verdict[r] == Verdict::Undecided)
            .map(|&r| fmt_num(speed[r]))
            .collect();
        self.decided.push(undecided.is_empty());
        if !undecided.is_empty() {
            note.push(format!(
                "built on undecided cells at {} m/s",
                undecided.join(", ")
            ));
        }
        let n_safe = rows
            .iter()
            .take_while(|&&r| verdict[r] == Verdict::Safe)
            .count();
        self.decided_speed.push(if n_safe == 0 {
            f64::NAN
        } else {
            speed[rows[n_safe - 1]]
        });
    }

    /// Appends `limit_verdict`, `next_verdict` (Str: the verdicts of the
    /// cell at the limit and of the first unsafe one; empty when there is
    /// none), `limit_decided` (Bool: every cell the limit rests on is
    /// decided) and `max_decided_safe_speed_mps` (m/s: the highest speed
    /// with every speed up to it decided safe; NaN when the lowest is not).
    fn write(self, out: &mut Table) -> Result<(), AggregateError> {
        push(out, "limit_verdict", ColumnData::Str(self.limit_verdict))?;
        push(out, "next_verdict", ColumnData::Str(self.next_verdict))?;
        push(out, "limit_decided", ColumnData::Bool(self.decided))?;
        push(
            out,
            "max_decided_safe_speed_mps",
            ColumnData::F64(self.decided_speed),
        )
    }
}

/// A readable Markdown rendering of a [`speed_limit_table`]: `# title` (when
/// not empty), a paragraph stating `rule` and how the limit is defined, a
/// sentence listing the coordinates that are the same in every row, and a
/// table with the coordinates that vary, the speed limit and the first unsafe
/// speed (m/s), the governing indicator, its utilisation and the note.
/// Speeds are in m/s, PGA in g, mean wind Ū(10) in m/s; NaN prints as "—".
/// Missing columns are left out rather than refused.
pub fn speed_limits_markdown(table: &Table, rule: SafetyRule, title: &str) -> String {
    let mut md = String::new();
    if !title.is_empty() {
        let _ = writeln!(md, "# {}\n", title.trim());
    }
    let _ = writeln!(
        md,
        "{} The speed limit is the highest tested speed v such that every tested speed \
         up to v is safe; a safe speed above an unsafe one is not credited. Speeds in m/s, \
         PGA in g, mean wind speed Ū(10) in m/s.\n",
        rule.sentence()
    );
    if table.column("limit_verdict").is_some() {
        md.push_str(
            "Every cell verdict carries its confidence (docs/DESIGN.md §7): *safe* when the \
             upper bound of the confidence interval of the rule's statistic is below the \
             limit, *unsafe* when its lower bound is at or above it, *undecided* otherwise, \
             also when the cell has too few samples to resolve the bound. The verdict at \
             limit is that of the cell at the speed limit; a limit resting on undecided \
             cells says so in the note; the decided-safe limit counts only speeds decided \
             safe.\n\n",
        );
    }
    let coords: Vec<&str> = ["support", "running"]
        .into_iter()
        .chain(
            table
                .columns
                .iter()
                .map(|(n, _)| n.as_str())
                .filter(|n| n.starts_with("axis_")),
        )
        .chain(["wind_mps", "pga_g"])
        .filter(|n| table.column(n).is_some())
        .collect();
    let rows = table.rows();
    if rows == 0 {
        md.push_str("_No cells._\n");
        return md;
    }
    let mut varying = Vec::new();
    let mut constant = Vec::new();
    for &name in &coords {
        let col = table.column(name).expect("present");
        let first = value_at(col, 0);
        if (1..rows).all(|r| value_at(col, r) == first) {
            constant.push(format!(
                "{} {}",
                coord_label(name),
                display_value(name, &first)
            ));
        } else {
            varying.push(name);
        }
    }
    if !constant.is_empty() {
        let _ = writeln!(md, "In every row: {}.\n", constant.join(", "));
    }

    let mut header: Vec<String> = Vec::new();
    let mut cells: Vec<MdCell> = Vec::new();
    for &name in &varying {
        let col = table.column(name).expect("present").clone();
        header.push(coord_header(name));
        cells.push(Box::new(move |r| display_raw(&value_at(&col, r))));
    }
    let f64s = |name: &str| table.f64_column(name).map(<[f64]>::to_vec);
    let strs = |name: &str| match table.column(name) {
        Some(ColumnData::Str(v)) => Some(v.clone()),
        _ => None,
    };
    if let Some(v) = f64s("max_safe_speed_mps") {
        header.push("speed limit (m/s)".into());
        cells.push(Box::new(move |r| fmt_cell(v[r])));
    }
    if let Some(v) = f64s("next_speed_mps") {
        header.push("first unsafe speed (m/s)".into());
        cells.push(Box::new(move |r| fmt_cell(v[r])));
    }
    if let Some(v) = strs("governing_indicator") {
        header.push("governing indicator".into());
        cells.push(Box::new(move |r| indicator_label(&v[r]).0.to_string()));
    }
    if let Some(v) = f64s("governing_utilisation") {
        header.push("utilisation".into());
        cells.push(Box::new(move |r| match v[r] {
            u if u == f64::INFINITY => "∞ (failed runs)".into(),
            u if u.is_nan() => "—".into(),
            u => format!("{u:.3}"),
        }));
    }
    if let Some(v) = strs("limit_verdict") {
        header.push("verdict at limit".into());
        cells.push(Box::new(move |r| v[r].clone()));
    }
    if let Some(v) = f64s("max_decided_safe_speed_mps") {
        header.push("decided-safe limit (m/s)".into());
        cells.push(Box::new(move |r| fmt_cell(v[r])));
    }
    if let Some(v) = strs("note") {
        header.push("note".into());
        cells.push(Box::new(move |r| v[r].clone()));
    }
    let esc = |s: String| s.replace('|', "\\|");
    let _ = writeln!(
        md,
        "| {} |",
        header
            .iter()
            .map(|h| esc(h.clone()))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(md, "|{}", "---|".repeat(header.len()));
    for r in 0..rows {
        let line: Vec<String> = cells.iter().map(|c| esc(c(r))).collect();
        let _ = writeln!(md, "| {} |", line.join(" | "));
    }
    md
}

/// A Markdown table cell renderer: row index → text.
type MdCell = Box<dyn Fn(usize) -> String>;

// ---------------------------------------------------------------------------
// Safety-zone maps
// ---------------------------------------------------------------------------

/// One safety-zone map of [`safety_zone_maps`]: the plot's data, drawn by
/// `io::zones::safety_zone_svg`.
#[derive(Clone, Debug, PartialEq)]
pub struct SafetyZoneMap {
    /// File stem, e.g. `"zone_bridge_lat_acc_mps2_p95_wind_rigid_double"`.
    pub stem: String,
    /// Plot title: the given title (or the statistic) and the group.
    pub title: String,
    /// Vehicle speeds (m/s), ascending: the x grid shared by all maps.
    pub xs: Vec<f64>,
    /// Values of the y coordinate (its unit), ascending: the shared y grid.
    pub ys: Vec<f64>,
    /// The statistic at `(ys[iy], xs[ix])` as `z[iy][ix]`, in its unit; NaN
    /// where there is no cell or its statistic is not finite.
    pub z: Vec<Vec<f64>>,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label (the coordinate and its unit).
    pub y_label: String,
    /// Colour-bar label (the statistic and its unit).
    pub colorbar_label: String,
    /// The limit (unit of the statistic), drawn as the thick contour; the
    /// side `z < limit` is the safe zone.
    pub limit: f64,
    /// Legend text of the limit contour.
    pub limit_label: String,
}

impl SafetyZoneMap {
    /// Whether any grid point holds a finite value (a map without one is
    /// drawn as a note, not a plot).
    pub fn has_data(&self) -> bool {
        self.z.iter().flatten().any(|v| v.is_finite())
    }
}

/// Safety-zone maps like the paper's Figs. 11–14 from a cells table, as
/// data; `io::zones::safety_zone_plots` draws them as SVG.
///
/// `statistic` names an F64 column of `cells` (e.g.
/// `"bridge_lat_acc_mps2_p95"`, in the indicator's unit), mapped over
/// vehicle speed `speed_mps` (x, m/s) × `y_axis` (an F64 coordinate column:
/// `"wind_mps"`, mean wind Ū(10) in m/s, or `"pga_g"`, in g, or an F64
/// `axis_*`). `limit` (same unit as the statistic) bounds the safe zone
/// `statistic < limit`; note that this is the zone of this one statistic,
/// not the combined verdict of the `safe` column (map
/// `governing_utilisation` with limit 1 for that).
///
/// One map per combination of the remaining coordinates (typically
/// `support` × `running`). The x and y grids are the union of the values in
/// the whole table, so all maps share their axes; a grid point without a
/// cell, or whose statistic is not finite (e.g. every sample failed), is
/// NaN ("no data").
///
/// Maps come in group order, the stem being
/// `zone_<statistic>_<y>_<support>_<running>` (`<y>` = `wind`, `pga` or the
/// axis key) plus `<coordinate>-<value>` for any other coordinate that varies
/// in the table, reduced to `[A-Za-z0-9._-]`, e.g.
/// `"zone_bridge_lat_acc_mps2_p95_wind_rigid_double"`. The title is
/// `title` (or a description of the statistic when empty) followed by the
/// group. Errors: missing or mistyped columns, a non-finite `limit` or
/// coordinate, or two cells at the same grid point of one map.
pub fn safety_zone_maps(
    cells: &Table,
    statistic: &str,
    y_axis: &str,
    limit: f64,
    title: &str,
) -> Result<Vec<SafetyZoneMap>, AggregateError> {
    cells.validate().map_err(table_err)?;
    if !limit.is_finite() {
        return Err(AggregateError::BadValue {
            column: statistic.into(),
            detail: format!("limit {limit} is not finite"),
        });
    }
    let coords = coordinate_columns(cells)?;
    let speed = f64_col(cells, "speed_mps")?;
    if y_axis == "speed_mps" || !coords.iter().any(|c| c == y_axis) {
        return Err(match cells.column(y_axis) {
            None => AggregateError::MissingColumn(y_axis.into()),
            Some(_) => AggregateError::BadValue {
                column: y_axis.into(),
                detail: "the y axis must be a coordinate other than speed_mps".into(),
            },
        });
    }
    let yv = f64_col(cells, y_axis)?;
    let z = f64_col(cells, statistic)?;
    for (name, v) in [("speed_mps", speed), (y_axis, yv)] {
        if let Some(r) = v.iter().position(|x| !x.is_finite()) {
            return Err(AggregateError::BadValue {
                column: name.into(),
                detail: format!("row {r}: coordinate {}", v[r]),
            });
        }
    }
    let group_cols = ordered_group_columns(cells, &["speed_mps", y_axis])?;
    let xs = sorted_unique(speed);
    let ys = sorted_unique(yv);
    let groups = group_rows(cells, &group_cols);
    // Coordinates other than support/running only enter the name when they vary.
    let in_name: Vec<bool> = group_cols
        .iter()
        .map(|n| {
            n == "support" || n == "running" || {
                let col = cells.column(n).expect("present");
                let mut vals = (0..cells.rows()).map(|r| value_at(col, r));
                let first = vals.next();
                vals.any(|v| Some(v) != first)
            }
        })
        .collect();
    let (stat_desc, unit) = statistic_label(statistic);
    let y_short = match y_axis {
        "wind_mps" => "wind".to_string(),
        "pga_g" => "pga".to_string(),
        other => other.strip_prefix("axis_").unwrap_or(other).to_string(),
    };
    let unit_sfx = if unit.is_empty() || unit == "–" {
        String::new()
    } else {
        format!(" {unit}")
    };

    let mut out = Vec::with_capacity(groups.len());
    for (key, rows) in groups {
        let mut grid = vec![vec![f64::NAN; xs.len()]; ys.len()];
        let mut filled = vec![vec![false; xs.len()]; ys.len()];
        for &r in &rows {
            let ix = xs.partition_point(|&x| x < speed[r]);
            let iy = ys.partition_point(|&y| y < yv[r]);
            if filled[iy][ix] {
                return Err(AggregateError::BadValue {
                    column: y_axis.into(),
                    detail: format!(
                        "two cells at speed {} m/s, {y_axis} = {} ({})",
                        fmt_num(speed[r]),
                        fmt_num(yv[r]),
                        describe_key(&group_cols, &key)
                    ),
                });
            }
            filled[iy][ix] = true;
            grid[iy][ix] = if z[r].is_finite() { z[r] } else { f64::NAN };
        }
        let (stem, group_desc) = zone_group_name(
            &format!("zone_{statistic}_{y_short}"),
            &group_cols,
            &key,
            &in_name,
        );
        let base = if title.trim().is_empty() {
            stat_desc.clone()
        } else {
            title.trim().to_string()
        };
        let full_title = if group_desc.is_empty() {
            base
        } else {
            format!("{base} — {}", group_desc.join(", "))
        };
        out.push(SafetyZoneMap {
            stem,
            title: full_title,
            xs: xs.clone(),
            ys: ys.clone(),
            z: grid,
            x_label: "vehicle speed v (m/s)".into(),
            y_label: coord_header(y_axis),
            colorbar_label: if unit.is_empty() {
                stat_desc.clone()
            } else {
                format!("{stat_desc} ({unit})")
            },
            limit,
            limit_label: format!("limit {}{unit_sfx}", fmt_num(limit)),
        });
    }
    Ok(out)
}

/// The file stem (`prefix` + the shown group values, sanitised) and the
/// title fragments ("rigid supports", "double running", …) of one group of
/// [`safety_zone_maps`].
fn zone_group_name(
    prefix: &str,
    group_cols: &[String],
    key: &[Value],
    in_name: &[bool],
) -> (String, Vec<String>) {
    let mut stem = prefix.to_string();
    let mut group_desc = Vec::new();
    for ((name, v), &shown) in group_cols.iter().zip(key).zip(in_name) {
        if !shown {
            continue;
        }
        let raw = display_raw(v);
        if name == "support" || name == "running" {
            let _ = write!(stem, "_{raw}");
        } else {
            let short = name.strip_prefix("axis_").unwrap_or(name);
            let _ = write!(stem, "_{short}-{raw}");
        }
        group_desc.push(match name.as_str() {
            "support" => match raw.as_str() {
                "rigid" => "rigid supports".to_string(),
                "lrb" => "LRB supports".to_string(),
                s => format!("{s} supports"),
            },
            "running" => format!("{raw} running"),
            _ => format!("{} {}", coord_label(name), display_value(name, v)),
        });
    }
    (sanitize(&stem), group_desc)
}

// ---------------------------------------------------------------------------
// Helpers: columns, values, grouping, labels
// ---------------------------------------------------------------------------

/// One value of a coordinate column, totally ordered (floats by
/// `total_cmp`, −0 folded into +0) so that it can key a map.
#[derive(Clone, Debug)]
enum Value {
    F(f64),
    I(i64),
    U(u64),
    B(bool),
    S(String),
}

impl Value {
    fn rank(&self) -> u8 {
        match self {
            Value::F(_) => 0,
            Value::I(_) => 1,
            Value::U(_) => 2,
            Value::B(_) => 3,
            Value::S(_) => 4,
        }
    }
}

impl Ord for Value {
    fn cmp(&self, other: &Self) -> Ordering {
        match (self, other) {
            (Value::F(a), Value::F(b)) => a.total_cmp(b),
            (Value::I(a), Value::I(b)) => a.cmp(b),
            (Value::U(a), Value::U(b)) => a.cmp(b),
            (Value::B(a), Value::B(b)) => a.cmp(b),
            (Value::S(a), Value::S(b)) => a.cmp(b),
            _ => self.rank().cmp(&other.rank()),
        }
    }
}

impl PartialOrd for Value {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl PartialEq for Value {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Value {}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&display_raw(self))
    }
}

fn value_at(col: &ColumnData, row: usize) -> Value {
    match col {
        // `+ 0.0` folds −0 into +0.
        ColumnData::F64(v) => Value::F(v[row] + 0.0),
        ColumnData::I64(v) => Value::I(v[row]),
        ColumnData::U64(v) => Value::U(v[row]),
        ColumnData::Bool(v) => Value::B(v[row]),
        ColumnData::Str(v) => Value::S(v[row].clone()),
    }
}

/// The rows `idx` of one column.
fn take(col: &ColumnData, idx: &[usize]) -> ColumnData {
    match col {
        ColumnData::F64(v) => ColumnData::F64(idx.iter().map(|&i| v[i]).collect()),
        ColumnData::I64(v) => ColumnData::I64(idx.iter().map(|&i| v[i]).collect()),
        ColumnData::U64(v) => ColumnData::U64(idx.iter().map(|&i| v[i]).collect()),
        ColumnData::Bool(v) => ColumnData::Bool(idx.iter().map(|&i| v[i]).collect()),
        ColumnData::Str(v) => ColumnData::Str(idx.iter().map(|&i| v[i].clone()).collect()),
    }
}

fn table_err(e: crate::table::TableError) -> AggregateError {
    AggregateError::BadValue {
        column: "<table>".into(),
        detail: e.to_string(),
    }
}

fn push(t: &mut Table, name: impl Into<String>, data: ColumnData) -> Result<(), AggregateError> {
    let name = name.into();
    t.push(name.clone(), data)
        .map_err(|e| AggregateError::BadValue {
            column: name,
            detail: e.to_string(),
        })
}

fn wrong_kind(name: &str, col: &ColumnData, want: ColumnKind) -> AggregateError {
    AggregateError::BadValue {
        column: name.into(),
        detail: format!("column is {:?}, expected {want:?}", col.kind()),
    }
}

fn column<'a>(t: &'a Table, name: &str) -> Result<&'a ColumnData, AggregateError> {
    t.column(name)
        .ok_or_else(|| AggregateError::MissingColumn(name.into()))
}

fn f64_col<'a>(t: &'a Table, name: &str) -> Result<&'a [f64], AggregateError> {
    match column(t, name)? {
        ColumnData::F64(v) => Ok(v),
        c => Err(wrong_kind(name, c, ColumnKind::F64)),
    }
}

fn u64_col<'a>(t: &'a Table, name: &str) -> Result<&'a [u64], AggregateError> {
    match column(t, name)? {
        ColumnData::U64(v) => Ok(v),
        c => Err(wrong_kind(name, c, ColumnKind::U64)),
    }
}

fn str_col<'a>(t: &'a Table, name: &str) -> Result<&'a [String], AggregateError> {
    match column(t, name)? {
        ColumnData::Str(v) => Ok(v),
        c => Err(wrong_kind(name, c, ColumnKind::Str)),
    }
}

fn bool_col<'a>(t: &'a Table, name: &str) -> Result<&'a [bool], AggregateError> {
    match column(t, name)? {
        ColumnData::Bool(v) => Ok(v),
        c => Err(wrong_kind(name, c, ColumnKind::Bool)),
    }
}

/// The coordinate columns of `t` in column order: the standard ones present
/// (kinds checked) and every `axis_*` column.
fn coordinate_columns(t: &Table) -> Result<Vec<String>, AggregateError> {
    let mut out = Vec::new();
    for (name, col) in &t.columns {
        if let Some(&(_, kind)) = STANDARD_COORDINATES.iter().find(|(n, _)| n == name) {
            if col.kind() != kind {
                return Err(wrong_kind(name, col, kind));
            }
            out.push(name.clone());
        } else if name.starts_with("axis_") {
            out.push(name.clone());
        }
    }
    Ok(out)
}

/// The coordinate columns except `exclude`, in report order: `support`,
/// `running`, the `axis_*` columns (in table order), `wind_mps`, `pga_g`.
fn ordered_group_columns(t: &Table, exclude: &[&str]) -> Result<Vec<String>, AggregateError> {
    let coords = coordinate_columns(t)?;
    let rank = |n: &str| match n {
        "support" => 0,
        "running" => 1,
        "wind_mps" => 3,
        "pga_g" => 4,
        _ => 2,
    };
    let mut cols: Vec<String> = coords
        .into_iter()
        .filter(|c| !exclude.contains(&c.as_str()))
        .collect();
    // Stable: axis_* keep their table order.
    cols.sort_by_key(|c| rank(c));
    Ok(cols)
}

/// Rows of `t` grouped by the values of `cols`, groups in key order, rows in
/// table order.
fn group_rows(t: &Table, cols: &[String]) -> BTreeMap<Vec<Value>, Vec<usize>> {
    let data: Vec<&ColumnData> = cols
        .iter()
        .map(|c| t.column(c).expect("group column exists"))
        .collect();
    let mut groups: BTreeMap<Vec<Value>, Vec<usize>> = BTreeMap::new();
    for r in 0..t.rows() {
        let key = data.iter().map(|c| value_at(c, r)).collect();
        groups.entry(key).or_default().push(r);
    }
    groups
}

fn describe_key(cols: &[String], key: &[Value]) -> String {
    if cols.is_empty() {
        return "no other coordinates".into();
    }
    cols.iter()
        .zip(key)
        .map(|(c, v)| format!("{c} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn sorted_unique(v: &[f64]) -> Vec<f64> {
    let mut u: Vec<f64> = v.iter().map(|x| x + 0.0).collect();
    u.sort_by(f64::total_cmp);
    u.dedup();
    u
}

/// Compact decimal text: integers without ".0", float noise trimmed
/// (10 decimals), exponent form outside [1e-4, 1e6).
fn fmt_num(v: f64) -> String {
    if v.is_nan() {
        return "NaN".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-4..1e6).contains(&a) {
        let s = format!("{v:.10}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:e}")
    }
}

/// A table cell: NaN as "—".
fn fmt_cell(v: f64) -> String {
    if v.is_nan() { "—".into() } else { fmt_num(v) }
}

fn display_raw(v: &Value) -> String {
    match v {
        Value::F(x) => fmt_num(*x),
        Value::I(x) => x.to_string(),
        Value::U(x) => x.to_string(),
        Value::B(x) => x.to_string(),
        Value::S(s) => s.clone(),
    }
}

/// A coordinate value with its unit, for prose.
fn display_value(name: &str, v: &Value) -> String {
    let raw = display_raw(v);
    match name {
        "wind_mps" | "speed_mps" => format!("{raw} m/s"),
        "pga_g" => format!("{raw} g"),
        _ => raw,
    }
}

/// A coordinate's name, for prose.
fn coord_label(name: &str) -> String {
    match name {
        "speed_mps" => "vehicle speed".into(),
        "wind_mps" => "mean wind speed Ū(10)".into(),
        "pga_g" => "PGA".into(),
        "support" => "support".into(),
        "running" => "running".into(),
        other => other
            .strip_prefix("axis_")
            .unwrap_or(other)
            .replace('_', " "),
    }
}

/// A coordinate's column header (with unit).
fn coord_header(name: &str) -> String {
    match name {
        "speed_mps" => "vehicle speed v (m/s)".into(),
        "wind_mps" => "mean wind speed Ū(10) (m/s)".into(),
        "pga_g" => "PGA (g)".into(),
        other => coord_label(other),
    }
}

/// Readable description and unit of an indicator (the name itself and ""
/// for an unknown one).
fn indicator_label(name: &str) -> (&str, &'static str) {
    match name {
        "bridge_vert_deflection_m" => ("bridge vertical deflection", "m"),
        "bridge_lat_deflection_m" => ("bridge lateral deflection", "m"),
        "bridge_vert_acc_mps2" => ("bridge vertical acceleration", "m/s²"),
        "bridge_lat_acc_mps2" => ("bridge lateral acceleration", "m/s²"),
        "bearing_disp_m" => ("bearing deformation", "m"),
        "vehicle_vert_acc_mps2" => ("car-body vertical acceleration", "m/s²"),
        "vehicle_lat_acc_mps2" => ("car-body lateral acceleration", "m/s²"),
        "wheel_rail_vert_rel_disp_m" => ("wheel–rail vertical relative displacement", "m"),
        "wheel_rail_lat_rel_disp_m" => ("wheel–rail lateral relative displacement", "m"),
        "derailment_coefficient" => ("derailment coefficient Q/P", "–"),
        "wheel_load_reduction" => ("wheel-load reduction rate ΔP/P", "–"),
        "geometric_derailment_utilisation" => {
            ("geometric derailment (both wheel–rail limits at once)", "–")
        }
        other => (other, ""),
    }
}

/// Readable description and unit of a cells-table statistic column.
fn statistic_label(stat: &str) -> (String, String) {
    if stat == "governing_utilisation" {
        return ("governing utilisation".into(), "–".into());
    }
    // Longest suffix first: "_exceed_lo" before "_exceed".
    let mut suffixes = STAT_SUFFIXES;
    suffixes.sort_by_key(|s| std::cmp::Reverse(s.len()));
    for sfx in suffixes {
        if let Some(ind) = stat.strip_suffix(sfx).and_then(|s| s.strip_suffix('_'))
            && INDICATORS.contains(&ind)
        {
            let (desc, unit) = indicator_label(ind);
            let what = match sfx {
                "mean" => "mean",
                "std" => "standard deviation",
                "p50" => "median (p50)",
                "p95" => "p95",
                "max" => "maximum",
                "exceed" => "exceedance fraction",
                "exceed_lo" => "exceedance fraction, 95 % lower bound",
                _ => "exceedance fraction, 95 % upper bound",
            };
            let unit = if sfx.starts_with("exceed") {
                "–"
            } else {
                unit
            };
            return (format!("{desc}, {what}"), unit.to_string());
        }
    }
    (stat.to_string(), String::new())
}

/// Keeps `[A-Za-z0-9._-]`, replaces anything else by `-`.
fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '-'
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: [f64; N_INDICATORS] = [
        0.036, 0.018, 4.903325, 1.4, 0.25, 6.864655, 4.903325, 0.025, 0.0375, 0.8, 0.6, 1.0,
    ];

    fn limits() -> Vec<(String, f64)> {
        INDICATORS
            .iter()
            .zip(LIMITS)
            .map(|(n, l)| (n.to_string(), l))
            .collect()
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    #[test]
    fn wilson_published_values() {
        // z = 1.96, z² = 3.8416. Wilson: centre = (p + z²/2n)/(1 + z²/n),
        // half = z/(1 + z²/n) · √(p(1−p)/n + z²/4n²).
        // k = 0, n = 10: 1 + z²/n = 1.38416; centre = 0.19208/1.38416 = 0.138770;
        //   half = 1.416021 · √(0.009604) = 1.416021 · 0.098 = 0.138770 → (0, 0.277540).
        let (lo, hi) = wilson_interval(0, 10, 1.96);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.277540).abs() < 1e-4, "{hi}");
        // k = 5, n = 10: centre 0.5; half = 1.416021 · √(0.025 + 0.009604)
        //   = 1.416021 · 0.186022 = 0.263410 → (0.236590, 0.763410).
        let (lo, hi) = wilson_interval(5, 10, 1.96);
        assert!((lo - 0.236590).abs() < 1e-4, "{lo}");
        assert!((hi - 0.763410).abs() < 1e-4, "{hi}");
        // k = 81, n = 263: p = 0.307985; 1 + z²/n = 1.0146068;
        //   centre = (0.307985 + 0.0073034)/1.0146068 = 0.310749;
        //   half = 1.931783 · √(0.000810381 + 0.0000138848) = 1.931783 · 0.0287100
        //   = 0.055462 → (0.255288, 0.366211).
        let (lo, hi) = wilson_interval(81, 263, 1.96);
        assert!((lo - 0.255288).abs() < 1e-4, "{lo}");
        assert!((hi - 0.366211).abs() < 1e-4, "{hi}");
        // k = n = 10 mirrors k = 0.
        let (lo, hi) = wilson_interval(10, 10, 1.96);
        assert!((lo - (1.0 - 0.277540)).abs() < 1e-4, "{lo}");
        assert_eq!(hi, 1.0);
        // k = 6, n = 20 at z = 1.959964 (z² = 3.841459): 1 + z²/n = 1.192073;
        //   centre = (0.3 + 0.0960365)/1.192073 = 0.332225;
        //   half = 1.644168 · √(0.0105 + 0.0024009) = 1.644168 · 0.113582 = 0.186748
        //   → (0.145477, 0.518973).
        let (lo, hi) = wilson_interval(6, 20, Z95);
        assert!((lo - 0.145477).abs() < 1e-4, "{lo}");
        assert!((hi - 0.518973).abs() < 1e-4, "{hi}");
        // Degenerate input.
        assert_eq!(wilson_interval(0, 0, Z95), (0.0, 1.0));
        assert!(wilson_interval(3, 2, Z95).0.is_nan());
        assert!(wilson_interval(1, 2, f64::NAN).1.is_nan());
        // z = 0 collapses to the point estimate.
        let (lo, hi) = wilson_interval(3, 10, 0.0);
        assert!(close(lo, 0.3, 1e-15) && close(hi, 0.3, 1e-15));
    }

    #[test]
    fn percentile_type7() {
        let x: Vec<f64> = (1..=20).map(f64::from).collect();
        // h = 19 · 0.95 = 18.05 → x[18] + 0.05 (x[19] − x[18]) = 19 + 0.05.
        assert!((percentile(&x, 0.95) - 19.05).abs() < 1e-12);
        // h = 9.5 → (10 + 11)/2.
        assert!((percentile(&x, 0.5) - 10.5).abs() < 1e-12);
        assert_eq!(percentile(&x, 0.0), 1.0);
        assert_eq!(percentile(&x, 1.0), 20.0);
        // [1, 2, 4, 8]: p = 0.25 → h = 0.75 → 1 + 0.75·1 = 1.75;
        // p = 0.9 → h = 2.7 → 4 + 0.7·4 = 6.8.
        let y = [1.0, 2.0, 4.0, 8.0];
        assert!((percentile(&y, 0.25) - 1.75).abs() < 1e-12);
        assert!((percentile(&y, 0.9) - 6.8).abs() < 1e-12);
        assert!((percentile(&y, 0.5) - 3.0).abs() < 1e-12);
        assert_eq!(percentile(&[7.5], 0.95), 7.5);
        assert!(percentile(&[], 0.5).is_nan());
        assert!(percentile(&y, 1.5).is_nan());
        assert!(percentile(&y, f64::NAN).is_nan());
        // +∞ at the top: needed → +∞, not needed → finite.
        let z = [1.0, 2.0, f64::INFINITY];
        assert_eq!(percentile(&z, 0.95), f64::INFINITY);
        assert_eq!(percentile(&z, 0.5), 2.0);
        assert_eq!(
            percentile(&[1.0, f64::INFINITY, f64::INFINITY], 0.75),
            f64::INFINITY
        );
    }

    /// Utilisation factor r(s) ∈ {0.5, 0.525, …, 0.975}, permuted over s.
    fn r(s: usize) -> f64 {
        0.5 + 0.025 * ((7 * s) % 20) as f64
    }

    const SPEEDS: [f64; 3] = [4.0, 8.0, 12.0];
    const WINDS: [f64; 2] = [0.0, 30.0];
    const SUPPORTS: [&str; 2] = ["rigid", "lrb"];

    fn cell_id(sup: usize, wi: usize, si: usize) -> u64 {
        ((sup * 2 + wi) * 3 + si) as u64
    }

    /// Utilisation level a(cell, indicator): bridge lateral acceleration
    /// grows with speed and wind and drops on LRB; car-body lateral
    /// acceleration sits at 0.9; the rest are low.
    fn level(sup: usize, wi: usize, si: usize, ind: usize) -> f64 {
        match ind {
            3 => 0.6 + 0.2 * si as f64 + 0.3 * wi as f64 - 0.26 * sup as f64,
            6 => 0.9,
            i => 0.2 + 0.05 * i as f64,
        }
    }

    /// Failed samples: rigid/4 m/s/no wind samples 3 and 11 diverged;
    /// LRB/8 m/s/wind sample 7 errored.
    fn failure(cell: u64, s: usize) -> Option<&'static str> {
        match (cell, s) {
            (0, 3) | (0, 11) => Some("diverged"),
            (c, 7) if c == cell_id(1, 1, 1) => Some("error"),
            _ => None,
        }
    }

    fn value(cell: u64, sup: usize, wi: usize, si: usize, ind: usize, s: usize) -> f64 {
        if failure(cell, s).is_some() {
            f64::NAN
        } else {
            LIMITS[ind] * level(sup, wi, si, ind) * r(s)
        }
    }

    /// (support, wind, speed, sample) indices of one samples row.
    type Row = (usize, usize, usize, usize);

    /// 3 speeds × 2 winds × 2 supports × 20 samples, rows in scrambled order.
    fn samples() -> Table {
        let mut rows: Vec<Row> = Vec::new();
        for s in (0..20).rev() {
            for sup in 0..2 {
                for wi in (0..2).rev() {
                    for si in 0..3 {
                        rows.push((sup, wi, si, s));
                    }
                }
            }
        }
        let mut t = Table::new();
        let col = |f: &dyn Fn(&Row) -> f64| -> Vec<f64> { rows.iter().map(f).collect() };
        t.push(
            "cell",
            ColumnData::U64(rows.iter().map(|&(a, b, c, _)| cell_id(a, b, c)).collect()),
        )
        .unwrap();
        t.push(
            "sample",
            ColumnData::U64(rows.iter().map(|r| r.3 as u64).collect()),
        )
        .unwrap();
        t.push(
            "seed",
            ColumnData::U64(rows.iter().map(|r| 1000 + r.3 as u64).collect()),
        )
        .unwrap();
        t.push("speed_mps", ColumnData::F64(col(&|r| SPEEDS[r.2])))
            .unwrap();
        t.push("wind_mps", ColumnData::F64(col(&|r| WINDS[r.1])))
            .unwrap();
        t.push("pga_g", ColumnData::F64(col(&|_| 0.0))).unwrap();
        t.push(
            "support",
            ColumnData::Str(rows.iter().map(|r| SUPPORTS[r.0].to_string()).collect()),
        )
        .unwrap();
        t.push(
            "running",
            ColumnData::Str(rows.iter().map(|_| "double".to_string()).collect()),
        )
        .unwrap();
        t.push(
            "axis_track_class",
            ColumnData::Str(rows.iter().map(|_| "A".to_string()).collect()),
        )
        .unwrap();
        let status: Vec<String> = rows
            .iter()
            .map(|&(a, b, c, s)| failure(cell_id(a, b, c), s).unwrap_or("ok").to_string())
            .collect();
        t.push(
            "reason",
            ColumnData::Str(
                status
                    .iter()
                    .map(|s| if s == "ok" { "" } else { "boom" }.to_string())
                    .collect(),
            ),
        )
        .unwrap();
        t.push("status", ColumnData::Str(status)).unwrap();
        for (i, name) in INDICATORS.iter().enumerate() {
            t.push(
                *name,
                ColumnData::F64(
                    rows.iter()
                        .map(|&(a, b, c, s)| value(cell_id(a, b, c), a, b, c, i, s))
                        .collect(),
                ),
            )
            .unwrap();
        }
        t.push("run_time_s", ColumnData::F64(col(&|_| 0.5)))
            .unwrap();
        t
    }

    fn row_of(cells: &Table, cell: u64) -> usize {
        u64_col(cells, "cell")
            .unwrap()
            .iter()
            .position(|&c| c == cell)
            .unwrap()
    }

    fn f(cells: &Table, col: &str, row: usize) -> f64 {
        cells.f64_column(col).unwrap_or_else(|| panic!("{col}"))[row]
    }

    fn safe_of(cells: &Table, cell: u64) -> bool {
        bool_col(cells, "safe").unwrap()[row_of(cells, cell)]
    }

    fn gov_of(cells: &Table, cell: u64) -> (String, f64) {
        let r = row_of(cells, cell);
        (
            str_col(cells, "governing_indicator").unwrap()[r].clone(),
            f(cells, "governing_utilisation", r),
        )
    }

    #[test]
    fn aggregate_statistics_match_direct_computation() {
        let cells = aggregate_cells(&samples(), &limits(), SafetyRule::P95BelowLimit).unwrap();
        assert_eq!(cells.rows(), 12);
        assert_eq!(
            u64_col(&cells, "cell").unwrap(),
            &(0..12).collect::<Vec<u64>>()[..],
            "rows sorted by cell"
        );
        let names: Vec<&str> = cells.columns.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            &names[..10],
            &[
                "cell",
                "speed_mps",
                "wind_mps",
                "pga_g",
                "support",
                "running",
                "axis_track_class",
                "n_samples",
                "n_ok",
                "n_failed"
            ]
        );
        assert_eq!(
            names.len(),
            10 + 8 * N_INDICATORS + 3 + 3 * N_INDICATORS + 1
        );
        let at = names.iter().position(|n| *n == "safe").unwrap();
        assert_eq!(
            &names[at..at + 3],
            &["safe", "governing_indicator", "governing_utilisation"]
        );
        assert_eq!(names[at + 3], "bridge_vert_deflection_m_p95_lo");
        assert_eq!(*names.last().unwrap(), "verdict");
        for sup in 0..2 {
            for wi in 0..2 {
                for si in 0..3 {
                    let c = cell_id(sup, wi, si);
                    let row = row_of(&cells, c);
                    assert_eq!(f(&cells, "speed_mps", row), SPEEDS[si]);
                    assert_eq!(f(&cells, "wind_mps", row), WINDS[wi]);
                    assert_eq!(str_col(&cells, "support").unwrap()[row], SUPPORTS[sup]);
                    assert_eq!(str_col(&cells, "axis_track_class").unwrap()[row], "A");
                    let ok_s: Vec<usize> = (0..20).filter(|&s| failure(c, s).is_none()).collect();
                    let n = ok_s.len();
                    assert_eq!(u64_col(&cells, "n_samples").unwrap()[row], 20);
                    assert_eq!(u64_col(&cells, "n_ok").unwrap()[row], n as u64);
                    assert_eq!(u64_col(&cells, "n_failed").unwrap()[row], 20 - n as u64);
                    for (i, name) in INDICATORS.iter().enumerate() {
                        let mut v: Vec<f64> =
                            ok_s.iter().map(|&s| value(c, sup, wi, si, i, s)).collect();
                        let mean = v.iter().sum::<f64>() / n as f64;
                        let var =
                            v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
                        v.sort_by(f64::total_cmp);
                        let h = (n - 1) as f64 * 0.95;
                        let k = h.floor() as usize;
                        let p95 = v[k] + (h - k as f64) * (v[k + 1] - v[k]);
                        let p50 = if n.is_multiple_of(2) {
                            0.5 * (v[n / 2 - 1] + v[n / 2])
                        } else {
                            v[n / 2]
                        };
                        let above = v.iter().filter(|&&x| x > LIMITS[i]).count();
                        let g = |s: &str| f(&cells, &format!("{name}_{s}"), row);
                        assert!(close(g("mean"), mean, 1e-12), "{name} mean cell {c}");
                        assert!(close(g("std"), var.sqrt(), 1e-12), "{name} std cell {c}");
                        assert!(close(g("p50"), p50, 1e-12), "{name} p50 cell {c}");
                        assert!(close(g("p95"), p95, 1e-12), "{name} p95 cell {c}");
                        assert_eq!(g("max"), v[n - 1]);
                        assert_eq!(g("exceed"), above as f64 / n as f64);
                        let (lo, hi) = wilson_interval(above as u64, n as u64, Z95);
                        assert_eq!((g("exceed_lo"), g("exceed_hi")), (lo, hi));
                    }
                }
            }
        }
        // Hand values. Complete cells: r sorted = 0.5, 0.525, …, 0.975, so
        // p95 = 0.95 + 0.05·0.025 = 0.95125 and max = 0.975 (times a · limit).
        let c = cell_id(0, 1, 1); // rigid, 30 m/s wind, 8 m/s: a = 1.1
        let row = row_of(&cells, c);
        let p95 = f(&cells, "bridge_lat_acc_mps2_p95", row);
        assert!(close(p95, 1.4 * 1.1 * 0.95125, 1e-12), "{p95}");
        // 1.1 r > 1 for r ∈ {0.925, 0.95, 0.975}: 3/20.
        assert_eq!(f(&cells, "bridge_lat_acc_mps2_exceed", row), 0.15);
        let c = cell_id(0, 1, 2); // a = 1.3: r ≥ 0.775, 9 of 20
        let row = row_of(&cells, c);
        assert_eq!(f(&cells, "bridge_lat_acc_mps2_exceed", row), 0.45);
        // Mean of r = 0.7375; std of r = 0.025·√(20·21/12) = 0.025·√35 = 0.147902.
        let m = f(&cells, "bridge_lat_acc_mps2_mean", row);
        assert!(close(m, 1.4 * 1.3 * 0.7375, 1e-12), "{m}");
        let sd = f(&cells, "bridge_lat_acc_mps2_std", row);
        assert!(close(sd, 1.4 * 1.3 * 0.025 * 35f64.sqrt(), 1e-12), "{sd}");
        // Wilson(9, 20) at 95 %: centre = (0.45 + 0.0960365)/1.192073 = 0.458056,
        // half = 1.644168 · √(0.012375 + 0.0024009) = 0.199858 → (0.2582, 0.6579).
        let lo = f(&cells, "bridge_lat_acc_mps2_exceed_lo", row);
        let hi = f(&cells, "bridge_lat_acc_mps2_exceed_hi", row);
        assert!(
            (lo - 0.2582).abs() < 1e-4 && (hi - 0.6579).abs() < 1e-4,
            "{lo} {hi}"
        );
        // Cell 0 has 18 ok samples; its exceedance is over the ok ones: 0/18.
        let row = row_of(&cells, 0);
        assert_eq!(f(&cells, "bridge_lat_acc_mps2_exceed", row), 0.0);
        let hi = f(&cells, "bridge_lat_acc_mps2_exceed_hi", row);
        // Wilson(0, 18): hi = z²/n / (1 + z²/n) = 0.213414/1.213414 = 0.175879.
        assert!((hi - 0.175879).abs() < 1e-4, "{hi}");
    }

    #[test]
    fn verdicts_under_each_rule() {
        let s = samples();
        let p95 = aggregate_cells(&s, &limits(), SafetyRule::P95BelowLimit).unwrap();
        let max = aggregate_cells(&s, &limits(), SafetyRule::MaxBelowLimit).unwrap();
        let ex10 =
            aggregate_cells(&s, &limits(), SafetyRule::ExceedanceBelow { fraction: 0.1 }).unwrap();
        let ex05 = aggregate_cells(
            &s,
            &limits(),
            SafetyRule::ExceedanceBelow { fraction: 0.05 },
        )
        .unwrap();
        let ex20 =
            aggregate_cells(&s, &limits(), SafetyRule::ExceedanceBelow { fraction: 0.2 }).unwrap();

        // rigid, no wind, 12 m/s: a = 1.0 → p95 0.95125, max 0.975: safe by all.
        let c = cell_id(0, 0, 2);
        assert!(safe_of(&p95, c) && safe_of(&max, c) && safe_of(&ex05, c));
        let (g, u) = gov_of(&p95, c);
        assert_eq!(g, "bridge_lat_acc_mps2");
        assert!(close(u, 0.95125, 1e-12), "{u}");
        let (g, u) = gov_of(&max, c);
        assert_eq!(g, "bridge_lat_acc_mps2");
        assert!(close(u, 0.975, 1e-12), "{u}");

        // LRB, wind, 12 m/s: a = 1.04 → p95 0.98930 safe, max 1.014 unsafe;
        // only r = 0.975 exceeds: 1/20 = 0.05 → safe below 10 %, not below 5 %.
        let c = cell_id(1, 1, 2);
        assert!(safe_of(&p95, c));
        assert!(!safe_of(&max, c));
        assert!(safe_of(&ex10, c));
        assert!(!safe_of(&ex05, c));
        let (g, u) = gov_of(&max, c);
        assert_eq!(g, "bridge_lat_acc_mps2");
        assert!(close(u, 1.04 * 0.975, 1e-12), "{u}");
        let (g, u) = gov_of(&ex10, c);
        assert_eq!(g, "bridge_lat_acc_mps2");
        assert!(close(u, 0.5, 1e-12), "0.05 / 0.1: {u}");

        // rigid, wind, 8 m/s: a = 1.1 → p95 1.046 unsafe; exceedance 0.15.
        let c = cell_id(0, 1, 1);
        assert!(!safe_of(&p95, c) && !safe_of(&max, c) && !safe_of(&ex10, c));
        assert!(safe_of(&ex20, c));
        let (g, u) = gov_of(&p95, c);
        assert_eq!(g, "bridge_lat_acc_mps2");
        assert!(close(u, 1.1 * 0.95125, 1e-12), "{u}");

        // LRB, no wind, 4 m/s: a₃ = 0.34 < 0.9 → the car body governs.
        let c = cell_id(1, 0, 0);
        assert!(safe_of(&p95, c));
        let (g, u) = gov_of(&p95, c);
        assert_eq!(g, "vehicle_lat_acc_mps2");
        assert!(close(u, 0.9 * 0.95125, 1e-12), "{u}");
        // Exceedance rule with no exceedances anywhere: the tie at 0 is broken
        // by max / limit, so the car body still governs.
        let (g, u) = gov_of(&ex10, c);
        assert_eq!((g.as_str(), u), ("vehicle_lat_acc_mps2", 0.0));

        // Cell 0 (rigid, no wind, 4 m/s): low responses but 2 diverged of 20.
        // p95 of 18 finite values + 2 × ∞ is ∞; max ∞; verdict exceedance
        // 2/20 = 0.1: not below 0.1, below 0.2.
        assert!(!safe_of(&p95, 0) && !safe_of(&max, 0) && !safe_of(&ex10, 0));
        assert!(safe_of(&ex20, 0));
        let (g, u) = gov_of(&p95, 0);
        assert_eq!(g, "vehicle_lat_acc_mps2", "tie at ∞ broken by ok p95");
        assert_eq!(u, f64::INFINITY);
        let (g, u) = gov_of(&ex20, 0);
        assert_eq!(g, "vehicle_lat_acc_mps2");
        assert!(close(u, 0.5, 1e-12), "0.1 / 0.2: {u}");

        // safe ⇔ governing utilisation < 1, in every cell and rule.
        for t in [&p95, &max, &ex05, &ex10, &ex20] {
            let safe = bool_col(t, "safe").unwrap();
            let u = t.f64_column("governing_utilisation").unwrap();
            for (s, u) in safe.iter().zip(u) {
                assert_eq!(*s, *u < 1.0);
            }
        }
        // Number of safe cells per rule (P95: cells 2 (a=1.0) … see above).
        let count = |t: &Table| bool_col(t, "safe").unwrap().iter().filter(|&&b| b).count();
        // P95 safe ⇔ a < 1.05125 and no failure: rigid {8, 12 no wind; 4 wind},
        // LRB {all 3 no wind; 4, 12 wind} = 8.
        assert_eq!(count(&p95), 8);
        // Max safe ⇔ a < 1.02564 and no failure: P95 set minus LRB/wind/12 = 7.
        assert_eq!(count(&max), 7);
    }

    #[test]
    fn aggregate_refuses_bad_input() {
        let s = samples();
        let rule = SafetyRule::default();
        assert_eq!(rule, SafetyRule::P95BelowLimit);
        // Missing limit, unknown limit, non-positive limit.
        let mut l = limits();
        l.pop();
        assert!(matches!(
            aggregate_cells(&s, &l, rule),
            Err(AggregateError::BadValue { column, .. }) if column == "geometric_derailment_utilisation"
        ));
        let mut l = limits();
        l.push(("bridge_lat_acc".into(), 1.4));
        assert!(matches!(
            aggregate_cells(&s, &l, rule),
            Err(AggregateError::BadValue { .. })
        ));
        let mut l = limits();
        l[3].1 = 0.0;
        assert!(matches!(
            aggregate_cells(&s, &l, rule),
            Err(AggregateError::BadValue { .. })
        ));
        // Bad rule fraction.
        assert!(matches!(
            aggregate_cells(&s, &limits(), SafetyRule::ExceedanceBelow { fraction: 0.0 }),
            Err(AggregateError::BadValue { .. })
        ));
        // Missing indicator column.
        let mut t = s.clone();
        t.columns.retain(|(n, _)| n != "bridge_lat_acc_mps2");
        assert!(matches!(
            aggregate_cells(&t, &limits(), rule),
            Err(AggregateError::MissingColumn(c)) if c == "bridge_lat_acc_mps2"
        ));
        // Unknown status.
        let mut t = s.clone();
        if let Some((_, ColumnData::Str(v))) = t.columns.iter_mut().find(|(n, _)| n == "status") {
            v[5] = "OK".into();
        }
        let e = aggregate_cells(&t, &limits(), rule).unwrap_err();
        assert!(e.to_string().contains("\"OK\""), "{e}");
        // NaN in an ok sample.
        let mut t = s.clone();
        if let Some((_, ColumnData::F64(v))) = t
            .columns
            .iter_mut()
            .find(|(n, _)| n == "bridge_vert_acc_mps2")
        {
            v[0] = f64::NAN;
        }
        assert!(matches!(
            aggregate_cells(&t, &limits(), rule),
            Err(AggregateError::BadValue { .. })
        ));
        // Samples of one cell disagree on a coordinate.
        let mut t = s.clone();
        if let Some((_, ColumnData::F64(v))) = t.columns.iter_mut().find(|(n, _)| n == "wind_mps") {
            v[0] += 1.0;
        }
        assert!(matches!(
            aggregate_cells(&t, &limits(), rule),
            Err(AggregateError::BadValue { column, .. }) if column == "wind_mps"
        ));
        // A sample twice (shards merged twice).
        let mut t = s.clone();
        t.append(&s.select_rows(&[0])).unwrap();
        assert!(matches!(
            aggregate_cells(&t, &limits(), rule),
            Err(AggregateError::BadValue { column, .. }) if column == "sample"
        ));
        // Wrong kind of a standard coordinate.
        let mut t = s.clone();
        if let Some(c) = t.columns.iter_mut().find(|(n, _)| n == "support") {
            c.1 = ColumnData::U64(vec![0; s.rows()]);
        }
        assert!(matches!(
            aggregate_cells(&t, &limits(), rule),
            Err(AggregateError::BadValue { .. })
        ));
        // An empty table gives an empty cells table with the full schema.
        let empty = s.select_rows(&[]);
        let cells = aggregate_cells(&empty, &limits(), rule).unwrap();
        assert_eq!(
            (cells.rows(), cells.columns.len()),
            (0, 10 + 8 * N_INDICATORS + 3 + 3 * N_INDICATORS + 1)
        );
    }

    #[test]
    fn verdicts_with_confidence() {
        // 100 samples 0.01, 0.02, …, 1.00: the p95 interval is
        // [X₍₉₀₎, X₍₉₉₎] = [0.90, 0.99] (reliability::quantile_ci_ranks).
        let base: Vec<f64> = (1..=100).map(|i| i as f64 / 100.0).collect();
        let s = indicator_stats(&mut base.clone(), 0, 1.0, SafetyRule::P95BelowLimit, 0.95);
        assert_eq!((s.rule_lo, s.rule_hi), (0.90, 0.99));
        assert_eq!(s.verdict, Verdict::Safe);
        let s = indicator_stats(&mut base.clone(), 0, 0.95, SafetyRule::P95BelowLimit, 0.95);
        assert_eq!(s.verdict, Verdict::Undecided);
        let s = indicator_stats(&mut base.clone(), 0, 0.90, SafetyRule::P95BelowLimit, 0.95);
        assert_eq!(s.verdict, Verdict::Unsafe);
        // One failure is a +∞ at the top, X₍₁₀₀₎: X₍₉₉₎ = 0.99 still bounds;
        // two failures make X₍₉₉₎ = +∞, and the cell cannot be shown safe.
        let s = indicator_stats(
            &mut base[..99].to_vec(),
            1,
            1.0,
            SafetyRule::P95BelowLimit,
            0.95,
        );
        assert_eq!((s.rule_hi, s.verdict), (0.99, Verdict::Safe));
        let s = indicator_stats(
            &mut base[..98].to_vec(),
            2,
            1.0,
            SafetyRule::P95BelowLimit,
            0.95,
        );
        assert_eq!((s.rule_hi, s.verdict), (f64::INFINITY, Verdict::Undecided));
        // 20 samples cannot bound p95 from above: NaN, undecided, however
        // far below the limit.
        let s = indicator_stats(
            &mut base[..20].to_vec(),
            0,
            1e9,
            SafetyRule::P95BelowLimit,
            0.95,
        );
        assert!(s.rule_hi.is_nan());
        assert_eq!(s.verdict, Verdict::Undecided);
        // Max rule: decided by the samples themselves.
        let s = indicator_stats(
            &mut base[..20].to_vec(),
            0,
            0.5,
            SafetyRule::MaxBelowLimit,
            0.95,
        );
        assert_eq!(s.verdict, Verdict::Safe);
        // Exceedance rule, 100 samples, 2 above 0.98: Wilson [0.0055, 0.070]
        // straddles 5 %; 0 above a limit of 1.0: [0, 0.037] < 5 % → safe.
        let rule = SafetyRule::ExceedanceBelow { fraction: 0.05 };
        let s = indicator_stats(&mut base.clone(), 0, 0.98, rule, 0.95);
        assert_eq!(s.verdict, Verdict::Undecided);
        let s = indicator_stats(&mut base.clone(), 0, 1.0, rule, 0.95);
        assert_eq!(s.verdict, Verdict::Safe);
        assert!(close(s.rule_hi, 3.841_459 / 103.841_459, 1e-6));
        use Verdict::*;
        assert_eq!(Verdict::combine([Safe, Undecided, Safe]), Undecided);
        assert_eq!(Verdict::combine([Safe, Undecided, Unsafe]), Unsafe);
        assert_eq!(Verdict::combine([Safe, Safe]), Safe);
    }

    #[test]
    fn rule_serde() {
        let r: SafetyRule =
            serde_json::from_str(r#"{"rule":"exceedance-below","fraction":0.05}"#).unwrap();
        assert_eq!(r, SafetyRule::ExceedanceBelow { fraction: 0.05 });
        let r: SafetyRule = serde_json::from_str(r#"{"rule":"p95-below-limit"}"#).unwrap();
        assert_eq!(r, SafetyRule::P95BelowLimit);
        assert_eq!(
            serde_json::to_string(&SafetyRule::MaxBelowLimit).unwrap(),
            r#"{"rule":"max-below-limit"}"#
        );
        assert!(
            serde_json::from_str::<SafetyRule>(
                r#"{"rule":"exceedance-below","fraction":0.05,"x":1}"#
            )
            .is_err()
        );
        assert!(serde_json::from_str::<SafetyRule>(r#"{"rule":"p95"}"#).is_err());
        let r: SafetyRule = toml::from_str("rule = \"exceedance-below\"\nfraction = 0.1").unwrap();
        assert_eq!(r, SafetyRule::ExceedanceBelow { fraction: 0.1 });
    }

    /// A hand-made cells table for the speed-limit logic.
    fn hand_cells() -> Table {
        // (support, wind, speed, safe, governing, utilisation, n_failed), rows shuffled.
        let rows: [(&str, f64, f64, bool, &str, f64, u64); 12] = [
            // rigid, no wind: safe, safe, UNSAFE, safe → 8, next 12 (16 not credited).
            ("rigid", 0.0, 16.0, true, "vehicle_lat_acc_mps2", 0.97, 0),
            ("rigid", 0.0, 4.0, true, "bridge_lat_acc_mps2", 0.5, 0),
            ("rigid", 0.0, 12.0, false, "bridge_lat_acc_mps2", 1.2, 0),
            ("rigid", 0.0, 8.0, true, "bridge_lat_acc_mps2", 0.8, 0),
            // rigid, wind: lowest unsafe → NaN, next 4.
            ("rigid", 30.0, 8.0, false, "bridge_lat_acc_mps2", 1.5, 0),
            (
                "rigid",
                30.0,
                4.0,
                false,
                "vehicle_lat_acc_mps2",
                f64::INFINITY,
                2,
            ),
            ("rigid", 30.0, 12.0, false, "bridge_lat_acc_mps2", 1.9, 0),
            ("rigid", 30.0, 16.0, false, "bridge_lat_acc_mps2", 2.2, 0),
            // lrb, no wind: all safe → 12, governing of 12.
            ("lrb", 0.0, 12.0, true, "bridge_lat_acc_mps2", 0.9, 0),
            ("lrb", 0.0, 4.0, true, "bridge_lat_acc_mps2", 0.3, 0),
            ("lrb", 0.0, 8.0, true, "bridge_lat_acc_mps2", 0.6, 0),
            // lrb, wind: one cell, unsafe → NaN.
            ("lrb", 30.0, 4.0, false, "vehicle_lat_acc_mps2", 1.01, 0),
        ];
        let mut t = Table::new();
        t.push("cell", ColumnData::U64((0..12).collect())).unwrap();
        t.push(
            "speed_mps",
            ColumnData::F64(rows.iter().map(|r| r.2).collect()),
        )
        .unwrap();
        t.push(
            "wind_mps",
            ColumnData::F64(rows.iter().map(|r| r.1).collect()),
        )
        .unwrap();
        t.push("pga_g", ColumnData::F64(vec![0.0; 12])).unwrap();
        t.push(
            "support",
            ColumnData::Str(rows.iter().map(|r| r.0.to_string()).collect()),
        )
        .unwrap();
        t.push("running", ColumnData::Str(vec!["single".into(); 12]))
            .unwrap();
        t.push(
            "n_failed",
            ColumnData::U64(rows.iter().map(|r| r.6).collect()),
        )
        .unwrap();
        t.push("safe", ColumnData::Bool(rows.iter().map(|r| r.3).collect()))
            .unwrap();
        t.push(
            "governing_indicator",
            ColumnData::Str(rows.iter().map(|r| r.4.to_string()).collect()),
        )
        .unwrap();
        t.push(
            "governing_utilisation",
            ColumnData::F64(rows.iter().map(|r| r.5).collect()),
        )
        .unwrap();
        t
    }

    #[test]
    fn speed_limits_monotone_nan_and_all_safe() {
        let sl = speed_limit_table(&hand_cells()).unwrap();
        let names: Vec<&str> = sl.columns.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "support",
                "running",
                "wind_mps",
                "pga_g",
                "max_safe_speed_mps",
                "next_speed_mps",
                "governing_indicator",
                "governing_utilisation",
                "limit_verdict",
                "next_verdict",
                "limit_decided",
                "max_decided_safe_speed_mps",
                "note"
            ]
        );
        assert_eq!(sl.rows(), 4);
        // Sorted by support ("lrb" < "rigid"), then wind.
        assert_eq!(
            str_col(&sl, "support").unwrap(),
            &["lrb", "lrb", "rigid", "rigid"]
        );
        assert_eq!(sl.f64_column("wind_mps").unwrap(), &[0.0, 30.0, 0.0, 30.0]);
        let ms = sl.f64_column("max_safe_speed_mps").unwrap();
        let nx = sl.f64_column("next_speed_mps").unwrap();
        let gi = str_col(&sl, "governing_indicator").unwrap();
        let gu = sl.f64_column("governing_utilisation").unwrap();
        let note = str_col(&sl, "note").unwrap();
        // lrb, no wind: all safe.
        assert_eq!(ms[0], 12.0);
        assert!(nx[0].is_nan());
        assert_eq!((gi[0].as_str(), gu[0]), ("bridge_lat_acc_mps2", 0.9));
        assert_eq!(note[0], "all speeds safe");
        // lrb, wind: the only speed is unsafe.
        assert!(ms[1].is_nan());
        assert_eq!(nx[1], 4.0);
        assert_eq!((gi[1].as_str(), gu[1]), ("vehicle_lat_acc_mps2", 1.01));
        assert_eq!(note[1], "even the lowest speed is unsafe");
        // rigid, no wind: 16 m/s is safe again but does not raise the limit.
        assert_eq!(ms[2], 8.0);
        assert_eq!(nx[2], 12.0);
        assert_eq!((gi[2].as_str(), gu[2]), ("bridge_lat_acc_mps2", 1.2));
        assert_eq!(note[2], "safe again at 16 m/s (not credited)");
        // rigid, wind: lowest unsafe, governed by failures.
        assert!(ms[3].is_nan());
        assert_eq!(nx[3], 4.0);
        assert_eq!(
            (gi[3].as_str(), gu[3]),
            ("vehicle_lat_acc_mps2", f64::INFINITY)
        );
        assert_eq!(
            note[3],
            "even the lowest speed is unsafe; 2 failed samples at 4 m/s"
        );

        // Markdown: rule sentence, constant coordinates, readable rows.
        let md = speed_limits_markdown(&sl, SafetyRule::P95BelowLimit, "Speed limits");
        assert!(md.starts_with("# Speed limits\n"), "{md}");
        assert!(md.contains("95th percentile (p95)"), "{md}");
        assert!(
            md.contains("In every row: running single, PGA 0 g."),
            "{md}"
        );
        assert!(md.contains(
            "| support | mean wind speed Ū(10) (m/s) | speed limit (m/s) | first unsafe speed (m/s) | governing indicator | utilisation | verdict at limit | decided-safe limit (m/s) | note |"
        ), "{md}");
        assert!(md.contains(
            "| rigid | 0 | 8 | 12 | bridge lateral acceleration | 1.200 | safe | 8 | safe again at 16 m/s (not credited) |"
        ), "{md}");
        assert!(
            md.contains(
                "| lrb | 0 | 12 | — | bridge lateral acceleration | 0.900 | safe | 12 | all speeds safe |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| rigid | 30 | — | 4 | car-body lateral acceleration | ∞ (failed runs) |"),
            "{md}"
        );
        assert_eq!(md.lines().filter(|l| l.starts_with('|')).count(), 6);
        let md = speed_limits_markdown(&sl, SafetyRule::ExceedanceBelow { fraction: 0.05 }, "");
        assert!(md.contains("below 5 %"), "{md}");
        assert!(!md.starts_with('#'));

        // Duplicate cell refused.
        let mut dup = hand_cells();
        dup.append(&hand_cells().select_rows(&[0])).unwrap();
        assert!(matches!(
            speed_limit_table(&dup),
            Err(AggregateError::BadValue { .. })
        ));
        let mut t = hand_cells();
        t.columns.retain(|(n, _)| n != "safe");
        assert!(
            matches!(speed_limit_table(&t), Err(AggregateError::MissingColumn(c)) if c == "safe")
        );
    }

    #[test]
    fn speed_limits_from_aggregated_samples() {
        let cells = aggregate_cells(&samples(), &limits(), SafetyRule::P95BelowLimit).unwrap();
        let sl = speed_limit_table(&cells).unwrap();
        assert_eq!(sl.rows(), 4);
        let sup = str_col(&sl, "support").unwrap();
        let wind = sl.f64_column("wind_mps").unwrap();
        let ms = sl.f64_column("max_safe_speed_mps").unwrap();
        let nx = sl.f64_column("next_speed_mps").unwrap();
        let gi = str_col(&sl, "governing_indicator").unwrap();
        let gu = sl.f64_column("governing_utilisation").unwrap();
        let note = str_col(&sl, "note").unwrap();
        assert_eq!(str_col(&sl, "axis_track_class").unwrap(), &["A"; 4]);
        // lrb / no wind: a₃ = 0.34, 0.54, 0.74 → all safe; car body governs at 12.
        assert_eq!((sup[0].as_str(), wind[0]), ("lrb", 0.0));
        assert_eq!(ms[0], 12.0);
        assert!(nx[0].is_nan());
        assert_eq!(gi[0], "vehicle_lat_acc_mps2");
        assert!(close(gu[0], 0.9 * 0.95125, 1e-12));
        // A handful of samples cannot bound a p95 from above: every safe
        // cell is undecided, and the limit says it rests on them.
        assert_eq!(
            note[0],
            "all speeds safe; built on undecided cells at 4, 8, 12 m/s"
        );
        assert_eq!(str_col(&sl, "limit_verdict").unwrap()[0], "undecided");
        assert!(sl.f64_column("max_decided_safe_speed_mps").unwrap()[0].is_nan());
        // lrb / wind: 4 safe, 8 has an errored sample (unsafe), 12 safe but
        // not credited.
        assert_eq!((sup[1].as_str(), wind[1]), ("lrb", 30.0));
        assert_eq!((ms[1], nx[1]), (4.0, 8.0));
        assert_eq!(
            (gi[1].as_str(), gu[1]),
            ("vehicle_lat_acc_mps2", f64::INFINITY)
        );
        assert_eq!(
            note[1],
            "safe again at 12 m/s (not credited); 1 failed sample at 8 m/s; \
             built on undecided cells at 4, 8 m/s"
        );
        // rigid / no wind: diverged samples at 4 m/s → NaN.
        assert!(ms[2].is_nan());
        assert_eq!(nx[2], 4.0);
        // rigid / wind: a₃ = 0.9, 1.1 → limit 4, next 8, bridge governs.
        assert_eq!((ms[3], nx[3]), (4.0, 8.0));
        assert_eq!(gi[3], "bridge_lat_acc_mps2");
        assert!(close(gu[3], 1.1 * 0.95125, 1e-12));
        // Too few samples to decide either side of the limit.
        assert_eq!(note[3], "built on undecided cells at 4, 8 m/s");
        assert_eq!(str_col(&sl, "next_verdict").unwrap()[3], "undecided");
    }

    #[test]
    fn zone_maps_per_support_with_missing_point() {
        let cells = aggregate_cells(&samples(), &limits(), SafetyRule::P95BelowLimit).unwrap();
        let maps = safety_zone_maps(
            &cells,
            "bridge_lat_acc_mps2_p95",
            "wind_mps",
            1.4,
            "Fig. 11",
        )
        .unwrap();
        let stems: Vec<&str> = maps.iter().map(|m| m.stem.as_str()).collect();
        assert_eq!(
            stems,
            [
                "zone_bridge_lat_acc_mps2_p95_wind_lrb_double",
                "zone_bridge_lat_acc_mps2_p95_wind_rigid_double"
            ]
        );
        for m in &maps {
            assert_eq!(m.limit, 1.4);
            assert_eq!(m.limit_label, "limit 1.4 m/s²", "{}", m.stem);
            assert_eq!(m.x_label, "vehicle speed v (m/s)");
            assert!(m.title.starts_with("Fig. 11 — "), "{}", m.title);
            assert_eq!(m.z.len(), m.ys.len());
            assert!(m.z.iter().all(|row| row.len() == m.xs.len()));
            assert!(
                m.z.iter().flatten().all(|v| v.is_finite()),
                "complete grid: {}",
                m.stem
            );
        }
        assert!(maps[0].title.contains("LRB supports"));
        // The rigid map crosses the limit (a₃ from 0.6 to 1.3).
        let rigid = maps[1].z.iter().flatten();
        assert!(rigid.clone().any(|&v| v < 1.4) && rigid.clone().any(|&v| v > 1.4));

        // Drop rigid / wind / 12 m/s: that grid point becomes NaN.
        let drop = row_of(&cells, cell_id(0, 1, 2));
        let keep: Vec<usize> = (0..cells.rows()).filter(|&r| r != drop).collect();
        let partial = cells.select_rows(&keep);
        let maps =
            safety_zone_maps(&partial, "bridge_lat_acc_mps2_p95", "wind_mps", 1.4, "").unwrap();
        assert_eq!(maps.len(), 2);
        assert!(
            maps[0].z.iter().flatten().all(|v| v.is_finite()),
            "LRB grid complete"
        );
        assert_eq!(maps[1].z.iter().flatten().filter(|v| v.is_nan()).count(), 1);
        assert!(
            maps[1]
                .title
                .starts_with("bridge lateral acceleration, p95")
        );

        // Every cell of a slice failed: maps without data (drawn as notes).
        let mut failed = cells.clone();
        if let Some(ColumnData::F64(v)) = failed
            .columns
            .iter_mut()
            .find(|(n, _)| n == "bridge_lat_acc_mps2_p95")
            .map(|(_, c)| c)
        {
            v.iter_mut().for_each(|x| *x = f64::NAN);
        }
        let maps =
            safety_zone_maps(&failed, "bridge_lat_acc_mps2_p95", "wind_mps", 1.4, "").unwrap();
        assert_eq!(maps.len(), 2);
        assert!(maps.iter().all(|m| !m.has_data()));
        // Unknown statistic / axis.
        assert!(matches!(
            safety_zone_maps(&cells, "bridge_lat_acc_p95", "wind_mps", 1.4, ""),
            Err(AggregateError::MissingColumn(_))
        ));
        assert!(matches!(
            safety_zone_maps(&cells, "bridge_lat_acc_mps2_p95", "axis_gust", 1.4, ""),
            Err(AggregateError::MissingColumn(_))
        ));
        assert!(matches!(
            safety_zone_maps(&cells, "bridge_lat_acc_mps2_p95", "speed_mps", 1.4, ""),
            Err(AggregateError::BadValue { .. })
        ));
        assert!(matches!(
            safety_zone_maps(&cells, "bridge_lat_acc_mps2_p95", "wind_mps", f64::NAN, ""),
            Err(AggregateError::BadValue { .. })
        ));
    }

    #[test]
    fn zone_maps_split_by_varying_extra_coordinate() {
        // Two PGA levels in the table: one plot per (support, running, PGA),
        // the PGA in the name.
        let cells = aggregate_cells(&samples(), &limits(), SafetyRule::P95BelowLimit).unwrap();
        let mut more = cells.clone();
        if let Some((_, ColumnData::F64(v))) = more.columns.iter_mut().find(|(n, _)| n == "pga_g") {
            v.iter_mut().for_each(|x| *x = 0.1);
        }
        if let Some((_, ColumnData::U64(v))) = more.columns.iter_mut().find(|(n, _)| n == "cell") {
            v.iter_mut().for_each(|x| *x += 100);
        }
        let mut both = cells.clone();
        both.append(&more).unwrap();
        let maps =
            safety_zone_maps(&both, "vehicle_lat_acc_mps2_max", "wind_mps", 4.903325, "").unwrap();
        let stems: Vec<&str> = maps.iter().map(|m| m.stem.as_str()).collect();
        assert_eq!(
            stems,
            [
                "zone_vehicle_lat_acc_mps2_max_wind_lrb_double_pga_g-0",
                "zone_vehicle_lat_acc_mps2_max_wind_lrb_double_pga_g-0.1",
                "zone_vehicle_lat_acc_mps2_max_wind_rigid_double_pga_g-0",
                "zone_vehicle_lat_acc_mps2_max_wind_rigid_double_pga_g-0.1",
            ]
        );
        assert!(maps[1].title.contains("PGA 0.1 g"), "{}", maps[1].title);
        // And the speed-limit table splits by PGA too.
        assert_eq!(speed_limit_table(&both).unwrap().rows(), 8);
    }

    #[test]
    fn every_indicator_has_a_label() {
        for name in INDICATORS {
            let (desc, unit) = indicator_label(name);
            assert_ne!(desc, name);
            assert!(!unit.is_empty());
        }
        assert_eq!(
            statistic_label("wheel_rail_lat_rel_disp_m_exceed_lo"),
            (
                "wheel–rail lateral relative displacement, exceedance fraction, 95 % lower bound"
                    .to_string(),
                "–".to_string()
            )
        );
        assert_eq!(fmt_num(0.1 + 0.2), "0.3");
        assert_eq!(fmt_num(12.0), "12");
        assert_eq!(sanitize("zone_a b/c"), "zone_a-b-c");
    }
}
