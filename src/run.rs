//! Setting up and running one coupled simulation of a case.

use std::sync::Arc;

use crate::error::{Refusal, Result, VbcvError};
use crate::input::{Case, ContactModel, ElasticContactParams, RunningDirection, VehicleModel};
use crate::loads::{
    BridgeWindStation, VehicleWindExposure, bridge_wind_section, bridge_wind_stations,
};
use crate::model::vehicle_matrices::{ElasticContact, VehicleMatrices, hertz_stiffness};
use crate::prepare::PreparedBridge;
use crate::reduction::modal::{ModalBasis, ModeRequest, modal_analysis};
use crate::solver::coupled::{
    BridgeModal, Kinematics, PlacedVehicle, bridge_modal, participating_modes,
};
use crate::solver::newmark::{Newmark, period_elongation};

/// Everything a run needs besides the excitations.
pub struct RunSetup {
    /// The retained bridge modes (shared by every run on this structure).
    pub basis: Arc<ModalBasis>,
    /// Modal interface data (shared).
    pub modal: Arc<BridgeModal>,
    /// The vehicles.
    pub vehicles: Vec<PlacedVehicle>,
    /// Newmark coefficients.
    pub newmark: Newmark,
    /// Number of steps.
    pub steps: usize,
    /// Duration (s).
    pub duration: f64,
    /// Warnings for the user (e.g. a coarse step).
    pub warnings: Vec<String>,
    /// The joint at the deck ends: the approach rail's load-sharing length
    /// and its bending length (m).
    pub approach: crate::solver::coupled::ApproachJoint,
}

/// Options beyond the case.
#[derive(Clone, Copy, Debug)]
pub struct RunOptions {
    /// Keep the static residual flexibility of the truncated modes.
    pub residual_flexibility: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            residual_flexibility: true,
        }
    }
}

/// Matrices of a vehicle spec.
pub fn vehicle_matrices(model: &VehicleModel, gravity: f64) -> VehicleMatrices {
    match model {
        VehicleModel::MovingForce(p) => VehicleMatrices::moving_force(p.force),
        VehicleModel::SprungMass(p) => {
            VehicleMatrices::sprung_mass(p.mass, p.stiffness, p.damping, gravity)
        }
        VehicleModel::ContainerVehicle(p) => VehicleMatrices::container_vehicle(p, gravity),
    }
}

/// A vehicle on the elastic contact (docs/DESIGN.md §3.3): the linearised Hertz
/// stiffness at its static wheel load unless given, and the gravitational
/// stiffness W ε / b unless given. Every wheelset counts two wheels.
pub fn elastic_vehicle(
    m: &VehicleMatrices,
    model: &VehicleModel,
    e: &ElasticContactParams,
    speed: f64,
) -> VehicleMatrices {
    m.with_elastic_contact(&elastic_contact(m, model, e, speed))
}

/// The contact springs [`elastic_vehicle`] puts under a vehicle: the
/// given values, or the defaults derived from its axle load and wheels.
pub fn elastic_contact(
    m: &VehicleMatrices,
    model: &VehicleModel,
    e: &ElasticContactParams,
    speed: f64,
) -> ElasticContact {
    let axle_load = m
        .wheelsets
        .iter()
        .map(|w| w.static_load)
        .fold(0.0, f64::max);
    let radius = match model {
        VehicleModel::ContainerVehicle(p) => p.wheel_radius,
        _ => e.wheel_radius,
    };
    let hertz = e
        .hertz_stiffness
        .unwrap_or_else(|| hertz_stiffness(0.5 * axle_load, radius));
    let gravitational = e
        .gravitational_stiffness
        .unwrap_or(axle_load * e.contact_angle_parameter / m.half_contact.max(1e-3));
    ElasticContact {
        hertz_stiffness: hertz,
        lateral_creep_coefficient: e.lateral_creep_coefficient,
        gravitational_stiffness: gravitational,
        speed,
        flange_clearance: e.flange_clearance,
        flange_stiffness: e.flange_stiffness,
        lift_off: e.lift_off,
    }
}

/// Whether the elastic contact's wheelsets, of highest contact frequency
/// `fc` (Hz), can run at the case's dt (docs/DESIGN.md §3.3): either dt
/// resolves their vibration on the contact springs (at least 10 steps per
/// period), or that vibration lies well above everything that excites it
/// — at least 4 × the highest of the retained bridge modes
/// (`highest_mode_hz`) and the track's highest excitation frequency
/// v/λ_min — so that its response is quasi-static and Newmark's rule,
/// whose forced response below the contact frequency is accurate at any
/// step, carries it without resolving it. In between, the step would
/// distort a resonant response: refused, naming `case.solver.contact`.
pub fn contact_step_check(case: &Case, fc: f64, highest_mode_hz: f64) -> Result<()> {
    let dt = case.solver.dt;
    let speed = case.vehicles.iter().map(|v| v.speed).fold(0.0, f64::max);
    let track_hz = case
        .track
        .as_ref()
        .map_or(0.0, |t| speed / t.band_wavelength_m[0]);
    let excited = highest_mode_hz.max(track_hz);
    if dt * fc <= 0.1 {
        return Ok(());
    }
    if case.solver.elastic.lift_off {
        // A landing wheel strikes its rail and rings at the contact
        // frequency, whatever the excitation's frequencies: the step must
        // resolve that vibration (docs/DESIGN.md §3.3).
        return Err(Refusal::new(
            "case.solver.elastic.lift_off",
            "true",
            format!(
                "a wheel that lifts off lands with an impact that rings at the wheelsets' contact frequency, {fc:.1} Hz, which dt = {dt} s does not resolve (it needs dt ≤ {:.2e} s); lower dt or leave lift_off out",
                0.1 / fc
            ),
        )
        .in_file(&case.source));
    }
    if fc >= 4.0 * excited {
        return Ok(());
    }
    Err(Refusal::new(
        "case.solver.contact",
        "\"elastic\"",
        format!(
            "the wheelsets vibrate on their contact springs at {fc:.1} Hz: dt = {dt} s does not resolve that (it needs dt ≤ {:.2e} s) and it is not far enough above the excitation (modes and track up to {excited:.1} Hz; it must be ≥ 4 × that) to be carried quasi-statically; lower dt, retain fewer modes (case.solver.max_frequency_hz) or use contact = \"kinematic\"",
            0.1 / fc
        ),
    )
    .in_file(&case.source))
}

/// The modal reduction of a bridge for a case's mode request: done once per
/// distinct structure and shared by every cell and sample that uses it.
pub fn structural_setup(
    case: &Case,
    bridge: &PreparedBridge,
    opts: RunOptions,
) -> Result<(Arc<ModalBasis>, Arc<BridgeModal>)> {
    let s = &case.solver;
    let request = match s.modes {
        Some(c) => ModeRequest::Count(c),
        None => ModeRequest::MaxFrequency(s.max_frequency_hz),
    };
    let basis = modal_analysis(&bridge.model, &bridge.assembled, request)
        .map_err(|e| e.in_file(&case.source))?;
    if basis.is_empty() {
        return Err(Refusal::new(
            "case.solver.max_frequency_hz",
            s.max_frequency_hz,
            "no bridge mode lies below this cut-off",
        )
        .in_file(&case.source));
    }
    // Only the modes that take part in the coupled run (docs/DESIGN.md
    // §3.3): the others are carried statically by the residual flexibility.
    let keep = participating_modes(
        &bridge.model,
        &bridge.assembled,
        &basis,
        s.min_mode_participation,
    );
    let basis = if keep.len() < basis.len() {
        basis.select(&keep)
    } else {
        basis
    };
    let mut modal = bridge_modal(
        &bridge.model,
        &bridge.assembled,
        &basis,
        opts.residual_flexibility,
    )?;
    // The deck accelerations in the band of docs/DESIGN.md §6: its modes,
    // low-pass filtered at twice the band.
    let band = s
        .deck_acceleration_band_hz
        .unwrap_or_else(|| crate::solver::coupled::deck_acceleration_band_hz(&modal.omega));
    modal = modal.with_acceleration_band(band);
    Ok((Arc::new(basis), Arc::new(modal)))
}

/// Modes, vehicles, step and duration of a case on a prepared bridge.
pub fn setup_run(case: &Case, bridge: &PreparedBridge, opts: RunOptions) -> Result<RunSetup> {
    let (basis, modal) = structural_setup(case, bridge, opts)?;
    setup_run_shared(case, bridge, basis, modal)
}

/// [`setup_run`] with a shared modal reduction.
pub fn setup_run_shared(
    case: &Case,
    bridge: &PreparedBridge,
    basis: Arc<ModalBasis>,
    modal: Arc<BridgeModal>,
) -> Result<RunSetup> {
    let s = &case.solver;
    let mut warnings = Vec::new();
    let w_max = check_step_and_band(case, &basis, &modal, &mut warnings)?;
    let approach = crate::solver::coupled::ApproachJoint {
        transition: s.approach_transition_m,
        rail_bending: s.rail_bending_m(&case.bridge),
    };
    let mut vehicles = Vec::new();
    let mut hunting_next = 0usize;
    let mut t_last: f64 = 0.0;
    for (i, v) in case.vehicles.iter().enumerate() {
        let (placed, t_leave) = place_vehicle(
            case,
            bridge.model.span,
            i,
            v,
            w_max,
            &approach,
            &mut hunting_next,
            &mut warnings,
        )?;
        t_last = t_last.max(t_leave);
        vehicles.push(placed);
    }
    let (duration, steps) = run_length(case, t_last)?;
    Ok(RunSetup {
        basis,
        modal,
        vehicles,
        newmark: Newmark::new(s.dt, s.newmark_gamma, s.newmark_beta),
        steps,
        duration,
        warnings,
        approach,
    })
}

/// The step against the highest retained mode (refused above T/5, warned
/// above T/10) and the cut-off against the deck-acceleration band; returns
/// the highest retained circular frequency (rad/s).
fn check_step_and_band(
    case: &Case,
    basis: &ModalBasis,
    modal: &BridgeModal,
    warnings: &mut Vec<String>,
) -> Result<f64> {
    let s = &case.solver;
    // The step must resolve the highest retained mode (docs/DESIGN.md §5).
    let w_max = basis.modes.iter().map(|m| m.omega).fold(0.0, f64::max);
    let t_min = 2.0 * std::f64::consts::PI / w_max;
    if s.dt > t_min / 5.0 {
        return Err(Refusal::new(
            "case.solver.dt",
            s.dt,
            format!(
                "too coarse for the highest retained mode ({:.2} Hz, period {:.4} s): Newmark's period error would be {:.0} %; use dt ≤ {:.2e} s (T/20) or retain fewer modes",
                w_max / (2.0 * std::f64::consts::PI),
                t_min,
                100.0 * period_elongation(w_max, s.dt),
                t_min / 20.0
            ),
        )
        .in_file(&case.source));
    }
    if s.dt > t_min / 10.0 {
        warnings.push(format!(
            "dt = {} s gives only {:.1} steps per period of the highest retained mode ({:.2} Hz); suggested dt ≤ {:.2e} s",
            s.dt,
            t_min / s.dt,
            w_max / (2.0 * std::f64::consts::PI),
            t_min / 20.0
        ));
    }
    // The deck accelerations sum the modes of their band (docs/DESIGN.md
    // §6): a cut-off below the band leaves part of it out.
    let band = modal
        .acceleration_band_hz
        .unwrap_or_else(|| crate::solver::coupled::deck_acceleration_band_hz(&modal.omega));
    let f_max = w_max / (2.0 * std::f64::consts::PI);
    if f_max < band && modal.k == basis.len() && s.modes.is_none() && s.max_frequency_hz < band {
        warnings.push(format!(
            "the retained modes end at {f_max:.1} Hz, below the deck-acceleration band of {band:.1} Hz (EN 1990 A2.4.4.2.1): the bridge accelerations miss the modes between; raise case.solver.max_frequency_hz to at least {band:.1}"
        ));
    }
    Ok(w_max)
}

/// Vehicle `i` of the case placed on the bridge: its matrices (with the
/// elastic contact if chosen), kinematics and hunting index, checked to
/// run on the bridge within the run. Returns it with the time its last
/// axle leaves the bridge. `hunting_next` counts the container vehicles'
/// wheelsets so far.
#[allow(clippy::too_many_arguments)]
fn place_vehicle(
    case: &Case,
    span: f64,
    i: usize,
    v: &crate::input::VehicleSpec,
    w_max: f64,
    approach: &crate::solver::coupled::ApproachJoint,
    hunting_next: &mut usize,
    warnings: &mut Vec<String>,
) -> Result<(PlacedVehicle, f64)> {
    let s = &case.solver;
    let mut matrices = vehicle_matrices(&v.model, s.gravity);
    if s.contact == ContactModel::Elastic {
        if v.stop_position.is_some() {
            return Err(Refusal::new(
                format!("case.vehicles[{i}].stop_position"),
                v.stop_position.unwrap_or_default(),
                "the elastic contact's creep dashpot 2 f22 / v needs a running speed: brake to a stop only with contact = \"kinematic\"",
            )
            .in_file(&case.source));
        }
        matrices = elastic_vehicle(&matrices, &v.model, &s.elastic, v.speed);
        if let Some(fc) = matrices.contact_frequency_hz() {
            contact_step_check(case, fc, w_max / (2.0 * std::f64::consts::PI))?;
        }
    }
    let sign = match v.direction {
        RunningDirection::PlusX => 1.0,
        RunningDirection::MinusX => -1.0,
    };
    let offs: Vec<f64> = matrices.wheelsets.iter().map(|w| w.offset).collect();
    let (front, rear) = (
        offs.iter().cloned().fold(f64::MIN, f64::max),
        offs.iter().cloned().fold(f64::MAX, f64::min),
    );
    // Time when the last axle has left the bridge, and when the first
    // reaches it.
    let (t_leave, t_reach) = if sign > 0.0 {
        (
            (span - (v.entry_position + rear)) / v.speed,
            (0.0 - (v.entry_position + front)) / v.speed,
        )
    } else {
        (
            (v.entry_position - rear) / v.speed,
            (v.entry_position - front - span) / v.speed,
        )
    };
    if let Some(d) = s.duration
        && t_reach > d
    {
        return Err(Refusal::new(
            format!("case.vehicles[{i}].entry_position"),
            v.entry_position,
            format!("the vehicle reaches the bridge only at t = {t_reach:.2} s, after the end of the run (duration = {d} s)"),
        )
        .in_file(&case.source));
    }
    if t_leave < 0.0 && v.stop_position.is_none() {
        return Err(Refusal::new(
            format!("case.vehicles[{i}].entry_position"),
            v.entry_position,
            format!(
                "the vehicle starts beyond the bridge and never runs on it (direction {:?})",
                v.direction
            ),
        )
        .in_file(&case.source));
    }
    // A wheelset that starts on the deck or within the joint's reach
    // starts from the static state while it moves: its first moments
    // are a start-up transient, not the crossing (docs/DESIGN.md §5).
    let reach = approach.reach();
    if v.speed > 0.0
        && v.stop_position.is_none()
        && let Some(x) = offs
            .iter()
            .map(|o| v.entry_position + sign * o)
            .find(|&x| x > -reach && x < span + reach)
    {
        warnings.push(format!(
            "vehicle {}: a wheelset starts at x = {x:.2} m, on the deck or within {reach} m of a deck end: the run starts from the static state, so its first moments are a start-up transient; start the vehicle further back (entry_position)",
            i + 1
        ));
    } else if v.speed > 0.0
        && case.solver.start_fade_m > 0.0
        && let Some(x) = offs
            .iter()
            .map(|o| v.entry_position + sign * o + sign * case.solver.start_fade_m)
            .find(|&x| x > -reach && x < span + reach)
    {
        warnings.push(format!(
            "vehicle {}: a wheelset's prescribed inputs are still fading in at x = {x:.2} m, on the deck or within {reach} m of a deck end (case.solver.start_fade_m = {} m): start the vehicle further back (entry_position) or shorten the fade",
            i + 1,
            case.solver.start_fade_m
        ));
    }
    let hunting_index = match v.model {
        VehicleModel::ContainerVehicle(_) => {
            let h = *hunting_next;
            *hunting_next += matrices.wheelsets.len();
            Some(h)
        }
        _ => None,
    };
    let stop = v.stop_position.map(|x| (x, v.deceleration));
    let placed = PlacedVehicle {
        matrices,
        kinematics: Kinematics {
            entry: v.entry_position,
            speed: v.speed,
            start_fade: case.solver.start_fade_m,
            sign,
            stop,
        },
        line: v.line,
        hunting_index,
    };
    Ok((placed, t_leave))
}

/// The run's duration (given, or until the last axle of the last vehicle
/// has left the bridge) and its number of steps.
fn run_length(case: &Case, t_last: f64) -> Result<(f64, usize)> {
    let s = &case.solver;
    let duration = match s.duration {
        Some(d) => d,
        None if !case.vehicles.is_empty()
            && case.vehicles.iter().all(|v| v.stop_position.is_none()) =>
        {
            t_last
        }
        None => {
            return Err(Refusal::new(
                "case.solver.duration",
                "missing",
                "give a duration when no vehicle crosses the bridge completely",
            )
            .in_file(&case.source));
        }
    };
    if !(duration > 0.0) {
        return Err(VbcvError::Invalid {
            file: case.source.clone(),
            key: "case.solver.duration".into(),
            value: duration.to_string(),
            reason: "the run would be empty".into(),
        });
    }
    let steps = (duration / s.dt).ceil() as usize;
    if steps > 50_000_000 {
        return Err(
            Refusal::new("case.solver.dt", s.dt, format!("{steps} steps: too many"))
                .in_file(&case.source),
        );
    }
    Ok((duration, steps))
}

impl RunSetup {
    /// The coupled problem of this set-up on its bridge, from the bridge's
    /// `initial` modal state (q, q̇, q̈) if any (the wind pre-run's).
    pub fn problem<'a>(
        &'a self,
        bridge: &'a PreparedBridge,
        initial: Option<&'a (Vec<f64>, Vec<f64>, Vec<f64>)>,
    ) -> crate::solver::coupled::CoupledProblem<'a> {
        crate::solver::coupled::CoupledProblem {
            model: &bridge.model,
            assembled: &bridge.assembled,
            bridge: &self.modal,
            vehicles: &self.vehicles,
            newmark: self.newmark,
            steps: self.steps,
            approach: self.approach,
            initial_modal_state: initial,
        }
    }
}

/// Run a set-up case on its bridge with the given inputs; `recorder` sees
/// every step.
pub fn simulate(
    bridge: &PreparedBridge,
    setup: &RunSetup,
    track: &dyn crate::solver::coupled::TrackInput,
    env: &dyn crate::solver::coupled::EnvironmentInput,
    initial: Option<&(Vec<f64>, Vec<f64>, Vec<f64>)>,
    recorder: &mut dyn crate::solver::coupled::Recorder,
) -> crate::solver::coupled::RunStatus {
    let problem = setup.problem(bridge, initial);
    let mut stepper = crate::solver::coupled::CoupledStepper::new(&problem);
    stepper.run(&problem, track, env, recorder)
}

/// The result of one run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// How it ended.
    pub status: crate::solver::coupled::RunStatus,
    /// Maxima of the indicators.
    pub envelope: crate::response::Envelope,
    /// Where and when the geometric derailment utilisation peaked.
    pub worst_simultaneous: crate::response::SimultaneousWheelRail,
    /// The limits in force.
    pub limits: crate::safety::Limits,
    /// Recorded steps (empty unless a history was asked for).
    pub history: Vec<crate::solver::coupled::StepOutput>,
    /// Wall time of the integration (s).
    pub wall_time_s: f64,
}

/// Both recorders at once: the envelope sees every step (a maximum must
/// not fall between recorded steps), the history every `every`-th.
struct Both<'a> {
    env: &'a mut crate::response::EnvelopeRecorder,
    hist: Option<&'a mut crate::response::HistoryRecorder>,
    every: usize,
    seen: usize,
}

impl crate::solver::coupled::Recorder for Both<'_> {
    fn record(&mut self, out: &crate::solver::coupled::StepOutput) {
        self.env.record(out);
        if self.seen.is_multiple_of(self.every)
            && let Some(h) = self.hist.as_mut()
        {
            h.record(out);
        }
        self.seen += 1;
    }
}

/// Run a case on its prepared bridge with given inputs, recording the
/// envelope at every step and, if `keep_history`, the history at every
/// `output_every`-th.
pub fn execute(
    case: &Case,
    bridge: &PreparedBridge,
    setup: &RunSetup,
    inputs: &RunInputs,
    keep_history: bool,
) -> Result<RunResult> {
    use crate::solver::coupled::Recorder;
    let limits = run_limits(case, bridge)?;
    let mut env_rec = envelope_recorder(setup, &limits);
    let mut hist = crate::response::HistoryRecorder::default();
    let start = std::time::Instant::now();
    let status = {
        let mut both = Both {
            env: &mut env_rec,
            hist: keep_history.then_some(&mut hist),
            every: case.solver.output_every.max(1),
            seen: 0,
        };
        let rec: &mut dyn Recorder = &mut both;
        simulate(
            bridge,
            setup,
            inputs,
            inputs,
            inputs.initial_modal_state.as_ref(),
            rec,
        )
    };
    Ok(RunResult {
        status,
        worst_simultaneous: env_rec.worst_simultaneous,
        envelope: env_rec.envelope,
        limits,
        history: hist.steps,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// [`execute`] for several samples of one case at once, without histories:
/// run in lockstep, so that they share each step's position-only work
/// (`CoupledStepper::run_lockstep`; docs/DESIGN.md §5). Each result is
/// bit-identical to its sample's own [`execute`]; the wall time is the
/// group's, shared equally.
pub fn execute_lockstep(
    case: &Case,
    bridge: &PreparedBridge,
    setup: &RunSetup,
    inputs: &[RunInputs],
) -> Result<Vec<RunResult>> {
    use crate::solver::coupled::{CoupledProblem, CoupledStepper, Recorder};
    let limits = run_limits(case, bridge)?;
    let problems: Vec<CoupledProblem<'_>> = inputs
        .iter()
        .map(|i| setup.problem(bridge, i.initial_modal_state.as_ref()))
        .collect();
    let mut recorders: Vec<_> = inputs
        .iter()
        .map(|_| envelope_recorder(setup, &limits))
        .collect();
    let start = std::time::Instant::now();
    let statuses = {
        let mut steppers: Vec<CoupledStepper> = problems.iter().map(CoupledStepper::new).collect();
        let io: Vec<(
            &dyn crate::solver::coupled::TrackInput,
            &dyn crate::solver::coupled::EnvironmentInput,
        )> = inputs.iter().map(|i| (i as _, i as _)).collect();
        let mut recs: Vec<&mut dyn Recorder> = recorders
            .iter_mut()
            .map(|r| r as &mut dyn Recorder)
            .collect();
        CoupledStepper::run_lockstep(&mut steppers, &problems, &io, &mut recs)
    };
    let wall = start.elapsed().as_secs_f64() / inputs.len().max(1) as f64;
    Ok(statuses
        .into_iter()
        .zip(recorders)
        .map(|(status, r)| RunResult {
            status,
            worst_simultaneous: r.worst_simultaneous,
            envelope: r.envelope,
            limits,
            history: Vec::new(),
            wall_time_s: wall,
        })
        .collect())
}

/// The limits a case's run is judged by.
fn run_limits(case: &Case, bridge: &PreparedBridge) -> Result<crate::safety::Limits> {
    crate::safety::Limits::resolve_with_bearings(
        bridge.model.span,
        bearing_capacity(case),
        &case.limits,
    )
    .map_err(|r| r.in_file(&case.source))
}

/// An empty envelope recorder for a run of `setup` judged by `limits`.
fn envelope_recorder(
    setup: &RunSetup,
    limits: &crate::safety::Limits,
) -> crate::response::EnvelopeRecorder {
    crate::response::EnvelopeRecorder {
        static_wheel_loads: setup
            .vehicles
            .iter()
            .flat_map(|v| v.matrices.wheelsets.iter().map(|w| w.static_load / 2.0))
            .collect(),
        wheel_rail_limits: (
            limits.wheel_rail_vert_rel_disp_m,
            limits.wheel_rail_lat_rel_disp_m,
        ),
        ..Default::default()
    }
}

/// The LRB displacement capacity t_r·γ_a of a case's bearings (m), the
/// limit `bearing_disp_m` is compared with (docs/DESIGN.md §6); None on
/// rigid supports.
pub fn bearing_capacity(case: &Case) -> Option<f64> {
    match &case.bridge {
        crate::input::BridgeSpec::ActTruss(p)
            if p.support == crate::model::act_truss::SupportType::Lrb =>
        {
            Some(p.lrb.displacement_capacity())
        }
        crate::input::BridgeSpec::Explicit(e) => e
            .links
            .iter()
            .filter_map(|l| l.lrb.map(|b| b.displacement_capacity()))
            .reduce(f64::min),
        _ => None,
    }
}

fn bearing_model(case: &Case) -> Option<&'static str> {
    match &case.bridge {
        crate::input::BridgeSpec::ActTruss(p)
            if p.support == crate::model::act_truss::SupportType::Lrb =>
        {
            Some(p.lrb.model.name())
        }
        _ => None,
    }
}

/// The `summary.json` document of a run.
pub fn summary_json(case: &Case, setup: &RunSetup, r: &RunResult) -> serde_json::Value {
    use serde_json::json;
    let (verdicts, derail) = crate::safety::verdicts(&r.envelope, &r.limits);
    let mut ind = serde_json::Map::new();
    let mut lim = serde_json::Map::new();
    let mut ver = serde_json::Map::new();
    let mut all_ok = true;
    for (name, v) in &verdicts {
        ind.insert(name.to_string(), json!(v.value));
        lim.insert(name.to_string(), json!(v.limit));
        ver.insert(name.to_string(), json!(v.ok));
        all_ok &= v.ok;
    }
    ver.insert("geometric_derailment".into(), json!(derail));
    ver.insert(
        "all_ok".into(),
        json!(all_ok && !derail && r.status == crate::solver::coupled::RunStatus::Ok),
    );
    let (status, diverged_at) = match &r.status {
        crate::solver::coupled::RunStatus::Ok => ("ok", None),
        crate::solver::coupled::RunStatus::Diverged { t, .. } => ("diverged", Some(*t)),
    };
    json!({
        "case": case.name,
        "status": status,
        "diverged_at_s": diverged_at,
        "indicators": ind,
        "limits": lim,
        "verdict": ver,
        "response": {
            "bridge_vert_displacement_abs_m": r.envelope.bridge_vert_displacement_abs_m,
            "bridge_lat_displacement_abs_m": r.envelope.bridge_lat_displacement_abs_m,
            "bearing_disp_m": r.envelope.bearing_disp_m,
            "bearing_disp_capacity_m": bearing_capacity(case),
            "bearing_model": bearing_model(case),
        },
        "wheel_rail_simultaneous": {
            "t_s": r.worst_simultaneous.t,
            "wheelset": r.worst_simultaneous.wheelset,
            "displacements_m": [
                r.worst_simultaneous.displacements.0,
                r.worst_simultaneous.displacements.1
            ],
        },
        "run": {
            "dt_s": setup.newmark.dt,
            "steps": setup.steps,
            "duration_s": setup.duration,
            "bridge_modes": setup.basis.len(),
            "highest_mode_hz": setup.basis.modes.last().map(|m| m.frequency_hz),
            "residual_flexibility": setup.modal.has_residual_flexibility(),
            "wall_time_s": r.wall_time_s,
            "engine": concat!("vbcv ", env!("CARGO_PKG_VERSION")),
            "warnings": setup.warnings,
        },
    })
}

/// A vehicle's wind properties: side area, frontal area, length, lever of
/// the side force about the body's centre of mass, and the body's lateral,
/// vertical and roll DOFs.
/// Wind loads of one sample, precomputed on the wind's time grid.
struct WindLoads {
    params: crate::excitation::wind::WindParams,
    t0: f64,
    dt: f64,
    k: usize,
    /// Modal wind force, row-major n_t × k.
    modal: Vec<f64>,
    field: crate::excitation::wind::WindField,
    /// The bridge's wind stations (deck and vehicle-height points).
    stations: Vec<BridgeWindStation>,
    /// Per vehicle: how the wind acts on it (container vehicles only).
    vehicles: Vec<Option<VehicleWindExposure>>,
}

/// The excitations of one sample, as seen by the stepper: irregularity and
/// hunting (Eq. 3), wind (quasi-steady buffeting on the truss and on
/// vehicle + container, with the bridge-alone stationary start), and
/// uniform support excitation in relative coordinates.
pub struct RunInputs {
    /// The drawn sample (None for a case without excitations).
    pub sample: Option<crate::sample::ExcitationSample>,
    wind: Option<WindLoads>,
    /// Modal state (q, q̇, q̈) of the bridge at t = 0 after the wind pre-run.
    pub initial_modal_state: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    /// Whether the track is a simulated (band-limited) profile only,
    /// evaluated at the wheels by cubic interpolation
    /// ([`crate::excitation::track::RailProfiles::smooth_value`]); with a
    /// prescribed `profile_csv` or shapes (which may hold steps) it is
    /// interpolated linearly, as given.
    smooth_track: bool,
}

impl RunInputs {
    /// Draw sample `key`'s excitations of a case and precompute the loads.
    pub fn draw(
        case: &Case,
        bridge: &PreparedBridge,
        setup: &RunSetup,
        key: crate::excitation::seeding::SampleKey,
    ) -> Result<Self> {
        Self::draw_cached(
            case,
            bridge,
            setup,
            key,
            &crate::excitation::wind::WindSpectrumCache::new(),
        )
    }

    /// [`Self::draw`] with the wind's spectral factorization shared through
    /// `wind_cache` (built once per distinct wind input; same values).
    pub fn draw_cached(
        case: &Case,
        bridge: &PreparedBridge,
        setup: &RunSetup,
        key: crate::excitation::seeding::SampleKey,
        wind_cache: &crate::excitation::wind::WindSpectrumCache,
    ) -> Result<Self> {
        use crate::sample::{ExcitationGeometry, draw_excitations_cached};
        if case.track.is_none()
            && case.wind.is_none()
            && case.seismic.is_none()
            && !setup
                .vehicles
                .iter()
                .any(|v| v.hunting_index.is_some() && case.hunting.enabled)
        {
            return Ok(Self {
                sample: None,
                wind: None,
                initial_modal_state: None,
                smooth_track: false,
            });
        }
        let mut geometry = ExcitationGeometry::from_case(case)?;
        geometry.t_range = (0.0, setup.duration);
        let sample = draw_excitations_cached(case, &geometry, key, wind_cache)?;
        let wind = match (&sample.wind, &case.wind) {
            (Some(field), Some(params)) => {
                Some(wind_loads(case, bridge, setup, field.clone(), *params))
            }
            _ => None,
        };
        let initial_modal_state = wind.as_ref().map(|w| wind_pre_run(w, setup));
        Ok(Self {
            sample: Some(sample),
            wind,
            initial_modal_state,
            smooth_track: case
                .track
                .as_ref()
                .is_some_and(|t| t.profile_csv.is_none() && t.shapes.is_empty()),
        })
    }
}

fn wind_loads(
    case: &Case,
    bridge: &PreparedBridge,
    setup: &RunSetup,
    field: crate::excitation::wind::WindField,
    params: crate::excitation::wind::WindParams,
) -> WindLoads {
    let k = setup.basis.len();
    let model = &bridge.model;
    let stations = bridge_wind_stations(model, &field.points, &params);
    let (area, width) = bridge_wind_section(&case.bridge, &params);
    // Each station's force goes to the nearest node of every rail, shared
    // equally; its modal load vector per direction: the rows of the
    // lateral and vertical influence matrices (n_s × k).
    let nr = model.rails.len().max(1) as f64;
    let ns = stations.len();
    let mut influence = [vec![0.0; ns * k], vec![0.0; ns * k]];
    for (j, st) in stations.iter().enumerate() {
        for node in st.rail_nodes.iter().flatten() {
            for (slot, d) in [(0usize, 2usize), (1, 1)] {
                if let Some(eq) = bridge.assembled.dof_map.eq(*node, d)
                    && let Some(phi) = setup.modal.phi_row(eq)
                {
                    let row = &mut influence[slot][j * k..(j + 1) * k];
                    for s in 0..k {
                        row[s] += phi[s] * st.tributary_m / nr;
                    }
                }
            }
        }
    }
    let nt = field.lateral.first().map(|v| v.len()).unwrap_or(0);
    // The stations' buffeting forces per length (n_t × n_s, per direction)
    // times their modal influence (n_s × k): one matrix product, summed
    // over the stations in their order.
    let (mut fl, mut fv) = (vec![0.0; nt * ns], vec![0.0; nt * ns]);
    for (j, st) in stations.iter().enumerate() {
        let di = st.deck_point;
        let mean = field.mean[di];
        for it in 0..nt {
            (fl[it * ns + j], fv[it * ns + j]) =
                crate::excitation::wind::bridge_buffeting_per_length(
                    &params,
                    mean,
                    field.lateral[di][it],
                    field.vertical[di][it],
                    area,
                    width,
                );
        }
    }
    let [inf_l, inf_v] = &influence;
    let mut modal = vec![0.0; nt * k];
    crate::solver::kernels::rank2_product(&fl, &fv, inf_l, inf_v, (nt, ns, k), &mut modal);
    let vehicles = case
        .vehicles
        .iter()
        .zip(&setup.vehicles)
        .map(|(v, placed)| match &v.model {
            crate::input::VehicleModel::ContainerVehicle(p) => {
                VehicleWindExposure::of(p, &placed.matrices)
            }
            _ => None,
        })
        .collect();
    WindLoads {
        params,
        t0: field.t0,
        dt: field.dt,
        k,
        modal,
        field,
        stations,
        vehicles,
    }
}

impl WindLoads {
    fn modal_at(&self, t: f64, f: &mut [f64]) {
        let nt = self.modal.len() / self.k.max(1);
        if nt == 0 {
            return;
        }
        let pos = ((t - self.t0) / self.dt).clamp(0.0, (nt - 1) as f64);
        let i = (pos.floor() as usize).min(nt.saturating_sub(2));
        let w = pos - i as f64;
        let (a, b) = (
            &self.modal[i * self.k..(i + 1) * self.k],
            &self.modal[(i + 1).min(nt - 1) * self.k..((i + 1).min(nt - 1) + 1) * self.k],
        );
        for s in 0..self.k {
            f[s] += (1.0 - w) * a[s] + w * b[s];
        }
    }
}

/// Stationary start (paper §4.2): the bridge alone under the wind from the
/// start of the wind record to t = 0, each mode integrated on its own
/// (decoupled in modal coordinates) on the wind's time grid.
fn wind_pre_run(w: &WindLoads, setup: &RunSetup) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let k = w.k;
    let nm = Newmark::new(w.dt, 0.5, 0.25);
    let (mut q, mut qd, mut qa) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
    let steps = ((0.0 - w.t0) / w.dt).round().max(0.0) as usize;
    let mut f = vec![0.0; k];
    // Start from the static response to the first load, so only the
    // fluctuation has to settle.
    w.modal_at(w.t0, &mut f);
    for s in 0..k {
        q[s] = f[s] / setup.modal.omega[s].powi(2);
    }
    let damping = &setup.modal.damping[..k];
    let denominator: Vec<f64> = setup.modal.omega[..k]
        .iter()
        .zip(damping)
        .map(|(&om, &c)| nm.a0 + nm.a1 * c + om * om)
        .collect();
    for n in 1..=steps {
        let t = w.t0 + n as f64 * w.dt;
        f.iter_mut().for_each(|v| *v = 0.0);
        w.modal_at(t, &mut f);
        pre_run_step(&nm, damping, &denominator, &f, [&mut q, &mut qd, &mut qa]);
    }
    (q, qd, qa)
}

/// One Newmark step of the decoupled modes of [`wind_pre_run`] (the modes
/// are independent, so the loop over them vectorises).
fn pre_run_step(nm: &Newmark, c: &[f64], denominator: &[f64], f: &[f64], state: [&mut [f64]; 3]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { pre_run_step_avx2(nm, c, denominator, f, state) };
    }
    pre_run_step_body(nm, c, denominator, f, state)
}

/// [`pre_run_step`] for AVX2, without FMA (bit-identical to the portable
/// build).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pre_run_step_avx2(
    nm: &Newmark,
    c: &[f64],
    denominator: &[f64],
    f: &[f64],
    state: [&mut [f64]; 3],
) {
    pre_run_step_body(nm, c, denominator, f, state)
}

#[inline(always)]
fn pre_run_step_body(
    nm: &Newmark,
    c: &[f64],
    denominator: &[f64],
    f: &[f64],
    [q, qd, qa]: [&mut [f64]; 3],
) {
    let modes = q.iter_mut().zip(qd.iter_mut()).zip(qa.iter_mut());
    for ((((q, qd), qa), (&c, &den)), &f) in modes.zip(c.iter().zip(denominator)).zip(f) {
        let (hm, hc) = nm.history(*q, *qd, *qa);
        let un = (f + hm + c * hc) / den;
        let (vn, an) = nm.correct(un, *q, *qd, *qa);
        *q = un;
        *qd = vn;
        *qa = an;
    }
}

impl crate::solver::coupled::TrackInput for RunInputs {
    fn rails(&self, line: u32, x: f64) -> [f64; 4] {
        use crate::excitation::track::RailProfile;
        let Some(p) = self
            .sample
            .as_ref()
            .and_then(|s| s.rails.get(line as usize - 1))
        else {
            return [0.0; 4];
        };
        if self.smooth_track {
            p.smooth_values(x)
        } else {
            RailProfile::ALL.map(|which| p.value(which, x))
        }
    }
    fn vertical(&self, line: u32, side: crate::model::fe::RailSide, x: f64) -> f64 {
        // As `rails` evaluates them (one interpolation rule).
        self.rails(line, x)[usize::from(side != crate::model::fe::RailSide::Left)]
    }
    fn lateral(&self, line: u32, side: crate::model::fe::RailSide, x: f64) -> f64 {
        self.rails(line, x)[2 + usize::from(side != crate::model::fe::RailSide::Left)]
    }
    /// The wheelsets of one bogie share the leading wheelset's draw
    /// ([`crate::excitation::hunting::acting_draw`]) and each follows the
    /// same hunting path z_h(x) (Eq. 4) at its own position.
    fn hunting(&self, wheelset: usize, x: f64) -> f64 {
        let lead = crate::excitation::hunting::acting_draw(wheelset);
        self.sample
            .as_ref()
            .and_then(|s| s.hunting.get(lead))
            .map(|h| h.lateral_displacement(x))
            .unwrap_or(0.0)
    }
}

impl crate::solver::coupled::EnvironmentInput for RunInputs {
    fn ground_acceleration(&self, t: f64) -> [f64; 2] {
        match self.sample.as_ref().and_then(|s| s.ground.as_ref()) {
            Some(g) => {
                let a = g.acceleration_at(t);
                match g.direction {
                    crate::input::SeismicDirection::Lateral => [0.0, a],
                    crate::input::SeismicDirection::Vertical => [a, 0.0],
                }
            }
            None => [0.0, 0.0],
        }
    }
    fn add_bridge_modal_force(&self, t: f64, f: &mut [f64]) {
        if let Some(w) = &self.wind {
            w.modal_at(t, f);
        }
    }
    fn add_vehicle_force(&self, i: usize, t: f64, x: f64, speed: f64, f: &mut [f64]) {
        let Some(w) = &self.wind else { return };
        let Some(Some(ex)) = w.vehicles.get(i) else {
            return;
        };
        if w.stations.is_empty() {
            return;
        }
        // The quasi-steady load integrated along the vehicle: each
        // vehicle-height point's load weighted by its share of the exposed
        // length, so that the load stays continuous as the vehicle moves
        // through the field (a nearest-point wind jumped at every midpoint
        // between stations: docs/DESIGN.md §4.3).
        let (mut side, mut lift) = (0.0, 0.0);
        crate::loads::vehicle_station_shares(&w.stations, x, ex.length, |si, share| {
            let st = w.stations[si].vehicle_point;
            let (uw, vw) = w.field.at(st, t);
            let load = crate::excitation::wind::vehicle_wind_force(
                &w.params,
                w.field.mean[st],
                uw,
                vw,
                speed,
                ex.side_area,
                ex.frontal_area,
                ex.length,
            );
            side += share * load.side_force;
            lift += share * load.lift_force;
        });
        f[ex.lateral_dof] += side;
        f[ex.vertical_dof] += lift;
        f[ex.roll_dof] += side * ex.lever;
    }
}
