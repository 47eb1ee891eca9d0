//! Dynamic similitude: the scale-model case of a prototype case (paper
//! §4.1, Table 2).
//!
//! With Force, Length and Time as the fundamental dimensions and the same
//! material stiffness in model and prototype (c_E = 1), Table 2 gives, for a
//! length ratio c_l = model / prototype (1/30 in the paper):
//!
//! | quantity | ratio (model / prototype) | 1:30 |
//! |---|---|---|
//! | length l | c_l | 1/30 |
//! | mass m | c_m = c_ρ c_l³ = c_l² | 1/900 |
//! | stiffness k | c_k = c_E c_l | 1/30 |
//! | damping c | c_c = c_E c_l^{3/2} | 1/30^{3/2} |
//! | density ρ | c_ρ = c_E / c_l | 30 |
//! | time T | c_t = c_l^{1/2} | 1/√30 |
//! | velocity v | c_v = c_l^{1/2} | 1/√30 |
//! | acceleration a | c_a = c_E / (c_ρ c_l) = 1 | 1 |
//!
//! and, derived from these: force c_F = c_E c_l², frequency 1/c_t, area
//! c_l², second moment of area c_l⁴ (so EI scales by c_E c_l⁴ and EA by
//! c_E c_l²), mass per length c_m / c_l = c_l, mass moment of inertia
//! c_m c_l², rotational stiffness (N·m/rad) c_F c_l = c_l³, rotational
//! damping c_c c_l², gravity and every dimensionless quantity (damping
//! ratios, conicity, Newmark constants, limits on Q/P and ΔP/P) unchanged.
//!
//! [`scale_case`] applies these to every value of a validated [`Case`]: the
//! bridge (the `act-truss` and `beam` presets are written back as the same
//! preset with **every** parameter given explicitly and scaled, so nothing
//! is left to a default; an `explicit` model has every node, section,
//! material, link, LRB and lumped mass scaled), the vehicles, their speeds,
//! entry and stop positions (decelerations are accelerations: unchanged),
//! the hunting amplitudes, the solver's step, duration, cut-off frequency
//! and approach transition, a ground-motion record (time axis
//! ×c_t, accelerations unchanged, written as a new two-column record), the
//! static point loads and the limits in force. The result is a case that
//! `vbcv check` accepts and `vbcv run` runs, whose response is the
//! prototype's scaled by Table 2.
//!
//! What cannot be scaled exactly is refused with a typed error naming the
//! file, the key and the value, never approximated:
//! * a stochastic track irregularity (`case.track.irregularity =
//!   "china-60kg-seamless"`): its PSD (Eq. 13, Table 1) is a fixed function
//!   of the spatial frequency, so a profile with wavelengths and amplitudes
//!   ×c_l is a different spectrum, not an input of the model;
//! * turbulent wind (`case.wind`): the wind points are placed at a fixed
//!   spacing ([`crate::sample::WIND_POINT_SPACING`]) and the
//!   log law refers to a fixed 10 m height, so the scaled case would draw a
//!   different random field, not the prototype's one scaled;
//! * prescribed wheel motions: hunting (`case.hunting.enabled = true` with
//!   container vehicles) and a deterministic profile
//!   (`case.track.profile_csv`): the coupled solver differentiates them
//!   with a fixed spatial step of 0.1 m, which does not scale with c_l;
//! * a synthetic ground motion (`case.seismic.record = "synthetic"`):
//!   scaling its generator's parameters is not verified to reproduce the
//!   prototype's sample; give the motion as a record file instead.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::error::{Refusal, Result, VbcvError};
use crate::excitation::seismic::{G, GroundMotion, read_at2, read_two_column};
use crate::input::{
    BridgeSpec, Case, ContactModel, IrregularityKind, MovingForceParams, RecordSpec, SYNTHETIC,
    SeismicOnset, SprungMassParams, VehicleModel,
};
use crate::model::act_truss::{ActTrussParams, SectionProps};
use crate::model::beam::BeamParams;
use crate::model::bearing::LrbParams;
use crate::model::explicit::ExplicitModel;
use crate::model::fe::RailSide;
use crate::model::vehicle::ContainerVehicleParams;
use crate::safety::{LimitOverrides, Limits};

/// The similarity constants of Table 2 for a length ratio c_l
/// (model / prototype) and c_E = 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similitude {
    /// c_l, the model/prototype length ratio (1/30 for a 1:30 model).
    pub c_l: f64,
}

impl Similitude {
    /// The constants of a 1:`scale` model (c_l = 1/`scale`, c_E = 1,
    /// Table 2). `scale` must be positive and finite; the refusal names the
    /// key `--scale`.
    pub fn from_scale(scale: f64) -> Result<Self, Refusal> {
        if !(scale > 0.0 && scale.is_finite()) {
            return Err(Refusal::new(
                "--scale",
                scale,
                "the prototype/model length ratio must be positive and finite (e.g. 30 for a 1:30 model)",
            ));
        }
        Ok(Self { c_l: 1.0 / scale })
    }

    /// Length c_l (Table 2).
    pub fn length(&self) -> f64 {
        self.c_l
    }
    /// Area c_l².
    pub fn area(&self) -> f64 {
        self.c_l * self.c_l
    }
    /// Second moment of area and torsion constant c_l⁴ (EI, GJ ∝ c_E c_l⁴).
    pub fn second_moment(&self) -> f64 {
        self.c_l.powi(4)
    }
    /// Mass c_m = c_ρ c_l³ = c_l² (Table 2).
    pub fn mass(&self) -> f64 {
        self.c_l * self.c_l
    }
    /// Density c_ρ = c_E / c_l (Table 2).
    pub fn density(&self) -> f64 {
        1.0 / self.c_l
    }
    /// Mass per length c_m / c_l = c_l.
    pub fn mass_per_length(&self) -> f64 {
        self.c_l
    }
    /// Mass moment of inertia c_m c_l² = c_l⁴.
    pub fn mass_inertia(&self) -> f64 {
        self.mass() * self.c_l * self.c_l
    }
    /// Stiffness c_k = c_E c_l (Table 2).
    pub fn stiffness(&self) -> f64 {
        self.c_l
    }
    /// Rotational stiffness (N·m/rad): c_F c_l = c_l³.
    pub fn rotational_stiffness(&self) -> f64 {
        self.c_l.powi(3)
    }
    /// Damping c_c = c_E c_l^{3/2} (Table 2).
    pub fn damping(&self) -> f64 {
        self.c_l.powf(1.5)
    }
    /// Rotational damping (N·m·s/rad): c_c c_l² = c_l^{7/2}.
    pub fn rotational_damping(&self) -> f64 {
        self.c_l.powf(3.5)
    }
    /// Time c_t = c_l^{1/2} (Table 2).
    pub fn time(&self) -> f64 {
        self.c_l.sqrt()
    }
    /// Frequency 1 / c_t.
    pub fn frequency(&self) -> f64 {
        1.0 / self.c_l.sqrt()
    }
    /// Velocity c_v = c_l^{1/2} (Table 2).
    pub fn velocity(&self) -> f64 {
        self.c_l.sqrt()
    }
    /// Acceleration c_a = c_E / (c_ρ c_l) = 1 (Table 2).
    pub fn acceleration(&self) -> f64 {
        1.0
    }
    /// Force c_F = c_E c_l².
    pub fn force(&self) -> f64 {
        self.c_l * self.c_l
    }
    /// Modulus and stress c_E = 1.
    pub fn modulus(&self) -> f64 {
        1.0
    }

    /// A frame/truss section: A ×c_l², I_y, I_z, J ×c_l⁴.
    fn section(&self, s: SectionProps) -> SectionProps {
        SectionProps {
            area: s.area * self.area(),
            iy: s.iy * self.second_moment(),
            iz: s.iz * self.second_moment(),
            j: s.j * self.second_moment(),
        }
    }

    /// LRB bilinear parameters: Q_d ×c_F, K_d, K_u, vertical ×c_k, D ×c_l,
    /// rotational ×c_l³, rubber height ×c_l (the shear strain is
    /// dimensionless); ξ_eff is then unchanged and the dashpot
    /// c = 2 ξ K_eff / ω scales by c_k c_t = c_c; the bilinear law scales
    /// with D_y ×c_l.
    pub fn lrb(&self, p: &LrbParams) -> LrbParams {
        LrbParams {
            model: p.model,
            rubber_height: p.rubber_height * self.length(),
            allowable_shear_strain: p.allowable_shear_strain,
            characteristic_strength: p.characteristic_strength * self.force(),
            post_yield_stiffness: p.post_yield_stiffness * self.stiffness(),
            elastic_stiffness: p.elastic_stiffness * self.stiffness(),
            design_displacement: p.design_displacement * self.length(),
            vertical_stiffness: p.vertical_stiffness * self.stiffness(),
            rotational_stiffness: p.rotational_stiffness * self.rotational_stiffness(),
        }
    }

    /// The `act-truss` preset with every dimensional parameter scaled.
    pub fn act_truss(&self, p: &ActTrussParams) -> ActTrussParams {
        let l = self.length();
        ActTrussParams {
            support: p.support,
            span: p.span * l,
            panels: p.panels,
            depth: p.depth * l,
            truss_spacing: p.truss_spacing * l,
            line_spacing: p.line_spacing * l,
            contact_point_distance: p.contact_point_distance * l,
            column_height: p.column_height * l,
            column_elements: p.column_elements,
            stringer_elements_per_panel: p.stringer_elements_per_panel,
            mesh_refinement: p.mesh_refinement,
            youngs_modulus: p.youngs_modulus * self.modulus(),
            shear_modulus: p.shear_modulus * self.modulus(),
            density: p.density * self.density(),
            deck_mass_per_length: p.deck_mass_per_length * self.mass_per_length(),
            rail_mass_per_length: p.rail_mass_per_length * self.mass_per_length(),
            top_chord: self.section(p.top_chord),
            bottom_chord: self.section(p.bottom_chord),
            vertical: self.section(p.vertical),
            diagonal: self.section(p.diagonal),
            cross_beam: self.section(p.cross_beam),
            stringer: self.section(p.stringer),
            bracing: self.section(p.bracing),
            column: self.section(p.column),
            cap_beam: self.section(p.cap_beam),
            lrb: self.lrb(&p.lrb),
            damping_ratio: p.damping_ratio,
        }
    }

    /// The `beam` preset: span ×c_l, EI ×c_E c_l⁴, mass per length ×c_l.
    pub fn beam(&self, p: &BeamParams) -> BeamParams {
        BeamParams {
            span: p.span * self.length(),
            ei: p.ei * self.modulus() * self.second_moment(),
            ei_lateral: p
                .ei_lateral
                .map(|v| v * self.modulus() * self.second_moment()),
            mass_per_length: p.mass_per_length * self.mass_per_length(),
            elements: p.elements,
            damping_ratio: p.damping_ratio,
        }
    }

    /// An explicit model: coordinates ×c_l; E, G ×c_E; density ×c_ρ; A
    /// ×c_l², I, J ×c_l⁴, non-structural mass ×c_l; link stiffness ×c_k
    /// (translations) and ×c_l³ (rotations), link damping ×c_c and
    /// ×c_c c_l²; LRBs as [`Self::lrb`] with their frequency ×1/c_t; lumped
    /// masses ×c_m and rotary inertias ×c_m c_l²; span ×c_l; Rayleigh anchor
    /// frequencies ×1/c_t.
    pub fn explicit(&self, e: &ExplicitModel) -> ExplicitModel {
        let mut m = e.clone();
        let l = self.length();
        m.span *= l;
        m.rayleigh_frequencies_hz = e
            .rayleigh_frequencies_hz
            .map(|f| [f[0] * self.frequency(), f[1] * self.frequency()]);
        for n in &mut m.nodes {
            n.x *= l;
            n.y *= l;
            n.z *= l;
        }
        for mt in &mut m.materials {
            mt.e *= self.modulus();
            mt.g *= self.modulus();
            mt.density *= self.density();
        }
        for s in &mut m.sections {
            s.a *= self.area();
            s.iy *= self.second_moment();
            s.iz *= self.second_moment();
            s.j *= self.second_moment();
            s.extra_mass_per_length *= self.mass_per_length();
        }
        for k in &mut m.links {
            for d in 0..3 {
                k.stiffness[d] *= self.stiffness();
                k.damping[d] *= self.damping();
                k.stiffness[d + 3] *= self.rotational_stiffness();
                k.damping[d + 3] *= self.rotational_damping();
            }
            k.lrb = k.lrb.map(|p| self.lrb(&p));
            k.lrb_frequency_hz = k.lrb_frequency_hz.map(|f| f * self.frequency());
        }
        for ms in &mut m.masses {
            ms.mass *= self.mass();
            for i in &mut ms.inertia {
                *i *= self.mass_inertia();
            }
        }
        m
    }

    /// The container vehicle: masses ×c_m, inertias ×c_m c_l², lengths and
    /// heights ×c_l, suspension stiffnesses ×c_k and dampers ×c_c, wind
    /// areas ×c_l², conicity unchanged.
    pub fn container_vehicle(&self, p: &ContainerVehicleParams) -> ContainerVehicleParams {
        let (m, i, l, k, c) = (
            self.mass(),
            self.mass_inertia(),
            self.length(),
            self.stiffness(),
            self.damping(),
        );
        ContainerVehicleParams {
            car_body_mass: p.car_body_mass * m,
            container_mass: p.container_mass * m,
            body_roll_inertia: p.body_roll_inertia * i,
            body_pitch_inertia: p.body_pitch_inertia * i,
            body_yaw_inertia: p.body_yaw_inertia * i,
            bogie_mass: p.bogie_mass * m,
            bogie_roll_inertia: p.bogie_roll_inertia * i,
            bogie_pitch_inertia: p.bogie_pitch_inertia * i,
            bogie_yaw_inertia: p.bogie_yaw_inertia * i,
            wheelset_mass: p.wheelset_mass * m,
            wheelset_roll_inertia: p.wheelset_roll_inertia * i,
            half_bogie_distance: p.half_bogie_distance * l,
            half_wheelbase: p.half_wheelbase * l,
            half_primary_spacing: p.half_primary_spacing * l,
            half_secondary_spacing: p.half_secondary_spacing * l,
            body_cg_height: p.body_cg_height * l,
            secondary_height: p.secondary_height * l,
            bogie_cg_height: p.bogie_cg_height * l,
            wheel_radius: p.wheel_radius * l,
            conicity: p.conicity,
            contact_point_distance: p.contact_point_distance * l,
            primary_kx: p.primary_kx * k,
            primary_ky: p.primary_ky * k,
            primary_kz: p.primary_kz * k,
            primary_cx: p.primary_cx * c,
            primary_cy: p.primary_cy * c,
            primary_cz: p.primary_cz * c,
            secondary_kx: p.secondary_kx * k,
            secondary_ky: p.secondary_ky * k,
            secondary_kz: p.secondary_kz * k,
            secondary_cx: p.secondary_cx * c,
            secondary_cy: p.secondary_cy * c,
            secondary_cz: p.secondary_cz * c,
            side_area: p.side_area * self.area(),
            frontal_area: p.frontal_area * self.area(),
            wind_pressure_height: p.wind_pressure_height * l,
        }
    }

    /// The limits in force on the prototype, scaled: deflections and
    /// wheel–rail relative displacements and the bearing capacity ×c_l,
    /// accelerations ×c_a = 1, Q/P
    /// and ΔP/P unchanged. All are written explicitly, so the model is
    /// judged against the prototype's limits.
    pub fn limits(&self, l: &Limits) -> LimitOverrides {
        let (len, acc) = (self.length(), self.acceleration());
        LimitOverrides {
            bridge_vert_deflection_m: Some(l.bridge_vert_deflection_m * len),
            bridge_lat_deflection_m: Some(l.bridge_lat_deflection_m * len),
            bridge_vert_acc_mps2: Some(l.bridge_vert_acc_mps2 * acc),
            bridge_lat_acc_mps2: Some(l.bridge_lat_acc_mps2 * acc),
            bearing_disp_m: Some(l.bearing_disp_m * len),
            vehicle_vert_acc_mps2: Some(l.vehicle_vert_acc_mps2 * acc),
            vehicle_lat_acc_mps2: Some(l.vehicle_lat_acc_mps2 * acc),
            wheel_rail_vert_rel_disp_m: Some(l.wheel_rail_vert_rel_disp_m * len),
            wheel_rail_lat_rel_disp_m: Some(l.wheel_rail_lat_rel_disp_m * len),
            derailment_coefficient: Some(l.derailment_coefficient),
            wheel_load_reduction: Some(l.wheel_load_reduction),
        }
    }
}

/// A scaled case ready to be written: the TOML text and the auxiliary files
/// it refers to by file name (relative to the TOML file's folder).
#[derive(Clone, Debug, PartialEq)]
pub struct ScaledCase {
    /// The model case as TOML.
    pub toml: String,
    /// Auxiliary files: (file name, contents), e.g. a scaled ground-motion
    /// record.
    pub files: Vec<(String, String)>,
}

/// Scale a validated prototype case to a 1:`scale` model (Table 2, see the
/// module documentation). `aux_stem` names the auxiliary file
/// (`<aux_stem>.record.txt`). Errors: `--scale` not positive and finite; a
/// stochastic track irregularity, a track profile, hunting, wind or a
/// synthetic ground motion (not exactly scalable, see the module
/// documentation); an unreadable record.
pub fn scale_case(case: &Case, scale: f64, aux_stem: &str) -> Result<ScaledCase> {
    let file = &case.source;
    let s = Similitude::from_scale(scale).map_err(|r| r.in_file(file))?;
    let mut files = Vec::new();
    let mut root = Map::new();
    let mut c = Map::new();
    c.insert(
        "name".into(),
        Value::String(format!("{}-model-1to{scale}", case.name)),
    );
    c.insert("seed".into(), Value::from(case.seed));

    // The sections in the order of the checks: the first refusal named is
    // the first unscalable section of the case.
    let bridge = match &case.bridge {
        BridgeSpec::ActTruss(p) => BridgeSpec::ActTruss(Box::new(s.act_truss(p))),
        BridgeSpec::Beam(p) => BridgeSpec::Beam(s.beam(p)),
        BridgeSpec::Explicit(e) => BridgeSpec::Explicit(Box::new(s.explicit(e))),
    };
    c.insert("bridge".into(), to_value(&bridge)?);
    c.insert("vehicles".into(), scale_vehicles(case, &s)?);
    let loads = scale_point_loads(case, &s);
    if !loads.is_empty() {
        c.insert("point_loads".into(), Value::Array(loads));
    }
    c.insert("solver".into(), to_value(&scale_solver(case, &s)?)?);
    c.insert("hunting".into(), to_value(&scale_hunting(case, &s)?)?);
    if let Some(t) = &case.track {
        c.insert("track".into(), to_value(&scale_track(t, file, &s)?)?);
    }
    if let Some(w) = &case.wind {
        return Err(refuse(
            file,
            "case.wind.mean_speed",
            w.mean_speed.to_string(),
            format!(
                "turbulent wind cannot be scaled exactly: the wind points are spaced at a fixed {} m and the log law refers to a fixed 10 m height, so the model would draw a different random field, not the prototype's scaled by c_v; remove [case.wind] to scale the case",
                crate::sample::WIND_POINT_SPACING
            ),
        ));
    }
    if let Some(sp) = &case.seismic {
        let (sp2, record_file) = scale_seismic(sp, file, &s, scale, aux_stem)?;
        files.push(record_file);
        c.insert("seismic".into(), to_value(&sp2)?);
    }

    root.insert("case".into(), Value::Object(c));
    let limits = Limits::resolve_with_bearings(
        match &case.bridge {
            BridgeSpec::ActTruss(p) => p.span,
            BridgeSpec::Beam(p) => p.span,
            BridgeSpec::Explicit(e) => e.span,
        },
        crate::run::bearing_capacity(case),
        &case.limits,
    )
    .map_err(|r| r.in_file(file))?;
    root.insert("limits".into(), to_value(&s.limits(&limits))?);

    let mut toml = format!(
        "# 1:{scale} scale model of {} (vbcv similitude, paper Table 2: c_l = 1/{scale}, c_E = 1,\n# c_m = c_l², c_k = c_l, c_c = c_l^1.5, c_t = c_v = c_l^0.5, c_a = 1)\n",
        file.display()
    );
    emit_table(&mut toml, "", &root);
    Ok(ScaledCase { toml, files })
}

/// The typed refusal of a section that cannot be scaled exactly.
fn refuse(file: &Path, key: &str, value: String, reason: String) -> VbcvError {
    VbcvError::Invalid {
        file: file.to_path_buf(),
        key: key.into(),
        value,
        reason,
    }
}

/// `[[case.vehicles]]` scaled: each model's parameters by Table 2, speeds
/// by c_v, positions by c_l, decelerations by c_a.
fn scale_vehicles(case: &Case, s: &Similitude) -> Result<Value> {
    let mut vehicles = Vec::new();
    for v in &case.vehicles {
        let model = match &v.model {
            VehicleModel::MovingForce(p) => VehicleModel::MovingForce(MovingForceParams {
                force: p.force * s.force(),
            }),
            VehicleModel::SprungMass(p) => VehicleModel::SprungMass(SprungMassParams {
                mass: p.mass * s.mass(),
                stiffness: p.stiffness * s.stiffness(),
                damping: p.damping * s.damping(),
            }),
            VehicleModel::ContainerVehicle(p) => {
                VehicleModel::ContainerVehicle(Box::new(s.container_vehicle(p)))
            }
        };
        let Value::Object(mut t) = to_value(&model)? else {
            unreachable!("a vehicle model serialises to a table")
        };
        t.insert("speed".into(), Value::from(v.speed * s.velocity()));
        t.insert(
            "entry_position".into(),
            Value::from(v.entry_position * s.length()),
        );
        t.insert("line".into(), Value::from(v.line));
        t.insert("direction".into(), to_value(&v.direction)?);
        if let Some(x) = v.stop_position {
            t.insert("stop_position".into(), Value::from(x * s.length()));
        }
        t.insert(
            "deceleration".into(),
            Value::from(v.deceleration * s.acceleration()),
        );
        vehicles.push(Value::Object(t));
    }
    Ok(Value::Array(vehicles))
}

/// Static point loads scaled, one per rail as validated.
fn scale_point_loads(case: &Case, s: &Similitude) -> Vec<Value> {
    case.point_loads
        .iter()
        .map(|p| {
            let mut t = Map::new();
            t.insert("line".into(), Value::from(p.line));
            t.insert("x".into(), Value::from(p.x * s.length()));
            t.insert("force".into(), Value::from(p.vertical * s.force()));
            t.insert("lateral_force".into(), Value::from(p.lateral * s.force()));
            t.insert(
                "rail".into(),
                Value::String(
                    match p.side {
                        RailSide::Left => "left",
                        RailSide::Right => "right",
                    }
                    .into(),
                ),
            );
            Value::Object(t)
        })
        .collect()
}

/// `[case.solver]` scaled: times by c_t, frequencies by 1/c_t, lengths by
/// c_l, and the elastic contact's constants (see [`scale_elastic`]).
fn scale_solver(case: &Case, s: &Similitude) -> Result<crate::input::SolverParams> {
    let mut solver = case.solver;
    solver.dt *= s.time();
    solver.duration = solver.duration.map(|d| d * s.time());
    solver.max_frequency_hz *= s.frequency();
    // The deck-acceleration band scales with the frequencies: the
    // prototype's own band (given, or EN 1990's from its first three
    // modes) × c_f, written explicitly because the code's fixed 30 Hz
    // floor does not scale.
    let band = match case.solver.deck_acceleration_band_hz {
        Some(b) => b,
        None => {
            let bridge = crate::prepare::prepare_bridge(&case.bridge)?;
            let basis = crate::reduction::modal::modal_analysis(
                &bridge.model,
                &bridge.assembled,
                crate::reduction::modal::ModeRequest::Count(3),
            )?;
            crate::solver::coupled::deck_acceleration_band_hz(&basis.omegas())
        }
    };
    solver.deck_acceleration_band_hz = Some(band * s.frequency());
    solver.gravity *= s.acceleration();
    solver.approach_transition_m *= s.length();
    solver.approach_rail_bending_m = Some(case.solver.rail_bending_m(&case.bridge) * s.length());
    if case.solver.contact == ContactModel::Elastic {
        scale_elastic(case, &mut solver.elastic, s)?;
    }
    Ok(solver)
}

/// The elastic contact's constants scaled in place. Stiffness c_k, creep
/// coefficient (a force) c_F, radius c_l; the creep dashpot 2 f₂₂ / v then
/// scales as c_F / c_v = c_c, and the default W ε / b as c_F / c_l = c_k.
/// The default Hertz stiffness is not similitude-invariant (δ = G P^{2/3}
/// with a dimensional G), so the prototype's value is written out, scaled.
fn scale_elastic(
    case: &Case,
    e: &mut crate::input::ElasticContactParams,
    s: &Similitude,
) -> Result<()> {
    let proto = *e;
    let hertz = match proto.hertz_stiffness {
        Some(k) => k,
        None => {
            let ks: Vec<f64> = case
                .vehicles
                .iter()
                .map(|v| {
                    let m = crate::run::vehicle_matrices(&v.model, case.solver.gravity);
                    crate::run::elastic_contact(&m, &v.model, &proto, v.speed).hertz_stiffness
                })
                .collect();
            match ks.first() {
                Some(&k0) if ks.iter().all(|&k| k == k0) => k0,
                _ => {
                    return Err(refuse(
                        &case.source,
                        "case.solver.elastic.hertz_stiffness",
                        "(default)".into(),
                        "the vehicles' default Hertz stiffnesses differ (different axle loads or wheels), and the Hertz law is not similitude-invariant: give hertz_stiffness to scale the case".into(),
                    ));
                }
            }
        }
    };
    e.hertz_stiffness = Some(hertz * s.stiffness());
    e.wheel_radius *= s.length();
    e.lateral_creep_coefficient *= s.force();
    e.gravitational_stiffness = e.gravitational_stiffness.map(|k| k * s.stiffness());
    Ok(())
}

/// `[case.hunting]` scaled. Amplitudes are lengths and the wavelengths
/// follow from the scaled wheel geometry, but the solver differentiates
/// every prescribed wheel motion with a fixed spatial step, which does not
/// scale: hunting of a container vehicle is refused.
fn scale_hunting(case: &Case, s: &Similitude) -> Result<crate::excitation::hunting::HuntingParams> {
    let has_container = case
        .vehicles
        .iter()
        .any(|v| matches!(v.model, VehicleModel::ContainerVehicle(_)));
    if has_container && case.hunting.enabled {
        return Err(refuse(
            &case.source,
            "case.hunting.enabled",
            "true".into(),
            format!(
                "{PRESCRIBED_STEP_REASON}; set [case.hunting] enabled = false to scale the case"
            ),
        ));
    }
    let mut hunting = case.hunting;
    hunting.amplitude_mm = [
        hunting.amplitude_mm[0] * s.length(),
        hunting.amplitude_mm[1] * s.length(),
    ];
    Ok(hunting)
}

/// `[case.track]` scaled (band and step × c_l); a stochastic irregularity,
/// shapes and a profile file are refused.
fn scale_track(
    t: &crate::input::TrackSpec,
    file: &Path,
    s: &Similitude,
) -> Result<crate::input::TrackSpec> {
    if t.irregularity == IrregularityKind::China60kgSeamless {
        return Err(refuse(
            file,
            "case.track.irregularity",
            "\"china-60kg-seamless\"".into(),
            "a stochastic irregularity cannot be scaled exactly: its PSD (Eq. 13, Table 1) is a fixed function of the spatial frequency, so a profile with wavelengths and amplitudes ×c_l is not a sample of it; use a smooth track (irregularity = \"none\" or no [case.track]) to scale the case".into(),
        ));
    }
    let mut t2 = t.clone();
    t2.band_wavelength_m = [
        t.band_wavelength_m[0] * s.length(),
        t.band_wavelength_m[1] * s.length(),
    ];
    t2.dx *= s.length();
    if !t.shapes.is_empty() {
        return Err(refuse(
            file,
            "case.track.shapes",
            format!("{} shapes", t.shapes.len()),
            format!("{PRESCRIBED_STEP_REASON}; remove the shapes to scale the case"),
        ));
    }
    if let Some(p) = &t.profile_csv {
        return Err(refuse(
            file,
            "case.track.profile_csv",
            p.display().to_string(),
            format!("{PRESCRIBED_STEP_REASON}; remove the profile to scale the case"),
        ));
    }
    Ok(t2)
}

/// `[case.seismic]` scaled: one record file read and written again with
/// its time axis × c_t (accelerations unchanged, c_a = 1) as
/// `<aux_stem>.record.txt`, and the onset time × c_t. Returns the scaled
/// section and the record file (name, contents). A list of records and a
/// synthetic motion are refused.
fn scale_seismic(
    sp: &crate::input::SeismicSpec,
    file: &Path,
    s: &Similitude,
    scale: f64,
    aux_stem: &str,
) -> Result<(crate::input::SeismicSpec, (String, String))> {
    let record = match &sp.record {
        RecordSpec::One(r) => r.clone(),
        RecordSpec::List(v) => {
            return Err(refuse(
                file,
                "case.seismic.record",
                format!("{v:?}"),
                "a list of records is not scaled: scale a case with one record per record".into(),
            ));
        }
    };
    if record == SYNTHETIC {
        return Err(refuse(
            file,
            "case.seismic.record",
            "\"synthetic\"".into(),
            "a synthetic ground motion is not scaled (scaling its generator's parameters is not verified to reproduce the prototype's sample); give the motion as a record file, whose time axis is scaled by c_t".into(),
        ));
    }
    let path = Path::new(&record);
    let is_at2 = path
        .extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("at2"));
    let rec: GroundMotion = if is_at2 {
        read_at2(path)
    } else {
        read_two_column(path)
    }
    .map_err(|e| refuse(file, "case.seismic.record", record.clone(), e.to_string()))?;
    let mut text = format!(
        "# {} scaled by vbcv similitude 1:{scale}: time × c_t = {:?}, acceleration × c_a = 1\ntime_s acceleration_g\n",
        rec.name,
        s.time()
    );
    let dt = rec.dt * s.time();
    for (i, a) in rec.acceleration.iter().enumerate() {
        text.push_str(&format!("{:?} {:?}\n", i as f64 * dt, a / G));
    }
    let name = format!("{aux_stem}.record.txt");
    let mut sp2 = sp.clone();
    sp2.record = RecordSpec::One(name.clone());
    if let SeismicOnset::Time(t) = sp.onset {
        sp2.onset = SeismicOnset::Time(t * s.time());
    }
    Ok((sp2, (name, text)))
}

/// Scale a case (see [`scale_case`]) and write it to `out`, with its
/// auxiliary files next to it, each atomically (temporary name, then
/// rename). Returns the paths written, the TOML file first.
pub fn write_scaled_case(case: &Case, scale: f64, out: &Path) -> Result<Vec<PathBuf>> {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| VbcvError::Write {
            path: out.to_path_buf(),
            detail: "the path has no file name".into(),
        })?;
    let scaled = scale_case(case, scale, &stem)?;
    let dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut written = Vec::new();
    for (name, text) in &scaled.files {
        let p = dir.join(name);
        crate::io::table::write_atomic(&p, text.as_bytes())
            .map_err(|e| VbcvError::from_write(&p, e))?;
        written.push(p);
    }
    crate::io::table::write_atomic(out, scaled.toml.as_bytes())
        .map_err(|e| VbcvError::from_write(out, e))?;
    written.insert(0, out.to_path_buf());
    Ok(written)
}

/// Why prescribed wheel motions (hunting, a track profile) are refused.
const PRESCRIBED_STEP_REASON: &str = "the coupled solver differentiates the prescribed wheel motion (irregularity, hunting) with a fixed spatial step of 0.1 m (solver::coupled), which does not scale with c_l, so the model's ṙ and r̈ would be smoothed over 0.1 m / c_l of the prototype (at 1:30 this changed the peak accelerations by 0.1–0.3 % with hunting and 2.5 % with a 9 m-wavelength profile)";

fn to_value<T: serde::Serialize>(v: &T) -> Result<Value> {
    serde_json::to_value(v).map_err(|e| VbcvError::Internal(format!("similitude: {e}")))
}

/// A TOML key, quoted unless bare.
fn key(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        Value::String(k.into()).to_string()
    }
}

/// A TOML inline value (floats keep a fraction or exponent and round-trip).
fn inline(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => {
            if n.is_f64() {
                let x = n.as_f64().unwrap_or(f64::NAN);
                if x.is_nan() {
                    "nan".into()
                } else if x.is_infinite() {
                    if x > 0.0 { "inf".into() } else { "-inf".into() }
                } else {
                    format!("{x:?}")
                }
            } else {
                n.to_string()
            }
        }
        Value::String(s) => Value::String(s.clone()).to_string(),
        Value::Array(a) => {
            let items: Vec<String> = a.iter().map(inline).collect();
            format!("[{}]", items.join(", "))
        }
        Value::Object(m) => {
            let items: Vec<String> = m
                .iter()
                .filter(|(_, v)| !v.is_null())
                .map(|(k, v)| format!("{} = {}", key(k), inline(v)))
                .collect();
            format!("{{ {} }}", items.join(", "))
        }
    }
}

fn is_table_array(v: &Value) -> bool {
    matches!(v, Value::Array(a) if !a.is_empty() && a.iter().all(Value::is_object))
}

/// Emit `map` as the body of table `path` (`""` for the document root):
/// plain keys first, then sub-tables, then arrays of tables; `null` (an
/// absent option) is left out.
fn emit_table(out: &mut String, path: &str, map: &Map<String, Value>) {
    for (k, v) in map {
        if v.is_null() || v.is_object() || is_table_array(v) {
            continue;
        }
        out.push_str(&format!("{} = {}\n", key(k), inline(v)));
    }
    let child = |k: &str| {
        if path.is_empty() {
            key(k)
        } else {
            format!("{path}.{}", key(k))
        }
    };
    for (k, v) in map {
        if let Value::Object(m) = v {
            let p = child(k);
            out.push_str(&format!("\n[{p}]\n"));
            emit_table(out, &p, m);
        }
    }
    for (k, v) in map {
        if is_table_array(v)
            && let Value::Array(a) = v
        {
            let p = child(k);
            for item in a {
                if let Value::Object(m) = item {
                    out.push_str(&format!("\n[[{p}]]\n"));
                    emit_table(out, &p, m);
                }
            }
        }
    }
}
