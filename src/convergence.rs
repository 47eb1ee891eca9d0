//! The discretisation probe (docs/DESIGN.md §7.1): one Monte Carlo sample
//! run three times — at the case's settings, with the bridge's modal
//! cut-off doubled, and with the time step halved — and each indicator's
//! relative change between the case's settings and each refinement.
//!
//! The probe answers "is this discretisation converged for this case?"
//! with the same excitations (the same seeded draws) in all three runs, so
//! the changes are the discretisation's alone. `vbcv converge` prints it;
//! every sweep runs it before its samples and writes it into
//! `manifest.json` (see [`probe_cells`] for which cells it probes).

use std::sync::Arc;

use crate::error::Result;
use crate::excitation::seeding::SampleKey;
use crate::input::Case;
use crate::prepare::PreparedBridge;
use crate::reduction::modal::ModalBasis;
use crate::run::{RunInputs, RunOptions, execute, setup_run_shared, structural_setup};
use crate::safety::{INDICATORS, N_INDICATORS};
use crate::solver::coupled::{BridgeModal, RunStatus};

/// Default `[sweep] convergence_tolerance`: the largest relative change of
/// an indicator under refinement that a sweep accepts without a warning.
pub const DEFAULT_TOLERANCE: f64 = 0.02;

/// The indicators of one probe run, or why it has none.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeRun {
    /// What was refined: "case", "cut-off x2" or "dt / 2".
    pub label: &'static str,
    /// Retained bridge modes.
    pub modes: usize,
    /// Modal cut-off frequency (Hz) of the retained modes: the highest
    /// retained mode's frequency.
    pub highest_mode_hz: f64,
    /// Time step (s).
    pub dt: f64,
    /// The indicators in [`INDICATORS`] order (NaN: not computed, or the
    /// run failed).
    pub values: [f64; N_INDICATORS],
    /// Why the run failed (empty when it ran to the end).
    pub failure: String,
}

/// The probe of one case and sample.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvergenceReport {
    /// The probed cell (0 for a single case).
    pub cell: u64,
    /// The probed sample.
    pub sample: u64,
    /// The case's settings, the doubled cut-off, the halved step.
    pub runs: [ProbeRun; 3],
}

/// Relative change of an indicator from `base` to `refined`:
/// |refined − base| / max(|base|, |refined|), 0 when both are 0, NaN when
/// either is not finite (not computed, or a failed run).
pub fn relative_change(base: f64, refined: f64) -> f64 {
    if !(base.is_finite() && refined.is_finite()) {
        return f64::NAN;
    }
    let scale = base.abs().max(refined.abs());
    if scale == 0.0 {
        0.0
    } else {
        (refined - base).abs() / scale
    }
}

impl ConvergenceReport {
    /// Per indicator: the relative change with the cut-off doubled and with
    /// dt halved.
    pub fn changes(&self) -> [[f64; 2]; N_INDICATORS] {
        std::array::from_fn(|i| {
            let b = self.runs[0].values[i];
            [
                relative_change(b, self.runs[1].values[i]),
                relative_change(b, self.runs[2].values[i]),
            ]
        })
    }

    /// The largest finite relative change over indicators and refinements
    /// (0 when there is none).
    pub fn worst(&self) -> f64 {
        self.changes()
            .iter()
            .flatten()
            .filter(|c| c.is_finite())
            .fold(0.0, |m: f64, &c| m.max(c))
    }

    /// The indicators whose change exceeds `tolerance`, as "name: +x.x %
    /// (cut-off x2), …" phrases, and the failed runs.
    pub fn exceedances(&self, tolerance: f64) -> Vec<String> {
        let mut out = Vec::new();
        for r in &self.runs {
            if !r.failure.is_empty() {
                out.push(format!("the {} run failed: {}", r.label, r.failure));
            }
        }
        for (i, c) in self.changes().iter().enumerate() {
            for (j, &v) in c.iter().enumerate() {
                if v > tolerance {
                    out.push(format!(
                        "{} changes by {:.1} % with {}",
                        INDICATORS[i],
                        100.0 * v,
                        self.runs[j + 1].label
                    ));
                }
            }
        }
        out
    }

    /// The report as printed by `vbcv converge`.
    pub fn table(&self) -> String {
        let mut s = String::new();
        for r in &self.runs {
            s += &format!(
                "  {:<11} {:>4} modes (highest {:>6.2} Hz), dt = {:.3e} s{}\n",
                r.label,
                r.modes,
                r.highest_mode_hz,
                r.dt,
                if r.failure.is_empty() {
                    String::new()
                } else {
                    format!("  FAILED: {}", r.failure)
                }
            );
        }
        s += &format!(
            "  {:<34} {:>12} {:>12} {:>12} {:>10} {:>10}\n",
            "indicator", "case", "cut-off x2", "dt / 2", "Δ cut-off", "Δ dt"
        );
        let ch = self.changes();
        let pct = |v: f64| {
            if v.is_nan() {
                "—".to_string()
            } else {
                format!("{:.2} %", 100.0 * v)
            }
        };
        let num = |v: f64| {
            if v.is_nan() {
                "—".to_string()
            } else {
                format!("{v:.5e}")
            }
        };
        for (i, name) in INDICATORS.iter().enumerate() {
            s += &format!(
                "  {:<34} {:>12} {:>12} {:>12} {:>10} {:>10}\n",
                name,
                num(self.runs[0].values[i]),
                num(self.runs[1].values[i]),
                num(self.runs[2].values[i]),
                pct(ch[i][0]),
                pct(ch[i][1])
            );
        }
        s
    }

    /// The report for `manifest.json`: the probed cell and sample, each
    /// run's settings, and per indicator its values and relative changes
    /// (null where not computed).
    pub fn to_json(&self) -> serde_json::Value {
        let f = |v: f64| {
            if v.is_finite() {
                serde_json::json!(v)
            } else {
                serde_json::Value::Null
            }
        };
        let ch = self.changes();
        let indicators: serde_json::Map<String, serde_json::Value> = INDICATORS
            .iter()
            .enumerate()
            .map(|(i, name)| {
                (
                    name.to_string(),
                    serde_json::json!({
                        "values": self.runs.iter().map(|r| f(r.values[i])).collect::<Vec<_>>(),
                        "change_cutoff_doubled": f(ch[i][0]),
                        "change_dt_halved": f(ch[i][1]),
                    }),
                )
            })
            .collect();
        serde_json::json!({
            "cell": self.cell,
            "sample": self.sample,
            "runs": self.runs.iter().map(|r| serde_json::json!({
                "label": r.label,
                "modes": r.modes,
                "highest_mode_hz": r.highest_mode_hz,
                "dt_s": r.dt,
                "failure": if r.failure.is_empty() { serde_json::Value::Null } else { r.failure.clone().into() },
            })).collect::<Vec<_>>(),
            "max_change": self.worst(),
            "indicators": indicators,
        })
    }
}

/// The case with its modal cut-off doubled: twice the modes when they are
/// given by count, else twice `max_frequency_hz`; every mode below it is
/// kept (`min_mode_participation` = 0), so the probe checks the modes the
/// case's participation drops as well as those above its cut-off.
pub fn doubled_cutoff(case: &Case) -> Case {
    let mut c = case.clone();
    c.solver.min_mode_participation = 0.0;
    match c.solver.modes {
        Some(n) => c.solver.modes = Some(2 * n),
        None => c.solver.max_frequency_hz *= 2.0,
    }
    c
}

/// The case with its time step halved (recording every step as often in
/// time).
pub fn halved_dt(case: &Case) -> Case {
    let mut c = case.clone();
    c.solver.dt *= 0.5;
    c.solver.output_every = c.solver.output_every.saturating_mul(2);
    c
}

/// A modal reduction to run on.
pub type Structure = (Arc<ModalBasis>, Arc<BridgeModal>);

/// A refinement the elastic contact's step check refuses (more modes
/// bring the excitation closer to the wheelsets' contact frequency, so dt
/// must resolve that vibration: docs/DESIGN.md §3.3) runs at the halved dt
/// the check accepts, at most three halvings: a finer reference than asked
/// for, whose dt the report gives. Any other refusal stands.
fn accepted_step(
    case: &Case,
    bridge: &PreparedBridge,
    basis: Arc<ModalBasis>,
    modal: Arc<BridgeModal>,
) -> Result<(Case, crate::run::RunSetup)> {
    let mut c = case.clone();
    let mut halvings = 0;
    loop {
        match setup_run_shared(&c, bridge, basis.clone(), modal.clone()) {
            Ok(setup) => return Ok((c, setup)),
            Err(crate::VbcvError::Invalid { key, .. })
                if key == "case.solver.contact" && halvings < 3 =>
            {
                c = halved_dt(&c);
                halvings += 1;
            }
            Err(e) => return Err(e),
        }
    }
}

/// One probe run: the sample's envelope on a structure.
fn probe_run(
    label: &'static str,
    case: &Case,
    bridge: &PreparedBridge,
    structure: Result<Structure>,
    key: SampleKey,
) -> ProbeRun {
    let mut run = ProbeRun {
        label,
        modes: 0,
        highest_mode_hz: f64::NAN,
        dt: case.solver.dt,
        values: [f64::NAN; N_INDICATORS],
        failure: String::new(),
    };
    let result = (|| -> Result<crate::run::RunResult> {
        let (basis, modal) = structure?;
        run.modes = basis.len();
        run.highest_mode_hz = basis
            .modes
            .iter()
            .map(|m| m.frequency_hz)
            .fold(f64::NAN, f64::max);
        let (case, setup) = accepted_step(case, bridge, basis, modal)?;
        run.dt = case.solver.dt;
        let inputs = RunInputs::draw(&case, bridge, &setup, key)?;
        execute(&case, bridge, &setup, &inputs, false)
    })();
    match result {
        Ok(r) => match r.status {
            RunStatus::Ok => run.values = r.envelope.values(),
            RunStatus::Diverged { t, reason } => {
                run.failure = format!("diverged at t = {t:.4} s: {reason}")
            }
        },
        Err(e) => run.failure = e.to_string(),
    }
    run
}

/// Probe one case: sample `key` at the case's settings (on `structure`
/// when given, else its own modal reduction), with the cut-off doubled and
/// with dt halved. An input the case's own settings refuse is an error;
/// a refinement that fails (e.g. a doubled cut-off that dt no longer
/// resolves) is reported in its run.
pub fn probe_case(
    case: &Case,
    bridge: &PreparedBridge,
    structure: Option<Structure>,
    key: SampleKey,
) -> Result<ConvergenceReport> {
    let own = match structure {
        Some(s) => s,
        None => structural_setup(case, bridge, RunOptions::default())?,
    };
    // The case's own settings must be valid: refuse as the run would.
    setup_run_shared(case, bridge, own.0.clone(), own.1.clone())?;
    let fine = doubled_cutoff(case);
    let half = halved_dt(case);
    // The three runs are independent: concurrently (rayon's pool), so
    // the probe adds little serial time to a sweep.
    let (base, (cut, dt)) = rayon::join(
        || probe_run("case", case, bridge, Ok(own.clone()), key),
        || {
            rayon::join(
                || {
                    probe_run(
                        "cut-off x2",
                        &fine,
                        bridge,
                        structural_setup(&fine, bridge, RunOptions::default()),
                        key,
                    )
                },
                || probe_run("dt / 2", &half, bridge, Ok(own.clone()), key),
            )
        },
    );
    let runs = [base, cut, dt];
    Ok(ConvergenceReport {
        cell: key.cell,
        sample: key.sample,
        runs,
    })
}

/// The discretisation of a cell: what the probe's verdict carries over to
/// (structure, cut-off, step, contact); cells that share it share a probe.
fn discretisation_key(case: &Case) -> String {
    serde_json::to_string(&(
        &case.bridge,
        case.solver.modes,
        case.solver.max_frequency_hz,
        case.solver.dt,
        case.solver.contact,
        case.solver.elastic,
    ))
    .unwrap_or_default()
}

/// How demanding a cell is on its discretisation: the highest vehicle
/// speed (the shortest excitation periods, and the shortest run), then the
/// strongest wind and earthquake.
fn demand(case: &Case) -> (f64, f64, f64) {
    let speed = case.vehicles.iter().map(|v| v.speed).fold(0.0, f64::max);
    let wind = case.wind.as_ref().map_or(0.0, |w| w.mean_speed);
    let pga = case.seismic.as_ref().map_or(0.0, |s| s.pga_g);
    (speed, wind, pga)
}

/// The cells a sweep probes, given its cells' cases in grid order: per
/// distinct discretisation (bridge, modal cut-off, dt, contact), its most
/// demanding cell ([`demand`]; the first in grid order among equals).
/// Cells differing only in speed, wind, PGA or running share a probe, so
/// the nightly grid probes 2 cells (rigid, LRB), not 32; with
/// `step_travel_m` the step follows the speed, so each distinct step is a
/// group of its own, probed at its fastest cell.
pub fn probe_cells(cases: &[&Case]) -> Vec<usize> {
    let mut best: std::collections::BTreeMap<String, usize> = Default::default();
    for (i, case) in cases.iter().enumerate() {
        let key = discretisation_key(case);
        let d = demand(case);
        match best.get(&key) {
            Some(&j) if demand(cases[j]) >= d => {}
            _ => {
                best.insert(key, i);
            }
        }
    }
    let mut cells: Vec<usize> = best.into_values().collect();
    cells.sort_unstable();
    cells
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_change_is_symmetric_and_handles_zero_and_nan() {
        assert_eq!(relative_change(0.0, 0.0), 0.0);
        assert!((relative_change(1.0, 1.1) - 0.1 / 1.1).abs() < 1e-15);
        assert_eq!(relative_change(1.0, 1.1), relative_change(1.1, 1.0));
        assert_eq!(relative_change(0.0, 1e-9), 1.0);
        assert!(relative_change(f64::NAN, 1.0).is_nan());
        assert!(relative_change(1.0, f64::INFINITY).is_nan());
    }
}
