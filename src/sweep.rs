//! The sweep engine (DESIGN §7): a grid planner over any case key with the
//! named shortcuts `speed`, `wind`, `pga`, `support` and `running`; a rayon
//! pool over cells × samples with per-sample seeds; rows streamed to Parquet
//! in batches (part files, so a killed sweep resumes where it stopped);
//! sharding; and the aggregation into cells, speed limits, safety zones and
//! a manifest.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::aggregate::{self, SafetyRule};
use crate::error::{Refusal, Result, VbcvError};
use crate::excitation::seeding::SampleKey;
use crate::input::{Case, RawFile, validate_case};
use crate::io::table::{
    ColumnData, ColumnKind, ParquetStreamWriter, Table, read_parquet, write_atomic, write_csv,
    write_parquet,
};
use crate::prepare::{PreparedBridge, prepare_bridge};
use crate::reduction::modal::ModalBasis;
use crate::run::{RunInputs, RunOptions, execute, setup_run_shared, structural_setup};
use crate::safety::{INDICATORS, LimitOverrides, Limits};
use crate::solver::coupled::{BridgeModal, RunStatus};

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
    /// Monte Carlo samples per cell [1].
    #[serde(default = "one")]
    pub samples: u64,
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
}

fn one() -> u64 {
    1
}
fn batch() -> usize {
    32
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
    /// A name.
    Text(String),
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

/// A validated sweep.
#[derive(Clone, Debug)]
pub struct SweepPlan {
    /// Grid name (file stem).
    pub name: String,
    /// The grid file.
    pub file: PathBuf,
    /// Cells.
    pub cells: Vec<Cell>,
    /// Samples per cell.
    pub samples: u64,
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
}

fn fnv(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn axis_values(name: &str, spec: &AxisSpec, file: &Path) -> Result<Vec<toml::Value>> {
    match spec {
        AxisSpec::List(v) if v.is_empty() => Err(Refusal::new(
            format!("sweep.{name}"),
            "[]",
            "an axis needs at least one value",
        )
        .in_file(file)),
        AxisSpec::List(v) => Ok(v.clone()),
        AxisSpec::Range { start, stop, step } => {
            if !(*step > 0.0) || !start.is_finite() || !stop.is_finite() || stop < start {
                return Err(Refusal::new(
                    format!("sweep.{name}"),
                    format!("{{start = {start}, stop = {stop}, step = {step}}}"),
                    "need start ≤ stop and step > 0",
                )
                .in_file(file));
            }
            let n = ((stop - start) / step + 1e-9).floor() as usize + 1;
            if n > 10_000 {
                return Err(
                    Refusal::new(format!("sweep.{name}"), n, "more than 10000 values")
                        .in_file(file),
                );
            }
            Ok((0..n)
                .map(|i| toml::Value::Float(start + i as f64 * step))
                .collect())
        }
    }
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

/// Apply one axis value to the case TOML.
fn apply(case: &mut toml::Value, axis: &str, value: &toml::Value, file: &Path) -> Result<Coord> {
    let num = |v: &toml::Value| {
        as_f64(v).ok_or_else(|| {
            Refusal::new(
                format!("sweep.{axis}"),
                format!("{v:?}"),
                "expected a number",
            )
            .in_file(file)
        })
    };
    let text = |v: &toml::Value| {
        v.as_str().map(str::to_string).ok_or_else(|| {
            Refusal::new(
                format!("sweep.{axis}"),
                format!("{v:?}"),
                "expected a string",
            )
            .in_file(file)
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
                case.as_table_mut().expect("table").remove("wind");
            } else {
                table_mut(case, "wind").insert("mean_speed".into(), toml::Value::Float(w));
            }
            Ok(Coord::Num(w))
        }
        "pga" => {
            let a = num(value)?;
            if a == 0.0 {
                case.as_table_mut().expect("table").remove("seismic");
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
            let vs = case
                .get_mut("vehicles")
                .and_then(|v| v.as_array_mut())
                .ok_or_else(|| {
                    Refusal::new("sweep.running", &s, "the base case has no vehicles").in_file(file)
                })?;
            let line = |v: &toml::Value| v.get("line").and_then(|l| l.as_integer()).unwrap_or(1);
            match s.as_str() {
                "single" => vs.retain(|v| line(v) == 1),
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
                    return Err(Refusal::new(
                        "sweep.running",
                        other,
                        "expected \"single\" or \"double\"",
                    )
                    .in_file(file));
                }
            }
            Ok(Coord::Text(s))
        }
        key => {
            let path: Vec<&str> = key
                .strip_prefix("case.")
                .unwrap_or(key)
                .split('.')
                .collect();
            let bad = || {
                Refusal::new(
                    format!("sweep.axes.\"{key}\""),
                    format!("{value:?}"),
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
                        .unwrap_or_else(|| format!("{value:?}")),
                )
            }))
        }
    }
}

/// Read and validate a grid: every cell's case is built and checked before
/// anything runs.
pub fn plan_sweep(path: &Path) -> Result<SweepPlan> {
    let text = std::fs::read_to_string(path).map_err(|source| VbcvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let raw: RawGrid = toml::from_str(&text).map_err(|e| VbcvError::Toml {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let s = &raw.sweep;
    if s.samples == 0 {
        return Err(Refusal::new("sweep.samples", 0, "at least one sample per cell").in_file(path));
    }
    if s.batch == 0 {
        return Err(Refusal::new("sweep.batch", 0, "at least 1").in_file(path));
    }
    Limits::resolve(1.0, &raw.limits).map_err(|r| r.in_file(path))?;
    for z in &s.zone_indicators {
        if !INDICATORS.contains(&z.as_str()) {
            return Err(Refusal::new(
                "sweep.zone_indicators",
                z,
                format!("expected one of {INDICATORS:?}"),
            )
            .in_file(path));
        }
    }
    let mut axes: Vec<(String, Vec<toml::Value>)> = Vec::new();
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
    let total: usize = axes.iter().map(|a| a.1.len()).product();
    if total > 1_000_000 {
        return Err(Refusal::new("sweep", total, "more than a million cells").in_file(path));
    }
    // Cartesian product, last axis fastest.
    let mut cells = Vec::with_capacity(total);
    for index in 0..total {
        let mut rem = index;
        let mut picks = vec![0usize; axes.len()];
        for (a, axis) in axes.iter().enumerate().rev() {
            picks[a] = rem % axis.1.len();
            rem /= axis.1.len();
        }
        let mut case_value = raw.case.clone();
        let mut coords = Vec::new();
        for (a, axis) in axes.iter().enumerate() {
            coords.push((
                axis.0.clone(),
                apply(&mut case_value, &axis.0, &axis.1[picks[a]], path)?,
            ));
        }
        let mut wrapper = toml::Table::new();
        wrapper.insert("case".into(), case_value);
        let rf: RawFile =
            toml::Value::Table(wrapper)
                .try_into()
                .map_err(|e: toml::de::Error| VbcvError::Toml {
                    file: path.to_path_buf(),
                    message: format!("cell {index} ({coords:?}): {}", e.message()),
                })?;
        let mut case = validate_case(rf.case, path).map_err(|e| match e {
            VbcvError::Invalid {
                file,
                key,
                value,
                reason,
            } => VbcvError::Invalid {
                file,
                key,
                value,
                reason: format!("{reason} (in cell {index}: {coords:?})"),
            },
            other => other,
        })?;
        case.limits = raw.limits;
        cells.push(Cell {
            index: index as u64,
            coords,
            case,
        });
    }
    let canonical = serde_json::to_string(&toml::Value::Table(
        toml::from_str::<toml::Table>(&text).map_err(|e| VbcvError::Toml {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?,
    ))
    .map_err(|e| VbcvError::Output(e.to_string()))?;
    Ok(SweepPlan {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into()),
        file: path.to_path_buf(),
        cells,
        samples: s.samples,
        seed: s.seed,
        limits: raw.limits,
        rule: s.rule,
        batch: s.batch,
        zone_indicators: s.zone_indicators.clone(),
        grid_hash: fnv(canonical.as_bytes()),
    })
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
    s.push(("status".into(), ColumnKind::Str));
    s.push(("reason".into(), ColumnKind::Str));
    for i in INDICATORS {
        s.push((i.to_string(), ColumnKind::F64));
    }
    s
}

/// One sample's row values, in schema order (after the fixed columns).
struct Row {
    cell: u64,
    sample: u64,
    status: String,
    reason: String,
    values: [f64; 10],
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
        vals.push(Coord::Text(r.status.clone()));
        vals.push(Coord::Text(r.reason.clone()));
        vals.extend(r.values.iter().map(|v| Coord::Num(*v)));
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
            .map_err(|e| VbcvError::Output(e.to_string()))?;
    }
    Ok(t)
}

type Structure = (Arc<PreparedBridge>, Arc<ModalBasis>, Arc<BridgeModal>);

/// Run one sample of a cell; failures become a row with their status.
fn run_sample(
    cell: &Cell,
    structure: &Structure,
    wind: &crate::excitation::wind::WindSpectrumCache,
    seed: u64,
    sample: u64,
) -> Row {
    let key = SampleKey {
        base_seed: seed,
        cell: cell.index,
        sample,
    };
    let (bridge, basis, modal) = structure;
    let nan = [f64::NAN; 10];
    let result = (|| -> Result<crate::run::RunResult> {
        let setup = setup_run_shared(&cell.case, bridge, basis.clone(), modal.clone())?;
        let inputs = RunInputs::draw_cached(&cell.case, bridge, &setup, key, wind)?;
        execute(&cell.case, bridge, &setup, &inputs, false)
    })();
    match result {
        Ok(r) => match &r.status {
            RunStatus::Ok => Row {
                cell: cell.index,
                sample,
                status: "ok".into(),
                reason: String::new(),
                values: r.envelope.values(),
            },
            RunStatus::Diverged { t, reason } => Row {
                cell: cell.index,
                sample,
                status: "diverged".into(),
                reason: format!("at t = {t:.4} s: {reason}"),
                values: nan,
            },
        },
        Err(e) => Row {
            cell: cell.index,
            sample,
            status: "error".into(),
            reason: e.to_string(),
            values: nan,
        },
    }
}

fn structure_key(case: &Case) -> String {
    serde_json::to_string(&(
        &case.bridge,
        case.solver.modes,
        case.solver.max_frequency_hz,
    ))
    .unwrap_or_default()
}

fn part_path(dir: &Path, b: usize) -> PathBuf {
    dir.join(".parts").join(format!("part-{b:06}.parquet"))
}

/// Run (this shard of) a sweep into `opts.out`.
pub fn run_sweep(plan: &SweepPlan, opts: &SweepOptions) -> Result<SweepOutcome> {
    let start = std::time::Instant::now();
    let (si, sn) = opts.shard;
    if sn == 0 || si >= sn {
        return Err(VbcvError::Invalid {
            file: plan.file.clone(),
            key: "--shard".into(),
            value: format!("{si}/{sn}"),
            reason: "expected i/n with 0 ≤ i < n".into(),
        });
    }
    crate::io::run_output::ensure_writable(&opts.out)?;
    let parts_dir = opts.out.join(".parts");
    if !opts.resume && parts_dir.exists() {
        std::fs::remove_dir_all(&parts_dir)
            .map_err(|e| VbcvError::Output(format!("cannot clear {}: {e}", parts_dir.display())))?;
    }
    std::fs::create_dir_all(&parts_dir)
        .map_err(|e| VbcvError::Output(format!("cannot create {}: {e}", parts_dir.display())))?;
    // The grid must match the one that wrote the parts.
    let stamp = parts_dir.join("grid_hash");
    let hash_text = format!("{:016x} {}/{}", plan.grid_hash, si, sn);
    if opts.resume
        && let Ok(old) = std::fs::read_to_string(&stamp)
        && old.trim() != hash_text
    {
        return Err(VbcvError::Output(format!(
            "cannot resume in {}: it holds parts of another grid or shard ({old}); run without --resume",
            opts.out.display()
        )));
    }
    write_atomic(&stamp, hash_text.as_bytes()).map_err(|e| VbcvError::Output(e.to_string()))?;
    // This shard's items in global order, in batches.
    let items: Vec<(usize, u64)> = (0..plan.cells.len())
        .flat_map(|c| (0..plan.samples).map(move |s| (c, s)))
        .enumerate()
        .filter(|(i, _)| i % sn == si)
        .map(|(_, it)| it)
        .collect();
    let batches: Vec<&[(usize, u64)]> = items.chunks(plan.batch).collect();
    // Structural models: one modal reduction per distinct structure.
    let mut structures: BTreeMap<String, Structure> = BTreeMap::new();
    for &(c, _) in &items {
        let case = &plan.cells[c].case;
        let key = structure_key(case);
        if structures.contains_key(&key) {
            continue;
        }
        let bridge = prepare_bridge(&case.bridge)?;
        let (basis, modal) = structural_setup(case, &bridge, RunOptions::default())?;
        structures.insert(key, (Arc::new(bridge), basis, modal));
    }
    // Wind factorizations, one per distinct wind input (built by the first
    // sample that needs one; the values do not depend on which).
    let wind = crate::excitation::wind::WindSpectrumCache::new();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| VbcvError::Output(format!("thread pool: {e}")))?;
    let use_bar = opts.progress && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let bar = if use_bar {
        indicatif::ProgressBar::new(items.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} samples ({per_sec}, ETA {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    // Batches run concurrently (samples inside a batch too), so no barrier
    // idles a thread at the end of each batch; every finished batch is
    // written at once as its own part (the checkpoint).
    use std::sync::atomic::{AtomicUsize, Ordering};
    let resumed_n = AtomicUsize::new(0);
    let ran_n = AtomicUsize::new(0);
    pool.install(|| {
        batches
            .par_iter()
            .enumerate()
            .try_for_each(|(b, batch)| -> Result<()> {
                let path = part_path(&opts.out, b);
                if opts.resume
                    && path.is_file()
                    && read_parquet(&path)
                        .map(|(t, _)| t.rows() == batch.len())
                        .unwrap_or(false)
                {
                    resumed_n.fetch_add(batch.len(), Ordering::Relaxed);
                    bar.inc(batch.len() as u64);
                    return Ok(());
                }
                let rows: Vec<Row> = batch
                    .par_iter()
                    .map(|&(c, s)| {
                        let cell = &plan.cells[c];
                        let st = &structures[&structure_key(&cell.case)];
                        let r = run_sample(cell, st, &wind, plan.seed, s);
                        bar.inc(1);
                        r
                    })
                    .collect();
                ran_n.fetch_add(rows.len(), Ordering::Relaxed);
                let table = rows_to_table(plan, &rows)?;
                write_parquet(&path, &table, &[]).map_err(|e| VbcvError::Output(e.to_string()))
            })
    })?;
    let resumed = resumed_n.into_inner();
    let ran = ran_n.into_inner();
    bar.finish_and_clear();
    // Join the parts, streaming, into samples.parquet.
    let samples_path = opts.out.join("samples.parquet");
    let meta = vec![
        (
            "engine".to_string(),
            concat!("vbcv ", env!("CARGO_PKG_VERSION")).to_string(),
        ),
        ("grid".to_string(), plan.name.clone()),
    ];
    let mut w = ParquetStreamWriter::create(&samples_path, &schema(plan), &meta)
        .map_err(|e| VbcvError::Output(e.to_string()))?;
    let mut failed = 0;
    for b in 0..batches.len() {
        let (t, _) =
            read_parquet(&part_path(&opts.out, b)).map_err(|e| VbcvError::Output(e.to_string()))?;
        if let Some(ColumnData::Str(st)) = t.column("status") {
            failed += st.iter().filter(|s| s.as_str() != "ok").count();
        }
        w.write_batch(&t)
            .map_err(|e| VbcvError::Output(e.to_string()))?;
    }
    w.finish().map_err(|e| VbcvError::Output(e.to_string()))?;
    let mut files = vec![samples_path.clone()];
    let wall = start.elapsed().as_secs_f64();
    let (samples, _) = read_parquet(&samples_path).map_err(|e| VbcvError::Output(e.to_string()))?;
    if sn == 1 {
        files.extend(write_report(
            plan_limits(plan)?,
            plan.rule,
            &plan.zone_indicators,
            &samples,
            &opts.out,
            &plan.name,
        )?);
    }
    let manifest = serde_json::json!({
        "grid": plan.name,
        "grid_file": plan.file,
        "grid_hash": format!("{:016x}", plan.grid_hash),
        "engine": concat!("vbcv ", env!("CARGO_PKG_VERSION")),
        "seed": plan.seed,
        "cells": plan.cells.len(),
        "samples_per_cell": plan.samples,
        "shard": format!("{si}/{sn}"),
        "threads": opts.threads.unwrap_or_else(rayon::current_num_threads),
        "rule": plan.rule,
        "limits": plan_limits(plan)?,
        "zone_indicators": plan.zone_indicators,
        "samples_in_file": samples.rows(),
        "samples_run": ran,
        "samples_resumed": resumed,
        "samples_failed": failed,
        "wall_time_s": wall,
        "samples_per_second": if wall > 0.0 { ran as f64 / wall } else { 0.0 },
        "results_hash": format!("{:016x}", samples.content_hash()),
    });
    let mp = opts.out.join("manifest.json");
    write_atomic(
        &mp,
        serde_json::to_string_pretty(&manifest)
            .unwrap_or_default()
            .as_bytes(),
    )
    .map_err(|e| VbcvError::Output(e.to_string()))?;
    files.push(mp);
    let _ = std::fs::remove_dir_all(&parts_dir);
    Ok(SweepOutcome {
        samples_run: ran,
        samples_resumed: resumed,
        failed,
        wall_time_s: wall,
        files,
    })
}

/// The limits of a plan (the span of its first cell's bridge).
fn plan_limits(plan: &SweepPlan) -> Result<Limits> {
    let span = plan
        .cells
        .first()
        .map(|c| match &c.case.bridge {
            crate::input::BridgeSpec::Beam(b) => b.span,
            crate::input::BridgeSpec::ActTruss(a) => a.span,
            crate::input::BridgeSpec::Explicit(e) => e.span,
        })
        .unwrap_or(1.0);
    Limits::resolve(span, &plan.limits).map_err(|r| r.in_file(&plan.file))
}

/// From the samples table: cells.parquet, speed_limits.md/.csv and the
/// safety-zone SVGs.
pub fn write_report(
    limits: Limits,
    rule: SafetyRule,
    zone_indicators: &[String],
    samples: &Table,
    out: &Path,
    name: &str,
) -> Result<Vec<PathBuf>> {
    let ag = |e: aggregate::AggregateError| VbcvError::Output(format!("aggregate: {e}"));
    let lims: Vec<(String, f64)> = INDICATORS
        .iter()
        .zip(limits.values())
        .map(|(n, v)| (n.to_string(), v))
        .collect();
    let cells = aggregate::aggregate_cells(samples, &lims, rule).map_err(ag)?;
    let mut files = Vec::new();
    let p = out.join("cells.parquet");
    write_parquet(&p, &cells, &[]).map_err(|e| VbcvError::Output(e.to_string()))?;
    files.push(p);
    let limits_table = aggregate::speed_limit_table(&cells).map_err(ag)?;
    let p = out.join("speed_limits.csv");
    write_csv(&p, &limits_table).map_err(|e| VbcvError::Output(e.to_string()))?;
    files.push(p);
    let p = out.join("speed_limits.md");
    write_atomic(
        &p,
        aggregate::speed_limits_markdown(&limits_table, rule, &format!("Speed limits — {name}"))
            .as_bytes(),
    )
    .map_err(|e| VbcvError::Output(e.to_string()))?;
    files.push(p);
    let varies = |col: &str| match cells.f64_column(col) {
        Some(v) => v.iter().any(|x| *x != v[0]),
        None => false,
    };
    let speeds_vary = varies("speed_mps");
    for y in ["wind_mps", "pga_g"] {
        if !speeds_vary || !varies(y) {
            continue;
        }
        for ind in zone_indicators {
            let lim = lims
                .iter()
                .find(|(n, _)| n == ind)
                .map(|l| l.1)
                .unwrap_or(1.0);
            let stat = format!("{ind}_p95");
            let title = format!(
                "{} (p95) over speed × {}",
                ind,
                if y == "wind_mps" { "mean wind" } else { "PGA" }
            );
            for (stem, svg) in
                aggregate::safety_zone_plots(&cells, &stat, y, lim, &title).map_err(ag)?
            {
                let p = out.join(format!("{stem}.svg"));
                write_atomic(&p, svg.as_bytes()).map_err(|e| VbcvError::Output(e.to_string()))?;
                files.push(p);
            }
        }
    }
    Ok(files)
}

/// `vbcv report DIR`: regenerate the tables and plots from `samples.parquet`
/// and `manifest.json`.
pub fn report(dir: &Path) -> Result<Vec<PathBuf>> {
    let mp = dir.join("manifest.json");
    let text = std::fs::read_to_string(&mp).map_err(|source| VbcvError::Io {
        path: mp.clone(),
        source,
    })?;
    let m: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| VbcvError::Output(format!("{}: {e}", mp.display())))?;
    let limits = limits_from_manifest(&m, &mp)?;
    let rule: SafetyRule = serde_json::from_value(m["rule"].clone()).unwrap_or_default();
    let zones: Vec<String> =
        serde_json::from_value(m["zone_indicators"].clone()).unwrap_or_else(|_| zones());
    let (samples, _) =
        read_parquet(&dir.join("samples.parquet")).map_err(|e| VbcvError::Output(e.to_string()))?;
    write_report(
        limits,
        rule,
        &zones,
        &samples,
        dir,
        m["grid"].as_str().unwrap_or("sweep"),
    )
}

fn limits_from_manifest(m: &serde_json::Value, path: &Path) -> Result<Limits> {
    let l = &m["limits"];
    let get = |k: &str| {
        l[k].as_f64()
            .ok_or_else(|| VbcvError::Output(format!("{}: limits.{k} missing", path.display())))
    };
    Ok(Limits {
        bridge_vert_deflection_m: get("bridge_vert_deflection_m")?,
        bridge_lat_deflection_m: get("bridge_lat_deflection_m")?,
        bridge_vert_acc_mps2: get("bridge_vert_acc_mps2")?,
        bridge_lat_acc_mps2: get("bridge_lat_acc_mps2")?,
        vehicle_vert_acc_mps2: get("vehicle_vert_acc_mps2")?,
        vehicle_lat_acc_mps2: get("vehicle_lat_acc_mps2")?,
        wheel_rail_vert_rel_disp_m: get("wheel_rail_vert_rel_disp_m")?,
        wheel_rail_lat_rel_disp_m: get("wheel_rail_lat_rel_disp_m")?,
        derailment_coefficient: get("derailment_coefficient")?,
        wheel_load_reduction: get("wheel_load_reduction")?,
    })
}

/// `vbcv merge DIR... --out OUT`: join shards into the files an unsharded
/// run writes. Rows are ordered by (cell, sample); duplicates and gaps are
/// errors.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>> {
    if dirs.is_empty() {
        return Err(VbcvError::Output(
            "merge needs at least one shard folder".into(),
        ));
    }
    let mut all = Table::new();
    let mut manifest: Option<serde_json::Value> = None;
    for d in dirs {
        let (t, _) = read_parquet(&d.join("samples.parquet"))
            .map_err(|e| VbcvError::Output(e.to_string()))?;
        if all.columns.is_empty() {
            all = t;
        } else {
            all.append(&t)
                .map_err(|e| VbcvError::Output(format!("{}: {e}", d.display())))?;
        }
        let mp = d.join("manifest.json");
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&mp).map_err(|source| {
                VbcvError::Io {
                    path: mp.clone(),
                    source,
                }
            })?)
            .map_err(|e| VbcvError::Output(format!("{}: {e}", mp.display())))?;
        if let Some(first) = &manifest
            && first["grid_hash"] != m["grid_hash"]
        {
            return Err(VbcvError::Output(format!(
                "{} is a shard of another grid ({} vs {})",
                d.display(),
                m["grid_hash"],
                first["grid_hash"]
            )));
        }
        manifest.get_or_insert(m);
    }
    let (Some(ColumnData::U64(cell)), Some(ColumnData::U64(sample))) =
        (all.column("cell"), all.column("sample"))
    else {
        return Err(VbcvError::Output(
            "samples.parquet lacks cell/sample columns".into(),
        ));
    };
    let mut order: Vec<usize> = (0..all.rows()).collect();
    order.sort_by_key(|&i| (cell[i], sample[i]));
    for w in order.windows(2) {
        if (cell[w[0]], sample[w[0]]) == (cell[w[1]], sample[w[1]]) {
            return Err(VbcvError::Output(format!(
                "duplicate sample (cell {}, sample {}) in the shards",
                cell[w[0]], sample[w[0]]
            )));
        }
    }
    let m = manifest.unwrap_or_default();
    let expected = m["cells"].as_u64().unwrap_or(0) * m["samples_per_cell"].as_u64().unwrap_or(0);
    if expected as usize != all.rows() {
        return Err(VbcvError::Output(format!(
            "the shards hold {} samples, the grid has {expected}: a shard is missing",
            all.rows()
        )));
    }
    let merged = all.select_rows(&order);
    crate::io::run_output::ensure_writable(out)?;
    let sp = out.join("samples.parquet");
    write_parquet(&sp, &merged, &[]).map_err(|e| VbcvError::Output(e.to_string()))?;
    let mut files = vec![sp];
    let limits = limits_from_manifest(&m, &dirs[0].join("manifest.json"))?;
    let rule: SafetyRule = serde_json::from_value(m["rule"].clone()).unwrap_or_default();
    let zs: Vec<String> =
        serde_json::from_value(m["zone_indicators"].clone()).unwrap_or_else(|_| zones());
    files.extend(write_report(
        limits,
        rule,
        &zs,
        &merged,
        out,
        m["grid"].as_str().unwrap_or("sweep"),
    )?);
    let mut mm = m.clone();
    mm["shard"] = serde_json::json!("merged");
    mm["results_hash"] = serde_json::json!(format!("{:016x}", merged.content_hash()));
    mm["samples_in_file"] = serde_json::json!(merged.rows());
    let mp = out.join("manifest.json");
    write_atomic(
        &mp,
        serde_json::to_string_pretty(&mm)
            .unwrap_or_default()
            .as_bytes(),
    )
    .map_err(|e| VbcvError::Output(e.to_string()))?;
    files.push(mp);
    Ok(files)
}
