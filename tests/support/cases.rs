//! Running a single case from its TOML text, for the integration tests
//! that compare one run with a reference.

use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::response::HistoryRecorder;
use vbcv::run::{RunOptions, setup_run, simulate};
use vbcv::solver::coupled::{Calm, RunStatus, SmoothTrack, StepOutput};

/// Every step of a case on a smooth track in calm air (the status must be
/// `Ok`); `residual` keeps the static residual flexibility.
pub fn smooth_history(toml: &str, residual: bool) -> Vec<StepOutput> {
    let case = case_from_str(toml, "t.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(
        &case,
        &bridge,
        RunOptions {
            residual_flexibility: residual,
        },
    )
    .expect("setup");
    let mut rec = HistoryRecorder::default();
    let status = simulate(&bridge, &setup, &SmoothTrack, &Calm, None, &mut rec);
    assert_eq!(status, RunStatus::Ok);
    rec.steps
}
