//! The paper-findings cases shared by `paper_findings.rs` and
//! `lrb_findings.rs`: the default act-truss with two container vehicles
//! running double on the seamless-rail irregularity, and the mean envelope
//! of a few seeded samples.
#![allow(dead_code)]

use vbcv::excitation::seeding::SampleKey;
use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::response::Envelope;
use vbcv::run::{RunInputs, RunOptions, execute, setup_run};

/// Seed 5, both vehicles entering at −6 m at `speed` (m/s), dt = 2 ms,
/// 20 Hz cut-off; `support` written out when given (else the default),
/// `extra` appended (wind, seismic).
pub fn double_running_case(support: Option<&str>, speed: f64, extra: &str) -> String {
    // The paper's findings are those of its equivalent linear LRB model.
    let support = support
        .map(|s| {
            format!(
                "\n        support = \"{s}\"\n        lrb = {{ model = \"equivalent-linear\" }}"
            )
        })
        .unwrap_or_default();
    format!(
        r#"
        [case]
        seed = 5
        [case.bridge]
        model = "act-truss"{support}
        [[case.vehicles]]
        model = "container-vehicle"
        speed = {speed}
        entry_position = -6.0
        line = 1
        [[case.vehicles]]
        model = "container-vehicle"
        speed = {speed}
        entry_position = -6.0
        line = 2
        [case.track]
        irregularity = "china-60kg-seamless"
        [case.solver]
        dt = 0.002
        max_frequency_hz = 20.0
        {extra}
        "#
    )
}

/// Mean envelope over `n` samples of a case.
pub fn mean_envelope(toml: &str, n: u64) -> Envelope {
    let c = case_from_str(toml, "findings.toml").expect("valid");
    let b = prepare_bridge(&c.bridge).expect("bridge");
    let s = setup_run(&c, &b, RunOptions::default()).expect("setup");
    let mut acc = Envelope::default();
    for k in 0..n {
        let inputs = RunInputs::draw(&c, &b, &s, SampleKey::single(c.seed, k)).expect("inputs");
        let e = execute(&c, &b, &s, &inputs, false).expect("run").envelope;
        let w = 1.0 / n as f64;
        acc.bridge_vert_deflection_m += e.bridge_vert_deflection_m * w;
        acc.bridge_lat_deflection_m += e.bridge_lat_deflection_m * w;
        acc.bridge_lat_displacement_abs_m += e.bridge_lat_displacement_abs_m * w;
        acc.bridge_vert_acc_mps2 += e.bridge_vert_acc_mps2 * w;
        acc.bridge_lat_acc_mps2 += e.bridge_lat_acc_mps2 * w;
        acc.vehicle_vert_acc_mps2 += e.vehicle_vert_acc_mps2 * w;
        acc.vehicle_lat_acc_mps2 += e.vehicle_lat_acc_mps2 * w;
        acc.wheel_rail_vert_rel_disp_m += e.wheel_rail_vert_rel_disp_m * w;
        acc.wheel_rail_lat_rel_disp_m += e.wheel_rail_lat_rel_disp_m * w;
    }
    acc
}

/// Wind alone at `u` m/s, with a 60 s bridge-alone pre-run.
pub fn wind(u: f64) -> String {
    format!("[case.wind]\nmean_speed = {u}\npre_run = 60.0\n")
}

/// Operational wind (20 m/s) and El Centro scaled to `pga` g, lateral, the
/// peak on the span (paper §4.3, §6).
pub fn quake(pga: f64) -> String {
    format!(
        "[case.wind]\nmean_speed = 20.0\npre_run = 60.0\n[case.seismic]\nrecord = \"{}/grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2\"\npga_g = {pga}\n",
        env!("CARGO_MANIFEST_DIR")
    )
}
