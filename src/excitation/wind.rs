//! Turbulent wind (paper §3.2, Eqs. 14–17) and quasi-steady buffeting forces.
//!
//! Axes (docs/DESIGN.md §1): x along the bridge, y vertical (up), z lateral. The mean
//! wind blows across the bridge, along **+z**, so the along-wind fluctuation
//! is the lateral component `w` and the vertical fluctuation is `v` (Eq. 14):
//!
//! ```text
//! U_y(x, y, t) = v(x, y, t)
//! U_z(x, y, t) = Ū(y) + w(x, y, t)
//! ```
//!
//! * Mean profile: the log law `Ū(y) = Ū(10) ln(y/y₀) / ln(10/y₀)`
//!   ([`log_law_mean`]); shear velocity `u* = 0.4 Ū(y) / ln(y/y₀)` (Eq. 17,
//!   [`shear_velocity`]).
//! * Spectra (one-sided, m²/s² per Hz, `f = n y / Ū(y)`): Kaimal for `w`
//!   (Eq. 15, [`kaimal_lateral_psd`]) and Lumley–Panofsky for `v` (Eq. 16,
//!   [`lumley_panofsky_vertical_psd`]).
//! * Spatial correlation: Davenport coherence `exp(−C n Δ / Ū)`
//!   ([`davenport_coherence`]), with separate decay constants for `w` and `v`.
//! * Simulation: Deodatis' (1996) multi-point spectral representation with
//!   double-indexed frequencies, evaluated with FFTs (two points per complex
//!   FFT per component, [`simulate_wind_field`]).
//! * Loads: quasi-steady buffeting on the truss ([`bridge_buffeting_per_length`])
//!   and on vehicle + container with the relative wind including the
//!   vehicle's own speed ([`vehicle_wind_force`]).

use std::f64::consts::PI;

use rand::RngExt;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;

use super::seeding::{Purpose, SampleKey};

/// von Kármán's constant used in Eq. (17).
pub const VON_KARMAN: f64 = 0.4;

/// Reference height of the mean wind speed `Ū(10)`, m.
pub const REFERENCE_HEIGHT: f64 = 10.0;

/// ChaCha stream number (within the `Purpose::Wind` seed) of the lateral
/// (along-wind) component's phases.
pub const LATERAL_STREAM: u64 = 0;

/// ChaCha stream number (within the `Purpose::Wind` seed) of the vertical
/// component's phases.
pub const VERTICAL_STREAM: u64 = 1;

/// Invalid wind input; every variant names the offending key and value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WindError {
    /// A [`WindParams`] field is out of range.
    #[error("invalid wind parameter `{key}` = {value}: {reason}")]
    InvalidParameter {
        /// Field name, as in the TOML input.
        key: &'static str,
        /// The rejected value.
        value: f64,
        /// What the value must satisfy.
        reason: String,
    },
    /// No simulation point was given.
    #[error("wind field: no simulation points given")]
    NoPoints,
    /// A simulation point is not finite or lies at or below the roughness
    /// length (where the log law has no meaning).
    #[error("wind point {index}: `{key}` = {value}: {reason}")]
    InvalidPoint {
        /// Index of the point in the slice passed in.
        index: usize,
        /// `x` or `height`.
        key: &'static str,
        /// The rejected value.
        value: f64,
        /// What the value must satisfy.
        reason: String,
    },
    /// The time window is empty or not finite.
    #[error(
        "wind field: invalid time window t_start = {t_start} s, t_end = {t_end} s (need finite t_end >= t_start)"
    )]
    InvalidWindow {
        /// Requested start, s.
        t_start: f64,
        /// Requested end, s.
        t_end: f64,
    },
}

/// Wind and aerodynamic parameters (paper §3.2). All SI units.
///
/// The paper gives only the spectra and the log law; the site and aerodynamic
/// values here are documented assumptions for an automated container
/// terminal on the coast and a steel truss bridge, configurable per case.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindParams {
    /// Mean wind speed at the reference height of 10 m, `Ū(10)`, m/s.
    /// Default 20 m/s (the paper's operational wind, §4.3). Must be ≥ 0;
    /// 0 gives a still field (no mean, no turbulence).
    pub mean_speed: f64,
    /// Roughness length `y₀` of the log law and of Eq. (17), m. Default
    /// 0.01 m: open sea / flat coastal terrain, the exposure of a container
    /// terminal at the quay (Eurocode terrain category I, y₀ = 0.01 m).
    /// Must be positive and below both the reference height (10 m) and the
    /// deck height.
    pub roughness_length: f64,
    /// Height of the deck (rail level) above the ground, m. Default 13.0 m
    /// (column braces of about 10 m plus the ~3 m truss). Bridge wind points
    /// are taken at this height.
    pub deck_height: f64,
    /// Height of the wind point of vehicle + container, m. Default 15.5 m:
    /// the deck height 13 m, plus about 1.2 m from rail level to the
    /// container floor, plus half the 2.59 m container height (≈ 1.3 m),
    /// i.e. the deck height plus the height of the centre of the container's
    /// side face above the rail, ≈ 2.5 m. The difference
    /// `vehicle_height − deck_height` is also the lever arm of the roll
    /// moment in [`vehicle_wind_force`].
    pub vehicle_height: f64,
    /// Davenport decay constant `C` of the lateral (along-wind) component,
    /// dimensionless. Default 10 (typical 7–16 for horizontal separation).
    pub coherence_decay_lateral: f64,
    /// Davenport decay constant `C` of the vertical component,
    /// dimensionless. Default 8.
    pub coherence_decay_vertical: f64,
    /// Time step of the simulated field, s. Default 0.05 s (20 Hz).
    pub dt: f64,
    /// Highest simulated frequency, Hz. Default 10 Hz. Must not exceed the
    /// Nyquist frequency `1 / (2 dt)`.
    pub cutoff_frequency_hz: f64,
    /// Largest allowed frequency step `Δn` of Deodatis' scheme, Hz. Every
    /// point's spectrum is resolved on lines `Δn` apart (the double indexing
    /// interleaves the points' lines `Δn / N_p` apart). Default 0.01 Hz,
    /// well below the half-power bandwidth of a 2 %-damped 2 Hz mode
    /// (0.08 Hz). The actual step is smaller when the record is long.
    pub max_frequency_step: f64,
    /// Air density `ρ`, kg/m³. Default 1.225 (ISA sea level, 15 °C).
    pub air_density: f64,
    /// Length of the wind-only stationary start before the vehicles enter,
    /// s. Default 600 s, as in the paper (§4.2: 600 s of bridge response to
    /// wind alone, then 12 s of coupled vibration). The caller simulates the
    /// field over `[−pre_run, t_end]`.
    pub pre_run: f64,
    /// Drag coefficient `C_D` of the truss, referred to the **solid
    /// (projected) member area** of the windward truss. Default 1.8: flat-
    /// sided (rolled or welded box/I) members, solidity 0.1–0.3 (EN 1991-1-4
    /// §7.11, force coefficients of lattice structures, about 1.7–2.0).
    pub truss_drag_coefficient: f64,
    /// Solidity ratio `φ` of one truss face (solid member area / outline
    /// area), dimensionless. Default 0.3. It sets the shielding of the
    /// leeward truss, see [`leeward_shielding_factor`].
    pub truss_solidity_ratio: f64,
    /// Mean lift coefficient `C_L0` of the deck, referred to the deck width,
    /// positive upward. Default 0.1: an open truss deck (stringers, cross
    /// beams, rails) carries little lift; assumed, the paper gives none.
    pub deck_lift_coefficient: f64,
    /// Lift slope `dC_L/dα` of the deck, 1/rad, referred to the deck width.
    /// Default 1.0 (assumed for an open truss deck; a streamlined box deck
    /// would be 3–6).
    pub deck_lift_slope: f64,
    /// Plateau value of the side-force coefficient `C_s` of vehicle +
    /// container, referred to the side area. Default 1.2 (box-shaped
    /// container on a flat car, typical 1.0–1.4 at 90° yaw).
    pub vehicle_side_force_coefficient: f64,
    /// Yaw angle at which the side-force (and lift) coefficient reaches its
    /// plateau, degrees. Default 50°. `C_s(β) = C_s,max · min(|β| / β_p, 1)
    /// · sign β`: linear at small yaw, where slender-body theory holds, then
    /// flat, as measured on box-shaped freight vehicles.
    pub vehicle_side_force_plateau_yaw_deg: f64,
    /// Plateau lift coefficient of vehicle + container, referred to the plan
    /// (roof) area, positive upward; follows the same yaw ramp as the side
    /// force. Default 0.6 (assumed).
    pub vehicle_lift_coefficient: f64,
    /// Lift slope of vehicle + container with the vertical angle of attack
    /// `α = v / U_R`, 1/rad, referred to the plan area. Default 1.0
    /// (assumed, bluff box).
    pub vehicle_lift_slope: f64,
    /// Longitudinal drag coefficient of vehicle + container referred to the
    /// frontal area, at zero yaw. Default 0.8 (bluff front of a container
    /// carrier). The along-track drag is `½ρ U_R² C_x A_front cos β`.
    pub vehicle_drag_coefficient: f64,
}

impl Default for WindParams {
    fn default() -> Self {
        Self {
            mean_speed: 20.0,
            roughness_length: 0.01,
            deck_height: 13.0,
            vehicle_height: 15.5,
            coherence_decay_lateral: 10.0,
            coherence_decay_vertical: 8.0,
            dt: 0.05,
            cutoff_frequency_hz: 10.0,
            max_frequency_step: 0.01,
            air_density: 1.225,
            pre_run: 600.0,
            truss_drag_coefficient: 1.8,
            truss_solidity_ratio: 0.3,
            deck_lift_coefficient: 0.1,
            deck_lift_slope: 1.0,
            vehicle_side_force_coefficient: 1.2,
            vehicle_side_force_plateau_yaw_deg: 50.0,
            vehicle_lift_coefficient: 0.6,
            vehicle_lift_slope: 1.0,
            vehicle_drag_coefficient: 0.8,
        }
    }
}

fn bad(key: &'static str, value: f64, reason: impl Into<String>) -> WindError {
    WindError::InvalidParameter {
        key,
        value,
        reason: reason.into(),
    }
}

impl WindParams {
    /// Checks every field; the error names the first offending key and its
    /// value.
    pub fn validate(&self) -> Result<(), WindError> {
        let finite = [
            ("mean_speed", self.mean_speed),
            ("roughness_length", self.roughness_length),
            ("deck_height", self.deck_height),
            ("vehicle_height", self.vehicle_height),
            ("coherence_decay_lateral", self.coherence_decay_lateral),
            ("coherence_decay_vertical", self.coherence_decay_vertical),
            ("dt", self.dt),
            ("cutoff_frequency_hz", self.cutoff_frequency_hz),
            ("max_frequency_step", self.max_frequency_step),
            ("air_density", self.air_density),
            ("pre_run", self.pre_run),
            ("truss_drag_coefficient", self.truss_drag_coefficient),
            ("truss_solidity_ratio", self.truss_solidity_ratio),
            ("deck_lift_coefficient", self.deck_lift_coefficient),
            ("deck_lift_slope", self.deck_lift_slope),
            (
                "vehicle_side_force_coefficient",
                self.vehicle_side_force_coefficient,
            ),
            (
                "vehicle_side_force_plateau_yaw_deg",
                self.vehicle_side_force_plateau_yaw_deg,
            ),
            ("vehicle_lift_coefficient", self.vehicle_lift_coefficient),
            ("vehicle_lift_slope", self.vehicle_lift_slope),
            ("vehicle_drag_coefficient", self.vehicle_drag_coefficient),
        ];
        for (key, value) in finite {
            if !value.is_finite() {
                return Err(bad(key, value, "must be a finite number"));
            }
        }
        if self.mean_speed < 0.0 {
            return Err(bad("mean_speed", self.mean_speed, "must be >= 0 m/s"));
        }
        let y0 = self.roughness_length;
        if y0 <= 0.0 {
            return Err(bad("roughness_length", y0, "must be > 0 m"));
        }
        if y0 >= REFERENCE_HEIGHT {
            return Err(bad(
                "roughness_length",
                y0,
                format!("must be below the reference height {REFERENCE_HEIGHT} m"),
            ));
        }
        if y0 >= self.deck_height {
            return Err(bad(
                "roughness_length",
                y0,
                format!("must be below the deck height {} m", self.deck_height),
            ));
        }
        if self.deck_height <= 0.0 {
            return Err(bad("deck_height", self.deck_height, "must be > 0 m"));
        }
        if self.vehicle_height <= y0 {
            return Err(bad(
                "vehicle_height",
                self.vehicle_height,
                format!("must be above the roughness length {y0} m"),
            ));
        }
        for (key, value) in [
            ("coherence_decay_lateral", self.coherence_decay_lateral),
            ("coherence_decay_vertical", self.coherence_decay_vertical),
        ] {
            if value < 0.0 {
                return Err(bad(key, value, "must be >= 0"));
            }
        }
        if self.dt <= 0.0 {
            return Err(bad("dt", self.dt, "must be > 0 s"));
        }
        let nyquist = 0.5 / self.dt;
        if self.cutoff_frequency_hz <= 0.0 {
            return Err(bad(
                "cutoff_frequency_hz",
                self.cutoff_frequency_hz,
                "must be > 0 Hz",
            ));
        }
        if self.cutoff_frequency_hz > nyquist * (1.0 + 1e-12) {
            return Err(bad(
                "cutoff_frequency_hz",
                self.cutoff_frequency_hz,
                format!(
                    "exceeds the Nyquist frequency 1/(2 dt) = {nyquist} Hz of dt = {} s",
                    self.dt
                ),
            ));
        }
        if self.max_frequency_step <= 0.0 {
            return Err(bad(
                "max_frequency_step",
                self.max_frequency_step,
                "must be > 0 Hz",
            ));
        }
        if self.air_density <= 0.0 {
            return Err(bad("air_density", self.air_density, "must be > 0 kg/m³"));
        }
        if self.pre_run < 0.0 {
            return Err(bad("pre_run", self.pre_run, "must be >= 0 s"));
        }
        if self.truss_drag_coefficient < 0.0 {
            return Err(bad(
                "truss_drag_coefficient",
                self.truss_drag_coefficient,
                "must be >= 0",
            ));
        }
        if !(0.0..=1.0).contains(&self.truss_solidity_ratio) {
            return Err(bad(
                "truss_solidity_ratio",
                self.truss_solidity_ratio,
                "must lie in [0, 1]",
            ));
        }
        if self.vehicle_side_force_plateau_yaw_deg <= 0.0
            || self.vehicle_side_force_plateau_yaw_deg > 90.0
        {
            return Err(bad(
                "vehicle_side_force_plateau_yaw_deg",
                self.vehicle_side_force_plateau_yaw_deg,
                "must lie in (0, 90] degrees",
            ));
        }
        Ok(())
    }

    /// Mean wind speed `Ū(y)` at `height`, m/s, by the log law.
    pub fn mean_at(&self, height: f64) -> f64 {
        log_law_mean(height, self.mean_speed, self.roughness_length)
    }

    /// Shear velocity `u*` of the profile (Eq. 17), m/s; the same at every
    /// height under the log law.
    pub fn shear_velocity(&self) -> f64 {
        shear_velocity(self.mean_speed, REFERENCE_HEIGHT, self.roughness_length)
    }

    /// The simulation window `[−pre_run, t_end]`, s, of a run whose coupled
    /// part ends at `t_end` (the paper's stationary start, §4.2).
    pub fn window(&self, t_end: f64) -> (f64, f64) {
        (-self.pre_run, t_end)
    }
}

/// Mean wind speed at `height` by the logarithmic law, m/s:
/// `Ū(y) = Ū(10) ln(y/y₀) / ln(10/y₀)` (the profile behind Eq. 17).
///
/// `mean_speed_10m` is `Ū(10)` in m/s, `roughness_length` is `y₀` in m.
/// Returns 0 at or below the roughness length (no flow there) and for a
/// non-positive roughness length.
pub fn log_law_mean(height: f64, mean_speed_10m: f64, roughness_length: f64) -> f64 {
    if roughness_length <= 0.0 || height <= roughness_length {
        return 0.0;
    }
    mean_speed_10m * (height / roughness_length).ln() / (REFERENCE_HEIGHT / roughness_length).ln()
}

/// Shear (friction) velocity, m/s, Eq. (17): `u* = 0.4 Ū(y) / ln(y/y₀)`.
///
/// `mean_at_height` is `Ū(y)` (m/s) at `height` `y` (m); `roughness_length`
/// is `y₀` (m). Returns 0 when `y ≤ y₀`.
pub fn shear_velocity(mean_at_height: f64, height: f64, roughness_length: f64) -> f64 {
    if roughness_length <= 0.0 || height <= roughness_length {
        return 0.0;
    }
    VON_KARMAN * mean_at_height / (height / roughness_length).ln()
}

/// Kaimal spectrum of the along-wind (here lateral, `w`) fluctuation,
/// Eq. (15): `S_w(n) = 200 f u*² / (n (1 + 50 f)^{5/3})`, `f = n y / Ū(y)`.
///
/// One-sided, in m²/s² per Hz, so that `∫₀^∞ S_w dn = 6 u*²` is the
/// variance. `n_hz` is the frequency in Hz (its magnitude is used),
/// `height` is `y` in m, `mean_at_height` is `Ū(y)` in m/s and `u_star` is
/// the shear velocity in m/s. Evaluated as `200 y u*² / (Ū (1 + 50 f)^{5/3})`,
/// finite at `n = 0`. Returns 0 for `Ū ≤ 0`.
pub fn kaimal_lateral_psd(n_hz: f64, height: f64, mean_at_height: f64, u_star: f64) -> f64 {
    if mean_at_height <= 0.0 {
        return 0.0;
    }
    let f = n_hz.abs() * height / mean_at_height;
    200.0 * height * u_star * u_star / (mean_at_height * (1.0 + 50.0 * f).powf(5.0 / 3.0))
}

/// Lumley–Panofsky spectrum of the vertical fluctuation `v`, Eq. (16):
/// `S_v(n) = 3.36 f u*² / (n (1 + 10 f^{5/3}))`, `f = n y / Ū(y)`.
///
/// One-sided, in m²/s² per Hz (variance `≈ 1.67 u*²`). Arguments as in
/// [`kaimal_lateral_psd`]; finite at `n = 0`; 0 for `Ū ≤ 0`.
pub fn lumley_panofsky_vertical_psd(
    n_hz: f64,
    height: f64,
    mean_at_height: f64,
    u_star: f64,
) -> f64 {
    if mean_at_height <= 0.0 {
        return 0.0;
    }
    let f = n_hz.abs() * height / mean_at_height;
    3.36 * height * u_star * u_star / (mean_at_height * (1.0 + 10.0 * f.powf(5.0 / 3.0)))
}

/// Davenport coherence `exp(−C n Δ / Ū)` (§3.2, docs/DESIGN.md §4), dimensionless.
///
/// `n_hz` in Hz, `separation_m` the distance `Δ` between the two points in
/// m, `mean_speed` the mean speed `Ū` of the pair in m/s and `decay_c` the
/// decay constant `C`. A zero separation is fully coherent; a positive one
/// at `Ū ≤ 0` is incoherent.
pub fn davenport_coherence(n_hz: f64, separation_m: f64, mean_speed: f64, decay_c: f64) -> f64 {
    let d = separation_m.abs();
    if d == 0.0 {
        return 1.0;
    }
    if mean_speed <= 0.0 {
        return 0.0;
    }
    (-decay_c * n_hz.abs() * d / mean_speed).exp()
}

/// Shielding factor `η` of the leeward of two parallel trusses, from the
/// solidity ratio `φ` of one truss face: `η = 1 − φ`, clamped to [0, 1].
///
/// A linear fit of the classical shielding tables for two identical lattice
/// frames at a spacing of about one truss depth (η ≈ 0.9 at φ = 0.1,
/// 0.7 at φ = 0.3, 0.5 at φ = 0.5; the tables of BS 6399-2 / EN 1991-1-4
/// §7.11 follow the same trend). The total drag area of the pair is
/// `(1 + η)` times the windward truss's solid area.
pub fn leeward_shielding_factor(solidity: f64) -> f64 {
    (1.0 - solidity).clamp(0.0, 1.0)
}

/// Side-force coefficient `C_s(β)` of vehicle + container at yaw angle
/// `yaw_rad` (rad), referred to the side area: linear in β up to the plateau
/// yaw, then constant, odd in β (see
/// [`WindParams::vehicle_side_force_plateau_yaw_deg`]).
pub fn vehicle_side_force_coefficient(params: &WindParams, yaw_rad: f64) -> f64 {
    params.vehicle_side_force_coefficient * yaw_ramp(params, yaw_rad)
}

/// `sign β · min(|β| / β_p, 1)`.
fn yaw_ramp(params: &WindParams, yaw_rad: f64) -> f64 {
    let plateau = params.vehicle_side_force_plateau_yaw_deg.to_radians();
    (yaw_rad / plateau).clamp(-1.0, 1.0)
}

/// Quasi-steady buffeting forces per unit length of the truss bridge, N/m
/// (Eq. 14 velocities; the load vector `F_wind` of Eq. 2).
///
/// * Lateral (+z, drag): `f_z = ½ρ C_D (1 + η) A (Ū + w)|Ū + w|`, with
///   `A = exposed_area_per_length_lateral` the solid member area of the
///   windward truss per metre of bridge (m²/m), `C_D` =
///   [`WindParams::truss_drag_coefficient`] and `η` =
///   [`leeward_shielding_factor`]. Its mean part `½ρ C_D (1 + η) A Ū²` gives
///   the static lateral deflection (Table 4); the fluctuating part holds
///   both `2Ū w` and `w²`.
/// * Vertical (+y, lift): `f_y = ½ρ [B C_L0 (Ū + w)² + (B C_L' + C_D (1 + η) A) Ū v]`,
///   the quasi-steady lift with the angle of attack `α = v / Ū`, `B` =
///   `deck_width` (m), `C_L0` = [`WindParams::deck_lift_coefficient`],
///   `C_L'` = [`WindParams::deck_lift_slope`].
///
/// `mean` is `Ū(y)` at the deck (m/s), `w` and `v` the fluctuations (m/s).
pub fn bridge_buffeting_per_length(
    params: &WindParams,
    mean: f64,
    w: f64,
    v: f64,
    exposed_area_per_length_lateral: f64,
    deck_width: f64,
) -> (f64, f64) {
    let q = 0.5 * params.air_density;
    let s = mean + w;
    let drag_area = params.truss_drag_coefficient
        * (1.0 + leeward_shielding_factor(params.truss_solidity_ratio))
        * exposed_area_per_length_lateral;
    let f_lateral = q * drag_area * s * s.abs();
    let f_vertical = q
        * (deck_width * params.deck_lift_coefficient * s * s
            + (deck_width * params.deck_lift_slope + drag_area) * mean * v);
    (f_lateral, f_vertical)
}

/// Wind load on one vehicle + container, in the vehicle's frame at its
/// wind point (see [`vehicle_wind_force`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VehicleWindLoad {
    /// Lateral (+z) side force, N.
    pub side_force: f64,
    /// Vertical (+y) lift force, N.
    pub lift_force: f64,
    /// Along-track aerodynamic drag, N, ≥ 0, opposing the vehicle's motion.
    pub drag_force: f64,
    /// Roll moment about the longitudinal (x) axis at rail level on the
    /// track centreline, N·m, right-handed (positive turns +y into +z):
    /// `side_force × (vehicle_height − deck_height)`.
    pub roll_moment: f64,
    /// Relative wind speed `U_R`, m/s.
    pub relative_speed: f64,
    /// Yaw angle `β = atan((Ū + w) / V)`, rad (π/2 for a parked vehicle).
    pub yaw: f64,
}

/// Quasi-steady wind load on vehicle + container with the relative wind
/// including the vehicle's own speed (§3.2, docs/DESIGN.md §4).
///
/// Relative wind `U_R² = (Ū + w)² + V²`, yaw `β = atan2(Ū + w, V)`:
/// * side force `F_s = ½ρ U_R² C_s(β) A_side` ([`vehicle_side_force_coefficient`]);
/// * lift `F_L = ½ρ A_plan [C_L(β) U_R² + C_Lα U_R v]`, `C_L(β)` =
///   [`WindParams::vehicle_lift_coefficient`] on the same yaw ramp,
///   `C_Lα` = [`WindParams::vehicle_lift_slope`] for the vertical angle of
///   attack `v / U_R`; `A_plan = length × width` with the width
///   `frontal_area / height` and the height `side_area / length`;
/// * drag `F_x = ½ρ U_R² C_x cos β A_front` = `½ρ C_x U_R V A_front`;
/// * roll moment `F_s (vehicle_height − deck_height)` about the rail-level
///   longitudinal axis.
///
/// `mean` is `Ū(y)` at the vehicle's height, `w`, `v` the fluctuations there
/// (m/s), `vehicle_speed` `V` (m/s, its magnitude is used), `side_area`
/// and `frontal_area` in m² (a 40 ft container: 12.19 × 2.59 = 31.6 m² and
/// 2.44 × 2.59 = 6.32 m²), `length` the body length in m.
#[allow(clippy::too_many_arguments)]
pub fn vehicle_wind_force(
    params: &WindParams,
    mean: f64,
    w: f64,
    v: f64,
    vehicle_speed: f64,
    side_area: f64,
    frontal_area: f64,
    length: f64,
) -> VehicleWindLoad {
    let q = 0.5 * params.air_density;
    let s = mean + w;
    let speed = vehicle_speed.abs();
    let ur2 = s * s + speed * speed;
    let ur = ur2.sqrt();
    let yaw = s.atan2(speed);
    let side_force = q * ur2 * vehicle_side_force_coefficient(params, yaw) * side_area;
    let plan_area = if side_area > 0.0 && length > 0.0 {
        let height = side_area / length;
        length * frontal_area / height
    } else {
        0.0
    };
    let lift_force = q
        * plan_area
        * (params.vehicle_lift_coefficient * yaw_ramp(params, yaw).abs() * ur2
            + params.vehicle_lift_slope * ur * v);
    let drag_force = q * params.vehicle_drag_coefficient * ur * speed * frontal_area;
    let roll_moment = side_force * (params.vehicle_height - params.deck_height);
    VehicleWindLoad {
        side_force,
        lift_force,
        drag_force,
        roll_moment,
        relative_speed: ur,
        yaw,
    }
}

/// A point of the simulated wind field.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WindPoint {
    /// Position along the bridge, m.
    pub x: f64,
    /// Height above the ground, m.
    pub height: f64,
}

/// A simulated wind field: mean speed and the two fluctuations (Eq. 14) at
/// each point, sampled at `t0 + k dt`.
#[derive(Clone, Debug, PartialEq)]
pub struct WindField {
    /// Time of the first sample, s.
    pub t0: f64,
    /// Time step, s.
    pub dt: f64,
    /// The simulation points, in the order given.
    pub points: Vec<WindPoint>,
    /// Mean along-wind (lateral, +z) speed `Ū(y)` per point, m/s.
    pub mean: Vec<f64>,
    /// Lateral (along-wind) fluctuation `w`, m/s, per point.
    pub lateral: Vec<Vec<f64>>,
    /// Vertical fluctuation `v`, m/s, per point.
    pub vertical: Vec<Vec<f64>>,
    /// Period of the simulated (periodic, ergodic) process, s: Deodatis'
    /// `T₀ = N_p / Δn`. The record covers at most one period.
    pub period: f64,
}

impl WindField {
    /// Number of time samples per series.
    pub fn len(&self) -> usize {
        self.lateral.first().map_or(0, Vec::len)
    }

    /// True when the field has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Time of the last sample, s.
    pub fn t_end(&self) -> f64 {
        self.t0 + self.len().saturating_sub(1) as f64 * self.dt
    }

    /// Fluctuations `(w, v)` in m/s at point index `point` and time `t` (s),
    /// linearly interpolated in time; held at the end values outside the
    /// record. Panics if `point` is out of range.
    pub fn at(&self, point: usize, t: f64) -> (f64, f64) {
        let w = &self.lateral[point];
        let v = &self.vertical[point];
        let n = w.len();
        if n == 0 {
            return (0.0, 0.0);
        }
        let s = ((t - self.t0) / self.dt).clamp(0.0, (n - 1) as f64);
        let i = (s.floor() as usize).min(n - 1);
        if i + 1 >= n {
            return (w[n - 1], v[n - 1]);
        }
        let a = s - i as f64;
        (w[i] + a * (w[i + 1] - w[i]), v[i] + a * (v[i + 1] - v[i]))
    }
}

/// The smallest integer `≥ n` whose only prime factors are 2 and 3 (a fast
/// FFT length; consecutive such numbers are at most 4/3 apart).
fn next_smooth(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        for p in [2, 3] {
            while r.is_multiple_of(p) {
                r /= p;
            }
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}

/// In-place lower Cholesky factor of a symmetric positive semi-definite
/// `n × n` matrix stored row-major (only the lower triangle is read),
/// computed for the first `cols` columns only (column `j` needs only the
/// columns before it, so the rest of the matrix is left as it was). A pivot
/// that is not positive beyond rounding (a fully coherent pair) gives a zero
/// column, so the factor of a semi-definite matrix is still exact.
fn cholesky_semidefinite(a: &mut [f64], n: usize, cols: usize) {
    for j in 0..cols.min(n) {
        let (head, tail) = a.split_at_mut((j + 1) * n);
        let row_j = &mut head[j * n..];
        let d = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        if d > 1e-13 {
            let ljj = d.sqrt();
            row_j[j] = ljj;
            row_j[j + 1..].fill(0.0);
            let row_j = &head[j * n..];
            for row_i in tail.chunks_exact_mut(n) {
                row_i[j] = (row_i[j] - dot(&row_i[..j], &row_j[..j])) / ljj;
            }
        } else {
            row_j[j..].fill(0.0);
            for row_i in tail.chunks_exact_mut(n) {
                row_i[j] = 0.0;
            }
        }
    }
}

/// Dot product with four accumulators (vectorizes; fixed summation order).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for ((s, x), y) in acc.iter_mut().zip(x).zip(y) {
            *s += x * y;
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// The frequency discretization of a record, shared by both components
/// (see [`simulate_wind_field`] for the scheme).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Grid {
    /// FFT length `L` = samples per period `T = L dt`.
    fft_len: usize,
    /// Number of sub-frequencies `K` per coarse cell (1 ≤ K ≤ N_p): column
    /// `m` (0-based) of the factor sits on sub-frequency `m mod K`.
    offsets: usize,
    /// Number of coarse cells `N` (lines per column).
    n_coarse: usize,
    /// Bit pattern of the coarse step `Δn = K / (L dt)`, Hz (bits, so that
    /// the grid compares exactly).
    dn_bits: u64,
}

impl Grid {
    /// The grid of a record of `samples` samples at `np` points: the
    /// shortest fast FFT length `L ≥ samples` that also allows one line per
    /// `max_frequency_step` (`L ≥ 1 / (Δn_max dt)`), and as many
    /// sub-frequencies as `Δn = K / (L dt) ≤ Δn_max` allows, at most `N_p`.
    fn for_record(params: &WindParams, np: usize, samples: usize) -> Self {
        let dt = params.dt;
        let per_line = ((1.0 / (params.max_frequency_step * dt)) * (1.0 - 1e-12)).ceil() as usize;
        let per_line = per_line.max(1);
        let fft_len = next_smooth(samples.max(per_line).max(2));
        let offsets = (fft_len / per_line).clamp(1, np.max(1));
        let dn = offsets as f64 / (fft_len as f64 * dt);
        let n_coarse = (params.cutoff_frequency_hz / dn + 1e-9).floor() as usize;
        Self {
            fft_len,
            offsets,
            n_coarse,
            dn_bits: dn.to_bits(),
        }
    }

    /// The coarse step `Δn`, Hz.
    fn dn(&self) -> f64 {
        f64::from_bits(self.dn_bits)
    }
}

/// Samples of the record `[t_start, t_end]` at step `dt`.
fn record_samples(dt: f64, t_start: f64, t_end: f64) -> usize {
    let span = (t_end - t_start) / dt;
    (span - 1e-9).ceil().max(0.0) as usize + 1
}

/// Checks the inputs of [`simulate_wind_field`] and [`WindSpectrum::new`].
fn validate_inputs(
    params: &WindParams,
    points: &[WindPoint],
    t_start: f64,
    t_end: f64,
) -> Result<(), WindError> {
    params.validate()?;
    if points.is_empty() {
        return Err(WindError::NoPoints);
    }
    let y0 = params.roughness_length;
    for (index, p) in points.iter().enumerate() {
        if !p.x.is_finite() {
            return Err(WindError::InvalidPoint {
                index,
                key: "x",
                value: p.x,
                reason: "must be finite".into(),
            });
        }
        if !p.height.is_finite() || p.height <= y0 {
            return Err(WindError::InvalidPoint {
                index,
                key: "height",
                value: p.height,
                reason: format!("must be finite and above the roughness length {y0} m"),
            });
        }
    }
    if !(t_start.is_finite() && t_end.is_finite() && t_end >= t_start) {
        return Err(WindError::InvalidWindow { t_start, t_end });
    }
    Ok(())
}

/// Line amplitudes of one component: for coarse cell `l` (0-based) the
/// packed lower triangle `a_jm`, row `j` holding columns `m = 0…j`, at
/// `amp[l·T + j(j+1)/2 + m]` with `T = N_p(N_p+1)/2`.
struct ComponentFactor {
    amp: Vec<f64>,
}

/// The spectral factorization of the wind field at a set of points for one
/// frequency grid: every line amplitude `√(2 P) L_jm` of both components
/// (see [`simulate_wind_field`]). It depends on the wind parameters, the
/// points and the record length only through the grid, never on the
/// sample, so it is built once and shared (it is `Send + Sync`) by every
/// sample that uses it; [`WindSpectrumCache`] keeps one per distinct input.
pub struct WindSpectrum {
    params: WindParams,
    points: Vec<WindPoint>,
    means: Vec<f64>,
    grid: Grid,
    lateral: ComponentFactor,
    vertical: ComponentFactor,
    fft: std::sync::Arc<dyn rustfft::Fft<f64>>,
}

impl std::fmt::Debug for WindSpectrum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WindSpectrum")
            .field("points", &self.points.len())
            .field("grid", &self.grid)
            .finish_non_exhaustive()
    }
}

impl WindSpectrum {
    /// The factorization for a record over `[t_start, t_end]` (s) at
    /// `points`. Errors as [`simulate_wind_field`].
    pub fn new(
        params: &WindParams,
        points: &[WindPoint],
        t_start: f64,
        t_end: f64,
    ) -> Result<Self, WindError> {
        validate_inputs(params, points, t_start, t_end)?;
        let samples = record_samples(params.dt, t_start, t_end);
        Ok(Self::build(
            params,
            points,
            Grid::for_record(params, points.len(), samples),
        ))
    }

    /// Whether a record over `[t_start, t_end]` with these inputs uses this
    /// factorization (same parameters, points and grid).
    pub fn fits(
        &self,
        params: &WindParams,
        points: &[WindPoint],
        t_start: f64,
        t_end: f64,
    ) -> bool {
        *params == self.params
            && points == self.points.as_slice()
            && t_start.is_finite()
            && t_end.is_finite()
            && t_end >= t_start
            && Grid::for_record(
                params,
                points.len(),
                record_samples(params.dt, t_start, t_end),
            ) == self.grid
    }

    /// Period `T = L dt` of the simulated process, s.
    pub fn period(&self) -> f64 {
        self.grid.fft_len as f64 * self.params.dt
    }

    fn build(params: &WindParams, points: &[WindPoint], grid: Grid) -> Self {
        let heights: Vec<f64> = points.iter().map(|p| p.height).collect();
        let xs: Vec<f64> = points.iter().map(|p| p.x).collect();
        let means: Vec<f64> = heights.iter().map(|&h| params.mean_at(h)).collect();
        let u_star = params.shear_velocity();
        let geometry = PointGeometry {
            heights: &heights,
            x: &xs,
            means: &means,
            u_star,
            cutoff: params.cutoff_frequency_hz,
        };
        let lateral = factor_component(
            &grid,
            &geometry,
            params.coherence_decay_lateral,
            kaimal_lateral_psd,
        );
        let vertical = factor_component(
            &grid,
            &geometry,
            params.coherence_decay_vertical,
            lumley_panofsky_vertical_psd,
        );
        let fft = FftPlanner::<f64>::new().plan_fft_inverse(grid.fft_len);
        Self {
            params: *params,
            points: points.to_vec(),
            means,
            grid,
            lateral,
            vertical,
            fft,
        }
    }

    /// Sample `key` of the field over `[t_start, t_end]` (s): the same
    /// values as [`simulate_wind_field`] with this spectrum's parameters and
    /// points. A window that needs another grid ([`Self::fits`] false) is
    /// simulated with a factorization built for it.
    pub fn simulate(
        &self,
        t_start: f64,
        t_end: f64,
        key: &SampleKey,
    ) -> Result<WindField, WindError> {
        validate_inputs(&self.params, &self.points, t_start, t_end)?;
        if !self.fits(&self.params, &self.points, t_start, t_end) {
            return WindSpectrum::new(&self.params, &self.points, t_start, t_end)?
                .simulate(t_start, t_end, key);
        }
        let samples = record_samples(self.params.dt, t_start, t_end);
        let np = self.points.len();
        let k_max = self.grid.n_coarse * np;
        let draw_phases = |stream: u64| -> Vec<f64> {
            let mut rng = key.stream(Purpose::Wind);
            rng.set_stream(stream);
            (0..k_max).map(|_| 2.0 * PI * rng.random::<f64>()).collect()
        };
        let lateral = self.synthesize(&self.lateral, &draw_phases(LATERAL_STREAM), samples);
        let vertical = self.synthesize(&self.vertical, &draw_phases(VERTICAL_STREAM), samples);
        Ok(WindField {
            t0: t_start,
            dt: self.params.dt,
            points: self.points.clone(),
            mean: self.means.clone(),
            lateral,
            vertical,
            period: self.period(),
        })
    }

    /// One component's series from its amplitudes and phases `φ_ml` (cell
    /// `l` outer, column `m` inner).
    fn synthesize(
        &self,
        factor: &ComponentFactor,
        phases: &[f64],
        samples: usize,
    ) -> Vec<Vec<f64>> {
        let np = self.points.len();
        let l = self.grid.fft_len;
        let kk = self.grid.offsets;
        let tri = np * (np + 1) / 2;
        // Two real series per complex FFT: point 2r goes to the real part
        // and point 2r + 1 to the imaginary part of row r, through the
        // Hermitian spectrum ½B(k) at k and ½B̄(k) at L − k (accumulated, so
        // a line at L/2 adds up correctly).
        let rows = np.div_ceil(2);
        let mut spectra = vec![Complex64::new(0.0, 0.0); rows * l];
        let mut e = vec![Complex64::new(0.0, 0.0); np];
        let (mut e_re, mut e_im) = (vec![0.0; np], vec![0.0; np]);
        let mut acc = vec![Complex64::new(0.0, 0.0); kk];
        for (lc, amp) in factor.amp.chunks_exact(tri).enumerate() {
            for (m, &phi) in phases[lc * np..(lc + 1) * np].iter().enumerate() {
                let (s, c) = phi.sin_cos();
                e[m] = Complex64::new(0.5 * c, 0.5 * s);
                e_re[m] = 0.5 * c;
                e_im[m] = 0.5 * s;
            }
            for j in 0..np {
                let row_a = &amp[j * (j + 1) / 2..j * (j + 1) / 2 + j + 1];
                if kk == 1 {
                    // One sub-frequency: two real dot products.
                    acc[0] = Complex64::new(dot(row_a, &e_re[..=j]), dot(row_a, &e_im[..=j]));
                } else {
                    acc.fill(Complex64::new(0.0, 0.0));
                    let mut r = 0;
                    for (&a, em) in row_a.iter().zip(&e) {
                        acc[r] += em * a;
                        r += 1;
                        if r == kk {
                            r = 0;
                        }
                    }
                }
                let row = &mut spectra[(j / 2) * l..(j / 2 + 1) * l];
                for (r, &c) in acc.iter().enumerate().take((j + 1).min(kk)) {
                    // Fine index k = l K + r + 1: frequency k / (L dt).
                    let k = lc * kk + r + 1;
                    if j % 2 == 0 {
                        row[k] += c;
                        row[l - k] += c.conj();
                    } else {
                        let i = Complex64::i();
                        row[k] += i * c;
                        row[l - k] += i * c.conj();
                    }
                }
            }
        }
        let mut scratch = vec![Complex64::new(0.0, 0.0); self.fft.get_inplace_scratch_len()];
        let mut out = Vec::with_capacity(np);
        for (r, row) in spectra.chunks_exact_mut(l).enumerate() {
            self.fft.process_with_scratch(row, &mut scratch);
            out.push(row[..samples].iter().map(|c| c.re).collect());
            if 2 * r + 1 < np {
                out.push(row[..samples].iter().map(|c| c.im).collect());
            }
        }
        out
    }
}

/// The points as the factorization sees them.
struct PointGeometry<'a> {
    heights: &'a [f64],
    x: &'a [f64],
    means: &'a [f64],
    u_star: f64,
    cutoff: f64,
}

/// The line amplitudes `a_jm(l) = √(2 P_j) L_jm(n_ml)` of one component.
fn factor_component(
    grid: &Grid,
    g: &PointGeometry,
    decay: f64,
    psd: fn(f64, f64, f64, f64) -> f64,
) -> ComponentFactor {
    let np = g.heights.len();
    let kk = grid.offsets;
    let dn = grid.dn();
    let delta = dn / kk as f64;
    let n = grid.n_coarse;
    let tri = np * (np + 1) / 2;
    // Points with the same (height, mean) share one spectrum.
    let mut group = vec![0usize; np];
    let mut reps: Vec<usize> = Vec::new();
    for j in 0..np {
        let found = reps.iter().position(|&r| {
            g.heights[r].to_bits() == g.heights[j].to_bits()
                && g.means[r].to_bits() == g.means[j].to_bits()
        });
        group[j] = match found {
            Some(i) => i,
            None => {
                reps.push(j);
                reps.len() - 1
            }
        };
    }
    // Pair geometry: C Δ / Ū_ij (s), the exponent rate of the coherence.
    let mut rate = vec![0.0; np * np];
    for i in 0..np {
        for j in 0..i {
            let d = ((g.x[i] - g.x[j]).powi(2) + (g.heights[i] - g.heights[j]).powi(2)).sqrt();
            let u = 0.5 * (g.means[i] + g.means[j]);
            rate[i * np + j] = if d == 0.0 {
                0.0
            } else if u <= 0.0 {
                f64::INFINITY
            } else {
                decay * d / u
            };
        }
    }
    // The coherence at the fine frequency k δ is ρ_ij^k with
    // ρ_ij = exp(−C Δ_ij δ / Ū_ij): a running product over k (relative
    // rounding ~ k ε, below 1e-11) instead of N_p²/2 exponentials per line.
    let ratio: Vec<f64> = rate
        .iter()
        .map(|&r| {
            if r.is_infinite() {
                0.0
            } else {
                (-r * delta).exp()
            }
        })
        .collect();
    let mut coherence = ratio.clone();
    let mut factor = vec![0.0; np * np];
    let mut amp = vec![0.0; n * tri];
    let mut power = vec![0.0; reps.len()];
    for lc in 0..n {
        for r in 0..kk {
            // Line of cell lc, sub-frequency r: n = (lc K + r + 1) δ.
            let freq = (lc * kk + r + 1) as f64 * delta;
            // Its cell, centred on the line: [n − Δn/2, n + Δn/2], the
            // first from 0, the last up to the cut-off, so each column's
            // cells tile [0, n_c] and its line sits at the middle of each.
            let lo = if lc == 0 { 0.0 } else { freq - 0.5 * dn };
            let hi = if lc + 1 == n {
                g.cutoff
            } else {
                freq + 0.5 * dn
            };
            for (pw, &rep) in power.iter_mut().zip(&reps) {
                let s_at = |f: f64| psd(f, g.heights[rep], g.means[rep], g.u_star);
                let mid = 0.5 * (lo + hi);
                let integral = (hi - lo) / 6.0 * (s_at(lo) + 4.0 * s_at(mid) + s_at(hi));
                *pw = (2.0 * integral).sqrt();
            }
            // Columns on this sub-frequency: r, r + K, …; the Cholesky
            // factor is needed up to the last of them.
            // The coherence factor at the middle of the line's cell: the
            // line's own frequency, except in the first and last cells,
            // which are not centred on their lines (the first holds ~10 % of
            // the Kaimal variance in [0, Δn/2], and the coherence of far
            // points falls by several per cent across it).
            let edge = lc == 0 || lc + 1 == n;
            let mid = 0.5 * (lo + hi);
            // (K ≤ N_p, so r < N_p.)
            let last = r + kk * ((np - 1 - r) / kk);
            for i in 0..np {
                let row = &mut factor[i * np..i * np + i];
                if edge {
                    for (f, &q) in row.iter_mut().zip(&rate[i * np..i * np + i]) {
                        *f = if q.is_infinite() {
                            0.0
                        } else {
                            (-q * mid).exp()
                        };
                    }
                } else {
                    row.copy_from_slice(&coherence[i * np..i * np + i]);
                }
                factor[i * np + i] = 1.0;
            }
            cholesky_semidefinite(&mut factor, np, last + 1);
            let cell = &mut amp[lc * tri..(lc + 1) * tri];
            for m in (r..np).step_by(kk) {
                for j in m..np {
                    cell[j * (j + 1) / 2 + m] = power[group[j]] * factor[j * np + m];
                }
            }
            for (c, q) in coherence.iter_mut().zip(&ratio) {
                *c *= q;
            }
        }
    }
    ComponentFactor { amp }
}

/// Wind factorizations shared by the samples of a run or sweep: one
/// [`WindSpectrum`] per distinct (parameters, points, grid), built by the
/// first sample that needs it (the others wait for it) and then shared.
/// Plain data owned by the caller, no global state; the values a sample gets
/// do not depend on whether its factorization came from here.
#[derive(Default)]
pub struct WindSpectrumCache {
    #[allow(clippy::type_complexity)]
    entries: std::sync::Mutex<
        Vec<(
            WindParams,
            Vec<WindPoint>,
            Grid,
            std::sync::Arc<std::sync::OnceLock<std::sync::Arc<WindSpectrum>>>,
        )>,
    >,
}

impl std::fmt::Debug for WindSpectrumCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.entries.lock().map(|e| e.len()).unwrap_or(0);
        f.debug_struct("WindSpectrumCache")
            .field("entries", &n)
            .finish()
    }
}

impl WindSpectrumCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// The factorization for a record over `[t_start, t_end]` (s) at
    /// `points`, built on first use. Errors as [`simulate_wind_field`].
    pub fn get(
        &self,
        params: &WindParams,
        points: &[WindPoint],
        t_start: f64,
        t_end: f64,
    ) -> Result<std::sync::Arc<WindSpectrum>, WindError> {
        validate_inputs(params, points, t_start, t_end)?;
        let grid = Grid::for_record(
            params,
            points.len(),
            record_samples(params.dt, t_start, t_end),
        );
        let slot = {
            let mut entries = self
                .entries
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            match entries
                .iter()
                .find(|(p, pts, g, _)| p == params && pts.as_slice() == points && *g == grid)
            {
                Some((_, _, _, slot)) => slot.clone(),
                None => {
                    let slot = std::sync::Arc::new(std::sync::OnceLock::new());
                    entries.push((*params, points.to_vec(), grid, slot.clone()));
                    slot
                }
            }
        };
        Ok(slot
            .get_or_init(|| std::sync::Arc::new(WindSpectrum::build(params, points, grid)))
            .clone())
    }

    /// Number of factorizations held.
    pub fn len(&self) -> usize {
        self.entries.lock().map(|e| e.len()).unwrap_or(0)
    }

    /// True when no factorization is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Simulates the turbulent wind field at `points` over `[t_start, t_end]`
/// (s) by the multi-point spectral representation of Shinozuka and Deodatis
/// with double-indexed frequencies (Deodatis 1996; the paper's §3.2 cites
/// Shinozuka's method).
///
/// For each component (lateral `w` with Kaimal, Eq. 15; vertical `v` with
/// Lumley–Panofsky, Eq. 16; `u*` by Eq. 17; independent of each other, Eq.
/// 14) the one-sided cross-spectral matrix is `S_ij(n) = √(S_i S_j)
/// Coh_ij(n)` with the Davenport coherence over the distance between the
/// points in the (x, y) plane and the pair's mean speed `(Ū_i + Ū_j)/2`.
/// With `L(n)` the lower Cholesky factor of the coherence matrix,
///
/// ```text
/// u_j(t) = Σ_{m=1}^{j} Σ_{l=1}^{N} √(2 P_j(c_ml)) L_jm(n_ml) cos(2π n_ml t + φ_ml),
/// n_ml = (l − 1) Δn + r_m Δn / K,   r_m = ((m − 1) mod K) + 1,
/// ```
///
/// which is Deodatis' `2 Σ Σ |H_jm(ω_ml)| √Δω cos(…)` written for a
/// one-sided spectrum in Hz, with the power `S_j(n_ml) Δn` of a line taken
/// as the integral `P_j(c_ml)` of `S_j` over the line's own cell
/// `c_ml = [n_ml − Δn/2, n_ml + Δn/2]` (Simpson's rule; the first cell of a
/// column starts at 0, the last ends at `cutoff_frequency_hz`). Every line
/// sits at the middle of the power it carries and its coherence factor is
/// evaluated at the line's own frequency, so the simulated spectra and
/// coherences are exact to second order in `Δn`, and each column's cells
/// tile `[0, n_c]`: the variance of every point is `∫₀^{n_c} S_jj dn`.
/// (Placing a cell's power at its left edge instead, with the coherence at
/// the cell centre, read 0.91 of the Kaimal target over 0.01–0.1 Hz and a
/// fitted lateral decay of 10.2 for the 26 sweep points.)
///
/// Grid: the period `T = L dt` is the shortest fast FFT length (2ᵃ3ᵇ)
/// `L ≥` the record's samples that also allows `Δn ≤ max_frequency_step`
/// with one sub-frequency; then as many sub-frequencies `K ≤ N_p` as keep
/// `Δn = K / (L dt) ≤ max_frequency_step`. With `K = N_p` (records of at
/// least `N_p / max_frequency_step`) this is Deodatis' scheme exactly, and
/// over one period the temporal variance of each point is the deterministic
/// `Σ P` (ergodic). A shorter record gets a proportionally shorter period,
/// never shorter than the record: the columns then share the `K`
/// sub-frequencies (column m on `r_m`), which leaves the ensemble
/// cross-spectral matrix unchanged (each column's lines have their own
/// phases) and only gives up the per-period ergodicity that a record
/// shorter than Deodatis' period `N_p / Δn` never sees. For the nightly
/// sweep's 132 s record at 26 points this is a period of 145.8 s (L = 2916)
/// instead of Deodatis' 2624 s (L = 52 488).
///
/// Evaluation: the frequencies are the multiples `k / (L dt)` with
/// `k = (l − 1) K + r_m`, so each point's series is the real part of one
/// inverse FFT of length `L`; two points share one complex FFT (one as the
/// real, one as the imaginary part of a Hermitian pair), so a component
/// costs `⌈N_p / 2⌉` FFTs. The factorization ([`WindSpectrum`]: one
/// Cholesky factorization of `N_p × N_p` per fine frequency, up to the last
/// column that uses it) depends only on the parameters, the points and the
/// grid; [`WindSpectrumCache`] shares it between samples.
///
/// Random phases `φ ~ U(0, 2π)` come from `key.stream(Purpose::Wind)`: the
/// lateral component uses ChaCha stream number [`LATERAL_STREAM`], the
/// vertical [`VERTICAL_STREAM`], so neither shifts the other's draws. In each,
/// one `f64` is drawn per line in the order l outer, m inner:
/// `φ_ml = 2π · random::<f64>()`, `N N_p` draws. Time is measured from
/// `t_start` inside the sum.
///
/// The returned field has `ceil((t_end − t_start)/dt) + 1` samples from
/// `t_start`. Point order matters (it fixes the Cholesky factor and so the
/// sample): keep it fixed for reproducibility.
pub fn simulate_wind_field(
    params: &WindParams,
    points: &[WindPoint],
    t_start: f64,
    t_end: f64,
    key: &SampleKey,
) -> Result<WindField, WindError> {
    WindSpectrum::new(params, points, t_start, t_end)?.simulate(t_start, t_end, key)
}

#[cfg(test)]
mod tests {
    use super::super::psd::{welch, welch_cross};
    use super::*;
    use rustfft::FftPlanner;
    use rustfft::num_complex::Complex64;

    fn deck_points(params: &WindParams, xs: &[f64]) -> Vec<WindPoint> {
        xs.iter()
            .map(|&x| WindPoint {
                x,
                height: params.deck_height,
            })
            .collect()
    }

    /// The wind points of a sweep on the default 32.4 m span: 13 deck
    /// points 2.7 m apart, then 13 at the vehicle height at the same x.
    fn sweep_points(params: &WindParams) -> Vec<WindPoint> {
        let xs: Vec<f64> = (0..13).map(|i| 2.7 * i as f64).collect();
        let mut pts = deck_points(params, &xs);
        pts.extend(xs.iter().map(|&x| WindPoint {
            x,
            height: params.vehicle_height,
        }));
        pts
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-300)
    }

    /// Log-spaced bands `[lo·r^i, lo·r^(i+1)]` up to `hi`.
    fn bands(lo: f64, hi: f64, per_octave: f64) -> Vec<(f64, f64)> {
        let r = 2f64.powf(1.0 / per_octave);
        let mut out = Vec::new();
        let mut a = lo;
        while a < hi * (1.0 - 1e-9) {
            let b = (a * r).min(hi);
            out.push((a, b));
            a = b;
        }
        out
    }

    #[test]
    fn eq15_16_17_against_hand_values() {
        // Ū(10) = 20 m/s, y₀ = 0.01 m, y = 13 m. By hand (double precision):
        // Ū(13) = 20 ln(1300)/ln(1000) = 20.759622348712245 m/s,
        // u* = 0.4 Ū / ln(1300) = 1.1581186184086716 m/s,
        // f(0.1 Hz) = 0.1·13/Ū = 0.062622, S_w = 200 f u*²/(n (1 + 50 f)^{5/3})
        // = 15.79383637717062, S_v = 3.36 f u*²/(n (1 + 10 f^{5/3}))
        // = 2.5684441952923365; at 1 Hz 0.5124846733871589, 0.5054231587591106.
        let u = log_law_mean(13.0, 20.0, 0.01);
        assert!(close(u, 20.759622348712245, 1e-13), "{u}");
        let us = shear_velocity(u, 13.0, 0.01);
        assert!(close(us, 1.1581186184086716, 1e-13), "{us}");
        // Under the log law u* is the same at every height.
        let u15 = log_law_mean(15.5, 20.0, 0.01);
        assert!(close(shear_velocity(u15, 15.5, 0.01), us, 1e-13));
        for (n, sw, sv) in [
            (0.1, 15.79383637717062, 2.5684441952923365),
            (1.0, 0.5124846733871589, 0.5054231587591106),
        ] {
            let a = kaimal_lateral_psd(n, 13.0, u, us);
            let b = lumley_panofsky_vertical_psd(n, 13.0, u, us);
            assert!(close(a, sw, 1e-12), "Kaimal({n}) = {a}");
            assert!(close(b, sv, 1e-12), "Lumley-Panofsky({n}) = {b}");
        }
        // Limits: finite at n = 0 (200 y u*²/Ū and 3.36 y u*²/Ū), and the
        // Kaimal variance ∫ S dn = 6 u*² (checked by quadrature to 10⁵ Hz).
        assert!(close(
            kaimal_lateral_psd(0.0, 13.0, u, us),
            200.0 * 13.0 * us * us / u,
            1e-14
        ));
        let mut var = 0.0;
        let (mut n, mut h) = (0.0, 1e-5);
        while n < 1e5 {
            let a = kaimal_lateral_psd(n, 13.0, u, us);
            let b = kaimal_lateral_psd(n + h, 13.0, u, us);
            var += 0.5 * (a + b) * h;
            n += h;
            h *= 1.001;
        }
        assert!(
            close(var, 6.0 * us * us, 2e-3),
            "{var} vs {}",
            6.0 * us * us
        );
        // Davenport: exp(−10 · 0.2 · 5 / 20) = exp(−0.5).
        assert!(close(
            davenport_coherence(0.2, 5.0, 20.0, 10.0),
            0.6065306597126334,
            1e-15
        ));
        assert_eq!(davenport_coherence(3.0, 0.0, 20.0, 10.0), 1.0);
    }

    #[test]
    fn simulated_mean_follows_the_log_law() {
        let p = WindParams::default();
        let pts = [
            WindPoint {
                x: 0.0,
                height: 13.0,
            },
            WindPoint {
                x: 0.0,
                height: 15.5,
            },
            WindPoint {
                x: 3.0,
                height: 10.0,
            },
        ];
        let f = simulate_wind_field(&p, &pts, 0.0, 10.0, &SampleKey::single(1, 0)).unwrap();
        let ratio = f.mean[1] / f.mean[0];
        let expected = (15.5f64 / 0.01).ln() / (13.0f64 / 0.01).ln();
        assert!((ratio - expected).abs() < 1e-14, "{ratio} vs {expected}");
        assert!((f.mean[2] - 20.0).abs() < 1e-13);
        assert!(close(f.mean[0], 20.759622348712245, 1e-14));
    }

    /// The expectation of the [`welch`] / [`welch_cross`] estimate at bin
    /// `b ≥ 2` (segments of `seg` samples at step `dt`, periodic Hann window
    /// `w`, segment mean removed) for a process with one-sided (cross-)
    /// spectrum `S`: `E[Ŝ_b] = ∫₀^{fs/2} S(n) (|W(n − f_b)|² + |W(n + f_b)|²)
    /// dn / (fs Σw²)`, `W` the window's transform, `f_b = b / (seg dt)`. For
    /// `b ≥ 2` the mean removal drops out (the window's DFT vanishes beyond
    /// bin 1). Comparing estimates with this instead of with `S(f_b)` takes
    /// the estimator's own leakage bias (±2 bins of smoothing, large where
    /// the spectra are steep) out of the comparison, so what is left is the
    /// generator's bias and the sampling error.
    struct WelchKernel {
        /// Oversampling of the frequency grid `n_i = i / (pad seg dt)`.
        pad: usize,
        seg: usize,
        dt: f64,
        /// `|W(ν_i)|² / (fs Σw²)` for `i = 0 … pad seg − 1` (periodic in i).
        w2: Vec<f64>,
    }

    impl WelchKernel {
        const PAD: usize = 8;
        /// Bins of the window kept on each side of `f_b` (Hann leakage
        /// falls as ν⁻⁶: below 1e-10 of the main lobe here).
        const REACH: usize = 64;

        fn new(seg: usize, dt: f64) -> Self {
            let pad = Self::PAD;
            let m = pad * seg;
            let mut buf: Vec<Complex64> = (0..m)
                .map(|i| {
                    let w = if i < seg {
                        (PI * i as f64 / seg as f64).sin().powi(2)
                    } else {
                        0.0
                    };
                    Complex64::new(w, 0.0)
                })
                .collect();
            let sum_w2: f64 = buf.iter().map(|c| c.re * c.re).sum();
            FftPlanner::<f64>::new()
                .plan_fft_forward(m)
                .process(&mut buf);
            let fs = 1.0 / dt;
            let w2 = buf.iter().map(|c| c.norm_sqr() / (fs * sum_w2)).collect();
            Self { pad, seg, dt, w2 }
        }

        /// Frequency of fine-grid index `i`, Hz.
        fn nu(&self, i: usize) -> f64 {
            i as f64 / (self.pad as f64 * self.seg as f64 * self.dt)
        }

        /// `E[Ŝ_b]` for the one-sided density `s` (a function of Hz).
        fn expect(&self, b: usize, s: impl Fn(f64) -> f64) -> f64 {
            assert!(b >= 2);
            let m = self.w2.len();
            let dnu = self.nu(1);
            let c = b * self.pad;
            let r = Self::REACH * self.pad;
            let mut acc = 0.0;
            for i in c.saturating_sub(r)..=c + r {
                let weight = if i == 0 { 0.5 } else { 1.0 };
                acc += weight * s(self.nu(i)) * self.w2[(i + m - c) % m];
            }
            // The mirror image of the negative frequencies.
            for i in 0..=r.saturating_sub(c) {
                let weight = if i == 0 { 0.5 } else { 1.0 };
                acc += weight * s(self.nu(i)) * self.w2[(i + c) % m];
            }
            acc * dnu
        }
    }

    #[test]
    fn welch_kernel_of_white_noise_is_flat() {
        let k = WelchKernel::new(2048, 0.05);
        for b in [2, 3, 10, 500] {
            let e = k.expect(b, |_| 1.0);
            assert!((e - 1.0).abs() < 1e-9, "bin {b}: {e}");
        }
    }

    #[test]
    fn psd_decades_match_the_windowed_targets() {
        // The 26 points of a sweep on the 32.4 m span, 200 samples of the
        // paper's 612 s record. Welch (2048-sample Hann segments, 0.0098 Hz
        // bins) of the 13 deck points; the band sum of the estimate over each
        // decade 0.01–0.1, 0.1–1 and 1–10 Hz against the band sum of the
        // target seen through the same estimator (WelchKernel). Each sample
        // gives one ratio; the spread of the ratios gives the standard error
        // of their mean.
        let p = WindParams::default();
        let pts = sweep_points(&p);
        let deck = 13;
        let (t0, t1) = p.window(12.0);
        let seg = 2048;
        let kernel = WelchKernel::new(seg, p.dt);
        let u = p.mean_at(p.deck_height);
        let us = p.shear_velocity();
        let h = p.deck_height;
        let nc = p.cutoff_frequency_hz;
        let decades = [(0.01, 0.1), (0.1, 1.0), (1.0, 10.0)];
        let df = 1.0 / (seg as f64 * p.dt);
        let bins = |(a, b): (f64, f64)| -> Vec<usize> {
            (2..=seg / 2)
                .filter(|&k| k as f64 * df >= a && (k as f64 * df) < b)
                .collect()
        };
        let targets: Vec<[f64; 2]> = decades
            .iter()
            .map(|&d| {
                let mut t = [0.0; 2];
                for k in bins(d) {
                    t[0] += kernel.expect(k, |n| {
                        if n <= nc {
                            kaimal_lateral_psd(n, h, u, us)
                        } else {
                            0.0
                        }
                    });
                    t[1] += kernel.expect(k, |n| {
                        if n <= nc {
                            lumley_panofsky_vertical_psd(n, h, u, us)
                        } else {
                            0.0
                        }
                    });
                }
                t
            })
            .collect();
        let samples = 200;
        // ratios[decade][component] per sample.
        let mut ratios = vec![[Vec::new(), Vec::new()]; decades.len()];
        let spectrum = WindSpectrum::new(&p, &pts, t0, t1).unwrap();
        for s in 0..samples {
            let f = spectrum
                .simulate(t0, t1, &SampleKey::single(21, s))
                .unwrap();
            let mut acc = [vec![0.0; seg / 2 + 1], vec![0.0; seg / 2 + 1]];
            for j in 0..deck {
                for (c, series) in [&f.lateral[j], &f.vertical[j]].into_iter().enumerate() {
                    let w = welch(series, 1.0 / p.dt, seg).unwrap();
                    for (a, d) in acc[c].iter_mut().zip(&w.density) {
                        *a += d / deck as f64;
                    }
                }
            }
            for (d, &band) in decades.iter().enumerate() {
                for c in 0..2 {
                    let est: f64 = bins(band).iter().map(|&k| acc[c][k]).sum();
                    ratios[d][c].push(est / targets[d][c]);
                }
            }
        }
        for (d, &(a, b)) in decades.iter().enumerate() {
            for (c, name) in ["lateral (Kaimal)", "vertical (Lumley-Panofsky)"]
                .into_iter()
                .enumerate()
            {
                let r = &ratios[d][c];
                let n = r.len() as f64;
                let mean = r.iter().sum::<f64>() / n;
                let se = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
                println!("{name} {a}-{b} Hz: estimate / target = {mean:.4} ± {se:.4}");
                // Measured (200 samples): lowest decade 1.010 ± 0.006
                // (lateral), 0.992 ± 0.005 (vertical); 0.1–1 Hz
                // 1.003 ± 0.002, 1.000 ± 0.001; 1–10 Hz 0.9993 ± 0.0003,
                // 0.9997 ± 0.0002. With each cell's power at its left edge
                // the lateral read 0.911 ± 0.009, 0.978 ± 0.004 and
                // 0.9982 ± 0.0003 (vertical 0.985, 0.989, 0.9985).
                let tol = [0.03, 0.01, 0.0015][d];
                assert!(
                    (mean - 1.0).abs() < tol,
                    "{name} {a}-{b} Hz: {mean} ± {se} (tolerance {tol})"
                );
            }
        }
    }

    /// Least-squares fit of the Davenport decay constant to co-coherence
    /// estimates `est[(pair, bin)]` (pairs at separations `dx`, all at the
    /// deck height): the model is the target co-spectrum
    /// `S(n) exp(−C n Δ / Ū)` seen through the estimator over the target
    /// auto-spectrum seen through it, minimised over C by golden section.
    fn fit_decay(
        kernel: &WelchKernel,
        psd: &dyn Fn(f64) -> f64,
        u: f64,
        fits: &[(f64, Vec<(usize, f64)>)],
    ) -> f64 {
        let auto: Vec<Vec<f64>> = fits
            .iter()
            .map(|(_, bins)| bins.iter().map(|&(k, _)| kernel.expect(k, psd)).collect())
            .collect();
        let cost = |c: f64| -> f64 {
            let mut sum = 0.0;
            for ((dx, bins), auto) in fits.iter().zip(&auto) {
                for (&(k, est), a) in bins.iter().zip(auto) {
                    let co = kernel.expect(k, |n| psd(n) * (-c * n * dx / u).exp());
                    sum += (est - co / a).powi(2);
                }
            }
            sum
        };
        let (mut lo, mut hi) = (1.0, 40.0);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        while hi - lo > 1e-4 {
            let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if cost(a) < cost(b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn fitted_coherence_decay_matches_davenport() {
        // The 26 points of a sweep; every pair of the 13 deck points, pooled
        // by separation (2.7 k m, k = 1…12); 192 samples of 612 s in 16
        // groups of 12. Per group, the Welch cross- and auto-spectra (2048-sample
        // segments) summed over its samples and pairs give the co-coherence
        // at each bin where the target is above 0.1 (from 0.0195 Hz); the
        // decay constant is fitted to all separations at once (fit_decay).
        // The spread of the 16 group fits gives the standard error of their
        // mean.
        let p = WindParams::default();
        let pts = sweep_points(&p);
        let deck = 13;
        let (t0, t1) = p.window(12.0);
        let seg = 2048;
        let kernel = WelchKernel::new(seg, p.dt);
        let u = p.mean_at(p.deck_height);
        let us = p.shear_velocity();
        let h = p.deck_height;
        let df = 1.0 / (seg as f64 * p.dt);
        let (groups, per_group) = (16, 12);
        let spectrum = WindSpectrum::new(&p, &pts, t0, t1).unwrap();
        for comp in 0..2 {
            let (decay, psd): (f64, Box<dyn Fn(f64) -> f64>) = if comp == 0 {
                (
                    p.coherence_decay_lateral,
                    Box::new(move |n| kaimal_lateral_psd(n, h, u, us)),
                )
            } else {
                (
                    p.coherence_decay_vertical,
                    Box::new(move |n| lumley_panofsky_vertical_psd(n, h, u, us)),
                )
            };
            let mut fitted = Vec::new();
            for g in 0..groups {
                // Cross- and auto-spectra summed over the group's samples and
                // over all deck pairs at the same separation 2.7 k m.
                let nf = seg / 2 + 1;
                let mut sums = vec![(vec![0.0; nf], vec![0.0; nf], vec![0.0; nf]); deck];
                for s in 0..per_group {
                    let key = SampleKey::single(31, (g * per_group + s) as u64);
                    let f = spectrum.simulate(t0, t1, &key).unwrap();
                    let series = if comp == 0 { &f.lateral } else { &f.vertical };
                    for i in 0..deck {
                        for j in i + 1..deck {
                            let c = welch_cross(&series[i], &series[j], 1.0 / p.dt, seg).unwrap();
                            let (sxx, syy, sxy) = &mut sums[j - i];
                            for k in 0..nf {
                                sxx[k] += c.sxx[k];
                                syy[k] += c.syy[k];
                                sxy[k] += c.sxy[k].re;
                            }
                        }
                    }
                }
                let fits: Vec<(f64, Vec<(usize, f64)>)> = (1..deck)
                    .map(|sep| {
                        let dx = pts[sep].x - pts[0].x;
                        let (sxx, syy, sxy) = &sums[sep];
                        let bins = (2..nf)
                            .filter(|&k| davenport_coherence(k as f64 * df, dx, u, decay) > 0.1)
                            .map(|k| (k, sxy[k] / (sxx[k] * syy[k]).sqrt()))
                            .collect();
                        (dx, bins)
                    })
                    .collect();
                fitted.push(fit_decay(&kernel, psd.as_ref(), u, &fits));
            }
            let n = fitted.len() as f64;
            let mean = fitted.iter().sum::<f64>() / n;
            let se =
                (fitted.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
            println!(
                "{}: fitted decay {mean:.3} ± {se:.3} (target {decay}); groups {fitted:.2?}",
                if comp == 0 { "lateral" } else { "vertical" }
            );
            // Measured 9.986 ± 0.025 and 7.991 ± 0.020: a 1 % tolerance,
            // about 4 standard errors; with each cell's power at its left
            // edge and the coherence at the cell centre the fits read
            // 10.22 ± 0.08 and 8.16 ± 0.05 (48 samples).
            assert!(
                (mean / decay - 1.0).abs() < 0.01,
                "fitted decay {mean} ± {se} vs {decay}"
            );
        }
    }

    #[test]
    fn psd_of_each_component_matches_its_target() {
        // 8 deck points 20 m apart, 40 samples of t = −600 … 12 s at dt = 0.05 s.
        // Welch (Hann, 2048-sample segments = 102.4 s, bins of 0.0098 Hz,
        // 50 % overlap) of every point and sample, averaged; in octave bands
        // from 0.02 to 5 Hz the mean estimated density is compared with the
        // mean target density at the same bin frequencies. Octave bands:
        // each point's spectrum is carried by lines Δn ≈ 0.01 Hz apart (its
        // own m lines, interleaved with weaker ones), so a band must span
        // ≥ 2 Δn to hold its share of lines; the lowest octave spans 0.02 Hz.
        let p = WindParams::default();
        let xs: Vec<f64> = (0..8).map(|i| 20.0 * i as f64).collect();
        let pts = deck_points(&p, &xs);
        let (t0, t1) = p.window(12.0);
        let seg = 2048;
        let mut acc_w: Vec<f64> = Vec::new();
        let mut acc_v: Vec<f64> = Vec::new();
        let mut freq = Vec::new();
        let samples = 40;
        for s in 0..samples {
            let f = simulate_wind_field(&p, &pts, t0, t1, &SampleKey::single(7, s)).unwrap();
            for j in 0..pts.len() {
                let sw = welch(&f.lateral[j], 1.0 / p.dt, seg).unwrap();
                let sv = welch(&f.vertical[j], 1.0 / p.dt, seg).unwrap();
                if acc_w.is_empty() {
                    acc_w = vec![0.0; sw.density.len()];
                    acc_v = vec![0.0; sw.density.len()];
                    freq = sw.frequency.clone();
                }
                for k in 0..acc_w.len() {
                    acc_w[k] += sw.density[k];
                    acc_v[k] += sv.density[k];
                }
            }
        }
        let count = (samples as usize * pts.len()) as f64;
        let u = p.mean_at(p.deck_height);
        let us = p.shear_velocity();
        let mut worst: f64 = 0.0;
        for (name, acc, target) in [
            (
                "lateral (Kaimal)",
                &acc_w,
                kaimal_lateral_psd as fn(f64, f64, f64, f64) -> f64,
            ),
            (
                "vertical (Lumley-Panofsky)",
                &acc_v,
                lumley_panofsky_vertical_psd as fn(f64, f64, f64, f64) -> f64,
            ),
        ] {
            for (a, b) in bands(0.02, 5.0, 1.0) {
                let idx: Vec<usize> = (0..freq.len())
                    .filter(|&k| freq[k] >= a && freq[k] < b)
                    .collect();
                assert!(!idx.is_empty());
                let est: f64 = idx.iter().map(|&k| acc[k] / count).sum::<f64>();
                let tgt: f64 = idx
                    .iter()
                    .map(|&k| target(freq[k], p.deck_height, u, us))
                    .sum::<f64>();
                let err = est / tgt - 1.0;
                println!(
                    "{name}: band {a:.4}-{b:.4} Hz ({} bins): error {:+.2} %",
                    idx.len(),
                    100.0 * err
                );
                worst = worst.max(err.abs());
                assert!(err.abs() < 0.10, "{name} band {a}-{b} Hz: error {err}");
            }
        }
        println!("worst band error {:.2} %", 100.0 * worst);
    }

    /// Exact ∫₀^{n_c} S_w dn of the Kaimal spectrum: 6 u*² (1 − (1 + 50 f_c)^{−2/3}).
    fn kaimal_band_variance(p: &WindParams, nc: f64) -> f64 {
        let u = p.mean_at(p.deck_height);
        let us = p.shear_velocity();
        let fc = nc * p.deck_height / u;
        6.0 * us * us * (1.0 - (1.0 + 50.0 * fc).powf(-2.0 / 3.0))
    }

    /// ∫₀^{n_c} S_v dn by the trapezoidal rule on a geometric grid.
    fn lp_band_variance(p: &WindParams, nc: f64) -> f64 {
        let u = p.mean_at(p.deck_height);
        let us = p.shear_velocity();
        let n_steps = 200_000;
        let h = nc / n_steps as f64;
        (0..n_steps)
            .map(|i| {
                let a = lumley_panofsky_vertical_psd(i as f64 * h, p.deck_height, u, us);
                let b = lumley_panofsky_vertical_psd((i + 1) as f64 * h, p.deck_height, u, us);
                0.5 * (a + b) * h
            })
            .sum()
    }

    #[test]
    fn variance_equals_the_integral_of_the_target() {
        let p = WindParams::default();
        let xs: Vec<f64> = (0..8).map(|i| 5.0 * i as f64).collect();
        let pts = deck_points(&p, &xs);
        let var_w = kaimal_band_variance(&p, p.cutoff_frequency_hz);
        let var_v = lp_band_variance(&p, p.cutoff_frequency_hz);
        let variance = |x: &[f64]| {
            let m = x.iter().sum::<f64>() / x.len() as f64;
            x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / x.len() as f64
        };
        // (a) Ergodicity: a record of Deodatis' full period (8 points need
        // L ≥ 8 / (Δn_max dt) = 16 000 samples: L = 2¹⁴, K = 8 = N_p
        // sub-frequencies) has the temporal variance of every point equal to
        // the deterministic sum of its line powers, whatever the phases.
        let n_full = 16384;
        let full = n_full as f64 * p.dt;
        let mut worst_a: f64 = 0.0;
        for s in 0..2 {
            let f = simulate_wind_field(
                &p,
                &pts,
                0.0,
                (n_full - 1) as f64 * p.dt,
                &SampleKey::single(3, s),
            )
            .unwrap();
            assert_eq!(f.len(), n_full);
            assert_eq!(f.period, full);
            for j in 0..pts.len() {
                let ew = variance(&f.lateral[j]) / var_w - 1.0;
                let ev = variance(&f.vertical[j]) / var_v - 1.0;
                worst_a = worst_a.max(ew.abs()).max(ev.abs());
                // Measured worst 0.2 % (second order in Δn: the coherence
                // factor is sampled line by line).
                assert!(ew.abs() < 0.01 && ev.abs() < 0.01, "point {j}: {ew} {ev}");
            }
        }
        println!(
            "full period {full} s: worst variance error {:.3} %",
            100.0 * worst_a
        );
        // (b) Ensemble: the mean over 20 samples of the 612 s record variance.
        let (t0, t1) = p.window(12.0);
        let (mut sw, mut sv) = (0.0, 0.0);
        let samples = 20;
        for s in 0..samples {
            let f = simulate_wind_field(&p, &pts, t0, t1, &SampleKey::single(11, s)).unwrap();
            for j in 0..pts.len() {
                sw += variance(&f.lateral[j]);
                sv += variance(&f.vertical[j]);
            }
        }
        let c = (samples as usize * pts.len()) as f64;
        let (ew, ev) = (sw / c / var_w - 1.0, sv / c / var_v - 1.0);
        println!(
            "612 s records: variance error lateral {:+.2} % (target {var_w:.4} m²/s²), vertical {:+.2} % (target {var_v:.4})",
            100.0 * ew,
            100.0 * ev
        );
        assert!(ew.abs() < 0.05, "lateral variance error {ew}");
        assert!(ev.abs() < 0.05, "vertical variance error {ev}");
    }

    #[test]
    fn co_coherence_matches_davenport() {
        // Points at x = 0, 5 and 20 m; 40 samples of 612 s; cross spectra by
        // Welch (1024-sample segments, 51.2 s, bins of 0.0195 Hz ≥ Δn) summed
        // over the samples; the co-coherence Re S_xy / √(S_xx S_yy) averaged
        // in log bands (third octaves) over 0.05–1 Hz against the band mean of
        // exp(−C n Δx / Ū).
        let p = WindParams::default();
        let pts = deck_points(&p, &[0.0, 5.0, 20.0]);
        let (t0, t1) = p.window(12.0);
        let u = p.mean_at(p.deck_height);
        let seg = 1024;
        let mut worst: f64 = 0.0;
        for comp in 0..2 {
            for (other, dx) in [(1usize, 5.0), (2usize, 20.0)] {
                let mut sxx: Vec<f64> = Vec::new();
                let mut syy: Vec<f64> = Vec::new();
                let mut sxy: Vec<f64> = Vec::new();
                let mut freq = Vec::new();
                for s in 0..40 {
                    let f =
                        simulate_wind_field(&p, &pts, t0, t1, &SampleKey::single(5, s)).unwrap();
                    let (a, b) = if comp == 0 {
                        (&f.lateral[0], &f.lateral[other])
                    } else {
                        (&f.vertical[0], &f.vertical[other])
                    };
                    let c = welch_cross(a, b, 1.0 / p.dt, seg).unwrap();
                    if sxx.is_empty() {
                        sxx = vec![0.0; c.sxx.len()];
                        syy = vec![0.0; c.sxx.len()];
                        sxy = vec![0.0; c.sxx.len()];
                        freq = c.frequency.clone();
                    }
                    for k in 0..sxx.len() {
                        sxx[k] += c.sxx[k];
                        syy[k] += c.syy[k];
                        sxy[k] += c.sxy[k].re;
                    }
                }
                let decay = if comp == 0 {
                    p.coherence_decay_lateral
                } else {
                    p.coherence_decay_vertical
                };
                for (a, b) in bands(0.05, 1.0, 3.0) {
                    let idx: Vec<usize> = (0..freq.len())
                        .filter(|&k| freq[k] >= a && freq[k] < b)
                        .collect();
                    let est = idx
                        .iter()
                        .map(|&k| sxy[k] / (sxx[k] * syy[k]).sqrt())
                        .sum::<f64>()
                        / idx.len() as f64;
                    let model = idx
                        .iter()
                        .map(|&k| davenport_coherence(freq[k], dx, u, decay))
                        .sum::<f64>()
                        / idx.len() as f64;
                    let d = est - model;
                    println!(
                        "{} dx = {dx} m, {a:.3}-{b:.3} Hz: co-coherence {est:.3} vs Davenport {model:.3} ({d:+.3})",
                        if comp == 0 { "lateral" } else { "vertical" }
                    );
                    worst = worst.max(d.abs());
                    assert!(
                        d.abs() < 0.05,
                        "comp {comp} dx {dx} band {a}-{b}: {est} vs {model}"
                    );
                }
            }
        }
        println!("worst co-coherence difference {worst:.3}");
    }

    #[test]
    fn cached_factorization_gives_the_same_bits() {
        // The sweep path (one factorization shared through the cache) and
        // the from-scratch path give bit-identical samples; windows on the
        // same grid share one entry, another grid gets its own.
        let p = WindParams::default();
        let pts = sweep_points(&p);
        let cache = WindSpectrumCache::new();
        let bits = |f: &WindField| -> Vec<u64> {
            f.lateral
                .iter()
                .chain(&f.vertical)
                .flatten()
                .map(|x| x.to_bits())
                .collect()
        };
        for (s, t_end) in [(0u64, 12.0), (1, 12.0), (2, 11.0)] {
            let key = SampleKey::single(4, s);
            let fresh = simulate_wind_field(&p, &pts, -120.0, t_end, &key).unwrap();
            let spectrum = cache.get(&p, &pts, -120.0, t_end).unwrap();
            assert!(spectrum.fits(&p, &pts, -120.0, t_end));
            let cached = spectrum.simulate(-120.0, t_end, &key).unwrap();
            assert_eq!(bits(&fresh), bits(&cached));
            assert_eq!(fresh.len(), cached.len());
        }
        // 2641 and 2621 samples: both on L = 2916 = 2²·3⁶, one entry.
        assert_eq!(cache.len(), 1);
        let spectrum = cache.get(&p, &pts, -600.0, 12.0).unwrap();
        assert_eq!(cache.len(), 2);
        assert!(!spectrum.fits(&p, &pts, -120.0, 12.0));
        // A window on another grid is still simulated right.
        let key = SampleKey::single(4, 0);
        let other = spectrum.simulate(-120.0, 12.0, &key).unwrap();
        let fresh = simulate_wind_field(&p, &pts, -120.0, 12.0, &key).unwrap();
        assert_eq!(bits(&other), bits(&fresh));
        // The period is as long as the record needs, never shorter.
        assert!(fresh.period >= 132.0 && fresh.period < 1.4 * 132.0);
    }

    #[test]
    fn reproducible_and_independent_streams() {
        let p = WindParams::default();
        let pts = deck_points(&p, &[0.0, 5.0, 10.0, 20.0]);
        let key = SampleKey {
            base_seed: 9,
            cell: 2,
            sample: 4,
        };
        let bits = |f: &WindField| -> Vec<u64> {
            f.lateral
                .iter()
                .chain(&f.vertical)
                .flatten()
                .map(|x| x.to_bits())
                .collect()
        };
        let a = simulate_wind_field(&p, &pts, -600.0, 12.0, &key).unwrap();
        let b = simulate_wind_field(&p, &pts, -600.0, 12.0, &key).unwrap();
        assert_eq!(bits(&a), bits(&b));
        // Changing the lateral decay changes only the lateral component; the
        // vertical one (its own ChaCha stream) is bit-identical, and vice versa.
        let q = WindParams {
            coherence_decay_lateral: 14.0,
            ..p
        };
        let c = simulate_wind_field(&q, &pts, -600.0, 12.0, &key).unwrap();
        assert_eq!(a.vertical, c.vertical);
        assert_ne!(a.lateral, c.lateral);
        let q = WindParams {
            coherence_decay_vertical: 3.0,
            ..p
        };
        let c = simulate_wind_field(&q, &pts, -600.0, 12.0, &key).unwrap();
        assert_eq!(a.lateral, c.lateral);
        assert_ne!(a.vertical, c.vertical);
        // A different sample key gives an uncorrelated field: correlation of
        // the first differences over 12 240 steps at the 4 points (nearly
        // independent at the high frequencies that dominate differences):
        // measured standard deviation of r ≈ 0.019 per point, ≈ 0.01 for
        // the 4 points together; |r| < 0.05 is a 5σ bound.
        let d =
            simulate_wind_field(&p, &pts, -600.0, 12.0, &SampleKey { sample: 5, ..key }).unwrap();
        let diffs = |series: &[Vec<f64>]| -> Vec<f64> {
            series
                .iter()
                .flat_map(|x| x.windows(2).map(|w| w[1] - w[0]))
                .collect()
        };
        let corr = |x: &[f64], y: &[f64]| {
            let sxy: f64 = x.iter().zip(y).map(|(a, b)| a * b).sum();
            let sxx: f64 = x.iter().map(|a| a * a).sum();
            let syy: f64 = y.iter().map(|a| a * a).sum();
            sxy / (sxx * syy).sqrt()
        };
        let rw = corr(&diffs(&a.lateral), &diffs(&d.lateral));
        let rv = corr(&diffs(&a.vertical), &diffs(&d.vertical));
        assert!(rw.abs() < 0.05 && rv.abs() < 0.05, "{rw} {rv}");
        // Lateral and vertical of the same sample are independent too.
        let r = corr(&diffs(&a.lateral), &diffs(&a.vertical));
        assert!(r.abs() < 0.05, "{r}");
        println!("correlations: lateral {rw:+.4}, vertical {rv:+.4}, lateral-vertical {r:+.4}");
    }

    #[test]
    fn bad_input_names_key_and_value() {
        let p = WindParams::default();
        let pts = deck_points(&p, &[0.0]);
        let k = SampleKey::single(1, 0);
        let cases: Vec<(WindParams, &str, &str)> = vec![
            (
                WindParams {
                    mean_speed: -1.0,
                    ..p
                },
                "mean_speed",
                "-1",
            ),
            (
                WindParams {
                    roughness_length: 10.0,
                    ..p
                },
                "roughness_length",
                "10",
            ),
            (
                WindParams {
                    roughness_length: 6.0,
                    deck_height: 5.0,
                    ..p
                },
                "roughness_length",
                "deck height 5",
            ),
            (
                WindParams {
                    roughness_length: 0.0,
                    ..p
                },
                "roughness_length",
                "0",
            ),
            (WindParams { dt: 0.0, ..p }, "`dt`", "0"),
            (WindParams { dt: -0.1, ..p }, "`dt`", "-0.1"),
            (
                WindParams {
                    cutoff_frequency_hz: 11.0,
                    ..p
                },
                "cutoff_frequency_hz",
                "Nyquist",
            ),
            (
                WindParams {
                    air_density: f64::NAN,
                    ..p
                },
                "air_density",
                "NaN",
            ),
            (
                WindParams {
                    truss_solidity_ratio: 1.5,
                    ..p
                },
                "truss_solidity_ratio",
                "1.5",
            ),
        ];
        for (q, key, text) in cases {
            let e = simulate_wind_field(&q, &pts, 0.0, 1.0, &k).unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains(key) && msg.contains(text), "{msg}");
        }
        let e = simulate_wind_field(
            &p,
            &[WindPoint {
                x: 0.0,
                height: 0.005,
            }],
            0.0,
            1.0,
            &k,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("height") && e.contains("0.005"), "{e}");
        let e = simulate_wind_field(&p, &pts, 2.0, 1.0, &k)
            .unwrap_err()
            .to_string();
        assert!(e.contains("t_start = 2"), "{e}");
        assert_eq!(
            simulate_wind_field(&p, &[], 0.0, 1.0, &k).unwrap_err(),
            WindError::NoPoints
        );
        // The cutoff exactly at Nyquist is allowed; a still wind gives zeros.
        let q = WindParams {
            mean_speed: 0.0,
            ..p
        };
        let f = simulate_wind_field(&q, &pts, 0.0, 5.0, &k).unwrap();
        assert!(f.lateral[0].iter().chain(&f.vertical[0]).all(|&x| x == 0.0));
        assert_eq!(f.mean[0], 0.0);
    }

    #[test]
    fn field_interpolates_in_time_and_covers_the_window() {
        let p = WindParams::default();
        let pts = deck_points(&p, &[0.0, 10.0]);
        let f = simulate_wind_field(&p, &pts, -600.0, 12.0, &SampleKey::single(2, 0)).unwrap();
        assert_eq!(f.len(), 12241);
        assert!((f.t_end() - 12.0).abs() < 1e-9);
        assert!(f.period >= 612.0);
        let (w, v) = f.at(1, -600.0 + 10.02);
        let (i, a) = (200, 0.4);
        let ew = f.lateral[1][i] + a * (f.lateral[1][i + 1] - f.lateral[1][i]);
        let ev = f.vertical[1][i] + a * (f.vertical[1][i + 1] - f.vertical[1][i]);
        assert!((w - ew).abs() < 1e-9 && (v - ev).abs() < 1e-9);
        assert_eq!(f.at(0, 1e9).0, *f.lateral[0].last().unwrap());
        assert_eq!(f.at(0, -1e9).1, f.vertical[0][0]);
    }

    #[test]
    fn buffeting_forces_against_hand_values() {
        let p = WindParams::default();
        // ½ ρ C_D (1 + η) A (Ū + w)² = 0.6125 · 1.8 · 1.7 · 1.2 · 22² = 1088.5644 N/m;
        // lift ½ρ [B C_L0 (Ū + w)² + (B C_L' + C_D (1 + η) A) Ū v]
        // = 0.6125 (8 · 0.1 · 484 + (8 + 3.672) · 20 · 1) = 380.142 N/m.
        let (fz, fy) = bridge_buffeting_per_length(&p, 20.0, 2.0, 1.0, 1.2, 8.0);
        assert!(close(fz, 1088.5644, 1e-12), "{fz}");
        assert!(close(fy, 380.142, 1e-12), "{fy}");
        // A gust reversing the flow reverses the drag.
        let (fz, _) = bridge_buffeting_per_length(&p, 1.0, -3.0, 0.0, 1.0, 8.0);
        assert!(fz < 0.0);
        assert!((leeward_shielding_factor(0.3) - 0.7).abs() < 1e-15);

        // 40 ft container on the carrier: A_side = 12.19 · 2.59, A_front =
        // 2.44 · 2.59, length 12.19 m; Ū = 20, w = 0, v = 0.5, V = 10 m/s.
        // U_R² = 500, β = atan(2) = 63.43° > 50° ⇒ C_s = 1.2:
        // F_s = 0.6125 · 500 · 1.2 · 31.5721 = 11602.74675 N;
        // A_plan = 29.7436 m², F_L = 0.6125 · 29.7436 (0.6 · 500 + √500 · 0.5)
        // = 5669.069428955162 N; F_x = 0.6125 · 0.8 · √500 · 10 · 6.3196
        // = 692.4217043397759 N; M_x = 2.5 F_s.
        let (side, front, len) = (12.19 * 2.59, 2.44 * 2.59, 12.19);
        let l = vehicle_wind_force(&p, 20.0, 0.0, 0.5, 10.0, side, front, len);
        assert!(close(l.side_force, 11602.746749999998, 1e-12), "{l:?}");
        assert!(close(l.lift_force, 5669.069428955162, 1e-12), "{l:?}");
        assert!(close(l.drag_force, 692.4217043397759, 1e-12), "{l:?}");
        assert!(close(l.roll_moment, 2.5 * l.side_force, 1e-12));
        assert!(close(l.yaw.to_degrees(), 63.43494882292201, 1e-12));
        // Small yaw: the linear part of C_s(β); parked: β = 90°, no drag.
        let l = vehicle_wind_force(&p, 2.0, 0.0, 0.0, 20.0, side, front, len);
        let beta = (2.0f64 / 20.0).atan();
        let cs = 1.2 * beta / 50f64.to_radians();
        assert!(close(l.side_force, 0.6125 * 404.0 * cs * side, 1e-12));
        let l = vehicle_wind_force(&p, 20.0, 0.0, 0.0, 0.0, side, front, len);
        assert!(close(l.yaw, std::f64::consts::FRAC_PI_2, 1e-15));
        assert_eq!(l.drag_force, 0.0);
        assert!(close(l.side_force, 0.6125 * 400.0 * 1.2 * side, 1e-12));
    }
}
