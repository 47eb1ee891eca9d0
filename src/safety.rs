//! Safety indicators, limits and verdicts (paper §5, docs/DESIGN.md §6).

use serde::{Deserialize, Serialize};

use crate::error::Refusal;
use crate::response::Envelope;

/// Standard gravity (m/s²), for limits given in g.
pub const G: f64 = 9.80665;

/// `[limits]`: overrides of the default limits. Every key is optional.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitOverrides {
    /// Bridge vertical dynamic deflection at mid-span (m) [L/900].
    pub bridge_vert_deflection_m: Option<f64>,
    /// Bridge lateral dynamic deflection at mid-span (m) [L/1800].
    pub bridge_lat_deflection_m: Option<f64>,
    /// Bridge vertical acceleration (m/s²) [0.5 g].
    pub bridge_vert_acc_mps2: Option<f64>,
    /// Bridge lateral acceleration (m/s²) [1.4].
    pub bridge_lat_acc_mps2: Option<f64>,
    /// Largest horizontal bearing deformation (m) [the bearings'
    /// displacement capacity t_r·γ_a, `rubber_height` ×
    /// `allowable_shear_strain` of `[case.bridge.lrb]`: 0.25 m by default].
    pub bearing_disp_m: Option<f64>,
    /// Car-body vertical acceleration (m/s²) [0.7 g].
    pub vehicle_vert_acc_mps2: Option<f64>,
    /// Car-body lateral acceleration (m/s²) [0.5 g].
    pub vehicle_lat_acc_mps2: Option<f64>,
    /// Wheel–rail vertical relative displacement (m) [0.025].
    pub wheel_rail_vert_rel_disp_m: Option<f64>,
    /// Wheel–rail lateral relative displacement (m) [0.0375].
    pub wheel_rail_lat_rel_disp_m: Option<f64>,
    /// Derailment coefficient Q/P [0.8].
    pub derailment_coefficient: Option<f64>,
    /// Wheel-load reduction rate ΔP/P [0.6].
    pub wheel_load_reduction: Option<f64>,
}

/// The limits in force for a bridge of span L.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Limits {
    /// (m) L/900 by default (TB10002.1-99).
    pub bridge_vert_deflection_m: f64,
    /// (m) L/1800 by default (Japanese truss code).
    pub bridge_lat_deflection_m: f64,
    /// (m/s²) 0.5 g (EUROCODE).
    pub bridge_vert_acc_mps2: f64,
    /// (m/s²) 1.4 (paper Table 5).
    pub bridge_lat_acc_mps2: f64,
    /// (m) the lead rubber bearings' displacement capacity, rubber height
    /// × allowable shear strain (docs/DESIGN.md §6); on rigid supports the
    /// default bearing's (the indicator is not computed there).
    pub bearing_disp_m: f64,
    /// (m/s²) 0.7 g (GB5599-85).
    pub vehicle_vert_acc_mps2: f64,
    /// (m/s²) 0.5 g (GB5599-85).
    pub vehicle_lat_acc_mps2: f64,
    /// (m) 25 mm (geometric derailment).
    pub wheel_rail_vert_rel_disp_m: f64,
    /// (m) 37.5 mm (geometric derailment).
    pub wheel_rail_lat_rel_disp_m: f64,
    /// Q/P 0.8 (a common limit; GB5599-85 allows 1.2 with 1.0 preferred).
    pub derailment_coefficient: f64,
    /// ΔP/P 0.6 (GB5599-85).
    pub wheel_load_reduction: f64,
    /// 1: the geometric derailment criterion, both wheel–rail limits
    /// exceeded at the same instant on the same wheelset (not
    /// overridable: the two displacement limits set it).
    pub geometric_derailment_utilisation: f64,
}

/// The limit of `geometric_derailment_utilisation`: both wheel–rail
/// limits reached at once (fixed, not overridable).
pub const GEOMETRIC_DERAILMENT_LIMIT: f64 = 1.0;

/// Number of indicators.
pub const N_INDICATORS: usize = 12;

/// Names of the indicators, in table order (snake_case, as in outputs).
pub const INDICATORS: [&str; N_INDICATORS] = [
    "bridge_vert_deflection_m",
    "bridge_lat_deflection_m",
    "bridge_vert_acc_mps2",
    "bridge_lat_acc_mps2",
    "bearing_disp_m",
    "vehicle_vert_acc_mps2",
    "vehicle_lat_acc_mps2",
    "wheel_rail_vert_rel_disp_m",
    "wheel_rail_lat_rel_disp_m",
    "derailment_coefficient",
    "wheel_load_reduction",
    "geometric_derailment_utilisation",
];

impl Limits {
    /// Defaults for span L and the default bearing, with overrides
    /// applied; overrides must be positive.
    pub fn resolve(span: f64, o: &LimitOverrides) -> Result<Self, Refusal> {
        Self::resolve_with_bearings(span, None, o)
    }

    /// Defaults for span L and bearings of displacement capacity
    /// `bearing_capacity` (m; None: rigid supports, the default bearing's
    /// capacity stands in), with overrides applied.
    pub fn resolve_with_bearings(
        span: f64,
        bearing_capacity: Option<f64>,
        o: &LimitOverrides,
    ) -> Result<Self, Refusal> {
        let capacity = bearing_capacity
            .unwrap_or_else(|| crate::model::bearing::LrbParams::default().displacement_capacity());
        let pick = |key: &str, v: Option<f64>, d: f64| -> Result<f64, Refusal> {
            match v {
                Some(x) if x > 0.0 && x.is_finite() => Ok(x),
                Some(x) => Err(Refusal::new(
                    format!("limits.{key}"),
                    x,
                    "a limit must be positive and finite",
                )),
                None => Ok(d),
            }
        };
        Ok(Self {
            bridge_vert_deflection_m: pick(
                "bridge_vert_deflection_m",
                o.bridge_vert_deflection_m,
                span / 900.0,
            )?,
            bridge_lat_deflection_m: pick(
                "bridge_lat_deflection_m",
                o.bridge_lat_deflection_m,
                span / 1800.0,
            )?,
            bridge_vert_acc_mps2: pick("bridge_vert_acc_mps2", o.bridge_vert_acc_mps2, 0.5 * G)?,
            bridge_lat_acc_mps2: pick("bridge_lat_acc_mps2", o.bridge_lat_acc_mps2, 1.4)?,
            bearing_disp_m: pick("bearing_disp_m", o.bearing_disp_m, capacity)?,
            vehicle_vert_acc_mps2: pick("vehicle_vert_acc_mps2", o.vehicle_vert_acc_mps2, 0.7 * G)?,
            vehicle_lat_acc_mps2: pick("vehicle_lat_acc_mps2", o.vehicle_lat_acc_mps2, 0.5 * G)?,
            wheel_rail_vert_rel_disp_m: pick(
                "wheel_rail_vert_rel_disp_m",
                o.wheel_rail_vert_rel_disp_m,
                0.025,
            )?,
            wheel_rail_lat_rel_disp_m: pick(
                "wheel_rail_lat_rel_disp_m",
                o.wheel_rail_lat_rel_disp_m,
                0.0375,
            )?,
            derailment_coefficient: pick("derailment_coefficient", o.derailment_coefficient, 0.8)?,
            wheel_load_reduction: pick("wheel_load_reduction", o.wheel_load_reduction, 0.6)?,
            geometric_derailment_utilisation: GEOMETRIC_DERAILMENT_LIMIT,
        })
    }

    /// The limits as (name, value) in [`INDICATORS`] order.
    pub fn values(&self) -> [f64; N_INDICATORS] {
        [
            self.bridge_vert_deflection_m,
            self.bridge_lat_deflection_m,
            self.bridge_vert_acc_mps2,
            self.bridge_lat_acc_mps2,
            self.bearing_disp_m,
            self.vehicle_vert_acc_mps2,
            self.vehicle_lat_acc_mps2,
            self.wheel_rail_vert_rel_disp_m,
            self.wheel_rail_lat_rel_disp_m,
            self.derailment_coefficient,
            self.wheel_load_reduction,
            self.geometric_derailment_utilisation,
        ]
    }
}

impl Envelope {
    /// The indicator values in [`INDICATORS`] order.
    pub fn values(&self) -> [f64; N_INDICATORS] {
        [
            self.bridge_vert_deflection_m,
            self.bridge_lat_deflection_m,
            self.bridge_vert_acc_mps2,
            self.bridge_lat_acc_mps2,
            self.bearing_disp_m.unwrap_or(f64::NAN),
            self.vehicle_vert_acc_mps2,
            self.vehicle_lat_acc_mps2,
            self.wheel_rail_vert_rel_disp_m,
            self.wheel_rail_lat_rel_disp_m,
            self.derailment_coefficient,
            self.wheel_load_reduction,
            self.geometric_derailment_utilisation,
        ]
    }
}

/// Verdict of one indicator.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct IndicatorVerdict {
    /// The maximum over time.
    pub value: f64,
    /// The limit.
    pub limit: f64,
    /// value / limit.
    pub utilisation: f64,
    /// value ≤ limit; a NaN value is an indicator the run does not compute
    /// (the kinematic contact's wheel–rail relative displacements and the
    /// geometric criterion built on them, docs/DESIGN.md §3.3; the bearing
    /// deformation on rigid supports): not
    /// judged, so ok (a diverged run is judged by its status).
    pub ok: bool,
}

/// Verdicts of every indicator; the last, `geometric_derailment_utilisation`,
/// is the geometric derailment criterion (both wheel–rail limits exceeded
/// at the same instant on the same wheelset), so that a run and a sweep
/// judge it by one definition. The bool is true when that criterion is
/// met (the run derails).
pub fn verdicts(env: &Envelope, limits: &Limits) -> (Vec<(&'static str, IndicatorVerdict)>, bool) {
    let vals = env.values();
    let lims = limits.values();
    let list: Vec<_> = INDICATORS
        .iter()
        .zip(vals.iter().zip(lims.iter()))
        .map(|(n, (&v, &l))| {
            (
                *n,
                IndicatorVerdict {
                    value: v,
                    limit: l,
                    utilisation: v / l,
                    ok: v <= l || v.is_nan(),
                },
            )
        })
        .collect();
    let derail = !list[N_INDICATORS - 1].1.ok;
    (list, derail)
}
