//! Excitation benchmark (issue: excitations): one sample of every
//! excitation of the reference case — four rail profiles per line over the
//! run, a wind field at 26 points with two components over 612 s, hunting
//! draws and one scaled ground motion — on one core.
//!
//! The `wind_*` cases generate one sample's wind field (26 points, both
//! components) over the nightly grid's record (120 s stationary start +
//! 12 s run) and over the paper's (600 s + 12 s): `*_sweep` as a sweep does
//! it (the spectral factorization shared by the cell's samples, built before
//! the loop), the others from scratch.
//!
//! `paper_wind_sample_inputs` times what a `paper_wind` sample draws before
//! its coupled run (`RunInputs::draw_cached` on the LRB bridge at 4 m/s,
//! Ū = 40 m/s, 89 modes): the track, hunting and wind draws, the wind's
//! modal loads over the 600 s stationary start and the run, and the
//! bridge-alone pre-run to t = 0.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

use vbcv::excitation::seeding::SampleKey;
use vbcv::excitation::wind::{WindSpectrum, simulate_wind_field};
use vbcv::input::load_case;
use vbcv::sample::{ExcitationGeometry, draw_excitations};

fn bench_excitation(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/all_excitations.toml");
    let mut case = load_case(&path).expect("case");
    // The reference crossing's timing: 12 s of run after 600 s of wind.
    case.solver.duration = Some(12.0);
    let g = ExcitationGeometry::from_case(&case).expect("geometry");
    eprintln!(
        "{} wind points, x range {:?}, t range {:?}",
        g.wind_points.len(),
        g.x_range,
        g.t_range
    );
    let mut group = c.benchmark_group("excitation");
    group.sample_size(20);
    group.measurement_time(Duration::from_secs(10));
    let mut n = 0u64;
    group.bench_function("all_excitations_one_sample", |b| {
        b.iter(|| {
            n += 1;
            black_box(
                draw_excitations(&case, &g, SampleKey::single(7, n))
                    .expect("sample")
                    .rails
                    .len(),
            )
        })
    });
    let params = case.wind.expect("wind");
    for (name, pre_run) in [("nightly_132s", 120.0), ("paper_612s", 600.0)] {
        // As a sweep does it: the factorization built once per cell, here
        // once before the loop; each iteration draws one sample.
        let spectrum =
            WindSpectrum::new(&params, &g.wind_points, -pre_run, 12.0).expect("spectrum");
        let mut n = 0u64;
        group.bench_function(format!("wind_{name}_sweep"), |b| {
            b.iter(|| {
                n += 1;
                let key = SampleKey {
                    base_seed: 7,
                    cell: 3,
                    sample: n,
                };
                black_box(spectrum.simulate(-pre_run, 12.0, &key).expect("wind").len())
            })
        });
        // From scratch (factorization included), as `vbcv run` does it.
        let mut n = 0u64;
        group.bench_function(format!("wind_{name}"), |b| {
            b.iter(|| {
                n += 1;
                let key = SampleKey {
                    base_seed: 7,
                    cell: 3,
                    sample: n,
                };
                black_box(
                    simulate_wind_field(&params, &g.wind_points, -pre_run, 12.0, &key)
                        .expect("wind")
                        .len(),
                )
            })
        });
    }
    group.finish();
}

fn bench_sample_inputs(c: &mut Criterion) {
    use vbcv::run::{RunInputs, RunOptions, setup_run};
    let toml = r#"
[case]
name = "paper_wind_lrb"
[case.bridge]
model = "act-truss"
support = "lrb"
lrb = { model = "equivalent-linear" }
[[case.vehicles]]
model = "container-vehicle"
speed = 4.0
entry_position = -10.0
line = 1
[[case.vehicles]]
model = "container-vehicle"
speed = 4.0
entry_position = -10.0
line = 2
[case.track]
irregularity = "china-60kg-seamless"
[case.wind]
mean_speed = 40.0
[case.solver]
dt = 0.001
max_frequency_hz = 40.0
contact = "elastic"
"#;
    let case = vbcv::input::case_from_str(toml, "paper_wind_lrb.toml").expect("case");
    let bridge = vbcv::prepare::prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let cache = vbcv::excitation::wind::WindSpectrumCache::new();
    let mut group = c.benchmark_group("sample_inputs");
    group.sample_size(20);
    group.measurement_time(Duration::from_secs(10));
    let mut n = 0u64;
    group.bench_function("paper_wind_sample_inputs", |b| {
        b.iter(|| {
            n += 1;
            let key = SampleKey {
                base_seed: 7,
                cell: 3,
                sample: n,
            };
            black_box(
                RunInputs::draw_cached(&case, &bridge, &setup, key, &cache)
                    .expect("inputs")
                    .sample
                    .is_some(),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, bench_excitation, bench_sample_inputs);
criterion_main!(benches);
