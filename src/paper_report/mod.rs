//! `vbcv paper-report`: the paper and vbcv side by side.
//!
//! Reads the committed sweep folders `results/paper_validation`,
//! `results/paper_wind` and `results/paper_seismic` (their `cells.parquet`,
//! `samples.parquet` and `manifest.json`; grids `grids/paper_*.toml`) and
//! writes `REPORT.md` with the paper's Tables 3–5, Figs. 11–14, the speed
//! limits of §5.4 / Conclusion 4 and the qualitative findings of §6 next to
//! vbcv's numbers, plus the safety-zone SVGs it embeds and `table3.csv` (the
//! vbcv numbers of Table 3 at full precision).
//!
//! The paper's numbers are constants transcribed from the paper (each cites
//! its table or section); every vbcv number is computed from the results
//! files when the report is generated. The static deflections of Table 4 are
//! not in the sweep results: they are solved here from the library (the
//! grid's bridge, `K u = f` with [`solve_static`], under the two vehicles
//! parked at mid-span as axle loads plus the mean wind on truss and
//! vehicles, [`crate::loads::parked_vehicle_loads`] with
//! the fluctuations set to zero). Nothing here tunes the model.
//!
//! Statistics: every vbcv value is a statistic over the Monte Carlo samples
//! of a cell (20 per cell in the paper grids) of the per-run maximum over
//! time: "mean" is the sample mean, "p95" the 95th percentile (type 7), the
//! statistic the safety verdicts use.
//!
//! Layout: this module holds the paper's numbers, the results reader, the
//! number formats and [`write_paper_report`], which writes the sections in
//! the order of [`SECTIONS`], each by its own function: `tables` (sources,
//! Tables 3–5), `zones` (Figs. 11–14), `limits` (§5.4 speed limits),
//! `findings` (§6), `scale_model` (Table 2), `why`, `bilinear`,
//! `ground_motion`. Every section writes Markdown through `md!` and the
//! `heading` / `table_head` helpers.

/// `writeln!` into the report's `String` (infallible: writing to a
/// `String` cannot fail, so the `fmt::Result` is dropped here once).
macro_rules! md {
    ($w:expr) => {
        $w.push('\n')
    };
    ($w:expr, $($arg:tt)*) => {{
        let _ = ::std::fmt::Write::write_fmt($w, format_args!($($arg)*));
        $w.push('\n');
    }};
}

mod bilinear;
mod findings;
mod ground_motion;
mod limits;
mod scale_model;
mod tables;
mod why;
mod zones;

pub use scale_model::{ScaleModelRow, scale_model_rows};

use std::path::{Path, PathBuf};

use crate::aggregate::percentile;
use crate::error::{Result, VbcvError};
use crate::input::Case;
use crate::io::table::{ColumnData, Table, read_parquet, write_atomic};
use crate::loads::parked_vehicle_loads;
use crate::prepare::prepare_bridge;
use crate::reduction::statics::{rail_load_vector, solve_static};
use crate::sample::ExcitationGeometry;
use crate::sweep::{Coord, plan_sweep};

// ---------------------------------------------------------------------------
// The paper's numbers
// ---------------------------------------------------------------------------

/// Paper Table 3: (speed m/s, support, [bridge vertical test, simulation,
/// bridge lateral test, simulation, vehicle vertical test, simulation,
/// vehicle lateral test, simulation]) in m/s², "flexible" = LRB.
pub const PAPER_TABLE3: [(f64, &str, [f64; 8]); 6] = [
    (
        4.0,
        "rigid",
        [2.05, 1.54, 0.15, 0.16, 0.26, 0.069, 0.32, 0.220],
    ),
    (
        4.0,
        "lrb",
        [1.37, 1.32, 0.14, 0.12, 0.22, 0.063, 0.29, 0.218],
    ),
    (
        6.0,
        "rigid",
        [2.07, 1.60, 0.20, 0.20, 0.38, 0.129, 0.61, 0.410],
    ),
    (
        6.0,
        "lrb",
        [1.70, 1.34, 0.16, 0.15, 0.41, 0.126, 0.48, 0.397],
    ),
    (
        8.0,
        "rigid",
        [2.23, 1.65, 0.19, 0.24, 0.49, 0.223, 0.81, 0.634],
    ),
    (
        8.0,
        "lrb",
        [1.80, 1.38, 0.18, 0.20, 0.55, 0.238, 0.73, 0.576],
    ),
];

/// The four indicators of Table 3, in its column order.
pub const TABLE3_INDICATORS: [&str; 4] = [
    "bridge_vert_acc_mps2",
    "bridge_lat_acc_mps2",
    "vehicle_vert_acc_mps2",
    "vehicle_lat_acc_mps2",
];

/// Paper Table 4 (rigid, double running): mean wind Ū(10) m/s, y_s, z_s,
/// |μ_s|, |Δ| in mm.
pub const PAPER_TABLE4: [(f64, f64, f64, f64, f64); 9] = [
    (20.0, 10.1, 4.14, 10.3, 5.94),
    (25.0, 10.2, 4.53, 10.8, 6.90),
    (30.0, 10.3, 5.02, 11.6, 8.15),
    (35.0, 10.5, 5.59, 12.1, 9.55),
    (40.0, 10.6, 6.25, 12.7, 11.0),
    (45.0, 10.8, 7.00, 13.2, 12.4),
    (50.0, 10.9, 7.84, 13.9, 14.1),
    (55.0, 11.0, 8.77, 15.0, 16.6),
    (60.0, 11.1, 9.78, 15.5, 19.2),
];

/// Paper Table 5 (maxima for Ū < 60 m/s, v < 20 m/s): (row label,
/// indicator, rigid, LRB, standard limit) in the units of the label; the
/// two deflection rows give the dynamic value here and the static one in
/// [`PAPER_TABLE5_STATIC`].
pub const PAPER_TABLE5: [(&str, &str, f64, f64, f64); 7] = [
    (
        "Vertical dynamic deflection / mm",
        "bridge_vert_deflection_m",
        32.7,
        35.3,
        36.0,
    ),
    (
        "Lateral dynamic deflection / mm",
        "bridge_lat_deflection_m",
        11.5,
        15.0,
        18.0,
    ),
    (
        "Vertical acceleration of bridge / m/s²",
        "bridge_vert_acc_mps2",
        2.43,
        2.04,
        5.0,
    ),
    (
        "Lateral acceleration of bridge / m/s²",
        "bridge_lat_acc_mps2",
        1.61,
        1.35,
        1.4,
    ),
    (
        "Lateral acceleration of vehicle / m/s²",
        "vehicle_lat_acc_mps2",
        9.68,
        4.64,
        5.0,
    ),
    (
        "Vertical wheel–rail relative displacement / mm",
        "wheel_rail_vert_rel_disp_m",
        15.5,
        22.8,
        25.0,
    ),
    (
        "Lateral wheel–rail relative displacement / mm",
        "wheel_rail_lat_rel_disp_m",
        19.2,
        21.2,
        37.5,
    ),
];

/// Paper Table 5 static deflections (mm): (vertical rigid, vertical LRB,
/// lateral rigid, lateral LRB).
pub const PAPER_TABLE5_STATIC: [f64; 4] = [11.1, 13.3, 9.78, 14.2];

/// Paper §5.4: PGA thresholds (g) of the bridge lateral acceleration under
/// El Centro + 20 m/s wind, per speed of the seismic grid: (speed m/s,
/// rigid, LRB). 8–10 m/s: 0.05 / 0.10; 10–20 m/s: 0.05 / 0.05.
pub const PAPER_PGA_THRESHOLDS: [(f64, f64, f64); 6] = [
    (4.0, 0.16, 0.33),
    (6.0, 0.10, 0.20),
    (8.0, 0.05, 0.10),
    (10.0, 0.05, 0.10),
    (14.0, 0.05, 0.05),
    (20.0, 0.05, 0.05),
];

/// Paper §5.4 and Conclusion 4 (LRB recommended): below PGA (g) the vehicle
/// speed limit (m/s).
pub const PAPER_SPEED_LIMITS: [(f64, f64); 4] = [(0.3, 4.0), (0.2, 6.0), (0.1, 8.0), (0.05, 20.0)];

/// Paper §4.3 (Fig. 10, rigid, 4 m/s, double running, 20 m/s wind, El
/// Centro 0.34 g): mid-span vertical displacement, lateral displacement and
/// lateral acceleration with the earthquake over without.
pub const PAPER_FIG10_RATIOS: [f64; 3] = [1.9, 4.6, 12.4];

/// PGA (g) of the paper's Fig. 10 comparison.
pub const PAPER_FIG10_PGA: f64 = 0.34;

// ---------------------------------------------------------------------------
// Results
// ---------------------------------------------------------------------------

/// One sweep folder, read.
#[derive(Clone, Debug)]
pub struct SweepResults {
    /// The folder.
    pub dir: PathBuf,
    /// Per-cell statistics (`cells.parquet`).
    pub cells: Table,
    /// Per-sample maxima (`samples.parquet`).
    pub samples: Table,
    /// `manifest.json`.
    pub manifest: serde_json::Value,
}

/// A committed paper sweep that is not what the report expects (a column
/// or a cell missing, statistics that disagree): its folder is the input.
fn out_err(e: impl std::fmt::Display) -> VbcvError {
    VbcvError::BadFile {
        path: PathBuf::from("results/paper_*"),
        detail: e.to_string(),
    }
}

/// Reads `cells.parquet`, `samples.parquet` and `manifest.json` of `dir`.
pub fn load_results(dir: &Path) -> Result<SweepResults> {
    let cp = dir.join("cells.parquet");
    let (cells, _) = read_parquet(&cp).map_err(|e| VbcvError::from_read(&cp, e))?;
    let sp = dir.join("samples.parquet");
    let (samples, _) = read_parquet(&sp).map_err(|e| VbcvError::from_read(&sp, e))?;
    let mp = dir.join("manifest.json");
    let text = std::fs::read_to_string(&mp).map_err(|source| VbcvError::Input {
        path: mp.clone(),
        source,
    })?;
    let manifest = serde_json::from_str(&text).map_err(|e| VbcvError::BadFile {
        path: mp.clone(),
        detail: format!("not JSON: {e}"),
    })?;
    Ok(SweepResults {
        dir: dir.to_path_buf(),
        cells,
        samples,
        manifest,
    })
}

impl SweepResults {
    fn f64s(&self, t: &Table, name: &str) -> Result<Vec<f64>> {
        t.f64_column(name).map(|v| v.to_vec()).ok_or_else(|| {
            out_err(format!(
                "{}: column {name} missing or not F64",
                self.dir.display()
            ))
        })
    }

    fn strs(&self, t: &Table, name: &str) -> Result<Vec<String>> {
        match t.column(name) {
            Some(ColumnData::Str(v)) => Ok(v.clone()),
            _ => Err(out_err(format!(
                "{}: column {name} missing or not Str",
                self.dir.display()
            ))),
        }
    }

    /// The limit of an indicator from the manifest.
    pub fn limit(&self, indicator: &str) -> Result<f64> {
        self.manifest["limits"][indicator].as_f64().ok_or_else(|| {
            out_err(format!(
                "{}: manifest limits.{indicator} missing",
                self.dir.display()
            ))
        })
    }

    /// Rows of `t` matching the numeric (`speed_mps`, `wind_mps`, `pga_g`)
    /// and text (`support`, `running`) coordinates given.
    fn rows(&self, t: &Table, num: &[(&str, f64)], text: &[(&str, &str)]) -> Result<Vec<usize>> {
        let mut keep: Vec<bool> = vec![true; t.rows()];
        for (name, v) in num {
            let col = self.f64s(t, name)?;
            for (k, x) in keep.iter_mut().zip(&col) {
                *k &= (x - v).abs() < 1e-9;
            }
        }
        for (name, v) in text {
            let col = self.strs(t, name)?;
            for (k, x) in keep.iter_mut().zip(&col) {
                *k &= x == v;
            }
        }
        Ok((0..t.rows()).filter(|&i| keep[i]).collect())
    }

    /// The single cell row at these coordinates.
    fn cell(&self, num: &[(&str, f64)], text: &[(&str, &str)]) -> Result<usize> {
        let r = self.rows(&self.cells, num, text)?;
        match r.as_slice() {
            [one] => Ok(*one),
            _ => Err(out_err(format!(
                "{}: {} cells at {num:?} {text:?} (expected one)",
                self.dir.display(),
                r.len()
            ))),
        }
    }

    /// A statistic column of the cells (`<indicator>_<stat>`) at a row.
    fn stat(&self, row: usize, indicator: &str, stat: &str) -> Result<f64> {
        Ok(self.f64s(&self.cells, &format!("{indicator}_{stat}"))?[row])
    }

    /// The ok samples' values of an indicator at these coordinates.
    fn sample_values(
        &self,
        num: &[(&str, f64)],
        text: &[(&str, &str)],
        indicator: &str,
    ) -> Result<Vec<f64>> {
        let rows = self.rows(&self.samples, num, text)?;
        let status = self.strs(&self.samples, "status")?;
        let v = self.f64s(&self.samples, indicator)?;
        Ok(rows
            .into_iter()
            .filter(|&r| status[r] == "ok")
            .map(|r| v[r])
            .collect())
    }

    /// The distinct values of a numeric coordinate of the cells, ascending.
    fn axis(&self, name: &str) -> Result<Vec<f64>> {
        let mut v = self.f64s(&self.cells, name)?;
        v.sort_by(f64::total_cmp);
        v.dedup();
        Ok(v)
    }
}

// ---------------------------------------------------------------------------
// Table 3
// ---------------------------------------------------------------------------

/// One entry of Table 3: the paper's test and simulation and vbcv's mean and
/// p95 over the samples of the validation cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Table3Row {
    /// Vehicle speed (m/s).
    pub speed_mps: f64,
    /// `"rigid"` or `"lrb"` (the paper's "flexible").
    pub support: String,
    /// One of [`TABLE3_INDICATORS`].
    pub indicator: String,
    /// Paper, scale-model test (m/s²).
    pub paper_test: f64,
    /// Paper, prototype simulation (m/s²).
    pub paper_simulation: f64,
    /// vbcv: mean over the ok samples of the per-run maximum (m/s²),
    /// computed from `samples.parquet`.
    pub vbcv_mean: f64,
    /// vbcv: 95th percentile (type 7) over the ok samples (m/s²), from
    /// `samples.parquet`.
    pub vbcv_p95: f64,
    /// Number of ok samples.
    pub n_ok: usize,
}

/// Table 3 from the validation results: mean and p95 are computed from
/// `samples.parquet` and checked against `cells.parquet` (a disagreement
/// over 1e-9 relative is an error).
pub fn table3(v: &SweepResults) -> Result<Vec<Table3Row>> {
    let mut out = Vec::new();
    for (speed, support, paper) in PAPER_TABLE3 {
        let num = [("speed_mps", speed)];
        let text = [("support", support)];
        let row = v.cell(&num, &text)?;
        for (k, ind) in TABLE3_INDICATORS.iter().enumerate() {
            let mut x = v.sample_values(&num, &text, ind)?;
            if x.is_empty() {
                return Err(out_err(format!("no ok samples at {speed} m/s, {support}")));
            }
            let mean = x.iter().sum::<f64>() / x.len() as f64;
            x.sort_by(f64::total_cmp);
            let p95 = percentile(&x, 0.95);
            for (stat, mine) in [("mean", mean), ("p95", p95)] {
                let c = v.stat(row, ind, stat)?;
                if (c - mine).abs() > 1e-9 * c.abs().max(1e-12) {
                    return Err(out_err(format!(
                        "{}: {ind}_{stat} at {speed} m/s {support}: cells.parquet {c} but samples give {mine}",
                        v.dir.display()
                    )));
                }
            }
            out.push(Table3Row {
                speed_mps: speed,
                support: support.to_string(),
                indicator: ind.to_string(),
                paper_test: paper[2 * k],
                paper_simulation: paper[2 * k + 1],
                vbcv_mean: mean,
                vbcv_p95: p95,
                n_ok: x.len(),
            });
        }
    }
    Ok(out)
}

fn table3_csv(rows: &[Table3Row]) -> Result<Table> {
    let mut t = Table::new();
    let cols = [
        (
            "speed_mps",
            ColumnData::F64(rows.iter().map(|r| r.speed_mps).collect()),
        ),
        (
            "support",
            ColumnData::Str(rows.iter().map(|r| r.support.clone()).collect()),
        ),
        (
            "indicator",
            ColumnData::Str(rows.iter().map(|r| r.indicator.clone()).collect()),
        ),
        (
            "paper_test",
            ColumnData::F64(rows.iter().map(|r| r.paper_test).collect()),
        ),
        (
            "paper_simulation",
            ColumnData::F64(rows.iter().map(|r| r.paper_simulation).collect()),
        ),
        (
            "vbcv_mean",
            ColumnData::F64(rows.iter().map(|r| r.vbcv_mean).collect()),
        ),
        (
            "vbcv_p95",
            ColumnData::F64(rows.iter().map(|r| r.vbcv_p95).collect()),
        ),
        (
            "n_ok",
            ColumnData::U64(rows.iter().map(|r| r.n_ok as u64).collect()),
        ),
    ];
    for (n, c) in cols {
        t.push(n, c).map_err(out_err)?;
    }
    Ok(t)
}

// ---------------------------------------------------------------------------
// Static deflections under the mean wind (Table 4)
// ---------------------------------------------------------------------------

/// Static mid-span deflection of one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct StaticDeflection {
    /// Mean wind speed Ū(10) (m/s).
    pub wind_mps: f64,
    /// `"rigid"` or `"lrb"`.
    pub support: String,
    /// Largest |vertical| mid-span displacement over the lines (m).
    pub vert_m: f64,
    /// Largest |lateral| mid-span displacement over the lines (m).
    pub lat_m: f64,
}

/// Static solve of `case`'s bridge under its vehicles parked with their
/// centres at mid-span (axle loads split between the rails, as `vbcv
/// static`) and the mean wind (fluctuations zero): on the truss the mean
/// drag and lift per length at the deck height, at the wind stations of the
/// dynamic run and lumped as it lumps them; on each vehicle the side force,
/// lift and roll moment of a parked vehicle
/// ([`parked_vehicle_loads`]). Returns (max |vertical|, max |lateral|) in m.
pub fn static_deflection(case: &Case) -> Result<(f64, f64)> {
    let b = prepare_bridge(&case.bridge)?;
    let wind = case.wind.filter(|w| w.mean_speed > 0.0);
    let points = match &wind {
        Some(_) => ExcitationGeometry::from_case(case)?.wind_points,
        None => Vec::new(),
    };
    let loads = parked_vehicle_loads(case, &b.model, wind.as_ref().map(|w| (w, &points[..])));
    let f =
        rail_load_vector(&b.model, &b.assembled, &loads).map_err(|r| r.in_file(&case.source))?;
    let r = solve_static(&b.model, &b.assembled, &f)?;
    let mx = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    Ok((mx(&r.midspan_vert_disp_m), mx(&r.midspan_lat_disp_m)))
}

/// Static deflections of the wind grid's double-running cells (its first
/// speed; speed does not enter a static solve), every wind × support.
pub fn wind_grid_static(grid: &Path) -> Result<Vec<StaticDeflection>> {
    let plan = plan_sweep(grid)?;
    let num = |c: &crate::sweep::Cell, k: &str| {
        c.coords
            .iter()
            .find(|(n, _)| n == k)
            .and_then(|(_, v)| match v {
                Coord::Num(x) => Some(*x),
                Coord::Text(_) => None,
            })
    };
    let text = |c: &crate::sweep::Cell, k: &str| {
        c.coords
            .iter()
            .find(|(n, _)| n == k)
            .and_then(|(_, v)| match v {
                Coord::Text(s) => Some(s.clone()),
                Coord::Num(_) => None,
            })
    };
    let first_speed = plan
        .cells
        .iter()
        .filter_map(|c| num(c, "speed"))
        .fold(f64::INFINITY, f64::min);
    let mut out = Vec::new();
    for c in &plan.cells {
        if num(c, "speed") != Some(first_speed) || text(c, "running").as_deref() != Some("double") {
            continue;
        }
        let (vert_m, lat_m) = static_deflection(&c.case)?;
        out.push(StaticDeflection {
            wind_mps: num(c, "wind").unwrap_or(0.0),
            support: text(c, "support").unwrap_or_else(|| "rigid".into()),
            vert_m,
            lat_m,
        });
    }
    Ok(out)
}

// ---------------------------------------------------------------------------
// Derived quantities
// ---------------------------------------------------------------------------

/// Highest speed such that every tested speed up to it passes; None when
/// even the lowest fails. `pts` = (speed, pass).
fn speed_limit(mut pts: Vec<(f64, bool)>) -> Option<f64> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best = None;
    for (v, ok) in pts {
        if !ok {
            break;
        }
        best = Some(v);
    }
    best
}

/// The first crossing of `limit` by the piecewise-linear curve through
/// `pts` = (x, value) sorted by x: Some(x) by linear interpolation, Some(x₀)
/// when already above at the first point, None when never above.
fn crossing(pts: &[(f64, f64)], limit: f64) -> Option<f64> {
    if let Some(&(x0, y0)) = pts.first()
        && y0 >= limit
    {
        return Some(x0);
    }
    for w in pts.windows(2) {
        let ((xa, ya), (xb, yb)) = (w[0], w[1]);
        if yb >= limit {
            return Some(xa + (limit - ya) / (yb - ya) * (xb - xa));
        }
    }
    None
}

/// Three significant digits (at least), no exponent for ordinary numbers.
fn s3(x: f64) -> String {
    if !x.is_finite() {
        return "—".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let d = (2 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
    format!("{x:.d$}")
}

/// A grid coordinate (speed, wind, PGA) without floating-point noise.
fn num(x: f64) -> String {
    format!("{}", (x * 1e6).round() / 1e6)
}

/// A readable name of an indicator.
fn label(ind: &str) -> &str {
    match ind {
        "bridge_vert_deflection_m" => "bridge vertical deflection",
        "bridge_lat_deflection_m" => "bridge lateral deflection",
        "bridge_vert_acc_mps2" => "bridge vertical acceleration",
        "bridge_lat_acc_mps2" => "bridge lateral acceleration",
        "vehicle_vert_acc_mps2" => "vehicle vertical acceleration",
        "vehicle_lat_acc_mps2" => "vehicle lateral acceleration",
        "wheel_rail_vert_rel_disp_m" => "wheel–rail vertical relative displacement",
        "wheel_rail_lat_rel_disp_m" => "wheel–rail lateral relative displacement",
        "derailment_coefficient" => "derailment coefficient",
        "wheel_load_reduction" => "wheel-load reduction",
        "geometric_derailment_utilisation" => "geometric derailment",
        other => other,
    }
}

fn mm(x: f64) -> String {
    s3(x * 1e3)
}

fn opt_speed(v: Option<f64>) -> String {
    v.map(|x| format!("{x}")).unwrap_or_else(|| "none".into())
}

fn support_name(s: &str) -> &'static str {
    if s == "lrb" { "LRB" } else { "rigid" }
}

/// Verdict of a finding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Every computed check agrees with the paper.
    Reproduced,
    /// Some checks agree.
    Partly,
    /// None agrees.
    NotReproduced,
}

impl Verdict {
    fn from_checks(checks: &[bool]) -> Self {
        let n = checks.iter().filter(|c| **c).count();
        if n == checks.len() {
            Verdict::Reproduced
        } else if n == 0 {
            Verdict::NotReproduced
        } else {
            Verdict::Partly
        }
    }

    /// Bold label for the report.
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Reproduced => "**reproduced**",
            Verdict::Partly => "**partly**",
            Verdict::NotReproduced => "**not reproduced**",
        }
    }
}

/// A qualitative finding of the paper and the computed comparison.
#[derive(Clone, Debug)]
pub struct Finding {
    /// The paper's statement and where it is made.
    pub claim: String,
    /// The verdict.
    pub verdict: Verdict,
    /// The numbers that decide it.
    pub evidence: String,
}

// ---------------------------------------------------------------------------
// The report
// ---------------------------------------------------------------------------

/// Where the inputs are and where the report goes.
#[derive(Clone, Debug)]
pub struct PaperReportOptions {
    /// The project root: `results/paper_{validation,wind,seismic}` and the
    /// grid files named in their manifests are found under it.
    pub root: PathBuf,
    /// Output folder (created if missing).
    pub out: PathBuf,
}

/// What [`write_paper_report`] produced.
#[derive(Clone, Debug)]
pub struct PaperReport {
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The Table 3 numbers in the report.
    pub table3: Vec<Table3Row>,
    /// The §6 findings with their verdicts.
    pub findings: Vec<Finding>,
}

/// Section headings of `REPORT.md`, in order.
pub const SECTIONS: [&str; 12] = [
    "## Sources",
    "## Table 3 — self-excitation, model test and simulation",
    "## Table 4 — static deflection and wheel–rail displacement under mean wind",
    "## Table 5 — rigid against LRB",
    "## Figs. 11–14 — safety zones",
    "## §5.4 and Conclusion 4 — seismic speed limits",
    "## §6 — qualitative findings",
    "## Table 2 — the 1:30 scale model",
    "## Why the magnitudes differ",
    "## Bilinear against equivalent-linear bearings",
    "## Ground-motion variability — El Centro alone against synthetic motions",
    "## Unfinished or not compared",
];

// ---------------------------------------------------------------------------
// Writing helpers shared by the sections
// ---------------------------------------------------------------------------

/// Section heading `SECTIONS[i]` and the blank line after it.
fn heading(w: &mut String, i: usize) {
    md!(w, "{}\n", SECTIONS[i]);
}

/// A Markdown table header: `| a | b |` and its `|---|---|` rule.
fn table_head(w: &mut String, columns: &[&str]) {
    md!(
        w,
        "| {} |\n|{}",
        columns.join(" | "),
        "---|".repeat(columns.len())
    );
}

/// The project-relative display of `p`.
fn rel(root: &Path, p: &Path) -> String {
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}

/// Piecewise-linear interpolation (linear extrapolation at the ends).
fn interp(pts: &[(f64, f64)], x: f64) -> f64 {
    if pts.len() < 2 {
        return pts.first().map(|p| p.1).unwrap_or(f64::NAN);
    }
    let i = pts
        .windows(2)
        .position(|w| x <= w[1].0)
        .unwrap_or(pts.len() - 2);
    let ((xa, ya), (xb, yb)) = (pts[i], pts[i + 1]);
    ya + (x - xa) / (xb - xa) * (yb - ya)
}

/// The static solves of Table 4, or why they failed.
type Statics = std::result::Result<Vec<StaticDeflection>, String>;

/// The static (vertical, lateral) deflection (m) at mean wind `u` on
/// `support`, when the static solve succeeded and has that configuration.
fn static_at(statics: &Statics, u: f64, support: &str) -> Option<(f64, f64)> {
    statics.as_ref().ok().and_then(|v| {
        v.iter()
            .find(|d| (d.wind_mps - u).abs() < 1e-9 && d.support == support)
            .map(|d| (d.vert_m, d.lat_m))
    })
}

impl SweepResults {
    /// The wind-grid cell at speed `v`, mean wind `u`, `support`, double
    /// running (the only running of the committed wind grid).
    fn wind_cell(&self, v: f64, u: f64, support: &str) -> Result<usize> {
        self.cell(
            &[("speed_mps", v), ("wind_mps", u)],
            &[("support", support), ("running", "double")],
        )
    }

    /// The seismic-grid cell at speed `v`, PGA `a`, `support`.
    fn seismic_cell(&self, v: f64, a: f64, support: &str) -> Result<usize> {
        self.cell(&[("speed_mps", v), ("pga_g", a)], &[("support", support)])
    }

    /// The cells' `safe` column; `what` names the table in the error.
    fn safe(&self, what: &str) -> Result<Vec<bool>> {
        match self.cells.column("safe") {
            Some(ColumnData::Bool(b)) => Ok(b.clone()),
            _ => Err(out_err(format!("{what}: column safe missing"))),
        }
    }

    /// The largest `<indicator>_<stat>` over the cells of `support` and the
    /// row where it is reached first.
    fn peak(&self, support: &str, indicator: &str, stat: &str) -> Result<(f64, usize)> {
        let rows = self.rows(&self.cells, &[], &[("support", support)])?;
        let col = self.f64s(&self.cells, &format!("{indicator}_{stat}"))?;
        let mut best = (f64::NEG_INFINITY, 0);
        for i in rows {
            if col[i] > best.0 {
                best = (col[i], i);
            }
        }
        Ok(best)
    }

    /// The largest value of the cell column `column` over the cells of
    /// `support` (−∞ when there are none).
    fn max_over_support(&self, support: &str, column: &str) -> Result<f64> {
        let rows = self.rows(&self.cells, &[], &[("support", support)])?;
        let c = self.f64s(&self.cells, column)?;
        Ok(rows.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max))
    }
}

// ---------------------------------------------------------------------------
// The report
// ---------------------------------------------------------------------------

/// What every section may read: the three sweeps, the Table 3 rows and the
/// static solves, computed once.
struct Inputs<'a> {
    /// The project root.
    root: &'a Path,
    /// `results/paper_validation`.
    val: SweepResults,
    /// `results/paper_wind`.
    wind: SweepResults,
    /// `results/paper_seismic`.
    seis: SweepResults,
    /// Table 3 from the validation sweep.
    t3: Vec<Table3Row>,
    /// The static solves of the wind grid (Table 4), or why they failed.
    statics: Statics,
}

impl<'a> Inputs<'a> {
    fn read(root: &'a Path) -> Result<Self> {
        let res = root.join("results");
        let val = load_results(&res.join("paper_validation"))?;
        let wind = load_results(&res.join("paper_wind"))?;
        let seis = load_results(&res.join("paper_seismic"))?;
        let t3 = table3(&val)?;
        let statics = wind_grid_static(&Self::wind_grid(root, &wind)).map_err(|e| format!("{e}"));
        Ok(Inputs {
            root,
            val,
            wind,
            seis,
            t3,
            statics,
        })
    }

    /// The wind grid file named in the wind sweep's manifest.
    fn wind_grid(root: &Path, wind: &SweepResults) -> PathBuf {
        wind.manifest["grid_file"]
            .as_str()
            .map(|g| root.join(g))
            .unwrap_or_else(|| root.join("grids/paper_wind.toml"))
    }
}

/// Reads the three paper sweeps under `opts.root` and writes
/// `opts.out/REPORT.md`, `table3.csv` and the zone SVGs (atomically).
pub fn write_paper_report(opts: &PaperReportOptions) -> Result<PaperReport> {
    let inp = Inputs::read(&opts.root)?;
    std::fs::create_dir_all(&opts.out).map_err(|source| VbcvError::Io {
        path: opts.out.clone(),
        source,
    })?;
    let mut files = vec![tables::write_table3_csv(&opts.out, &inp.t3)?];
    let mut md = String::new();
    let w = &mut md;
    preamble(w, &opts.out);
    tables::sources_section(w, &inp);
    tables::table3_section(w, &inp.t3);
    tables::table4_section(w, &inp)?;
    tables::table5_section(w, &inp)?;
    let pga_thresholds = zones::zones_section(w, &inp, &opts.out, &mut files)?;
    limits::speed_limits_section(w, &inp)?;
    let findings = findings::findings_section(w, &inp, &pga_thresholds)?;
    scale_model::scale_model_section(w)?;
    heading(w, 8);
    why::why_section(w, &inp)?;
    heading(w, 9);
    bilinear::bilinear_section(w, &opts.root)?;
    heading(w, 10);
    ground_motion::ground_motion_section(w, &opts.root)?;
    unfinished_section(w);

    let p = opts.out.join("REPORT.md");
    write_atomic(&p, md.as_bytes()).map_err(|e| VbcvError::from_write(&p, e))?;
    files.push(p);
    Ok(PaperReport {
        files,
        table3: inp.t3,
        findings,
    })
}

/// The title and the paragraph on what the numbers are.
fn preamble(w: &mut String, out: &Path) {
    md!(w, "# vbcv against the paper\n");
    md!(
        w,
        "Generated by `vbcv paper-report --out {}` from the committed sweep results. \
         The paper is Lu et al., \"Container vehicle-truss bridge coupled vibration analysis and \
         structural safety assessment under stochastic excitation\". Paper numbers are transcribed \
         constants (`src/paper_report/mod.rs`); every vbcv number is computed from the results files \
         at generation time. vbcv values are statistics over the Monte Carlo samples of a cell of \
         the per-run maximum over time: **mean** = sample mean, **p95** = 95th percentile (type 7), \
         the statistic of vbcv's safety verdicts. Accelerations in m/s², deflections in mm, speeds \
         and Ū(10) in m/s, PGA in g.\n",
        out.display()
    );
}

/// What the report does not compare.
fn unfinished_section(w: &mut String) {
    heading(w, 11);
    md!(
        w,
        "- Single against double running (§4.2: double running gives a clearly larger lateral \
         acceleration) is not compared: the committed wind grid runs double only.\n\
         - The model-test column of Table 3 is a scale-model measurement; vbcv models the \
         prototype only, so it is compared with both paper columns but can only be judged against \
         the simulation.\n\
         - The paper's Fig. 10 time histories are not plotted; only the ratios are compared \
         (finding on the seismic amplification).\n\
         - The paper's stopped-vehicle check under El Centro (end of §5.4) is not run.\n"
    );
}
