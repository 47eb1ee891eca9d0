//! Samples in lockstep (docs/DESIGN.md §5): the samples of a sweep cell
//! share each step's position-only work (the contact rows over the modes,
//! the rails' compliance and the contact factor), formed by the first
//! sample still running and lent to the others. Each sample's results
//! must be bit-identical to its own run: checked here for every bearing
//! model, and for a group whose leader and another member diverge midway.

use vbcv::excitation::seeding::SampleKey;
use vbcv::input::{Case, case_from_str};
use vbcv::prepare::{PreparedBridge, prepare_bridge};
use vbcv::response::HistoryRecorder;
use vbcv::run::{RunInputs, RunOptions, RunSetup, execute, execute_lockstep, setup_run};
use vbcv::safety::{INDICATORS, N_INDICATORS};
use vbcv::solver::coupled::{
    CoupledProblem, CoupledStepper, EnvironmentInput, Recorder, RunStatus, TrackInput,
};

use crate::support::cases::paper_wind_pair;

/// The `paper_wind` pair on `support` with `lrb` bearings, wind 40 m/s,
/// the first 2 s at dt = 2 ms; its bridge, set-up and the inputs of
/// samples 0 … n − 1 of cell 5.
fn group(support: &str, lrb: &str, n: u64) -> (Case, PreparedBridge, RunSetup, Vec<RunInputs>) {
    let text = paper_wind_pair(support, 40.0, "dt = 0.002\nduration = 2.0")
        .replace("equivalent-linear", lrb);
    let case = case_from_str(&text, "lockstep.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let inputs = (0..n)
        .map(|sample| {
            let key = SampleKey {
                base_seed: case.seed,
                cell: 5,
                sample,
            };
            RunInputs::draw(&case, &bridge, &setup, key).expect("inputs")
        })
        .collect();
    (case, bridge, setup, inputs)
}

fn bits(v: &[f64; N_INDICATORS]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn samples_in_lockstep_are_bit_identical_to_their_own_runs() {
    for (support, lrb) in [
        ("rigid", "equivalent-linear"),
        ("lrb", "equivalent-linear"),
        ("lrb", "bilinear"),
    ] {
        let (case, bridge, setup, inputs) = group(support, lrb, 4);
        let together = execute_lockstep(&case, &bridge, &setup, &inputs).expect("lockstep");
        assert_eq!(together.len(), inputs.len());
        for (i, (inp, t)) in inputs.iter().zip(&together).enumerate() {
            let alone = execute(&case, &bridge, &setup, inp, false).expect("run");
            assert_eq!(alone.status, RunStatus::Ok);
            assert_eq!(t.status, alone.status, "{support}/{lrb} sample {i}");
            let (a, b) = (alone.envelope.values(), t.envelope.values());
            for k in 0..N_INDICATORS {
                assert_eq!(
                    a[k].to_bits(),
                    b[k].to_bits(),
                    "{support}/{lrb} sample {i}: {} {} vs {}",
                    INDICATORS[k],
                    a[k],
                    b[k]
                );
            }
            assert_eq!(
                alone.worst_simultaneous.t.to_bits(),
                t.worst_simultaneous.t.to_bits()
            );
        }
        // Different samples do differ (the comparison can fail).
        assert_ne!(
            bits(&together[0].envelope.values()),
            bits(&together[1].envelope.values())
        );
    }
}

/// A sample's inputs with a non-finite wind force on its first vehicle
/// from `after` (s) on: a divergence midway.
struct Poisoned<'a> {
    inner: &'a RunInputs,
    after: f64,
}

impl EnvironmentInput for Poisoned<'_> {
    fn ground_acceleration(&self, t: f64) -> [f64; 2] {
        self.inner.ground_acceleration(t)
    }
    fn add_bridge_modal_force(&self, t: f64, f: &mut [f64]) {
        self.inner.add_bridge_modal_force(t, f)
    }
    fn add_vehicle_force(&self, i: usize, t: f64, x: f64, speed: f64, f: &mut [f64]) {
        self.inner.add_vehicle_force(i, t, x, speed, f);
        if i == 0 && t > self.after {
            f[0] = f64::NAN;
        }
    }
}

#[test]
fn a_sample_that_diverges_leaves_the_group_and_the_others_run_on_unchanged() {
    let (_, bridge, setup, inputs) = group("lrb", "equivalent-linear", 4);
    let problem = |i: usize| setup.problem(&bridge, inputs[i].initial_modal_state.as_ref());
    // The leader (sample 0) diverges first, then sample 2.
    let poisoned: Vec<Poisoned> = [0.5, f64::INFINITY, 1.2, f64::INFINITY]
        .into_iter()
        .zip(&inputs)
        .map(|(after, inner)| Poisoned { inner, after })
        .collect();
    let io: Vec<(&dyn TrackInput, &dyn EnvironmentInput)> = (0..4)
        .map(|i| {
            (
                &inputs[i] as &dyn TrackInput,
                &poisoned[i] as &dyn EnvironmentInput,
            )
        })
        .collect();
    let problems: Vec<CoupledProblem<'_>> = (0..4).map(problem).collect();
    let mut steppers: Vec<CoupledStepper> = problems.iter().map(CoupledStepper::new).collect();
    let mut hist: Vec<HistoryRecorder> = (0..4).map(|_| HistoryRecorder::default()).collect();
    let statuses = {
        let mut recs: Vec<&mut dyn Recorder> =
            hist.iter_mut().map(|h| h as &mut dyn Recorder).collect();
        CoupledStepper::run_lockstep(&mut steppers, &problems, &io, &mut recs)
    };
    for i in 0..4 {
        let mut alone = HistoryRecorder::default();
        let status =
            CoupledStepper::new(&problems[i]).run(&problems[i], io[i].0, io[i].1, &mut alone);
        assert_eq!(statuses[i], status, "sample {i}");
        assert_eq!(
            hist[i].steps.len(),
            alone.steps.len(),
            "sample {i}: steps recorded"
        );
        for (a, b) in alone.steps.iter().zip(&hist[i].steps) {
            let same = |x: f64, y: f64| x.to_bits() == y.to_bits();
            assert!(same(a.t, b.t));
            for (ca, cb) in a.contact.iter().zip(&b.contact) {
                assert!(
                    same(ca.1, cb.1) && same(ca.2, cb.2),
                    "sample {i} at t = {}",
                    a.t
                );
            }
            assert!(
                a.midspan_vert_disp
                    .iter()
                    .zip(&b.midspan_vert_disp)
                    .all(|(x, y)| same(*x, *y)),
                "sample {i} at t = {}",
                a.t
            );
        }
    }
    assert!(matches!(statuses[0], RunStatus::Diverged { t, .. } if (0.5..0.6).contains(&t)));
    assert!(matches!(statuses[2], RunStatus::Diverged { t, .. } if (1.2..1.3).contains(&t)));
    assert_eq!(statuses[1], RunStatus::Ok);
    assert_eq!(statuses[3], RunStatus::Ok);
}
