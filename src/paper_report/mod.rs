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

mod bilinear;
mod ground_motion;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::aggregate::percentile;
use crate::error::{Result, VbcvError};
use crate::input::Case;
use crate::io::table::{ColumnData, Table, read_parquet, write_atomic, write_csv};
use crate::io::zones::safety_zone_plots;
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

/// One row of the report's scale-model table: a prototype run and its
/// 1:30 model (`vbcv similitude`), same vehicles, smooth track.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleModelRow {
    /// Support type.
    pub support: &'static str,
    /// Prototype speed (m/s).
    pub speed: f64,
    /// Maximum bridge vertical, bridge lateral, vehicle vertical and
    /// vehicle lateral accelerations (m/s²) of the prototype.
    pub prototype: [f64; 4],
    /// The same of the model.
    pub model: [f64; 4],
    /// Durations (s) of the prototype's and the model's runs.
    pub duration: (f64, f64),
    /// Peak mid-span vertical deflections (m), prototype and model.
    pub deflection: (f64, f64),
}

/// Run the Table 2 check behind the report's scale-model section: two
/// container vehicles (double running, hunting off, smooth track: the
/// stochastic inputs are not exactly scalable and `similitude` refuses
/// them) at 4, 6 and 8 m/s on rigid and LRB supports, the prototype and
/// its 1:`scale` model.
pub fn scale_model_rows(scale: f64) -> Result<Vec<ScaleModelRow>> {
    use crate::excitation::seeding::SampleKey;
    use crate::run::{RunInputs, RunOptions, execute, setup_run};
    // (duration, result) of a run.
    let run = |case: &Case| -> Result<(f64, crate::run::RunResult)> {
        let b = prepare_bridge(&case.bridge)?;
        let s = setup_run(case, &b, RunOptions::default())?;
        let inputs = RunInputs::draw(case, &b, &s, SampleKey::single(case.seed, 0))?;
        Ok((s.duration, execute(case, &b, &s, &inputs, false)?))
    };
    let mut rows = Vec::new();
    for support in ["rigid", "lrb"] {
        for speed in [4.0, 6.0, 8.0] {
            let toml = format!(
                "[case]\nseed = 1\n[case.bridge]\nmodel = \"act-truss\"\nsupport = \"{support}\"\n\
                 [[case.vehicles]]\nmodel = \"container-vehicle\"\nspeed = {speed}\nentry_position = -6.0\nline = 1\n\
                 [[case.vehicles]]\nmodel = \"container-vehicle\"\nspeed = {speed}\nentry_position = -6.0\nline = 2\n\
                 [case.hunting]\nenabled = false\n[case.solver]\ndt = 0.002\nmax_frequency_hz = 20.0\n"
            );
            let proto = crate::input::case_from_str(&toml, "paper-report-prototype.toml")?;
            let scaled = crate::similitude::scale_case(&proto, scale, "paper-report-model")?;
            let model = crate::input::case_from_str(&scaled.toml, "paper-report-model.toml")?;
            let ((tp, rp), (tm, rm)) = (run(&proto)?, run(&model)?);
            let acc = |e: &crate::response::Envelope| {
                [
                    e.bridge_vert_acc_mps2,
                    e.bridge_lat_acc_mps2,
                    e.vehicle_vert_acc_mps2,
                    e.vehicle_lat_acc_mps2,
                ]
            };
            rows.push(ScaleModelRow {
                support: if support == "rigid" { "rigid" } else { "LRB" },
                speed,
                prototype: acc(&rp.envelope),
                model: acc(&rm.envelope),
                duration: (tp, tm),
                deflection: (
                    rp.envelope.bridge_vert_deflection_m,
                    rm.envelope.bridge_vert_deflection_m,
                ),
            });
        }
    }
    Ok(rows)
}

/// Reads the three paper sweeps under `opts.root` and writes
/// `opts.out/REPORT.md`, `table3.csv` and the zone SVGs (atomically).
pub fn write_paper_report(opts: &PaperReportOptions) -> Result<PaperReport> {
    let res = opts.root.join("results");
    let val = load_results(&res.join("paper_validation"))?;
    let wind = load_results(&res.join("paper_wind"))?;
    let seis = load_results(&res.join("paper_seismic"))?;
    std::fs::create_dir_all(&opts.out).map_err(|source| VbcvError::Io {
        path: opts.out.clone(),
        source,
    })?;
    let mut files = Vec::new();
    let mut md = String::new();
    let w = &mut md;

    let _ = writeln!(w, "# vbcv against the paper\n");
    let _ = writeln!(
        w,
        "Generated by `vbcv paper-report --out {}` from the committed sweep results. \
         The paper is Lu et al., \"Container vehicle-truss bridge coupled vibration analysis and \
         structural safety assessment under stochastic excitation\". Paper numbers are transcribed \
         constants (`src/paper_report.rs`); every vbcv number is computed from the results files \
         at generation time. vbcv values are statistics over the Monte Carlo samples of a cell of \
         the per-run maximum over time: **mean** = sample mean, **p95** = 95th percentile (type 7), \
         the statistic of vbcv's safety verdicts. Accelerations in m/s², deflections in mm, speeds \
         and Ū(10) in m/s, PGA in g.\n",
        opts.out.display()
    );

    // Sources.
    let _ = writeln!(w, "{}\n", SECTIONS[0]);
    let _ = writeln!(
        w,
        "| folder | grid | cells | samples | failed | seed | results_hash |\n|---|---|---|---|---|---|---|"
    );
    for r in [&val, &wind, &seis] {
        let m = &r.manifest;
        let _ = writeln!(
            w,
            "| `{}` | `{}` | {} | {} | {} | {} | `{}` |",
            rel(&opts.root, &r.dir),
            m["grid_file"].as_str().unwrap_or("?"),
            m["cells"],
            m["samples_in_file"],
            m["samples_failed"],
            m["seed"],
            m["results_hash"].as_str().unwrap_or("?")
        );
    }
    let _ = writeln!(w);

    // ---------------- Table 3
    let t3 = table3(&val)?;
    let p = opts.out.join("table3.csv");
    write_csv(&p, &table3_csv(&t3)?).map_err(|e| VbcvError::from_write(&p, e))?;
    files.push(p);
    let _ = writeln!(w, "{}\n", SECTIONS[1]);
    let _ = writeln!(
        w,
        "Paper Table 3: maximum accelerations under self-excitation (track irregularity and \
         hunting), one vehicle, at 4, 6 and 8 m/s on rigid and flexible (LRB) supports. vbcv: \
         grid `paper_validation` (single running, no wind, no earthquake), {} samples per cell; \
         mean / p95 over the samples (full precision in `table3.csv`).\n",
        t3.first().map(|r| r.n_ok).unwrap_or(0)
    );
    for (title, inds) in [
        (
            "Bridge (mid-span)",
            ["bridge_vert_acc_mps2", "bridge_lat_acc_mps2"],
        ),
        (
            "Vehicle (car body)",
            ["vehicle_vert_acc_mps2", "vehicle_lat_acc_mps2"],
        ),
    ] {
        let _ = writeln!(
            w,
            "**{title}**\n\n| v | support | vertical: test | simulation | vbcv mean | vbcv p95 | lateral: test | simulation | vbcv mean | vbcv p95 |\n|---|---|---|---|---|---|---|---|---|---|"
        );
        for (speed, support, _) in PAPER_TABLE3 {
            let mut line = format!("| {speed} | {} |", support_name(support));
            for ind in inds {
                let r = t3
                    .iter()
                    .find(|r| r.speed_mps == speed && r.support == support && r.indicator == ind)
                    .expect("row exists");
                let _ = write!(
                    line,
                    " {} | {} | {} | {} |",
                    s3(r.paper_test),
                    s3(r.paper_simulation),
                    s3(r.vbcv_mean),
                    s3(r.vbcv_p95)
                );
            }
            let _ = writeln!(w, "{line}");
        }
        let _ = writeln!(w);
    }
    let ratio = |ind: &str, paper: bool| -> f64 {
        let rows: Vec<&Table3Row> = t3.iter().filter(|r| r.indicator == ind).collect();
        let a: f64 = rows.iter().map(|r| r.paper_simulation).sum::<f64>();
        let b: f64 = rows.iter().map(|r| r.vbcv_mean).sum::<f64>();
        if paper { a / b } else { b / a }
    };
    let _ = writeln!(
        w,
        "Paper simulation / vbcv mean, averaged over the six rows: bridge vertical {}×, bridge \
         lateral {}×, vehicle vertical {}×, vehicle lateral {}×.\n",
        s3(ratio("bridge_vert_acc_mps2", true)),
        s3(ratio("bridge_lat_acc_mps2", true)),
        s3(ratio("vehicle_vert_acc_mps2", true)),
        s3(ratio("vehicle_lat_acc_mps2", true)),
    );

    // ---------------- Table 4
    let _ = writeln!(w, "{}\n", SECTIONS[2]);
    let grid_file = wind.manifest["grid_file"]
        .as_str()
        .map(|g| opts.root.join(g))
        .unwrap_or_else(|| opts.root.join("grids/paper_wind.toml"));
    let statics = match wind_grid_static(&grid_file) {
        Ok(s) => Ok(s),
        Err(e) => Err(format!("{e}")),
    };
    let st = |u: f64, s: &str| -> Option<(f64, f64)> {
        statics.as_ref().ok().and_then(|v| {
            v.iter()
                .find(|d| (d.wind_mps - u).abs() < 1e-9 && d.support == s)
                .map(|d| (d.vert_m, d.lat_m))
        })
    };
    match &statics {
        Ok(_) => {
            let _ = writeln!(
                w,
                "Paper Table 4 (rigid, double running). vbcv static y_s, z_s: solved at report time \
                 from the library on the bridge of `{}` (rigid): the two default vehicles parked with \
                 their centres at mid-span (one per line, axle loads) plus the mean wind Ū(10) on the \
                 truss (drag and lift per length at the deck height) and on the parked vehicles \
                 (side force, lift and roll moment at yaw 90°), fluctuations zero; largest |value| over \
                 the two lines' mid-span nodes. vbcv |μ_s|, |Δ|: the largest over the tested speeds \
                 (4–20 m/s) of the cell mean (and of the cell p95) of the per-run maximum wheel–rail \
                 relative displacement, grid `paper_wind`, rigid, double running. The dynamic maximum \
                 deflections (largest cell mean over speeds) are added for reference.\n",
                rel(&opts.root, &grid_file)
            );
        }
        Err(e) => {
            let _ = writeln!(
                w,
                "**The static columns are missing**: the static solve failed ({e}). Only vbcv's \
                 dynamic maxima are shown.\n"
            );
        }
    }
    let _ = writeln!(
        w,
        "| Ū | y_s paper | y_s vbcv | z_s paper | z_s vbcv | \\|μ_s\\| paper | \\|μ_s\\| vbcv mean (p95) | \\|Δ\\| paper | \\|Δ\\| vbcv mean (p95) | vbcv dyn. vert. defl. | vbcv dyn. lat. defl. |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let speeds_w = wind.axis("speed_mps")?;
    let max_over_speeds = |u: f64, s: &str, ind: &str, stat: &str| -> Result<f64> {
        let mut m = f64::NEG_INFINITY;
        for &v in &speeds_w {
            let r = wind.cell(
                &[("speed_mps", v), ("wind_mps", u)],
                &[("support", s), ("running", "double")],
            )?;
            m = m.max(wind.stat(r, ind, stat)?);
        }
        Ok(m)
    };
    let mut t4_vbcv = Vec::new();
    for (u, ys, zs, mu, de) in PAPER_TABLE4 {
        let s = st(u, "rigid");
        let muv = max_over_speeds(u, "rigid", "wheel_rail_vert_rel_disp_m", "mean")?;
        let mup = max_over_speeds(u, "rigid", "wheel_rail_vert_rel_disp_m", "p95")?;
        let dev = max_over_speeds(u, "rigid", "wheel_rail_lat_rel_disp_m", "mean")?;
        let dep = max_over_speeds(u, "rigid", "wheel_rail_lat_rel_disp_m", "p95")?;
        let dv = max_over_speeds(u, "rigid", "bridge_vert_deflection_m", "mean")?;
        let dl = max_over_speeds(u, "rigid", "bridge_lat_deflection_m", "mean")?;
        t4_vbcv.push((u, s, muv, dev));
        let _ = writeln!(
            w,
            "| {u} | {} | {} | {} | {} | {} | {} ({}) | {} | {} ({}) | {} | {} |",
            s3(ys),
            s.map(|x| mm(x.0)).unwrap_or_else(|| "missing".into()),
            s3(zs),
            s.map(|x| mm(x.1)).unwrap_or_else(|| "missing".into()),
            s3(mu),
            mm(muv),
            mm(mup),
            s3(de),
            mm(dev),
            mm(dep),
            mm(dv),
            mm(dl)
        );
    }
    let _ = writeln!(w);
    if let (Some(a), Some(b)) = (st(20.0, "rigid"), st(60.0, "rigid")) {
        let _ = writeln!(
            w,
            "From 20 to 60 m/s the paper's y_s grows by {} % and z_s by {}×; vbcv's y_s by {} % and \
             z_s by {}×. Both wheel–rail columns in vbcv are dynamic maxima, as in the paper (§5.2 \
             \"Vertical and lateral relative displacement maximum can be referred in Table 4\").\n",
            s3(100.0 * (11.1 / 10.1 - 1.0)),
            s3(9.78 / 4.14),
            s3(100.0 * (b.0 / a.0 - 1.0)),
            s3(b.1 / a.1),
        );
    }

    // ---------------- Table 5
    let _ = writeln!(w, "{}\n", SECTIONS[3]);
    let _ = writeln!(
        w,
        "Paper Table 5: the largest responses for Ū ≤ 60 m/s and v ≤ 20 m/s, rigid against LRB \
         (§5.3). vbcv: the largest cell mean (and cell p95) over all speeds and winds of grid \
         `paper_wind` (double running), with the cell where the mean peaks; static deflections \
         at Ū = 60 m/s solved as for Table 4. Limits as used by vbcv (manifest).\n"
    );
    let _ = writeln!(
        w,
        "| response | paper rigid | paper LRB | vbcv rigid mean (p95) | vbcv LRB mean (p95) | paper limit | vbcv limit |\n|---|---|---|---|---|---|---|"
    );
    {
        let (sr, sl) = (st(60.0, "rigid"), st(60.0, "lrb"));
        let f = |x: Option<(f64, f64)>, k: usize| {
            x.map(|v| mm(if k == 0 { v.0 } else { v.1 }))
                .unwrap_or_else(|| "missing".into())
        };
        let _ = writeln!(
            w,
            "| Vertical static deflection / mm (Ū = 60) | {} | {} | {} | {} | 36 | {} |",
            s3(PAPER_TABLE5_STATIC[0]),
            s3(PAPER_TABLE5_STATIC[1]),
            f(sr, 0),
            f(sl, 0),
            mm(wind.limit("bridge_vert_deflection_m")?)
        );
        let _ = writeln!(
            w,
            "| Lateral static deflection / mm (Ū = 60) | {} | {} | {} | {} | 18 | {} |",
            s3(PAPER_TABLE5_STATIC[2]),
            s3(PAPER_TABLE5_STATIC[3]),
            f(sr, 1),
            f(sl, 1),
            mm(wind.limit("bridge_lat_deflection_m")?)
        );
    }
    let peak = |r: &SweepResults, s: &str, ind: &str, stat: &str| -> Result<(f64, usize)> {
        let rows = r.rows(&r.cells, &[], &[("support", s)])?;
        let col = r.f64s(&r.cells, &format!("{ind}_{stat}"))?;
        let mut best = (f64::NEG_INFINITY, 0);
        for i in rows {
            if col[i] > best.0 {
                best = (col[i], i);
            }
        }
        Ok(best)
    };
    let mut t5 = Vec::new();
    for (label, ind, pr, pl, lim) in PAPER_TABLE5 {
        let scale = if ind.ends_with("_m") { 1e3 } else { 1.0 };
        let (rm, rrow) = peak(&wind, "rigid", ind, "mean")?;
        let (rp, _) = peak(&wind, "rigid", ind, "p95")?;
        let (lm, lrow) = peak(&wind, "lrb", ind, "mean")?;
        let (lp, _) = peak(&wind, "lrb", ind, "p95")?;
        let at = |row: usize| -> Result<String> {
            Ok(format!(
                "v {} Ū {}",
                wind.f64s(&wind.cells, "speed_mps")?[row],
                wind.f64s(&wind.cells, "wind_mps")?[row]
            ))
        };
        t5.push((ind, pr, pl, rm, lm));
        let _ = writeln!(
            w,
            "| {label} | {} | {} | {} ({}) at {} | {} ({}) at {} | {} | {} |",
            s3(pr),
            s3(pl),
            s3(rm * scale),
            s3(rp * scale),
            at(rrow)?,
            s3(lm * scale),
            s3(lp * scale),
            at(lrow)?,
            s3(lim),
            s3(wind.limit(ind)? * scale)
        );
    }
    let _ = writeln!(w);
    let _ = writeln!(
        w,
        "LRB / rigid, paper against vbcv (means): {}.\n",
        t5.iter()
            .map(|(ind, pr, pl, rm, lm)| format!("{ind} {} vs {}", s3(pl / pr), s3(lm / rm)))
            .collect::<Vec<_>>()
            .join("; ")
    );

    // ---------------- Figures
    let _ = writeln!(w, "{}\n", SECTIONS[4]);
    let _ = writeln!(
        w,
        "Contours of the cell p95 over speed × mean wind (Figs. 11–12, grid `paper_wind`) or \
         speed × PGA (Figs. 13–14, grid `paper_seismic`, 20 m/s wind); the limit contour is drawn \
         and the safe side hatched. Regenerated from `cells.parquet` with \
         `aggregate::safety_zone_plots`. Thresholds below are where the p95 first reaches the \
         limit, interpolated linearly along the wind or PGA axis.\n"
    );
    let mut svgs = std::collections::BTreeMap::new();
    for (r, y) in [(&wind, "wind_mps"), (&seis, "pga_g")] {
        for ind in ["bridge_lat_acc_mps2", "vehicle_lat_acc_mps2"] {
            let lim = r.limit(ind)?;
            let title = format!(
                "{ind} (p95) over speed × {}",
                if y == "wind_mps" { "mean wind" } else { "PGA" }
            );
            for (stem, svg) in safety_zone_plots(&r.cells, &format!("{ind}_p95"), y, lim, &title)
                .map_err(|e| out_err(format!("zone plot: {e}")))?
            {
                let p = opts.out.join(format!("{stem}.svg"));
                write_atomic(&p, svg.as_bytes()).map_err(|e| VbcvError::from_write(&p, e))?;
                files.push(p);
                svgs.insert(stem, ());
            }
        }
    }
    let embed = |w: &mut String, stem: &str, alt: &str| {
        if svgs.contains_key(stem) {
            let _ = writeln!(w, "![{alt}]({stem}.svg)\n");
        } else {
            let _ = writeln!(w, "*(plot {stem}.svg not produced)*\n");
        }
    };
    // Wind thresholds per speed.
    let wind_thr = |s: &str, ind: &str| -> Result<Vec<(f64, Option<f64>)>> {
        let lim = wind.limit(ind)?;
        let mut out = Vec::new();
        for &v in &speeds_w {
            let mut pts = Vec::new();
            for u in wind.axis("wind_mps")? {
                let r = wind.cell(
                    &[("speed_mps", v), ("wind_mps", u)],
                    &[("support", s), ("running", "double")],
                )?;
                pts.push((u, wind.stat(r, ind, "p95")?));
            }
            out.push((v, crossing(&pts, lim)));
        }
        Ok(out)
    };
    let thr_text = |t: &[(f64, Option<f64>)], unit: &str, above: &str| {
        t.iter()
            .map(|(v, x)| {
                format!(
                    "{}: {}",
                    num(*v),
                    x.map(|x| format!("{}{unit}", s3(x)))
                        .unwrap_or_else(|| format!("> {above}"))
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let maxp95 = |r: &SweepResults, s: &str, ind: &str| -> Result<String> {
        let (m, row) = peak(r, s, ind, "p95")?;
        let y = if r.cells.column("pga_g").is_some()
            && r.f64s(&r.cells, "pga_g")?.iter().any(|x| *x > 0.0)
        {
            format!("PGA {} g", num(r.f64s(&r.cells, "pga_g")?[row]))
        } else {
            format!("Ū {} m/s", num(r.f64s(&r.cells, "wind_mps")?[row]))
        };
        Ok(format!(
            "{} m/s² (v {} m/s, {y})",
            s3(m),
            num(r.f64s(&r.cells, "speed_mps")?[row])
        ))
    };
    let _ = writeln!(w, "### Fig. 11 — bridge lateral acceleration, wind\n");
    for s in ["rigid", "lrb"] {
        embed(
            w,
            &format!("zone_bridge_lat_acc_mps2_p95_wind_{s}_double"),
            &format!(
                "Fig. 11 analogue, {}: bridge lateral acceleration p95",
                support_name(s)
            ),
        );
        let _ = writeln!(
            w,
            "{}: vbcv's bridge lateral acceleration p95 peaks at {}; the wind at which it reaches \
             1.4 m/s², by speed: {}. Paper Fig. 11 (rigid): rises with speed and wind, peak 1.61 \
             m/s² (Table 5; LRB 1.35) at 20 m/s and 60 m/s, beyond 1.4 m/s² only for Ū > 45 m/s at \
             v > 20 m/s or Ū > 55 m/s at v > 18 m/s.\n",
            support_name(s),
            maxp95(&wind, s, "bridge_lat_acc_mps2")?,
            thr_text(&wind_thr(s, "bridge_lat_acc_mps2")?, "", "60")
        );
    }
    let _ = writeln!(w, "### Fig. 12 — vehicle lateral acceleration, wind\n");
    for s in ["rigid", "lrb"] {
        embed(
            w,
            &format!("zone_vehicle_lat_acc_mps2_p95_wind_{s}_double"),
            &format!(
                "Fig. 12 analogue, {}: vehicle lateral acceleration p95",
                support_name(s)
            ),
        );
        let _ = writeln!(
            w,
            "{}: vbcv's vehicle lateral acceleration p95 peaks at {}; the wind at which it \
             reaches 0.5 g, by speed: {}. Paper Fig. 12 (rigid): peak 9.68 m/s² (LRB 4.64) at 20 m/s \
             and 60 m/s, beyond 0.5 g for Ū > 50 m/s at v > 18 m/s or Ū > 55 m/s at v > 14 m/s.\n",
            support_name(s),
            maxp95(&wind, s, "vehicle_lat_acc_mps2")?,
            thr_text(&wind_thr(s, "vehicle_lat_acc_mps2")?, "", "60")
        );
    }
    // PGA thresholds per speed with PGA 0 from the wind grid (Ū = 20).
    let speeds_s = seis.axis("speed_mps")?;
    let pga_thr = |s: &str, ind: &str| -> Result<Vec<(f64, Option<f64>)>> {
        let lim = seis.limit(ind)?;
        let mut out = Vec::new();
        for &v in &speeds_s {
            let mut pts = Vec::new();
            if let Ok(r) = wind.cell(
                &[("speed_mps", v), ("wind_mps", 20.0)],
                &[("support", s), ("running", "double")],
            ) {
                pts.push((0.0, wind.stat(r, ind, "p95")?));
            }
            for a in seis.axis("pga_g")? {
                let r = seis.cell(&[("speed_mps", v), ("pga_g", a)], &[("support", s)])?;
                pts.push((a, seis.stat(r, ind, "p95")?));
            }
            out.push((v, crossing(&pts, lim)));
        }
        Ok(out)
    };
    let mut pga_thresholds = Vec::new();
    for (fig, s) in [("13", "rigid"), ("14", "lrb")] {
        let _ = writeln!(
            w,
            "### Fig. {fig} — lateral accelerations under El Centro + 20 m/s wind, {}\n",
            support_name(s)
        );
        for ind in ["bridge_lat_acc_mps2", "vehicle_lat_acc_mps2"] {
            embed(
                w,
                &format!("zone_{ind}_p95_pga_{s}_double"),
                &format!("Fig. {fig} analogue, {}: {ind} p95", support_name(s)),
            );
        }
        let tb = pga_thr(s, "bridge_lat_acc_mps2")?;
        let tv = pga_thr(s, "vehicle_lat_acc_mps2")?;
        let paper: Vec<String> = PAPER_PGA_THRESHOLDS
            .iter()
            .map(|(v, r, l)| format!("{v}: {}", if s == "rigid" { r } else { l }))
            .collect();
        let _ = writeln!(
            w,
            "{}: PGA (g) at which the p95 reaches the limit, by speed (PGA 0 = the wind grid's \
             Ū = 20 m/s cell): bridge lateral acceleration {}; vehicle lateral acceleration {}. \
             Paper §5.4 (bridge lateral acceleration): {}. Peak p95: bridge {}, vehicle {}.\n",
            support_name(s),
            thr_text(&tb, "", "0.35"),
            thr_text(&tv, "", "0.35"),
            paper.join(", "),
            maxp95(&seis, s, "bridge_lat_acc_mps2")?,
            maxp95(&seis, s, "vehicle_lat_acc_mps2")?,
        );
        pga_thresholds.push((s, tb, tv));
    }

    // ---------------- Speed limits
    let _ = writeln!(w, "{}\n", SECTIONS[5]);
    let pgas = seis.axis("pga_g")?;
    let safe_s = match seis.cells.column("safe") {
        Some(ColumnData::Bool(b)) => b.clone(),
        _ => return Err(out_err("paper_seismic cells: column safe missing")),
    };
    let safe_w = match wind.cells.column("safe") {
        Some(ColumnData::Bool(b)) => b.clone(),
        _ => return Err(out_err("paper_wind cells: column safe missing")),
    };
    let acc_ok = |r: &SweepResults, row: usize| -> Result<bool> {
        Ok(
            r.stat(row, "bridge_lat_acc_mps2", "p95")? < r.limit("bridge_lat_acc_mps2")?
                && r.stat(row, "vehicle_lat_acc_mps2", "p95")? < r.limit("vehicle_lat_acc_mps2")?,
        )
    };
    // (support, pga) -> (all indicators, accelerations only, governing at first unsafe).
    let mut limits_tab: Vec<LimitsRow> = Vec::new();
    for s in ["rigid", "lrb"] {
        let mut rows0 = Vec::new();
        let (mut all, mut acc) = (Vec::new(), Vec::new());
        for &v in &speeds_s {
            if let Ok(r) = wind.cell(
                &[("speed_mps", v), ("wind_mps", 20.0)],
                &[("support", s), ("running", "double")],
            ) {
                all.push((v, safe_w[r]));
                acc.push((v, acc_ok(&wind, r)?));
                rows0.push(r);
            }
        }
        let gov0 = first_unsafe_governing(&wind, &rows0, &safe_w)?;
        limits_tab.push((s.into(), 0.0, speed_limit(all), speed_limit(acc), gov0));
        for &a in &pgas {
            let mut rows = Vec::new();
            let (mut all, mut acc) = (Vec::new(), Vec::new());
            for &v in &speeds_s {
                let r = seis.cell(&[("speed_mps", v), ("pga_g", a)], &[("support", s)])?;
                all.push((v, safe_s[r]));
                acc.push((v, acc_ok(&seis, r)?));
                rows.push(r);
            }
            let gov = first_unsafe_governing(&seis, &rows, &safe_s)?;
            limits_tab.push((s.into(), a, speed_limit(all), speed_limit(acc), gov));
        }
    }
    let paper_limit_at = |a: f64| -> String {
        // The paper's recommendation for a PGA a: the limit of the smallest
        // bound above it; at or above 0.3 g stop.
        let mut best = None;
        for (bound, v) in PAPER_SPEED_LIMITS {
            if a < bound - 1e-12 {
                best = Some(v);
            }
        }
        best.map(|v| format!("{v}"))
            .unwrap_or_else(|| "stop".into())
    };
    let _ = writeln!(
        w,
        "Paper §5.4 / Conclusion 4 (LRB supports recommended): below 0.3, 0.2, 0.1 and 0.05 g the \
         vehicle speed limit is 4, 6, 8 and 20 m/s; at 0.3 g the vehicle must stop. vbcv: the \
         highest tested speed (of {}) such that every tested speed up to it is safe, from grid \
         `paper_seismic` (PGA 0 row: grid `paper_wind`, Ū = 20 m/s). \"all\" judges by all eight \
         paper indicators (cell `safe`, p95 below every limit); \"acc.\" only by the bridge and \
         vehicle lateral accelerations, the indicators of the paper's Figs. 13–14. \"none\" = \
         even 4 m/s is unsafe.\n",
        speeds_s
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        w,
        "| PGA | paper limit | vbcv rigid all | rigid acc. | rigid governing (first unsafe) | vbcv LRB all | LRB acc. | LRB governing (first unsafe) |\n|---|---|---|---|---|---|---|---|"
    );
    let find_lim = |s: &str, a: f64| {
        limits_tab
            .iter()
            .find(|r| r.0 == s && (r.1 - a).abs() < 1e-9)
            .cloned()
    };
    let mut all_pgas = vec![0.0];
    all_pgas.extend(pgas.iter().copied());
    for &a in &all_pgas {
        let (Some(r), Some(l)) = (find_lim("rigid", a), find_lim("lrb", a)) else {
            continue;
        };
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            num(a),
            paper_limit_at(a),
            opt_speed(r.2),
            opt_speed(r.3),
            r.4,
            opt_speed(l.2),
            opt_speed(l.3),
            l.4
        );
    }
    let _ = writeln!(w);
    let mut sl_checks = Vec::new();
    let mut sl_text = Vec::new();
    for (bound, v) in PAPER_SPEED_LIMITS {
        // The largest tested PGA below the bound.
        let a = all_pgas
            .iter()
            .copied()
            .filter(|a| *a < bound - 1e-12)
            .fold(f64::NAN, f64::max);
        if let Some(l) = find_lim("lrb", a) {
            let acc = l.3.unwrap_or(0.0);
            sl_checks.push(acc >= v);
            sl_text.push(format!(
                "below {bound} g (tested {} g): paper {v} m/s, vbcv LRB acc. {} / all {}",
                num(a),
                opt_speed(l.3),
                opt_speed(l.2)
            ));
        }
    }
    let _ = writeln!(
        w,
        "Point by point, LRB (the paper's recommendation) at the largest tested PGA below each \
         bound: {}. vbcv meets or exceeds the paper's speed limit by the acceleration indicators \
         in {} of {} bounds.\n",
        sl_text.join("; "),
        sl_checks.iter().filter(|c| **c).count(),
        sl_checks.len()
    );

    // ---------------- Findings
    let findings = findings(
        &wind,
        &seis,
        &t3,
        &statics.as_ref().ok().cloned().unwrap_or_default(),
        &pga_thresholds,
    )?;
    let _ = writeln!(w, "{}\n", SECTIONS[6]);
    let _ = writeln!(
        w,
        "Each verdict is computed from the data: **reproduced** when every check listed passes, \
         **partly** when some do, **not reproduced** when none does.\n"
    );
    for (i, f) in findings.iter().enumerate() {
        let _ = writeln!(
            w,
            "{}. {} — {}\n   {}\n",
            i + 1,
            f.claim,
            f.verdict.label(),
            f.evidence
        );
    }

    // ---------------- Table 2: the scale model
    let _ = writeln!(w, "{}\n", SECTIONS[7]);
    let scale = 30.0;
    let rows = scale_model_rows(scale)?;
    let _ = writeln!(
        w,
        "Paper §4.1, Table 2: the 1:30 scale model built to c_E = 1 (lengths 1/30, masses 1/900, \
         times and speeds 1/√30, accelerations equal). vbcv writes the model case with `vbcv \
         similitude FILE --scale 30 --out FILE2` and runs it like any case; computed now: two \
         container vehicles, double running, smooth track and no hunting (the stochastic inputs \
         are not exactly scalable, so `similitude` refuses them rather than approximate), 20 Hz \
         cut-off. Maximum accelerations in m/s², prototype / model; the model's speed is the \
         prototype's ×1/√30.\n"
    );
    let _ = writeln!(
        w,
        "| v | support | bridge vertical | bridge lateral | vehicle vertical | vehicle lateral | \
         duration ratio | deflection ratio |\n|---|---|---|---|---|---|---|---|"
    );
    let mut worst_acc: f64 = 0.0;
    let mut worst_t: f64 = 0.0;
    let mut worst_d: f64 = 0.0;
    for r in &rows {
        let cell = |i: usize| format!("{} / {}", s3(r.prototype[i]), s3(r.model[i]));
        for i in 0..4 {
            worst_acc = worst_acc.max((r.model[i] / r.prototype[i] - 1.0).abs());
        }
        let tr = r.duration.1 / r.duration.0;
        let dr = r.deflection.1 / r.deflection.0;
        worst_t = worst_t.max((tr * scale.sqrt() - 1.0).abs());
        worst_d = worst_d.max((dr * scale - 1.0).abs());
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {:.6} | {:.6} |",
            r.speed,
            r.support,
            cell(0),
            cell(1),
            cell(2),
            cell(3),
            tr,
            dr
        );
    }
    let _ = writeln!(
        w,
        "\nLargest relative difference of the model's accelerations from the prototype's: \
         {worst_acc:.1e} (Table 2: c_a = 1); durations scale by 1/√30 = {:.6} within {worst_t:.1e}, \
         deflections by 1/30 within {worst_d:.1e}. The paper's model *test* (Table 3, \"Test\") \
         measured more than its simulation, which a similitude-exact model cannot show: the \
         difference lies in the physical model (its track, its bearings), not in the scaling.\n",
        1.0 / scale.sqrt()
    );

    // ---------------- Why the magnitudes differ
    let _ = writeln!(w, "{}\n", SECTIONS[8]);
    why_section(w, &t3, &statics, &wind, &seis)?;

    // ---------------- The two bearing models
    let _ = writeln!(w, "{}\n", SECTIONS[9]);
    bilinear::bilinear_section(w, &opts.root)?;

    // ---------------- One record against many motions
    let _ = writeln!(w, "{}\n", SECTIONS[10]);
    ground_motion::ground_motion_section(w, &opts.root)?;

    // ---------------- Unfinished
    let _ = writeln!(w, "{}\n", SECTIONS[11]);
    let _ = writeln!(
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

    let p = opts.out.join("REPORT.md");
    write_atomic(&p, md.as_bytes()).map_err(|e| VbcvError::from_write(&p, e))?;
    files.push(p);
    Ok(PaperReport {
        files,
        table3: t3,
        findings,
    })
}

/// The governing indicator (and utilisation) of the first unsafe speed
/// among `rows` (sorted by speed), or "—" when all are safe.
fn first_unsafe_governing(r: &SweepResults, rows: &[usize], safe: &[bool]) -> Result<String> {
    let speed = r.f64s(&r.cells, "speed_mps")?;
    let gov = r.strs(&r.cells, "governing_indicator")?;
    let util = r.f64s(&r.cells, "governing_utilisation")?;
    let mut rows = rows.to_vec();
    rows.sort_by(|a, b| speed[*a].total_cmp(&speed[*b]));
    Ok(match rows.iter().find(|&&i| !safe[i]) {
        Some(&i) => format!(
            "{} (utilisation {}) at {} m/s",
            label(&gov[i]),
            s3(util[i]),
            num(speed[i])
        ),
        None => "—".into(),
    })
}

fn rel(root: &Path, p: &Path) -> String {
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}

/// (support, all indicators, accelerations only, governing text) per PGA.
type LimitsRow = (String, f64, Option<f64>, Option<f64>, String);

type PgaThresholds<'a> = [(&'a str, Vec<(f64, Option<f64>)>, Vec<(f64, Option<f64>)>)];

/// The §6 findings, each decided by computed checks.
fn findings(
    wind: &SweepResults,
    seis: &SweepResults,
    t3: &[Table3Row],
    statics: &[StaticDeflection],
    pga_thr: &PgaThresholds<'_>,
) -> Result<Vec<Finding>> {
    let mut out = Vec::new();
    let get = |s: f64, sup: &str, ind: &str| {
        t3.iter()
            .find(|r| r.speed_mps == s && r.support == sup && r.indicator == ind)
            .map(|r| r.vbcv_mean)
            .unwrap_or(f64::NAN)
    };

    // 1. Response grows with vehicle speed (Table 3, Conclusion 1).
    {
        let mut checks = Vec::new();
        let mut ev = Vec::new();
        for sup in ["rigid", "lrb"] {
            for ind in TABLE3_INDICATORS {
                let (a, b, c) = (get(4.0, sup, ind), get(6.0, sup, ind), get(8.0, sup, ind));
                checks.push(a < b && b < c);
                ev.push(format!(
                    "{} {ind} {} → {} → {}",
                    support_name(sup),
                    s3(a),
                    s3(b),
                    s3(c)
                ));
            }
        }
        out.push(Finding {
            claim: "The vehicle–bridge response increases with vehicle speed (§4.1, Table 3; Conclusion 1)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "Table 3 cell means at 4 → 6 → 8 m/s, increasing in {} of {}: {}.",
                checks.iter().filter(|c| **c).count(),
                checks.len(),
                ev.join("; ")
            ),
        });
    }

    // 2. LRB reduces the acceleration response (Table 3, Table 5).
    {
        let mut checks = Vec::new();
        let mut ev = Vec::new();
        for s in [4.0, 6.0, 8.0] {
            for ind in TABLE3_INDICATORS {
                let (r, l) = (get(s, "rigid", ind), get(s, "lrb", ind));
                checks.push(l < r);
                ev.push(format!("{s} m/s {} {}", label(ind), s3(l / r)));
            }
        }
        let mut ev5 = Vec::new();
        for ind in [
            "bridge_vert_acc_mps2",
            "bridge_lat_acc_mps2",
            "vehicle_lat_acc_mps2",
        ] {
            let m = |s: &str| -> Result<f64> {
                let rows = wind.rows(&wind.cells, &[], &[("support", s)])?;
                let c = wind.f64s(&wind.cells, &format!("{ind}_mean"))?;
                Ok(rows.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max))
            };
            let (r, l) = (m("rigid")?, m("lrb")?);
            checks.push(l < r);
            ev5.push(format!("{ind} {}", s3(l / r)));
        }
        out.push(Finding {
            claim: "LRB supports reduce the acceleration response of bridge and vehicle (§4.1, §5.3, Table 5; Conclusion 1)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "LRB / rigid cell means, lower in {} of {}. Table 3 (validation grid): {}. Table 5 peaks (wind grid): {}.",
                checks.iter().filter(|c| **c).count(),
                checks.len(),
                ev.join(", "),
                ev5.join(", ")
            ),
        });
    }

    // Helper: wind-grid cell mean.
    let wmean = |v: f64, u: f64, s: &str, ind: &str| -> Result<f64> {
        let r = wind.cell(
            &[("speed_mps", v), ("wind_mps", u)],
            &[("support", s), ("running", "double")],
        )?;
        wind.stat(r, ind, "mean")
    };
    let speeds_w = wind.axis("speed_mps")?;
    let winds = wind.axis("wind_mps")?;
    let (u_lo, u_hi) = (winds[0], *winds.last().expect("winds"));

    // 3. Vertical response governed by the moving load; wind affects the
    // vertical deflection little.
    {
        let mut checks = Vec::new();
        let mut ev = Vec::new();
        for s in ["rigid", "lrb"] {
            let mut rv = Vec::new();
            let mut rl = Vec::new();
            for &v in &speeds_w {
                rv.push(
                    wmean(v, u_hi, s, "bridge_vert_deflection_m")?
                        / wmean(v, u_lo, s, "bridge_vert_deflection_m")?,
                );
                rl.push(
                    wmean(v, u_hi, s, "bridge_lat_deflection_m")?
                        / wmean(v, u_lo, s, "bridge_lat_deflection_m")?,
                );
            }
            let mv = rv.iter().sum::<f64>() / rv.len() as f64;
            let ml = rl.iter().sum::<f64>() / rl.len() as f64;
            checks.push(mv < 1.25);
            checks.push(ml > mv);
            ev.push(format!(
                "{}: vertical ×{}, lateral ×{}",
                support_name(s),
                s3(mv),
                s3(ml)
            ));
        }
        if let (Some(a), Some(b)) = (
            statics
                .iter()
                .find(|d| d.support == "rigid" && d.wind_mps == u_lo),
            statics
                .iter()
                .find(|d| d.support == "rigid" && d.wind_mps == u_hi),
        ) {
            checks.push(b.vert_m / a.vert_m < 1.25);
            ev.push(format!(
                "static y_s (rigid) ×{} (paper ×{})",
                s3(b.vert_m / a.vert_m),
                s3(11.1 / 10.1)
            ));
        }
        out.push(Finding {
            claim: "Vertical vibration is caused mainly by the moving vehicle load and self-excitation; the wind affects the bridge vertical deflection little (§4.2; Conclusion 2)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "Mean dynamic mid-span deflection at Ū = {u_hi} over Ū = {u_lo} m/s, averaged over the speeds (check: vertical < ×1.25 and below the lateral growth): {}.",
                ev.join("; ")
            ),
        });
    }

    // 4. Wind greatly enhances the lateral vibration.
    {
        let mut checks = Vec::new();
        let mut ev = Vec::new();
        for s in ["rigid", "lrb"] {
            for (lat, vert) in [
                ("bridge_lat_acc_mps2", "bridge_vert_acc_mps2"),
                ("vehicle_lat_acc_mps2", "vehicle_vert_acc_mps2"),
            ] {
                let mut rl = 0.0;
                let mut rv = 0.0;
                for &v in &speeds_w {
                    rl += wmean(v, u_hi, s, lat)? / wmean(v, u_lo, s, lat)?;
                    rv += wmean(v, u_hi, s, vert)? / wmean(v, u_lo, s, vert)?;
                }
                rl /= speeds_w.len() as f64;
                rv /= speeds_w.len() as f64;
                checks.push(rl > 1.5 && rl > rv);
                ev.push(format!(
                    "{} {lat} ×{} ({vert} ×{})",
                    support_name(s),
                    s3(rl),
                    s3(rv)
                ));
            }
        }
        out.push(Finding {
            claim: "Wind greatly enhances the lateral vibration, more than the vertical (§4.2; Conclusion 2)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "Cell means at Ū = {u_hi} over Ū = {u_lo} m/s, averaged over the speeds (check: lateral > ×1.5 and above vertical): {}.",
                ev.join("; ")
            ),
        });
    }

    // 5. Seismic load greatly enhances the lateral vibration (Fig. 10).
    {
        let pgas = seis.axis("pga_g")?;
        let mut ev = Vec::new();
        let mut checks = Vec::new();
        let base = |ind: &str| wmean(4.0, 20.0, "rigid", ind);
        let quake = |ind: &str| -> Result<f64> {
            // Linear interpolation in PGA to the paper's 0.34 g.
            let mut pts = Vec::new();
            for &a in &pgas {
                let r = seis.cell(&[("speed_mps", 4.0), ("pga_g", a)], &[("support", "rigid")])?;
                pts.push((a, seis.stat(r, ind, "mean")?));
            }
            Ok(interp(&pts, PAPER_FIG10_PGA))
        };
        let inds = [
            "bridge_vert_deflection_m",
            "bridge_lat_deflection_m",
            "bridge_lat_acc_mps2",
        ];
        let mut ratios = Vec::new();
        for (k, ind) in inds.iter().enumerate() {
            let r = quake(ind)? / base(ind)?;
            ratios.push(r);
            ev.push(format!(
                "{ind} ×{} (paper ×{})",
                s3(r),
                s3(PAPER_FIG10_RATIOS[k])
            ));
        }
        checks.push(ratios[1] > 2.0 && ratios[2] > 2.0);
        checks.push(ratios[1] > ratios[0] && ratios[2] > ratios[0]);
        out.push(Finding {
            claim: "The earthquake greatly enhances the lateral vibration; vertically the moving load stays significant (§4.3, Fig. 10: ×1.9, ×4.6, ×12.4)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "Rigid, 4 m/s, double running, 20 m/s wind: cell mean with El Centro at {PAPER_FIG10_PGA} g (interpolated between the grid PGAs) over without (wind grid): {} (checks: both lateral ratios > 2; both above the vertical).",
                ev.join(", ")
            ),
        });
    }

    // 6. Responses increase with speed, mean wind and PGA.
    {
        let mut ev = Vec::new();
        let mut checks = Vec::new();
        let inds = ["bridge_lat_acc_mps2", "vehicle_lat_acc_mps2"];
        // Along wind, at every speed; along speed, at every wind.
        let (mut up, mut n) = (0, 0);
        let (mut ups, mut ns) = (0, 0);
        for s in ["rigid", "lrb"] {
            for ind in inds {
                for &v in &speeds_w {
                    for w2 in winds.windows(2) {
                        n += 1;
                        up += usize::from(wmean(v, w2[1], s, ind)? > wmean(v, w2[0], s, ind)?);
                    }
                }
                for &u in &winds {
                    for v2 in speeds_w.windows(2) {
                        ns += 1;
                        ups += usize::from(wmean(v2[1], u, s, ind)? > wmean(v2[0], u, s, ind)?);
                    }
                }
            }
        }
        let pgas = seis.axis("pga_g")?;
        let speeds_s = seis.axis("speed_mps")?;
        let (mut upp, mut np) = (0, 0);
        for s in ["rigid", "lrb"] {
            for ind in inds {
                for &v in &speeds_s {
                    for a2 in pgas.windows(2) {
                        let m = |a: f64| -> Result<f64> {
                            let r =
                                seis.cell(&[("speed_mps", v), ("pga_g", a)], &[("support", s)])?;
                            seis.stat(r, ind, "mean")
                        };
                        np += 1;
                        upp += usize::from(m(a2[1])? > m(a2[0])?);
                    }
                }
            }
        }
        for (name, u, n) in [
            ("mean wind", up, n),
            ("vehicle speed (wind grid)", ups, ns),
            ("PGA", upp, np),
        ] {
            checks.push(u as f64 >= 0.9 * n as f64);
            ev.push(format!("{name}: {u} of {n} steps increase"));
        }
        out.push(Finding {
            claim: "As vehicle speed, mean wind speed or ground-motion intensity increases, the (lateral) response increases (§5.2, §5.4; Conclusion 2)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "Cell means of the bridge and vehicle lateral accelerations, both supports, between neighbouring grid values (check: at least 90 % increase): {}.",
                ev.join("; ")
            ),
        });
    }

    // Safe fraction by one indicator (p95 < limit) over a grid, per support.
    let safe_frac = |r: &SweepResults, s: &str, ind: &str| -> Result<(f64, usize)> {
        let rows = r.rows(&r.cells, &[], &[("support", s)])?;
        let c = r.f64s(&r.cells, &format!("{ind}_p95"))?;
        let lim = r.limit(ind)?;
        let ok = rows.iter().filter(|&&i| c[i] < lim).count();
        Ok((ok as f64 / rows.len().max(1) as f64, rows.len()))
    };

    // 7. Sensitivity to the earthquake greater than to the wind.
    {
        let mut ev = Vec::new();
        let mut checks = Vec::new();
        for s in ["rigid", "lrb"] {
            let (fw, nw) = safe_frac(wind, s, "bridge_lat_acc_mps2")?;
            let (fs, ns) = safe_frac(seis, s, "bridge_lat_acc_mps2")?;
            checks.push(fs < fw);
            ev.push(format!(
                "{}: bridge lateral acceleration safe in {} % of the wind cells ({nw}, Ū 20–60 m/s) and {} % of the seismic cells ({ns}, PGA 0.05–0.35 g)",
                support_name(s),
                s3(100.0 * fw),
                s3(100.0 * fs)
            ));
            let r60 = wmean(20.0, u_hi, s, "bridge_lat_acc_mps2")?;
            let rq = {
                let a = seis.axis("pga_g")?[0];
                let r = seis.cell(&[("speed_mps", 20.0), ("pga_g", a)], &[("support", s)])?;
                seis.stat(r, "bridge_lat_acc_mps2", "mean")?
            };
            ev.push(format!(
                "{}: at 20 m/s the weakest earthquake ({} g + 20 m/s wind) gives {} m/s² against {} m/s² for the strongest wind ({u_hi} m/s)",
                support_name(s),
                seis.axis("pga_g")?[0],
                s3(rq),
                s3(r60)
            ));
        }
        out.push(Finding {
            claim: "The response is more sensitive to the seismic load than to the wind load: the seismic safety zones are smaller (§5.4; Conclusion 2)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!("Check: a smaller safe fraction under the earthquake. {}.", ev.join("; ")),
        });
    }

    // 8. Under the earthquake the bridge suffers more, under wind the vehicle.
    {
        let mut ev = Vec::new();
        let mut checks = Vec::new();
        for s in ["rigid", "lrb"] {
            let (sb, _) = safe_frac(seis, s, "bridge_lat_acc_mps2")?;
            let (sv, _) = safe_frac(seis, s, "vehicle_lat_acc_mps2")?;
            let (wb, _) = safe_frac(wind, s, "bridge_lat_acc_mps2")?;
            let (wv, _) = safe_frac(wind, s, "vehicle_lat_acc_mps2")?;
            checks.push(sb < sv);
            checks.push(wv < wb);
            ev.push(format!(
                "{}: seismic safe fraction bridge {} % vs vehicle {} %; wind bridge {} % vs vehicle {} %",
                support_name(s),
                s3(100.0 * sb),
                s3(100.0 * sv),
                s3(100.0 * wb),
                s3(100.0 * wv)
            ));
        }
        out.push(Finding {
            claim: "Under the earthquake the bridge's lateral-acceleration safety zone is smaller than the vehicle's (the bridge suffers more); under wind the opposite (the vehicle suffers more) (§5.4)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "Checks: seismic bridge < vehicle and wind vehicle < bridge, per support. {}.",
                ev.join("; ")
            ),
        });
    }

    // 9. LRB enlarges the safety zone.
    {
        let mut ev = Vec::new();
        let mut checks = Vec::new();
        for (name, r) in [("wind", wind), ("seismic", seis)] {
            for ind in ["bridge_lat_acc_mps2", "vehicle_lat_acc_mps2"] {
                let (fr, _) = safe_frac(r, "rigid", ind)?;
                let (fl, _) = safe_frac(r, "lrb", ind)?;
                checks.push(fl >= fr && (fl > fr || fl == 1.0));
                ev.push(format!(
                    "{name} by {ind}: rigid {} %, LRB {} %",
                    s3(100.0 * fr),
                    s3(100.0 * fl)
                ));
            }
            let safe = match r.cells.column("safe") {
                Some(ColumnData::Bool(b)) => b.clone(),
                _ => return Err(out_err("cells: column safe missing")),
            };
            let frac = |s: &str| -> Result<f64> {
                let rows = r.rows(&r.cells, &[], &[("support", s)])?;
                Ok(rows.iter().filter(|&&i| safe[i]).count() as f64 / rows.len().max(1) as f64)
            };
            let (fr, fl) = (frac("rigid")?, frac("lrb")?);
            checks.push(fl > fr);
            ev.push(format!(
                "{name} by all indicators: rigid {} %, LRB {} %",
                s3(100.0 * fr),
                s3(100.0 * fl)
            ));
        }
        out.push(Finding {
            claim: "LRB supports obviously enlarge the safety zone (§5.4; Conclusion 4)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "Safe fraction of the cells, LRB against rigid (check: LRB larger): {}.",
                ev.join("; ")
            ),
        });
    }

    // 10. Under wind (< 60 m/s) the LRB bridge allows 20 m/s; rigid 8 m/s.
    {
        let safe = match wind.cells.column("safe") {
            Some(ColumnData::Bool(b)) => b.clone(),
            _ => return Err(out_err("paper_wind cells: column safe missing")),
        };
        let mut ev = Vec::new();
        let mut lims = Vec::new();
        for s in ["rigid", "lrb"] {
            let mut worst: Option<f64> = Some(f64::INFINITY);
            let mut per = Vec::new();
            for &u in &winds {
                let mut pts = Vec::new();
                for &v in &speeds_w {
                    let r = wind.cell(
                        &[("speed_mps", v), ("wind_mps", u)],
                        &[("support", s), ("running", "double")],
                    )?;
                    pts.push((v, safe[r]));
                }
                let l = speed_limit(pts);
                per.push(format!("{u}: {}", opt_speed(l)));
                worst = match (worst, l) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    _ => None,
                };
            }
            lims.push(worst);
            ev.push(format!(
                "{} speed limit by Ū: {}",
                support_name(s),
                per.join(", ")
            ));
        }
        let checks = [
            lims[1] == Some(20.0),
            lims[0].is_some_and(|v| v >= 8.0),
            lims[1].unwrap_or(0.0) > lims[0].unwrap_or(0.0),
        ];
        out.push(Finding {
            claim: "Under wind up to 60 m/s without earthquake the vehicle may run at 8 m/s on rigid supports and at 20 m/s on LRB (§5.2, §5.3; Conclusion 4)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "vbcv wind-grid speed limits (all indicators; worst over Ū: rigid {}, LRB {}; checks: LRB 20, rigid ≥ 8, LRB above rigid): {}.",
                opt_speed(lims[0]),
                opt_speed(lims[1]),
                ev.join("; ")
            ),
        });
    }

    // 11. LRB increases the lateral deflection and wheel–rail displacement.
    {
        let mut ev = Vec::new();
        let mut checks = Vec::new();
        for ind in [
            "bridge_lat_deflection_m",
            "wheel_rail_vert_rel_disp_m",
            "wheel_rail_lat_rel_disp_m",
        ] {
            let m = |s: &str| -> Result<f64> {
                let rows = wind.rows(&wind.cells, &[], &[("support", s)])?;
                let c = wind.f64s(&wind.cells, &format!("{ind}_mean"))?;
                Ok(rows.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max))
            };
            let (r, l) = (m("rigid")?, m("lrb")?);
            checks.push(l > r);
            ev.push(format!("{ind} LRB/rigid {}", s3(l / r)));
        }
        if let (Some(a), Some(b)) = (
            statics
                .iter()
                .find(|d| d.support == "rigid" && d.wind_mps == u_hi),
            statics
                .iter()
                .find(|d| d.support == "lrb" && d.wind_mps == u_hi),
        ) {
            checks.push(b.lat_m > a.lat_m);
            ev.push(format!(
                "static z_s at {u_hi} m/s LRB/rigid {} (paper {})",
                s3(b.lat_m / a.lat_m),
                s3(14.2 / 9.78)
            ));
        }
        out.push(Finding {
            claim: "LRB increases the lateral deflection and the wheel–rail relative displacement (§5.3, Table 5)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "Peak cell means over the wind grid (check: LRB larger; paper Table 5: lateral deflection {}, vertical wheel–rail {}, lateral wheel–rail {}): {}.",
                s3(15.0 / 11.5),
                s3(22.8 / 15.5),
                s3(21.2 / 19.2),
                ev.join("; ")
            ),
        });
    }

    // 12. Vehicle vertical acceleration below lateral.
    {
        let mut checks = Vec::new();
        let mut ev = Vec::new();
        for s in ["rigid", "lrb"] {
            for sp in [4.0, 6.0, 8.0] {
                let (v, l) = (
                    get(sp, s, "vehicle_vert_acc_mps2"),
                    get(sp, s, "vehicle_lat_acc_mps2"),
                );
                checks.push(v < l);
                ev.push(format!(
                    "{} {sp} m/s {} < {}",
                    support_name(s),
                    s3(v),
                    s3(l)
                ));
            }
            let (mut below, mut n) = (0, 0);
            for &v in &speeds_w {
                for &u in &winds {
                    n += 1;
                    below += usize::from(
                        wmean(v, u, s, "vehicle_vert_acc_mps2")?
                            < wmean(v, u, s, "vehicle_lat_acc_mps2")?,
                    );
                }
            }
            checks.push(below == n);
            ev.push(format!(
                "{} wind grid: vertical below lateral in {below} of {n} cells",
                support_name(s)
            ));
        }
        out.push(Finding {
            claim: "The vehicle's vertical acceleration is less than its lateral acceleration (§4.2, Table 3)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!("Cell means, vertical against lateral: {}.", ev.join("; ")),
        });
    }

    // 13. Rigid bridge deflections comply with TB10002.1-99 under wind.
    {
        let mut checks = Vec::new();
        let mut ev = Vec::new();
        for ind in ["bridge_vert_deflection_m", "bridge_lat_deflection_m"] {
            let rows = wind.rows(&wind.cells, &[], &[("support", "rigid")])?;
            let c = wind.f64s(&wind.cells, &format!("{ind}_p95"))?;
            let m = rows.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max);
            let lim = wind.limit(ind)?;
            checks.push(m < lim);
            ev.push(format!(
                "{ind} peak p95 {} mm against {} mm",
                mm(m),
                mm(lim)
            ));
        }
        out.push(Finding {
            claim: "Under wind (≤ 60 m/s) the static and dynamic deflections of the rigid bridge comply with TB10002.1-99 (L/900, L/1800) (§5.2)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!("{}.", ev.join("; ")),
        });
    }

    // 14. §5.4 PGA thresholds: LRB thresholds above rigid, falling with speed.
    {
        let mut checks = Vec::new();
        let mut ev = Vec::new();
        let get_thr = |s: &str| {
            pga_thr
                .iter()
                .find(|t| t.0 == s)
                .map(|t| t.1.clone())
                .unwrap_or_default()
        };
        let (tr, tl) = (get_thr("rigid"), get_thr("lrb"));
        let val = |x: Option<f64>| x.unwrap_or(f64::INFINITY);
        let mut higher = 0;
        for (a, b) in tr.iter().zip(&tl) {
            higher += usize::from(val(b.1) > val(a.1));
        }
        checks.push(higher == tr.len());
        let falls = |t: &[(f64, Option<f64>)]| t.windows(2).all(|w| val(w[1].1) <= val(w[0].1));
        checks.push(falls(&tr) && falls(&tl));
        for (a, b) in tr.iter().zip(&tl) {
            let p = PAPER_PGA_THRESHOLDS
                .iter()
                .find(|p| p.0 == a.0)
                .map(|p| format!("{}/{}", p.1, p.2))
                .unwrap_or_else(|| "?".into());
            ev.push(format!(
                "{} m/s {}/{} (paper {p})",
                a.0,
                a.1.map(s3).unwrap_or_else(|| ">0.35".into()),
                b.1.map(s3).unwrap_or_else(|| ">0.35".into())
            ));
        }
        out.push(Finding {
            claim: "The PGA threshold of the bridge lateral acceleration falls with speed and is higher on LRB than on rigid supports (§5.4: 0.16/0.33 g at 4 m/s down to 0.05/0.05 g at 10–20 m/s)".into(),
            verdict: Verdict::from_checks(&checks),
            evidence: format!(
                "vbcv thresholds rigid/LRB, interpolated (checks: LRB higher at every speed; non-increasing with speed): {}; LRB higher at {higher} of {} speeds.",
                ev.join(", "),
                tr.len()
            ),
        });
    }
    Ok(out)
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

/// "Why the magnitudes differ", with the numbers computed.
fn why_section(
    w: &mut String,
    t3: &[Table3Row],
    statics: &std::result::Result<Vec<StaticDeflection>, String>,
    wind: &SweepResults,
    seis: &SweepResults,
) -> Result<()> {
    let avg = |ind: &str, f: &dyn Fn(&Table3Row) -> f64| {
        let r: Vec<f64> = t3.iter().filter(|r| r.indicator == ind).map(f).collect();
        r.iter().sum::<f64>() / r.len().max(1) as f64
    };
    let bv_paper = avg("bridge_vert_acc_mps2", &|r| r.paper_simulation);
    let bv_vbcv = avg("bridge_vert_acc_mps2", &|r| r.vbcv_mean);
    let _ = writeln!(
        w,
        "The paper gives the span (L = 32.4 m from its L/900 = 36 mm and L/1800 = 18 mm limits) \
         but not the truss sections, masses, bearing parameters, vehicle suspension or wind \
         coefficients. vbcv's default `act-truss` bridge is therefore **calibrated, not copied** \
         (`src/model/act_truss.rs`, README \"Calibration\"): two default container vehicles (one \
         per line, 109 t) parked at mid-span deflect it 10.09 mm (Table 4: y_s ≈ 10.1 mm), the \
         first lateral (sway) mode is at 2.00 Hz (El Centro's predominant period near the first \
         period, §5.4), the first vertical bending mode at 5.66 Hz; LRB supports drop the sway \
         mode to 1.00 Hz. No model number was tuned to this report. The differences follow from \
         that calibration:\n"
    );
    let _ = writeln!(
        w,
        "- **Bridge vertical acceleration (Table 3) is about {}× lower in vbcv** ({} m/s² mean \
         against the paper's simulated {} m/s², averaged over the six rows). The calibration fixes \
         the static stiffness (10.1 mm) and the first vertical frequency (5.66 Hz), with deck \
         plates and rails as distributed mass; the mid-span node's acceleration is then governed \
         by the first vertical modes driven by the moving load and by the irregularity band \
         (wavelengths 1–30 m: at 4–8 m/s only 0.13–8 Hz is excited). The paper's 1.32–1.65 m/s² \
         (simulation; model test 1.37–2.23) implies far more high-frequency content — local member, stringer \
         or rail vibration at the measuring point and wavelengths shorter than 1 m — which a \
         bridge calibrated to a global deflection and frequency does not have and vbcv does not \
         invent.",
        s3(bv_paper / bv_vbcv),
        s3(bv_vbcv),
        s3(bv_paper)
    );
    let vv_paper = avg("vehicle_vert_acc_mps2", &|r| r.paper_simulation);
    let vv_vbcv = avg("vehicle_vert_acc_mps2", &|r| r.vbcv_mean);
    let vl_paper = avg("vehicle_lat_acc_mps2", &|r| r.paper_simulation);
    let vl_vbcv = avg("vehicle_lat_acc_mps2", &|r| r.vbcv_mean);
    let bl_paper = avg("bridge_lat_acc_mps2", &|r| r.paper_simulation);
    let bl_vbcv = avg("bridge_lat_acc_mps2", &|r| r.vbcv_mean);
    let _ = writeln!(
        w,
        "- **Vehicle accelerations** (Table 3: vertical {} vs paper {}, lateral {} vs {} m/s²; \
         bridge lateral {} vs {}): the paper gives no vehicle data; vbcv's `container-vehicle` \
         preset (54.5 t, suspension stiffnesses and dampers documented in `src/model/vehicle.rs`) \
         is a reasonable container carrier, not the paper's. The car-body response is set by its \
         suspension frequencies and damping and by the hunting input (A_h ~ U(2.5, 12.5) mm, \
         Klingel wavelengths), so only the trends — not the magnitudes — are comparable.",
        s3(vv_vbcv),
        s3(vv_paper),
        s3(vl_vbcv),
        s3(vl_paper),
        s3(bl_vbcv),
        s3(bl_paper)
    );
    if let Ok(st) = statics {
        let f = |u: f64, s: &str| st.iter().find(|d| d.wind_mps == u && d.support == s);
        if let (Some(a), Some(b), Some(c)) = (f(20.0, "rigid"), f(60.0, "rigid"), f(60.0, "lrb")) {
            let _ = writeln!(
                w,
                "- **Static deflections (Table 4)**: y_s at 20 m/s is {} mm against the paper's \
                 10.1 mm *by construction* (the calibration target, plus the small wind lift). \
                 The lateral z_s ({} mm at 20 m/s, {} mm at 60 m/s; paper 4.14 and 9.78) depends on \
                 the drag area (truss depth × solidity ratio, drag coefficient and leeward \
                 shielding, container side area — vbcv's documented `WindParams` defaults) and on \
                 the lateral stiffness of the column braces, which the calibration fixed through \
                 the 2.00 Hz sway frequency, not through a lateral deflection. The mean wind load \
                 grows as Ū², so z_s grows by {}× from 20 to 60 m/s in vbcv; the paper's grows \
                 only {}×, which suggests a wind-independent part in the paper's \"static\" \
                 value (its definition is not given). On LRB the \
                 static z_s at 60 m/s is {} mm (paper 14.2): the bearings' K_eff (2.2 MN/m each) \
                 adds their drift to the truss deflection.",
                mm(a.vert_m),
                mm(a.lat_m),
                mm(b.lat_m),
                s3(b.lat_m / a.lat_m),
                s3(9.78 / 4.14),
                mm(c.lat_m)
            );
        }
    }
    // LRB lateral deflection in the seismic and wind grids.
    let gov_count = |r: &SweepResults, s: &str, ind: &str| -> Result<(usize, usize)> {
        let rows = r.rows(&r.cells, &[], &[("support", s)])?;
        let g = r.strs(&r.cells, "governing_indicator")?;
        let safe = match r.cells.column("safe") {
            Some(ColumnData::Bool(b)) => b.clone(),
            _ => return Err(out_err("cells: column safe missing")),
        };
        let unsafe_rows: Vec<usize> = rows.into_iter().filter(|&i| !safe[i]).collect();
        Ok((
            unsafe_rows.iter().filter(|&&i| g[i] == ind).count(),
            unsafe_rows.len(),
        ))
    };
    let lat_rel = {
        let rows = wind.rows(&wind.cells, &[], &[("support", "rigid")])?;
        let c = wind.f64s(&wind.cells, "wheel_rail_lat_rel_disp_m_mean")?;
        rows.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &i| {
                (a.min(c[i]), b.max(c[i]))
            })
    };
    let drift = statics.as_ref().ok().and_then(|st| {
        let f = |s: &str| {
            st.iter()
                .filter(|d| d.support == s)
                .max_by(|a, b| a.wind_mps.total_cmp(&b.wind_mps))
        };
        match (f("rigid"), f("lrb")) {
            (Some(r), Some(l)) => Some((l.lat_m - r.lat_m, (l.lat_m - r.lat_m) / l.lat_m)),
            _ => None,
        }
    });
    let (gs, ns) = gov_count(seis, "lrb", "bridge_lat_deflection_m")?;
    let (gw, nw) = gov_count(wind, "lrb", "bridge_lat_deflection_m")?;
    let lat_peak = |r: &SweepResults, s: &str| -> Result<f64> {
        let rows = r.rows(&r.cells, &[], &[("support", s)])?;
        let c = r.f64s(&r.cells, "bridge_lat_deflection_m_p95")?;
        Ok(rows.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max))
    };
    let _ = writeln!(
        w,
        "- **The LRB lateral deflection governs vbcv's LRB verdicts** ({gs} of {ns} unsafe LRB \
         cells in the seismic grid and {gw} of {nw} in the wind grid are governed by the bridge \
         lateral deflection; peak p95 {} mm seismic, {} mm wind, against L/1800 = 18 mm). This is \
         a modelling point, not a physical contradiction of the paper: vbcv's deflection \
         indicator is the mid-span displacement in the relative (moving-support) coordinates of \
         the uniform support excitation, i.e. **relative to the ground**, and so it includes the \
         column sway and the bearing drift (`src/solver/coupled.rs` records u = Φq at the \
         mid-span node; `src/response.rs` takes its maximum). On LRB supports the isolated \
         1.00 Hz mode puts most of the lateral motion into the bearings, which the paper's \
         L/1800 check (a truss-deflection limit) evidently does not count. An estimate of that \
         share from the static solve: under the 60 m/s mean wind the LRB z_s exceeds the rigid \
         one by {} mm, i.e. {} % of the LRB value comes from the bearings and the softer support. \
         A deflection measured relative to the truss ends would exclude it (not computed by the \
         committed sweeps); the \"acc.\" columns of the speed-limit table give the verdict by the \
         paper's Fig. 13–14 indicators instead.",
        mm(lat_peak(seis, "lrb")?),
        mm(lat_peak(wind, "lrb")?),
        drift.map(|d| mm(d.0)).unwrap_or_else(|| "—".into()),
        drift.map(|d| s3(100.0 * d.1)).unwrap_or_else(|| "—".into())
    );
    let _ = writeln!(
        w,
        "- **Wheel–rail relative displacements (Tables 4, 5)** do not grow with the wind in vbcv \
         (|Δ| cell means {}–{} mm over Ū 20–60 m/s, rigid) while the paper's grow from 5.94 to \
         19.2 mm. With the paper's kinematic contact (Eq. 3: wheel = rail + irregularity + \
         hunting, the `kinematic` contact that runs), vbcv's relative displacement *is* the \
         prescribed irregularity plus hunting (`src/solver/coupled.rs`), set by the irregularity \
         band (±4 mm) and A_h ~ U(2.5, 12.5) mm and independent of wind and support. The paper \
         evidently measured a different relative motion; for the same reason vbcv's LRB and \
         rigid wheel–rail values are equal.",
        mm(lat_rel.0),
        mm(lat_rel.1)
    );
    let _ = writeln!(
        w,
        "- **Seismic response**: the record (El Centro 1940, RSN6 component 180) is scaled to each \
         PGA and placed so that its strongest shaking meets the vehicles on the span; with the \
         sway mode at 2.00 Hz (rigid) the bridge sits near the record's predominant band, so the \
         rigid bridge's lateral acceleration grows almost in proportion to the PGA. The isolated \
         LRB bridge (1.00 Hz, ξ_eff 0.263) filters it, which is why vbcv's LRB acceleration \
         thresholds are well above the rigid ones, as in the paper.\n"
    );
    Ok(())
}
