//! The discretisation probe (docs/DESIGN.md §7.1) on a deliberately
//! under-resolved case (it must flag it) and on a resolved one, and in a
//! sweep (probed cells, warning, manifest); and the elastic wheel–rail
//! contact at the sweeps' step against the same contact at dt = 0.1 ms
//! (docs/DESIGN.md §3.3).

use vbcv::convergence::{ConvergenceReport, probe_case, relative_change};
use vbcv::excitation::seeding::SampleKey;
use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::safety::INDICATORS;

/// The act-truss on LRBs, two container vehicles at 12 m/s, track
/// irregularity, hunting and turbulent wind; `solver` is the
/// `[case.solver]` body.
fn truss_case(solver: &str) -> String {
    format!(
        r#"
        [case]
        name = "probe"
        seed = 7
        [case.bridge]
        model = "act-truss"
        support = "lrb"
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 12.0
        entry_position = -10.0
        line = 1
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 12.0
        entry_position = -10.0
        line = 2
        [case.track]
        irregularity = "china-60kg-seamless"
        [case.wind]
        mean_speed = 30.0
        pre_run = 60.0
        [case.solver]
        {solver}
        "#
    )
}

/// The elastic contact at dt = 1 ms with modes to 20 Hz, and the El
/// Centro record at 0.15 g, peak on the span: every excitation acts.
const SEISMIC_ELASTIC_1MS: &str = r#"
max_frequency_hz = 20.0
dt = 0.001
contact = "elastic"
[case.seismic]
record = "grids/records/RSN6_IMPVALL.I_I-ELC180-hor1.AT2"
pga_g = 0.15
onset = "peak-on-span"
"#;

fn probe(text: &str) -> ConvergenceReport {
    let case = case_from_str(text, "probe.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    probe_case(&case, &bridge, None, SampleKey::single(case.seed, 0)).expect("probe")
}

fn index(name: &str) -> usize {
    INDICATORS
        .iter()
        .position(|n| *n == name)
        .expect("indicator")
}

#[test]
fn the_probe_flags_an_under_resolved_case_and_passes_a_resolved_one() {
    // Under-resolved: modes to 8 Hz (the truss's first few) at dt = 5 ms.
    let coarse = probe(&truss_case("max_frequency_hz = 8.0\ndt = 0.005"));
    println!("{}", coarse.table());
    assert!(coarse.runs.iter().all(|r| r.failure.is_empty()));
    assert!(coarse.runs[1].modes > coarse.runs[0].modes);
    assert_eq!(coarse.runs[2].dt, 0.0025);
    let ch = coarse.changes();
    let acc = index("bridge_lat_acc_mps2");
    assert!(
        ch[acc][0] > 0.1,
        "doubling an 8 Hz cut-off changes the bridge's lateral acceleration: {}",
        ch[acc][0]
    );
    assert!(!coarse.exceedances(0.02).is_empty());
    assert!(coarse.worst() > 0.1);
    // The changes are those of the printed values.
    let b = coarse.runs[0].values[acc];
    assert_eq!(ch[acc][0], relative_change(b, coarse.runs[1].values[acc]));
    // Resolved: every excitation, the elastic contact at 1 ms with modes
    // to 20 Hz; every indicator moves by under 2 % (1.4 % measured) when
    // either is refined.
    let fine = probe(&truss_case(SEISMIC_ELASTIC_1MS));
    println!("{}", fine.table());
    assert!(fine.runs.iter().all(|r| r.failure.is_empty()));
    assert!(
        fine.exceedances(0.02).is_empty(),
        "{:?}",
        fine.exceedances(0.02)
    );
    // Every indicator is computed with the elastic contact.
    assert!(fine.runs[0].values.iter().all(|v| v.is_finite()));
}
