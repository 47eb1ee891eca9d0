//! The `vbcv` command line: a thin layer over the library.
//!
//! Exit codes: 0 success; 1 unexpected internal error; 2 bad input or a
//! model that cannot be analysed (nothing is written); 3 an output that
//! could not be written.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use vbcv::VbcvError;
use vbcv::input::{Case, load_case};
use vbcv::prepare::{PreparedBridge, prepare_bridge};
use vbcv::reduction::modal::{ModalBasis, ModeRequest, modal_analysis};
use vbcv::reduction::statics::{RailPointLoad, rail_load_vector, solve_static};

#[derive(Parser)]
#[command(name = "vbcv", version, about = "Vehicle–bridge coupled vibration: parametric safety-envelope sweeps", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate an input file and print what it would run.
    #[command(after_help = "Example:\n  vbcv check grids/act_truss_rigid.toml")]
    Check {
        /// The TOML input file.
        file: PathBuf,
    },
    /// Natural frequencies and mode directions of the bridge.
    #[command(
        after_help = "Examples:\n  vbcv modes grids/act_truss_rigid.toml --count 20\n  vbcv modes grids/beam.toml --max-frequency 50 --json"
    )]
    Modes {
        /// The TOML input file.
        file: PathBuf,
        /// Number of lowest modes.
        #[arg(long, conflicts_with = "max_frequency")]
        count: Option<usize>,
        /// All modes up to this frequency (Hz).
        #[arg(long)]
        max_frequency: Option<f64>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Static mid-span deflections under the point loads, or under the
    /// case's vehicles parked at mid-span.
    #[command(after_help = "Example:\n  vbcv static grids/act_truss_rigid.toml --json")]
    Static {
        /// The TOML input file.
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Run one coupled simulation and write its time histories, summary and
    /// plots.
    #[command(
        after_help = "Example:\n  vbcv run grids/reference_crossing.toml --out results/reference_crossing"
    )]
    Run {
        /// The TOML input file.
        file: PathBuf,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Monte Carlo sample index for the random excitations.
        #[arg(long, default_value_t = 0)]
        sample: u64,
    },
    /// Draw one sample of every excitation of a case and write it to
    /// Parquet with SVG plots (profiles, PSDs, wind, coherence, ground
    /// motion).
    #[command(
        after_help = "Example:\n  vbcv excitation grids/all_excitations.toml --out results/excitation --sample 3"
    )]
    Excitation {
        /// The TOML input file.
        file: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Monte Carlo sample index.
        #[arg(long, default_value_t = 0)]
        sample: u64,
    },
    /// The discretisation probe: one Monte Carlo sample run at the case's
    /// settings, with the bridge's modal cut-off doubled and with dt
    /// halved, and each indicator's relative change. A grid file probes
    /// the cells a sweep probes (per distinct bridge, cut-off, dt and
    /// contact, the fastest cell; every cell with --every-cell) and its
    /// `[sweep] convergence_samples`, against its `[sweep]
    /// convergence_tolerance`; it exits 1 when a probe is not converged.
    #[command(
        after_help = "Examples:\n  vbcv converge grids/all_excitations.toml\n  vbcv converge grids/nightly.toml --sample 2\n  vbcv converge grids/paper_wind.toml --every-cell --samples 3"
    )]
    Converge {
        /// A case or grid file.
        file: PathBuf,
        /// Monte Carlo sample index (the first, with --samples).
        #[arg(long, default_value_t = 0)]
        sample: u64,
        /// How many consecutive samples to probe [a grid's
        /// `convergence_samples`, else 1].
        #[arg(long)]
        samples: Option<u64>,
        /// Probe every cell of a grid (one line each), not only the cells a
        /// sweep probes.
        #[arg(long)]
        every_cell: bool,
    },
    /// Run a parametric sweep: cells × Monte Carlo samples on a thread pool,
    /// with samples.parquet, cells.parquet, speed-limit tables, safety-zone
    /// plots and a manifest.
    #[command(
        after_help = "Examples:\n  vbcv sweep grids/quick.toml --out results/quick\n  vbcv sweep grids/paper_wind.toml --threads 2 --shard 0/4 --out shard0\n  vbcv sweep grids/paper_wind.toml --out results/paper_wind --resume"
    )]
    Sweep {
        /// The grid file.
        file: PathBuf,
        /// Output folder [results/<grid name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads [all cores].
        #[arg(long)]
        threads: Option<usize>,
        /// Run only shard i of n (items with index mod n = i), e.g. 0/4.
        #[arg(long, default_value = "0/1")]
        shard: String,
        /// Keep the finished batches of an interrupted run.
        #[arg(long)]
        resume: bool,
        /// Only validate the grid and print the plan.
        #[arg(long)]
        dry_run: bool,
    },
    /// Join the shard folders of a sweep into the files an unsharded run
    /// writes.
    #[command(
        after_help = "Example:\n  vbcv merge shard0 shard1 shard2 shard3 --out results/paper_wind"
    )]
    Merge {
        /// Shard folders.
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Regenerate the tables and plots of a sweep folder from its Parquet.
    #[command(after_help = "Example:\n  vbcv report results/quick")]
    Report {
        /// The sweep folder.
        dir: PathBuf,
    },
    /// Set the paper's Tables 3–5, Figs. 11–14 and speed limits beside
    /// vbcv's committed paper sweeps (results/paper_validation, paper_wind,
    /// paper_seismic) in REPORT.md with its SVGs.
    #[command(after_help = "Example:\n  vbcv paper-report --out results/paper")]
    PaperReport {
        /// Output folder for REPORT.md, table3.csv and the SVGs.
        #[arg(long, default_value = "results/paper")]
        out: PathBuf,
        /// Project root holding results/paper_* and grids/.
        #[arg(long, default_value = ".")]
        root: PathBuf,
    },
    /// Write the assembled model as JSON (to stdout, or to --out).
    #[command(
        after_help = "Example:\n  vbcv export-model grids/act_truss_lrb.toml --out model.json"
    )]
    ExportModel {
        /// The TOML input file.
        file: PathBuf,
        /// Output path (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write the 1:SCALE scale-model case of a prototype case by dynamic
    /// similitude (paper §4.1, Table 2: c_l = 1/SCALE, c_E = 1, c_t = c_v =
    /// c_l^1/2, c_a = 1); a scaled track profile or ground-motion record is
    /// written next to it. Stochastic track irregularity, wind and
    /// synthetic ground motion are refused (not exactly scalable).
    #[command(
        after_help = "Example:\n  vbcv similitude grids/reference_crossing.toml --scale 30 --out /tmp/model.toml"
    )]
    Similitude {
        /// The prototype's TOML input file.
        file: PathBuf,
        /// Prototype/model length ratio (> 0), e.g. 30 for a 1:30 model.
        #[arg(long, allow_negative_numbers = true)]
        scale: f64,
        /// The model case to write (TOML).
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let code = e
                .downcast_ref::<VbcvError>()
                .map(|v| v.exit_code())
                .unwrap_or(1);
            eprintln!("error: {e:#}");
            ExitCode::from(code as u8)
        }
    }
}

fn prepared(case: &Case) -> anyhow::Result<PreparedBridge> {
    Ok(prepare_bridge(&case.bridge).map_err(|e| attach_file(e, case))?)
}

/// Errors from the model layer do not know the file; name it.
fn attach_file(e: VbcvError, case: &Case) -> VbcvError {
    e.in_file(&case.source)
}

/// Dispatch one subcommand to its function below.
fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Check { file } => check(&file),
        Command::Modes {
            file,
            count,
            max_frequency,
            json,
        } => modes(&file, count, max_frequency, json),
        Command::Static { file, json } => static_deflection(&file, json),
        Command::Run { file, out, sample } => run_case(&file, &out, sample),
        Command::Excitation { file, out, sample } => excitation(&file, &out, sample),
        Command::Converge {
            file,
            sample,
            samples,
            every_cell,
        } => converge(&file, sample, samples, every_cell),
        Command::Sweep {
            file,
            out,
            threads,
            shard,
            resume,
            dry_run,
        } => sweep(&file, out, threads, &shard, resume, dry_run),
        Command::Merge { dirs, out } => print_wrote(vbcv::sweep::merge(&dirs, &out)?),
        Command::Report { dir } => print_wrote(vbcv::sweep::report(&dir)?),
        Command::PaperReport { out, root } => {
            let r =
                vbcv::paper_report::write_paper_report(&vbcv::paper_report::PaperReportOptions {
                    root,
                    out,
                })?;
            print_wrote(r.files)
        }
        Command::ExportModel { file, out } => export_model(&file, out),
        Command::Similitude { file, scale, out } => {
            let case = load_case(&file)?;
            for p in vbcv::similitude::write_scaled_case(&case, scale, &out)? {
                eprintln!("wrote {}", p.display());
            }
            Ok(())
        }
    }
}

/// Load a case file and prepare its bridge: the first step of every
/// subcommand that works on one case.
fn load_prepared(file: &std::path::Path) -> anyhow::Result<(Case, PreparedBridge)> {
    let case = load_case(file)?;
    let b = prepared(&case)?;
    Ok((case, b))
}

/// Print `wrote <path>` for each written file, on stdout.
fn print_wrote(files: Vec<PathBuf>) -> anyhow::Result<()> {
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// `vbcv check`: validate a case and print what it would run.
fn check(file: &std::path::Path) -> anyhow::Result<()> {
    let (case, b) = load_prepared(file)?;
    println!("{}: valid", file.display());
    println!("  bridge: {}", b.model.description);
    println!(
        "  {} nodes, {} elements, {} DOFs, {} line(s), span {} m",
        b.model.nodes.len(),
        b.model.elements.len(),
        b.assembled.dof_map.len(),
        b.model.line_count(),
        b.model.span
    );
    for (i, v) in case.vehicles.iter().enumerate() {
        println!(
            "  vehicle {}: {} on line {}, {:?}, {} m/s from x = {} m",
            i + 1,
            vehicle_name(&v.model),
            v.line,
            v.direction,
            v.speed,
            v.entry_position
        );
    }
    println!(
        "  solver: dt = {} s, bridge modes up to {}",
        case.solver.dt,
        mode_text(&case)
    );
    Ok(())
}

/// `vbcv modes`: the bridge's modes as a table or JSON.
fn modes(
    file: &std::path::Path,
    count: Option<usize>,
    max_frequency: Option<f64>,
    json: bool,
) -> anyhow::Result<()> {
    let (case, b) = load_prepared(file)?;
    let request = match (count, max_frequency) {
        (Some(c), _) => ModeRequest::Count(c),
        (None, Some(f)) => {
            if !(f > 0.0 && f.is_finite()) {
                anyhow::bail!(VbcvError::Invalid {
                    file: file.to_path_buf(),
                    key: "--max-frequency".into(),
                    value: f.to_string(),
                    reason: "must be a positive frequency in Hz".into()
                });
            }
            ModeRequest::MaxFrequency(f)
        }
        (None, None) => match case.solver.modes {
            Some(c) => ModeRequest::Count(c),
            None => ModeRequest::MaxFrequency(case.solver.max_frequency_hz),
        },
    };
    let basis =
        modal_analysis(&b.model, &b.assembled, request).map_err(|e| attach_file(e, &case))?;
    let min = case.solver.min_mode_participation;
    let keep = vbcv::solver::coupled::participating_modes(&b.model, &b.assembled, &basis, min);
    let mut kept = vec![false; basis.len()];
    for &s in &keep {
        kept[s] = true;
    }
    if json {
        print_modes_json(&b, &basis, &kept)
    } else {
        print_modes_table(&b, &basis, &kept);
        println!(
            "a coupled run keeps {} of these {} modes (case.solver.min_mode_participation = {min}); the {} marked \"-\" take part too little and are carried statically by the residual flexibility",
            keep.len(),
            basis.len(),
            basis.len() - keep.len()
        );
        Ok(())
    }
}

/// The modes as pretty JSON on stdout.
fn print_modes_json(b: &PreparedBridge, basis: &ModalBasis, kept: &[bool]) -> anyhow::Result<()> {
    let modes: Vec<serde_json::Value> = basis
        .modes
        .iter()
        .zip(kept)
        .map(|(m, &kept)| {
            serde_json::json!({
                "index": m.index, "frequency_hz": m.frequency_hz, "direction": m.direction.name(),
                "damping_ratio": m.damping_ratio, "participating": kept,
                "effective_mass_kg": {"x": m.effective_mass[0], "y": m.effective_mass[1], "z": m.effective_mass[2]},
            })
        })
        .collect();
    let doc = serde_json::json!({"dofs": b.assembled.dof_map.len(), "modes": modes,
        "total_mass_kg": {"x": basis.total_mass[0], "y": basis.total_mass[1], "z": basis.total_mass[2]}});
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(())
}

/// The modes as a table with effective-mass percentages and their sums.
fn print_modes_table(b: &PreparedBridge, basis: &ModalBasis, kept: &[bool]) {
    println!(
        "{} — {} DOFs",
        b.model.description,
        b.assembled.dof_map.len()
    );
    println!(
        "{:>5} {:>11} {:>10} {:<13} {:>7} {:>8} {:>8} {:>8} {:>5}",
        "mode",
        "freq (Hz)",
        "period (s)",
        "direction",
        "ξ (%)",
        "Mx (%)",
        "My (%)",
        "Mz (%)",
        "kept"
    );
    let mut cum = [0.0; 3];
    for (m, &kept) in basis.modes.iter().zip(kept) {
        let pct: Vec<f64> = (0..3)
            .map(|d| 100.0 * m.effective_mass[d] / basis.total_mass[d].max(1e-300))
            .collect();
        for d in 0..3 {
            cum[d] += pct[d];
        }
        println!(
            "{:>5} {:>11.4} {:>10.4} {:<13} {:>7.2} {:>8.2} {:>8.2} {:>8.2} {:>5}",
            m.index,
            m.frequency_hz,
            1.0 / m.frequency_hz,
            m.direction.name(),
            100.0 * m.damping_ratio,
            pct[0],
            pct[1],
            pct[2],
            if kept { "yes" } else { "-" }
        );
    }
    println!(
        "cumulative effective mass: x {:.1} %, y {:.1} %, z {:.1} %",
        cum[0], cum[1], cum[2]
    );
}

/// `vbcv static`: mid-span deflections under the case's point loads or
/// parked vehicles.
fn static_deflection(file: &std::path::Path, json: bool) -> anyhow::Result<()> {
    let (case, b) = load_prepared(file)?;
    let (loads, what) = static_loads(&case, &b);
    if loads.is_empty() {
        anyhow::bail!(VbcvError::Invalid {
            file: file.to_path_buf(),
            key: "case.point_loads".into(),
            value: "[]".into(),
            reason: "nothing to load: add [[case.point_loads]] or [[case.vehicles]]".into()
        });
    }
    let f = rail_load_vector(&b.model, &b.assembled, &loads).map_err(|r| r.in_file(file))?;
    let r = solve_static(&b.model, &b.assembled, &f)?;
    let total: f64 = loads.iter().map(|l| l.vertical).sum();
    if json {
        let doc = serde_json::json!({
            "loads": what, "total_vertical_load_n": total,
            "midspan_vert_disp_m": r.midspan_vert_disp_m, "midspan_lat_disp_m": r.midspan_lat_disp_m,
            "span_m": b.model.span,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!("{} — static, {}", b.model.description, what);
    println!("total vertical load {:.1} kN", total / 1e3);
    for (i, (v, l)) in r
        .midspan_vert_disp_m
        .iter()
        .zip(&r.midspan_lat_disp_m)
        .enumerate()
    {
        println!(
            "line {}: mid-span vertical {:+.3} mm (L/{:.0}), lateral {:+.3} mm",
            i + 1,
            v * 1e3,
            b.model.span / v.abs().max(1e-300),
            l * 1e3
        );
    }
    Ok(())
}

/// `vbcv run`: one coupled simulation with its histories, summary and
/// plots.
fn run_case(file: &std::path::Path, out: &std::path::Path, sample: u64) -> anyhow::Result<()> {
    let (case, b) = load_prepared(file)?;
    let setup = vbcv::run::setup_run(&case, &b, vbcv::run::RunOptions::default())?;
    for w in &setup.warnings {
        eprintln!("warning: {w}");
    }
    let key = vbcv::excitation::seeding::SampleKey::single(case.seed, sample);
    let inputs = vbcv::run::RunInputs::draw(&case, &b, &setup, key)?;
    // Every input is read and valid: only now create the output
    // folder, and check it is writable before the long part.
    vbcv::io::run_output::ensure_writable(out)?;
    let r = vbcv::run::execute(&case, &b, &setup, &inputs, true)?;
    let summary = vbcv::run::summary_json(&case, &setup, &r);
    let loaded = case
        .vehicles
        .first()
        .map(|v| v.line as usize - 1)
        .unwrap_or(0);
    let meta = vec![
        (
            "engine".to_string(),
            format!("vbcv {}", env!("CARGO_PKG_VERSION")),
        ),
        ("case".to_string(), case.name.clone()),
        ("sample".to_string(), sample.to_string()),
        (
            "units".to_string(),
            "SI; y up, z lateral; accelerations absolute".to_string(),
        ),
    ];
    let files = vbcv::io::run_output::write_run_outputs(
        out,
        &r.history,
        loaded,
        case.vehicles.len(),
        &r.limits,
        &summary,
        &meta,
    )?;
    println!(
        "{}: {} in {:.2} s for {:.2} s simulated ({} steps, {} bridge modes)",
        case.name,
        summary["status"].as_str().unwrap_or("?"),
        r.wall_time_s,
        setup.duration,
        setup.steps,
        setup.basis.len()
    );
    for (name, v) in vbcv::safety::verdicts(&r.envelope, &r.limits).0 {
        println!(
            "  {:<28} {:>12.5e}  limit {:>10.4e}  {}",
            name,
            v.value,
            v.limit,
            if v.value.is_nan() {
                "not computed"
            } else if v.ok {
                "ok"
            } else {
                "EXCEEDED"
            }
        );
    }
    for f in files {
        println!("  wrote {}", f.display());
    }
    if let vbcv::solver::coupled::RunStatus::Diverged { t, reason } = &r.status {
        eprintln!("warning: the run diverged at t = {t:.4} s: {reason}");
    }
    Ok(())
}

/// `vbcv excitation`: one sample of every excitation, to Parquet and SVG.
fn excitation(file: &std::path::Path, out: &std::path::Path, sample: u64) -> anyhow::Result<()> {
    use vbcv::sample::{ExcitationGeometry, draw_excitations};
    let case = load_case(file)?;
    let g = ExcitationGeometry::from_case(&case)?;
    let s = draw_excitations(
        &case,
        &g,
        vbcv::excitation::seeding::SampleKey::single(case.seed, sample),
    )?;
    print_wrote(vbcv::io::excitation_report::write_excitation_report(
        &case, &g, &s, out,
    )?)
}

/// `vbcv sweep`: plan, set up, estimate and (unless `--dry-run`) run a
/// sweep. The checks run in this order so the first bad argument named is
/// the same as it always was.
fn sweep(
    file: &std::path::Path,
    out: Option<PathBuf>,
    threads: Option<usize>,
    shard: &str,
    resume: bool,
    dry_run: bool,
) -> anyhow::Result<()> {
    let plan = vbcv::sweep::plan_sweep(file)?;
    let (si, sn) = parse_shard(shard, file)?;
    let opts = vbcv::sweep::SweepOptions {
        out: out.unwrap_or_else(|| PathBuf::from("results").join(&plan.name)),
        threads,
        shard: (si, sn),
        resume,
        progress: true,
    };
    if threads == Some(0) {
        anyhow::bail!(VbcvError::Invalid {
            file: file.to_path_buf(),
            key: "--threads".into(),
            value: "0".into(),
            reason: "at least one thread (leave --threads out for all cores)".into(),
        });
    }
    print_sweep_plan(&plan, (si, sn));
    // Every structure and every cell's run is set up and checked
    // before anything is written.
    let prepared = vbcv::sweep::prepare_sweep_on(&plan, threads)?;
    for w in &prepared.warnings {
        eprintln!("warning: {w}");
    }
    // Estimate from one probe sample of the first cell, excitation
    // generation included, scaled by each cell's step count.
    let probe = vbcv::sweep::probe_sample(&plan, &prepared)?;
    let threads_n = threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let est = vbcv::sweep::estimate_seconds(&plan, &prepared, probe, threads_n, (si, sn));
    eprintln!(
        "estimate: {:.2} s per sample (cell 0), about {} on {} thread(s) ({} structure(s) set up in {:.1} s)",
        probe,
        human_duration(est),
        threads_n,
        prepared.structures_count,
        prepared.setup_time_s
    );
    if dry_run {
        return Ok(());
    }
    let o = vbcv::sweep::run_prepared(&plan, &prepared, &opts)?;
    println!(
        "{}: {} samples run, {} resumed, {} failed, in {:.1} s ({:.2} samples/s)",
        plan.name,
        o.samples_run,
        o.samples_resumed,
        o.failed,
        o.wall_time_s,
        o.samples_run as f64 / o.wall_time_s.max(1e-9)
    );
    for n in &o.notes {
        eprintln!("note: {n}");
    }
    for f in o.files {
        println!("  wrote {}", f.display());
    }
    Ok(())
}

/// The plan line on stderr: cells × samples (and this shard's share), or
/// the adaptive / speed-limit sample range.
fn print_sweep_plan(plan: &vbcv::sweep::SweepPlan, (si, sn): (usize, usize)) {
    let total = plan.cells.len() as u64 * plan.samples;
    let mine = total / sn as u64 + u64::from((si as u64) < total % sn as u64);
    if plan.sampling.is_adaptive() || plan.mode == vbcv::sweep::SweepMode::SpeedLimit {
        eprintln!(
            "{}: {} cells, {}–{} samples per cell in rounds{}, seed {} (the estimate below is for every cell at the most)",
            plan.name,
            plan.cells.len(),
            plan.sampling.min,
            plan.sampling.max,
            if plan.mode == vbcv::sweep::SweepMode::SpeedLimit {
                "; speed-limit search"
            } else {
                ""
            },
            plan.seed
        );
    } else {
        eprintln!(
            "{}: {} cells × {} samples = {} samples ({} in shard {}/{}), seed {}",
            plan.name,
            plan.cells.len(),
            plan.samples,
            total,
            mine,
            si,
            sn,
            plan.seed
        );
    }
}

/// `vbcv export-model`: the assembled model as JSON, to stdout or a file
/// (written to a temporary name and renamed, so a reader never sees half).
fn export_model(file: &std::path::Path, out: Option<PathBuf>) -> anyhow::Result<()> {
    let (_case, b) = load_prepared(file)?;
    let doc = vbcv::io::export::model_json(&b.model, &b.assembled);
    let text = serde_json::to_string_pretty(&doc)?;
    let Some(p) = out else {
        println!("{text}");
        return Ok(());
    };
    let tmp = p.with_extension("json.tmp");
    std::fs::write(&tmp, text.as_bytes())
        .map_err(|source| VbcvError::Io {
            path: tmp.clone(),
            source,
        })
        .with_context(|| format!("writing {}", p.display()))?;
    std::fs::rename(&tmp, &p).map_err(|source| VbcvError::Io {
        path: p.clone(),
        source,
    })?;
    eprintln!("wrote {}", p.display());
    Ok(())
}

/// `vbcv converge`: the probe of a case, or of the cells a grid's sweep
/// probes (or of every cell); an error (exit 1) when a grid's probe is not
/// converged.
fn converge(
    file: &std::path::Path,
    sample: u64,
    samples: Option<u64>,
    every_cell: bool,
) -> anyhow::Result<()> {
    use vbcv::excitation::seeding::SampleKey;
    let text = std::fs::read_to_string(file).map_err(|source| VbcvError::Input {
        path: file.to_path_buf(),
        source,
    })?;
    let is_grid = text
        .parse::<toml::Table>()
        .map(|t| t.contains_key("sweep"))
        .unwrap_or(false);
    if samples == Some(0) {
        return Err(VbcvError::Invalid {
            file: file.to_path_buf(),
            key: "--samples".into(),
            value: "0".into(),
            reason: "at least 1 sample to probe".into(),
        }
        .into());
    }
    let t0 = std::time::Instant::now();
    if !is_grid {
        if every_cell {
            anyhow::bail!("{}: --every-cell needs a grid file", file.display());
        }
        let case = load_case(file)?;
        let b = prepared(&case)?;
        for s in sample..sample + samples.unwrap_or(1) {
            let r = vbcv::convergence::probe_case(&case, &b, None, SampleKey::single(case.seed, s))
                .map_err(|e| attach_file(e, &case))?;
            println!("{}: sample {s}", case.name);
            print!("{}", r.table());
            println!(
                "largest change {:.2} % ({:.1} s)",
                100.0 * r.worst(),
                t0.elapsed().as_secs_f64()
            );
        }
        return Ok(());
    }
    let plan = vbcv::sweep::plan_sweep(file)?;
    let cases: Vec<&Case> = plan.cells.iter().map(|c| &c.case).collect();
    let cells = if every_cell {
        (0..plan.cells.len()).collect()
    } else {
        vbcv::convergence::probe_cells(&cases)
    };
    let n = samples.unwrap_or(plan.convergence_samples as u64);
    let tol = plan.convergence_tolerance;
    let (mut probes, mut failed, mut worst) = (0usize, 0usize, (0.0f64, String::new()));
    for i in cells {
        let cell = &plan.cells[i];
        let b = prepared(&cell.case)?;
        for s in sample..sample + n {
            let key = SampleKey {
                base_seed: plan.seed,
                cell: cell.index,
                sample: s,
            };
            let r = vbcv::convergence::probe_case(&cell.case, &b, None, key)
                .map_err(|e| attach_file(e, &cell.case))?;
            probes += 1;
            let warning = vbcv::sweep::convergence_warning(&plan, &r);
            failed += warning.is_some() as usize;
            if r.worst() > worst.0 {
                worst = (r.worst(), format!("{}, sample {s}", cell.describe()));
            }
            if every_cell {
                println!(
                    "{}, sample {s}: largest change {:.2} %{}",
                    cell.describe(),
                    100.0 * r.worst(),
                    warning.map_or(String::new(), |_| format!(
                        "  NOT CONVERGED: {}",
                        r.exceedances(tol).join("; ")
                    ))
                );
                continue;
            }
            println!("{}: {}, sample {s}", plan.name, cell.describe());
            print!("{}", r.table());
            match warning {
                Some(w) => println!("  NOT CONVERGED: {w}"),
                None => println!(
                    "  converged: every change within {} % (largest {:.2} %)",
                    100.0 * tol,
                    100.0 * r.worst()
                ),
            }
        }
    }
    println!(
        "{probes} probe(s), {failed} not converged to {} %; largest change {:.2} % ({}) ({:.1} s)",
        100.0 * tol,
        100.0 * worst.0,
        worst.1,
        t0.elapsed().as_secs_f64()
    );
    if failed > 0 {
        anyhow::bail!(
            "{}: {failed} of {probes} probe(s) not converged to {} %",
            file.display(),
            100.0 * tol
        );
    }
    Ok(())
}

fn parse_shard(text: &str, file: &std::path::Path) -> anyhow::Result<(usize, usize)> {
    let bad = || VbcvError::Invalid {
        file: file.to_path_buf(),
        key: "--shard".into(),
        value: text.into(),
        reason: "expected i/n with 0 ≤ i < n, e.g. 0/4".into(),
    };
    let (a, b) = text.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad().into());
    }
    Ok((i, n))
}

/// Seconds as a readable duration (s, min, h, days).
fn human_duration(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 172_800.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} days", s / 86_400.0)
    }
}

fn mode_text(case: &Case) -> String {
    match case.solver.modes {
        Some(c) => format!("{c} modes"),
        None => format!("{} Hz", case.solver.max_frequency_hz),
    }
}

fn vehicle_name(m: &vbcv::input::VehicleModel) -> &'static str {
    match m {
        vbcv::input::VehicleModel::MovingForce(_) => "moving force",
        vbcv::input::VehicleModel::SprungMass(_) => "sprung mass",
        vbcv::input::VehicleModel::ContainerVehicle(_) => "container vehicle",
    }
}

/// The case's point loads, or its vehicles parked with their centres at
/// mid-span (each axle's load split equally between the rails).
fn static_loads(case: &Case, b: &PreparedBridge) -> (Vec<RailPointLoad>, String) {
    if !case.point_loads.is_empty() {
        return (
            case.point_loads.clone(),
            format!("{} point load(s)", case.point_loads.len()),
        );
    }
    let loads = vbcv::loads::parked_vehicle_loads(case, &b.model, None);
    let n = case.vehicles.len();
    (
        loads,
        format!("{n} vehicle(s) parked at mid-span as axle loads"),
    )
}
