//! The sweep engine: a grid planner over any case key with the named
//! shortcuts `speed`, `wind`, `pga`, `support` and `running`; a rayon pool
//! over cells × samples with per-sample seeds; rows streamed to Parquet in
//! batches (part files, so a killed sweep resumes where it stopped);
//! sharding; and the aggregation into cells, speed limits, safety zones and
//! a manifest.
//!
//! Every input is checked before the output folder is touched:
//! [`plan_sweep`] builds and validates every cell's case, [`prepare_sweep`]
//! sets up every structure and every cell's run (step, duration, records,
//! profiles). Only then does [`run_prepared`] lock the folder (see
//! [`crate::io::folder`]) and write the new result set, which replaces the
//! old one as a whole.

use crate::hash::Fnv1a;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::aggregate::{self, SafetyRule};
use crate::error::{Refusal, Result, VbcvError};
use crate::excitation::seeding::SampleKey;
use crate::input::{Case, RawFile, validate_case};
use crate::io::folder::{FolderLock, MANIFEST_NAME};
use crate::io::table::{
    ColumnData, ColumnKind, ParquetStreamWriter, Table, read_parquet, write_atomic, write_csv,
    write_parquet,
};
use crate::prepare::{PreparedBridge, prepare_bridge};
use crate::reduction::modal::ModalBasis;
use crate::run::{RunInputs, RunOptions, execute, setup_run_shared, structural_setup};
use crate::safety::{INDICATORS, LimitOverrides, Limits, N_INDICATORS};
use crate::solver::coupled::{BridgeModal, RunStatus};

/// Most values one axis may have.
pub const MAX_AXIS_VALUES: usize = 10_000;
/// Most cells a grid may have (every cell's case is held in memory).
pub const MAX_CELLS: usize = 100_000;
/// Most Monte Carlo samples per cell.
pub const MAX_SAMPLES_PER_CELL: u64 = 1_000_000;
/// Most samples a sweep may have in all (cells × samples): at the fastest
/// about 20 ms a sample, this is days of work on two cores.
pub const MAX_SAMPLES: u64 = 10_000_000;

/// Values of an axis: a list, or `{start, stop, step}` (stop included).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum AxisSpec {
    /// Explicit values.
    List(Vec<toml::Value>),
    /// A numeric range, stop included when it falls on the grid.
    Range {
        /// First value.
        start: f64,
        /// Last value.
        stop: f64,
        /// Step, > 0.
        step: f64,
    },
}

/// `[sweep]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSweep {
    /// Monte Carlo samples per cell [1]: a count, or `{min, max}` for
    /// adaptive sampling (docs/DESIGN.md §7, "Adaptive sampling").
    #[serde(default)]
    pub samples: SamplesSpec,
    /// `"grid"` (every cell) or `"speed-limit"` (a search for each
    /// group's highest safe speed, docs/DESIGN.md §7) ["grid"].
    #[serde(default)]
    pub mode: SweepMode,
    /// Base seed [1].
    #[serde(default = "one")]
    pub seed: u64,
    /// Vehicle speed (m/s) of every vehicle.
    pub speed: Option<AxisSpec>,
    /// Mean wind speed Ū(10) (m/s); 0 = calm.
    pub wind: Option<AxisSpec>,
    /// Peak ground acceleration (g); 0 = no earthquake.
    pub pga: Option<AxisSpec>,
    /// `"rigid"` / `"lrb"` (act-truss).
    pub support: Option<AxisSpec>,
    /// `"single"` (line-1 vehicles only) / `"double"` (both lines).
    pub running: Option<AxisSpec>,
    /// Any other case key, dotted from `case` (e.g. `"bridge.depth"`).
    #[serde(default)]
    pub axes: BTreeMap<String, AxisSpec>,
    /// How a cell is judged safe [p95 below every limit].
    #[serde(default)]
    pub rule: SafetyRule,
    /// Samples per Parquet part (and per checkpoint) [32].
    #[serde(default = "batch")]
    pub batch: usize,
    /// Indicator statistics plotted as safety zones [bridge and vehicle
    /// lateral acceleration p95].
    #[serde(default = "zones")]
    pub zone_indicators: Vec<String>,
    /// Confidence level of the intervals behind every verdict, in (0, 1)
    /// [0.95] (docs/DESIGN.md §7, "Confidence").
    #[serde(default = "confidence")]
    pub confidence: f64,
    /// The largest relative change of an indicator under the
    /// discretisation probe (cut-off doubled, dt halved) that the sweep
    /// accepts without a warning (docs/DESIGN.md §7.1) [0.02]; > 0.
    #[serde(default = "convergence_tolerance")]
    pub convergence_tolerance: f64,
    /// How many Monte Carlo samples (0, 1, …) of each probed cell the
    /// discretisation probe runs [1]; ≥ 1. One sample can pass settings
    /// another fails (docs/DESIGN.md §7.1).
    #[serde(default = "one_usize")]
    pub convergence_samples: usize,
}

fn one_usize() -> usize {
    1
}

fn confidence() -> f64 {
    crate::reliability::DEFAULT_CONFIDENCE
}

fn one() -> u64 {
    1
}
fn batch() -> usize {
    32
}
fn convergence_tolerance() -> f64 {
    crate::convergence::DEFAULT_TOLERANCE
}
fn zones() -> Vec<String> {
    vec!["bridge_lat_acc_mps2".into(), "vehicle_lat_acc_mps2".into()]
}

/// A grid file: `[sweep]`, `[limits]`, `[case]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGrid {
    sweep: RawSweep,
    #[serde(default)]
    limits: LimitOverrides,
    case: toml::Value,
}

/// A coordinate value of a cell.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Coord {
    /// A number.
    Num(f64),
    /// A name (or a non-numeric value as TOML text, e.g. `[1.0, 2.0]`).
    Text(String),
}

impl std::fmt::Display for Coord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Coord::Num(x) => write!(f, "{x}"),
            Coord::Text(s) => f.write_str(s),
        }
    }
}

/// One cell of the grid: coordinates and its validated case.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Index in the grid (cell-major order).
    pub index: u64,
    /// (axis name, value) in axis order.
    pub coords: Vec<(String, Coord)>,
    /// The case of this cell.
    pub case: Case,
}

impl Cell {
    /// The cell and its coordinates for messages, e.g.
    /// `cell 3 (speed = 10, support = lrb)`.
    pub fn describe(&self) -> String {
        describe_cell(self.index as usize, &self.coords)
    }
}

fn describe_cell(index: usize, coords: &[(String, Coord)]) -> String {
    if coords.is_empty() {
        return format!("cell {index}");
    }
    let c: Vec<String> = coords.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    format!("cell {index} ({})", c.join(", "))
}

/// A validated sweep.
#[derive(Clone, Debug)]
pub struct SweepPlan {
    /// Grid name (file stem).
    pub name: String,
    /// The grid file.
    pub file: PathBuf,
    /// Cells.
    pub cells: Vec<Cell>,
    /// Samples per cell: the fixed count, or with adaptive sampling the
    /// most a cell may draw (`sampling.max`).
    pub samples: u64,
    /// The sampling schedule (`min == max` for a fixed count).
    pub sampling: Sampling,
    /// Every cell, or the speed-limit search.
    pub mode: SweepMode,
    /// Base seed.
    pub seed: u64,
    /// Limit overrides.
    pub limits: LimitOverrides,
    /// Safety rule.
    pub rule: SafetyRule,
    /// Samples per part file.
    pub batch: usize,
    /// Zone indicators.
    pub zone_indicators: Vec<String>,
    /// FNV-1a hash of the grid's canonical JSON.
    pub grid_hash: u64,
    /// Confidence level of the verdicts' intervals, in (0, 1).
    pub confidence: f64,
    /// `[sweep] convergence_tolerance`: the discretisation probe warns
    /// above this relative change.
    pub convergence_tolerance: f64,
    /// `[sweep] convergence_samples`: samples 0 … n − 1 of each probed
    /// cell are probed.
    pub convergence_samples: usize,
}

/// A TOML value as the user wrote it (TOML text, not Rust debug text).
fn toml_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => format!("{f:?}"),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Datetime(d) => d.to_string(),
        toml::Value::Array(a) => format!(
            "[{}]",
            a.iter().map(toml_text).collect::<Vec<_>>().join(", ")
        ),
        toml::Value::Table(t) => format!(
            "{{{}}}",
            t.iter()
                .map(|(k, v)| format!("{k} = {}", toml_text(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn axis_values(name: &str, spec: &AxisSpec, file: &Path) -> Result<Vec<toml::Value>> {
    let key = format!("sweep.{name}");
    let values = match spec {
        AxisSpec::List(v) if v.is_empty() => {
            return Err(Refusal::new(key, "[]", "an axis needs at least one value").in_file(file));
        }
        AxisSpec::List(v) => {
            if v.len() > MAX_AXIS_VALUES {
                return Err(Refusal::new(
                    key,
                    format!("[… {} values]", v.len()),
                    format!("more than {MAX_AXIS_VALUES} values"),
                )
                .in_file(file));
            }
            v.clone()
        }
        AxisSpec::Range { start, stop, step } => {
            let text = format!("{{start = {start:?}, stop = {stop:?}, step = {step:?}}}");
            if !(*step > 0.0)
                || !step.is_finite()
                || !start.is_finite()
                || !stop.is_finite()
                || stop < start
            {
                return Err(Refusal::new(
                    key,
                    text,
                    "need finite start ≤ stop and a finite step > 0",
                )
                .in_file(file));
            }
            // Counted in floating point: a tiny step must not overflow the
            // integer count (it once wrapped to an empty axis).
            let n = ((stop - start) / step + 1e-9).floor() + 1.0;
            if !(n <= MAX_AXIS_VALUES as f64) {
                return Err(Refusal::new(
                    key,
                    text,
                    format!("gives {n:.3e} values, more than {MAX_AXIS_VALUES}"),
                )
                .in_file(file));
            }
            (0..n as usize)
                .map(|i| toml::Value::Float(start + i as f64 * step))
                .collect()
        }
    };
    // A value given twice would make two cells with the same coordinates,
    // which no table or plot can tell apart.
    let mut seen = BTreeSet::new();
    for v in &values {
        let k = match as_f64(v) {
            Some(x) => format!("n:{}", x + 0.0),
            None => format!("v:{}", toml_text(v)),
        };
        if !seen.insert(k) {
            return Err(Refusal::new(
                key,
                toml_text(v),
                "this value is given twice; every value of an axis must differ",
            )
            .in_file(file));
        }
    }
    Ok(values)
}

fn as_f64(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn table_mut<'a>(v: &'a mut toml::Value, key: &str) -> &'a mut toml::Table {
    let t = v.as_table_mut().expect("case is a table");
    let e = t
        .entry(key.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if !e.is_table() {
        *e = toml::Value::Table(toml::Table::new());
    }
    e.as_table_mut().expect("just made a table")
}

/// Tables that a zero `wind` or `pga` removes once every axis is applied
/// (removing them at once would let a later `wind.*` or `seismic.*` axis
/// recreate a partial table).
#[derive(Default)]
struct Removals {
    wind: bool,
    seismic: bool,
}

/// Apply one axis value to the case TOML.
fn apply(
    case: &mut toml::Value,
    axis: &str,
    value: &toml::Value,
    file: &Path,
    removals: &mut Removals,
) -> Result<Coord> {
    let num = |v: &toml::Value| {
        as_f64(v).ok_or_else(|| {
            Refusal::new(format!("sweep.{axis}"), toml_text(v), "expected a number").in_file(file)
        })
    };
    let text = |v: &toml::Value| {
        v.as_str().map(str::to_string).ok_or_else(|| {
            Refusal::new(format!("sweep.{axis}"), toml_text(v), "expected a string").in_file(file)
        })
    };
    match axis {
        "speed" => {
            let s = num(value)?;
            if let Some(vs) = case.get_mut("vehicles").and_then(|v| v.as_array_mut()) {
                for v in vs {
                    if let Some(t) = v.as_table_mut() {
                        t.insert("speed".into(), toml::Value::Float(s));
                    }
                }
            }
            Ok(Coord::Num(s))
        }
        "wind" => {
            let w = num(value)?;
            if w == 0.0 {
                removals.wind = true;
            } else {
                table_mut(case, "wind").insert("mean_speed".into(), toml::Value::Float(w));
            }
            Ok(Coord::Num(w))
        }
        "pga" => {
            let a = num(value)?;
            if a == 0.0 {
                removals.seismic = true;
            } else {
                if case.get("seismic").is_none() {
                    return Err(Refusal::new("sweep.pga", a, "the base case needs a [case.seismic] table (record, direction, onset) for a PGA axis").in_file(file));
                }
                table_mut(case, "seismic").insert("pga_g".into(), toml::Value::Float(a));
            }
            Ok(Coord::Num(a))
        }
        "support" => {
            let s = text(value)?;
            table_mut(case, "bridge").insert("support".into(), toml::Value::String(s.clone()));
            Ok(Coord::Text(s))
        }
        "running" => {
            let s = text(value)?;
            apply_running(case, &s, file)?;
            Ok(Coord::Text(s))
        }
        key => apply_key_path(case, key, value, file),
    }
}

/// The `running` axis: `"single"` keeps the line-1 vehicles, `"double"`
/// adds a line-2 copy of them unless the base case has line-2 vehicles.
fn apply_running(case: &mut toml::Value, s: &str, file: &Path) -> Result<()> {
    let vs = case
        .get_mut("vehicles")
        .and_then(|v| v.as_array_mut())
        .ok_or_else(|| {
            Refusal::new(
                "case.vehicles",
                "(none)",
                "a `running` axis needs vehicles in the base case",
            )
            .in_file(file)
        })?;
    let line = |v: &toml::Value| v.get("line").and_then(|l| l.as_integer()).unwrap_or(1);
    match s {
        "single" => {
            // "single" drops the line-2 vehicles; a vehicle on any
            // other line is an error of the base case, not
            // something to drop without a word.
            for (i, v) in vs.iter().enumerate() {
                let l = v.get("line").cloned();
                let ok = match &l {
                    None => true,
                    Some(toml::Value::Integer(n)) => *n == 1 || *n == 2,
                    Some(_) => true, // refused by the case validation
                };
                if !ok {
                    return Err(Refusal::new(
                        format!("case.vehicles[{i}].line"),
                        l.as_ref().map(toml_text).unwrap_or_default(),
                        "running = \"single\" keeps the line-1 vehicles and drops those on line 2; no line other than 1 or 2 exists",
                    )
                    .in_file(file));
                }
            }
            vs.retain(|v| line(v) == 1);
        }
        "double" => {
            if !vs.iter().any(|v| line(v) == 2) {
                let copies: Vec<toml::Value> = vs
                    .iter()
                    .filter(|v| line(v) == 1)
                    .map(|v| {
                        let mut c = v.clone();
                        if let Some(t) = c.as_table_mut() {
                            t.insert("line".into(), toml::Value::Integer(2));
                        }
                        c
                    })
                    .collect();
                vs.extend(copies);
            }
        }
        other => {
            return Err(
                Refusal::new("sweep.running", other, "expected \"single\" or \"double\"")
                    .in_file(file),
            );
        }
    }
    Ok(())
}

/// A `case.`-prefixed key path axis (e.g. `"vehicles.container_mass"`):
/// the value is set at the path, on every element where the path meets an
/// array; the coordinate is the number, or the value's text.
fn apply_key_path(
    case: &mut toml::Value,
    key: &str,
    value: &toml::Value,
    file: &Path,
) -> Result<Coord> {
    let path: Vec<&str> = key
        .strip_prefix("case.")
        .unwrap_or(key)
        .split('.')
        .collect();
    let bad = || {
        Refusal::new(
            format!("sweep.axes.\"{key}\""),
            toml_text(value),
            "the key path does not lead to a table in [case]",
        )
        .in_file(file)
    };
    let mut cur: &mut toml::Value = case;
    for p in &path[..path.len() - 1] {
        cur = match cur {
            toml::Value::Table(t) => t
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new())),
            toml::Value::Array(a) => {
                let i: usize = p.parse().map_err(|_| bad())?;
                a.get_mut(i).ok_or_else(bad)?
            }
            _ => return Err(bad()),
        };
    }
    let last = path[path.len() - 1];
    match cur {
        toml::Value::Table(t) => {
            t.insert(last.into(), value.clone());
        }
        toml::Value::Array(a) => {
            // A key applied to every element (e.g. "vehicles.container_mass").
            for e in a.iter_mut() {
                if let Some(t) = e.as_table_mut() {
                    t.insert(last.into(), value.clone());
                }
            }
        }
        _ => return Err(bad()),
    }
    Ok(as_f64(value).map(Coord::Num).unwrap_or_else(|| {
        Coord::Text(
            value
                .as_str()
                .map(str::to_string)
                .unwrap_or_else(|| toml_text(value)),
        )
    }))
}

/// Read and validate a grid: every cell's case is built and checked before
/// anything runs, and the grid's own settings (rule, limits, zones, counts)
/// are checked too, so that nothing is refused after the samples have run.
pub fn plan_sweep(path: &Path) -> Result<SweepPlan> {
    let text = std::fs::read_to_string(path).map_err(|source| VbcvError::Input {
        path: path.to_path_buf(),
        source,
    })?;
    let raw: RawGrid = toml::from_str(&text).map_err(|e| VbcvError::Toml {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let s = &raw.sweep;
    let sampling = check_sweep_settings(s, &raw.limits, path)?;
    let (axes, total) = grid_axes(s, &sampling, path)?;
    adaptive::validate_mode(s.mode, &axes, path)?;
    // Cartesian product, last axis fastest.
    let mut cells = Vec::with_capacity(total);
    for index in 0..total {
        cells.push(plan_cell(&raw, &axes, index, path)?);
    }
    let canonical = serde_json::to_string(&toml::Value::Table(
        toml::from_str::<toml::Table>(&text).map_err(|e| VbcvError::Toml {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?,
    ))
    .map_err(|e| VbcvError::Internal(format!("canonical grid: {e}")))?;
    Ok(SweepPlan {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into()),
        file: path.to_path_buf(),
        cells,
        samples: sampling.max,
        sampling,
        mode: s.mode,
        seed: s.seed,
        limits: raw.limits,
        rule: s.rule,
        batch: s.batch,
        zone_indicators: s.zone_indicators.clone(),
        grid_hash: Fnv1a::of(canonical.as_bytes()),
        confidence: s.confidence,
        convergence_tolerance: s.convergence_tolerance,
        convergence_samples: s.convergence_samples,
    })
}

/// The grid's own settings checked (sample counts, batch, tolerance, rule,
/// confidence, limits, zone indicators), so that nothing is refused after
/// the samples have run; returns the validated sampling.
fn check_sweep_settings(s: &RawSweep, limits: &LimitOverrides, path: &Path) -> Result<Sampling> {
    let sampling = s.samples.validate(path)?;
    if s.batch == 0 {
        return Err(Refusal::new("sweep.batch", 0, "at least 1").in_file(path));
    }
    if !(s.convergence_tolerance > 0.0 && s.convergence_tolerance.is_finite()) {
        return Err(Refusal::new(
            "sweep.convergence_tolerance",
            s.convergence_tolerance,
            "a relative change, > 0 and finite (e.g. 0.02 for 2 %)",
        )
        .in_file(path));
    }
    if s.convergence_samples == 0 {
        return Err(
            Refusal::new("sweep.convergence_samples", 0, "at least 1 sample to probe")
                .in_file(path),
        );
    }
    if let Err(aggregate::AggregateError::BadValue { detail, .. }) = s.rule.validate() {
        let fraction = match s.rule {
            SafetyRule::ExceedanceBelow { fraction } => fraction,
            _ => f64::NAN,
        };
        return Err(Refusal::new("sweep.rule.fraction", fraction, detail).in_file(path));
    }
    if aggregate::validate_confidence(s.confidence).is_err() {
        return Err(Refusal::new(
            "sweep.confidence",
            s.confidence,
            "a confidence level must lie strictly between 0 and 1 (e.g. 0.95)",
        )
        .in_file(path));
    }
    Limits::resolve(1.0, limits).map_err(|r| r.in_file(path))?;
    let mut zone_seen = BTreeSet::new();
    for z in &s.zone_indicators {
        if !INDICATORS.contains(&z.as_str()) {
            return Err(Refusal::new(
                "sweep.zone_indicators",
                z,
                format!("expected one of {}", INDICATORS.join(", ")),
            )
            .in_file(path));
        }
        if !zone_seen.insert(z) {
            return Err(Refusal::new("sweep.zone_indicators", z, "given twice").in_file(path));
        }
    }
    Ok(sampling)
}

/// One axis of a grid: its name and its values, in order.
type GridAxis = (String, Vec<toml::Value>);

/// The grid's axes (named ones first, then `[sweep.axes]`, in order) with
/// their values, and the number of cells, refused above [`MAX_CELLS`] cells
/// or [`MAX_SAMPLES`] samples.
fn grid_axes(s: &RawSweep, sampling: &Sampling, path: &Path) -> Result<(Vec<GridAxis>, usize)> {
    let mut axes: Vec<GridAxis> = Vec::new();
    for (name, spec) in [
        ("speed", &s.speed),
        ("wind", &s.wind),
        ("pga", &s.pga),
        ("support", &s.support),
        ("running", &s.running),
    ] {
        if let Some(spec) = spec {
            axes.push((name.to_string(), axis_values(name, spec, path)?));
        }
    }
    for (k, spec) in &s.axes {
        axes.push((
            k.clone(),
            axis_values(&format!("axes.\"{k}\""), spec, path)?,
        ));
    }
    // Checked products: five axes of 8192 values once wrapped to 0 cells.
    let total = axes
        .iter()
        .try_fold(1usize, |acc, a| acc.checked_mul(a.1.len()))
        .filter(|&n| n <= MAX_CELLS);
    let Some(total) = total else {
        let sizes: Vec<String> = axes
            .iter()
            .map(|(k, v)| format!("{k}: {}", v.len()))
            .collect();
        return Err(Refusal::new(
            "sweep",
            sizes.join(" × "),
            format!("more than {MAX_CELLS} cells"),
        )
        .in_file(path));
    };
    let samples_total = (total as u64).checked_mul(sampling.max);
    if samples_total.is_none_or(|n| n > MAX_SAMPLES) {
        return Err(Refusal::new(
            "sweep.samples",
            s.samples.text(),
            format!(
                "{total} cells × {} samples is more than {MAX_SAMPLES} samples in all",
                sampling.max
            ),
        )
        .in_file(path));
    }
    Ok((axes, total))
}

/// Cell `index` of the Cartesian product of `axes` (last axis fastest):
/// the base case with each axis value applied, then validated.
fn plan_cell(raw: &RawGrid, axes: &[GridAxis], index: usize, path: &Path) -> Result<Cell> {
    let mut rem = index;
    let mut picks = vec![0usize; axes.len()];
    for (a, axis) in axes.iter().enumerate().rev() {
        picks[a] = rem % axis.1.len();
        rem /= axis.1.len();
    }
    let mut case_value = raw.case.clone();
    let mut coords = Vec::new();
    let mut removals = Removals::default();
    for (a, axis) in axes.iter().enumerate() {
        coords.push((
            axis.0.clone(),
            apply(
                &mut case_value,
                &axis.0,
                &axis.1[picks[a]],
                path,
                &mut removals,
            )?,
        ));
    }
    if let Some(t) = case_value.as_table_mut() {
        if removals.wind {
            t.remove("wind");
        }
        if removals.seismic {
            t.remove("seismic");
        }
    }
    let mut wrapper = toml::Table::new();
    wrapper.insert("case".into(), case_value);
    let rf: RawFile = toml::Value::Table(wrapper)
        .try_into()
        .map_err(|e: toml::de::Error| VbcvError::Toml {
            file: path.to_path_buf(),
            message: format!("{}: {}", describe_cell(index, &coords), e.message()),
        })?;
    let in_cell = |e: VbcvError| match e {
        VbcvError::Invalid {
            file,
            key,
            value,
            reason,
        } => VbcvError::Invalid {
            file,
            key,
            value,
            reason: format!("{reason} (in {})", describe_cell(index, &coords)),
        },
        other => other,
    };
    let mut case = validate_case(rf.case, path).map_err(in_cell)?;
    if case.vehicles.is_empty() {
        return Err(in_cell(
            Refusal::new(
                "case.vehicles",
                "[]",
                "a sweep needs at least one vehicle: speed is the axis of every table and plot",
            )
            .in_file(path),
        ));
    }
    case.limits = raw.limits;
    Ok(Cell {
        index: index as u64,
        coords,
        case,
    })
}

pub use adaptive::{SamplesSpec, Sampling, SweepMode};

mod adaptive;

/// The span (m) of a case's bridge.
fn span_of(case: &Case) -> f64 {
    match &case.bridge {
        crate::input::BridgeSpec::Beam(b) => b.span,
        crate::input::BridgeSpec::ActTruss(a) => a.span,
        crate::input::BridgeSpec::Explicit(e) => e.span,
    }
}

/// The limits each cell is judged by: L/900 and L/1800 follow the cell's
/// own span (a `bridge.span` axis gives each cell its own), the rest are the
/// defaults or the grid's `[limits]`.
#[derive(Clone, Debug, PartialEq)]
pub struct CellLimits {
    /// Limits by cell index.
    pub by_cell: Vec<Limits>,
}

impl CellLimits {
    /// The limits of every cell of a plan.
    pub fn of_plan(plan: &SweepPlan) -> Result<Self> {
        let by_cell = plan
            .cells
            .iter()
            .map(|c| {
                Limits::resolve_with_bearings(
                    span_of(&c.case),
                    crate::run::bearing_capacity(&c.case),
                    &plan.limits,
                )
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(|r| r.in_file(&plan.file))?;
        Ok(Self { by_cell })
    }

    fn get(&self, cell: u64) -> Option<&Limits> {
        self.by_cell.get(cell as usize)
    }

    fn named(l: &Limits) -> Vec<(String, f64)> {
        INDICATORS
            .iter()
            .zip(l.values())
            .map(|(n, v)| (n.to_string(), v))
            .collect()
    }

    /// For the manifest: `limits` (cell 0's, every cell's when they agree)
    /// and, only when cells differ, `cell_limits`: groups of cells with
    /// their limits.
    fn manifest_entries(&self) -> (serde_json::Value, Option<serde_json::Value>) {
        let first = self.by_cell.first().copied();
        let limits = serde_json::to_value(first).unwrap_or_default();
        if self.by_cell.iter().all(|l| Some(*l) == first) {
            return (limits, None);
        }
        let mut groups: Vec<(Limits, Vec<usize>)> = Vec::new();
        for (c, l) in self.by_cell.iter().enumerate() {
            match groups.iter_mut().find(|(g, _)| g == l) {
                Some((_, cells)) => cells.push(c),
                None => groups.push((*l, vec![c])),
            }
        }
        let list: Vec<serde_json::Value> = groups
            .iter()
            .map(|(l, cells)| serde_json::json!({"cells": cells, "limits": l}))
            .collect();
        (limits, Some(serde_json::Value::Array(list)))
    }
}

/// How to run a sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Worker threads (None = all cores).
    pub threads: Option<usize>,
    /// This shard `(i, n)`: items with index mod n == i.
    pub shard: (usize, usize),
    /// Keep the finished parts of an earlier, interrupted run.
    pub resume: bool,
    /// Show a progress bar (only on a terminal).
    pub progress: bool,
}

/// What a finished sweep reports.
#[derive(Clone, Debug, Serialize)]
pub struct SweepOutcome {
    /// Samples run in this invocation.
    pub samples_run: usize,
    /// Samples found done from an earlier run.
    pub samples_resumed: usize,
    /// Samples with status other than ok.
    pub failed: usize,
    /// Wall time (s).
    pub wall_time_s: f64,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Notes for the user (a stale lock broken, an interrupted swap
    /// finished).
    pub notes: Vec<String>,
}

/// The samples schema (column names and kinds) of a plan.
fn schema(plan: &SweepPlan) -> Vec<(String, ColumnKind)> {
    let mut s = vec![
        ("cell".to_string(), ColumnKind::U64),
        ("sample".to_string(), ColumnKind::U64),
        ("seed".to_string(), ColumnKind::U64),
    ];
    for (name, kind) in [
        ("speed_mps", ColumnKind::F64),
        ("wind_mps", ColumnKind::F64),
        ("pga_g", ColumnKind::F64),
        ("support", ColumnKind::Str),
        ("running", ColumnKind::Str),
    ] {
        s.push((name.to_string(), kind));
    }
    if let Some(c) = plan.cells.first() {
        for (name, v) in &c.coords {
            if !["speed", "wind", "pga", "support", "running"].contains(&name.as_str()) {
                let kind = if matches!(v, Coord::Num(_)) {
                    ColumnKind::F64
                } else {
                    ColumnKind::Str
                };
                s.push((format!("axis_{}", name.replace('.', "_")), kind));
            }
        }
    }
    if has_record_column(plan) {
        s.push(("record".into(), ColumnKind::Str));
    }
    s.push(("status".into(), ColumnKind::Str));
    s.push(("reason".into(), ColumnKind::Str));
    for i in INDICATORS {
        s.push((i.to_string(), ColumnKind::F64));
    }
    for i in EXTRA_COLUMNS {
        s.push((i.to_string(), ColumnKind::F64));
    }
    s
}

/// Whether `samples.parquet` has the `record` column: when some cell draws
/// its ground motion per sample (a record list or a synthetic motion,
/// docs/DESIGN.md §10.1). A grid with one record everywhere names it in
/// its grid file and keeps the earlier schema, so its `results_hash` does
/// not move.
fn has_record_column(plan: &SweepPlan) -> bool {
    plan.cells.iter().any(|c| {
        c.case
            .seismic
            .as_ref()
            .is_some_and(|s| s.record.varies_per_sample())
    })
}

/// Response columns of `samples.parquet` after the indicators, not judged
/// (docs/DESIGN.md §10.1): the mid-span displacements relative to the
/// ground.
pub const EXTRA_COLUMNS: [&str; 2] = [
    "bridge_vert_displacement_abs_m",
    "bridge_lat_displacement_abs_m",
];

fn extra_values(e: &crate::response::Envelope) -> [f64; 2] {
    [
        e.bridge_vert_displacement_abs_m,
        e.bridge_lat_displacement_abs_m,
    ]
}

/// One sample's row values, in schema order (after the fixed columns).
struct Row {
    cell: u64,
    sample: u64,
    /// The ground motion's name ([`crate::sample::record_label`]).
    record: String,
    status: String,
    reason: String,
    values: [f64; N_INDICATORS],
    extra: [f64; EXTRA_COLUMNS.len()],
}

fn cell_coord_values(cell: &Cell) -> (f64, f64, f64, String, String, Vec<Coord>) {
    let case = &cell.case;
    let speed = case.vehicles.first().map(|v| v.speed).unwrap_or(f64::NAN);
    let wind = case.wind.map(|w| w.mean_speed).unwrap_or(0.0);
    let pga = case.seismic.as_ref().map(|s| s.pga_g).unwrap_or(0.0);
    let support = match &case.bridge {
        crate::input::BridgeSpec::ActTruss(p) => p.support.name().to_string(),
        _ => "rigid".to_string(),
    };
    let running = if case.vehicles.iter().any(|v| v.line == 2) {
        "double"
    } else {
        "single"
    }
    .to_string();
    let extra = cell
        .coords
        .iter()
        .filter(|(n, _)| !["speed", "wind", "pga", "support", "running"].contains(&n.as_str()))
        .map(|(_, v)| v.clone())
        .collect();
    (speed, wind, pga, support, running, extra)
}

fn rows_to_table(plan: &SweepPlan, rows: &[Row]) -> Result<Table> {
    let sch = schema(plan);
    let with_record = has_record_column(plan);
    let mut cols: Vec<ColumnData> = sch
        .iter()
        .map(|(_, k)| match k {
            ColumnKind::F64 => ColumnData::F64(Vec::new()),
            ColumnKind::U64 => ColumnData::U64(Vec::new()),
            ColumnKind::I64 => ColumnData::I64(Vec::new()),
            ColumnKind::Bool => ColumnData::Bool(Vec::new()),
            ColumnKind::Str => ColumnData::Str(Vec::new()),
        })
        .collect();
    for r in rows {
        let cell = &plan.cells[r.cell as usize];
        let (speed, wind, pga, support, running, extra) = cell_coord_values(cell);
        let mut vals: Vec<Coord> = vec![
            Coord::Num(speed),
            Coord::Num(wind),
            Coord::Num(pga),
            Coord::Text(support),
            Coord::Text(running),
        ];
        vals.extend(extra);
        if with_record {
            vals.push(Coord::Text(r.record.clone()));
        }
        vals.push(Coord::Text(r.status.clone()));
        vals.push(Coord::Text(r.reason.clone()));
        vals.extend(r.values.iter().map(|v| Coord::Num(*v)));
        vals.extend(r.extra.iter().map(|v| Coord::Num(*v)));
        let mut it = cols.iter_mut();
        for v in [r.cell, r.sample, plan.seed] {
            if let Some(ColumnData::U64(c)) = it.next() {
                c.push(v);
            }
        }
        for (col, v) in it.zip(vals) {
            match (col, v) {
                (ColumnData::F64(c), Coord::Num(x)) => c.push(x),
                (ColumnData::Str(c), Coord::Text(x)) => c.push(x),
                (ColumnData::Str(c), Coord::Num(x)) => c.push(x.to_string()),
                (ColumnData::F64(c), Coord::Text(_)) => c.push(f64::NAN),
                _ => {}
            }
        }
    }
    let mut t = Table::new();
    for ((name, _), col) in sch.into_iter().zip(cols) {
        t.push(name, col)
            .map_err(|e| VbcvError::Internal(format!("samples table: {e}")))?;
    }
    Ok(t)
}

/// How many samples of a cell run in lockstep, sharing each step's
/// position-only work (`run::execute_lockstep`). Larger groups share more
/// but hold more states in the cache at once; results do not depend on it.
pub const LOCKSTEP_SAMPLES: usize = 20;

/// Run samples of a cell, in lockstep; failures become rows with their
/// status. Each row is the one its sample would give alone.
fn run_samples(
    cell: &Cell,
    structure: &Structure,
    wind: &crate::excitation::wind::WindSpectrumCache,
    seed: u64,
    samples: &[u64],
) -> Vec<Row> {
    let (bridge, basis, modal) = structure;
    let key = |sample: u64| SampleKey {
        base_seed: seed,
        cell: cell.index,
        sample,
    };
    let setup = match setup_run_shared(&cell.case, bridge, basis.clone(), modal.clone()) {
        Ok(s) => s,
        Err(e) => {
            let e = e.to_string();
            return samples
                .iter()
                .map(|&s| sample_row(cell, &key(s), Err(e.clone())))
                .collect();
        }
    };
    // Each sample's inputs, or the error that stops it.
    let mut ready = Vec::with_capacity(samples.len());
    let drawn: Vec<Option<String>> = samples
        .iter()
        .map(
            |&s| match RunInputs::draw_cached(&cell.case, bridge, &setup, key(s), wind) {
                Ok(i) => {
                    ready.push(i);
                    None
                }
                Err(e) => Some(e.to_string()),
            },
        )
        .collect();
    let mut ran = match crate::run::execute_lockstep(&cell.case, bridge, &setup, &ready) {
        Ok(r) => r.into_iter().map(Ok).collect::<Vec<_>>(),
        Err(e) => vec![Err(e.to_string()); ready.len()],
    }
    .into_iter();
    samples
        .iter()
        .zip(drawn)
        .map(|(&s, d)| {
            let result = match d {
                None => ran.next().expect("a result per drawn sample"),
                Some(e) => Err(e),
            };
            sample_row(cell, &key(s), result)
        })
        .collect()
}

/// The row of one sample's run (or of the error that stopped it).
fn sample_row(
    cell: &Cell,
    key: &SampleKey,
    result: std::result::Result<crate::run::RunResult, String>,
) -> Row {
    let nan = [f64::NAN; N_INDICATORS];
    let record = crate::sample::record_label(&cell.case, key);
    let sample = key.sample;
    match result {
        Ok(r) => match &r.status {
            RunStatus::Ok => Row {
                cell: cell.index,
                sample,
                record,
                status: "ok".into(),
                reason: String::new(),
                values: r.envelope.values(),
                extra: extra_values(&r.envelope),
            },
            RunStatus::Diverged { t, reason } => Row {
                cell: cell.index,
                sample,
                record,
                status: "diverged".into(),
                reason: format!("at t = {t:.4} s: {reason}"),
                values: nan,
                extra: [f64::NAN; EXTRA_COLUMNS.len()],
            },
        },
        Err(reason) => Row {
            cell: cell.index,
            sample,
            record,
            status: "error".into(),
            reason,
            values: nan,
            extra: [f64::NAN; EXTRA_COLUMNS.len()],
        },
    }
}

fn structure_key(case: &Case) -> String {
    // Everything `run::structural_setup` reads: the modal reduction and
    // its deck-acceleration band (the band's modes and filter).
    serde_json::to_string(&(
        &case.bridge,
        case.solver.modes,
        case.solver.max_frequency_hz,
        case.solver.deck_acceleration_band_hz,
    ))
    .unwrap_or_default()
}

fn part_path(dir: &Path, b: usize) -> PathBuf {
    dir.join(".parts").join(format!("part-{b:06}.parquet"))
}

/// A structure (bridge model and its modal reduction), shared by every cell
/// that uses it.
type Structure = (Arc<PreparedBridge>, Arc<ModalBasis>, Arc<BridgeModal>);

/// A plan with everything set up that a sample needs besides its draws:
/// one modal reduction per distinct structure, and every cell's run
/// checked (step against the highest mode, duration, vehicles on the
/// bridge, ground-motion records and track profiles readable).
pub struct PreparedSweep {
    structures: BTreeMap<String, Structure>,
    /// Warnings (e.g. a coarse step), each once, naming the cells.
    pub warnings: Vec<String>,
    /// Time steps of each cell's run (for the estimate).
    pub cell_steps: Vec<usize>,
    /// Number of distinct structures (modal reductions).
    pub structures_count: usize,
    /// Wall time of the set-up (s).
    pub setup_time_s: f64,
    /// The discretisation probe of sample 0 of each probed cell
    /// ([`convergence_probe`]), with its wall time (s).
    pub convergence: (Vec<crate::convergence::ConvergenceReport>, f64),
}

impl std::fmt::Debug for PreparedSweep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PreparedSweep")
            .field("structures", &self.structures_count)
            .field("warnings", &self.warnings)
            .finish_non_exhaustive()
    }
}

/// A model error of a cell (an eigensolver failure, a mechanism) as an
/// input error that names the grid file and the cell's structural keys.
fn model_error(plan: &SweepPlan, cell: &Cell, e: VbcvError) -> VbcvError {
    match e {
        VbcvError::Invalid {
            file,
            key,
            value,
            reason,
        } => {
            let file = if file.as_os_str() == "<model>" || file.as_os_str() == "<input>" {
                plan.file.clone()
            } else {
                file
            };
            VbcvError::Invalid {
                file,
                key,
                value,
                reason: format!("{reason} (in {})", cell.describe()),
            }
        }
        e @ (VbcvError::Eigen { .. }
        | VbcvError::Singular { .. }
        | VbcvError::TooManyModes { .. }) => {
            let structural: Vec<&(String, Coord)> = cell
                .coords
                .iter()
                .filter(|(k, _)| {
                    k == "support" || k.starts_with("bridge.") || k.starts_with("solver.")
                })
                .collect();
            let (key, value) = if structural.is_empty() {
                (
                    "case.bridge".to_string(),
                    "(the base case's bridge)".to_string(),
                )
            } else {
                (
                    structural
                        .iter()
                        .map(|(k, _)| {
                            if k == "support" {
                                "sweep.support".to_string()
                            } else {
                                format!("sweep.axes.\"{k}\"")
                            }
                        })
                        .collect::<Vec<_>>()
                        .join(", "),
                    structural
                        .iter()
                        .map(|(_, v)| v.to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                )
            };
            VbcvError::Invalid {
                file: plan.file.clone(),
                key,
                value,
                reason: format!("the bridge of {} cannot be analysed: {e}", cell.describe()),
            }
        }
        other => other,
    }
}

/// Reads and scales every record a cell's samples may draw (each distinct
/// (file, PGA) once over the plan), so that an unreadable record in any
/// cell or list entry is refused before the first sample (docs/DESIGN.md
/// §4.4); the error names the file, the entry and the cell.
fn check_records(
    plan: &SweepPlan,
    cell: &Cell,
    s: &crate::input::SeismicSpec,
    seen: &mut BTreeSet<(String, u64)>,
) -> Result<()> {
    let list = matches!(s.record, crate::input::RecordSpec::List(_));
    for (i, entry) in s.record.entries().iter().enumerate() {
        if entry == crate::input::SYNTHETIC || !seen.insert((entry.clone(), s.pga_g.to_bits())) {
            continue;
        }
        crate::sample::read_record(Path::new(entry))
            .and_then(|m| m.scaled_to_pga(s.pga_g))
            .map_err(|e| VbcvError::Invalid {
                file: plan.file.clone(),
                key: if list {
                    format!("case.seismic.record[{i}]")
                } else {
                    "case.seismic.record".into()
                },
                value: entry.clone(),
                reason: format!("{e} (with pga_g = {}, in {})", s.pga_g, cell.describe()),
            })?;
    }
    Ok(())
}

/// [`prepare_sweep`] on a pool of `threads` threads (None: all cores), as
/// the sweep itself runs, so that `--threads 1` also probes on one thread.
pub fn prepare_sweep_on(plan: &SweepPlan, threads: Option<usize>) -> Result<PreparedSweep> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| VbcvError::Internal(format!("thread pool: {e}")))?
        .install(|| prepare_sweep(plan))
}

/// Set up a plan: every distinct structure's modal reduction, and every
/// cell's run checked, so that no input is refused after the first sample
/// (a refusal in any cell is the same as in cell 0). Nothing is written.
/// The discretisation probe runs on the current rayon pool.
pub fn prepare_sweep(plan: &SweepPlan) -> Result<PreparedSweep> {
    use crate::sample::ExcitationGeometry;
    let t0 = std::time::Instant::now();
    let mut structures: BTreeMap<String, Structure> = BTreeMap::new();
    let mut warnings: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    let mut records: BTreeSet<(String, u64)> = BTreeSet::new();
    let mut profiles: BTreeSet<PathBuf> = BTreeSet::new();
    let mut cell_steps = Vec::with_capacity(plan.cells.len());
    for cell in &plan.cells {
        let case = &cell.case;
        let key = structure_key(case);
        if !structures.contains_key(&key) {
            let bridge = prepare_bridge(&case.bridge).map_err(|e| model_error(plan, cell, e))?;
            let (basis, modal) = structural_setup(case, &bridge, RunOptions::default())
                .map_err(|e| model_error(plan, cell, e))?;
            structures.insert(key.clone(), (Arc::new(bridge), basis, modal));
        }
        let (bridge, basis, modal) = &structures[&key];
        let setup = setup_run_shared(case, bridge, basis.clone(), modal.clone())
            .map_err(|e| model_error(plan, cell, e))?;
        for w in &setup.warnings {
            warnings.entry(w.clone()).or_default().push(cell.index);
        }
        cell_steps.push(setup.steps);
        ExcitationGeometry::from_case(case).map_err(|e| model_error(plan, cell, e))?;
        // Files read by every sample: read each once now.
        if let Some(s) = &case.seismic {
            check_records(plan, cell, s, &mut records)?;
        }
        if let Some(t) = &case.track
            && let Some(p) = &t.profile_csv
            && profiles.insert(p.clone())
        {
            crate::excitation::track::read_profile_csv(p).map_err(|e| VbcvError::Invalid {
                file: plan.file.clone(),
                key: "case.track.profile_csv".into(),
                value: p.display().to_string(),
                reason: format!("{e} (in {})", cell.describe()),
            })?;
        }
    }
    let warnings = warnings
        .into_iter()
        .map(|(w, cells)| {
            if cells.len() == plan.cells.len() {
                format!("{w} (every cell)")
            } else {
                let shown: Vec<String> = cells.iter().take(8).map(|c| c.to_string()).collect();
                format!(
                    "{w} (cell{} {}{})",
                    if cells.len() == 1 { "" } else { "s" },
                    shown.join(", "),
                    if cells.len() > 8 { ", …" } else { "" }
                )
            }
        })
        .collect();
    let mut prepared = PreparedSweep {
        structures_count: structures.len(),
        structures,
        warnings,
        cell_steps,
        setup_time_s: t0.elapsed().as_secs_f64(),
        convergence: (Vec::new(), 0.0),
    };
    let t1 = std::time::Instant::now();
    let mut probes = Vec::new();
    for sample in 0..plan.convergence_samples as u64 {
        probes.extend(convergence_probe(plan, &prepared, sample)?);
    }
    for r in &probes {
        if let Some(w) = convergence_warning(plan, r) {
            prepared.warnings.push(w);
        }
    }
    prepared.convergence = (probes, t1.elapsed().as_secs_f64());
    Ok(prepared)
}

/// The discretisation probe of a sweep (docs/DESIGN.md §7.1): sample
/// `sample` of each cell [`crate::convergence::probe_cells`] picks (per
/// distinct bridge, cut-off, dt and contact, the most demanding cell), run
/// at its settings on the sweep's shared modal reduction, with the cut-off
/// doubled and with dt halved.
pub fn convergence_probe(
    plan: &SweepPlan,
    prepared: &PreparedSweep,
    sample: u64,
) -> Result<Vec<crate::convergence::ConvergenceReport>> {
    let cases: Vec<&Case> = plan.cells.iter().map(|c| &c.case).collect();
    crate::convergence::probe_cells(&cases)
        .into_par_iter()
        .map(|i| {
            let cell = &plan.cells[i];
            let (bridge, basis, modal) = &prepared.structures[&structure_key(&cell.case)];
            let key = SampleKey {
                base_seed: plan.seed,
                cell: cell.index,
                sample,
            };
            crate::convergence::probe_case(
                &cell.case,
                bridge,
                Some((basis.clone(), modal.clone())),
                key,
            )
            .map_err(|e| model_error(plan, cell, e))
        })
        .collect()
}

/// The warning for a probe whose changes exceed the plan's
/// `convergence_tolerance`, None when it is within.
pub fn convergence_warning(
    plan: &SweepPlan,
    r: &crate::convergence::ConvergenceReport,
) -> Option<String> {
    let tol = plan.convergence_tolerance;
    let ex = r.exceedances(tol);
    let cell = plan.cells.iter().find(|c| c.index == r.cell)?;
    (!ex.is_empty()).then(|| {
        format!(
            "discretisation not converged to {} % in {}, sample {}: {}; refine case.solver.max_frequency_hz or dt (vbcv converge {})",
            100.0 * tol,
            cell.describe(),
            r.sample,
            ex.join("; "),
            plan.file.display()
        )
    })
}

/// Time (s) one sample of the plan's first cell takes, excitation
/// generation included: the unit of the run-time estimate. Errors are
/// input errors (nothing is written).
pub fn probe_sample(plan: &SweepPlan, prepared: &PreparedSweep) -> Result<f64> {
    let Some(cell) = plan.cells.first() else {
        return Ok(0.0);
    };
    let (bridge, basis, modal) = &prepared.structures[&structure_key(&cell.case)];
    let t0 = std::time::Instant::now();
    let setup = setup_run_shared(&cell.case, bridge, basis.clone(), modal.clone())?;
    let key = SampleKey {
        base_seed: plan.seed,
        cell: cell.index,
        sample: 0,
    };
    let inputs = RunInputs::draw(&cell.case, bridge, &setup, key)?;
    execute(&cell.case, bridge, &setup, &inputs, false)?;
    Ok(t0.elapsed().as_secs_f64())
}

/// Number of items (samples) of shard `(si, sn)` among `total`.
fn shard_len(total: u64, (si, sn): (usize, usize)) -> u64 {
    let (si, sn) = (si as u64, sn as u64);
    if total > si {
        (total - si - 1) / sn + 1
    } else {
        0
    }
}

/// The run-time estimate (s) of shard `shard` on `threads` threads: the
/// probe's time scaled by each cell's step count (a slower speed is a
/// longer run), over the shard's samples.
pub fn estimate_seconds(
    plan: &SweepPlan,
    prepared: &PreparedSweep,
    probe_s: f64,
    threads: usize,
    shard: (usize, usize),
) -> f64 {
    let total = plan.cells.len() as u64 * plan.samples;
    if total == 0 || prepared.cell_steps.is_empty() {
        return 0.0;
    }
    let s0 = prepared.cell_steps[0].max(1) as f64;
    let mean_steps = prepared.cell_steps.iter().map(|&s| s as f64).sum::<f64>()
        / prepared.cell_steps.len() as f64;
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let par = threads.clamp(1, cores) as f64;
    probe_s * (mean_steps / s0) * shard_len(total, shard) as f64 / par
}

/// Run (this shard of) a sweep into `opts.out`: [`prepare_sweep`], then
/// [`run_prepared`].
pub fn run_sweep(plan: &SweepPlan, opts: &SweepOptions) -> Result<SweepOutcome> {
    check_options(plan, opts)?;
    let prepared = prepare_sweep_on(plan, opts.threads)?;
    run_prepared(plan, &prepared, opts)
}

fn check_options(plan: &SweepPlan, opts: &SweepOptions) -> Result<()> {
    let (si, sn) = opts.shard;
    if sn == 0 || si >= sn {
        return Err(VbcvError::Invalid {
            file: plan.file.clone(),
            key: "--shard".into(),
            value: format!("{si}/{sn}"),
            reason: "expected i/n with 0 ≤ i < n".into(),
        });
    }
    if opts.threads == Some(0) {
        return Err(VbcvError::Invalid {
            file: plan.file.clone(),
            key: "--threads".into(),
            value: "0".into(),
            reason: "at least one thread (leave it out for all cores)".into(),
        });
    }
    Ok(())
}

/// The manifest as written by vbcv, read typed: a missing or corrupt
/// field is refused rather than replaced by a default.
#[derive(Clone, Debug, Deserialize)]
struct ManifestIn {
    grid: String,
    grid_hash: String,
    engine: String,
    cells: u64,
    samples_per_cell: u64,
    shard: String,
    rule: SafetyRule,
    limits: serde_json::Value,
    #[serde(default)]
    cell_limits: Option<Vec<CellLimitGroup>>,
    zone_indicators: Vec<String>,
    /// Absent in manifests written before verdicts had a confidence.
    #[serde(default = "confidence")]
    confidence: f64,
    #[serde(default)]
    batch: Option<usize>,
    #[serde(default)]
    threads: Option<usize>,
    #[serde(default)]
    samples_run: Option<u64>,
    #[serde(default)]
    samples_resumed: Option<u64>,
    #[serde(default)]
    wall_time_s: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
struct CellLimitGroup {
    cells: Vec<u64>,
    limits: serde_json::Value,
}

/// Read a folder's manifest: missing → [`VbcvError::Input`], not JSON or
/// not a vbcv manifest → [`VbcvError::BadFile`] naming the field.
fn read_manifest(dir: &Path) -> Result<(serde_json::Value, ManifestIn)> {
    let mp = dir.join(MANIFEST_NAME);
    let text = std::fs::read_to_string(&mp).map_err(|source| VbcvError::Input {
        path: mp.clone(),
        source,
    })?;
    let raw: serde_json::Value = serde_json::from_str(&text).map_err(|e| VbcvError::BadFile {
        path: mp.clone(),
        detail: format!("not JSON: {e}"),
    })?;
    let m: ManifestIn = serde_json::from_value(raw.clone()).map_err(|e| VbcvError::BadFile {
        path: mp.clone(),
        detail: format!("not a vbcv sweep manifest: {e}"),
    })?;
    for z in &m.zone_indicators {
        if !INDICATORS.contains(&z.as_str()) {
            return Err(VbcvError::Invalid {
                file: mp.clone(),
                key: "zone_indicators".into(),
                value: z.clone(),
                reason: format!("expected one of {}", INDICATORS.join(", ")),
            });
        }
    }
    if let Err(aggregate::AggregateError::BadValue { detail, .. }) =
        aggregate::validate_confidence(m.confidence)
    {
        return Err(VbcvError::Invalid {
            file: mp.clone(),
            key: "confidence".into(),
            value: m.confidence.to_string(),
            reason: detail,
        });
    }
    if let Err(aggregate::AggregateError::BadValue { detail, .. }) = m.rule.validate() {
        return Err(VbcvError::Invalid {
            file: mp.clone(),
            key: "rule".into(),
            value: raw["rule"].to_string(),
            reason: detail,
        });
    }
    Ok((raw, m))
}

fn limits_from_json(l: &serde_json::Value, path: &Path, at: &str) -> Result<Limits> {
    let get = |k: &str| {
        l[k].as_f64()
            .filter(|x| *x > 0.0 && x.is_finite())
            .ok_or_else(|| VbcvError::Invalid {
                file: path.to_path_buf(),
                key: format!("{at}.{k}"),
                value: l
                    .get(k)
                    .map(|v| v.to_string())
                    .unwrap_or("(missing)".into()),
                reason: "a limit must be a positive, finite number".into(),
            })
    };
    Ok(Limits {
        bridge_vert_deflection_m: get("bridge_vert_deflection_m")?,
        bridge_lat_deflection_m: get("bridge_lat_deflection_m")?,
        bridge_vert_acc_mps2: get("bridge_vert_acc_mps2")?,
        bridge_lat_acc_mps2: get("bridge_lat_acc_mps2")?,
        bearing_disp_m: get("bearing_disp_m")?,
        vehicle_vert_acc_mps2: get("vehicle_vert_acc_mps2")?,
        vehicle_lat_acc_mps2: get("vehicle_lat_acc_mps2")?,
        wheel_rail_vert_rel_disp_m: get("wheel_rail_vert_rel_disp_m")?,
        wheel_rail_lat_rel_disp_m: get("wheel_rail_lat_rel_disp_m")?,
        derailment_coefficient: get("derailment_coefficient")?,
        wheel_load_reduction: get("wheel_load_reduction")?,
        // Fixed: set by the two wheel–rail displacement limits.
        geometric_derailment_utilisation: crate::safety::GEOMETRIC_DERAILMENT_LIMIT,
    })
}

/// The cell limits a manifest records (`limits`, and `cell_limits` where
/// cells differ).
fn limits_from_manifest(m: &ManifestIn, dir: &Path) -> Result<CellLimits> {
    let mp = dir.join(MANIFEST_NAME);
    let base = limits_from_json(&m.limits, &mp, "limits")?;
    let mut by_cell = vec![base; m.cells as usize];
    for (g, group) in m.cell_limits.iter().flatten().enumerate() {
        let l = limits_from_json(&group.limits, &mp, &format!("cell_limits[{g}].limits"))?;
        for &c in &group.cells {
            let slot = by_cell
                .get_mut(c as usize)
                .ok_or_else(|| VbcvError::Invalid {
                    file: mp.clone(),
                    key: format!("cell_limits[{g}].cells"),
                    value: c.to_string(),
                    reason: format!("the grid has {} cells", m.cells),
                })?;
            *slot = l;
        }
    }
    Ok(CellLimits { by_cell })
}

/// From the samples table, into `out`: cells.parquet, speed_limits.md/.csv
/// and the safety-zone SVGs (one per slice; a slice that cannot be drawn is
/// a note, never an error). Returns the file names written. An aggregation
/// failure is blamed on `samples_file` when the table was read from one
/// (`report`, `merge`: exit 2), else it is an internal error (the planner
/// has checked everything it depends on).
#[allow(clippy::too_many_arguments)]
pub fn write_report(
    limits: &CellLimits,
    rule: SafetyRule,
    confidence: f64,
    zone_indicators: &[String],
    samples: &Table,
    out: &Path,
    name: &str,
    samples_file: Option<&Path>,
) -> Result<Vec<String>> {
    let ag = |e: aggregate::AggregateError| match samples_file {
        Some(p) => VbcvError::BadFile {
            path: p.to_path_buf(),
            detail: format!("cannot aggregate: {e}"),
        },
        None => VbcvError::Internal(format!("aggregate: {e}")),
    };
    let missing = std::cell::Cell::new(None);
    let limits_of = |c: u64| match limits.get(c) {
        Some(l) => CellLimits::named(l),
        None => {
            missing.set(Some(c));
            Vec::new()
        }
    };
    let cells =
        aggregate::aggregate_cells_at(samples, &limits_of, rule, confidence).map_err(|e| {
            match missing.get() {
                Some(c) => ag(aggregate::AggregateError::BadValue {
                    column: "cell".into(),
                    detail: format!(
                        "cell {c} is beyond the grid's {} cells",
                        limits.by_cell.len()
                    ),
                }),
                None => ag(e),
            }
        })?;
    let mut files = Vec::new();
    let w = |name: &str, r: std::result::Result<(), crate::io::table::TableError>| {
        r.map_err(|e| VbcvError::from_write(&out.join(name), e))
    };
    w(
        "cells.parquet",
        write_parquet(&out.join("cells.parquet"), &cells, &[]),
    )?;
    files.push("cells.parquet".to_string());
    let rel = aggregate::reliability_table(samples, &limits_of, confidence).map_err(ag)?;
    w(
        "reliability.parquet",
        write_parquet(&out.join("reliability.parquet"), &rel, &[]),
    )?;
    files.push("reliability.parquet".to_string());
    let limits_table = aggregate::speed_limit_table(&cells).map_err(ag)?;
    w(
        "speed_limits.csv",
        write_csv(&out.join("speed_limits.csv"), &limits_table),
    )?;
    files.push("speed_limits.csv".to_string());
    w(
        "speed_limits.md",
        write_atomic(
            &out.join("speed_limits.md"),
            aggregate::speed_limits_markdown(
                &limits_table,
                rule,
                &format!("Speed limits — {name}"),
            )
            .as_bytes(),
        ),
    )?;
    files.push("speed_limits.md".to_string());
    let varies = |col: &str| match cells.f64_column(col) {
        Some(v) => v.iter().any(|x| *x != v[0]),
        None => false,
    };
    let speeds_vary = varies("speed_mps");
    let cell_ids: Vec<u64> = match cells.column("cell") {
        Some(ColumnData::U64(v)) => v.clone(),
        _ => Vec::new(),
    };
    for y in ["wind_mps", "pga_g"] {
        if !speeds_vary || !varies(y) {
            continue;
        }
        for ind in zone_indicators {
            let i = INDICATORS.iter().position(|n| n == ind).unwrap_or(0);
            // Cells judged by different limits (their own spans) are drawn
            // in separate plots, each with its own limit contour.
            let mut by_limit: Vec<(f64, Vec<usize>)> = Vec::new();
            for (r, c) in cell_ids.iter().enumerate() {
                let lim = limits.get(*c).map(|l| l.values()[i]).unwrap_or(f64::NAN);
                match by_limit
                    .iter_mut()
                    .find(|(l, _)| l.to_bits() == lim.to_bits())
                {
                    Some((_, rows)) => rows.push(r),
                    None => by_limit.push((lim, vec![r])),
                }
            }
            let stat = format!("{ind}_p95");
            let title = format!(
                "{} (p95) over speed × {}",
                ind,
                if y == "wind_mps" { "mean wind" } else { "PGA" }
            );
            for (lim, rows) in by_limit {
                let part;
                let table = if rows.len() == cells.rows() {
                    &cells
                } else {
                    part = cells.select_rows(&rows);
                    &part
                };
                for (stem, svg) in
                    crate::io::zones::safety_zone_plots(table, &stat, y, lim, &title).map_err(ag)?
                {
                    let f = format!("{stem}.svg");
                    w(&f, write_atomic(&out.join(&f), svg.as_bytes()))?;
                    files.push(f);
                }
            }
        }
    }
    Ok(files)
}

/// Write `manifest` (with its `files` list) into the staging folder and
/// swap the set in.
fn commit_set(
    staging: crate::io::folder::Staging<'_>,
    mut manifest: serde_json::Value,
    mut set: Vec<String>,
) -> Result<Vec<PathBuf>> {
    set.push(MANIFEST_NAME.to_string());
    manifest["files"] = serde_json::json!(set);
    let mp = staging.path().join(MANIFEST_NAME);
    let text = serde_json::to_string_pretty(&manifest)
        .map_err(|e| VbcvError::Internal(format!("manifest: {e}")))?;
    write_atomic(&mp, text.as_bytes()).map_err(|e| VbcvError::from_write(&mp, e))?;
    staging.commit(&set)
}

/// Run a prepared plan (this shard of it) into `opts.out`.
///
/// The folder is locked for the whole run (a second writer is refused; a
/// lock left by a killed run is broken). Finished batches are checkpoints
/// in `DIR/.parts/`; the new result set is written into `DIR/.staging/`
/// and swapped in with the manifest last, so the old set stays complete
/// until the new one is (see [`crate::io::folder`]).
pub fn run_prepared(
    plan: &SweepPlan,
    prepared: &PreparedSweep,
    opts: &SweepOptions,
) -> Result<SweepOutcome> {
    let start = std::time::Instant::now();
    check_options(plan, opts)?;
    let (si, sn) = opts.shard;
    let limits = CellLimits::of_plan(plan)?;
    let lock = FolderLock::acquire(
        &opts.out,
        &format!("vbcv sweep {} --shard {si}/{sn}", plan.file.display()),
    )?;
    let notes = lock_notes(&lock, &opts.out);
    let parts_dir = open_parts_dir(plan, opts)?;
    if plan.sampling.is_adaptive() || plan.mode == SweepMode::SpeedLimit {
        // Rounds of batches per cell, or the speed-limit search
        // (docs/DESIGN.md §7): their own runner, the same folder contract.
        return adaptive::run(plan, prepared, opts, lock, notes, start, &limits);
    }
    // This shard's items in global order, in batches: the k-th item of the
    // shard is the global item si + k·sn (cell-major), computed on demand.
    let n_items = shard_len(plan.cells.len() as u64 * plan.samples, (si, sn));
    let n_batches = n_items.div_ceil(plan.batch as u64) as usize;
    let item = |k: u64| {
        let g = si as u64 + k * sn as u64;
        ((g / plan.samples) as usize, g % plan.samples)
    };
    // Wind factorizations, one per distinct wind input (built by the first
    // sample that needs one; the values do not depend on which).
    let wind = crate::excitation::wind::WindSpectrumCache::new();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| VbcvError::Internal(format!("thread pool: {e}")))?;
    let bar = progress_bar(opts, n_items);
    // Batches run concurrently (samples inside a batch too), so no barrier
    // idles a thread at the end of each batch; every finished batch is
    // written at once as its own part (the checkpoint).
    use std::sync::atomic::{AtomicUsize, Ordering};
    let resumed_n = AtomicUsize::new(0);
    let ran_n = AtomicUsize::new(0);
    pool.install(|| {
        (0..n_batches)
            .into_par_iter()
            .try_for_each(|b| -> Result<()> {
                let lo = b as u64 * plan.batch as u64;
                let hi = (lo + plan.batch as u64).min(n_items);
                let len = (hi - lo) as usize;
                let path = part_path(&opts.out, b);
                if opts.resume
                    && path.is_file()
                    && read_parquet(&path)
                        .map(|(t, _)| t.rows() == len)
                        .unwrap_or(false)
                {
                    resumed_n.fetch_add(len, Ordering::Relaxed);
                    bar.inc(len as u64);
                    return Ok(());
                }
                // The batch's items by cell, in lockstep groups of at most
                // LOCKSTEP_SAMPLES (rows in item order, whatever the groups).
                let mut groups: Vec<(usize, Vec<u64>)> = Vec::new();
                for k in lo..hi {
                    let (c, s) = item(k);
                    match groups.last_mut() {
                        Some((gc, ss)) if *gc == c && ss.len() < LOCKSTEP_SAMPLES => ss.push(s),
                        _ => groups.push((c, vec![s])),
                    }
                }
                let rows: Vec<Row> = groups
                    .into_par_iter()
                    .flat_map_iter(|(c, ss)| {
                        let cell = &plan.cells[c];
                        let st = &prepared.structures[&structure_key(&cell.case)];
                        let r = run_samples(cell, st, &wind, plan.seed, &ss);
                        bar.inc(ss.len() as u64);
                        r
                    })
                    .collect();
                ran_n.fetch_add(rows.len(), Ordering::Relaxed);
                let table = rows_to_table(plan, &rows)?;
                write_parquet(&path, &table, &[]).map_err(|e| VbcvError::from_write(&path, e))
            })
    })?;
    let resumed = resumed_n.into_inner();
    let ran = ran_n.into_inner();
    bar.finish_and_clear();
    // The new set, staged: the parts joined (streaming) into samples.parquet,
    // the report, the manifest last.
    let staging = lock.stage()?;
    let samples_path = staging.path().join("samples.parquet");
    let failed = join_parts(plan, &opts.out, n_batches, &samples_path)?;
    let mut set = vec!["samples.parquet".to_string()];
    let wall = start.elapsed().as_secs_f64();
    let (samples, _) =
        read_parquet(&samples_path).map_err(|e| VbcvError::from_write(&samples_path, e))?;
    if sn == 1 {
        set.extend(write_report(
            &limits,
            plan.rule,
            plan.confidence,
            &plan.zone_indicators,
            &samples,
            staging.path(),
            &plan.name,
            None,
        )?);
    }
    let threads = opts.threads.unwrap_or_else(|| pool.current_num_threads());
    let mut manifest = base_manifest(plan, prepared, &limits, (si, sn), threads, &samples);
    let m = &mut manifest;
    m["samples_run"] = serde_json::json!(ran);
    m["samples_resumed"] = serde_json::json!(resumed);
    m["samples_failed"] = serde_json::json!(failed);
    m["wall_time_s"] = serde_json::json!(wall);
    m["samples_per_second"] = serde_json::json!(if wall > 0.0 { ran as f64 / wall } else { 0.0 });
    let files = commit_set(staging, manifest, set)?;
    let _ = std::fs::remove_dir_all(&parts_dir);
    drop(lock);
    Ok(SweepOutcome {
        samples_run: ran,
        samples_resumed: resumed,
        failed,
        wall_time_s: wall,
        files,
        notes,
    })
}

/// Notes on what taking the folder lock did (a stale lock broken, an
/// interrupted swap finished).
fn lock_notes(lock: &FolderLock, out: &Path) -> Vec<String> {
    let mut notes = Vec::new();
    if let Some(h) = &lock.broke_stale {
        notes.push(format!(
            "{}: broke the stale lock of a process that is gone ({h})",
            out.display()
        ));
    }
    if lock.finished_swap {
        notes.push(format!(
            "{}: finished replacing the result set that an interrupted run had staged",
            out.display()
        ));
    }
    notes
}

/// The checkpoint folder `DIR/.parts/`, stamped with the grid hash and
/// shard. With `--resume` the grid must match the one that wrote the parts
/// or, without parts, the finished results in the folder; without it, old
/// parts are removed.
fn open_parts_dir(plan: &SweepPlan, opts: &SweepOptions) -> Result<PathBuf> {
    let (si, sn) = opts.shard;
    let parts_dir = opts.out.join(".parts");
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| VbcvError::Io { path: p, source }
    };
    // The grid must match the one that wrote the parts, or, without parts,
    // the finished results in the folder.
    let stamp = parts_dir.join("grid_hash");
    let hash_text = format!("{:016x} {}/{}", plan.grid_hash, si, sn);
    if opts.resume {
        let refuse = |what: String| VbcvError::Invalid {
            file: plan.file.clone(),
            key: "--resume".into(),
            value: opts.out.display().to_string(),
            reason: format!("cannot resume: {what}; run without --resume to replace it"),
        };
        if let Ok(old) = std::fs::read_to_string(&stamp) {
            if old.trim() != hash_text {
                return Err(refuse(format!(
                    "the folder holds parts of another grid or shard ({})",
                    old.trim()
                )));
            }
        } else if let Ok(text) = std::fs::read_to_string(opts.out.join(MANIFEST_NAME)) {
            let m: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
            let theirs = format!(
                "{} {}",
                m["grid_hash"].as_str().unwrap_or("?"),
                m["shard"].as_str().unwrap_or("?")
            );
            if theirs != hash_text {
                return Err(refuse(format!(
                    "the folder holds the finished results of another grid or shard (grid {}, hash {theirs})",
                    m["grid"].as_str().unwrap_or("?")
                )));
            }
        }
    }
    if !opts.resume && parts_dir.exists() {
        std::fs::remove_dir_all(&parts_dir).map_err(io(&parts_dir))?;
    }
    std::fs::create_dir_all(&parts_dir).map_err(io(&parts_dir))?;
    write_atomic(&stamp, hash_text.as_bytes()).map_err(|e| VbcvError::from_write(&stamp, e))?;
    Ok(parts_dir)
}

/// The progress bar of `n_items` samples, drawn only on a terminal when
/// asked for.
fn progress_bar(opts: &SweepOptions, n_items: u64) -> indicatif::ProgressBar {
    let use_bar = opts.progress && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let bar = if use_bar {
        indicatif::ProgressBar::new(n_items)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} samples ({per_sec}, ETA {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// Join the `n_batches` parts of `out/.parts/` (streaming, in batch order)
/// into `samples_path`; returns the number of failed samples.
fn join_parts(
    plan: &SweepPlan,
    out: &Path,
    n_batches: usize,
    samples_path: &Path,
) -> Result<usize> {
    let werr = |e| VbcvError::from_write(samples_path, e);
    let mut w = ParquetStreamWriter::create(samples_path, &schema(plan), &samples_metadata(plan))
        .map_err(werr)?;
    let mut failed = 0;
    for b in 0..n_batches {
        let pp = part_path(out, b);
        // A part is this run's own output: failing to read it back is an
        // output failure.
        let (t, _) = read_parquet(&pp).map_err(|e| VbcvError::from_write(&pp, e))?;
        if let Some(ColumnData::Str(st)) = t.column("status") {
            failed += st.iter().filter(|s| s.as_str() != "ok").count();
        }
        w.write_batch(&t).map_err(werr)?;
    }
    w.finish().map_err(werr)?;
    Ok(failed)
}

/// The manifest fields every sweep writes (docs/DESIGN.md §10.5), with the
/// counts and times left for the caller.
pub(super) fn base_manifest(
    plan: &SweepPlan,
    prepared: &PreparedSweep,
    limits: &CellLimits,
    (si, sn): (usize, usize),
    threads: usize,
    samples: &Table,
) -> serde_json::Value {
    let (limits_json, cell_limits) = limits.manifest_entries();
    let mut m = serde_json::json!({
        "grid": plan.name,
        "grid_file": plan.file,
        "grid_hash": format!("{:016x}", plan.grid_hash),
        "engine": concat!("vbcv ", env!("CARGO_PKG_VERSION")),
        "seed": plan.seed,
        "cells": plan.cells.len(),
        "samples_per_cell": plan.samples,
        "batch": plan.batch,
        "shard": format!("{si}/{sn}"),
        "threads": threads,
        "rule": plan.rule,
        "confidence": plan.confidence,
        "limits": limits_json,
        "zone_indicators": plan.zone_indicators,
        "samples_in_file": samples.rows(),
        "results_hash": format!("{:016x}", samples.content_hash()),
    });
    if let Some(cl) = cell_limits {
        m["cell_limits"] = cl;
    }
    m["convergence"] = serde_json::json!({
        "tolerance": plan.convergence_tolerance,
        "wall_time_s": prepared.convergence.1,
        "probes": prepared.convergence.0.iter().map(|r| r.to_json()).collect::<Vec<_>>(),
        "not_converged": prepared.convergence.0.iter().any(|r| !r.exceedances(plan.convergence_tolerance).is_empty()),
    });
    m
}

/// The Parquet key-value metadata of `samples.parquet`.
fn samples_metadata(plan: &SweepPlan) -> Vec<(String, String)> {
    vec![
        (
            "engine".to_string(),
            concat!("vbcv ", env!("CARGO_PKG_VERSION")).to_string(),
        ),
        ("grid".to_string(), plan.name.clone()),
    ]
}

/// `vbcv report DIR`: regenerate the tables and plots from `samples.parquet`
/// and `manifest.json`, as a new set (plots of the old set that the new one
/// lacks are removed). The folder is locked while it is rewritten.
pub fn report(dir: &Path) -> Result<Vec<PathBuf>> {
    let (raw, m) = read_manifest(dir)?;
    let limits = limits_from_manifest(&m, dir)?;
    let sp = dir.join("samples.parquet");
    let (samples, _) = read_parquet(&sp).map_err(|e| VbcvError::from_read(&sp, e))?;
    let lock = FolderLock::acquire(dir, &format!("vbcv report {}", dir.display()))?;
    let staging = lock.stage()?;
    let mut set = vec!["samples.parquet".to_string()];
    set.extend(write_report(
        &limits,
        m.rule,
        m.confidence,
        &m.zone_indicators,
        &samples,
        staging.path(),
        &m.grid,
        Some(&sp),
    )?);
    adaptive::annotate(staging.path(), &raw)?;
    commit_set(staging, raw, set)
}

/// `vbcv merge DIR... --out OUT`: join shards into the files an unsharded
/// run writes. Rows are ordered by (cell, sample) and written in the
/// grid's batches with the same Parquet metadata, so `samples.parquet` is
/// byte-identical to an unsharded run's; duplicates, gaps and shards of
/// another grid are refused. The manifest sums the shards' counts and
/// times and lists each shard.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>> {
    if dirs.is_empty() {
        return Err(VbcvError::Invalid {
            file: PathBuf::from("vbcv merge"),
            key: "DIR".into(),
            value: "(none)".into(),
            reason: "merge needs at least one shard folder".into(),
        });
    }
    let mut all = Table::new();
    let mut first: Option<(serde_json::Value, ManifestIn)> = None;
    let mut shards = Vec::new();
    let mut manifests = Vec::new();
    let (mut run, mut resumed, mut wall, mut threads) = (0u64, 0u64, 0.0f64, 0usize);
    for d in dirs {
        let (raw, m) = read_manifest(d)?;
        manifests.push(raw.clone());
        let sp = d.join("samples.parquet");
        let (t, _) = read_parquet(&sp).map_err(|e| VbcvError::from_read(&sp, e))?;
        if all.columns.is_empty() {
            all = t;
        } else {
            all.append(&t).map_err(|e| VbcvError::BadFile {
                path: sp.clone(),
                detail: format!("does not fit the other shards: {e}"),
            })?;
        }
        if let Some((_, f)) = &first
            && f.grid_hash != m.grid_hash
        {
            return Err(VbcvError::Invalid {
                file: d.join(MANIFEST_NAME),
                key: "grid_hash".into(),
                value: m.grid_hash.clone(),
                reason: format!(
                    "a shard of another grid (the first shard's is {})",
                    f.grid_hash
                ),
            });
        }
        run += m.samples_run.unwrap_or(0);
        resumed += m.samples_resumed.unwrap_or(0);
        wall += m.wall_time_s.unwrap_or(0.0);
        threads += m.threads.unwrap_or(0);
        shards.push(serde_json::json!({
            "dir": d, "shard": m.shard, "threads": m.threads,
            "samples_run": m.samples_run, "samples_resumed": m.samples_resumed,
            "wall_time_s": m.wall_time_s,
        }));
        if first.is_none() {
            first = Some((raw, m));
        }
    }
    let (raw, m) = first.expect("at least one shard");
    let (cell, sample, order) = merge_order(&all, dirs)?;
    let expected = m.cells * m.samples_per_cell;
    let adaptive = adaptive::is_adaptive_manifest(&raw);
    if adaptive {
        adaptive::check_merge(&manifests, cell, sample, &order)?;
    } else if expected as usize != all.rows() {
        return Err(VbcvError::Invalid {
            file: PathBuf::from("vbcv merge"),
            key: "DIR".into(),
            value: format!("{} folder(s)", dirs.len()),
            reason: format!(
                "the shards hold {} samples, the grid has {expected}: a shard is missing",
                all.rows()
            ),
        });
    }
    let merged = all.select_rows(&order);
    let limits = limits_from_manifest(&m, &dirs[0])?;
    let failed = match merged.column("status") {
        Some(ColumnData::Str(st)) => st.iter().filter(|s| s.as_str() != "ok").count(),
        _ => 0,
    };
    // Every input is read and checked: only now is the output touched.
    let lock = FolderLock::acquire(out, &format!("vbcv merge --out {}", out.display()))?;
    let staging = lock.stage()?;
    write_merged_samples(&staging.path().join("samples.parquet"), &merged, &m)?;
    let mut set = vec!["samples.parquet".to_string()];
    set.extend(write_report(
        &limits,
        m.rule,
        m.confidence,
        &m.zone_indicators,
        &merged,
        staging.path(),
        &m.grid,
        Some(&dirs[0].join("samples.parquet")),
    )?);
    let mut mm = raw.clone();
    mm["shard"] = serde_json::json!("merged");
    mm["shards"] = serde_json::Value::Array(shards);
    mm["results_hash"] = serde_json::json!(format!("{:016x}", merged.content_hash()));
    mm["samples_in_file"] = serde_json::json!(merged.rows());
    mm["samples_run"] = serde_json::json!(run);
    mm["samples_resumed"] = serde_json::json!(resumed);
    mm["samples_failed"] = serde_json::json!(failed);
    mm["wall_time_s"] = serde_json::json!(wall);
    mm["threads"] = serde_json::json!(threads);
    mm["samples_per_second"] = serde_json::json!(if wall > 0.0 { run as f64 / wall } else { 0.0 });
    if adaptive {
        adaptive::merge_manifest(&mut mm, &manifests);
        adaptive::annotate(staging.path(), &mm)?;
    }
    commit_set(staging, mm, set)
}

/// The rows of the joined shards `all` in (cell, sample) order, with its
/// cell and sample columns; a (cell, sample) given twice (a shard given
/// twice) is refused.
fn merge_order<'a>(all: &'a Table, dirs: &[PathBuf]) -> Result<(&'a [u64], &'a [u64], Vec<usize>)> {
    let (Some(ColumnData::U64(cell)), Some(ColumnData::U64(sample))) =
        (all.column("cell"), all.column("sample"))
    else {
        return Err(VbcvError::BadFile {
            path: dirs[0].join("samples.parquet"),
            detail: "lacks the cell/sample columns".into(),
        });
    };
    let mut order: Vec<usize> = (0..all.rows()).collect();
    order.sort_by_key(|&i| (cell[i], sample[i]));
    for w in order.windows(2) {
        if (cell[w[0]], sample[w[0]]) == (cell[w[1]], sample[w[1]]) {
            return Err(VbcvError::Invalid {
                file: PathBuf::from("vbcv merge"),
                key: "DIR".into(),
                value: dirs
                    .iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(" "),
                reason: format!(
                    "duplicate sample (cell {}, sample {}) in the shards: a shard is given twice",
                    cell[w[0]], sample[w[0]]
                ),
            });
        }
    }
    Ok((cell, sample, order))
}

/// Write the merged samples into `sp` in the grid's batches with the
/// unsharded run's Parquet metadata, so that the bytes are the same.
fn write_merged_samples(sp: &Path, merged: &Table, m: &ManifestIn) -> Result<()> {
    let werr = |e| VbcvError::from_write(sp, e);
    let meta = vec![
        ("engine".to_string(), m.engine.clone()),
        ("grid".to_string(), m.grid.clone()),
    ];
    // The unsharded run writes one batch per part: the same chunks give the
    // same bytes.
    let mut w = ParquetStreamWriter::create(sp, &merged.schema(), &meta).map_err(werr)?;
    let chunk = m.batch.unwrap_or(merged.rows().max(1)).max(1);
    let mut lo = 0;
    while lo < merged.rows() {
        let hi = (lo + chunk).min(merged.rows());
        let idx: Vec<usize> = (lo..hi).collect();
        w.write_batch(&merged.select_rows(&idx)).map_err(werr)?;
        lo = hi;
    }
    w.finish().map_err(werr)?;
    Ok(())
}
