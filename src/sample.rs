//! One Monte Carlo sample of every excitation of a case (docs/DESIGN.md §4).
//!
//! [`draw_excitations`] turns a validated [`Case`], the [`ExcitationGeometry`]
//! (where and when excitations are needed) and a [`SampleKey`] into an
//! [`ExcitationSample`]: the rail profiles of every line, the hunting of every
//! container-vehicle wheelset, the turbulent wind field and the scaled,
//! time-placed ground motion.
//!
//! # Seeding
//!
//! Every random draw comes from `key.stream(purpose)` with the purposes of
//! [`crate::excitation::seeding`]:
//!
//! | excitation | stream |
//! |---|---|
//! | profile `row` (0…3, [`RailProfile`] order) of line `n` (1-based) | `TrackIrregularity(4·(n − 1) + row)` |
//! | hunting of wheelset `k` (index in [`ExcitationGeometry::wheelsets`]) | `Hunting(k)` |
//! | wind (both components, all points) | `Wind` |
//! | synthetic ground motion | `SyntheticGroundMotion` |
//! | random seismic onset | `SeismicOnset` |
//! | the entry of a ground-motion list (`record = [..]`) | `GroundMotionRecord` |
//!
//! Each purpose owns its stream, so changing one excitation's parameters (and
//! with them the number of draws it makes) never changes another's draws: a
//! different mean wind speed leaves the rail profiles and the hunting
//! bit-identical. A sample depends on nothing but `(case, geometry, key)`.
//!
//! # Seismic onset
//!
//! The record's own time 0 is placed at run time [`ScaledGroundMotion::onset`]:
//!
//! * `"peak-on-span"`: the strongest shaking
//!   ([`GroundMotion::strongest_shaking_time`]) falls at the middle of
//!   [`ExcitationGeometry::on_span_window`] (the paper's "starting point
//!   properly selected", §4.3);
//! * `"random"`: the run time of the strongest shaking is drawn uniformly in
//!   the on-span window, as `lo + u (hi − lo)`, `u ~ U[0, 1)` from the stream
//!   `SeismicOnset`;
//! * a number `t`: the record's `t = 0` sits at run time `t` (s).

use std::path::{Path, PathBuf};

use rand::RngExt;

use crate::error::VbcvError;
use crate::excitation::hunting::{
    HuntingDraw, HuntingError, bogie_hunting_wavelength, draw_hunting, klingel_wavelength,
};
use crate::excitation::seeding::{Purpose, SampleKey};
use crate::excitation::seismic::{
    GroundMotion, SeismicError, read_at2, read_two_column, synthetic_ground_motion,
};
use crate::excitation::track::{
    IrregularityParams, RailProfile, RailProfiles, TrackError, read_profile_csv,
    sample_analytic_profiles, simulate_rail_profiles,
};
use crate::excitation::wind::{WindError, WindField, WindPoint, WindSpectrumCache};
use crate::input::{
    BridgeSpec, Case, IrregularityKind, OnsetRule, RunningDirection, SYNTHETIC, SeismicDirection,
    SeismicOnset, VehicleModel,
};
use crate::model::vehicle::ContainerVehicleParams;
use crate::solver::coupled::PRESCRIBED_DIFFERENCE_STEP_M;

/// Largest spacing of the deck wind points of [`ExcitationGeometry::from_case`], m.
pub const WIND_POINT_SPACING: f64 = 2.7;

/// Where and when excitations are needed, from the bridge and the vehicles.
///
/// Build it with [`ExcitationGeometry::from_case`], or field by field (tests,
/// other layouts).
#[derive(Clone, Debug, PartialEq)]
pub struct ExcitationGeometry {
    /// Number of lines of the bridge; rail profiles are drawn for lines
    /// `1..=lines`.
    pub lines: u32,
    /// Extent `(x_start, x_end)` of the rail profiles, m, in the bridge's x
    /// (0 = left support): every position a wheel reaches during the run
    /// (approach, span, exit).
    pub x_range: (f64, f64),
    /// The wind simulation points, in a fixed order (the order fixes the
    /// sample). [`ExcitationGeometry::from_case`] puts the deck points first
    /// (along the span at the deck height), then one point at the vehicle
    /// height at each of the same x.
    pub wind_points: Vec<WindPoint>,
    /// The coupled run window `(0, duration)`, s. The wind field starts
    /// earlier, at `t_range.0 − pre_run` (the stationary start, §4.2).
    pub t_range: (f64, f64),
    /// One entry per wheelset of every container vehicle, in global order
    /// (vehicles in input order, each leading axle first); the index is the
    /// `k` of `Purpose::Hunting(k)`.
    pub wheelsets: Vec<WheelsetGeometry>,
    /// Span of the bridge, m.
    pub span: f64,
    /// Run-time interval `(t_on, t_off)`, s, in which vehicles are on the span
    /// (for the seismic onset).
    pub on_span_window: (f64, f64),
}

/// The kinematic hunting wavelengths of one wheelset (paper Eq. 4), m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelsetGeometry {
    /// Klingel's wavelength of the free wheelset, `L_w = 2π √(b r₀ / λ)`, m.
    pub klingel_wavelength: f64,
    /// Wavelength of the wheelset held in a rigid bogie,
    /// `L_t = L_w √(1 + (a/b)²)`, m.
    pub bogie_wavelength: f64,
}

impl ExcitationGeometry {
    /// The hunting wavelengths of a container-vehicle wheelset: `L_w` with
    /// `b = contact_point_distance / 2`, `r₀ = wheel_radius`, `λ = conicity`,
    /// and `L_t` with `a = half_wheelbase`. For the preset (b = 0.7465 m,
    /// r₀ = 0.42 m, λ = 0.05, a = 1.0 m): 15.734 m and 26.302 m.
    pub fn wheelset_from_params(p: &ContainerVehicleParams) -> WheelsetGeometry {
        let b = 0.5 * p.contact_point_distance;
        let l_w = klingel_wavelength(b, p.wheel_radius, p.conicity);
        WheelsetGeometry {
            klingel_wavelength: l_w,
            bogie_wavelength: bogie_hunting_wavelength(l_w, b, p.half_wheelbase),
        }
    }

    /// The geometry of a validated case, without building the bridge model:
    ///
    /// * `span` from `[case.bridge]`; `lines`: 1 for a beam, 2 for the
    ///   act-truss, one per mid-span node for an explicit model;
    /// * vehicles: the centre of a vehicle is at `entry_position ± speed·t`
    ///   (sign of `direction`); a container vehicle's wheels sit at
    ///   [`ContainerVehicleParams::axle_offsets`] from its centre (leading
    ///   axle first, ahead in the running direction), the other models have
    ///   one contact point at the centre;
    /// * `t_range = (0, duration)`: `case.solver.duration`, or else the time
    ///   at which the last wheel of the last vehicle leaves the span
    ///   (refused when that never happens);
    /// * `x_range`: the hull of the span `[0, L]` and of every wheel position
    ///   during `t_range`;
    /// * `on_span_window`: from the first instant a wheel is on `[0, L]` to
    ///   the last, over all vehicles, clipped to `t_range` (`t_range` itself
    ///   when no wheel is ever on the span);
    /// * `wind_points` (only with `[case.wind]`): `n + 1` deck points at
    ///   `x = i L / n`, `n` the smallest even number `≥ L / 2.7 m`
    ///   ([`WIND_POINT_SPACING`]; even, so that one point is at mid-span), at
    ///   the deck height, followed by `n + 1` points at the vehicle height at
    ///   the same x (for the default 32.4 m span: 13 + 13 points, 2.7 m
    ///   apart, one per truss panel);
    /// * `wheelsets`: four per container vehicle
    ///   ([`Self::wheelset_from_params`]).
    pub fn from_case(case: &Case) -> Result<Self, VbcvError> {
        let invalid = |key: &str, value: String, reason: String| VbcvError::Invalid {
            file: case.source.clone(),
            key: key.to_string(),
            value,
            reason,
        };
        let (span, lines) = match &case.bridge {
            BridgeSpec::Beam(b) => (b.span, 1u32),
            BridgeSpec::ActTruss(a) => (a.span, 2),
            BridgeSpec::Explicit(e) => (e.span, e.midspan_nodes.len().max(1) as u32),
        };
        if !(span > 0.0 && span.is_finite()) {
            return Err(invalid(
                "case.bridge.span",
                span.to_string(),
                "must be positive and finite (m)".into(),
            ));
        }
        // Contact points of each vehicle: (x at t = 0 of each wheel, signed
        // speed).
        struct Wheels {
            x0: Vec<f64>,
            velocity: f64,
        }
        let mut vehicles = Vec::with_capacity(case.vehicles.len());
        let mut wheelsets = Vec::new();
        for v in &case.vehicles {
            let sign = match v.direction {
                RunningDirection::PlusX => 1.0,
                RunningDirection::MinusX => -1.0,
            };
            let offsets: Vec<f64> = match &v.model {
                VehicleModel::ContainerVehicle(p) => {
                    let ws = Self::wheelset_from_params(p);
                    wheelsets.extend(std::iter::repeat_n(ws, 4));
                    p.axle_offsets().to_vec()
                }
                _ => vec![0.0],
            };
            vehicles.push(Wheels {
                x0: offsets
                    .iter()
                    .map(|o| v.entry_position + sign * o)
                    .collect(),
                velocity: sign * v.speed,
            });
        }
        let duration = match case.solver.duration {
            Some(d) => d,
            None => {
                // Last instant at which any wheel is on [0, L].
                let mut t_end: f64 = 0.0;
                for w in &vehicles {
                    for &x0 in &w.x0 {
                        let t_leave = if w.velocity > 0.0 {
                            (span - x0) / w.velocity
                        } else {
                            x0 / -w.velocity
                        };
                        t_end = t_end.max(t_leave);
                    }
                }
                if !(t_end > 0.0 && t_end.is_finite()) {
                    return Err(invalid(
                        "case.solver.duration",
                        "(not given)".into(),
                        "no vehicle crosses the span, so the run length cannot be derived: \
                         give case.solver.duration (s)"
                            .into(),
                    ));
                }
                t_end
            }
        };
        let t_range = (0.0, duration);
        let (mut x_lo, mut x_hi) = (0.0f64, span);
        let mut window: Option<(f64, f64)> = None;
        for w in &vehicles {
            for &x0 in &w.x0 {
                let x1 = x0 + w.velocity * duration;
                x_lo = x_lo.min(x0.min(x1));
                x_hi = x_hi.max(x0.max(x1));
                // Times at which this wheel is on [0, L].
                let (ta, tb) = ((0.0 - x0) / w.velocity, (span - x0) / w.velocity);
                let (on, off) = (ta.min(tb).max(0.0), ta.max(tb).min(duration));
                if on <= off {
                    window = Some(match window {
                        Some((a, b)) => (a.min(on), b.max(off)),
                        None => (on, off),
                    });
                }
            }
        }
        let wind_points = match &case.wind {
            Some(wp) => {
                // An even number of intervals puts a point at mid-span.
                let n = (span / WIND_POINT_SPACING).ceil().max(1.0) as usize;
                let n = n + n % 2;
                let xs: Vec<f64> = (0..=n).map(|i| span * i as f64 / n as f64).collect();
                xs.iter()
                    .map(|&x| WindPoint {
                        x,
                        height: wp.deck_height,
                    })
                    .chain(xs.iter().map(|&x| WindPoint {
                        x,
                        height: wp.vehicle_height,
                    }))
                    .collect()
            }
            None => Vec::new(),
        };
        Ok(Self {
            lines,
            x_range: (x_lo, x_hi),
            wind_points,
            t_range,
            wheelsets,
            span,
            on_span_window: window.unwrap_or(t_range),
        })
    }
}

/// All excitations of one Monte Carlo sample of a case.
#[derive(Clone, Debug, PartialEq)]
pub struct ExcitationSample {
    /// The sample's identity.
    pub key: SampleKey,
    /// Rail profiles per line (index = line − 1), in metres, over
    /// [`ExcitationGeometry::x_range`] widened on each side by
    /// [`PRESCRIBED_DIFFERENCE_STEP_M`] and two samples (the stepper's
    /// differences and interpolation reach that far): the random profile of `[case.track]`
    /// (zeros for `irregularity = "none"`) plus `profile_csv` when given;
    /// zeros (a smooth track) without `[case.track]`.
    pub rails: Vec<RailProfiles>,
    /// Hunting draw per wheelset of [`ExcitationGeometry::wheelsets`]
    /// (amplitude 0 when `case.hunting.enabled = false`; phase and
    /// wavelength are still drawn). Only the draws of each bogie's leading
    /// wheelset act: the trailing one follows it
    /// ([`crate::excitation::hunting::acting_draw`]).
    pub hunting: Vec<HuntingDraw>,
    /// The wind field over `[t_range.0 − pre_run, t_range.1]` at
    /// [`ExcitationGeometry::wind_points`]; `None` without `[case.wind]`.
    pub wind: Option<WindField>,
    /// The ground motion; `None` without `[case.seismic]`.
    pub ground: Option<ScaledGroundMotion>,
}

/// A ground-motion record scaled to the target PGA and placed in run time.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaledGroundMotion {
    /// The record, scaled so that its peak |a| is `pga_g · g` exactly, m/s².
    pub motion: GroundMotion,
    /// Direction of the uniform support excitation.
    pub direction: SeismicDirection,
    /// Run time (s) at which the record's own `t = 0` sits (negative: the
    /// record started before the run).
    pub onset: f64,
}

impl ScaledGroundMotion {
    /// Ground acceleration at run time `t_run` (s), m/s², linearly
    /// interpolated; 0 before the record starts and after it ends.
    pub fn acceleration_at(&self, t_run: f64) -> f64 {
        self.motion.at(t_run - self.onset)
    }

    /// Run time of the strongest shaking (the first sample of largest |a|), s.
    pub fn peak_run_time(&self) -> f64 {
        self.onset + self.motion.strongest_shaking_time()
    }

    /// Run time of the record's last sample, s.
    pub fn end_run_time(&self) -> f64 {
        self.onset + self.motion.duration()
    }
}

/// Draws every excitation of `case` for sample `key` (module documentation
/// for the streams and the onset rules).
///
/// Errors name the input key at fault, in the case's file:
/// `case.track.*` (band, dx, scale, `profile_csv`), `case.hunting.*`,
/// `case.wind.*`, `case.seismic.record` (unreadable or malformed record),
/// `case.seismic.pga_g`, `case.seismic.synthetic.*`, and `geometry.*` for a
/// geometry that cannot be used (empty x or time range, no wind points, an
/// inverted on-span window).
pub fn draw_excitations(
    case: &Case,
    geometry: &ExcitationGeometry,
    key: SampleKey,
) -> Result<ExcitationSample, VbcvError> {
    draw_excitations_cached(case, geometry, key, &WindSpectrumCache::new())
}

/// [`draw_excitations`] with the wind's spectral factorization taken from
/// (or, on first use, put into) `wind_cache`, so that the samples of a
/// sweep build it once per distinct wind input instead of once each. The
/// sample is bit-identical to [`draw_excitations`]'s.
pub fn draw_excitations_cached(
    case: &Case,
    geometry: &ExcitationGeometry,
    key: SampleKey,
    wind_cache: &WindSpectrumCache,
) -> Result<ExcitationSample, VbcvError> {
    let invalid = |key: &str, value: String, reason: String| VbcvError::Invalid {
        file: case.source.clone(),
        key: key.to_string(),
        value,
        reason,
    };
    let rails = draw_rails(case, geometry, &key)?;

    let n_ws = geometry.wheelsets.len();
    if u32::try_from(n_ws).is_err() {
        return Err(invalid(
            "geometry.wheelsets",
            n_ws.to_string(),
            "too many wheelsets".into(),
        ));
    }
    let hunting = geometry
        .wheelsets
        .iter()
        .enumerate()
        .map(|(k, ws)| {
            draw_hunting(
                &case.hunting,
                ws.klingel_wavelength,
                ws.bogie_wavelength,
                &key,
                k as u32,
            )
            .map_err(|e| hunting_error(case, k, e))
        })
        .collect::<Result<Vec<_>, _>>()?;

    let wind = match &case.wind {
        Some(params) => {
            let (t0, t1) = geometry.t_range;
            let t_start = t0 - params.pre_run;
            let field = wind_cache
                .get(params, &geometry.wind_points, t_start, t1)
                .and_then(|spectrum| spectrum.simulate(t_start, t1, &key))
                .map_err(|e| wind_error(case, geometry, e))?;
            Some(field)
        }
        None => None,
    };

    let ground = match &case.seismic {
        Some(spec) => {
            let entry = spec.record.entry_for(&key).ok_or_else(|| {
                invalid(
                    "case.seismic.record",
                    "[]".into(),
                    "an empty list: give at least one record".into(),
                )
            })?;
            let motion = if entry == SYNTHETIC {
                synthetic_ground_motion(&spec.synthetic, spec.pga_g, &key)
                    .map_err(|e| seismic_error(case, entry, e))?
            } else {
                let path = PathBuf::from(entry);
                read_record(&path)
                    .and_then(|m| m.scaled_to_pga(spec.pga_g))
                    .map_err(|e| seismic_error(case, entry, e))?
            };
            let (lo, hi) = geometry.on_span_window;
            let needs_window = !matches!(spec.onset, SeismicOnset::Time(_));
            if needs_window && !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(invalid(
                    "geometry.on_span_window",
                    format!("({lo}, {hi})"),
                    "must be a finite interval (t_on ≤ t_off, s) to place the ground motion".into(),
                ));
            }
            let t_peak = motion.strongest_shaking_time();
            let onset = match spec.onset {
                SeismicOnset::Named(OnsetRule::PeakOnSpan) => {
                    motion.onset_for_peak_at(0.5 * (lo + hi))
                }
                SeismicOnset::Named(OnsetRule::Random) => {
                    let u: f64 = key.stream(Purpose::SeismicOnset).random();
                    (lo + u * (hi - lo)) - t_peak
                }
                SeismicOnset::Time(t) => t,
            };
            Some(ScaledGroundMotion {
                motion,
                direction: spec.direction,
                onset,
            })
        }
        None => None,
    };

    Ok(ExcitationSample {
        key,
        rails,
        hunting,
        wind,
        ground,
    })
}

/// The ground motion of sample `key` as `samples.parquet` names it
/// (docs/DESIGN.md §10.1): the drawn record's file name, `"synthetic"`, or
/// an empty string without `[case.seismic]` (no earthquake). The same
/// choice as [`draw_excitations`] makes, without reading the record.
pub fn record_label(case: &Case, key: &SampleKey) -> String {
    let Some(entry) = case.seismic.as_ref().and_then(|s| s.record.entry_for(key)) else {
        return String::new();
    };
    if entry == SYNTHETIC {
        return SYNTHETIC.to_string();
    }
    Path::new(entry)
        .file_name()
        .map_or_else(|| entry.to_string(), |f| f.to_string_lossy().into_owned())
}

/// Reads a record: PEER `.AT2` by extension (any case), else two columns.
pub fn read_record(path: &Path) -> Result<GroundMotion, SeismicError> {
    let is_at2 = path
        .extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("at2"));
    if is_at2 {
        read_at2(path)
    } else {
        read_two_column(path)
    }
}

/// The rail profiles of every line.
fn draw_rails(
    case: &Case,
    geometry: &ExcitationGeometry,
    key: &SampleKey,
) -> Result<Vec<RailProfiles>, VbcvError> {
    // The stepper differences r over x ± h and interpolates it over four
    // samples, so the profiles reach h and two samples beyond every wheel
    // position: a profile that ended at the front wheels' last position
    // gave the last step a kink (r clamped beyond the end, a spurious
    // r̈ = v² r′ / h), a wheel-load kick of 0.5 P₀ at 20 m/s.
    let dx = case
        .track
        .as_ref()
        .map_or(IrregularityParams::default().dx, |t| t.dx);
    let margin = PRESCRIBED_DIFFERENCE_STEP_M + 2.0 * dx;
    let (x0, x1) = (geometry.x_range.0 - margin, geometry.x_range.1 + margin);
    let Some(track) = &case.track else {
        let zeros = sample_analytic_profiles(&[], x0, x1, IrregularityParams::default().dx)
            .map_err(|e| track_error(case, e))?;
        return Ok(vec![zeros; geometry.lines as usize]);
    };
    let params = IrregularityParams {
        band_wavelength_m: track.band_wavelength_m,
        dx: track.dx,
        scale: track.scale,
    };
    let measured = match &track.profile_csv {
        Some(p) => Some(read_profile_csv(p).map_err(|e| track_error(case, e))?),
        None => None,
    };
    let mut rails = Vec::with_capacity(geometry.lines as usize);
    for line in 0..geometry.lines {
        let mut r = match track.irregularity {
            IrregularityKind::China60kgSeamless => {
                simulate_rail_profiles(&params, x0, x1, key, line)
                    .map_err(|e| track_error(case, e))?
            }
            IrregularityKind::None => sample_analytic_profiles(&[], x0, x1, params.dx)
                .map_err(|e| track_error(case, e))?,
        };
        if !track.shapes.is_empty() {
            let list: Vec<_> = track
                .shapes
                .iter()
                .flat_map(|sh| sh.rails.iter().map(move |&rail| (rail, sh.profile())))
                .collect();
            let end = r.x0 + r.dx * (r.len().max(1) - 1) as f64;
            let shaped = sample_analytic_profiles(&list, r.x0, end, r.dx)
                .map_err(|e| track_error(case, e))?;
            for rail in RailProfile::ALL {
                for (v, a) in r.profiles[rail.index()]
                    .iter_mut()
                    .zip(&shaped.profiles[rail.index()])
                {
                    *v += a;
                }
            }
        }
        if let Some(m) = &measured {
            for rail in RailProfile::ALL {
                let (rx0, rdx) = (r.x0, r.dx);
                for (j, v) in r.profiles[rail.index()].iter_mut().enumerate() {
                    *v += m.value(rail, rx0 + j as f64 * rdx);
                }
            }
        }
        rails.push(r);
    }
    Ok(rails)
}

fn track_error(case: &Case, e: TrackError) -> VbcvError {
    let track = case.track.as_ref();
    let (key, value) = match &e {
        TrackError::PsdNotPositive { .. } | TrackError::InvalidBand { .. } => (
            "case.track.band_wavelength_m".to_string(),
            track.map_or(String::new(), |t| format!("{:?}", t.band_wavelength_m)),
        ),
        TrackError::InvalidParameter { name, value, .. } => match *name {
            "x_start" | "x_end" => ("geometry.x_range".to_string(), value.to_string()),
            other => (format!("case.track.{other}"), value.to_string()),
        },
        TrackError::Io { path, .. }
        | TrackError::Csv { path, .. }
        | TrackError::MissingColumn { path, .. }
        | TrackError::TooFewRows { path, .. } => (
            "case.track.profile_csv".to_string(),
            path.display().to_string(),
        ),
    };
    VbcvError::Invalid {
        file: case.source.clone(),
        key,
        value,
        reason: e.to_string(),
    }
}

fn hunting_error(case: &Case, wheelset: usize, e: HuntingError) -> VbcvError {
    let HuntingError::InvalidParameter { name, value, .. } = &e;
    let key = if name.starts_with("amplitude_mm") {
        format!("case.hunting.{name}")
    } else {
        format!("geometry.wheelsets[{wheelset}] ({name})")
    };
    VbcvError::Invalid {
        file: case.source.clone(),
        key,
        value: value.to_string(),
        reason: e.to_string(),
    }
}

fn wind_error(case: &Case, geometry: &ExcitationGeometry, e: WindError) -> VbcvError {
    let (key, value) = match &e {
        WindError::InvalidParameter { key, value, .. } => {
            (format!("case.wind.{key}"), value.to_string())
        }
        WindError::NoPoints => ("geometry.wind_points".to_string(), "[]".to_string()),
        WindError::InvalidPoint {
            index, key, value, ..
        } => (
            format!("geometry.wind_points[{index}].{key}"),
            value.to_string(),
        ),
        WindError::InvalidWindow { .. } => (
            "geometry.t_range".to_string(),
            format!("{:?}", geometry.t_range),
        ),
    };
    VbcvError::Invalid {
        file: case.source.clone(),
        key,
        value,
        reason: e.to_string(),
    }
}

fn seismic_error(case: &Case, record: &str, e: SeismicError) -> VbcvError {
    let spec = case.seismic.as_ref();
    let (key, value) = match &e {
        SeismicError::NegativePga { pga_g } => {
            ("case.seismic.pga_g".to_string(), pga_g.to_string())
        }
        SeismicError::NullRecord { .. } => (
            "case.seismic.pga_g".to_string(),
            spec.map_or(String::new(), |s| s.pga_g.to_string()),
        ),
        SeismicError::InvalidParameter { key, value, .. } => {
            (format!("case.seismic.synthetic.{key}"), value.to_string())
        }
        _ => ("case.seismic.record".to_string(), record.to_string()),
    };
    VbcvError::Invalid {
        file: case.source.clone(),
        key,
        value,
        reason: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::case_from_str;

    const BASE: &str = r#"
        [case.bridge]
        model = "beam"
        span = 30.0
        EI = 8.5e10
        mass_per_length = 2300.0
        elements = 10
        [[case.vehicles]]
        model = "container-vehicle"
        speed = 5.0
        entry_position = -5.0
    "#;

    #[test]
    fn geometry_of_a_beam_case() {
        let case = case_from_str(BASE, "beam.toml").expect("case");
        let g = ExcitationGeometry::from_case(&case).expect("geometry");
        // Axles at −5 + [5, 3, −3, −5] = 0, −2, −8, −10 m; the last leaves
        // x = 30 m at t = 40/5 = 8 s.
        assert_eq!(g.lines, 1);
        assert!((g.t_range.1 - 8.0).abs() < 1e-12);
        assert!((g.x_range.0 + 10.0).abs() < 1e-12);
        assert!((g.x_range.1 - 40.0).abs() < 1e-12);
        assert!((g.on_span_window.0 - 0.0).abs() < 1e-12);
        assert!((g.on_span_window.1 - 8.0).abs() < 1e-12);
        assert_eq!(g.wheelsets.len(), 4);
        assert!((g.wheelsets[0].klingel_wavelength - 15.733_828_695_8).abs() < 1e-9);
        assert!((g.wheelsets[0].bogie_wavelength - 26.301_800_741_8).abs() < 1e-9);
        assert!(g.wind_points.is_empty());
    }

    #[test]
    fn minus_x_vehicle_and_no_vehicle() {
        let text = BASE.replace(
            "entry_position = -5.0",
            "entry_position = 35.0\ndirection = \"-x\"",
        );
        let case = case_from_str(&text, "m.toml").expect("case");
        let g = ExcitationGeometry::from_case(&case).expect("geometry");
        // Axles at 35 − [5, 3, −3, −5] = 30, 32, 38, 40 m, moving at −5 m/s:
        // the last (40 m) leaves x = 0 at t = 8 s.
        assert!((g.t_range.1 - 8.0).abs() < 1e-12);
        assert!((g.x_range.0 + 10.0).abs() < 1e-12);
        assert!((g.x_range.1 - 40.0).abs() < 1e-12);
        let idle = r#"
            [case.bridge]
            model = "beam"
            span = 30.0
            EI = 8.5e10
            mass_per_length = 2300.0
            elements = 10
        "#;
        let case = case_from_str(idle, "idle.toml").expect("case");
        let e = ExcitationGeometry::from_case(&case)
            .unwrap_err()
            .to_string();
        assert!(e.contains("case.solver.duration"), "{e}");
    }

    #[test]
    fn smooth_track_without_track_section() {
        let case = case_from_str(BASE, "beam.toml").expect("case");
        let g = ExcitationGeometry::from_case(&case).expect("geometry");
        let s = draw_excitations(&case, &g, SampleKey::single(1, 0)).expect("sample");
        assert_eq!(s.rails.len(), 1);
        assert!(s.rails[0].profiles.iter().flatten().all(|&v| v == 0.0));
        assert!(s.wind.is_none() && s.ground.is_none());
        assert_eq!(s.hunting.len(), 4);
    }

    #[test]
    fn errors_name_the_key() {
        let text = format!("{BASE}\n[case.hunting]\namplitude_mm = [5.0, 2.0]\n");
        let case = case_from_str(&text, "h.toml").expect("case");
        let g = ExcitationGeometry::from_case(&case).expect("geometry");
        let e = draw_excitations(&case, &g, SampleKey::single(1, 0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("case.hunting.amplitude_mm[0]"), "{e}");
        assert!(e.contains("h.toml"), "{e}");

        let text = format!("{BASE}\n[case.wind]\nmean_speed = 20.0\n");
        let case = case_from_str(&text, "w.toml").expect("case");
        let mut g = ExcitationGeometry::from_case(&case).expect("geometry");
        g.wind_points.clear();
        let e = draw_excitations(&case, &g, SampleKey::single(1, 0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("geometry.wind_points"), "{e}");
    }
}
