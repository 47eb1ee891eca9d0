//! A step that follows the speed (docs/DESIGN.md §7.1): with
//! `[case.solver] step_travel_m` a case's step is the smaller of `dt` and
//! the travel over the vehicles' speed, so that the track irregularity and
//! the hunting, whose frequencies are the speed over their wavelengths,
//! are resolved alike at every speed while `dt` bounds the step for the
//! bridge's modes. Checked here on the `paper_wind` pair in calm air (the
//! track-driven response alone): the resolved step is exactly that fixed
//! step, and against a reference at 0.125 ms the indicators' step error
//! converges at second order, stays small at the rule's steps at every
//! speed, and would not at the cap's step at the highest speed.

use vbcv::excitation::seeding::SampleKey;
use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::run::{RunInputs, RunOptions, execute, setup_run};
use vbcv::safety::{INDICATORS, N_INDICATORS};
use vbcv::solver::coupled::RunStatus;

use crate::support::cases::paper_wind_pair;

/// The indicators compared: the deck and car-body accelerations, the
/// lateral wheel–rail displacement and Q/P (the others move by < 10⁻⁵).
const COMPARED: [usize; 6] = [2, 3, 5, 6, 8, 9];

/// The `paper_wind` pair on rigid supports in calm air at `speed` (m/s),
/// `solver` added to `[case.solver]`: the case's resolved step (s) and its
/// indicators.
fn run(speed: f64, solver: &str) -> (f64, [f64; N_INDICATORS]) {
    let text = paper_wind_pair("rigid", 0.0, solver)
        .replace("speed = 20.0", &format!("speed = {speed:.1}"));
    let case = case_from_str(&text, "travel.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let key = SampleKey {
        base_seed: case.seed,
        cell: 3,
        sample: 1,
    };
    let inputs = RunInputs::draw(&case, &bridge, &setup, key).expect("inputs");
    let r = execute(&case, &bridge, &setup, &inputs, false).expect("run");
    assert_eq!(r.status, RunStatus::Ok);
    (case.solver.dt, r.envelope.values())
}

/// The largest relative difference over the compared indicators, and its
/// indicator's name.
fn worst(x: &[f64; N_INDICATORS], reference: &[f64; N_INDICATORS]) -> (f64, &'static str) {
    COMPARED
        .iter()
        .map(|&i| {
            (
                (x[i] - reference[i]).abs() / reference[i].abs(),
                INDICATORS[i],
            )
        })
        .fold((0.0, ""), |a, b| if b.0 > a.0 { b } else { a })
}

/// The relative difference of indicator `i`.
fn rel(x: &[f64; N_INDICATORS], reference: &[f64; N_INDICATORS], i: usize) -> f64 {
    (x[i] - reference[i]).abs() / reference[i].abs()
}

const TRAVEL: &str = "dt = 0.002\nstep_travel_m = 0.02";

#[test]
fn a_travel_step_is_exactly_the_fixed_step_it_resolves_to() {
    // 20 m/s: 0.02 m / 20 m/s = 1 ms; 6 m/s: the cap, 2 ms.
    for (speed, fixed, dt) in [(20.0, "dt = 0.001", 0.001), (6.0, "dt = 0.002", 0.002)] {
        let (resolved, by_travel) = run(speed, TRAVEL);
        assert_eq!(resolved, dt, "{speed} m/s");
        let (step, by_dt) = run(speed, fixed);
        assert_eq!(step, dt);
        for i in 0..N_INDICATORS {
            assert_eq!(
                by_travel[i].to_bits(),
                by_dt[i].to_bits(),
                "{} at {speed} m/s",
                INDICATORS[i]
            );
        }
    }
}

#[test]
fn the_step_error_follows_the_travel_per_step() {
    // Measured (relative to dt = 0.125 ms): at the rule's steps the largest
    // change is 4.4e-3 (deck vertical acceleration at 4 m/s, 2 ms), 5.8e-4
    // (6 m/s, 2 ms), 1.6e-3 (10 m/s, 2 ms) and 3.1e-3 (20 m/s, 1 ms); at
    // the cap's 2 ms, 20 m/s reaches 1.12e-2. The deck accelerations at
    // 20 m/s fall 3.6× and 4.4× (vertical), 3.3× and 6.5× (lateral) per
    // halving of the step from 2 ms.
    const RULE_TOLERANCE: f64 = 8e-3;
    for speed in [4.0, 6.0, 10.0, 20.0] {
        let (_, reference) = run(speed, "dt = 0.000125");
        let (dt, x) = run(speed, TRAVEL);
        assert!((dt - (0.002f64).min(0.02 / speed)).abs() < 1e-15);
        let (e, name) = worst(&x, &reference);
        eprintln!("{speed} m/s at dt = {dt:.3e} s: largest change {e:.2e} ({name})");
        assert!(
            e < RULE_TOLERANCE,
            "{speed} m/s, dt {dt}: {name} by {e:.2e}"
        );
        if speed == 20.0 {
            let (_, coarse) = run(speed, "dt = 0.002");
            let (_, fine) = run(speed, "dt = 0.0005");
            let (e2, name2) = worst(&coarse, &reference);
            eprintln!("20 m/s at the cap's 2 ms: {e2:.2e} ({name2})");
            assert!(e2 > RULE_TOLERANCE, "the cap's step at 20 m/s: {e2:.2e}");
            for i in [2, 3] {
                let (e_2, e_1, e_05) = (
                    rel(&coarse, &reference, i),
                    rel(&x, &reference, i),
                    rel(&fine, &reference, i),
                );
                eprintln!("{}: {e_2:.2e} {e_1:.2e} {e_05:.2e}", INDICATORS[i]);
                assert!(
                    e_2 > 2.5 * e_1 && e_1 > 2.5 * e_05,
                    "{}: second order",
                    INDICATORS[i]
                );
            }
        }
    }
}
