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

/// The `paper_wind` vehicles at 20 m/s: two container vehicles from
/// −10 m, one per line, on the act-truss (`support`: `rigid` or `lrb`, the
/// equivalent-linear LRB) with track irregularity and hunting, turbulent
/// wind of mean speed `wind` (m/s; 0: none), the elastic contact and modes
/// to 40 Hz, seed 1404; `solver` is added to `[case.solver]` (it must set
/// `dt`).
pub fn paper_wind_pair(support: &str, wind: f64, solver: &str) -> String {
    let wind = if wind > 0.0 {
        format!("[case.wind]\n        mean_speed = {wind}")
    } else {
        String::new()
    };
    format!(
        r#"
        [case]
        name = "paper-wind-pair"
        seed = 1404
        [case.bridge]
        model = "act-truss"
        support = "{support}"
        lrb = {{ model = "equivalent-linear" }}
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 20.0
        entry_position = -10.0
        line = 1
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 20.0
        entry_position = -10.0
        line = 2
        [case.track]
        irregularity = "china-60kg-seamless"
        {wind}
        [case.solver]
        max_frequency_hz = 40.0
        contact = "elastic"
        {solver}
        "#
    )
}
