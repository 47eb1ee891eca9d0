//! Adaptive sampling and the speed-limit search (docs/DESIGN.md §7,
//! "Adaptive sampling" and "Speed-limit search").
//!
//! Both run cells in *rounds*: a cell draws samples `0..min`, and while its
//! verdict (the cell verdict of [`aggregate::aggregate_cells_at`] at the
//! grid's confidence) is undecided it draws the next batch, doubling its
//! count up to `max`. Sample k of cell c is always the draw of the key
//! (seed, c, k), and a cell's schedule depends on its own samples only, so
//! the samples a cell ends with are the same for every thread count, shard
//! and resume. Shards own whole cells (grid mode) or whole chains of groups
//! (search mode), so each shard runs its rounds alone.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{
    CellLimits, Coord, LOCKSTEP_SAMPLES, MAX_SAMPLES_PER_CELL, PreparedSweep, Row, SweepOptions,
    SweepOutcome, SweepPlan, commit_set, rows_to_table, run_samples, samples_metadata,
    structure_key, toml_text, write_report,
};
use crate::aggregate::{self, Verdict};
use crate::error::{Refusal, Result, VbcvError};
use crate::io::folder::FolderLock;
use crate::io::table::{
    ColumnData, ParquetStreamWriter, Table, read_parquet, write_atomic, write_parquet,
};

/// `[sweep] samples` as written: a fixed count, or `{min, max}` for
/// adaptive sampling. Checked by the planner ([`SamplesSpec::validate`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplesSpec {
    /// Every cell draws this many samples.
    Fixed(i64),
    /// Every cell draws `min`, then doubles its count while its verdict is
    /// undecided, up to `max`.
    Adaptive {
        /// Samples of the first round, ≥ 2.
        min: i64,
        /// The most a cell draws, ≥ `min`.
        max: i64,
    },
}

impl Default for SamplesSpec {
    fn default() -> Self {
        SamplesSpec::Fixed(1)
    }
}

impl<'de> Deserialize<'de> for SamplesSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error;
        let v = toml::Value::deserialize(d)?;
        match v {
            toml::Value::Integer(n) => Ok(SamplesSpec::Fixed(n)),
            toml::Value::Table(t) => {
                if let Some(k) = t.keys().find(|k| *k != "min" && *k != "max") {
                    return Err(D::Error::custom(format!(
                        "unknown key `{k}` in sweep.samples: expected `min` and `max` (e.g. {{min = 10, max = 200}})"
                    )));
                }
                let get = |k: &str| match t.get(k) {
                    Some(toml::Value::Integer(n)) => Ok(*n),
                    Some(other) => Err(D::Error::custom(format!(
                        "sweep.samples.{k} = {} is not a whole number of samples",
                        toml_text(other)
                    ))),
                    None => Err(D::Error::custom(format!(
                        "sweep.samples needs `{k}` (e.g. {{min = 10, max = 200}})"
                    ))),
                };
                Ok(SamplesSpec::Adaptive {
                    min: get("min")?,
                    max: get("max")?,
                })
            }
            other => Err(D::Error::custom(format!(
                "sweep.samples = {}: expected a count (e.g. 20) or {{min = 10, max = 200}}",
                toml_text(&other)
            ))),
        }
    }
}

impl SamplesSpec {
    /// As written, for messages.
    pub fn text(&self) -> String {
        match *self {
            SamplesSpec::Fixed(n) => n.to_string(),
            SamplesSpec::Adaptive { min, max } => format!("{{min = {min}, max = {max}}}"),
        }
    }

    /// The schedule, or a refusal naming `sweep.samples` (a count outside
    /// 1..=10⁶), `sweep.samples.min` (below 2, or above `max`) or
    /// `sweep.samples.max` (above 10⁶).
    pub fn validate(&self, file: &Path) -> Result<Sampling> {
        let range = format!("must be from 1 to {MAX_SAMPLES_PER_CELL} samples per cell");
        match *self {
            SamplesSpec::Fixed(n) => {
                if n < 1 || n as u64 > MAX_SAMPLES_PER_CELL {
                    return Err(Refusal::new("sweep.samples", n, range).in_file(file));
                }
                Ok(Sampling {
                    min: n as u64,
                    max: n as u64,
                })
            }
            SamplesSpec::Adaptive { min, max } => {
                if min < 2 {
                    return Err(Refusal::new(
                        "sweep.samples.min",
                        min,
                        "at least 2: a first round needs two samples to say anything about a spread",
                    )
                    .in_file(file));
                }
                if max < 1 || max as u64 > MAX_SAMPLES_PER_CELL {
                    return Err(Refusal::new("sweep.samples.max", max, range).in_file(file));
                }
                if min > max {
                    return Err(Refusal::new(
                        "sweep.samples.min",
                        min,
                        format!("is larger than sweep.samples.max = {max}"),
                    )
                    .in_file(file));
                }
                Ok(Sampling {
                    min: min as u64,
                    max: max as u64,
                })
            }
        }
    }
}

/// The sampling schedule of a plan: `min == max` is a fixed count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Sampling {
    /// Samples of the first round.
    pub min: u64,
    /// The most samples a cell draws.
    pub max: u64,
}

impl Sampling {
    /// Whether cells draw in rounds (`min < max`).
    pub fn is_adaptive(&self) -> bool {
        self.min < self.max
    }

    /// The count after the round that follows `n` samples: `min`, then
    /// doubling, capped at `max` (min, 2·min, 4·min, …, max).
    pub fn next(&self, n: u64) -> u64 {
        if n == 0 {
            self.min
        } else {
            n.saturating_mul(2).min(self.max)
        }
    }

    /// Every count a cell can end with.
    pub fn counts(&self) -> Vec<u64> {
        let mut v = vec![self.min];
        while *v.last().expect("one") < self.max {
            v.push(self.next(*v.last().expect("one")));
        }
        v
    }
}

/// `[sweep] mode`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SweepMode {
    /// Run every cell [default].
    #[default]
    Grid,
    /// For each group of cells equal but for the speed, search the highest
    /// safe speed, assuming that the verdict is monotone in speed.
    SpeedLimit,
}

/// Refuses the speed-limit mode without a speed axis of ≥ 2 values.
pub(super) fn validate_mode(
    mode: SweepMode,
    axes: &[(String, Vec<toml::Value>)],
    file: &Path,
) -> Result<()> {
    if mode != SweepMode::SpeedLimit {
        return Ok(());
    }
    let speeds = axes
        .iter()
        .find(|(n, _)| n == "speed")
        .map(|(_, v)| v.len())
        .unwrap_or(0);
    if speeds < 2 {
        return Err(Refusal::new(
            "sweep.mode",
            "\"speed-limit\"",
            format!(
                "the speed-limit search needs a speed axis with at least 2 values (sweep.speed has {speeds})"
            ),
        )
        .in_file(file));
    }
    Ok(())
}

/// Where a cell stands: its samples so far (in sample order) and their
/// verdict.
struct CellState {
    table: Table,
    n: u64,
    done: bool,
    safe: bool,
    verdict: Verdict,
}

/// Runs cells' rounds on the pool, part files as checkpoints.
struct Engine<'a> {
    plan: &'a SweepPlan,
    prepared: &'a PreparedSweep,
    opts: &'a SweepOptions,
    limits: &'a CellLimits,
    pool: rayon::ThreadPool,
    wind: crate::excitation::wind::WindSpectrumCache,
    state: BTreeMap<usize, CellState>,
    resumed: AtomicUsize,
    ran: AtomicUsize,
    rounds: usize,
    bar: indicatif::ProgressBar,
}

fn part_path(dir: &Path, cell: usize, lo: u64) -> std::path::PathBuf {
    dir.join(".parts")
        .join(format!("part-c{cell:06}-s{lo:07}.parquet"))
}

impl Engine<'_> {
    /// Samples `lo..hi` of `cell`: read back from their part when resuming
    /// and it is complete, else run and written as the part.
    fn batch(&self, cell: usize, lo: u64, hi: u64) -> Result<Table> {
        let path = part_path(&self.opts.out, cell, lo);
        let len = (hi - lo) as usize;
        if self.opts.resume
            && path.is_file()
            && let Ok((t, _)) = read_parquet(&path)
            && t.rows() == len
        {
            self.resumed.fetch_add(len, Ordering::Relaxed);
            self.bar.inc(len as u64);
            return Ok(t);
        }
        let c = &self.plan.cells[cell];
        let st = &self.prepared.structures[&structure_key(&c.case)];
        let samples: Vec<u64> = (lo..hi).collect();
        let rows: Vec<Row> = samples
            .par_chunks(LOCKSTEP_SAMPLES)
            .flat_map_iter(|ss| {
                let r = run_samples(c, st, &self.wind, self.plan.seed, ss);
                self.bar.inc(ss.len() as u64);
                r
            })
            .collect();
        self.ran.fetch_add(rows.len(), Ordering::Relaxed);
        let table = rows_to_table(self.plan, &rows)?;
        write_parquet(&path, &table, &[]).map_err(|e| VbcvError::from_write(&path, e))?;
        Ok(table)
    }

    /// The cell's point verdict `safe` and its confidence verdict, exactly
    /// as `cells.parquet` will give them for these samples.
    fn judge(&self, cell: usize, t: &Table) -> Result<(bool, Verdict)> {
        let l = self
            .limits
            .get(cell as u64)
            .map(CellLimits::named)
            .unwrap_or_default();
        let cells = aggregate::aggregate_cells_at(t, &|_| l.clone(), self.plan.rule, {
            self.plan.confidence
        })
        .map_err(|e| VbcvError::Internal(format!("aggregate cell {cell}: {e}")))?;
        let safe = matches!(cells.column("safe"), Some(ColumnData::Bool(v)) if v[0]);
        let verdict = match cells.column("verdict") {
            Some(ColumnData::Str(v)) => Verdict::parse(&v[0]).unwrap_or(Verdict::Undecided),
            _ => Verdict::Undecided,
        };
        Ok((safe, verdict))
    }

    /// Runs the rounds of `cells` until each is decided or at `max`. All
    /// the cells' batches of a round run concurrently.
    fn evaluate(&mut self, cells: &[usize]) -> Result<()> {
        loop {
            let active: Vec<usize> = cells
                .iter()
                .copied()
                .filter(|c| !self.state.get(c).is_some_and(|s| s.done))
                .collect();
            if active.is_empty() {
                return Ok(());
            }
            self.rounds += 1;
            let batch = self.plan.batch as u64;
            let mut jobs = Vec::new();
            for &c in &active {
                let n = self.state.get(&c).map(|s| s.n).unwrap_or(0);
                let target = self.plan.sampling.next(n);
                let mut lo = n;
                while lo < target {
                    let hi = (lo + batch).min(target);
                    jobs.push((c, lo, hi));
                    lo = hi;
                }
            }
            let this = &*self;
            let tables: Vec<Table> = this.pool.install(|| {
                jobs.par_iter()
                    .map(|&(c, lo, hi)| this.batch(c, lo, hi))
                    .collect::<Result<Vec<_>>>()
            })?;
            for ((c, _, hi), t) in jobs.into_iter().zip(tables) {
                match self.state.get_mut(&c) {
                    Some(s) => {
                        s.table.append(&t).map_err(|e| {
                            VbcvError::Internal(format!("cell {c}: samples table: {e}"))
                        })?;
                        s.n = hi;
                    }
                    None => {
                        self.state.insert(
                            c,
                            CellState {
                                table: t,
                                n: hi,
                                done: false,
                                safe: false,
                                verdict: Verdict::Undecided,
                            },
                        );
                    }
                }
            }
            for c in active {
                let (safe, verdict) = self.judge(c, &self.state[&c].table)?;
                let max = self.plan.sampling.max;
                let s = self.state.get_mut(&c).expect("just run");
                s.safe = safe;
                s.verdict = verdict;
                s.done = verdict != Verdict::Undecided || s.n >= max;
            }
        }
    }
}

/// Run (this shard of) an adaptive or speed-limit sweep into `opts.out`,
/// whose lock is held and whose parts folder is stamped: rounds (or the
/// search), then `samples.parquet` in (cell, sample) order in chunks of
/// `batch` rows (what `merge` writes), the report, the manifest.
pub(super) fn run(
    plan: &SweepPlan,
    prepared: &PreparedSweep,
    opts: &SweepOptions,
    lock: FolderLock,
    notes: Vec<String>,
    start: std::time::Instant,
    limits: &CellLimits,
) -> Result<SweepOutcome> {
    let (si, sn) = opts.shard;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| VbcvError::Internal(format!("thread pool: {e}")))?;
    let threads = opts.threads.unwrap_or_else(|| pool.current_num_threads());
    let bar = if opts.progress && std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        indicatif::ProgressBar::new_spinner()
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {pos} samples ({per_sec})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    let mut engine = Engine {
        plan,
        prepared,
        opts,
        limits,
        pool,
        wind: crate::excitation::wind::WindSpectrumCache::new(),
        state: BTreeMap::new(),
        resumed: AtomicUsize::new(0),
        ran: AtomicUsize::new(0),
        rounds: 0,
        bar,
    };
    let search = match plan.mode {
        super::SweepMode::Grid => {
            let mine: Vec<usize> = (0..plan.cells.len()).filter(|c| c % sn == si).collect();
            engine.evaluate(&mine)?;
            None
        }
        super::SweepMode::SpeedLimit => Some(search(&mut engine, (si, sn))?),
    };
    engine.bar.finish_and_clear();
    // One table in (cell, sample) order.
    let mut samples = Table::new();
    for s in engine.state.values() {
        if samples.columns.is_empty() {
            samples = s.table.clone();
        } else {
            samples
                .append(&s.table)
                .map_err(|e| VbcvError::Internal(format!("samples table: {e}")))?;
        }
    }
    if samples.columns.is_empty() {
        samples = rows_to_table(plan, &[])?;
    }
    let staging = lock.stage()?;
    let sp = staging.path().join("samples.parquet");
    write_chunked(&sp, &samples, &samples_metadata(plan), plan.batch)?;
    let failed = match samples.column("status") {
        Some(ColumnData::Str(st)) => st.iter().filter(|s| s.as_str() != "ok").count(),
        _ => 0,
    };
    let mut set = vec!["samples.parquet".to_string()];
    let wall = start.elapsed().as_secs_f64();
    let (ran, resumed) = (engine.ran.into_inner(), engine.resumed.into_inner());
    let mut manifest = super::base_manifest(plan, prepared, limits, (si, sn), threads, &samples);
    manifest["sampling"] = serde_json::json!(plan.sampling);
    manifest["mode"] = serde_json::json!(plan.mode);
    let m = &mut manifest;
    m["samples_run"] = serde_json::json!(ran);
    m["samples_resumed"] = serde_json::json!(resumed);
    m["samples_failed"] = serde_json::json!(failed);
    m["wall_time_s"] = serde_json::json!(wall);
    m["samples_per_second"] = serde_json::json!(if wall > 0.0 { ran as f64 / wall } else { 0.0 });
    m["adaptive"] = adaptive_json(plan, &engine.state, engine.rounds);
    if let Some(s) = search {
        m["search"] = s;
    }
    if sn == 1 {
        set.extend(write_report(
            limits,
            plan.rule,
            plan.confidence,
            &plan.zone_indicators,
            &samples,
            staging.path(),
            &plan.name,
            None,
        )?);
        annotate(staging.path(), &manifest)?;
    }
    let files = commit_set(staging, manifest, set)?;
    let _ = std::fs::remove_dir_all(opts.out.join(".parts"));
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

/// Writes `t` as a Parquet file in chunks of `batch` rows: the row groups
/// `merge` writes, so a merged set of shards has the same bytes.
pub(super) fn write_chunked(
    path: &Path,
    t: &Table,
    meta: &[(String, String)],
    batch: usize,
) -> Result<()> {
    let werr = |e| VbcvError::from_write(path, e);
    let mut w = ParquetStreamWriter::create(path, &t.schema(), meta).map_err(werr)?;
    let chunk = batch.max(1);
    let mut lo = 0;
    while lo < t.rows() {
        let hi = (lo + chunk).min(t.rows());
        let idx: Vec<usize> = (lo..hi).collect();
        w.write_batch(&t.select_rows(&idx)).map_err(werr)?;
        lo = hi;
    }
    w.finish().map_err(werr)
}

/// `adaptive` in the manifest: the schedule, the rounds run, how many
/// cells ended at each count and how many stayed undecided at `max`.
fn adaptive_json(
    plan: &SweepPlan,
    state: &BTreeMap<usize, CellState>,
    rounds: usize,
) -> serde_json::Value {
    let mut by_count: BTreeMap<u64, u64> =
        plan.sampling.counts().into_iter().map(|n| (n, 0)).collect();
    let mut undecided = 0u64;
    let mut samples = 0u64;
    for s in state.values() {
        *by_count.entry(s.n).or_default() += 1;
        samples += s.n;
        if s.verdict == Verdict::Undecided {
            undecided += 1;
        }
    }
    serde_json::json!({
        "min": plan.sampling.min,
        "max": plan.sampling.max,
        "rounds": rounds,
        "cells_run": state.len(),
        "samples": samples,
        "cells_by_samples": by_count.iter().map(|(n, k)| (n.to_string(), serde_json::json!(k))).collect::<serde_json::Map<_, _>>(),
        "undecided_at_max": undecided,
    })
}

// ---------------------------------------------------------------------------
// The speed-limit search
// ---------------------------------------------------------------------------

/// What the search rests on, stated in the manifest and the tables.
pub const SEARCH_ASSUMPTION: &str = "a cell's verdict is monotone in speed: \
    unsafe at a speed v implies unsafe at every higher speed of its group";

/// The search for the first unsafe speed index `b` (the number of safe
/// speeds at the bottom, `m` when all are safe) of one group of `m`
/// speeds: cells `< lo` are known safe, cells `≥ hi` known unsafe.
#[derive(Clone, Debug)]
struct Search {
    m: usize,
    lo: usize,
    hi: usize,
    guess: usize,
    phase: Phase,
    step: usize,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// The guessed boundary's pair (the lowest cell at a guess of 0, the
    /// top two at a guess of m).
    Start,
    /// Galloping down from `hi`, steps doubling.
    Down,
    /// Galloping up from `lo`, steps doubling.
    Up,
    /// Bisection of `lo..hi`.
    Bisect,
}

impl Search {
    fn new(m: usize, guess: usize) -> Self {
        Search {
            m,
            lo: 0,
            hi: m,
            guess: guess.min(m),
            phase: Phase::Start,
            step: 1,
        }
    }

    fn done(&self) -> bool {
        self.lo >= self.hi
    }

    /// The speed indices to visit next (none when done).
    fn probes(&self) -> Vec<usize> {
        if self.done() {
            return Vec::new();
        }
        match self.phase {
            Phase::Start => match self.guess {
                0 => vec![0],
                // "All safe" is checked on the top two speeds, not the top
                // one alone: a resonance just below the top speed (unsafe
                // there, safe at the top) is then seen and reported as a
                // contradiction instead of passing as an all-safe group.
                g if g == self.m && g >= 2 => vec![g - 2, g - 1],
                g if g == self.m => vec![g - 1],
                g => vec![g - 1, g],
            },
            Phase::Down => vec![self.hi.saturating_sub(self.step).max(self.lo)],
            Phase::Up => vec![(self.lo + self.step - 1).min(self.hi - 1)],
            Phase::Bisect => vec![(self.lo + self.hi) / 2],
        }
    }

    /// Takes the point verdicts of the probes; returns the indices whose
    /// verdict contradicts the assumption (safe above a known unsafe one).
    fn update(&mut self, mut results: Vec<(usize, bool)>) -> Vec<usize> {
        results.sort_unstable();
        let (lo0, hi0) = (self.lo, self.hi);
        let mut contradictions = Vec::new();
        for (i, safe) in results {
            if safe {
                if i >= self.hi {
                    contradictions.push(i);
                } else {
                    self.lo = self.lo.max(i + 1);
                }
            } else {
                self.hi = self.hi.min(i);
                // An unsafe speed below a safe one: the lower wins, as in
                // the exhaustive table (the safe one is not credited).
                self.lo = self.lo.min(self.hi);
            }
        }
        let (up, down) = (self.lo > lo0, self.hi < hi0);
        self.phase = match (self.phase, up, down) {
            (Phase::Start, true, false) => Phase::Up,
            (Phase::Start, false, true) => Phase::Down,
            (Phase::Down, false, true) | (Phase::Up, true, false) => {
                self.step *= 2;
                self.phase
            }
            _ => Phase::Bisect,
        };
        contradictions
    }
}

/// Groups of cells equal but for the speed (each sorted by speed), and
/// chains of groups along the wind axis (or PGA, when the wind does not
/// vary): a group's search starts from the limit its predecessor found.
struct Layout {
    groups: Vec<Vec<usize>>,
    chains: Vec<Vec<usize>>,
    chain_axis: Option<&'static str>,
}

fn layout(plan: &SweepPlan) -> Layout {
    let text = |c: &Coord| match c {
        Coord::Num(x) => format!("{:?}", x + 0.0),
        Coord::Text(s) => s.clone(),
    };
    let values = |axis: &str| {
        plan.cells
            .first()
            .map(|c| c.coords.iter().any(|(n, _)| n == axis))
            .unwrap_or(false)
            && plan
                .cells
                .iter()
                .filter_map(|c| {
                    c.coords
                        .iter()
                        .find(|(n, _)| n == axis)
                        .map(|(_, v)| text(v))
                })
                .collect::<std::collections::BTreeSet<_>>()
                .len()
                >= 2
    };
    let chain_axis = ["wind", "pga"].into_iter().find(|a| values(a));
    let mut groups: BTreeMap<Vec<String>, Vec<usize>> = BTreeMap::new();
    for (i, c) in plan.cells.iter().enumerate() {
        let key = c
            .coords
            .iter()
            .filter(|(n, _)| n != "speed")
            .map(|(n, v)| format!("{n}={}", text(v)))
            .collect();
        groups.entry(key).or_default().push(i);
    }
    let speed = |i: usize| {
        plan.cells[i]
            .case
            .vehicles
            .first()
            .map(|v| v.speed)
            .unwrap_or(f64::NAN)
    };
    let mut groups: Vec<Vec<usize>> = groups.into_values().collect();
    for g in &mut groups {
        g.sort_by(|&a, &b| speed(a).total_cmp(&speed(b)));
    }
    groups.sort_by_key(|g| g.iter().copied().min().unwrap_or(0));
    // Chains: groups equal but for the chain axis, ordered by its value.
    let chain_value = |g: &[usize]| -> f64 {
        chain_axis
            .and_then(|a| plan.cells[g[0]].coords.iter().find(|(n, _)| n == a))
            .map(|(_, v)| match v {
                Coord::Num(x) => *x,
                Coord::Text(_) => f64::NAN,
            })
            .unwrap_or(0.0)
    };
    let mut chains: BTreeMap<Vec<String>, Vec<usize>> = BTreeMap::new();
    for (gi, g) in groups.iter().enumerate() {
        let key = plan.cells[g[0]]
            .coords
            .iter()
            .filter(|(n, _)| n != "speed" && Some(n.as_str()) != chain_axis)
            .map(|(n, v)| format!("{n}={}", text(v)))
            .collect();
        chains.entry(key).or_default().push(gi);
    }
    let mut chains: Vec<Vec<usize>> = chains.into_values().collect();
    for ch in &mut chains {
        ch.sort_by(|&a, &b| chain_value(&groups[a]).total_cmp(&chain_value(&groups[b])));
    }
    chains.sort_by_key(|ch| groups[ch[0]][0]);
    Layout {
        groups,
        chains,
        chain_axis,
    }
}

/// One chain's progress: the position of its current group and the
/// search in it.
struct ChainRun {
    groups: Vec<usize>,
    pos: usize,
    search: Option<Search>,
    guess: usize,
}

/// The speed-limit search of this shard's chains (shard = chain index mod
/// n): in waves, every chain's next probes run together; a finished group
/// passes its boundary on as the next group's guess. Returns the
/// manifest's `search` entry.
fn search(engine: &mut Engine<'_>, (si, sn): (usize, usize)) -> Result<serde_json::Value> {
    let plan = engine.plan;
    let lay = layout(plan);
    let mut runs: Vec<ChainRun> = lay
        .chains
        .iter()
        .enumerate()
        .filter(|(i, _)| i % sn == si)
        .map(|(_, ch)| ChainRun {
            groups: ch.clone(),
            pos: 0,
            search: None,
            guess: usize::MAX,
        })
        .collect();
    let mut contradictions = Vec::new();
    let (mut waves, mut groups_done) = (0usize, 0usize);
    loop {
        let mut wave: Vec<(usize, Vec<usize>)> = Vec::new();
        for (ri, r) in runs.iter_mut().enumerate() {
            while r.pos < r.groups.len() {
                let m = lay.groups[r.groups[r.pos]].len();
                let s = r.search.get_or_insert_with(|| Search::new(m, r.guess));
                let p = s.probes();
                if !p.is_empty() {
                    wave.push((ri, p));
                    break;
                }
                r.guess = s.lo;
                r.search = None;
                r.pos += 1;
                groups_done += 1;
            }
        }
        if wave.is_empty() {
            break;
        }
        waves += 1;
        let cells: Vec<usize> = wave
            .iter()
            .flat_map(|(ri, p)| {
                let g = &lay.groups[runs[*ri].groups[runs[*ri].pos]];
                p.iter().map(|&i| g[i]).collect::<Vec<_>>()
            })
            .collect();
        engine.evaluate(&cells)?;
        for (ri, p) in wave {
            let r = &mut runs[ri];
            let g = &lay.groups[r.groups[r.pos]];
            let results = p.iter().map(|&i| (i, engine.state[&g[i]].safe)).collect();
            let s = r.search.as_mut().expect("searching");
            for i in s.update(results) {
                let c = &plan.cells[g[i]];
                contradictions.push(serde_json::json!({
                    "cell": g[i],
                    "coordinates": c.describe(),
                    "detail": "safe at a speed above a visited unsafe speed of its group (not credited)",
                }));
            }
        }
    }
    let visited = engine.state.len();
    let samples: u64 = engine.state.values().map(|s| s.n).sum();
    let n = plan.cells.len() as u64;
    Ok(serde_json::json!({
        "assumption": SEARCH_ASSUMPTION,
        "chain_axis": lay.chain_axis,
        "groups": groups_done,
        "waves": waves,
        "cells_visited": visited,
        "samples": samples,
        "exhaustive_cells": n,
        "exhaustive_samples_min": n * plan.sampling.min,
        "exhaustive_samples_max": n * plan.sampling.max,
        "contradictions": contradictions,
    }))
}

// ---------------------------------------------------------------------------
// Merge and report
// ---------------------------------------------------------------------------

/// Whether a manifest is of an adaptive or speed-limit sweep (its shards
/// own whole cells or chains, and its cells' counts vary).
pub(super) fn is_adaptive_manifest(m: &serde_json::Value) -> bool {
    m["mode"] == "speed-limit"
        || m["sampling"]["min"]
            .as_u64()
            .is_some_and(|lo| Some(lo) != m["sampling"]["max"].as_u64())
}

/// Checks the shards of an adaptive sweep: every shard `i/n` of one `n`
/// exactly once, and each cell's samples `0..k` with `k` a count of the
/// schedule. `order` sorts the rows by (cell, sample).
pub(super) fn check_merge(
    manifests: &[serde_json::Value],
    cell: &[u64],
    sample: &[u64],
    order: &[usize],
) -> Result<()> {
    let bad = |reason: String| VbcvError::Invalid {
        file: std::path::PathBuf::from("vbcv merge"),
        key: "DIR".into(),
        value: format!("{} folder(s)", manifests.len()),
        reason,
    };
    let mut seen = Vec::new();
    let mut total = None;
    for m in manifests {
        let s = m["shard"].as_str().unwrap_or("?");
        let parsed = s
            .split_once('/')
            .and_then(|(i, n)| Some((i.parse::<usize>().ok()?, n.parse::<usize>().ok()?)));
        let Some((i, n)) = parsed else {
            return Err(bad(format!("shard {s:?} is not i/n")));
        };
        if *total.get_or_insert(n) != n {
            return Err(bad(format!(
                "shards of {} and of {n} parts",
                total.unwrap_or(0)
            )));
        }
        if seen.contains(&i) {
            return Err(bad(format!("shard {i}/{n} is given twice")));
        }
        seen.push(i);
    }
    let n = total.unwrap_or(0);
    if seen.len() != n {
        let missing: Vec<String> = (0..n)
            .filter(|i| !seen.contains(i))
            .map(|i| format!("{i}/{n}"))
            .collect();
        return Err(bad(format!(
            "shard(s) {} missing: an adaptive sweep's shards own whole cells",
            missing.join(", ")
        )));
    }
    let sampling: Sampling = Sampling {
        min: manifests[0]["sampling"]["min"].as_u64().unwrap_or(1),
        max: manifests[0]["sampling"]["max"].as_u64().unwrap_or(1),
    };
    let counts = sampling.counts();
    let mut k = 0usize;
    while k < order.len() {
        let c = cell[order[k]];
        let mut j = k;
        while j < order.len() && cell[order[j]] == c {
            if sample[order[j]] != (j - k) as u64 {
                return Err(bad(format!(
                    "cell {c} lacks sample {} (or holds it twice)",
                    j - k
                )));
            }
            j += 1;
        }
        if !counts.contains(&((j - k) as u64)) {
            return Err(bad(format!(
                "cell {c} holds {} samples, not a count of the schedule {counts:?}",
                j - k
            )));
        }
        k = j;
    }
    Ok(())
}

/// The merged manifest's `adaptive` and `search` entries: the shards'
/// counts summed, their contradictions joined.
pub(super) fn merge_manifest(mm: &mut serde_json::Value, manifests: &[serde_json::Value]) {
    let sum = |sec: &str, key: &str| -> u64 {
        manifests.iter().filter_map(|m| m[sec][key].as_u64()).sum()
    };
    for key in ["rounds", "cells_run", "samples", "undecided_at_max"] {
        mm["adaptive"][key] = serde_json::json!(sum("adaptive", key));
    }
    let mut by: BTreeMap<String, u64> = BTreeMap::new();
    for m in manifests {
        if let Some(o) = m["adaptive"]["cells_by_samples"].as_object() {
            for (k, v) in o {
                *by.entry(k.clone()).or_default() += v.as_u64().unwrap_or(0);
            }
        }
    }
    let mut by: Vec<(u64, u64)> = by
        .into_iter()
        .map(|(k, v)| (k.parse().unwrap_or(0), v))
        .collect();
    by.sort_unstable();
    mm["adaptive"]["cells_by_samples"] = by
        .into_iter()
        .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
        .collect::<serde_json::Map<_, _>>()
        .into();
    if mm["mode"] == "speed-limit" {
        for key in ["groups", "waves", "cells_visited", "samples"] {
            mm["search"][key] = serde_json::json!(sum("search", key));
        }
        let all: Vec<serde_json::Value> = manifests
            .iter()
            .filter_map(|m| m["search"]["contradictions"].as_array())
            .flatten()
            .cloned()
            .collect();
        mm["search"]["contradictions"] = serde_json::Value::Array(all);
    }
}

/// In speed-limit mode, appends to `dir/speed_limits.md` what the table
/// rests on: the visited cells, the assumption and its contradictions.
pub(super) fn annotate(dir: &Path, manifest: &serde_json::Value) -> Result<()> {
    if manifest["mode"] != "speed-limit" {
        return Ok(());
    }
    let p = dir.join("speed_limits.md");
    let mut text = std::fs::read_to_string(&p).map_err(|e| VbcvError::Io {
        path: p.clone(),
        source: e,
    })?;
    let s = &manifest["search"];
    let list: Vec<String> = s["contradictions"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|c| format!("- {}", c["coordinates"].as_str().unwrap_or("?")))
                .collect()
        })
        .unwrap_or_default();
    text.push_str(&format!(
        "\n## Speed-limit search\n\nThis table comes from the speed-limit search \
         (`[sweep] mode = \"speed-limit\"`): only the cells the search visited were run, \
         {} of {} cells with {} samples (every cell would take {} to {} samples). \
         It assumes that {}. Columns about cells below the limit (`limit_decided`, \
         `max_decided_safe_speed_mps`) refer to the visited cells only.\n\n\
         Visited cells that contradict the assumption: {}\n",
        s["cells_visited"],
        s["exhaustive_cells"],
        s["samples"],
        s["exhaustive_samples_min"],
        s["exhaustive_samples_max"],
        SEARCH_ASSUMPTION,
        if list.is_empty() {
            "none.".to_string()
        } else {
            format!("\n\n{}", list.join("\n"))
        }
    ));
    write_atomic(&p, text.as_bytes()).map_err(|e| VbcvError::from_write(&p, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The search finds the first unsafe index of every monotone group
    /// from every guess, visiting few cells.
    #[test]
    fn the_search_finds_every_boundary_from_every_guess() {
        let mut worst = 0;
        for m in 1..=12 {
            for b in 0..=m {
                for guess in 0..=m {
                    let mut s = Search::new(m, guess);
                    let mut visits = 0;
                    while !s.done() {
                        let p = s.probes();
                        visits += p.len();
                        assert!(visits <= 2 * m, "m {m} b {b} guess {guess}");
                        let c = s.update(p.iter().map(|&i| (i, i < b)).collect());
                        assert!(c.is_empty());
                    }
                    assert_eq!(s.lo, b, "m {m} b {b} guess {guess}");
                    if m == 9 {
                        worst = worst.max(visits);
                    }
                    if guess == b && m == 9 {
                        assert!(visits <= 2, "a right guess costs at most the pair");
                    }
                }
            }
        }
        assert!(worst <= 7, "worst case over 9 speeds: {worst} cells");
    }

    #[test]
    fn a_pair_against_the_assumption_is_reported() {
        let mut s = Search::new(9, 4);
        assert_eq!(s.probes(), vec![3, 4]);
        let c = s.update(vec![(3, false), (4, true)]);
        assert_eq!(c, vec![4]);
        assert_eq!(s.hi, 3);
    }

    #[test]
    fn an_all_safe_guess_checks_the_top_two_speeds() {
        // A resonance just below the top (unsafe at 18 m/s, safe at 20):
        // the warm start's "all safe" is not taken on the top cell alone.
        let mut s = Search::new(9, 9);
        assert_eq!(s.probes(), vec![7, 8]);
        let c = s.update(vec![(7, false), (8, true)]);
        assert_eq!(c, vec![8]);
        assert_eq!(s.hi, 7);
        assert!(!s.done());
        assert_eq!(Search::new(1, 1).probes(), vec![0]);
    }

    #[test]
    fn the_schedule_doubles_up_to_max() {
        let s = Sampling { min: 10, max: 200 };
        assert_eq!(s.counts(), vec![10, 20, 40, 80, 160, 200]);
        assert_eq!(Sampling { min: 5, max: 5 }.counts(), vec![5]);
    }
}
