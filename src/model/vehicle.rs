//! Vehicle substructure parameters (docs/DESIGN.md §3.2).

use serde::{Deserialize, Serialize};

use crate::error::Refusal;

/// The default container vehicle: a car body carrying one loaded 40 ft ISO
/// container (one rigid body), two bogies with primary and secondary
/// suspensions in x, y and z, four wheelsets. Stiffnesses and dampers are
/// per wheel (primary) and per bogie side (secondary). Defaults in brackets;
/// the paper gives none, so they follow docs/DESIGN.md §3.2 and usual freight-bogie
/// values (see the README for the reasoning).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContainerVehicleParams {
    /// Car body mass (kg) [12000].
    pub car_body_mass: f64,
    /// Container mass, loaded (kg) [30500, the 40 ft ISO maximum gross].
    pub container_mass: f64,
    /// Roll inertia of body + container about its centre of mass (kg·m²)
    /// [6.7e4].
    pub body_roll_inertia: f64,
    /// Pitch inertia of body + container (kg·m²) [5.9e5].
    pub body_pitch_inertia: f64,
    /// Yaw inertia of body + container (kg·m²) [5.7e5].
    pub body_yaw_inertia: f64,
    /// Bogie frame mass (kg) [3000].
    pub bogie_mass: f64,
    /// Bogie roll inertia (kg·m²) [1500].
    pub bogie_roll_inertia: f64,
    /// Bogie pitch inertia (kg·m²) [1500].
    pub bogie_pitch_inertia: f64,
    /// Bogie yaw inertia (kg·m²) [2000].
    pub bogie_yaw_inertia: f64,
    /// Wheelset mass (kg) [1500].
    pub wheelset_mass: f64,
    /// Wheelset roll inertia (kg·m²) [800].
    pub wheelset_roll_inertia: f64,
    /// Half distance between bogie centres (m) [4.0].
    pub half_bogie_distance: f64,
    /// Half bogie wheelbase (m) [1.0].
    pub half_wheelbase: f64,
    /// Half lateral distance between primary springs (m) [1.0].
    pub half_primary_spacing: f64,
    /// Half lateral distance between secondary springs (m) [1.0].
    pub half_secondary_spacing: f64,
    /// Height of the body + container centre of mass above the rail (m)
    /// [2.2].
    pub body_cg_height: f64,
    /// Height of the secondary suspension above the rail (m) [0.9].
    pub secondary_height: f64,
    /// Height of the bogie centre of mass above the rail (m) [0.6].
    pub bogie_cg_height: f64,
    /// Wheel rolling radius r₀ (m) [0.42].
    pub wheel_radius: f64,
    /// Effective conicity λ [0.05].
    pub conicity: f64,
    /// Distance between the two contact points of a wheelset (m) [1.493].
    pub contact_point_distance: f64,
    /// Primary stiffness per wheel, x (N/m) [1.0e7].
    pub primary_kx: f64,
    /// Primary stiffness per wheel, y vertical (N/m) [2.0e6].
    pub primary_ky: f64,
    /// Primary stiffness per wheel, z lateral (N/m) [5.0e6].
    pub primary_kz: f64,
    /// Primary damping per wheel, x (N·s/m) [1.0e4].
    pub primary_cx: f64,
    /// Primary damping per wheel, y (N·s/m) [2.0e4].
    pub primary_cy: f64,
    /// Primary damping per wheel, z (N·s/m) [1.0e4].
    pub primary_cz: f64,
    /// Secondary stiffness per bogie side, x (N/m) [5.0e5].
    pub secondary_kx: f64,
    /// Secondary stiffness per bogie side, y (N/m) [1.2e6].
    pub secondary_ky: f64,
    /// Secondary stiffness per bogie side, z (N/m) [4.0e5].
    pub secondary_kz: f64,
    /// Secondary damping per bogie side, x (N·s/m) [2.0e4].
    pub secondary_cx: f64,
    /// Secondary damping per bogie side, y (N·s/m) [4.0e4].
    pub secondary_cy: f64,
    /// Secondary damping per bogie side, z (N·s/m) [3.0e4].
    pub secondary_cz: f64,
    /// Side area exposed to cross wind: container plus car body (m²)
    /// [44.6 = 12.19 × 2.59 + 13 × 1.0].
    pub side_area: f64,
    /// Frontal area (m²) [8.8 = 2.44 × 2.59 + 2.5 × 1.0].
    pub frontal_area: f64,
    /// Height of the wind's centre of pressure above the rail (m) [2.6].
    pub wind_pressure_height: f64,
}

impl Default for ContainerVehicleParams {
    fn default() -> Self {
        Self {
            car_body_mass: 12_000.0,
            container_mass: 30_500.0,
            body_roll_inertia: 6.7e4,
            body_pitch_inertia: 5.9e5,
            body_yaw_inertia: 5.7e5,
            bogie_mass: 3000.0,
            bogie_roll_inertia: 1500.0,
            bogie_pitch_inertia: 1500.0,
            bogie_yaw_inertia: 2000.0,
            wheelset_mass: 1500.0,
            wheelset_roll_inertia: 800.0,
            half_bogie_distance: 4.0,
            half_wheelbase: 1.0,
            half_primary_spacing: 1.0,
            half_secondary_spacing: 1.0,
            body_cg_height: 2.2,
            secondary_height: 0.9,
            bogie_cg_height: 0.6,
            wheel_radius: 0.42,
            conicity: 0.05,
            contact_point_distance: 1.493,
            primary_kx: 1.0e7,
            primary_ky: 2.0e6,
            primary_kz: 5.0e6,
            primary_cx: 1.0e4,
            primary_cy: 2.0e4,
            primary_cz: 1.0e4,
            secondary_kx: 5.0e5,
            secondary_ky: 1.2e6,
            secondary_kz: 4.0e5,
            secondary_cx: 2.0e4,
            secondary_cy: 4.0e4,
            secondary_cz: 3.0e4,
            side_area: 44.6,
            frontal_area: 8.8,
            wind_pressure_height: 2.6,
        }
    }
}

impl ContainerVehicleParams {
    /// Total mass (kg): body, container, two bogies, four wheelsets.
    pub fn total_mass(&self) -> f64 {
        self.car_body_mass + self.container_mass + 2.0 * self.bogie_mass + 4.0 * self.wheelset_mass
    }

    /// Axle positions relative to the vehicle centre (m, along its running
    /// direction: leading axle first).
    pub fn axle_offsets(&self) -> [f64; 4] {
        let (l, a) = (self.half_bogie_distance, self.half_wheelbase);
        [l + a, l - a, -l + a, -l - a]
    }

    /// Length of the vehicle exposed to the wind (m): the distance between
    /// the outer axles, 2 (l + a), plus the car body's overhang of 1 m
    /// beyond each outer axle (the default vehicle: 10 + 2 = 12 m, the
    /// close to a 40 ft container's 12.2 m; docs/DESIGN.md §4.3).
    pub fn wind_exposed_length(&self) -> f64 {
        const OVERHANG_BOTH_ENDS_M: f64 = 2.0;
        2.0 * (self.half_bogie_distance + self.half_wheelbase) + OVERHANG_BOTH_ENDS_M
    }

    /// Static load of each axle (N) under gravity `g`: the vehicle is
    /// symmetric, so each axle carries a quarter of the weight.
    pub fn axle_load(&self, g: f64) -> f64 {
        self.total_mass() * g / 4.0
    }

    /// Check every value, naming keys under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), Refusal> {
        let positive = [
            ("car_body_mass", self.car_body_mass),
            ("body_roll_inertia", self.body_roll_inertia),
            ("body_pitch_inertia", self.body_pitch_inertia),
            ("body_yaw_inertia", self.body_yaw_inertia),
            ("bogie_mass", self.bogie_mass),
            ("bogie_roll_inertia", self.bogie_roll_inertia),
            ("bogie_pitch_inertia", self.bogie_pitch_inertia),
            ("bogie_yaw_inertia", self.bogie_yaw_inertia),
            ("wheelset_mass", self.wheelset_mass),
            ("wheelset_roll_inertia", self.wheelset_roll_inertia),
            ("half_bogie_distance", self.half_bogie_distance),
            ("half_wheelbase", self.half_wheelbase),
            ("half_primary_spacing", self.half_primary_spacing),
            ("half_secondary_spacing", self.half_secondary_spacing),
            ("wheel_radius", self.wheel_radius),
            ("conicity", self.conicity),
            ("contact_point_distance", self.contact_point_distance),
            ("primary_kx", self.primary_kx),
            ("primary_ky", self.primary_ky),
            ("primary_kz", self.primary_kz),
            ("secondary_kx", self.secondary_kx),
            ("secondary_ky", self.secondary_ky),
            ("secondary_kz", self.secondary_kz),
        ];
        for (k, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Refusal::new(
                    format!("{prefix}.{k}"),
                    v,
                    "must be positive and finite",
                ));
            }
        }
        let non_negative = [
            ("container_mass", self.container_mass),
            ("primary_cx", self.primary_cx),
            ("primary_cy", self.primary_cy),
            ("primary_cz", self.primary_cz),
            ("secondary_cx", self.secondary_cx),
            ("secondary_cy", self.secondary_cy),
            ("secondary_cz", self.secondary_cz),
            ("side_area", self.side_area),
            ("frontal_area", self.frontal_area),
            ("body_cg_height", self.body_cg_height),
            ("secondary_height", self.secondary_height),
            ("bogie_cg_height", self.bogie_cg_height),
            ("wind_pressure_height", self.wind_pressure_height),
        ];
        for (k, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(Refusal::new(
                    format!("{prefix}.{k}"),
                    v,
                    "must be zero or positive and finite",
                ));
            }
        }
        if self.half_wheelbase >= self.half_bogie_distance {
            return Err(Refusal::new(
                format!("{prefix}.half_wheelbase"),
                self.half_wheelbase,
                format!(
                    "must be smaller than half_bogie_distance = {}",
                    self.half_bogie_distance
                ),
            ));
        }
        Ok(())
    }
}
