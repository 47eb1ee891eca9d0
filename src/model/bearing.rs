//! Lead rubber bearings (docs/DESIGN.md §3.1): the bilinear hysteretic law
//! of K_u, K_d and Q_d with a circular (coupled) yield surface in the two
//! horizontal directions, and the paper's equivalent linear model.

use serde::{Deserialize, Serialize};

use crate::error::Refusal;

/// How a lead rubber bearing's horizontal force is modelled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LrbModel {
    /// The bilinear hysteretic law of K_u, K_d and Q_d (default): elastic
    /// with K_u up to D_y, then hardening with K_d, unloading with K_u; the
    /// two horizontal directions share one circular yield surface.
    #[default]
    Bilinear,
    /// The paper's equivalent linear spring K_eff with the dashpot of
    /// ξ_eff, both taken at the design displacement D.
    EquivalentLinear,
}

impl LrbModel {
    /// The name as written in the input.
    pub fn name(self) -> &'static str {
        match self {
            LrbModel::Bilinear => "bilinear",
            LrbModel::EquivalentLinear => "equivalent-linear",
        }
    }
}

/// Bilinear properties of a lead rubber bearing, per bearing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LrbParams {
    /// Horizontal force model: `"bilinear"` (default) or
    /// `"equivalent-linear"` (the paper's model).
    pub model: LrbModel,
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
    /// Total rubber height t_r (m), for the bearing's displacement
    /// capacity t_r·γ_a. Default 0.1 m.
    pub rubber_height: f64,
    /// Allowable shear strain γ_a of the rubber (dimensionless). Default
    /// 2.5 (250 %, the usual seismic design limit, e.g. AASHTO Guide
    /// Specifications for Seismic Isolation Design, total strain), giving
    /// a capacity of 0.25 m.
    pub allowable_shear_strain: f64,
}

impl Default for LrbParams {
    fn default() -> Self {
        Self {
            model: LrbModel::Bilinear,
            rubber_height: 0.1,
            allowable_shear_strain: 2.5,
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
            ("rubber_height", self.rubber_height),
            ("allowable_shear_strain", self.allowable_shear_strain),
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
        if self.model == LrbModel::Bilinear {
            // D only defines the equivalent linear model.
            return Ok(());
        }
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

impl LrbParams {
    /// The bearing's horizontal displacement capacity t_r·γ_a (m): the
    /// default limit of the `bearing_disp_m` indicator (docs/DESIGN.md §6).
    pub fn displacement_capacity(&self) -> f64 {
        self.rubber_height * self.allowable_shear_strain
    }

    /// The linear horizontal stiffness a bearing link carries in the
    /// assembled model (N/m): K_u for the bilinear law (the modes are those
    /// of the elastic bearing, docs/DESIGN.md §5), K_eff for the equivalent
    /// linear model.
    pub fn linear_horizontal_stiffness(&self) -> f64 {
        match self.model {
            LrbModel::Bilinear => self.elastic_stiffness,
            LrbModel::EquivalentLinear => self.equivalent().effective_stiffness,
        }
    }

    /// The bilinear law of these parameters.
    pub fn law(&self) -> BilinearLaw {
        BilinearLaw {
            elastic_stiffness: self.elastic_stiffness,
            post_yield_stiffness: self.post_yield_stiffness,
            characteristic_strength: self.characteristic_strength,
        }
    }
}

/// The bilinear hysteretic law of one bearing in its two horizontal
/// directions (docs/DESIGN.md §3.1): an elastic–perfectly-plastic element
/// of stiffness K_u − K_d and yield force Q_d (the lead core, with the
/// rubber's share of the initial stiffness) in parallel with the rubber's
/// linear K_d,
///
/// f = K_d δ + f_h,  f_h = (K_u − K_d)(δ − δ_p),  |f_h| ≤ Q_d,
///
/// with a circular yield surface |f_h| = Q_d: the lead plug yields under
/// the resultant shear, whatever its direction. In one direction this is
/// exactly the loop of K_u, K_d and Q_d (yield at D_y = Q_d/(K_u − K_d),
/// characteristic strength Q_d at δ = 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BilinearLaw {
    /// K_u (N/m).
    pub elastic_stiffness: f64,
    /// K_d (N/m).
    pub post_yield_stiffness: f64,
    /// Q_d (N).
    pub characteristic_strength: f64,
}

/// The committed state of a bearing: its plastic deformation δ_p (m) in
/// the two horizontal directions (global x, z).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BearingState {
    /// Plastic deformation δ_p (m).
    pub plastic: [f64; 2],
}

/// The response of a bearing to a trial deformation, from its committed
/// state: force, consistent tangent and the state it would commit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BearingResponse {
    /// Horizontal force f (N), on the upper node, opposing δ.
    pub force: [f64; 2],
    /// Consistent tangent ∂f/∂δ (N/m), symmetric.
    pub tangent: [[f64; 2]; 2],
    /// The state to commit if this trial is accepted.
    pub state: BearingState,
    /// Whether the trial yields.
    pub yielding: bool,
}

impl BilinearLaw {
    /// D_y = Q_d / (K_u − K_d) (m).
    pub fn yield_displacement(&self) -> f64 {
        self.characteristic_strength / (self.elastic_stiffness - self.post_yield_stiffness)
    }

    /// Radial return from the committed `state` to the trial deformation
    /// `d` (m): the trial hysteretic force f_h* = (K_u − K_d)(δ − δ_p,n);
    /// beyond the circle it is scaled back onto it and δ_p moves along
    /// its direction. For perfect plasticity this return is exact for any
    /// increment (the flow direction is constant along a radial path), so
    /// the stepper's iteration converges to the law itself, not to an
    /// approximation of it.
    pub fn trial(&self, state: &BearingState, d: [f64; 2]) -> BearingResponse {
        let k1 = self.elastic_stiffness - self.post_yield_stiffness;
        let kd = self.post_yield_stiffness;
        let qd = self.characteristic_strength;
        let fh = [
            k1 * (d[0] - state.plastic[0]),
            k1 * (d[1] - state.plastic[1]),
        ];
        let norm = fh[0].hypot(fh[1]);
        if norm <= qd {
            let ku = self.elastic_stiffness;
            return BearingResponse {
                force: [kd * d[0] + fh[0], kd * d[1] + fh[1]],
                tangent: [[ku, 0.0], [0.0, ku]],
                state: *state,
                yielding: false,
            };
        }
        let n = [fh[0] / norm, fh[1] / norm];
        let f = [qd * n[0], qd * n[1]];
        let dp = (norm - qd) / k1;
        // Consistent tangent: K_d I + k1 (Q_d/|f_h*|)(I − n nᵀ).
        let s = k1 * qd / norm;
        let tangent = [
            [kd + s * (1.0 - n[0] * n[0]), -s * n[0] * n[1]],
            [-s * n[0] * n[1], kd + s * (1.0 - n[1] * n[1])],
        ];
        BearingResponse {
            force: [kd * d[0] + f[0], kd * d[1] + f[1]],
            tangent,
            state: BearingState {
                plastic: [state.plastic[0] + dp * n[0], state.plastic[1] + dp * n[1]],
            },
            yielding: true,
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

    /// Drive a bearing along a prescribed deformation path, returning the
    /// dissipated energy ∫ f·dδ (trapezoidal) over the path's last
    /// `tail` points and the peak |f|.
    fn drive(law: &BilinearLaw, path: &[[f64; 2]], tail: usize) -> (f64, f64) {
        let mut st = BearingState::default();
        let mut prev: Option<([f64; 2], [f64; 2])> = None;
        let (mut w, mut fmax) = (0.0, 0.0f64);
        for (i, &d) in path.iter().enumerate() {
            let r = law.trial(&st, d);
            st = r.state;
            fmax = fmax.max(r.force[0].hypot(r.force[1]));
            if let Some((dp, fp)) = prev
                && i >= path.len() - tail
            {
                for c in 0..2 {
                    w += 0.5 * (r.force[c] + fp[c]) * (d[c] - dp[c]);
                }
            }
            prev = Some((d, r.force));
        }
        (w, fmax)
    }

    #[test]
    fn steady_cyclic_loop_dissipates_four_qd_d_minus_dy() {
        let p = LrbParams::default();
        let law = p.law();
        let dy = law.yield_displacement();
        let n = 4000;
        for amp in [0.005, 0.02, 0.085] {
            // Three cycles of δ = D sin θ; the last is the steady loop.
            let path: Vec<[f64; 2]> = (0..=3 * n)
                .map(|i| {
                    let th = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                    [amp * th.sin(), 0.0]
                })
                .collect();
            let (w, fmax) = drive(&law, &path, n + 1);
            let exact = 4.0 * p.characteristic_strength * (amp - dy);
            assert!(
                ((w - exact) / exact).abs() < 1e-3,
                "D = {amp}: W = {w}, 4 Q_d (D − D_y) = {exact}"
            );
            let f_exact = p.characteristic_strength + p.post_yield_stiffness * amp;
            assert!(
                ((fmax - f_exact) / f_exact).abs() < 1e-9,
                "{fmax} vs {f_exact}"
            );
        }
        // Below yield nothing is dissipated.
        let path: Vec<[f64; 2]> = (0..=n)
            .map(|i| {
                [
                    0.9 * dy * (i as f64 / n as f64 * std::f64::consts::TAU).sin(),
                    0.0,
                ]
            })
            .collect();
        assert!(drive(&law, &path, n + 1).0.abs() < 1e-9);
    }

    #[test]
    fn yield_surface_is_circular_and_tangent_is_consistent() {
        let law = LrbParams::default().law();
        let dy = law.yield_displacement();
        // Along the diagonal the bearing yields at |δ| = D_y, not at
        // δ_x = D_y (independent directions would yield at √2 D_y).
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let st = BearingState::default();
        assert!(!law.trial(&st, [0.99 * dy * c, 0.99 * dy * c]).yielding);
        assert!(law.trial(&st, [1.01 * dy * c, 1.01 * dy * c]).yielding);
        // Tangent against finite differences of the force, from a yielded
        // state in an oblique direction.
        let st = law.trial(&st, [3.0 * dy, 1.0 * dy]).state;
        let d = [4.0 * dy, 2.5 * dy];
        let r = law.trial(&st, d);
        assert!(r.yielding);
        let h = 1e-9;
        for j in 0..2 {
            let mut dp = d;
            dp[j] += h;
            let mut dm = d;
            dm[j] -= h;
            let (fp, fm) = (law.trial(&st, dp).force, law.trial(&st, dm).force);
            for i in 0..2 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!(
                    (fd - r.tangent[i][j]).abs() < 1e-5 * law.elastic_stiffness,
                    "K[{i}][{j}] = {} vs {fd}",
                    r.tangent[i][j]
                );
            }
        }
    }

    #[test]
    fn bad_bilinear_input_is_refused_naming_key_and_value() {
        let cases: [(LrbParams, &str); 5] = [
            (
                LrbParams {
                    characteristic_strength: 0.0,
                    ..LrbParams::default()
                },
                "x.characteristic_strength",
            ),
            (
                LrbParams {
                    post_yield_stiffness: 12.0e6,
                    ..LrbParams::default()
                },
                "x.elastic_stiffness",
            ),
            (
                LrbParams {
                    post_yield_stiffness: -1.0,
                    ..LrbParams::default()
                },
                "x.post_yield_stiffness",
            ),
            (
                LrbParams {
                    elastic_stiffness: f64::INFINITY,
                    ..LrbParams::default()
                },
                "x.elastic_stiffness",
            ),
            (
                LrbParams {
                    rubber_height: f64::NAN,
                    ..LrbParams::default()
                },
                "x.rubber_height",
            ),
        ];
        for (p, key) in cases {
            let r = p.validate("x").unwrap_err();
            assert_eq!(r.key, key);
        }
        // An unknown model name is refused by the parser, naming it.
        let e = toml::from_str::<LrbParams>("model = \"bouc-wen\"").unwrap_err();
        assert!(e.to_string().contains("bouc-wen"), "{e}");
    }
}
