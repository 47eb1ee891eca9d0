//! The joint between approach and deck (docs/DESIGN.md §3.3): a wheel on
//! the approach is carried by the abutment and by the deck end's rail
//! node in shares, with no moment arm, so a force that starts on the
//! approach and leaves onto the other approach loads a simply supported
//! beam exactly as Frýba's moving force does (it enters and leaves at the
//! supports); and no indicator is set by where the vehicle starts.

use crate::support::references as refs;
use vbcv::input::case_from_str;
use vbcv::prepare::prepare_bridge;
use vbcv::run::{RunOptions, setup_run};
use vbcv::solver::coupled::RunStatus;

const L: f64 = 25.0;
const EI: f64 = 8.535e10;
const MPL: f64 = 2303.0;

/// (t, mid-span deflection downward) of a moving force that starts
/// `start` metres before the deck, with the default joint settings.
fn moving_force(alpha: f64, start: f64, force: f64) -> (f64, Vec<(f64, f64)>) {
    let v = refs::fryba_speed_for_alpha(L, EI, MPL, alpha);
    let f1 = refs::beam_natural_frequency(L, EI, MPL, 1);
    let dt = 1.0 / (f1 * 400.0);
    let t_end = (start + 2.0 * L) / v;
    let toml = format!(
        r#"
        [case.bridge]
        model = "beam"
        span = {L}
        EI = {EI}
        mass_per_length = {MPL}
        elements = 20
        damping_ratio = 0.0
        [[case.vehicles]]
        model = "moving-force"
        force = {force}
        speed = {v}
        entry_position = {e}
        [case.solver]
        dt = {dt}
        duration = {t_end}
        modes = 20
        "#,
        e = -start
    );
    let case = case_from_str(&toml, "t.toml").expect("valid case");
    assert_eq!(case.solver.approach_transition_m, 3.0, "the default joint");
    (
        v,
        crate::support::cases::smooth_history(&toml, true)
            .iter()
            .map(|s| (s.t, -s.midspan_vert_disp[0]))
            .collect(),
    )
}

#[test]
fn a_force_from_the_approach_matches_fryba_through_the_free_vibration_after_exit() {
    let force = 1.0e5;
    let start = 5.0;
    for alpha in [0.1, 0.2, 0.3, 0.4, 0.5] {
        let (v, hist) = moving_force(alpha, start, force);
        let t_in = start / v;
        let reference: Vec<f64> = hist
            .iter()
            .map(|&(t, _)| {
                let tau = t - t_in;
                if tau <= 0.0 {
                    0.0
                } else {
                    refs::fryba_moving_force(L, EI, MPL, 0.0, force, v, L / 2.0, tau, 40)
                }
            })
            .collect();
        let peak = reference.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        let diff = |keep: &dyn Fn(f64) -> bool| {
            let d: Vec<f64> = hist
                .iter()
                .zip(&reference)
                .filter(|((t, _), _)| keep(*t))
                .map(|((_, s), r)| s - r)
                .collect();
            (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt() / peak
        };
        let t_out = t_in + L / v;
        let all = diff(&|_| true);
        let free = diff(&|t| t > t_out);
        println!(
            "α = {alpha}: RMS difference {:.4} % of peak over the run, {:.4} % in the free vibration after exit",
            100.0 * all,
            100.0 * free
        );
        // Measured: ≤ 6e-6 over the run and ≤ 8e-6 after exit (a moment arm
        // at the joint gave 16 % after exit).
        assert!(all < 3e-5 && free < 3e-5, "α = {alpha}: {all:e} {free:e}");
    }
}

/// The envelope of one act-truss run built from `extra` solver keys and
/// a vehicle entry position.
fn act_truss(body: &str, entry: f64, solver: &str) -> vbcv::response::Envelope {
    let toml = format!(
        r#"
        [case.bridge]
        model = "act-truss"
        {body}
        [case.solver]
        {solver}
        "#
    )
    .replace("ENTRY", &entry.to_string());
    let case = case_from_str(&toml, "t.toml").expect("valid case");
    let bridge = prepare_bridge(&case.bridge).expect("bridge");
    let setup = setup_run(&case, &bridge, RunOptions::default()).expect("setup");
    let inputs = vbcv::run::RunInputs::draw(
        &case,
        &bridge,
        &setup,
        vbcv::excitation::seeding::SampleKey::single(1, 2),
    )
    .expect("inputs");
    let r = vbcv::run::execute(&case, &bridge, &setup, &inputs, false).expect("run");
    assert_eq!(r.status, RunStatus::Ok);
    r.envelope
}

const CROSSING: &str = r#"
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 20.0
        entry_position = ENTRY
        line = 1
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 20.0
        entry_position = ENTRY
        line = 2
        [case.hunting]
        enabled = false
"#;

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

#[test]
fn a_wheel_crossing_the_joint_gives_a_converged_response_on_the_act_truss() {
    // The reference crossing (two vehicles at 20 m/s, smooth track): the
    // bridge acceleration and the wheel-load indicators, at dt = 1 ms,
    // with dt halved, and with the load-sharing length doubled.
    let base = act_truss(CROSSING, -10.0, "dt = 0.001");
    let half = act_truss(CROSSING, -10.0, "dt = 0.0005");
    let long = act_truss(CROSSING, -10.0, "dt = 0.001\napproach_transition_m = 6.0");
    for (name, a, b, c) in [
        (
            "bridge vertical acceleration",
            base.bridge_vert_acc_mps2,
            half.bridge_vert_acc_mps2,
            long.bridge_vert_acc_mps2,
        ),
        (
            "wheel-load reduction",
            base.wheel_load_reduction,
            half.wheel_load_reduction,
            long.wheel_load_reduction,
        ),
    ] {
        println!(
            "{name}: {a:.5} at dt = 1 ms, {b:.5} at 0.5 ms ({:+.2} %), {c:.5} with a 6 m transition ({:+.2} %)",
            100.0 * (b / a - 1.0),
            100.0 * (c / a - 1.0)
        );
        // Measured: bridge acceleration −0.23 % (dt), +6.8 % (6 m; it was
        // +3.8 % before the deck acceleration was limited to the EN 1990
        // band of 30 Hz, docs/DESIGN.md §6); ΔP/P
        // −1.1 % (dt) but −25 % (6 m: a longer load-sharing rail is a
        // gentler joint for the wheels, and the joint sets this small
        // value on a smooth track). Q/P (0.02 here) is left out: without
        // hunting the lateral force is numerical noise.
        assert!(rel(b, a) < 0.03, "{name}: dt");
        if name.starts_with("bridge") {
            assert!(rel(c, a) < 0.08, "{name}: transition");
        }
    }
    // A kink at the joint (no rail bending) is an impulse on the wheelsets:
    // the wheel-load reduction is then set by dt, not by the bridge.
    let kink = act_truss(CROSSING, -10.0, "dt = 0.001\napproach_rail_bending_m = 0.0");
    let kink_half = act_truss(
        CROSSING,
        -10.0,
        "dt = 0.0005\napproach_rail_bending_m = 0.0",
    );
    println!(
        "sharp kink: wheel-load reduction {:.4} at 1 ms, {:.4} at 0.5 ms",
        kink.wheel_load_reduction, kink_half.wheel_load_reduction
    );
    assert!(kink_half.wheel_load_reduction > 1.5 * base.wheel_load_reduction);
}

#[test]
fn where_a_vehicle_starts_does_not_set_the_bridge_indicators() {
    // Track irregularity (a function of x, the same whatever the start),
    // LRB supports, 10 m/s: the bridge's vertical indicators do not depend
    // on how far back the vehicle starts.
    let body = r#"
        support = "lrb"
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 10.0
        entry_position = ENTRY
        line = 1
        [case.track]
        irregularity = "china-60kg-seamless"
        [case.hunting]
        enabled = false
    "#;
    let solver = "dt = 0.002\nmax_frequency_hz = 20.0";
    let near = act_truss(body, -10.0, solver);
    let far = act_truss(body, -36.0, solver);
    for (name, a, b) in [
        (
            "bridge vertical acceleration",
            near.bridge_vert_acc_mps2,
            far.bridge_vert_acc_mps2,
        ),
        (
            "bridge vertical deflection",
            near.bridge_vert_deflection_m,
            far.bridge_vert_deflection_m,
        ),
    ] {
        println!(
            "{name}: {a:.5} from −10 m, {b:.5} from −36 m ({:+.2} %)",
            100.0 * (b / a - 1.0)
        );
        assert!(rel(b, a) < 0.02, "{name}");
    }
}
