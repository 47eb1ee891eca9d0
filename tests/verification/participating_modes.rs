//! Participating modes (docs/DESIGN.md §3.3): of the modes below the
//! cut-off, a run keeps those that carry at least `min_mode_participation`
//! of the flexibility or accelerance where the run loads or reads the
//! bridge, or of a ground motion's effective mass. Checked here: which
//! modes the act-truss drops (its members' local modes, whose amplitude at
//! the rails is a small fraction of their own peak), that every indicator
//! of a coupled run with every excitation but earthquakes moves by under
//! 6 × 10⁻⁴ when they are dropped, and that dropping as many modes by
//! frequency instead moves them by far more (so the comparison can fail).

use vbcv::excitation::seeding::SampleKey;
use vbcv::input::case_from_str;
use vbcv::prepare::{PreparedBridge, prepare_bridge};
use vbcv::reduction::modal::{ModalBasis, ModeRequest, modal_analysis};
use vbcv::run::{RunInputs, RunOptions, execute, setup_run};
use vbcv::safety::INDICATORS;
use vbcv::solver::coupled::{RunStatus, participating_modes};

use crate::support::cases::paper_wind_pair;

/// The `paper_wind` vehicles on the act-truss (`paper_wind_pair`) in wind
/// of 40 m/s at dt = 1 ms; `solver` is added to `[case.solver]`.
fn case(support: &str, solver: &str) -> String {
    paper_wind_pair(support, 40.0, &format!("dt = 0.001\n{solver}"))
}

/// The run's envelope values (every indicator) and its number of modes.
fn envelope(support: &str, solver: &str) -> (Vec<f64>, usize) {
    let case = case_from_str(&case(support, solver), "participation.toml").expect("valid case");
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
    (r.envelope.values().to_vec(), setup.basis.len())
}

/// The largest relative change over the indicators both runs compute.
fn worst_change(a: &[f64], b: &[f64]) -> (f64, &'static str) {
    let mut worst = (0.0, "");
    for (i, (&x, &y)) in a.iter().zip(b).enumerate() {
        if x.is_finite() && y.is_finite() && x != 0.0 {
            let c = ((y - x) / x).abs();
            if c > worst.0 {
                worst = (c, INDICATORS[i]);
            }
        }
    }
    worst
}

fn truss(support: &str) -> (PreparedBridge, ModalBasis) {
    let case = case_from_str(&case(support, ""), "participation.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let basis = modal_analysis(
        &bridge.model,
        &bridge.assembled,
        ModeRequest::MaxFrequency(40.0),
    )
    .expect("modes");
    (bridge, basis)
}

/// A mode's largest |φ| at the rail nodes' translations over its largest
/// |φ| anywhere (mass-normalised shapes): a local member mode moves its
/// member, not the deck.
fn rail_amplitude_ratio(bridge: &PreparedBridge, basis: &ModalBasis, s: usize) -> f64 {
    let a = &bridge.assembled;
    let mut rail: f64 = 0.0;
    for r in &bridge.model.rails {
        for &nd in &r.nodes {
            for d in [1, 2] {
                if let Some(e) = a.dof_map.eq(nd, d) {
                    rail = rail.max(basis.shapes[(e, s)].abs());
                }
            }
        }
    }
    let all = (0..basis.shapes.nrows())
        .map(|e| basis.shapes[(e, s)].abs())
        .fold(0.0, f64::max);
    rail / all
}

/// The act-truss at 40 Hz: 81 modes on rigid supports, 89 on LRB. The
/// default 10⁻³ drops 39 and 42 of them, every one a member mode at
/// 28.0–28.4 Hz whose rail amplitude is under 1 % of its peak (measured
/// at most 0.22 % rigid, 0.25 % LRB); a larger minimum drops a superset,
/// and 0 keeps every mode.
#[test]
fn the_act_truss_drops_its_members_local_modes() {
    for (support, total, dropped) in [("rigid", 81, 39), ("lrb", 89, 42)] {
        let (bridge, basis) = truss(support);
        assert_eq!(basis.len(), total, "{support}");
        let keep = participating_modes(&bridge.model, &bridge.assembled, &basis, 1e-3);
        assert_eq!(basis.len() - keep.len(), dropped, "{support}");
        let mut worst_dropped: f64 = 0.0;
        for s in (0..basis.len()).filter(|s| !keep.contains(s)) {
            let f = basis.modes[s].frequency_hz;
            assert!(
                (28.0..28.4).contains(&f),
                "{support}: mode {s} at {f} Hz dropped"
            );
            worst_dropped = worst_dropped.max(rail_amplitude_ratio(&bridge, &basis, s));
        }
        eprintln!("{support}: worst rail amplitude ratio of a dropped mode {worst_dropped:.3e}");
        assert!(worst_dropped < 0.01, "{support}: {worst_dropped}");
        let all = participating_modes(&bridge.model, &bridge.assembled, &basis, 0.0);
        assert_eq!(all, (0..basis.len()).collect::<Vec<_>>());
        let fewer = participating_modes(&bridge.model, &bridge.assembled, &basis, 1e-2);
        assert!(fewer.len() < keep.len() && fewer.iter().all(|s| keep.contains(s)));
    }
}

/// Every indicator with the default participation against every mode:
/// measured worst changes 2.1e-4 (rigid, 42 of 81 modes: the deck's
/// lateral acceleration) and 3.0e-5 (LRB, 47 of 89); asserted under
/// 6 × 10⁻⁴. The control keeps as many modes by frequency (the lowest
/// ones, `modes = n`): it loses the deck modes at 28.4–40 Hz and keeps
/// the member modes, and moves the worst indicator by 4.8e-3 (rigid) and
/// 3.2e-2 (LRB, the deck's vertical acceleration); asserted above 3e-3.
#[test]
fn dropping_the_local_modes_moves_no_indicator() {
    for support in ["rigid", "lrb"] {
        let (full, n_full) = envelope(support, "min_mode_participation = 0.0");
        let (kept, n_kept) = envelope(support, "");
        let (lowest, n_lowest) = envelope(
            support,
            &format!("modes = {n_kept}\nmin_mode_participation = 0.0"),
        );
        assert!(n_kept < n_full && n_lowest == n_kept, "{support}");
        let (sel, sel_at) = worst_change(&full, &kept);
        let (ctl, ctl_at) = worst_change(&full, &lowest);
        eprintln!(
            "{support}: {n_kept} of {n_full} modes: worst change {sel:.2e} ({sel_at}); the lowest {n_lowest}: {ctl:.2e} ({ctl_at})"
        );
        assert!(sel < 6e-4, "{support}: {sel} ({sel_at})");
        assert!(ctl > 3e-3, "{support}: {ctl} ({ctl_at})");
    }
}
