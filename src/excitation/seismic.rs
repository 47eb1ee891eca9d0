//! Seismic excitation (paper §4.3): ground-motion records, their scaling to
//! a target PGA and placement in time, and synthetic non-stationary ground
//! motion (docs/DESIGN.md §4).
//!
//! The paper applies the El Centro wave as a uniform (no multi-support, no
//! travelling-wave) lateral support acceleration, scaled to 0.34 g, with "the
//! starting point properly selected to assure the occurrence of maximum
//! acceleration" while the vehicle is on the span. Here:
//!
//! * [`read_at2`] reads PEER NGA `.AT2` files, [`read_two_column`] plain
//!   time/acceleration tables (both in g, stored in m/s² with
//!   [`G`] = 9.80665 m/s²);
//! * [`GroundMotion::scaled_to_pga`] scales a record so that its peak is the
//!   target PGA exactly;
//! * [`GroundMotion::onset_for_peak_at`] places the record so that its
//!   strongest shaking meets a chosen instant (the vehicle at mid-span);
//! * [`synthetic_ground_motion`] draws Clough–Penzien filtered noise with a
//!   Jennings envelope, scaled to the PGA, so that reliability studies are
//!   not tied to one record.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use rand::RngExt;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;

use super::seeding::{Purpose, SampleKey};

/// Standard gravity, m/s² (docs/DESIGN.md §1: PGA in g with g = 9.80665 m/s²).
pub const G: f64 = 9.80665;

/// Relative tolerance on the time step of a two-column record.
pub const TIME_STEP_TOLERANCE: f64 = 1e-6;

/// Errors of the seismic module; each names the file, line or key at fault.
#[derive(Debug, thiserror::Error)]
pub enum SeismicError {
    /// The file cannot be opened or read (path as resolved).
    #[error("cannot read ground-motion file {}: {source}", path.display())]
    Io {
        /// The path, with its parent canonicalized when that exists.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A malformed `.AT2` header.
    #[error("{}: line {line}: bad AT2 header {text:?}: {reason}", path.display())]
    BadHeader {
        /// The file.
        path: PathBuf,
        /// 1-based line number (4 for the NPTS/DT line).
        line: usize,
        /// The offending line.
        text: String,
        /// What was expected.
        reason: String,
    },
    /// The number of values differs from the header's `NPTS`.
    #[error("{}: header declares NPTS = {declared} but the file holds {found} values", path.display())]
    NptsMismatch {
        /// The file.
        path: PathBuf,
        /// `NPTS` from the header.
        declared: usize,
        /// Values actually read.
        found: usize,
    },
    /// A token that is not a number.
    #[error("{}: line {line}: not a number: {token:?}", path.display())]
    BadNumber {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The offending token.
        token: String,
    },
    /// A two-column line with the wrong number of columns.
    #[error("{}: line {line}: expected 2 columns (time, acceleration in g), found {found}", path.display())]
    BadColumns {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Number of columns found.
        found: usize,
    },
    /// A two-column record whose time step is not constant.
    #[error(
        "{}: line {line}: irregular time step {step} s (first step {expected} s, relative tolerance {TIME_STEP_TOLERANCE:e})",
        path.display()
    )]
    IrregularStep {
        /// The file.
        path: PathBuf,
        /// 1-based line number of the later sample of the step.
        line: usize,
        /// The step ending at that line, s.
        step: f64,
        /// The record's first step, s.
        expected: f64,
    },
    /// A record with fewer than two samples, or a non-positive step.
    #[error("{}: {reason}", path.display())]
    BadRecord {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A negative (or non-finite) target PGA.
    #[error("invalid target PGA {pga_g} g: must be finite and >= 0")]
    NegativePga {
        /// The rejected PGA, g.
        pga_g: f64,
    },
    /// A record of zeros cannot be scaled to a positive PGA.
    #[error("ground motion {name:?} is identically zero: cannot scale it to {pga_g} g")]
    NullRecord {
        /// The record's name.
        name: String,
        /// The requested PGA, g.
        pga_g: f64,
    },
    /// A [`SyntheticParams`] field is out of range.
    #[error("invalid synthetic ground-motion parameter `{key}` = {value}: {reason}")]
    InvalidParameter {
        /// Field name.
        key: &'static str,
        /// The rejected value.
        value: f64,
        /// What it must satisfy.
        reason: String,
    },
}

/// A uniformly sampled ground acceleration record (uniform support
/// excitation, §4.3), starting at its own time 0.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GroundMotion {
    /// Name (file stem of a read record, or `synthetic-…`).
    pub name: String,
    /// Time step, s.
    pub dt: f64,
    /// Ground acceleration, m/s² (records in g are multiplied by [`G`]).
    pub acceleration: Vec<f64>,
}

impl GroundMotion {
    /// Peak ground acceleration `max |a|`, m/s² (divide by [`G`] for g).
    pub fn pga(&self) -> f64 {
        self.acceleration.iter().fold(0.0, |m, a| m.max(a.abs()))
    }

    /// Peak ground acceleration in g.
    pub fn pga_g(&self) -> f64 {
        self.pga() / G
    }

    /// Duration `(n − 1) dt`, s.
    pub fn duration(&self) -> f64 {
        self.acceleration.len().saturating_sub(1) as f64 * self.dt
    }

    /// Acceleration at record time `t` (s, from the first sample), m/s²,
    /// linearly interpolated; 0 before the start and after the end.
    pub fn at(&self, t: f64) -> f64 {
        let n = self.acceleration.len();
        if n == 0 || t.is_nan() || t < 0.0 {
            return 0.0;
        }
        let s = t / self.dt;
        let i = s.floor() as usize;
        if i + 1 >= n {
            return if i == n - 1 && s == i as f64 {
                self.acceleration[i]
            } else {
                0.0
            };
        }
        let a = s - i as f64;
        let (x, y) = (self.acceleration[i], self.acceleration[i + 1]);
        x + a * (y - x)
    }

    /// The record scaled to a peak of `pga_g` g (§4.3: "lateral seismic
    /// acceleration 0.34 g").
    ///
    /// Every sample is multiplied by `pga_g · G / max|a|`, and the peak
    /// sample is then set to exactly `± pga_g · G`, so `pga()` equals the
    /// target to the last bit (the product alone may be off by an ulp;
    /// samples that round above the target by an ulp are clamped). `pga_g = 0`
    /// gives a record of zeros. Errors: negative or non-finite PGA; a
    /// record of zeros scaled to a positive PGA.
    pub fn scaled_to_pga(&self, pga_g: f64) -> Result<Self, SeismicError> {
        if !(pga_g.is_finite() && pga_g >= 0.0) {
            return Err(SeismicError::NegativePga { pga_g });
        }
        let target = pga_g * G;
        let (imax, peak) = self.peak();
        if peak == 0.0 {
            if pga_g == 0.0 {
                return Ok(self.clone());
            }
            return Err(SeismicError::NullRecord {
                name: self.name.clone(),
                pga_g,
            });
        }
        let factor = target / peak;
        let mut acceleration: Vec<f64> = self.acceleration.iter().map(|a| a * factor).collect();
        acceleration[imax] = target.copysign(self.acceleration[imax]);
        for a in acceleration.iter_mut() {
            if a.abs() > target {
                *a = target.copysign(*a);
            }
        }
        Ok(Self {
            name: self.name.clone(),
            dt: self.dt,
            acceleration,
        })
    }

    /// Index and value of the first sample of largest `|a|`.
    fn peak(&self) -> (usize, f64) {
        self.acceleration
            .iter()
            .enumerate()
            .fold(
                (0, 0.0),
                |(im, m), (i, a)| {
                    if a.abs() > m { (i, a.abs()) } else { (im, m) }
                },
            )
    }

    /// Record time of the strongest shaking: the first sample of largest
    /// `|a|`, s.
    pub fn strongest_shaking_time(&self) -> f64 {
        self.peak().0 as f64 * self.dt
    }

    /// Arias intensity `I_A = π / (2 g) ∫ a² dt`, m/s (trapezoidal rule).
    pub fn arias_intensity(&self) -> f64 {
        PI / (2.0 * G) * self.cumulative_energy().last().copied().unwrap_or(0.0)
    }

    /// `∫₀^{t_i} a² dt` at every sample (trapezoidal rule), m²/s³.
    fn cumulative_energy(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.acceleration.len());
        let mut acc = 0.0;
        let mut prev: Option<f64> = None;
        for &a in &self.acceleration {
            if let Some(p) = prev {
                acc += 0.5 * (p * p + a * a) * self.dt;
            }
            out.push(acc);
            prev = Some(a);
        }
        out
    }

    /// Significant duration: the window `(t₅, t₉₅)` (s, record time) in which
    /// the Arias intensity grows from 5 % to 95 % of its total (Trifunac–
    /// Brady), linearly interpolated between samples. `(0, 0)` for a record
    /// of zeros.
    pub fn significant_duration(&self) -> (f64, f64) {
        let e = self.cumulative_energy();
        let total = e.last().copied().unwrap_or(0.0);
        if total <= 0.0 {
            return (0.0, 0.0);
        }
        let crossing = |level: f64| -> f64 {
            let target = level * total;
            let i = e.partition_point(|&x| x < target);
            if i == 0 {
                return 0.0;
            }
            let (a, b) = (e[i - 1], e[i]);
            let frac = if b > a { (target - a) / (b - a) } else { 0.0 };
            (i - 1) as f64 * self.dt + frac * self.dt
        };
        (crossing(0.05), crossing(0.95))
    }

    /// Onset time (s, simulation time) at which the record must start so
    /// that its strongest shaking ([`Self::strongest_shaking_time`]) falls
    /// at `t_peak_target` (e.g. when the vehicle is at mid-span, §4.3). The
    /// ground acceleration at simulation time `t` is then
    /// `self.at(t − onset)`. The onset may be negative (the record started
    /// before the coupled run).
    pub fn onset_for_peak_at(&self, t_peak_target: f64) -> f64 {
        t_peak_target - self.strongest_shaking_time()
    }
}

/// The path as resolved for an error message: the parent canonicalized when
/// it exists, joined with the file name.
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    match (parent.canonicalize(), path.file_name()) {
        (Ok(p), Some(name)) => p.join(name),
        _ => path.to_path_buf(),
    }
}

fn read_text(path: &Path) -> Result<String, SeismicError> {
    std::fs::read_to_string(path).map_err(|source| SeismicError::Io {
        path: resolved(path),
        source,
    })
}

fn record_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// Parses a number, accepting Fortran `D` exponents (`1.0D-03`).
fn parse_number(token: &str) -> Option<f64> {
    token
        .parse::<f64>()
        .ok()
        .or_else(|| token.replace(['D', 'd'], "E").parse::<f64>().ok())
        .filter(|x| x.is_finite())
}

/// The number right after `key` (e.g. `NPTS=`) in `upper`.
fn value_after<'a>(upper: &'a str, key: &str) -> Option<&'a str> {
    let start = upper.find(key)? + key.len();
    let rest = upper[start..].trim_start();
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'E' | 'D')))
        .unwrap_or(rest.len());
    Some(&rest[..end])
}

/// Parses the fourth `.AT2` header line into `(NPTS, DT)`.
///
/// Accepted: the NGA-West2 form `NPTS=  5372, DT=   .0100 SEC` (keys in any
/// order and case) and the older NGA form `5372    0.0100    NPTS, DT`
/// (two leading numbers).
fn parse_at2_header(line: &str) -> Result<(usize, f64), String> {
    let upper = line.to_ascii_uppercase();
    let (npts, dt) = if upper.contains("NPTS=") || upper.contains("NPTS =") {
        let key_n = if upper.contains("NPTS=") {
            "NPTS="
        } else {
            "NPTS ="
        };
        let key_d = if upper.contains("DT=") { "DT=" } else { "DT =" };
        let n = value_after(&upper, key_n).ok_or("no value after NPTS=")?;
        let d = value_after(&upper, key_d).ok_or("no DT= value")?;
        (n.to_string(), d.to_string())
    } else {
        let mut tokens = upper
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|t| !t.is_empty());
        let n = tokens.next().ok_or("empty line")?;
        let d = tokens
            .next()
            .ok_or("expected `NPTS=` and `DT=`, or `<npts> <dt> NPTS, DT`")?;
        (n.to_string(), d.to_string())
    };
    let npts = npts
        .parse::<usize>()
        .map_err(|_| format!("NPTS {npts:?} is not a whole number"))?;
    let dt = parse_number(&dt).ok_or_else(|| format!("DT {dt:?} is not a number"))?;
    if dt <= 0.0 {
        return Err(format!("DT = {dt} must be > 0"));
    }
    Ok((npts, dt))
}

/// Reads a PEER NGA `.AT2` acceleration record (values in g) into m/s².
///
/// Format: four header lines (title, event/station/component, units, and
/// the `NPTS`/`DT` line, in either variant below), then the
/// `NPTS` values, any number per line (usually five). Blank lines are
/// skipped. The name is the file stem.
///
/// Fourth-line variants: the NGA-West2 form `NPTS=  5372, DT=   .0100 SEC`
/// (keys in any order and case) and the older NGA form
/// `5372    0.0100    NPTS, DT` (two leading numbers). Fortran `D`
/// exponents are accepted in values.
///
/// Errors: missing/unreadable file (path as resolved), fewer than four
/// header lines or a bad fourth line (file, line 4 and its text), a
/// non-numeric token (line number), a count different from `NPTS` (both
/// counts).
pub fn read_at2(path: &Path) -> Result<GroundMotion, SeismicError> {
    let text = read_text(path)?;
    let mut lines = text.lines();
    let mut header = Vec::with_capacity(4);
    for _ in 0..4 {
        match lines.next() {
            Some(l) => header.push(l),
            None => {
                return Err(SeismicError::BadHeader {
                    path: resolved(path),
                    line: header.len() + 1,
                    text: String::new(),
                    reason: "the file ends inside the four header lines".into(),
                });
            }
        }
    }
    let (npts, dt) = parse_at2_header(header[3]).map_err(|reason| SeismicError::BadHeader {
        path: resolved(path),
        line: 4,
        text: header[3].trim_end().to_string(),
        reason,
    })?;
    let mut values = Vec::with_capacity(npts);
    for (i, line) in lines.enumerate() {
        for token in line.split(|c: char| c.is_whitespace() || c == ',') {
            if token.is_empty() {
                continue;
            }
            let a = parse_number(token).ok_or_else(|| SeismicError::BadNumber {
                path: resolved(path),
                line: i + 5,
                token: token.to_string(),
            })?;
            values.push(a * G);
        }
    }
    if values.len() != npts {
        return Err(SeismicError::NptsMismatch {
            path: resolved(path),
            declared: npts,
            found: values.len(),
        });
    }
    if values.len() < 2 {
        return Err(SeismicError::BadRecord {
            path: resolved(path),
            reason: format!("a record needs at least 2 samples, found {}", values.len()),
        });
    }
    Ok(GroundMotion {
        name: record_name(path),
        dt,
        acceleration: values,
    })
}

/// Reads a two-column record: time (s) and acceleration (g), separated by
/// commas, semicolons, spaces or tabs; one optional header line (e.g.
/// `Time,acc (g)`: a first non-blank line whose first field is not a
/// number); blank lines and lines starting with `#` are skipped.
///
/// The time step is the first step; every later step must match it within
/// [`TIME_STEP_TOLERANCE`] (relative), else the error names the line and
/// both steps. The record is taken to start at its first time stamp (a
/// non-zero first time only shifts record time). Values are stored in m/s².
pub fn read_two_column(path: &Path) -> Result<GroundMotion, SeismicError> {
    let text = read_text(path)?;
    let mut times: Vec<(usize, f64)> = Vec::new();
    let mut values = Vec::new();
    let mut header_allowed = true;
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line
            .split(|c: char| c.is_whitespace() || c == ',' || c == ';')
            .filter(|t| !t.is_empty())
            .collect();
        if std::mem::take(&mut header_allowed) && parse_number(fields[0]).is_none() {
            continue; // the one optional header line
        }
        if fields.len() != 2 {
            return Err(SeismicError::BadColumns {
                path: resolved(path),
                line: line_no,
                found: fields.len(),
            });
        }
        let mut nums = [0.0; 2];
        for (k, f) in fields.iter().enumerate() {
            nums[k] = parse_number(f).ok_or_else(|| SeismicError::BadNumber {
                path: resolved(path),
                line: line_no,
                token: f.to_string(),
            })?;
        }
        times.push((line_no, nums[0]));
        values.push(nums[1] * G);
    }
    if times.len() < 2 {
        return Err(SeismicError::BadRecord {
            path: resolved(path),
            reason: format!("a record needs at least 2 samples, found {}", times.len()),
        });
    }
    let dt = times[1].1 - times[0].1;
    if dt.is_nan() || dt <= 0.0 {
        return Err(SeismicError::IrregularStep {
            path: resolved(path),
            line: times[1].0,
            step: dt,
            expected: dt,
        });
    }
    for w in times.windows(2).skip(1) {
        let step = w[1].1 - w[0].1;
        if (step - dt).abs() > TIME_STEP_TOLERANCE * dt {
            return Err(SeismicError::IrregularStep {
                path: resolved(path),
                line: w[1].0,
                step,
                expected: dt,
            });
        }
    }
    // The mean step over the record (equal to the first within tolerance,
    // free of the rounding of one difference).
    let dt = (times[times.len() - 1].1 - times[0].1) / (times.len() - 1) as f64;
    Ok(GroundMotion {
        name: record_name(path),
        dt,
        acceleration: values,
    })
}

/// Parameters of the synthetic non-stationary ground motion: Clough–Penzien
/// filtered white noise times a Jennings envelope (docs/DESIGN.md §4, "beyond the
/// paper").
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SyntheticParams {
    /// Kanai–Tajimi ground frequency `ω_g`, rad/s. Default 5π (2.5 Hz,
    /// firm soil).
    pub omega_g: f64,
    /// Kanai–Tajimi ground damping `ζ_g`. Default 0.6.
    pub zeta_g: f64,
    /// Clough–Penzien high-pass frequency `ω_f`, rad/s. Default 0.5π
    /// (0.25 Hz); removes the unbounded low-frequency displacement of the
    /// Kanai–Tajimi model.
    pub omega_f: f64,
    /// Clough–Penzien high-pass damping `ζ_f`. Default 0.6.
    pub zeta_f: f64,
    /// Jennings envelope rise time `t₁`, s: `(t/t₁)²` before it. Default 2 s.
    pub rise_time: f64,
    /// End of the envelope's plateau `t₂`, s (envelope 1 on `[t₁, t₂]`).
    /// Default 10 s.
    pub plateau_end: f64,
    /// Decay rate `c` of the envelope `exp(−c (t − t₂))` after `t₂`, 1/s.
    /// Default 0.25 1/s.
    pub decay_rate: f64,
    /// Record duration, s. Default 30 s.
    pub duration: f64,
    /// Time step, s. Default 0.01 s.
    pub dt: f64,
    /// Highest simulated frequency, Hz. Default 25 Hz; at most the Nyquist
    /// frequency `1/(2 dt)`.
    pub cutoff_frequency_hz: f64,
}

impl Default for SyntheticParams {
    fn default() -> Self {
        Self {
            omega_g: 5.0 * PI,
            zeta_g: 0.6,
            omega_f: 0.5 * PI,
            zeta_f: 0.6,
            rise_time: 2.0,
            plateau_end: 10.0,
            decay_rate: 0.25,
            duration: 30.0,
            dt: 0.01,
            cutoff_frequency_hz: 25.0,
        }
    }
}

impl SyntheticParams {
    /// Checks every field; the error names the key and value.
    pub fn validate(&self) -> Result<(), SeismicError> {
        let bad = |key: &'static str, value: f64, reason: &str| SeismicError::InvalidParameter {
            key,
            value,
            reason: reason.to_string(),
        };
        for (key, value) in [
            ("omega_g", self.omega_g),
            ("zeta_g", self.zeta_g),
            ("omega_f", self.omega_f),
            ("zeta_f", self.zeta_f),
            ("duration", self.duration),
            ("dt", self.dt),
            ("cutoff_frequency_hz", self.cutoff_frequency_hz),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(key, value, "must be finite and > 0"));
            }
        }
        for (key, value) in [
            ("rise_time", self.rise_time),
            ("plateau_end", self.plateau_end),
            ("decay_rate", self.decay_rate),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(bad(key, value, "must be finite and >= 0"));
            }
        }
        if self.plateau_end < self.rise_time {
            return Err(bad(
                "plateau_end",
                self.plateau_end,
                "must not be before rise_time",
            ));
        }
        if self.duration < self.dt {
            return Err(bad("duration", self.duration, "must be at least one dt"));
        }
        let nyquist = 0.5 / self.dt;
        if self.cutoff_frequency_hz > nyquist * (1.0 + 1e-12) {
            return Err(bad(
                "cutoff_frequency_hz",
                self.cutoff_frequency_hz,
                "exceeds the Nyquist frequency 1/(2 dt)",
            ));
        }
        Ok(())
    }

    /// Jennings envelope at time `t` (s): `(t/t₁)²` for `t < t₁`, 1 on
    /// `[t₁, t₂]`, `exp(−c (t − t₂))` after; 0 for `t < 0`.
    pub fn envelope(&self, t: f64) -> f64 {
        if t < 0.0 {
            0.0
        } else if t < self.rise_time {
            (t / self.rise_time).powi(2)
        } else if t <= self.plateau_end {
            1.0
        } else {
            (-self.decay_rate * (t - self.plateau_end)).exp()
        }
    }
}

/// Clough–Penzien power spectral density of ground acceleration, two-sided
/// in (m/s²)² per (rad/s), at circular frequency `omega` (rad/s) for the
/// bedrock white-noise intensity `s0` (two-sided, (m/s²)²·s/rad):
///
/// ```text
/// S(ω) = S₀ · (ω_g⁴ + 4ζ_g²ω_g²ω²) / ((ω_g² − ω²)² + 4ζ_g²ω_g²ω²)
///           · ω⁴ / ((ω_f² − ω²)² + 4ζ_f²ω_f²ω²)
/// ```
///
/// The variance is `∫_{−∞}^{∞} S dω`; the one-sided density in Hz that a
/// Welch estimate returns is `4π S(2π f)`.
pub fn clough_penzien_psd(params: &SyntheticParams, omega: f64, s0: f64) -> f64 {
    let w2 = omega * omega;
    let (g2, f2) = (params.omega_g.powi(2), params.omega_f.powi(2));
    let kg = 4.0 * params.zeta_g.powi(2) * g2 * w2;
    let kf = 4.0 * params.zeta_f.powi(2) * f2 * w2;
    let kanai_tajimi = (g2 * g2 + kg) / ((g2 - w2).powi(2) + kg);
    let high_pass = w2 * w2 / ((f2 - w2).powi(2) + kf);
    s0 * kanai_tajimi * high_pass
}

/// The smallest integer `≥ n` whose only prime factors are 2 and 3.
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

/// The stationary part of the synthetic motion: Clough–Penzien filtered
/// white noise of intensity `s0` (see [`clough_penzien_psd`]), in m/s²,
/// sampled at `k dt` for `k = 0 … ⌈duration/dt⌉`, without envelope or
/// scaling.
///
/// Spectral representation (Shinozuka–Deodatis 1991):
/// `a(t) = Σ_{k=1}^{K} 2 √(S(ω_k) Δω) cos(ω_k t + φ_k)`, `ω_k = k Δω`,
/// `Δω = 2π / (N dt)` with `N` the FFT length (≥ the sample count, so the
/// record covers at most one period `N dt`), `ω_K` ≤ the cutoff; its
/// variance is `Σ 2 S Δω ≈ ∫ S dω`. Evaluated with one inverse FFT. Phases
/// `φ_k = 2π · random::<f64>()` from `key.stream(Purpose::SyntheticGroundMotion)`,
/// one per `k` in increasing order.
pub fn stationary_clough_penzien(
    params: &SyntheticParams,
    s0: f64,
    key: &SampleKey,
) -> Result<Vec<f64>, SeismicError> {
    params.validate()?;
    let samples = (params.duration / params.dt - 1e-9).ceil() as usize + 1;
    let n = next_smooth(samples);
    let dw = 2.0 * PI / (n as f64 * params.dt);
    let k_max = ((2.0 * PI * params.cutoff_frequency_hz / dw) + 1e-9).floor() as usize;
    let k_max = k_max.min(n / 2);
    let mut rng = key.stream(Purpose::SyntheticGroundMotion);
    let mut spectrum = vec![Complex64::new(0.0, 0.0); n];
    for (k, bin) in spectrum.iter_mut().enumerate().take(k_max + 1).skip(1) {
        let phase = 2.0 * PI * rng.random::<f64>();
        let w = k as f64 * dw;
        let amp = 2.0 * (clough_penzien_psd(params, w, s0) * dw).sqrt();
        *bin = Complex64::from_polar(amp, phase);
    }
    let fft = FftPlanner::<f64>::new().plan_fft_inverse(n);
    fft.process(&mut spectrum);
    Ok(spectrum[..samples].iter().map(|c| c.re).collect())
}

/// A synthetic non-stationary ground motion scaled to `pga_g` (g).
///
/// The stationary Clough–Penzien process ([`stationary_clough_penzien`] with
/// `S₀ = 1`) is multiplied by the Jennings envelope
/// ([`SyntheticParams::envelope`]) and then scaled with
/// [`GroundMotion::scaled_to_pga`]: the scaling replaces the intensity `S₀`,
/// so spectral shape and envelope come from the parameters while the peak
/// of every sample is exactly `pga_g` (the PGA is a property of each sample,
/// not of the ensemble mean). The name is
/// `synthetic-<base_seed>-<cell>-<sample>`. `pga_g = 0` gives zeros.
pub fn synthetic_ground_motion(
    params: &SyntheticParams,
    pga_g: f64,
    key: &SampleKey,
) -> Result<GroundMotion, SeismicError> {
    if !(pga_g.is_finite() && pga_g >= 0.0) {
        return Err(SeismicError::NegativePga { pga_g });
    }
    let stationary = stationary_clough_penzien(params, 1.0, key)?;
    let acceleration = stationary
        .iter()
        .enumerate()
        .map(|(i, a)| a * params.envelope(i as f64 * params.dt))
        .collect();
    let motion = GroundMotion {
        name: format!("synthetic-{}-{}-{}", key.base_seed, key.cell, key.sample),
        dt: params.dt,
        acceleration,
    };
    motion.scaled_to_pga(pga_g)
}

#[cfg(test)]
mod tests {
    use super::super::psd::welch;
    use super::*;

    const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/grids/records/");

    fn data(name: &str) -> PathBuf {
        PathBuf::from(DATA).join(name)
    }

    /// A scratch file unique to this process and test.
    fn temp_file(name: &str, contents: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!("windquake-{}-{name}", std::process::id()));
        std::fs::write(&p, contents).expect("write temp file");
        p
    }

    #[test]
    fn reads_the_peer_records() {
        // README: NPTS, DT and peaks of the three RSN6 components.
        for (file, npts, peak_g, t_peak) in [
            ("RSN6_IMPVALL.I_I-ELC180-hor1.AT2", 5372, 0.2808, 2.18),
            ("RSN6_IMPVALL.I_I-ELC270-hor2.AT2", 5346, 0.2107, 11.51),
            ("RSN6_IMPVALL.I_I-ELC-UP.AT2", 5378, 0.1781, 3.37),
        ] {
            let m = read_at2(&data(file)).unwrap();
            assert_eq!(m.acceleration.len(), npts, "{file}");
            assert!((m.dt - 0.01).abs() < 1e-15, "{file}: dt {}", m.dt);
            assert!((m.pga_g() - peak_g).abs() < 5e-5, "{file}: {}", m.pga_g());
            assert!((m.strongest_shaking_time() - t_peak).abs() < 1e-9, "{file}");
            assert!((m.duration() - (npts - 1) as f64 * 0.01).abs() < 1e-9);
        }
        let m = read_at2(&data("RSN6_IMPVALL.I_I-ELC180-hor1.AT2")).unwrap();
        assert_eq!(m.name, "RSN6_IMPVALL.I_I-ELC180-hor1");
        // First value .9984852E-03 g.
        assert!((m.acceleration[0] - 0.9984852e-3 * G).abs() < 1e-15);
    }

    #[test]
    fn reads_the_chopra_csv() {
        let m = read_two_column(&data("elcentro_1940_ns_chopra.csv")).unwrap();
        assert_eq!(m.acceleration.len(), 1560);
        assert!((m.dt - 0.02).abs() < 1e-12, "{}", m.dt);
        assert!((m.pga_g() - 0.3188).abs() < 5e-5, "{}", m.pga_g());
        assert!((m.strongest_shaking_time() - 2.04).abs() < 1e-9);
        // Arias intensity ≈ 1.80 m/s and D5–95 = 1.67 … 25.51 s (computed
        // independently from the table by the trapezoidal rule).
        assert!(
            (m.arias_intensity() - 1.80098).abs() < 1e-3,
            "{}",
            m.arias_intensity()
        );
        let (t5, t95) = m.significant_duration();
        assert!(
            (t5 - 1.6688).abs() < 1e-3 && (t95 - 25.5121).abs() < 1e-3,
            "{t5} {t95}"
        );
    }

    #[test]
    fn at2_header_variants_and_errors() {
        let body = "  .1000000E+00  -.2000000E+00   .3000000E+00\n  .4000000E+00\n";
        let head = "PEER\nEvent\nACCELERATION TIME SERIES IN UNITS OF G\n";
        let a = temp_file(
            "a.AT2",
            &format!("{head}NPTS=  4, DT=   .0100 SEC,\n{body}"),
        );
        let b = temp_file(
            "b.AT2",
            &format!("{head}   4    0.0100    NPTS, DT\n{body}"),
        );
        for p in [&a, &b] {
            let m = read_at2(p).unwrap();
            assert_eq!(m.acceleration.len(), 4);
            assert!((m.dt - 0.01).abs() < 1e-15);
            assert!((m.acceleration[3] - 0.4 * G).abs() < 1e-15);
        }
        // Bad header: names the file, line 4 and the text.
        let c = temp_file("c.AT2", &format!("{head}points four, step small\n{body}"));
        let e = read_at2(&c).unwrap_err().to_string();
        assert!(
            e.contains("c.AT2") && e.contains("line 4") && e.contains("points four, step small"),
            "{e}"
        );
        // NPTS mismatch: both counts.
        let d = temp_file(
            "d.AT2",
            &format!("{head}NPTS=  5, DT=   .0100 SEC,\n{body}"),
        );
        let e = read_at2(&d).unwrap_err().to_string();
        assert!(e.contains("NPTS = 5") && e.contains("holds 4"), "{e}");
        // Non-numeric token: its line number.
        let f = temp_file(
            "f.AT2",
            &format!("{head}NPTS=  4, DT=   .0100 SEC,\n .1 .2\n .3 x.4\n"),
        );
        let e = read_at2(&f).unwrap_err().to_string();
        assert!(e.contains("line 6") && e.contains("x.4"), "{e}");
        for p in [a, b, c, d, f] {
            let _ = std::fs::remove_file(p);
        }
    }

    #[test]
    fn two_column_variants_and_errors() {
        let a = temp_file("a.txt", "Time\tacc (g)\n0\t0.1\n0.02\t-0.2\n\n0.04\t0.3\n");
        let b = temp_file("b.csv", "0, 0.1\n0.02, -0.2\n0.04, 0.3\n");
        let c = temp_file("c.dat", "  0.00   0.1\n  0.02  -0.2\n  0.04   0.3\n");
        for p in [&a, &b, &c] {
            let m = read_two_column(p).unwrap();
            assert_eq!(m.acceleration, vec![0.1 * G, -0.2 * G, 0.3 * G]);
            assert!((m.dt - 0.02).abs() < 1e-15);
        }
        let d = temp_file("d.csv", "t,a\n0,0\n0.02,0.1\n0.04,0.2\n0.07,0.1\n");
        let e = read_two_column(&d).unwrap_err().to_string();
        assert!(
            e.contains("line 5") && e.contains("0.03") && e.contains("0.02"),
            "{e}"
        );
        let f = temp_file("f.csv", "t,a\n0,0\n0.02,abc\n");
        let e = read_two_column(&f).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("abc"), "{e}");
        let g = temp_file("g.csv", "0,0\n0.02,0.1,7\n");
        let e = read_two_column(&g).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("found 3"), "{e}");
        for p in [a, b, c, d, f, g] {
            let _ = std::fs::remove_file(p);
        }
        // Missing file: the path as resolved (parent canonicalized).
        let missing = PathBuf::from(DATA).join("../records/nope.AT2");
        let e = read_at2(&missing).unwrap_err().to_string();
        let expected = PathBuf::from(DATA).canonicalize().unwrap().join("nope.AT2");
        assert!(e.contains(&expected.display().to_string()), "{e}");
        assert!(matches!(
            read_two_column(&missing),
            Err(SeismicError::Io { .. })
        ));
    }

    #[test]
    fn scaling_interpolation_and_onset() {
        let m = read_at2(&data("RSN6_IMPVALL.I_I-ELC180-hor1.AT2")).unwrap();
        for pga in [0.34, 0.05, 0.1, 0.2, 0.3, 1.0 / 3.0] {
            let s = m.scaled_to_pga(pga).unwrap();
            let target = pga * G;
            assert!((s.pga() - target).abs() <= 1e-12 * target, "{pga}");
            assert_eq!(s.pga(), target, "exact to the bit");
            // Shape kept: ratio of two samples unchanged.
            assert!(
                (s.acceleration[100] / s.acceleration[0] - m.acceleration[100] / m.acceleration[0])
                    .abs()
                    < 1e-12
            );
        }
        assert!(
            m.scaled_to_pga(0.0)
                .unwrap()
                .acceleration
                .iter()
                .all(|&a| a == 0.0)
        );
        let e = m.scaled_to_pga(-0.1).unwrap_err().to_string();
        assert!(e.contains("-0.1"), "{e}");
        let zero = GroundMotion {
            name: "z".into(),
            dt: 0.01,
            acceleration: vec![0.0; 10],
        };
        assert!(matches!(
            zero.scaled_to_pga(0.1),
            Err(SeismicError::NullRecord { .. })
        ));
        // Linear interpolation, 0 outside.
        let r = GroundMotion {
            name: "r".into(),
            dt: 0.5,
            acceleration: vec![1.0, 3.0, -1.0],
        };
        assert_eq!(r.at(0.25), 2.0);
        assert_eq!(r.at(0.75), 1.0);
        assert_eq!(r.at(1.0), -1.0);
        assert_eq!(r.at(-0.01), 0.0);
        assert_eq!(r.at(1.01), 0.0);
        // Onset: the peak (2.18 s into the record) meets t = 4.05 s.
        let onset = m.onset_for_peak_at(4.05);
        assert!((onset - (4.05 - 2.18)).abs() < 1e-12);
        assert_eq!(m.at(4.05 - onset).abs(), m.pga());
    }

    #[test]
    fn significant_duration_of_a_uniform_record() {
        // Constant |a| over 10 s: I_A grows linearly, t5 = 0.5 s, t95 = 9.5 s.
        let r = GroundMotion {
            name: "u".into(),
            dt: 0.01,
            acceleration: (0..=1000)
                .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
                .collect(),
        };
        let (a, b) = r.significant_duration();
        assert!((a - 0.5).abs() < 1e-9 && (b - 9.5).abs() < 1e-9, "{a} {b}");
        assert!((r.arias_intensity() - PI / (2.0 * G) * 10.0).abs() < 1e-12);
    }

    #[test]
    fn stationary_process_matches_clough_penzien() {
        // 40 samples of the stationary process (S₀ = 1, 30 s at dt = 0.01 s);
        // Welch (Hann, 512-sample segments = 5.12 s, 50 % overlap), averaged;
        // one-sided target 4π S(2π f); in log bands (3 per octave) over
        // 1–15 Hz the mean estimate is compared with the mean target at the
        // same bins.
        let p = SyntheticParams::default();
        let seg = 512;
        let mut acc: Vec<f64> = Vec::new();
        let mut freq = Vec::new();
        let samples = 40;
        for s in 0..samples {
            let x = stationary_clough_penzien(&p, 1.0, &SampleKey::single(3, s)).unwrap();
            assert_eq!(x.len(), 3001);
            let w = welch(&x, 1.0 / p.dt, seg).unwrap();
            if acc.is_empty() {
                acc = vec![0.0; w.density.len()];
                freq = w.frequency.clone();
            }
            for (a, d) in acc.iter_mut().zip(&w.density) {
                *a += d / samples as f64;
            }
        }
        let r = 2f64.powf(1.0 / 3.0);
        let mut lo = 1.0;
        let mut worst: f64 = 0.0;
        while lo < 15.0 - 1e-9 {
            let hi = (lo * r).min(15.0);
            let idx: Vec<usize> = (0..freq.len())
                .filter(|&k| freq[k] >= lo && freq[k] < hi)
                .collect();
            let est: f64 = idx.iter().map(|&k| acc[k]).sum();
            let tgt: f64 = idx
                .iter()
                .map(|&k| 4.0 * PI * clough_penzien_psd(&p, 2.0 * PI * freq[k], 1.0))
                .sum();
            let err = est / tgt - 1.0;
            println!(
                "band {lo:.2}-{hi:.2} Hz ({} bins): error {:+.2} %",
                idx.len(),
                100.0 * err
            );
            worst = worst.max(err.abs());
            assert!(err.abs() < 0.15, "band {lo}-{hi}: {err}");
            lo = hi;
        }
        println!("worst band error {:.2} %", 100.0 * worst);
        // Clough–Penzien formula against a hand value: ω = ω_g = 5π, S₀ = 1:
        // KT = (ω_g⁴ + 4ζ²ω_g⁴)/(4ζ²ω_g⁴) = (1 + 1.44)/1.44;
        // HP = ω⁴/((ω_f² − ω²)² + 4ζ_f²ω_f²ω²) with ω_f = ω/10:
        // 1/((0.01 − 1)² + 1.44 · 0.01) = 1/0.9945.
        let v = clough_penzien_psd(&p, 5.0 * PI, 1.0);
        let hand = (2.44 / 1.44) / (0.99f64.powi(2) + 0.0144);
        assert!((v / hand - 1.0).abs() < 1e-12, "{v} vs {hand}");
    }

    #[test]
    fn synthetic_motion_is_enveloped_scaled_and_reproducible() {
        let p = SyntheticParams::default();
        let key = SampleKey::single(5, 2);
        let m = synthetic_ground_motion(&p, 0.34, &key).unwrap();
        assert_eq!(m.pga(), 0.34 * G);
        assert_eq!(m.acceleration.len(), 3001);
        let again = synthetic_ground_motion(&p, 0.34, &key).unwrap();
        assert_eq!(m, again);
        let other = synthetic_ground_motion(&p, 0.34, &SampleKey::single(5, 3)).unwrap();
        assert_ne!(m.acceleration, other.acceleration);
        // Envelope: mean square in the rise (0–2 s) against the plateau
        // (2–10 s), over 20 samples. Expected ratio ∫₀¹ s⁴ ds = 0.2.
        let ms = |x: &[f64], a: f64, b: f64| {
            let (i, j) = ((a / p.dt) as usize, (b / p.dt) as usize);
            x[i..j].iter().map(|v| v * v).sum::<f64>() / (j - i) as f64
        };
        let (mut rise, mut plateau, mut tail) = (0.0, 0.0, 0.0);
        for s in 0..20 {
            let g = synthetic_ground_motion(&p, 0.2, &SampleKey::single(8, s)).unwrap();
            rise += ms(&g.acceleration, 0.0, 2.0);
            plateau += ms(&g.acceleration, 2.0, 10.0);
            tail += ms(&g.acceleration, 25.0, 30.0);
        }
        let ratio = rise / plateau;
        println!("rise/plateau mean-square ratio {ratio:.3} (envelope: 0.200)");
        assert!((ratio - 0.2).abs() < 0.05, "{ratio}");
        assert!(tail / plateau < 0.01, "{}", tail / plateau);
        assert!((p.envelope(1.0) - 0.25).abs() < 1e-15);
        assert!((p.envelope(14.0) - (-1.0f64).exp()).abs() < 1e-15);
        // Errors.
        assert!(
            synthetic_ground_motion(&p, -0.1, &key)
                .unwrap_err()
                .to_string()
                .contains("-0.1")
        );
        let q = SyntheticParams { dt: 0.05, ..p };
        let e = synthetic_ground_motion(&q, 0.1, &key)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cutoff_frequency_hz") && e.contains("25"), "{e}");
        let q = SyntheticParams { zeta_g: -0.6, ..p };
        let e = synthetic_ground_motion(&q, 0.1, &key)
            .unwrap_err()
            .to_string();
        assert!(e.contains("zeta_g") && e.contains("-0.6"), "{e}");
    }
}
