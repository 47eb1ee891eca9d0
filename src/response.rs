//! Recorders: full histories for single runs, envelopes (maxima) for
//! sweeps.

use crate::solver::coupled::{Recorder, StepOutput};

/// Keeps every recorded step (single runs).
#[derive(Clone, Debug, Default)]
pub struct HistoryRecorder {
    /// The recorded steps.
    pub steps: Vec<StepOutput>,
}

impl Recorder for HistoryRecorder {
    fn record(&mut self, out: &StepOutput) {
        self.steps.push(out.clone());
    }
}

/// Maxima over time of the response quantities (docs/DESIGN.md §6).
///
/// Windows: the bridge quantities count at every instant of the run; a
/// wheelset's quantities (wheel–rail relative displacements, Q/P, ΔP/P
/// and the geometric derailment criterion) count while that wheelset is
/// on the deck, between the deck ends of its line; a car body's
/// accelerations count while any wheelset of its vehicle is on the deck.
/// The approach and the run-up before it are thus never judged.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Envelope {
    /// max |mid-span vertical deflection| over all lines: the span's own,
    /// relative to the chord through its support points (m,
    /// docs/DESIGN.md §6).
    pub bridge_vert_deflection_m: f64,
    /// max |mid-span lateral deflection| relative to the chord (m).
    pub bridge_lat_deflection_m: f64,
    /// max |mid-span vertical acceleration| (m/s², absolute).
    pub bridge_vert_acc_mps2: f64,
    /// max |mid-span lateral acceleration| (m/s², absolute).
    pub bridge_lat_acc_mps2: f64,
    /// max |car-body vertical acceleration| over vehicles (m/s²).
    pub vehicle_vert_acc_mps2: f64,
    /// max |car-body lateral acceleration| over vehicles (m/s²).
    pub vehicle_lat_acc_mps2: f64,
    /// max vertical wheel–rail relative displacement (m).
    pub wheel_rail_vert_rel_disp_m: f64,
    /// max lateral wheel–rail relative displacement (m).
    pub wheel_rail_lat_rel_disp_m: f64,
    /// max derailment coefficient Q/P of a wheel on the deck.
    pub derailment_coefficient: f64,
    /// max wheel-load reduction rate ΔP/P̄ on the deck.
    pub wheel_load_reduction: f64,
    /// The geometric derailment utilisation: the largest, over the
    /// instants and the wheelsets on the deck, of the smaller of a
    /// wheelset's two wheel–rail utilisations, min(Δ_v/Δ_v,lim,
    /// Δ_l/Δ_l,lim). Above 1 both limits are exceeded at the same instant
    /// on the same wheelset (dimensionless).
    pub geometric_derailment_utilisation: f64,
    /// max |mid-span vertical displacement| relative to the ground (m):
    /// the deflection plus the supports' motion.
    pub bridge_vert_displacement_abs_m: f64,
    /// max |mid-span lateral displacement| relative to the ground (m).
    pub bridge_lat_displacement_abs_m: f64,
    /// The largest horizontal bearing deformation |δ| over the bearings
    /// and the run (m); None on rigid supports.
    pub bearing_disp_m: Option<f64>,
}

/// Where and when the geometric derailment utilisation peaked.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SimultaneousWheelRail {
    /// Time (s).
    pub t: f64,
    /// The wheelset's index in the run's wheelset order.
    pub wheelset: usize,
    /// Its (vertical, lateral) wheel–rail relative displacements (m).
    pub displacements: (f64, f64),
}

/// The ceiling of the reported derailment coefficient Q/P
/// (docs/DESIGN.md §6): ten times the most lenient code limit (GB 5599-85's
/// 1.2 allowable; EN 14363 and vbcv's default take 0.8).
///
/// Q/P grows without bound as the flange wheel unloads (P → 0) and has no
/// meaning once it has lifted (P ≤ 0, where the linearised Hertz spring
/// of the elastic contact is in tension unless lift-off is on). Above the
/// ceiling the wheel is unloaded whatever the exact ratio, and the ratio
/// only follows the non-physical tension, so it is reported as the
/// ceiling: a limit at or above it is never reached (the paper grids'
/// 10⁹, "not judged").
pub const DERAILMENT_COEFFICIENT_CEILING: f64 = 10.0;

/// Q/P of a flange wheel under lateral force `q` and wheel load `p` (N),
/// saturated at [`DERAILMENT_COEFFICIENT_CEILING`]; NaN stays NaN.
pub fn derailment_coefficient(q: f64, p: f64) -> f64 {
    let q = q.abs();
    if q == 0.0 {
        return 0.0;
    }
    if p <= 0.0 && !q.is_nan() {
        return DERAILMENT_COEFFICIENT_CEILING;
    }
    let ratio = q / p;
    if ratio > DERAILMENT_COEFFICIENT_CEILING {
        DERAILMENT_COEFFICIENT_CEILING
    } else {
        ratio
    }
}

/// Records the envelope; `static_loads` are the static wheel loads (N) of
/// each wheelset for ΔP/P.
#[derive(Clone, Debug, Default)]
pub struct EnvelopeRecorder {
    /// The maxima so far.
    pub envelope: Envelope,
    /// Static wheel load of each wheelset (N, per wheel).
    pub static_wheel_loads: Vec<f64>,
    /// The instant and wheelset of the largest geometric derailment
    /// utilisation so far.
    pub worst_simultaneous: SimultaneousWheelRail,
    /// Limits of the geometric derailment criterion (vertical, lateral),
    /// m; both must be positive.
    pub wheel_rail_limits: (f64, f64),
}

fn upd(m: &mut f64, v: f64) {
    if v.abs() > *m || v.is_nan() {
        *m = if v.is_nan() { f64::NAN } else { v.abs() };
    }
}

impl Recorder for EnvelopeRecorder {
    fn record(&mut self, o: &StepOutput) {
        let e = &mut self.envelope;
        for v in &o.midspan_vert_defl {
            upd(&mut e.bridge_vert_deflection_m, *v);
        }
        for v in &o.midspan_lat_defl {
            upd(&mut e.bridge_lat_deflection_m, *v);
        }
        for v in &o.midspan_vert_disp {
            upd(&mut e.bridge_vert_displacement_abs_m, *v);
        }
        for v in &o.midspan_lat_disp {
            upd(&mut e.bridge_lat_displacement_abs_m, *v);
        }
        for d in &o.bearing_deformation {
            let m = e.bearing_disp_m.get_or_insert(0.0);
            upd(m, d[0].hypot(d[1]));
        }
        for v in &o.midspan_vert_acc {
            upd(&mut e.bridge_vert_acc_mps2, *v);
        }
        for v in &o.midspan_lat_acc {
            upd(&mut e.bridge_lat_acc_mps2, *v);
        }
        let body_on = |i: usize| o.vehicle_on_deck.get(i).copied().unwrap_or(false);
        for (i, v) in o.body_vert_acc.iter().enumerate() {
            if body_on(i) && !v.is_nan() {
                upd(&mut e.vehicle_vert_acc_mps2, *v);
            }
        }
        for (i, v) in o.body_lat_acc.iter().enumerate() {
            if body_on(i) && !v.is_nan() {
                upd(&mut e.vehicle_lat_acc_mps2, *v);
            }
        }
        let (lv, ll) = self.wheel_rail_limits;
        for (i, &(vert, lat)) in o.wheel_rail.iter().enumerate() {
            if !o.on_deck.get(i).copied().unwrap_or(false) {
                continue;
            }
            upd(&mut e.wheel_rail_vert_rel_disp_m, vert);
            upd(&mut e.wheel_rail_lat_rel_disp_m, lat);
            if lv > 0.0 && ll > 0.0 {
                // Both limits at the same instant on the same wheelset:
                // the smaller of its two utilisations.
                let u = (vert / lv).min(lat / ll);
                if u > e.geometric_derailment_utilisation || u.is_nan() {
                    e.geometric_derailment_utilisation = u;
                    self.worst_simultaneous = SimultaneousWheelRail {
                        t: o.t,
                        wheelset: i,
                        displacements: (vert, lat),
                    };
                }
            }
        }
        for (i, &(_, pl, pr, q)) in o.contact.iter().enumerate() {
            if !o.on_deck.get(i).copied().unwrap_or(false) {
                continue;
            }
            let p0 = self.static_wheel_loads.get(i).copied().unwrap_or(0.0);
            if p0 > 0.0 {
                // The lateral force is carried by the flange of the wheel it
                // pushes towards: +z (right) on the right wheel.
                let p_flange = if q >= 0.0 { pr } else { pl };
                upd(
                    &mut e.derailment_coefficient,
                    derailment_coefficient(q, p_flange),
                );
                let pmin = pl.min(pr);
                upd(&mut e.wheel_load_reduction, ((p0 - pmin) / p0).max(0.0));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A step with one vehicle of `n` wheelsets on the deck, with the
    /// given per-wheelset (vertical, lateral) relative displacements.
    fn step(t: f64, pairs: &[(f64, f64)]) -> StepOutput {
        StepOutput {
            t,
            wheel_rail: pairs.to_vec(),
            on_deck: vec![true; pairs.len()],
            on_bridge: vec![true; pairs.len()],
            vehicle_on_deck: vec![true],
            contact: pairs.iter().map(|_| (0, 1e4, 1e4, 0.0)).collect(),
            ..Default::default()
        }
    }

    fn recorder(n: usize) -> EnvelopeRecorder {
        EnvelopeRecorder {
            static_wheel_loads: vec![1e4; n],
            wheel_rail_limits: (0.025, 0.0375),
            ..Default::default()
        }
    }

    #[test]
    fn geometric_derailment_needs_both_limits_on_one_wheelset_at_one_instant() {
        // Step 1: wheelset 0 far over the vertical limit, wheelset 1 over
        // the lateral one: not simultaneous on one wheelset.
        // Step 2: wheelset 1 slightly over both: derailment.
        // Step 3: the largest sum of utilisations, but under one limit.
        let mut rec = recorder(2);
        rec.record(&step(0.1, &[(0.10, 0.0), (0.0, 0.10)]));
        assert!(rec.envelope.geometric_derailment_utilisation < 1e-12);
        rec.record(&step(0.2, &[(0.0, 0.0), (0.026, 0.038)]));
        rec.record(&step(0.3, &[(0.2, 0.030), (0.0, 0.0)]));
        let e = &rec.envelope;
        assert!((e.geometric_derailment_utilisation - 0.038 / 0.0375).abs() < 1e-12);
        assert!(e.geometric_derailment_utilisation > 1.0);
        assert_eq!(rec.worst_simultaneous.t, 0.2);
        assert_eq!(rec.worst_simultaneous.wheelset, 1);
        // The step with the largest sum of utilisations (0.3 s, 8.8) is
        // not the one that derails; the old rule tested only that step.
        assert!((e.wheel_rail_vert_rel_disp_m - 0.2).abs() < 1e-15);
        // Just under one limit at every step: no derailment.
        let mut rec = recorder(1);
        rec.record(&step(0.1, &[(0.0249, 0.5)]));
        rec.record(&step(0.2, &[(0.5, 0.0374)]));
        assert!(rec.envelope.geometric_derailment_utilisation < 1.0);
        assert!((rec.envelope.geometric_derailment_utilisation - 0.0374 / 0.0375).abs() < 1e-12);
    }

    #[test]
    fn wheel_and_body_indicators_count_only_on_the_deck() {
        let mut rec = recorder(1);
        let mut off = step(0.0, &[(0.02, 0.03)]);
        off.on_deck = vec![false];
        off.vehicle_on_deck = vec![false];
        off.body_vert_acc = vec![5.0];
        off.body_lat_acc = vec![4.0];
        off.contact = vec![(0, 0.0, 2e4, 3e3)];
        rec.record(&off);
        assert_eq!(rec.envelope, Envelope::default());
        let mut on = off.clone();
        on.on_deck = vec![true];
        on.vehicle_on_deck = vec![true];
        rec.record(&on);
        let e = &rec.envelope;
        assert_eq!(e.vehicle_vert_acc_mps2, 5.0);
        assert_eq!(e.vehicle_lat_acc_mps2, 4.0);
        assert_eq!(e.wheel_load_reduction, 1.0);
        assert!((e.derailment_coefficient - 3e3 / 2e4).abs() < 1e-15);
        assert_eq!(e.wheel_rail_vert_rel_disp_m, 0.02);
    }

    #[test]
    fn derailment_coefficient_saturates_at_the_ceiling() {
        let c = DERAILMENT_COEFFICIENT_CEILING;
        assert_eq!(derailment_coefficient(-3e3, 2e4), 3e3 / 2e4);
        assert_eq!(derailment_coefficient(0.0, -1e3), 0.0);
        // Unloading: the ratio grows to the ceiling and stays there, and a
        // lifted wheel (P ≤ 0, the spring in tension) reads the ceiling
        // whatever its lateral force.
        assert_eq!(derailment_coefficient(1e4, 1e4 / (0.999 * c)), 0.999 * c);
        assert_eq!(derailment_coefficient(1e4, 1e4 / (1.001 * c)), c);
        assert_eq!(derailment_coefficient(1e4, 0.0), c);
        assert_eq!(derailment_coefficient(5e4, -2e3), c);
        assert!(derailment_coefficient(f64::NAN, 1e4).is_nan());
        assert!(derailment_coefficient(f64::NAN, -1e4).is_nan());
        assert!(derailment_coefficient(1e4, f64::NAN).is_nan());
        // In the envelope: the lifted wheel's step reads the ceiling.
        let mut rec = recorder(1);
        let mut s = step(0.0, &[(0.0, 0.0)]);
        s.contact = vec![(0, 2e4, -5e2, 3e3)];
        rec.record(&s);
        assert_eq!(rec.envelope.derailment_coefficient, c);
    }
}
