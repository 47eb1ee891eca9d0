//! A consistent start (docs/DESIGN.md §3.3): a run starts from the static
//! state, so a moving wheel on an irregular track starts with the
//! profile's slope under it and none of its velocity, and the elastic
//! contact rings. The prescribed inputs fade in over the first
//! `start_fade_m` of travel; measured here against the same runs without
//! the fade, and the judged wheel-load reduction's convergence in dt with
//! and without it.

use vbcv::excitation::seeding::SampleKey;
use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::run::{RunInputs, RunOptions, execute, setup_run};
use vbcv::solver::coupled::{RunStatus, StepOutput};

use crate::support::cases::paper_wind_pair;

/// The `paper_wind` vehicles on the LRB act-truss (`paper_wind_pair`)
/// with the fade `fade` (m; None: the default) and wind `wind` (m/s).
fn case(dt: f64, fade: Option<f64>, wind: f64) -> String {
    let fade = fade.map_or(String::new(), |f| format!("start_fade_m = {f}"));
    paper_wind_pair("lrb", wind, &format!("dt = {dt}\n{fade}"))
}

/// The run's histories and its judged wheel-load reduction ΔP/P.
fn run(dt: f64, fade: Option<f64>, wind: f64) -> (Vec<StepOutput>, f64, Vec<f64>) {
    let case = case_from_str(&case(dt, fade, wind), "start.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let key = SampleKey {
        base_seed: case.seed,
        cell: 1,
        sample: 2,
    };
    let inputs = RunInputs::draw(&case, &bridge, &setup, key).expect("inputs");
    let r = execute(&case, &bridge, &setup, &inputs, true).expect("run");
    assert_eq!(r.status, RunStatus::Ok);
    let p0 = setup
        .vehicles
        .iter()
        .flat_map(|v| v.matrices.wheelsets.iter().map(|w| 0.5 * w.static_load))
        .collect();
    (r.history, r.envelope.wheel_load_reduction, p0)
}

/// The largest high-frequency wheel-load content over the wheels,
/// |P − its 10 ms running mean| / P₀, in the window [t0, t1).
fn ringing(h: &[StepOutput], p0: &[f64], (t0, t1): (f64, f64)) -> f64 {
    let dt = h[1].t - h[0].t;
    let half = ((0.005 / dt).round() as usize).max(1);
    let mut worst = 0.0f64;
    for (i, p0) in p0.iter().enumerate() {
        for side in [1, 2] {
            let p: Vec<f64> = h
                .iter()
                .map(|s| {
                    if side == 1 {
                        s.contact[i].1
                    } else {
                        s.contact[i].2
                    }
                })
                .collect();
            for n in half..p.len() - half {
                if h[n].t < t0 || h[n].t >= t1 {
                    continue;
                }
                let mean = p[n - half..=n + half].iter().sum::<f64>() / (2 * half + 1) as f64;
                worst = worst.max((p[n] - mean).abs() / p0);
            }
        }
    }
    worst
}

#[test]
fn the_start_fade_removes_the_contact_ringing_of_the_static_start() {
    let dt = 2.5e-4;
    // No wind: it plays no part in the ringing.
    let (faded, _, p0) = run(dt, None, 0.0);
    let (sharp, _, _) = run(dt, Some(0.0), 0.0);
    // The front wheelsets start 5 m before the deck, 0.25 s at 20 m/s,
    // and reach the joint zone (3 m) at 0.1 s.
    let windows = [(0.0, 0.1), (0.1, 0.2), (0.2, 0.3), (0.3, 1.0)];
    let with: Vec<f64> = windows.iter().map(|&w| ringing(&faded, &p0, w)).collect();
    let without: Vec<f64> = windows.iter().map(|&w| ringing(&sharp, &p0, w)).collect();
    println!("ringing / P0 with the fade {with:.4?}, without {without:.4?}");
    // Measured: with 0.0028, 0.0046, 0.0028, 0.0031 (the track's own
    // high-frequency content), without 0.583, 0.117, 0.032, 0.0046.
    for (w, r) in windows.iter().zip(&with) {
        assert!(*r < 6e-3, "ringing {r:.4} P0 in {w:?} with the fade");
    }
    assert!(without[0] > 0.2 && without[1] > 0.05 && without[2] > 0.01);
    // The fade's own length: 2 m, over by 0.1 s; a 0.5 m fade (0.025 s)
    // still rings (0.225 P0 measured).
    let (short, _, _) = run(dt, Some(0.5), 0.0);
    let r_short = ringing(&short, &p0, (0.0, 0.1));
    println!("ringing / P0 with a 0.5 m fade: {r_short:.4}");
    assert!(r_short > 10.0 * with[0]);
}

#[test]
fn with_the_fade_the_wheel_load_reduction_converges_at_the_sweeps_steps() {
    // The sample whose judged ΔP/P moved by 5 % between dt = 2 and 1 ms
    // before the fade (the start's ringing, integrated at 144 Hz instead
    // of 203 Hz by the 2 ms step, reached the deck with the front
    // wheelsets).
    // `paper_wind`'s cell at Ū = 30 m/s.
    let reference = run(2.5e-4, None, 30.0).1;
    let mut errors = Vec::new();
    for dt in [2e-3, 1e-3, 5e-4] {
        let dpp = run(dt, None, 30.0).1;
        errors.push((dpp - reference).abs() / reference);
    }
    let sharp_ref = run(2.5e-4, Some(0.0), 30.0).1;
    let sharp_2ms = run(2e-3, Some(0.0), 30.0).1;
    let sharp = (sharp_2ms - sharp_ref).abs() / sharp_ref;
    println!(
        "ΔP/P {reference:.5}: errors at 2, 1, 0.5 ms {errors:?}; without the fade {sharp_ref:.5}, 2 ms error {sharp:.2e}"
    );
    // Measured: ΔP/P 0.4293; errors 2.4e-3, 3.6e-4, 6.7e-5 (orders 2.7
    // and 2.4 against the 0.25 ms run); without the fade 6.0e-2 at 2 ms.
    assert!(
        errors[0] < 6e-3 && errors[1] < 1e-3 && errors[2] < 2e-4,
        "{errors:?}"
    );
    for w in errors.windows(2) {
        assert!(w[0] / w[1] > 3.0, "order below 1.6: {errors:?}");
    }
    assert!(
        sharp > 3e-2,
        "without the fade the 2 ms error is {sharp:.2e}"
    );
}

/// The largest second difference of a wheel load over consecutive steps,
/// |P(n+1) − 2P(n) + P(n−1)| / P₀, over the wheels and the steps whose
/// time lies in [t0, t1].
fn kick(h: &[StepOutput], p0: &[f64], (t0, t1): (f64, f64)) -> f64 {
    let mut worst = 0.0f64;
    for (i, p0) in p0.iter().enumerate() {
        for n in 1..h.len() - 1 {
            if h[n].t < t0 || h[n].t > t1 {
                continue;
            }
            for side in [1, 2] {
                let p = |s: &StepOutput| {
                    if side == 1 {
                        s.contact[i].1
                    } else {
                        s.contact[i].2
                    }
                };
                let d2 = p(&h[n + 1]) - 2.0 * p(&h[n]) + p(&h[n - 1]);
                worst = worst.max(d2.abs() / p0);
            }
        }
    }
    worst
}

/// A consistent end: the run lasts until the last wheel leaves the deck,
/// when the front wheels are furthest ahead, and the prescribed inputs'
/// rates are central differences over ±0.1 m, so the rail profiles must
/// reach beyond the wheels' last positions (`crate::sample`). When they
/// ended there, the last steps read the profile's clamped end: a spurious
/// r̈ = v² r′ / h and a wheel-load kick, a second difference of 0.143 P₀
/// in the last steps (measured with the margin removed; the front
/// wheelsets, off the deck, but the car bodies felt it: 0.45 % on the
/// car-body lateral acceleration of some `paper_wind` samples). Measured now:
/// 1.95e-3 P₀ in the last 0.02 s against 2.55e-3 P₀ over 1–2 s (the
/// track's own content); asserted below 1e-2 P₀.
#[test]
fn the_run_ends_on_the_rail_profile() {
    let (h, _, p0) = run(1e-3, None, 0.0);
    let t_end = h.last().expect("steps").t;
    let end = kick(&h, &p0, (t_end - 0.02, t_end));
    let steady = kick(&h, &p0, (1.0, 2.0));
    println!("wheel-load second difference / P0: last 0.02 s {end:.2e}, 1–2 s {steady:.2e}");
    assert!(end < 1e-2, "{end}");
    assert!(steady < 1e-2, "{steady}");
}
