//! A sprung mass on a strongly damped, over-critical suspension crossing a
//! simply supported beam (docs/DESIGN.md §8): the damper passes the rail's
//! velocity, and with it every retained mode's velocity, straight to the
//! body, so the body acceleration is the most demanding output of the
//! stepper.
//!
//! Findings that these tests pin down:
//! - the stepper equals a monolithic Newmark integration of the same modal
//!   system, written separately with the consistent wheel velocity
//!   ẇ = Σ φ_n q̇_n + v φ_n' q_n, to a few 1e-4 of the peak at every dt:
//!   the contact velocity the damper sees is exact, and the error is
//!   Newmark's own;
//! - against the exact (adaptive Runge–Kutta) solution the body
//!   acceleration converges at second order;
//! - the error constant is set by the period error of the highest
//!   retained mode, whose velocity the damper transmits: with three modes
//!   (138 Hz) the error is 17 % at dt = 1 ms (T/7) and falls at second
//!   order only once dt ≤ T/20; what looked like first-order convergence
//!   is this pre-asymptotic range.

use crate::support::references as refs;

const L: f64 = 25.0;
const EI: f64 = 8.535e10;
const MPL: f64 = 2303.0;
const EIL: f64 = 8.535e14;

fn run(dt: f64, modes: usize, c: f64, speed: f64, residual: bool) -> Vec<(f64, f64, f64)> {
    let t_end = L / speed;
    let toml = format!(
        r#"
        [case.bridge]
        model = "beam"
        span = {L}
        EI = {EI}
        EI_lateral = {EIL}
        mass_per_length = {MPL}
        elements = 40
        damping_ratio = 0.0
        [[case.vehicles]]
        model = "sprung-mass"
        mass = 5750
        stiffness = 1595e3
        damping = {c}
        speed = {speed}
        [case.solver]
        approach_transition_m = 0.0
        dt = {dt}
        duration = {t_end}
        modes = {modes}
        "#
    );
    crate::support::cases::smooth_history(&toml, residual)
        .iter()
        .map(|s| (s.t, -s.midspan_vert_disp[0], -s.body_vert_acc[0]))
        .collect()
}

/// A monolithic Newmark (average acceleration) integration of the modal
/// beam + sprung mass, written independently of the stepper: unknowns
/// [q_1..q_N, u] at t_{n+1}, the wheel's velocity from the consistent
/// ẇ = Σ φ_n q̇_n + v φ_n' q_n. Returns (t, body acceleration down).
fn monolithic_newmark(case: &refs::SprungMassCase, dt: f64, t_end: f64) -> Vec<(f64, f64)> {
    use nalgebra::{DMatrix, DVector};
    let n = case.n_modes;
    let (l, v) = (case.span, case.speed);
    let mn = case.mass_per_length * l / 2.0;
    let om: Vec<f64> = (1..=n).map(|i| case.natural_frequency(i)).collect();
    let (a0, a1) = (4.0 / (dt * dt), 2.0 / dt);
    let mut q = vec![0.0; n];
    let mut qd = vec![0.0; n];
    let mut qa = vec![0.0; n];
    let (mut u, mut ud, mut ua) = (0.0, 0.0, 0.0);
    let steps = (t_end / dt).round() as usize;
    let mut out = vec![(0.0, 0.0)];
    let (k, c, mb) = (case.stiffness, case.damping, case.body_mass);
    for s in 1..=steps {
        let t = s as f64 * dt;
        let x = (v * t).min(l);
        let on = v * t <= l;
        let phi: Vec<f64> = (1..=n)
            .map(|i| {
                if on {
                    (i as f64 * std::f64::consts::PI * x / l).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let dphi: Vec<f64> = (1..=n)
            .map(|i| {
                let kn = i as f64 * std::f64::consts::PI / l;
                if on { kn * (kn * x).cos() } else { 0.0 }
            })
            .collect();
        // x_{n+1} = a0 y − hm, ẋ_{n+1} = a1 y − hc (average acceleration).
        let hm = |y: f64, yd: f64, ya: f64| a0 * y + 4.0 / dt * yd + ya;
        let hc = |y: f64, yd: f64| a1 * y + yd;
        let dim = n + 1;
        let mut a = DMatrix::<f64>::zeros(dim, dim);
        let mut b = DVector::<f64>::zeros(dim);
        // Suspension force fs = k(u − w) + c(u̇ − ẇ), w = φ·q,
        // ẇ = φ·q̇ + v φ'·q; as an affine function of the unknowns:
        // fs = Σ_j g_j y_j + g0.
        let mut g = vec![0.0; dim];
        for j in 0..n {
            g[j] = -k * phi[j] - c * (phi[j] * a1 + v * dphi[j]);
        }
        g[n] = k + c * a1;
        let mut g0 = c * (-hc(u, ud));
        for j in 0..n {
            g0 += c * phi[j] * hc(q[j], qd[j]);
        }
        // Modes: mn (q̈ + ω² q) = φ (Mg + fs).
        for i in 0..n {
            a[(i, i)] += mn * (a0 + om[i] * om[i]);
            b[i] += mn * hm(q[i], qd[i], qa[i]);
            for j in 0..dim {
                a[(i, j)] -= phi[i] * g[j];
            }
            b[i] += phi[i] * (mb * case.gravity + g0);
        }
        // Body: M ü + fs = 0.
        a[(n, n)] += mb * a0;
        b[n] += mb * hm(u, ud, ua);
        for j in 0..dim {
            a[(n, j)] += g[j];
        }
        b[n] -= g0;
        let y = a.lu().solve(&b).expect("solvable");
        for i in 0..n {
            let (qn, vn) = (y[i], a1 * y[i] - hc(q[i], qd[i]));
            let an = a0 * y[i] - hm(q[i], qd[i], qa[i]);
            q[i] = qn;
            qd[i] = vn;
            qa[i] = an;
        }
        let un = y[n];
        let vn = a1 * un - hc(u, ud);
        let an = a0 * un - hm(u, ud, ua);
        u = un;
        ud = vn;
        ua = an;
        out.push((t, ua));
    }
    out
}

fn case(n_modes: usize, c: f64, speed: f64) -> refs::SprungMassCase {
    refs::SprungMassCase {
        span: L,
        ei: EI,
        mass_per_length: MPL,
        damping_ratio: 0.0,
        body_mass: 5750.0,
        stiffness: 1595e3,
        damping: c,
        speed,
        gravity: 9.80665,
        n_modes,
    }
}

/// Max |error| of the stepper's body acceleration against the exact
/// solution and against the monolithic Newmark, as shares of the peak.
fn errors(n: usize, dt: f64) -> (f64, f64) {
    let (speed, c) = (27.0, 5.0e5);
    let cs = case(n, c, speed);
    let hist = run(dt, n, c, speed, false);
    let mono = monolithic_newmark(&cs, dt, L / speed);
    let exact = refs::sprung_mass_history(&cs, L / speed, dt);
    let k = hist.len().min(exact.len()).min(mono.len());
    let peak = exact[..k]
        .iter()
        .map(|s| s.body_acceleration.abs())
        .fold(0.0, f64::max);
    let e_exact = (0..k)
        .map(|i| (hist[i].2 - exact[i].body_acceleration).abs())
        .fold(0.0, f64::max);
    let e_mono = (0..k)
        .map(|i| (hist[i].2 - mono[i].1).abs())
        .fold(0.0, f64::max);
    (e_exact / peak, e_mono / peak)
}

#[test]
fn the_damper_sees_the_exact_contact_velocity_and_the_body_acceleration_converges_at_second_order()
{
    // (modes, measured stepper − monolithic bound, measured error at
    // 0.5 ms): 1 mode (15 Hz): 1.4e-4, 0.53 %; 2 modes (61 Hz): 2.9e-4,
    // 3.26 %.
    for (n, mono_tol, err_half_ms) in [(1usize, 5e-4, 0.0053), (2, 1e-3, 0.0326)] {
        let dts = [1e-3, 5e-4, 2.5e-4, 1.25e-4];
        let errs: Vec<(f64, f64)> = dts.iter().map(|&dt| errors(n, dt)).collect();
        for (dt, (e, m)) in dts.iter().zip(&errs) {
            println!(
                "{n} mode(s), dt = {dt:e}: error {:.4} % of peak, stepper − monolithic Newmark {:.5} %",
                100.0 * e,
                100.0 * m
            );
            assert!(*m < mono_tol, "{n} modes, dt = {dt}: {m:e}");
        }
        let order = (errs[0].0 / errs[3].0).log2() / 3.0;
        println!("{n} mode(s): observed order over dt 1 → 0.125 ms: {order:.3}");
        assert!(order > 1.9, "order {order}");
        assert!(
            errs[1].0 < 1.5 * err_half_ms,
            "error at 0.5 ms: {}",
            errs[1].0
        );
    }
}

#[test]
fn an_unresolved_highest_mode_sets_the_error_constant() {
    // Three modes (the third at 138 Hz, T = 7.2 ms): Newmark's period error
    // at T/7 shows in the body acceleration, and the second order appears
    // once dt ≤ T/20. Measured errors: 17.4, 9.9, 2.79, 0.70, 0.18 % at
    // dt = 1, 0.5, 0.25, 0.125, 0.0625 ms.
    let e: Vec<f64> = [1e-3, 2.5e-4, 1.25e-4, 6.25e-5]
        .iter()
        .map(|&dt| errors(3, dt).0)
        .collect();
    println!("3 modes: {e:?}");
    assert!(e[0] > 0.12, "coarse error {}", e[0]);
    let order = (e[1] / e[3]).log2() / 2.0;
    assert!(order > 1.9, "asymptotic order {order}");
    assert!(e[3] < 0.003);
}
