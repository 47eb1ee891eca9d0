//! Input: TOML → raw serde structs (unknown keys refused) → a validated
//! [`Case`]. Errors name the file, the line and column where TOML gives
//! them, the key and the value.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Refusal, Result, VbcvError};
use crate::excitation::hunting::HuntingParams;
use crate::excitation::seismic::SyntheticParams;
use crate::excitation::wind::WindParams;
use crate::model::act_truss::ActTrussParams;
use crate::model::beam::BeamParams;
use crate::model::explicit::ExplicitModel;
use crate::model::fe::RailSide;
use crate::model::vehicle::ContainerVehicleParams;

/// The whole input file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFile {
    /// The base case.
    pub case: RawCase,
    /// `[limits]`: overrides of the default limits.
    #[serde(default)]
    pub limits: crate::safety::LimitOverrides,
}

/// `[case]`: the base case.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCase {
    /// A name for outputs.
    #[serde(default)]
    pub name: Option<String>,
    /// `[case.bridge]`.
    pub bridge: BridgeSpec,
    /// `[[case.vehicles]]`, checked key by key in [`vehicle_from_table`].
    #[serde(default)]
    pub vehicles: Vec<toml::Table>,
    /// `[[case.point_loads]]`: static loads for `vbcv static`.
    #[serde(default)]
    pub point_loads: Vec<RawPointLoad>,
    /// `[case.solver]`.
    #[serde(default)]
    pub solver: SolverParams,
    /// Base seed of the random streams for a single run [1].
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// `[case.track]`: track irregularity; absent = smooth track.
    #[serde(default)]
    pub track: Option<TrackSpec>,
    /// `[case.hunting]`: wheelset hunting of container vehicles (on by
    /// default).
    #[serde(default)]
    pub hunting: HuntingParams,
    /// `[case.wind]`: turbulent wind; absent = no wind.
    #[serde(default)]
    pub wind: Option<WindParams>,
    /// `[case.seismic]`: ground motion; absent = none.
    #[serde(default)]
    pub seismic: Option<SeismicSpec>,
}

fn default_seed() -> u64 {
    1
}

/// Which irregularity spectrum drives the track.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum IrregularityKind {
    /// Eq. 13 with Table 1 (China's 60 kg/m seamless line).
    #[default]
    #[serde(rename = "china-60kg-seamless")]
    China60kgSeamless,
    /// A smooth track (or only `profile_csv`).
    None,
}

/// `[case.track]`. Defaults in brackets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// `"china-60kg-seamless"` [default] or `"none"`.
    #[serde(default)]
    pub irregularity: IrregularityKind,
    /// Wavelength band simulated (m) [[1.0, 30.0]].
    #[serde(default = "default_band")]
    pub band_wavelength_m: [f64; 2],
    /// Spacing of the simulated profile (m) [0.05].
    #[serde(default = "default_dx")]
    pub dx: f64,
    /// Amplitude scale factor [1.0].
    #[serde(default = "default_scale")]
    pub scale: f64,
    /// A measured or deterministic profile (CSV with columns `x_m`,
    /// `left_vertical_mm`, `right_vertical_mm`, `left_lateral_mm`,
    /// `right_lateral_mm`), relative to the input file; added to the random
    /// profile of every line.
    #[serde(default)]
    pub profile_csv: Option<PathBuf>,
    /// Deterministic analytic irregularities `[[case.track.shapes]]`
    /// (ramps and bumps, e.g. a joint or a local defect), added to every
    /// line's profile.
    #[serde(default)]
    pub shapes: Vec<TrackShape>,
}

/// `[[case.track.shapes]]`: one analytic irregularity on some rails. Give
/// exactly one of `ramp` or `bump`.
///
/// ```toml
/// [[case.track.shapes]]
/// rails = ["left-vertical", "right-vertical"]
/// bump = { centre_m = 16.2, length_m = 2.0, height_mm = -3.0 }
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackShape {
    /// Rails it applies to: `left-vertical`, `right-vertical`,
    /// `left-lateral`, `right-lateral` (vertical up, lateral +z, mm).
    pub rails: Vec<crate::excitation::track::RailProfile>,
    /// 0 before `start_m` (m), rising linearly to `height_mm` (mm) over
    /// `length_m` (m, 0 = a step), `height_mm` after.
    pub ramp: Option<RampShape>,
    /// A (1 − cos) bump of base `length_m` (m) and peak `height_mm` (mm)
    /// centred at `centre_m` (m); a dip with a negative height.
    pub bump: Option<BumpShape>,
}

/// The ramp of a [`TrackShape`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RampShape {
    /// Start (m along the bridge).
    pub start_m: f64,
    /// Length (m, ≥ 0).
    pub length_m: f64,
    /// Final height (mm).
    pub height_mm: f64,
}

/// The bump of a [`TrackShape`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BumpShape {
    /// Centre (m along the bridge).
    pub centre_m: f64,
    /// Base length (m, > 0).
    pub length_m: f64,
    /// Peak height (mm).
    pub height_mm: f64,
}

impl TrackShape {
    /// The shape as an analytic profile (after validation: exactly one).
    pub fn profile(&self) -> crate::excitation::track::AnalyticProfile {
        use crate::excitation::track::AnalyticProfile;
        match (self.ramp, self.bump) {
            (Some(r), _) => AnalyticProfile::Ramp {
                start_m: r.start_m,
                length_m: r.length_m,
                height_mm: r.height_mm,
            },
            (None, Some(b)) => AnalyticProfile::Bump {
                centre_m: b.centre_m,
                length_m: b.length_m,
                height_mm: b.height_mm,
            },
            (None, None) => AnalyticProfile::Ramp {
                start_m: 0.0,
                length_m: 0.0,
                height_mm: 0.0,
            },
        }
    }

    fn validate(&self, i: usize, file: &Path) -> Result<()> {
        let key = |k: &str| format!("case.track.shapes[{i}].{k}");
        let bad = |k: &str, v: f64, why: &str| Err(Refusal::new(key(k), v, why).in_file(file));
        if self.rails.is_empty() {
            return Err(Refusal::new(key("rails"), "[]", "name at least one rail").in_file(file));
        }
        match (self.ramp, self.bump) {
            (Some(r), None) => {
                if !r.start_m.is_finite() {
                    return bad("ramp.start_m", r.start_m, "must be finite (m)");
                }
                if !(r.length_m >= 0.0 && r.length_m.is_finite()) {
                    return bad("ramp.length_m", r.length_m, "must be ≥ 0 and finite (m)");
                }
                if !r.height_mm.is_finite() {
                    return bad("ramp.height_mm", r.height_mm, "must be finite (mm)");
                }
            }
            (None, Some(b)) => {
                if !b.centre_m.is_finite() {
                    return bad("bump.centre_m", b.centre_m, "must be finite (m)");
                }
                if !(b.length_m > 0.0 && b.length_m.is_finite()) {
                    return bad(
                        "bump.length_m",
                        b.length_m,
                        "must be positive and finite (m)",
                    );
                }
                if !b.height_mm.is_finite() {
                    return bad("bump.height_mm", b.height_mm, "must be finite (mm)");
                }
            }
            _ => {
                return Err(Refusal::new(
                    key("ramp"),
                    "(ramp and bump)",
                    "give exactly one of `ramp` or `bump`",
                )
                .in_file(file));
            }
        }
        Ok(())
    }
}

fn default_band() -> [f64; 2] {
    [1.0, 30.0]
}
fn default_dx() -> f64 {
    0.05
}
fn default_scale() -> f64 {
    1.0
}

/// Direction of the ground motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SeismicDirection {
    /// Horizontal, across the bridge (z).
    #[default]
    Lateral,
    /// Vertical (y).
    Vertical,
}

/// When the ground motion starts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SeismicOnset {
    /// `"peak-on-span"` or `"random"`.
    Named(OnsetRule),
    /// The record's t = 0 at this run time (s; negative = earlier).
    Time(f64),
}

/// Named onset rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnsetRule {
    /// The strongest shaking meets the vehicles on the span (the paper's
    /// "starting point properly selected").
    PeakOnSpan,
    /// Drawn at random (Monte Carlo) so that the strongest shaking falls
    /// while a vehicle is on the span.
    Random,
}

impl Default for SeismicOnset {
    fn default() -> Self {
        SeismicOnset::Named(OnsetRule::PeakOnSpan)
    }
}

/// `case.seismic.record`: the ground motion of every sample, or the list
/// one is drawn from per Monte Carlo sample (docs/DESIGN.md §4.4).
///
/// Each entry is a record path relative to the input file (PEER `.AT2`, or
/// two columns time/acceleration in g) or `"synthetic"` (a fresh
/// Clough–Penzien motion per sample). A single string keeps one motion for
/// every sample; a list (at least one entry; repeats weight an entry) gets
/// one entry per sample, drawn uniformly from the sample's own stream
/// `Purpose::GroundMotionRecord` ([`RecordSpec::entry_for`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum RecordSpec {
    /// `record = "a.AT2"` or `record = "synthetic"`.
    One(String),
    /// `record = ["a.AT2", "b.AT2", …]`.
    List(Vec<String>),
}

/// The name of a synthetic entry of [`RecordSpec`].
pub const SYNTHETIC: &str = "synthetic";

impl RecordSpec {
    /// The entries: one for [`RecordSpec::One`], the list otherwise.
    pub fn entries(&self) -> &[String] {
        match self {
            RecordSpec::One(s) => std::slice::from_ref(s),
            RecordSpec::List(v) => v,
        }
    }

    /// Mutable entries (path resolution).
    fn entries_mut(&mut self) -> &mut [String] {
        match self {
            RecordSpec::One(s) => std::slice::from_mut(s),
            RecordSpec::List(v) => v,
        }
    }

    /// Whether the motion differs from sample to sample: a list, or a
    /// synthetic entry (a fresh motion per sample).
    pub fn varies_per_sample(&self) -> bool {
        matches!(self, RecordSpec::List(_)) || self.entries().iter().any(|e| e == SYNTHETIC)
    }

    /// The entry of sample `key`: the single entry of [`RecordSpec::One`]
    /// (no draw); for a list, entry `⌊u · n⌋` with `u` the first 64-bit word
    /// of the stream `Purpose::GroundMotionRecord` read as a fraction of
    /// 2⁶⁴ (multiply-shift; bias at most n/2⁶⁴). `None` for an empty list
    /// (refused by validation).
    pub fn entry_for(&self, key: &crate::excitation::seeding::SampleKey) -> Option<&str> {
        use crate::excitation::seeding::Purpose;
        use rand::Rng;
        match self {
            RecordSpec::One(s) => Some(s),
            RecordSpec::List(v) if v.is_empty() => None,
            RecordSpec::List(v) => {
                let u = key.stream(Purpose::GroundMotionRecord).next_u64();
                let i = ((u128::from(u) * v.len() as u128) >> 64) as usize;
                Some(&v[i])
            }
        }
    }
}

impl<'de> Deserialize<'de> for RecordSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = RecordSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a record file, \"synthetic\", or a list of them (case.seismic.record)")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<RecordSpec, E> {
                Ok(RecordSpec::One(s.to_string()))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<RecordSpec, A::Error> {
                let mut v = Vec::new();
                while let Some(Entry(s)) = seq.next_element::<Entry>()? {
                    v.push(s);
                }
                Ok(RecordSpec::List(v))
            }
        }
        /// One list entry, with its own expectation in messages.
        struct Entry(String);
        impl<'de> Deserialize<'de> for Entry {
            fn deserialize<D: serde::Deserializer<'de>>(
                d: D,
            ) -> std::result::Result<Self, D::Error> {
                struct E;
                impl serde::de::Visitor<'_> for E {
                    type Value = Entry;
                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        f.write_str(
                            "a record file or \"synthetic\" (a string) in the list case.seismic.record",
                        )
                    }
                    fn visit_str<X: serde::de::Error>(
                        self,
                        s: &str,
                    ) -> std::result::Result<Entry, X> {
                        Ok(Entry(s.to_string()))
                    }
                }
                d.deserialize_str(E)
            }
        }
        d.deserialize_any(V)
    }
}

/// `[case.seismic]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeismicSpec {
    /// The ground motion ([`RecordSpec`]): a record path relative to the
    /// input file, `"synthetic"`, or a list of them drawn from per sample.
    pub record: RecordSpec,
    /// Target peak ground acceleration (g), ≥ 0.
    pub pga_g: f64,
    /// `"lateral"` [default] or `"vertical"`.
    #[serde(default)]
    pub direction: SeismicDirection,
    /// `"peak-on-span"` [default], `"random"` or a time (s).
    #[serde(default)]
    pub onset: SeismicOnset,
    /// Parameters of the synthetic motion (with `record = "synthetic"`).
    #[serde(default)]
    pub synthetic: SyntheticParams,
}

/// `[case.bridge]`, selected by `model`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum BridgeSpec {
    /// Simply supported Euler–Bernoulli beam.
    Beam(BeamParams),
    /// The parametric terminal truss bridge.
    ActTruss(Box<ActTrussParams>),
    /// A model written out by the user.
    Explicit(Box<ExplicitModel>),
}

/// Which rail(s) a static point load acts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RailChoice {
    /// Half on each rail.
    #[default]
    Both,
    /// The left rail.
    Left,
    /// The right rail.
    Right,
}

/// `[[case.point_loads]]`: a static point load.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPointLoad {
    /// Line [1].
    #[serde(default = "one")]
    pub line: u32,
    /// Position along the bridge (m).
    pub x: f64,
    /// Vertical force (N), downward positive.
    #[serde(default)]
    pub force: f64,
    /// Lateral force (N), +z.
    #[serde(default)]
    pub lateral_force: f64,
    /// `both` [default], `left` or `right`.
    #[serde(default)]
    pub rail: RailChoice,
}

fn one() -> u32 {
    1
}

/// Running direction of a vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum RunningDirection {
    /// Towards +x.
    #[default]
    #[serde(rename = "+x")]
    PlusX,
    /// Towards −x.
    #[serde(rename = "-x")]
    MinusX,
}

/// A constant force without mass (`model = "moving-force"`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingForceParams {
    /// Force (N), downward positive.
    pub force: f64,
}

/// A mass on a spring and dashpot on one massless wheel
/// (`model = "sprung-mass"`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SprungMassParams {
    /// Mass (kg).
    pub mass: f64,
    /// Spring stiffness (N/m).
    pub stiffness: f64,
    /// Dashpot (N·s/m) [0].
    #[serde(default)]
    pub damping: f64,
}

/// What a vehicle is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum VehicleModel {
    /// A constant force without mass.
    MovingForce(MovingForceParams),
    /// A mass on a spring and dashpot, on one massless wheel.
    SprungMass(SprungMassParams),
    /// The container vehicle preset; any parameter may be overridden.
    ContainerVehicle(Box<ContainerVehicleParams>),
}

/// The keys every vehicle has.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct VehicleCommon {
    speed: f64,
    #[serde(default)]
    entry_position: f64,
    #[serde(default = "one")]
    line: u32,
    #[serde(default)]
    direction: RunningDirection,
    #[serde(default)]
    stop_position: Option<f64>,
    #[serde(default = "default_deceleration")]
    deceleration: f64,
}

fn default_deceleration() -> f64 {
    1.0
}

/// Split a `[[case.vehicles]]` table into the common keys and the model's
/// own, each checked for unknown keys.
pub fn vehicle_from_table(t: &toml::Table, index: usize, file: &Path) -> Result<VehicleSpec> {
    let mut common = toml::Table::new();
    let mut own = toml::Table::new();
    for (k, v) in t {
        if [
            "speed",
            "entry_position",
            "line",
            "direction",
            "stop_position",
            "deceleration",
        ]
        .contains(&k.as_str())
        {
            common.insert(k.clone(), v.clone());
        } else {
            own.insert(k.clone(), v.clone());
        }
    }
    let err = |e: toml::de::Error| VbcvError::Toml {
        file: file.to_path_buf(),
        message: format!("case.vehicles[{index}]: {}", e.message()),
    };
    let c: VehicleCommon = toml::Value::Table(common).try_into().map_err(err)?;
    if !own.contains_key("model") {
        return Err(VbcvError::Toml {
            file: file.to_path_buf(),
            message: format!(
                "case.vehicles[{index}]: missing field `model` (moving-force, sprung-mass or container-vehicle)"
            ),
        });
    }
    let model: VehicleModel = toml::Value::Table(own).try_into().map_err(err)?;
    Ok(VehicleSpec {
        model,
        speed: c.speed,
        entry_position: c.entry_position,
        line: c.line,
        direction: c.direction,
        stop_position: c.stop_position,
        deceleration: c.deceleration,
    })
}

/// `[[case.vehicles]]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VehicleSpec {
    /// The vehicle model and its parameters.
    pub model: VehicleModel,
    /// Speed (m/s), > 0.
    pub speed: f64,
    /// Position of the vehicle's centre along the bridge at t = 0 (m);
    /// 0 = left support, negative = still on the approach.
    #[serde(default)]
    pub entry_position: f64,
    /// Line, 1-based [1].
    #[serde(default = "one")]
    pub line: u32,
    /// `"+x"` [default] or `"-x"`.
    #[serde(default)]
    pub direction: RunningDirection,
    /// Where the vehicle's centre comes to rest (m), if it stops.
    pub stop_position: Option<f64>,
    /// Braking deceleration (m/s²) [1.0] used with `stop_position`.
    pub deceleration: f64,
}

/// Wheel–rail contact model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ContactModel {
    /// The paper's Eq. 3: the wheel follows the rail exactly.
    #[default]
    Kinematic,
    /// Linearised Hertz spring vertically, Kalker creep laterally.
    Elastic,
}

/// `[case.solver.elastic]`: the linearised elastic wheel–rail contact
/// (used with `contact = "elastic"`). Defaults in brackets.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ElasticContactParams {
    /// Linearised Hertz stiffness of one wheel (N/m); default: dP/dδ of
    /// δ = G P^{2/3}, G = 4.57·10⁻⁸ R^{−0.149}, at the static wheel load.
    pub hertz_stiffness: Option<f64>,
    /// Wheel radius R (m) for the Hertz law of vehicles that do not give
    /// one (the container vehicle uses its own `wheel_radius`) [0.42].
    pub wheel_radius: f64,
    /// Kalker's lateral creep coefficient f₂₂ of one wheel (N) [1.0e7].
    pub lateral_creep_coefficient: f64,
    /// Lateral gravitational stiffness of one wheelset (N/m); default
    /// W ε / b with W the axle load, b half the contact-point distance and
    /// ε = `contact_angle_parameter`.
    pub gravitational_stiffness: Option<f64>,
    /// Contact angle parameter ε of the wheel and rail profiles (–) [5.0].
    pub contact_angle_parameter: f64,
    /// Flangeway clearance δ_f of a wheelset (m): the lateral wheel–rail
    /// play before a flange touches its rail [0.0091, Cooperrider's
    /// 0.36 in]. Must be positive.
    pub flange_clearance: f64,
    /// Flange contact stiffness k_f of a wheelset (N/m), acting beyond the
    /// clearance [14.6e6, Cooperrider]; 0 leaves the flange out.
    pub flange_stiffness: f64,
    /// Whether a wheel may lift off its rail [false]: its Hertz spring then
    /// carries compression only, so the wheel load is max(0, P₀ − k_H e)
    /// instead of the linear spring's P₀ − k_H e, which goes negative
    /// (the wheel pulling on the rail) once ΔP/P passes 1 (docs/DESIGN.md
    /// §3.3).
    pub lift_off: bool,
}

impl Default for ElasticContactParams {
    fn default() -> Self {
        Self {
            hertz_stiffness: None,
            wheel_radius: 0.42,
            lateral_creep_coefficient: 1.0e7,
            gravitational_stiffness: None,
            contact_angle_parameter: 5.0,
            flange_clearance: 0.0091,
            flange_stiffness: 14.6e6,
            lift_off: false,
        }
    }
}

/// `[case.solver]`. Defaults in brackets.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SolverParams {
    /// Time step (s) [0.001]; with `step_travel_m`, the largest step.
    pub dt: f64,
    /// The largest distance (m) the fastest vehicle travels in one step
    /// [none: the step is `dt` at every speed]. Given, a case's step is
    /// the smaller of `dt` and this over the vehicles' highest speed
    /// (their speed at entry), resolved when the case is validated, so
    /// that each sweep cell's step follows its own speed. Why: the track
    /// irregularity and the hunting excite the wheels at the speed over
    /// their wavelengths, so a fixed travel per step resolves them alike
    /// at every speed, while `dt` stays the bound that the bridge's modes,
    /// the contact springs and the wind need (docs/DESIGN.md §7.1).
    pub step_travel_m: Option<f64>,
    /// Duration (s); default: until the last vehicle has left the bridge.
    pub duration: Option<f64>,
    /// Number of bridge modes retained; overrides `max_frequency_hz`.
    pub modes: Option<usize>,
    /// Cut-off frequency of the retained bridge modes (Hz) [40].
    pub max_frequency_hz: f64,
    /// Frequency band of the recorded bridge (deck) accelerations (Hz):
    /// they sum the modes up to it. Default: EN 1990 A2.4.4.2.1(4)P, the
    /// greatest of 30 Hz, 1.5 × the first mode's frequency and the third
    /// mode's (docs/DESIGN.md §6). Retain modes at least up to the band
    /// (`max_frequency_hz`), or the accelerations miss part of it.
    pub deck_acceleration_band_hz: Option<f64>,
    /// Gravity (m/s²) [9.80665].
    pub gravity: f64,
    /// Newmark γ [0.5].
    pub newmark_gamma: f64,
    /// Newmark β [0.25].
    pub newmark_beta: f64,
    /// Record every this many steps [1].
    pub output_every: usize,
    /// `kinematic` [default] or `elastic`.
    pub contact: ContactModel,
    /// Parameters of the elastic contact, `[case.solver.elastic]`.
    pub elastic: ElasticContactParams,
    /// Length (m) of the approach rail that shares a wheel's load between
    /// the deck end and the abutment [3.0]: a wheel at distance d beyond
    /// the deck end puts s(d) of its load on the deck end's rail node and
    /// the rest on the abutment, and follows s(d) of that node's
    /// displacement (s: a C² fade from 1 to 0). 0 = the abutment carries
    /// every wheel beyond the deck end.
    pub approach_transition_m: f64,
    /// Length (m) over which the continuous rail bends from the deck end's
    /// slope to the abutment's level, of the order of a rail's bending
    /// length on its support [`beam`: 0, the beam is its own rail and
    /// ends at its support; `act-truss` and `explicit`: 2.0, a crane rail
    /// on elastic pads]. It keeps the wheel's path C¹ across the joint (a
    /// kink is an impulse on a kinematically guided wheelset); the deck
    /// end receives the moment this bending carries, P·r(d)·d for a wheel
    /// at d. 0 = a sharp kink.
    pub approach_rail_bending_m: Option<f64>,
    /// Travel (m) over which each moving wheelset's prescribed relative
    /// displacements (track irregularity and hunting, Eq. 3) fade in from
    /// zero at the start of the run [2.0], by a C² fade of the distance it
    /// has run. The run starts from the static state, which is consistent
    /// with a moving wheel only on a smooth track: without the fade the
    /// wheels start with the profile's slope under them and none of its
    /// velocity, and the contact rings (on `paper_wind` at 20 m/s, 0.5 P₀
    /// of wheel load in the first 0.1 s, still 2.6 % at 0.2–0.3 s when the
    /// front wheelset reaches the joint). The fade should end before the
    /// joint zone (a warning says when it does not); 0 = no fade.
    pub start_fade_m: f64,
    /// The smallest participation share (dimensionless, 0 ≤ x < 1) a mode
    /// below the cut-off must reach to be retained [0.001]: its share of the
    /// static flexibility or of the accelerance at an interface DOF (rails,
    /// mid-span), a bearing's deformation or a chord support, or of the
    /// effective mass of a ground motion
    /// (`solver::coupled::participating_modes`). The truss members' local
    /// modes that nothing excites or reads fall below it and are carried
    /// statically by the residual flexibility; 0 keeps every mode. The
    /// probe's doubled cut-off keeps every mode, so it checks this too.
    pub min_mode_participation: f64,
}

impl SolverParams {
    /// The step (s) for these vehicles: `dt`, or with `step_travel_m` the
    /// smaller of `dt` and the travel over the highest entry speed (a
    /// parked vehicle, or none, leaves `dt`). Idempotent: a case's `dt`
    /// is already its step.
    pub fn step_for(&self, vehicles: &[VehicleSpec]) -> f64 {
        let speed = vehicles.iter().map(|v| v.speed).fold(0.0, f64::max);
        match self.step_travel_m {
            Some(x) if speed > 0.0 => self.dt.min(x / speed),
            _ => self.dt,
        }
    }

    /// The rail's bending length over the joint (m): the given value, or
    /// the bridge model's default (see `approach_rail_bending_m`).
    pub fn rail_bending_m(&self, bridge: &BridgeSpec) -> f64 {
        self.approach_rail_bending_m.unwrap_or(match bridge {
            BridgeSpec::Beam(_) => 0.0,
            BridgeSpec::ActTruss(_) | BridgeSpec::Explicit(_) => 2.0,
        })
    }
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            dt: 0.001,
            step_travel_m: None,
            duration: None,
            modes: None,
            max_frequency_hz: 40.0,
            deck_acceleration_band_hz: None,
            gravity: 9.80665,
            newmark_gamma: 0.5,
            newmark_beta: 0.25,
            output_every: 1,
            contact: ContactModel::Kinematic,
            elastic: ElasticContactParams::default(),
            approach_transition_m: 3.0,
            approach_rail_bending_m: None,
            start_fade_m: 2.0,
            min_mode_participation: 0.001,
        }
    }
}

/// A validated case.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Name for outputs (file stem by default).
    pub name: String,
    /// The file it came from.
    pub source: PathBuf,
    /// The bridge.
    pub bridge: BridgeSpec,
    /// Vehicles.
    pub vehicles: Vec<VehicleSpec>,
    /// Static point loads (each on one rail).
    pub point_loads: Vec<crate::reduction::statics::RailPointLoad>,
    /// Solver settings.
    pub solver: SolverParams,
    /// Base seed for single runs.
    pub seed: u64,
    /// Track irregularity (None = smooth).
    pub track: Option<TrackSpec>,
    /// Hunting parameters.
    pub hunting: HuntingParams,
    /// Wind (None = calm).
    pub wind: Option<WindParams>,
    /// Ground motion (None = no earthquake); `record` resolved against the
    /// input file's folder.
    pub seismic: Option<SeismicSpec>,
    /// Limit overrides from `[limits]`.
    pub limits: crate::safety::LimitOverrides,
}

/// Line count of a bridge spec (for validating vehicles before building).
fn line_count(b: &BridgeSpec) -> usize {
    match b {
        BridgeSpec::Beam(_) => 1,
        BridgeSpec::ActTruss(_) => 2,
        BridgeSpec::Explicit(e) => e.midspan_nodes.len(),
    }
}

/// Parse TOML text into the raw structs; `file` is used in messages.
pub fn parse_raw(text: &str, file: &Path) -> Result<RawFile> {
    toml::from_str::<RawFile>(text).map_err(|e| VbcvError::Toml {
        file: file.to_path_buf(),
        message: toml_message(&e, text),
    })
}

/// The TOML error with its line and column spelled out.
fn toml_message(e: &toml::de::Error, text: &str) -> String {
    let msg = e.message().to_string();
    match e.span() {
        Some(span) => {
            // Serde reports an unknown key of a tagged table at the table's
            // header; point at the key's own line when it can be found.
            let mut start = span.start.min(text.len());
            if let Some(key) = msg
                .strip_prefix("unknown field `")
                .and_then(|r| r.split('`').next())
            {
                let mut offset = start;
                for line in text[start..].split_inclusive('\n') {
                    let t = line.trim_start();
                    if t.strip_prefix(key)
                        .is_some_and(|r| r.trim_start().starts_with('='))
                    {
                        start = offset + (line.len() - t.len());
                        break;
                    }
                    offset += line.len();
                }
            }
            let before = &text[..start];
            let line = before.matches('\n').count() + 1;
            let col = before
                .rsplit('\n')
                .next()
                .map(|l| l.chars().count())
                .unwrap_or(0)
                + 1;
            let src = text.lines().nth(line - 1).unwrap_or("").trim();
            format!("line {line}, column {col}: {msg} (at `{src}`)")
        }
        None => msg,
    }
}

/// Validate a raw case.
pub fn validate_case(raw: RawCase, file: &Path) -> Result<Case> {
    let f = |r: Refusal| r.in_file(file);
    match &raw.bridge {
        BridgeSpec::Beam(b) => b.validate("case.bridge").map_err(f)?,
        BridgeSpec::ActTruss(a) => a.validate("case.bridge").map_err(f)?,
        BridgeSpec::Explicit(e) => {
            e.build("case.bridge").map_err(f)?;
        }
    }
    let lines = line_count(&raw.bridge);
    validate_solver(&raw.solver, file)?;
    let vehicles = raw
        .vehicles
        .iter()
        .enumerate()
        .map(|(i, t)| vehicle_from_table(t, i, file))
        .collect::<Result<Vec<_>>>()?;
    validate_vehicles(&vehicles, lines, file)?;
    let mut solver = raw.solver;
    solver.dt = solver.step_for(&vehicles);
    let point_loads = validate_point_loads(&raw.point_loads, lines, file)?;
    let name = raw.name.clone().unwrap_or_else(|| {
        file.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "case".into())
    });
    let base = file.parent().map(Path::to_path_buf).unwrap_or_default();
    let track = validate_track(raw.track.clone(), &base, file)?;
    if let Some(w) = &raw.wind {
        w.validate()
            .map_err(|e| Refusal::new("case.wind", "(see reason)", e.to_string()).in_file(file))?;
    }
    let seismic = validate_seismic(raw.seismic.clone(), &base, file)?;
    Ok(Case {
        name,
        source: file.to_path_buf(),
        bridge: raw.bridge,
        vehicles,
        point_loads,
        solver,
        seed: raw.seed,
        track,
        hunting: raw.hunting,
        wind: raw.wind,
        seismic,
        limits: crate::safety::LimitOverrides::default(),
    })
}

/// `[case.solver]`: positive steps and frequencies, the elastic contact's
/// constants, and an unconditionally stable Newmark (γ, β).
fn validate_solver(s: &SolverParams, file: &Path) -> Result<()> {
    let pos = |k: &str, v: f64| {
        if v > 0.0 && v.is_finite() {
            Ok(())
        } else {
            Err(
                Refusal::new(format!("case.solver.{k}"), v, "must be positive and finite")
                    .in_file(file),
            )
        }
    };
    pos("dt", s.dt)?;
    if let Some(x) = s.step_travel_m {
        pos("step_travel_m", x)?;
    }
    let e = &s.elastic;
    for (k, v) in [
        ("hertz_stiffness", e.hertz_stiffness),
        ("wheel_radius", Some(e.wheel_radius)),
        (
            "lateral_creep_coefficient",
            Some(e.lateral_creep_coefficient),
        ),
        ("gravitational_stiffness", e.gravitational_stiffness),
        ("contact_angle_parameter", Some(e.contact_angle_parameter)),
    ] {
        if let Some(v) = v
            && !(v > 0.0 && v.is_finite())
        {
            return Err(Refusal::new(
                format!("case.solver.elastic.{k}"),
                v,
                "must be positive and finite",
            )
            .in_file(file));
        }
    }
    if !(e.flange_clearance > 0.0 && e.flange_clearance.is_finite()) {
        return Err(Refusal::new(
            "case.solver.elastic.flange_clearance",
            e.flange_clearance,
            "must be positive and finite (m)",
        )
        .in_file(file));
    }
    if !(e.flange_stiffness >= 0.0 && e.flange_stiffness.is_finite()) {
        return Err(Refusal::new(
            "case.solver.elastic.flange_stiffness",
            e.flange_stiffness,
            "must be zero (no flange) or positive, and finite (N/m)",
        )
        .in_file(file));
    }
    for (k, v) in [
        ("approach_transition_m", s.approach_transition_m),
        (
            "approach_rail_bending_m",
            s.approach_rail_bending_m.unwrap_or(0.0),
        ),
        ("start_fade_m", s.start_fade_m),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(Refusal::new(
                format!("case.solver.{k}"),
                v,
                "must be zero or positive and finite (m)",
            )
            .in_file(file));
        }
    }
    if !(s.min_mode_participation >= 0.0 && s.min_mode_participation < 1.0) {
        return Err(Refusal::new(
            "case.solver.min_mode_participation",
            s.min_mode_participation,
            "must be at least 0 and below 1 (a share; 0 keeps every mode below the cut-off)",
        )
        .in_file(file));
    }
    pos("gravity", s.gravity)?;
    pos("max_frequency_hz", s.max_frequency_hz)?;
    if let Some(b) = s.deck_acceleration_band_hz {
        pos("deck_acceleration_band_hz", b)?;
    }
    if let Some(d) = s.duration {
        pos("duration", d)?;
    }
    if s.modes == Some(0) {
        return Err(Refusal::new("case.solver.modes", 0, "at least one mode").in_file(file));
    }
    if s.output_every == 0 {
        return Err(
            Refusal::new("case.solver.output_every", 0, "must be at least 1").in_file(file),
        );
    }
    if !(s.newmark_gamma >= 0.5 && s.newmark_beta >= 0.25 * (0.5 + s.newmark_gamma).powi(2) - 1e-12)
    {
        return Err(Refusal::new(
        "case.solver.newmark_beta",
        s.newmark_beta,
        format!(
            "Newmark is unconditionally stable only for γ ≥ 1/2 and β ≥ (γ + 1/2)²/4 = {:.4} (γ = {})",
            0.25 * (0.5 + s.newmark_gamma).powi(2),
            s.newmark_gamma
        ),
    )
    .in_file(file));
    }
    Ok(())
}

/// `[[case.vehicles]]` after parsing: speed, line, stopping, entry and the
/// model's own parameters.
fn validate_vehicles(vehicles: &[VehicleSpec], lines: usize, file: &Path) -> Result<()> {
    let f = |r: Refusal| r.in_file(file);
    for (i, v) in vehicles.iter().enumerate() {
        let k = |f: &str| format!("case.vehicles[{i}].{f}");
        if !(v.speed > 0.0 && v.speed.is_finite()) {
            return Err(Refusal::new(
                k("speed"),
                v.speed,
                "must be positive (m/s); use direction = \"-x\" to run the other way",
            )
            .in_file(file));
        }
        if v.line == 0 || v.line as usize > lines {
            return Err(Refusal::new(
                k("line"),
                v.line,
                format!("the bridge has {lines} line(s), numbered from 1"),
            )
            .in_file(file));
        }
        if let Some(x) = v.stop_position
            && !(x.is_finite() && v.deceleration > 0.0 && v.deceleration.is_finite())
        {
            return Err(Refusal::new(
                k("deceleration"),
                v.deceleration,
                "a stopping vehicle needs a positive, finite deceleration (m/s²) and stop_position",
            )
            .in_file(file));
        }
        if !v.entry_position.is_finite() {
            return Err(
                Refusal::new(k("entry_position"), v.entry_position, "must be finite").in_file(file),
            );
        }
        match &v.model {
            VehicleModel::MovingForce(MovingForceParams { force }) => {
                if !force.is_finite() {
                    return Err(Refusal::new(k("force"), force, "must be finite").in_file(file));
                }
            }
            VehicleModel::SprungMass(SprungMassParams {
                mass,
                stiffness,
                damping,
            }) => {
                for (n, x) in [("mass", *mass), ("stiffness", *stiffness)] {
                    if !(x > 0.0 && x.is_finite()) {
                        return Err(
                            Refusal::new(k(n), x, "must be positive and finite").in_file(file)
                        );
                    }
                }
                if !(*damping >= 0.0 && damping.is_finite()) {
                    return Err(
                        Refusal::new(k("damping"), damping, "must be zero or positive")
                            .in_file(file),
                    );
                }
            }
            VehicleModel::ContainerVehicle(p) => {
                p.validate(&format!("case.vehicles[{i}]")).map_err(f)?
            }
        }
    }
    Ok(())
}

/// `[[case.point_loads]]`: each load on an existing line, finite, split
/// between the rails it names.
fn validate_point_loads(
    raw: &[RawPointLoad],
    lines: usize,
    file: &Path,
) -> Result<Vec<crate::reduction::statics::RailPointLoad>> {
    let mut point_loads = Vec::new();
    for (i, p) in raw.iter().enumerate() {
        let k = |f: &str| format!("case.point_loads[{i}].{f}");
        if p.line == 0 || p.line as usize > lines {
            return Err(
                Refusal::new(k("line"), p.line, format!("the bridge has {lines} line(s)"))
                    .in_file(file),
            );
        }
        for (n, x) in [
            ("x", p.x),
            ("force", p.force),
            ("lateral_force", p.lateral_force),
        ] {
            if !x.is_finite() {
                return Err(Refusal::new(k(n), x, "must be finite").in_file(file));
            }
        }
        let sides: &[(RailSide, f64)] = match p.rail {
            RailChoice::Both => &[(RailSide::Left, 0.5), (RailSide::Right, 0.5)],
            RailChoice::Left => &[(RailSide::Left, 1.0)],
            RailChoice::Right => &[(RailSide::Right, 1.0)],
        };
        for &(side, share) in sides {
            point_loads.push(crate::reduction::statics::RailPointLoad {
                line: p.line,
                side,
                x: p.x,
                vertical: p.force * share,
                lateral: p.lateral_force * share,
            });
        }
    }
    Ok(point_loads)
}

/// `[case.track]`: the band of a standard spectrum, positive steps, the
/// shapes, and a profile file resolved against the case's folder.
fn validate_track(
    mut track: Option<TrackSpec>,
    base: &Path,
    file: &Path,
) -> Result<Option<TrackSpec>> {
    if let Some(t) = &mut track {
        if t.irregularity == IrregularityKind::China60kgSeamless {
            crate::excitation::track::validate_band(
                &crate::excitation::track::CHINA_60KG_SEAMLESS,
                t.band_wavelength_m,
            )
            .map_err(|e| {
                Refusal::new(
                    "case.track.band_wavelength_m",
                    format!("{:?}", t.band_wavelength_m),
                    e.to_string(),
                )
                .in_file(file)
            })?;
        }
        for (k, v) in [("dx", t.dx), ("scale", t.scale)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Refusal::new(
                    format!("case.track.{k}"),
                    v,
                    "must be positive and finite",
                )
                .in_file(file));
            }
        }
        for (i, sh) in t.shapes.iter().enumerate() {
            sh.validate(i, file)?;
        }
        if let Some(p) = &t.profile_csv {
            let resolved = base.join(p);
            if !resolved.is_file() {
                return Err(Refusal::new(
                    "case.track.profile_csv",
                    p.display(),
                    format!("no such file: {}", resolved.display()),
                )
                .in_file(file));
            }
            t.profile_csv = Some(resolved);
        }
    }
    Ok(track)
}

/// `[case.seismic]`: the PGA, the records (resolved against the case's
/// folder, or the synthetic generator's parameters) and the onset.
fn validate_seismic(
    mut seismic: Option<SeismicSpec>,
    base: &Path,
    file: &Path,
) -> Result<Option<SeismicSpec>> {
    if let Some(s) = &mut seismic {
        if !(s.pga_g >= 0.0 && s.pga_g.is_finite()) {
            return Err(Refusal::new(
                "case.seismic.pga_g",
                s.pga_g,
                "must be zero or positive (g)",
            )
            .in_file(file));
        }
        if s.record.entries().is_empty() {
            return Err(Refusal::new(
                "case.seismic.record",
                "[]",
                "an empty list: give at least one record file (or \"synthetic\")",
            )
            .in_file(file));
        }
        let list = matches!(s.record, RecordSpec::List(_));
        for (i, entry) in s.record.entries_mut().iter_mut().enumerate() {
            let key = if list {
                format!("case.seismic.record[{i}]")
            } else {
                "case.seismic.record".to_string()
            };
            if entry == SYNTHETIC {
                s.synthetic.validate().map_err(|e| {
                    Refusal::new("case.seismic.synthetic", "(see reason)", e.to_string())
                        .in_file(file)
                })?;
                continue;
            }
            let resolved = base.join(&*entry);
            if !resolved.is_file() {
                return Err(Refusal::new(
                    key,
                    &*entry,
                    format!("no such file: {}", resolved.display()),
                )
                .in_file(file));
            }
            *entry = resolved.to_string_lossy().into_owned();
        }
        if let SeismicOnset::Time(t) = s.onset
            && !t.is_finite()
        {
            return Err(Refusal::new("case.seismic.onset", t, "must be finite").in_file(file));
        }
    }
    Ok(seismic)
}

/// Read, parse and validate a case file.
pub fn load_case(path: &Path) -> Result<Case> {
    let text = std::fs::read_to_string(path).map_err(|source| VbcvError::Input {
        path: path.to_path_buf(),
        source,
    })?;
    let raw = parse_raw(&text, path)?;
    let mut case = validate_case(raw.case, path)?;
    crate::safety::Limits::resolve(1.0, &raw.limits).map_err(|r| r.in_file(path))?;
    case.limits = raw.limits;
    Ok(case)
}

/// Parse and validate a case from TOML text (tests, examples).
pub fn case_from_str(text: &str, name: &str) -> Result<Case> {
    let p = PathBuf::from(name);
    let raw = parse_raw(text, &p)?;
    let mut case = validate_case(raw.case, &p)?;
    crate::safety::Limits::resolve(1.0, &raw.limits).map_err(|r| r.in_file(&p))?;
    case.limits = raw.limits;
    Ok(case)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_takes_a_string_or_a_list_and_serializes_back_the_same() {
        #[derive(Deserialize)]
        struct T {
            record: RecordSpec,
        }
        let one: T = toml::from_str("record = \"a.AT2\"").unwrap();
        assert_eq!(one.record, RecordSpec::One("a.AT2".into()));
        assert!(!one.record.varies_per_sample());
        let list: T = toml::from_str("record = [\"a.AT2\", \"synthetic\"]").unwrap();
        assert_eq!(list.record.entries(), ["a.AT2", "synthetic"]);
        assert!(list.record.varies_per_sample());
        let synth: T = toml::from_str("record = \"synthetic\"").unwrap();
        assert!(synth.record.varies_per_sample());
        // A single record serializes as the string it was (so the case's
        // JSON, e.g. in `vbcv similitude`, is unchanged).
        assert_eq!(serde_json::to_string(&one.record).unwrap(), "\"a.AT2\"");
        assert_eq!(
            serde_json::to_string(&list.record).unwrap(),
            "[\"a.AT2\",\"synthetic\"]"
        );
        let e = toml::from_str::<T>("record = 3").err().unwrap().to_string();
        assert!(e.contains("a record file"), "{e}");
        let e = toml::from_str::<T>("record = [\"a\", 3]")
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("a record file") && e.contains("in the list"),
            "{e}"
        );
        // The single string draws nothing; the empty list has no entry.
        let key = crate::excitation::seeding::SampleKey::single(1, 0);
        assert_eq!(one.record.entry_for(&key), Some("a.AT2"));
        assert_eq!(RecordSpec::List(vec![]).entry_for(&key), None);
    }
}
