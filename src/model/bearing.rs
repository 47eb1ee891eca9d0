//! Lead rubber bearings: the paper's equivalent linear model (docs/DESIGN.md §3.1).

use serde::{Deserialize, Serialize};

use crate::error::Refusal;

/// Bilinear properties of a lead rubber bearing, per bearing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LrbParams {
    /// Characteristic strength Q_d (N): the bilinear loop's intercept.
    /// Default 20 kN (about 7 % of the dead load a bearing carries).
    pub characteristic_strength: f64,
    /// Post-yield stiffness K_d (N/m). Default 1.2 MN/m.
    pub post_yield_stiffness: f64,
    /// Elastic (pre-yield) stiffness K_u (N/m), above K_d. Default 12 MN/m.
    pub elastic_stiffness: f64,
    /// Design displacement D (m) at which the equivalent properties are
    /// taken. Default 0.02 m.
    pub design_displacement: f64,
    /// Vertical stiffness (N/m); the bearing is stiff vertically.
    /// Default 2 GN/m.
    pub vertical_stiffness: f64,
    /// Rotational stiffness about each axis (N·m/rad), from the rubber's
    /// bending; it keeps the chord above from twisting freely. Default
    /// 5e7 N·m/rad.
    pub rotational_stiffness: f64,
}

impl Default for LrbParams {
    fn default() -> Self {
        Self {
            characteristic_strength: 20.0e3,
            post_yield_stiffness: 1.2e6,
            elastic_stiffness: 12.0e6,
            design_displacement: 0.02,
            vertical_stiffness: 2.0e9,
            rotational_stiffness: 5.0e7,
        }
    }
}

/// Equivalent linear properties of a bearing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LrbEquivalent {
    /// K_eff = K_d + Q_d / D (N/m).
    pub effective_stiffness: f64,
    /// D_y = Q_d / (K_u − K_d) (m).
    pub yield_displacement: f64,
    /// ξ_eff = 2 Q_d (D − D_y) / (π K_eff D²).
    pub effective_damping_ratio: f64,
}

impl LrbParams {
    /// Check the parameters, naming the key under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), Refusal> {
        let pos = [
            ("characteristic_strength", self.characteristic_strength),
            ("post_yield_stiffness", self.post_yield_stiffness),
            ("elastic_stiffness", self.elastic_stiffness),
            ("design_displacement", self.design_displacement),
            ("vertical_stiffness", self.vertical_stiffness),
            ("rotational_stiffness", self.rotational_stiffness),
        ];
        for (k, v) in pos {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Refusal::new(
                    format!("{prefix}.{k}"),
                    v,
                    "must be positive and finite",
                ));
            }
        }
        if self.elastic_stiffness <= self.post_yield_stiffness {
            return Err(Refusal::new(
                format!("{prefix}.elastic_stiffness"),
                self.elastic_stiffness,
                format!(
                    "must exceed post_yield_stiffness = {}",
                    self.post_yield_stiffness
                ),
            ));
        }
        let e = self.equivalent();
        if self.design_displacement <= e.yield_displacement {
            return Err(Refusal::new(
                format!("{prefix}.design_displacement"),
                self.design_displacement,
                format!(
                    "must exceed the yield displacement D_y = Q_d/(K_u − K_d) = {:.4e} m",
                    e.yield_displacement
                ),
            ));
        }
        Ok(())
    }

    /// The equivalent linear stiffness and damping (docs/DESIGN.md §3.1).
    pub fn equivalent(&self) -> LrbEquivalent {
        let qd = self.characteristic_strength;
        let kd = self.post_yield_stiffness;
        let d = self.design_displacement;
        let k_eff = kd + qd / d;
        let dy = qd / (self.elastic_stiffness - kd);
        let xi = 2.0 * qd * (d - dy) / (std::f64::consts::PI * k_eff * d * d);
        LrbEquivalent {
            effective_stiffness: k_eff,
            yield_displacement: dy,
            effective_damping_ratio: xi,
        }
    }
}

/// The viscous dashpot that gives damping ratio `xi` to a spring `k` at
/// circular frequency `omega`: c = 2 ξ k / ω (energy dissipated per cycle of
/// the dashpot equals that of the hysteresis loop at that frequency).
pub fn equivalent_dashpot(k: f64, xi: f64, omega: f64) -> f64 {
    2.0 * xi * k / omega
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equivalent_properties_match_hand_computation() {
        // Q_d = 20 kN, K_d = 1.2 MN/m, K_u = 12 MN/m, D = 20 mm:
        // K_eff = 1.2e6 + 20e3/0.02 = 2.2e6 N/m;
        // D_y = 20e3/10.8e6 = 1.851852e-3 m;
        // ξ = 2·20e3·(0.02 − 0.001851852)/(π·2.2e6·0.02²) = 725.9259/2764.6015 = 0.262579.
        let e = LrbParams::default().equivalent();
        assert!((e.effective_stiffness - 2.2e6).abs() < 1e-6);
        assert!((e.yield_displacement - 1.851_851_85e-3).abs() < 1e-11);
        assert!(
            (e.effective_damping_ratio - 0.262_579).abs() < 2e-6,
            "{}",
            e.effective_damping_ratio
        );
        // Energy check: the loop area 4 Q_d (D − D_y) equals 2π ξ K_eff D²/… i.e.
        // ξ = W_D / (2π K_eff D²).
        let p = LrbParams::default();
        let wd = 4.0 * p.characteristic_strength * (p.design_displacement - e.yield_displacement);
        let xi = wd
            / (2.0 * std::f64::consts::PI * e.effective_stiffness * p.design_displacement.powi(2));
        assert!((xi - e.effective_damping_ratio).abs() < 1e-12);
    }

    #[test]
    fn bad_parameters_are_refused() {
        let p = LrbParams {
            elastic_stiffness: 1.0e6,
            ..LrbParams::default()
        };
        let r = p.validate("case.bridge.lrb").unwrap_err();
        assert_eq!(r.key, "case.bridge.lrb.elastic_stiffness");
        let p = LrbParams {
            characteristic_strength: -1.0,
            ..LrbParams::default()
        };
        assert!(p.validate("x").is_err());
    }
}
