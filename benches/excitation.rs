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

criterion_group!(benches, bench_excitation);
criterion_main!(benches);
