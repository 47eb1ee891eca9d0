//! Coupled-run benchmark (issue: coupled simulation): the reference
//! crossing (two container vehicles, double running at 20 m/s, the whole
//! crossing, dt = 1 ms) on one core, and the cost per step against the
//! number of retained bridge modes (50, 100, 200); and the wheel–rail
//! contact: the kinematic against the elastic one per step, at the
//! sweeps' settings (modes to 20 Hz, dt = 1 ms, every excitation but the
//! earthquake).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

use vbcv::excitation::seeding::SampleKey;
use vbcv::input::load_case;
use vbcv::prepare::prepare_bridge;
use vbcv::run::{RunInputs, RunOptions, execute, setup_run};

fn bench_coupled(c: &mut Criterion) {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/reference_crossing.toml");
    let mut case = load_case(&path).expect("reference case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let mut group = c.benchmark_group("coupled");
    // Thirty samples: this shared 2-core machine has bursts of noise, and
    // the median of ten is at their mercy.
    group.sample_size(30);
    group.measurement_time(Duration::from_secs(15));
    let setup = bench_run(&mut group, "reference_crossing", &case, &bridge);
    eprintln!(
        "reference crossing: {} steps, {:.3} s simulated, {} modes",
        setup.steps,
        setup.duration,
        setup.basis.len()
    );
    // The same crossing with every mode below the cut-off (no
    // participation test, docs/DESIGN.md §3.3): what the participating
    // modes save.
    let mut every = case.clone();
    every.solver.min_mode_participation = 0.0;
    let setup = bench_run(&mut group, "reference_crossing_every_mode", &every, &bridge);
    eprintln!(
        "reference crossing, every mode: {} modes",
        setup.basis.len()
    );
    // Cost per step against the number of modes (fixed small dt so that
    // every count is admissible; every mode kept, so the count is exact).
    case.solver.dt = 2.0e-4;
    case.solver.min_mode_participation = 0.0;
    case.solver.duration = Some(0.4);
    for modes in [50usize, 100, 200] {
        case.solver.modes = Some(modes);
        let name = format!("steps_2000_modes_{modes}");
        let setup = bench_run(&mut group, &name, &case, &bridge);
        eprintln!(
            "{modes} modes: highest {:.1} Hz, {} steps",
            setup
                .basis
                .modes
                .last()
                .map(|m| m.frequency_hz)
                .unwrap_or(0.0),
            setup.steps
        );
    }
    group.finish();
    bench_contact(c);
}

/// Benchmark `name`: one run of `case` (sample 0 of seed 1, drawn once)
/// per iteration; returns its setup for the caller to describe.
fn bench_run(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    case: &vbcv::input::Case,
    bridge: &vbcv::prepare::PreparedBridge,
) -> vbcv::run::RunSetup {
    let setup = setup_run(case, bridge, RunOptions::default()).expect("setup");
    let inputs = RunInputs::draw(case, bridge, &setup, SampleKey::single(1, 0)).expect("inputs");
    group.bench_function(name, |b| {
        b.iter(|| {
            black_box(
                execute(case, bridge, &setup, &inputs, false)
                    .expect("runs")
                    .envelope
                    .bridge_vert_acc_mps2,
            )
        })
    });
    setup
}

/// Kinematic against elastic contact, the same crossing and draws: 2000
/// steps each (the per-step cost is the time / 2000).
fn bench_contact(c: &mut Criterion) {
    use vbcv::input::ContactModel;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/quick.toml");
    let plan = vbcv::sweep::plan_sweep(&path).expect("quick grid");
    let mut case = plan.cells.last().expect("a cell").case.clone();
    case.solver.max_frequency_hz = 20.0;
    case.solver.dt = 1.0e-3;
    case.solver.duration = Some(2.0);
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let mut group = c.benchmark_group("contact");
    group.sample_size(20);
    group.measurement_time(Duration::from_secs(10));
    for (name, contact) in [
        ("kinematic", ContactModel::Kinematic),
        ("elastic", ContactModel::Elastic),
    ] {
        case.solver.contact = contact;
        let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
        let inputs =
            RunInputs::draw(&case, &bridge, &setup, SampleKey::single(1, 0)).expect("inputs");
        group.bench_function(format!("steps_2000_{name}"), |b| {
            b.iter(|| {
                black_box(
                    execute(&case, &bridge, &setup, &inputs, false)
                        .expect("runs")
                        .envelope
                        .wheel_load_reduction,
                )
            })
        });
    }
    group.finish();
}

/// The reference crossing on LRB supports, bilinear against
/// equivalent-linear bearings (issue 11: at most 1.5× per step), calm and
/// under El Centro at 0.35 g (lateral, strongest shaking on the span),
/// where the bearings yield.
fn bench_lrb(c: &mut Criterion) {
    use vbcv::input::BridgeSpec;
    use vbcv::model::act_truss::SupportType;
    use vbcv::model::bearing::LrbModel;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let base = load_case(&root.join("grids/reference_crossing.toml")).expect("reference case");
    let mut group = c.benchmark_group("lrb");
    group.sample_size(20);
    group.measurement_time(Duration::from_secs(10));
    for seismic in [false, true] {
        for model in [LrbModel::EquivalentLinear, LrbModel::Bilinear] {
            let mut case = base.clone();
            if let BridgeSpec::ActTruss(p) = &mut case.bridge {
                p.support = SupportType::Lrb;
                p.lrb.model = model;
            }
            if seismic {
                // Paths are resolved when a case is loaded: give it whole.
                let rec = root.join("grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2");
                let s: vbcv::input::SeismicSpec = toml::from_str(&format!(
                    "record = {:?}\npga_g = 0.35\ndirection = \"lateral\"\nonset = \"peak-on-span\"",
                    rec.display().to_string()
                ))
                .expect("seismic");
                case.seismic = Some(s);
            }
            let bridge = prepare_bridge(&case.bridge).expect("bridge");
            let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
            let inputs =
                RunInputs::draw(&case, &bridge, &setup, SampleKey::single(1, 0)).expect("inputs");
            let name = format!(
                "reference_crossing_{}{}",
                model.name(),
                if seismic { "_elcentro_0.35g" } else { "" }
            );
            eprintln!("{name}: {} steps, {} modes", setup.steps, setup.basis.len());
            group.bench_function(name, |b| {
                b.iter(|| {
                    black_box(
                        execute(&case, &bridge, &setup, &inputs, false)
                            .expect("runs")
                            .envelope
                            .bridge_lat_acc_mps2,
                    )
                })
            });
        }
    }
    group.finish();
}

/// Eight samples of a `paper_wind` cell (20 m/s, Ū = 40 m/s, rigid,
/// 2 s at 1 ms), each run alone against the eight in lockstep (sharing
/// each step's position-only work; the same results bit for bit).
fn bench_lockstep(c: &mut Criterion) {
    use vbcv::run::execute_lockstep;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/paper_wind.toml");
    let plan = vbcv::sweep::plan_sweep(&path).expect("paper_wind grid");
    let cell = plan
        .cells
        .iter()
        .find(|c| {
            c.case.vehicles[0].speed == 20.0
                && c.case.wind.as_ref().is_some_and(|w| w.mean_speed == 40.0)
                && c.describe().contains("rigid")
        })
        .expect("the cell");
    let mut case = cell.case.clone();
    case.solver.duration = Some(2.0);
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let inputs: Vec<RunInputs> = (0..8)
        .map(|s| {
            RunInputs::draw(&case, &bridge, &setup, SampleKey::single(1404, s)).expect("inputs")
        })
        .collect();
    let mut group = c.benchmark_group("lockstep");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    group.bench_function("samples_8_alone", |b| {
        b.iter(|| {
            inputs
                .iter()
                .map(|i| {
                    execute(&case, &bridge, &setup, i, false)
                        .expect("runs")
                        .envelope
                        .bridge_vert_acc_mps2
                })
                .sum::<f64>()
        })
    });
    group.bench_function("samples_8_lockstep", |b| {
        b.iter(|| {
            execute_lockstep(&case, &bridge, &setup, &inputs)
                .expect("runs")
                .iter()
                .map(|r| r.envelope.bridge_vert_acc_mps2)
                .sum::<f64>()
        })
    });
    group.finish();
}

criterion_group!(benches, bench_coupled, bench_lrb, bench_lockstep);
criterion_main!(benches);
