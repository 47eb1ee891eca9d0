//! The excitation report of one sample (`vbcv excitation FILE --out DIR
//! [--sample N]`): tables and figures that show what a run will be driven by,
//! and that the simulated processes match their targets (paper §3, Figs. 3–5).
//!
//! [`write_excitation_report`] writes, for the excitations the case has:
//!
//! | file | content |
//! |---|---|
//! | `irregularity.parquet` | `x_m`, then `line<n>_<rail>_<direction>_mm` for the four rails of each line (mm) |
//! | `irregularity.svg` | the four profiles of each line against x, with the ±4 mm construction tolerance and the bridge ends (Fig. 3) |
//! | `irregularity_psd.svg` | Welch PSD of each rail profile (the lines pooled) and its 1/3-octave band means against the Eq. (13) target, log–log over the simulated band (Fig. 4) |
//! | `wind.parquet` | `t_s`, then `lateral_m_s_p<k>` and `vertical_m_s_p<k>` at a few wind points `k` (index in the geometry's wind points; positions in the file metadata) |
//! | `wind.svg` | along-wind (lateral) and vertical fluctuation at the mid-span deck point over the whole record, stationary start included (Fig. 5) |
//! | `wind_psd.svg` | Welch PSD at mid-span and averaged over the deck points against Kaimal (Eq. 15) and Lumley–Panofsky (Eq. 16) |
//! | `wind_coherence.svg` | estimated co-coherence of mid-span and two other deck points against Davenport's `exp(−C n Δ / Ū)` |
//! | `ground_motion.parquet` | `t_run_s`, `t_record_s`, `acceleration_m_s2`, `acceleration_g` of the scaled record |
//! | `ground_motion.svg` | the scaled record against run time with ±PGA, the run window and the on-span window |
//! | `hunting.parquet` | `wheelset`, `draw_wheelset` (the wheelset whose draw acts on it: its bogie's leading one), then the acting `amplitude_m`, `phase_rad`, `wavelength_m`, and `klingel_wavelength_m`, `bogie_wavelength_m` |
//!
//! Files are left out when the case lacks the excitation (no `[case.track]`,
//! no wind, no earthquake, hunting disabled or no container vehicle), and a
//! spectrum figure is left out when its process is identically zero (a
//! smooth track, still air) or too short to estimate.
//!
//! Every Parquet file carries key-value metadata: `vbcv_version`, `case`,
//! `source`, `base_seed`, `cell`, `sample` and the units.

use std::path::{Path, PathBuf};

use crate::error::VbcvError;
use crate::excitation::hunting::{HuntingDraw, acting_draw};
use crate::excitation::psd::{Spectrum, welch, welch_cross};
use crate::excitation::seeding::SampleKey;
use crate::excitation::seismic::G;
use crate::excitation::track::{CHINA_60KG_SEAMLESS, RailProfile, RailProfiles};
use crate::excitation::wind::{
    WindField, WindParams, davenport_coherence, kaimal_lateral_psd, lumley_panofsky_vertical_psd,
};
use crate::input::{Case, IrregularityKind, OnsetRule, SeismicDirection, SeismicOnset};
use crate::io::svg::{Figure, LinePlot, LineStyle, ReferenceLine, Series};
use crate::io::table::{self, ColumnData, Table, TableError};
use crate::sample::{ExcitationGeometry, ExcitationSample, ScaledGroundMotion};

/// The construction tolerance of the track irregularity drawn in
/// `irregularity.svg`, mm (paper §3.1: "within ± 4 mm").
pub const IRREGULARITY_TOLERANCE_MM: f64 = 4.0;

/// Shortest wind record (s) for which `wind_psd.svg` and `wind_coherence.svg`
/// are drawn: below it the frequency resolution says nothing about the
/// spectra.
pub const MIN_WIND_SPECTRUM_RECORD: f64 = 60.0;

/// Width of one figure panel, px.
const PANEL_W: f64 = 620.0;
/// Height of one figure panel, px.
const PANEL_H: f64 = 270.0;

/// One output, rendered in memory before anything is written.
enum Output {
    Parquet(Table, Vec<(String, String)>),
    Svg(String),
}

/// Writes the excitation report of `sample` into `out_dir` (created if
/// missing) and returns the paths written, in the order of the table in the
/// module documentation.
///
/// Everything is rendered in memory first, so a plotting problem writes
/// nothing. Each file is written atomically (temporary file, fsync, rename).
/// If a file cannot be written, the files already written by this call are
/// removed again (and `out_dir` too, if this call created it and it is
/// empty), so no partial report is left; the error is [`VbcvError::Io`]
/// naming the path. `sample` must come from `geometry` (same number of
/// wheelsets), else [`VbcvError::Internal`].
pub fn write_excitation_report(
    case: &Case,
    geometry: &ExcitationGeometry,
    sample: &ExcitationSample,
    out_dir: &Path,
) -> Result<Vec<PathBuf>, VbcvError> {
    if sample.hunting.len() != geometry.wheelsets.len() {
        return Err(VbcvError::Internal(format!(
            "excitation report: the sample has {} hunting draws but the geometry {} wheelsets",
            sample.hunting.len(),
            geometry.wheelsets.len()
        )));
    }
    check_shapes(sample)?;
    let meta = base_metadata(case, sample);
    let mut outputs: Vec<(&'static str, Output)> = Vec::new();
    if let Some(track) = &case.track
        && !sample.rails.is_empty()
        && sample.rails.iter().all(|r| !r.is_empty())
    {
        let band = track.band_wavelength_m;
        outputs.push((
            "irregularity.parquet",
            Output::Parquet(irregularity_table(&sample.rails)?, {
                let mut m = meta.clone();
                m.push(("units".into(), "x_m: m; profiles: mm".into()));
                m.push(("irregularity".into(), track_description(case)));
                m.push(("dx_m".into(), sample.rails[0].dx.to_string()));
                m
            }),
        ));
        outputs.push((
            "irregularity.svg",
            Output::Svg(irregularity_svg(case, geometry, sample)?),
        ));
        if track.irregularity == IrregularityKind::China60kgSeamless
            && let Some(svg) = irregularity_psd_svg(case, sample, band)?
        {
            outputs.push(("irregularity_psd.svg", Output::Svg(svg)));
        }
    }
    if let (Some(params), Some(field)) = (&case.wind, &sample.wind) {
        let chosen = report_points(params, geometry, field);
        if let Some(&mid) = chosen.first() {
            outputs.push((
                "wind.parquet",
                Output::Parquet(wind_table(field, &chosen)?, {
                    let mut m = meta.clone();
                    m.push(("units".into(), "t_s: s; fluctuations: m/s".into()));
                    m.push(("mean_speed_10m_m_s".into(), params.mean_speed.to_string()));
                    for &k in &chosen {
                        let p = field.points[k];
                        m.push((
                            format!("point_p{k}"),
                            format!(
                                "x_m={}, height_m={}, mean_speed_m_s={:.4}",
                                p.x, p.height, field.mean[k]
                            ),
                        ));
                    }
                    m
                }),
            ));
            outputs.push((
                "wind.svg",
                Output::Svg(wind_svg(case, &sample.key, geometry, params, field, mid)?),
            ));
            let deck = deck_points(params, field);
            if variance(&field.lateral[mid]) > 0.0
                && field.t_end() - field.t0 >= MIN_WIND_SPECTRUM_RECORD
            {
                if let Some(svg) = wind_psd_svg(case, &sample.key, params, field, mid, &deck)? {
                    outputs.push(("wind_psd.svg", Output::Svg(svg)));
                }
                if let Some(svg) = wind_coherence_svg(case, &sample.key, params, field, mid, &deck)?
                {
                    outputs.push(("wind_coherence.svg", Output::Svg(svg)));
                }
            }
        }
    }
    if let (Some(spec), Some(g)) = (&case.seismic, &sample.ground) {
        outputs.push((
            "ground_motion.parquet",
            Output::Parquet(ground_table(g)?, {
                let mut m = meta.clone();
                m.push((
                    "units".into(),
                    "t_run_s, t_record_s: s; acceleration_m_s2: m/s²; acceleration_g: g (9.80665 m/s²)"
                        .into(),
                ));
                m.push((
                    "record".into(),
                    spec.record
                        .entry_for(&sample.key)
                        .unwrap_or_default()
                        .to_string(),
                ));
                m.push(("pga_g".into(), spec.pga_g.to_string()));
                m.push(("direction".into(), direction_name(g.direction).into()));
                m.push(("onset_s".into(), g.onset.to_string()));
                m
            }),
        ));
        outputs.push((
            "ground_motion.svg",
            Output::Svg(ground_svg(
                case,
                &sample.key,
                geometry,
                spec.pga_g,
                &spec.onset,
                g,
            )?),
        ));
    }
    if case.hunting.enabled && !sample.hunting.is_empty() {
        outputs.push((
            "hunting.parquet",
            Output::Parquet(hunting_table(geometry, sample)?, {
                let mut m = meta.clone();
                m.push((
                    "units".into(),
                    "amplitude_m, wavelength_m: m; phase_rad: rad; z_h(x) = A sin(2π x / L + φ)"
                        .into(),
                ));
                m
            }),
        ));
    }
    write_all(out_dir, outputs)
}

/// Refuses a sample whose arrays do not fit together (possible only for a
/// sample built by hand), instead of indexing out of range later.
fn check_shapes(sample: &ExcitationSample) -> Result<(), VbcvError> {
    let bad = |what: String| Err(VbcvError::Internal(format!("excitation report: {what}")));
    for (i, r) in sample.rails.iter().enumerate() {
        if r.profiles.iter().any(|p| p.len() != r.len()) {
            return bad(format!(
                "the four rail profiles of line {} differ in length",
                i + 1
            ));
        }
        if !(r.dx > 0.0 && r.dx.is_finite() && r.x0.is_finite()) {
            return bad(format!(
                "line {}: invalid sampling x0 = {}, dx = {}",
                i + 1,
                r.x0,
                r.dx
            ));
        }
    }
    if let Some(w) = &sample.wind {
        let n = w.points.len();
        if w.lateral.len() != n || w.vertical.len() != n || w.mean.len() != n {
            return bad("the wind field's points, means and series differ in number".into());
        }
        let len = w.len();
        if w.lateral.iter().chain(&w.vertical).any(|v| v.len() != len) {
            return bad("the wind series differ in length".into());
        }
        if !(w.dt > 0.0 && w.dt.is_finite() && w.t0.is_finite()) {
            return bad(format!(
                "invalid wind sampling t0 = {}, dt = {}",
                w.t0, w.dt
            ));
        }
    }
    if let Some(g) = &sample.ground
        && !(g.motion.dt > 0.0 && g.motion.dt.is_finite() && g.onset.is_finite())
    {
        return bad(format!(
            "invalid ground motion dt = {}, onset = {}",
            g.motion.dt, g.onset
        ));
    }
    Ok(())
}

/// Creates `out_dir` and writes every output; undoes this call's writes on
/// failure.
fn write_all(
    out_dir: &Path,
    outputs: Vec<(&'static str, Output)>,
) -> Result<Vec<PathBuf>, VbcvError> {
    let existed = out_dir.is_dir();
    std::fs::create_dir_all(out_dir).map_err(|source| VbcvError::Io {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::with_capacity(outputs.len());
    for (name, out) in outputs {
        let path = out_dir.join(name);
        let result = match &out {
            Output::Parquet(t, m) => table::write_parquet(&path, t, m),
            Output::Svg(s) => table::write_atomic(&path, s.as_bytes()),
        };
        if let Err(e) = result {
            for p in &written {
                let _ = std::fs::remove_file(p);
            }
            if !existed {
                let _ = std::fs::remove_dir(out_dir);
            }
            return Err(table_error(&path, e));
        }
        written.push(path);
    }
    Ok(written)
}

fn table_error(path: &Path, e: TableError) -> VbcvError {
    VbcvError::from_write(path, e)
}

fn plot_error(name: &str, e: crate::io::svg::PlotError) -> VbcvError {
    VbcvError::Internal(format!("{name}: {e}"))
}

fn schema_error(name: &str, e: TableError) -> VbcvError {
    VbcvError::Internal(format!("{name}: {e}"))
}

fn base_metadata(case: &Case, sample: &ExcitationSample) -> Vec<(String, String)> {
    vec![
        ("vbcv_version".into(), env!("CARGO_PKG_VERSION").into()),
        ("case".into(), case.name.clone()),
        ("source".into(), case.source.display().to_string()),
        ("base_seed".into(), sample.key.base_seed.to_string()),
        ("cell".into(), sample.key.cell.to_string()),
        ("sample".into(), sample.key.sample.to_string()),
    ]
}

/// `case NAME, seed S, cell C, sample N`.
fn sample_label(case: &Case, sample_key: &SampleKey) -> String {
    format!(
        "{}, seed {}, cell {}, sample {}",
        case.name, sample_key.base_seed, sample_key.cell, sample_key.sample
    )
}

// ---------------------------------------------------------------------------
// Track irregularity
// ---------------------------------------------------------------------------

/// `left rail, vertical` etc.
fn rail_title(r: RailProfile) -> &'static str {
    match r {
        RailProfile::LeftVertical => "left rail, vertical",
        RailProfile::RightVertical => "right rail, vertical",
        RailProfile::LeftLateral => "left rail, lateral",
        RailProfile::RightLateral => "right rail, lateral",
    }
}

fn x_axis(r: &RailProfiles) -> Vec<f64> {
    (0..r.len()).map(|j| r.x0 + j as f64 * r.dx).collect()
}

fn irregularity_table(rails: &[RailProfiles]) -> Result<Table, VbcvError> {
    let name = "irregularity.parquet";
    let mut t = Table::new();
    t.push("x_m", ColumnData::F64(x_axis(&rails[0])))
        .map_err(|e| schema_error(name, e))?;
    for (i, r) in rails.iter().enumerate() {
        for rail in RailProfile::ALL {
            let mm: Vec<f64> = r.profiles[rail.index()].iter().map(|v| v * 1e3).collect();
            t.push(
                format!("line{}_{}", i + 1, rail.csv_column()),
                ColumnData::F64(mm),
            )
            .map_err(|e| schema_error(name, e))?;
        }
    }
    Ok(t)
}

fn std_dev(v: &[f64]) -> f64 {
    variance(v).sqrt()
}

/// Population variance about the mean (0 for fewer than two values).
fn variance(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n
}

fn irregularity_svg(
    case: &Case,
    geometry: &ExcitationGeometry,
    sample: &ExcitationSample,
) -> Result<String, VbcvError> {
    let peak_mm = sample
        .rails
        .iter()
        .flat_map(|r| r.profiles.iter().flatten())
        .fold(0.0f64, |m, v| m.max(v.abs() * 1e3));
    let lim = (IRREGULARITY_TOLERANCE_MM + 1.0).max((peak_mm * 1.1 * 2.0).ceil() / 2.0);
    let mut panels = Vec::new();
    for (i, r) in sample.rails.iter().enumerate() {
        let x = x_axis(r);
        for rail in RailProfile::ALL {
            let mm: Vec<f64> = r.profiles[rail.index()].iter().map(|v| v * 1e3).collect();
            let sigma = std_dev(&mm);
            let peak = mm.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let title = if sample.rails.len() > 1 {
                format!(
                    "Line {}, {} — σ = {sigma:.2} mm, max |r| = {peak:.2} mm",
                    i + 1,
                    rail_title(rail)
                )
            } else {
                let t = rail_title(rail);
                let mut c = t.chars();
                let cap: String = c
                    .next()
                    .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
                    .unwrap_or_default();
                format!("{cap} — σ = {sigma:.2} mm, max |r| = {peak:.2} mm")
            };
            let mut p = LinePlot::new(title, "x along the track (m)", "irregularity (mm)")
                .with_series(Series::new("", x.clone(), mm))
                .with_reference_line(ReferenceLine::horizontal(
                    IRREGULARITY_TOLERANCE_MM,
                    "+4 mm",
                ))
                .with_reference_line(ReferenceLine::horizontal(
                    -IRREGULARITY_TOLERANCE_MM,
                    "−4 mm",
                ));
            for (xb, label) in [(0.0, "bridge start"), (geometry.span, "bridge end")] {
                if xb > r.x0 && xb < r.x_end() {
                    p = p.with_reference_line(ReferenceLine::vertical(xb, label));
                }
            }
            p.y_range = Some((-lim, lim));
            p.x_range = Some((r.x0, r.x_end().max(r.x0 + r.dx)));
            panels.push(p);
        }
    }
    let title = format!(
        "Track irregularity ({}) — {}",
        track_description(case),
        sample_label(case, &sample.key)
    );
    Figure::new(title, panels, 2)
        .to_svg(PANEL_W, PANEL_H)
        .map_err(|e| plot_error("irregularity.svg", e))
}

/// What the profiles are made of, for figure titles.
fn track_description(case: &Case) -> String {
    let Some(t) = &case.track else {
        return "smooth".into();
    };
    let random = match t.irregularity {
        IrregularityKind::China60kgSeamless => {
            let b = t.band_wavelength_m;
            let scale = if t.scale == 1.0 {
                String::new()
            } else {
                format!(" × {}", t.scale)
            };
            Some(format!(
                "Eq. 13, Table 1{scale}, wavelengths {}–{} m",
                b[0], b[1]
            ))
        }
        IrregularityKind::None => None,
    };
    let csv = t.profile_csv.as_ref().map(|p| {
        format!(
            "profile {}",
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string())
        )
    });
    match (random, csv) {
        (Some(r), Some(c)) => format!("{r}, plus {c}"),
        (Some(r), None) => r,
        (None, Some(c)) => c,
        (None, None) => "smooth".into(),
    }
}

/// Largest power of two `≤ n` (0 for 0).
fn pow2_floor(n: usize) -> usize {
    if n == 0 {
        0
    } else {
        1usize << (usize::BITS - 1 - n.leading_zeros())
    }
}

/// Welch estimates of several equally sampled signals, averaged (each signal
/// an independent realization); `None` if any is too short.
fn pooled_welch(signals: &[&[f64]], fs: f64, segment: usize) -> Option<Spectrum> {
    let mut acc: Option<Spectrum> = None;
    for s in signals {
        let e = welch(s, fs, segment)?;
        acc = Some(match acc {
            None => e,
            Some(mut a) => {
                for (x, y) in a.density.iter_mut().zip(&e.density) {
                    *x += y;
                }
                a
            }
        });
    }
    let mut a = acc?;
    let n = signals.len() as f64;
    for x in &mut a.density {
        *x /= n;
    }
    Some(a)
}

/// Means of a spectrum in 1/3-octave bands between `lo` and `hi`, as points at
/// the bands' geometric centres (bands with no estimate are left out).
fn third_octave_means(s: &Spectrum, lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let r = 2f64.powf(1.0 / 3.0);
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return (xs, ys);
    }
    let mut a = lo;
    while a < hi * (1.0 - 1e-9) {
        let b = (a * r).min(hi);
        let vals: Vec<f64> = s
            .frequency
            .iter()
            .zip(&s.density)
            .filter(|(f, _)| **f >= a && **f < b)
            .map(|(_, d)| *d)
            .collect();
        if !vals.is_empty() {
            xs.push((a * b).sqrt());
            ys.push(vals.iter().sum::<f64>() / vals.len() as f64);
        }
        a = b;
    }
    (xs, ys)
}

fn irregularity_psd_svg(
    case: &Case,
    sample: &ExcitationSample,
    band: [f64; 2],
) -> Result<Option<String>, VbcvError> {
    let r0 = &sample.rails[0];
    let n = r0.len();
    let (f_lo, f_hi) = (1.0 / band[1], 1.0 / band[0]);
    // Segments long enough to resolve the longest wavelength of the band when
    // the profile allows it, else the whole profile.
    let want = ((band[1] / r0.dx).ceil() as usize).next_power_of_two();
    let seg = want.min(pow2_floor(n));
    if seg < 32 || sample.rails.iter().any(|r| r.len() != n || r.dx != r0.dx) {
        return Ok(None);
    }
    let fs = 1.0 / r0.dx;
    let scale = case.track.as_ref().map_or(1.0, |t| t.scale);
    let mut panels = Vec::new();
    for rail in RailProfile::ALL {
        let mm: Vec<Vec<f64>> = sample
            .rails
            .iter()
            .map(|r| r.profiles[rail.index()].iter().map(|v| v * 1e3).collect())
            .collect();
        if mm.iter().all(|v| variance(v) == 0.0) {
            return Ok(None);
        }
        let refs: Vec<&[f64]> = mm.iter().map(Vec::as_slice).collect();
        let Some(est) = pooled_welch(&refs, fs, seg) else {
            return Ok(None);
        };
        let (fx, fy): (Vec<f64>, Vec<f64>) = est
            .frequency
            .iter()
            .zip(&est.density)
            .filter(|(f, _)| **f >= f_lo * 0.999 && **f <= f_hi * 1.001)
            .map(|(f, d)| (*f, *d))
            .unzip();
        if fx.len() < 2 {
            return Ok(None);
        }
        let (bx, by) = third_octave_means(&est, f_lo, f_hi);
        let coeffs = &CHINA_60KG_SEAMLESS[rail.index()];
        let tx: Vec<f64> = (0..=200)
            .map(|i| f_lo * (f_hi / f_lo).powf(i as f64 / 200.0))
            .collect();
        let ty: Vec<f64> = tx.iter().map(|&f| coeffs.psd(f) * scale * scale).collect();
        let sigma_target = (coeffs.integral(f_lo, f_hi).max(0.0)).sqrt() * scale;
        let sigma_sim = (mm.iter().map(|v| variance(v)).sum::<f64>() / mm.len() as f64).sqrt();
        let segments = 2 * (n - seg) / seg + 1;
        let est_label = if mm.len() > 1 {
            format!("Welch, {} lines × {segments} segment(s)", mm.len())
        } else {
            format!("Welch, {segments} segment(s)")
        };
        let mut p = LinePlot::new(
            format!(
                "{} — σ = {sigma_sim:.2} mm (target {sigma_target:.2} mm)",
                capitalize(rail_title(rail))
            ),
            "spatial frequency f (1/m)",
            "PSD (mm²/(1/m))",
        )
        .with_series(Series::new(est_label, fx, fy))
        .with_series(Series::new("Eq. 13 target", tx, ty).with_style(LineStyle::Dashed));
        if !bx.is_empty() {
            p = p.with_series(
                Series::new("1/3-octave band means", bx, by).with_style(LineStyle::Markers),
            );
        }
        p.log_x = true;
        p.log_y = true;
        p.x_range = Some((f_lo, f_hi));
        panels.push(p);
    }
    let title = format!(
        "Track irregularity PSD vs Eq. 13 (Welch, Hann, {:.1} m segments, 50 % overlap; {}) — {}",
        seg as f64 * r0.dx,
        track_description(case),
        sample_label(case, &sample.key)
    );
    Figure::new(title, panels, 2)
        .to_svg(PANEL_W, PANEL_H + 20.0)
        .map(Some)
        .map_err(|e| plot_error("irregularity_psd.svg", e))
}

fn capitalize(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
        .unwrap_or_default()
}

// ---------------------------------------------------------------------------
// Wind
// ---------------------------------------------------------------------------

/// Indices of the points at the deck height (all points if none is).
fn deck_points(params: &WindParams, field: &WindField) -> Vec<usize> {
    let deck: Vec<usize> = (0..field.points.len())
        .filter(|&k| (field.points[k].height - params.deck_height).abs() < 1e-9)
        .collect();
    if deck.is_empty() {
        (0..field.points.len()).collect()
    } else {
        deck
    }
}

/// The point of `among` nearest to `x` (first on ties).
fn nearest(field: &WindField, among: &[usize], x: f64) -> Option<usize> {
    among.iter().copied().min_by(|&a, &b| {
        (field.points[a].x - x)
            .abs()
            .total_cmp(&(field.points[b].x - x).abs())
    })
}

/// The points written to `wind.parquet`: the mid-span deck point first, then
/// the deck points nearest to the quarter span and to the left support, and
/// the vehicle-height point nearest to mid-span (duplicates removed).
fn report_points(
    params: &WindParams,
    geometry: &ExcitationGeometry,
    field: &WindField,
) -> Vec<usize> {
    let deck = deck_points(params, field);
    let l = geometry.span;
    let upper: Vec<usize> = (0..field.points.len())
        .filter(|&k| (field.points[k].height - params.vehicle_height).abs() < 1e-9)
        .filter(|k| !deck.contains(k))
        .collect();
    let mut out = Vec::new();
    for k in [
        nearest(field, &deck, 0.5 * l),
        nearest(field, &deck, 0.25 * l),
        nearest(field, &deck, 0.0),
        nearest(field, &upper, 0.5 * l),
    ]
    .into_iter()
    .flatten()
    {
        if !out.contains(&k) {
            out.push(k);
        }
    }
    out
}

fn time_axis(field: &WindField) -> Vec<f64> {
    (0..field.len())
        .map(|i| field.t0 + i as f64 * field.dt)
        .collect()
}

fn wind_table(field: &WindField, chosen: &[usize]) -> Result<Table, VbcvError> {
    let name = "wind.parquet";
    let mut t = Table::new();
    t.push("t_s", ColumnData::F64(time_axis(field)))
        .map_err(|e| schema_error(name, e))?;
    for &k in chosen {
        t.push(
            format!("lateral_m_s_p{k}"),
            ColumnData::F64(field.lateral[k].clone()),
        )
        .map_err(|e| schema_error(name, e))?;
        t.push(
            format!("vertical_m_s_p{k}"),
            ColumnData::F64(field.vertical[k].clone()),
        )
        .map_err(|e| schema_error(name, e))?;
    }
    Ok(t)
}

/// `∫₀^{n_max} S dn` by Simpson's rule on 4000 intervals.
fn integrate_psd(s: impl Fn(f64) -> f64, n_max: f64) -> f64 {
    let m = 4000;
    let h = n_max / m as f64;
    let mut acc = s(0.0) + s(n_max);
    for i in 1..m {
        acc += s(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    acc * h / 3.0
}

/// Range `(−a, a)` covering `v` with a 10 % margin (1 when `v` is zero).
fn symmetric_range(v: &[f64]) -> (f64, f64) {
    let m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let a = if m > 0.0 { 1.1 * m } else { 1.0 };
    (-a, a)
}

fn wind_svg(
    case: &Case,
    key: &SampleKey,
    geometry: &ExcitationGeometry,
    params: &WindParams,
    field: &WindField,
    mid: usize,
) -> Result<String, VbcvError> {
    let p = field.points[mid];
    let u = field.mean[mid];
    let us = params.shear_velocity();
    let t = time_axis(field);
    let nmax = params.cutoff_frequency_hz;
    let target_w = integrate_psd(|n| kaimal_lateral_psd(n, p.height, u, us), nmax).sqrt();
    let target_v = integrate_psd(|n| lumley_panofsky_vertical_psd(n, p.height, u, us), nmax).sqrt();
    let (r0, r1) = geometry.t_range;
    // The run window as a zoom, when the record holds more than the run.
    let zoom = (field.t0 < r0 - field.dt && r1 > r0).then(|| {
        let idx: Vec<usize> = (0..t.len())
            .filter(|&i| t[i] >= r0 - 1e-9 && t[i] <= r1 + 1e-9)
            .collect();
        idx
    });
    let mut panels = Vec::new();
    for (label, data, target, sym) in [
        (
            "Along-wind (lateral, z)",
            &field.lateral[mid],
            target_w,
            "w",
        ),
        ("Vertical (y)", &field.vertical[mid], target_v, "v"),
    ] {
        let range = symmetric_range(data);
        let mut plot = LinePlot::new(
            format!(
                "{label} fluctuation {sym}{} — σ = {:.2} m/s (target {target:.2} m/s)",
                if zoom.is_some() { ", whole record" } else { "" },
                std_dev(data)
            ),
            if zoom.is_some() {
                "time t (s); t < 0: wind-only stationary start"
            } else {
                "time t (s)"
            },
            format!("{sym} (m/s)"),
        )
        .with_series(Series::new("", t.clone(), data.clone()));
        plot.x_range = Some((field.t0, field.t_end().max(field.t0 + field.dt)));
        plot.y_range = Some(range);
        if zoom.is_some() {
            plot = plot.with_reference_line(ReferenceLine::vertical(r0, ""));
        }
        panels.push(plot);
        if let Some(idx) = &zoom
            && idx.len() >= 2
        {
            let zt: Vec<f64> = idx.iter().map(|&i| t[i]).collect();
            let zd: Vec<f64> = idx.iter().map(|&i| data[i]).collect();
            let mut z = LinePlot::new(
                format!("{label} {sym}, coupled run {r0:.0}–{r1:.1} s"),
                "time t (s)",
                format!("{sym} (m/s)"),
            )
            .with_series(Series::new("", zt, zd));
            z.x_range = Some((r0, r1));
            z.y_range = Some(range);
            panels.push(z);
        }
    }
    let columns = if zoom.is_some() { 2 } else { 1 };
    let title = format!(
        "Fluctuating wind at mid-span (x = {:.2} m, height {:.1} m): Ū(10) = {} m/s, Ū = {:.2} m/s, u* = {:.3} m/s — {}",
        p.x,
        p.height,
        params.mean_speed,
        u,
        us,
        sample_label(case, key)
    );
    Figure::new(title, panels, columns)
        .to_svg(2.0 * PANEL_W / columns as f64, PANEL_H)
        .map_err(|e| plot_error("wind.svg", e))
}

/// Welch segment for the wind: about 100 s (a power of two of samples), at
/// most a quarter of the record when that leaves at least 32 samples.
fn wind_segment(field: &WindField) -> usize {
    let want = ((100.0 / field.dt).round() as usize)
        .max(32)
        .next_power_of_two();
    let quarter = pow2_floor(field.len() / 4);
    if quarter >= 32 {
        want.min(quarter)
    } else {
        pow2_floor(field.len())
    }
}

fn wind_psd_svg(
    case: &Case,
    key: &SampleKey,
    params: &WindParams,
    field: &WindField,
    mid: usize,
    deck: &[usize],
) -> Result<Option<String>, VbcvError> {
    let seg = wind_segment(field);
    if seg < 32 {
        return Ok(None);
    }
    let fs = 1.0 / field.dt;
    let p = field.points[mid];
    let u = field.mean[mid];
    let us = params.shear_velocity();
    let n_hi = params.cutoff_frequency_hz;
    // Deck points at the same height share the target spectrum.
    let same: Vec<usize> = deck
        .iter()
        .copied()
        .filter(|&k| field.points[k].height == p.height)
        .collect();
    let mut panels = Vec::new();
    for (comp, series, psd, label, eq) in [
        (
            "Along-wind (lateral) w",
            &field.lateral,
            kaimal_lateral_psd as fn(f64, f64, f64, f64) -> f64,
            "Kaimal (Eq. 15)",
            "S_w",
        ),
        (
            "Vertical v",
            &field.vertical,
            lumley_panofsky_vertical_psd,
            "Lumley–Panofsky (Eq. 16)",
            "S_v",
        ),
    ] {
        let Some(one) = welch(&series[mid], fs, seg) else {
            return Ok(None);
        };
        let refs: Vec<&[f64]> = same.iter().map(|&k| series[k].as_slice()).collect();
        let pooled = pooled_welch(&refs, fs, seg);
        // Positive frequencies strictly below the cut-off (the bin at the
        // cut-off holds only part of its cell's power).
        let keep = |s: &Spectrum| -> (Vec<f64>, Vec<f64>) {
            s.frequency
                .iter()
                .zip(&s.density)
                .filter(|(f, d)| **f > 0.0 && **f < n_hi * (1.0 - 1e-9) && **d > 0.0)
                .map(|(f, d)| (*f, *d))
                .unzip()
        };
        let (x1, y1) = keep(&one);
        if x1.len() < 2 {
            return Ok(None);
        }
        let (f_lo, f_hi) = (x1[0], x1[x1.len() - 1]);
        let tx: Vec<f64> = (0..=200)
            .map(|i| f_lo * (f_hi / f_lo).powf(i as f64 / 200.0))
            .collect();
        let ty: Vec<f64> = tx.iter().map(|&n| psd(n, p.height, u, us)).collect();
        let mut plot = LinePlot::new(
            format!(
                "{comp}: {eq}(n) at Ū = {u:.2} m/s, height {:.1} m",
                p.height
            ),
            "frequency n (Hz)",
            "PSD ((m/s)²/Hz)",
        )
        .with_series(Series::new(
            format!("simulated, mid-span (x = {:.1} m)", p.x),
            x1,
            y1,
        ));
        if let Some(pl) = pooled
            && same.len() > 1
        {
            let (x2, y2) = keep(&pl);
            if x2.len() >= 2 {
                plot = plot.with_series(Series::new(
                    format!("simulated, mean of {} deck points", same.len()),
                    x2,
                    y2,
                ));
            }
        }
        plot = plot.with_series(Series::new(label, tx, ty).with_style(LineStyle::Dashed));
        plot.log_x = true;
        plot.log_y = true;
        plot.x_range = Some((f_lo, n_hi));
        panels.push(plot);
    }
    let title = format!(
        "Wind PSD vs targets (Welch, Hann, {:.1} s segments, 50 % overlap, {:.0} s record) — {}",
        seg as f64 * field.dt,
        field.t_end() - field.t0,
        sample_label(case, key)
    );
    Figure::new(title, panels, 2)
        .to_svg(PANEL_W, PANEL_H + 40.0)
        .map(Some)
        .map_err(|e| plot_error("wind_psd.svg", e))
}

/// Welch cross-spectra of `pairs` of one component, summed (for pairs at
/// the same separation and mean speed, which share the target coherence).
fn pooled_cross(
    series: &[Vec<f64>],
    pairs: &[(usize, usize)],
    fs: f64,
    seg: usize,
) -> Option<(Vec<f64>, Vec<f64>)> {
    // (frequency, S_xx, S_yy, Re S_xy), summed over the pairs.
    type Sums = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);
    let mut acc: Option<Sums> = None;
    for &(a, b) in pairs {
        let c = welch_cross(&series[a], &series[b], fs, seg)?;
        match &mut acc {
            None => {
                acc = Some((
                    c.frequency,
                    c.sxx,
                    c.syy,
                    c.sxy.iter().map(|z| z.re).collect(),
                ))
            }
            Some((_, sxx, syy, re)) => {
                for k in 0..sxx.len() {
                    sxx[k] += c.sxx[k];
                    syy[k] += c.syy[k];
                    re[k] += c.sxy[k].re;
                }
            }
        }
    }
    let (f, sxx, syy, re) = acc?;
    let coh = re
        .iter()
        .zip(sxx.iter().zip(&syy))
        .map(|(c, (a, b))| {
            let d = (a * b).sqrt();
            if d > 0.0 { c / d } else { 0.0 }
        })
        .collect();
    Some((f, coh))
}

fn wind_coherence_svg(
    case: &Case,
    key: &SampleKey,
    params: &WindParams,
    field: &WindField,
    mid: usize,
    deck: &[usize],
) -> Result<Option<String>, VbcvError> {
    let p0 = field.points[mid];
    let same: Vec<usize> = deck
        .iter()
        .copied()
        .filter(|&k| field.points[k].height == p0.height)
        .collect();
    let sep = |a: usize, b: usize| (field.points[a].x - field.points[b].x).abs();
    let others: Vec<usize> = same.iter().copied().filter(|&k| k != mid).collect();
    // The nearest neighbour of mid-span, and a point about four times as far.
    let Some(&near) = others
        .iter()
        .min_by(|&&a, &&b| sep(a, mid).total_cmp(&sep(b, mid)))
    else {
        return Ok(None);
    };
    let d1 = sep(near, mid);
    if !(d1 > 0.0) {
        return Ok(None);
    }
    let mut partners = vec![near];
    if let Some(&far) = others
        .iter()
        .filter(|&&k| sep(k, mid) > 1.5 * d1)
        .min_by(|&&a, &&b| {
            (sep(a, mid) - 4.0 * d1)
                .abs()
                .total_cmp(&(sep(b, mid) - 4.0 * d1).abs())
        })
    {
        partners.push(far);
    }
    let seg = (wind_segment(field) / 4).max(32);
    if field.len() < seg {
        return Ok(None);
    }
    let fs = 1.0 / field.dt;
    let mut panels = Vec::new();
    for &k in &partners {
        let d = sep(k, mid);
        // Every deck pair at this separation (the field is homogeneous along
        // the span): their cross-spectra are pooled.
        let tol = 1e-6 * d.max(1.0);
        let mut pairs = Vec::new();
        for (i, &a) in same.iter().enumerate() {
            for &b in &same[i + 1..] {
                if (sep(a, b) - d).abs() <= tol {
                    pairs.push((a, b));
                }
            }
        }
        let u = field.mean[mid];
        for (comp, series, c) in [
            (
                "along-wind w",
                &field.lateral,
                params.coherence_decay_lateral,
            ),
            (
                "vertical v",
                &field.vertical,
                params.coherence_decay_vertical,
            ),
        ] {
            let Some((f, coh)) = pooled_cross(series, &pairs, fs, seg) else {
                return Ok(None);
            };
            // Up to where Davenport has fallen to e^−4 (or the cut-off).
            let n_hi = if c > 0.0 {
                (4.0 * u / (c * d)).min(params.cutoff_frequency_hz)
            } else {
                params.cutoff_frequency_hz
            };
            let (x, y): (Vec<f64>, Vec<f64>) = f
                .iter()
                .zip(&coh)
                .filter(|(f, _)| **f > 0.0 && **f <= n_hi)
                .map(|(f, g)| (*f, *g))
                .unzip();
            if x.len() < 2 {
                return Ok(None);
            }
            let tx: Vec<f64> = (0..=200).map(|i| n_hi * i as f64 / 200.0).collect();
            let ty: Vec<f64> = tx
                .iter()
                .map(|&n| davenport_coherence(n, d, u, c))
                .collect();
            let est = if pairs.len() > 1 {
                format!("simulated, {} pairs pooled", pairs.len())
            } else {
                format!(
                    "simulated, x = {:.2} and {:.2} m",
                    field.points[pairs[0].0].x, field.points[pairs[0].1].x
                )
            };
            let mut plot = LinePlot::new(
                format!("{}: separation Δ = {d:.2} m, C = {c}", capitalize(comp)),
                "frequency n (Hz)",
                "co-coherence",
            )
            .with_series(Series::new(est, x, y))
            .with_series(
                Series::new("Davenport exp(−C n Δ / Ū)", tx, ty).with_style(LineStyle::Dashed),
            );
            plot.x_range = Some((0.0, n_hi));
            plot.y_range = Some((-0.2, 1.05));
            panels.push(plot);
        }
    }
    let title = format!(
        "Wind co-coherence of deck points at {:.1} m height (Welch, {:.1} s segments; Ū = {:.2} m/s) — {}",
        p0.height,
        seg as f64 * field.dt,
        field.mean[mid],
        sample_label(case, key)
    );
    Figure::new(title, panels, 2)
        .to_svg(PANEL_W, PANEL_H)
        .map(Some)
        .map_err(|e| plot_error("wind_coherence.svg", e))
}

// ---------------------------------------------------------------------------
// Ground motion
// ---------------------------------------------------------------------------

fn direction_name(d: SeismicDirection) -> &'static str {
    match d {
        SeismicDirection::Lateral => "lateral (z)",
        SeismicDirection::Vertical => "vertical (y)",
    }
}

fn ground_table(g: &ScaledGroundMotion) -> Result<Table, VbcvError> {
    let name = "ground_motion.parquet";
    let m = &g.motion;
    let tr: Vec<f64> = (0..m.acceleration.len()).map(|i| i as f64 * m.dt).collect();
    let mut t = Table::new();
    t.push(
        "t_run_s",
        ColumnData::F64(tr.iter().map(|x| x + g.onset).collect()),
    )
    .map_err(|e| schema_error(name, e))?;
    t.push("t_record_s", ColumnData::F64(tr))
        .map_err(|e| schema_error(name, e))?;
    t.push("acceleration_m_s2", ColumnData::F64(m.acceleration.clone()))
        .map_err(|e| schema_error(name, e))?;
    t.push(
        "acceleration_g",
        ColumnData::F64(m.acceleration.iter().map(|a| a / G).collect()),
    )
    .map_err(|e| schema_error(name, e))?;
    Ok(t)
}

fn ground_svg(
    case: &Case,
    key: &SampleKey,
    geometry: &ExcitationGeometry,
    pga_g: f64,
    onset: &SeismicOnset,
    g: &ScaledGroundMotion,
) -> Result<String, VbcvError> {
    let m = &g.motion;
    let t: Vec<f64> = (0..m.acceleration.len())
        .map(|i| g.onset + i as f64 * m.dt)
        .collect();
    let pga = pga_g * G;
    let (r0, r1) = geometry.t_range;
    let (w0, w1) = geometry.on_span_window;
    let rule = match onset {
        SeismicOnset::Named(OnsetRule::PeakOnSpan) => "peak-on-span",
        SeismicOnset::Named(OnsetRule::Random) => "random",
        SeismicOnset::Time(_) => "fixed time",
    };
    let a = if pga > 0.0 { 1.15 * pga } else { 1.0 };
    let with_pga = |mut plot: LinePlot| {
        if pga > 0.0 {
            plot = plot
                .with_reference_line(ReferenceLine::horizontal(pga, format!("+PGA = {pga_g} g")))
                .with_reference_line(ReferenceLine::horizontal(-pga, format!("−PGA = {pga_g} g")));
        }
        plot.y_range = Some((-a, a));
        plot
    };
    // Whole record against run time, with the run window marked.
    let mut whole = with_pga(
        LinePlot::new(
            format!(
                "Whole record: onset {:.3} s ({rule}), strongest shaking at t = {:.3} s",
                g.onset,
                g.peak_run_time()
            ),
            "run time t (s)",
            "ground acceleration (m/s²)",
        )
        .with_series(Series::new("", t.clone(), m.acceleration.clone())),
    );
    whole = whole
        .with_reference_line(ReferenceLine::vertical(r0, "run start"))
        .with_reference_line(ReferenceLine::vertical(r1, "run end"));
    let lo = t.first().copied().unwrap_or(0.0).min(r0);
    let hi = t.last().copied().unwrap_or(0.0).max(r1);
    whole.x_range = Some((lo, hi.max(lo + m.dt)));
    let mut panels = vec![whole];
    // The run window, sampled at the record's step.
    if r1 > r0 {
        // At the record's step, or coarser for a very long run.
        let step = m.dt.max((r1 - r0) / 200_000.0);
        let n = ((r1 - r0) / step).ceil() as usize;
        let zt: Vec<f64> = (0..=n).map(|i| (r0 + i as f64 * step).min(r1)).collect();
        let za: Vec<f64> = zt.iter().map(|&x| g.acceleration_at(x)).collect();
        let mut zoom = with_pga(
            LinePlot::new(
                format!("Coupled run {r0:.0}–{r1:.1} s: vehicles on the span {w0:.2}–{w1:.2} s"),
                "run time t (s)",
                "ground acceleration (m/s²)",
            )
            .with_series(Series::new("", zt, za)),
        );
        for (x, label) in [(w0, "first wheel on span"), (w1, "last wheel off span")] {
            if (x - r0).abs() > 1e-9 && (x - r1).abs() > 1e-9 {
                zoom = zoom.with_reference_line(ReferenceLine::vertical(x, label));
            }
        }
        zoom.x_range = Some((r0, r1));
        panels.push(zoom);
    }
    let title = format!(
        "Ground motion {}, {}, scaled to PGA = {pga_g} g = {pga:.3} m/s² — {}",
        m.name,
        direction_name(g.direction),
        sample_label(case, key)
    );
    Figure::new(title, panels, 1)
        .to_svg(2.0 * PANEL_W, PANEL_H)
        .map_err(|e| plot_error("ground_motion.svg", e))
}

// ---------------------------------------------------------------------------
// Hunting
// ---------------------------------------------------------------------------

fn hunting_table(
    geometry: &ExcitationGeometry,
    sample: &ExcitationSample,
) -> Result<Table, VbcvError> {
    let name = "hunting.parquet";
    // Each wheelset's row holds the draw that acts on it: the trailing
    // wheelset of a bogie follows the leading one's (acting_draw), so the
    // trailing wheelset's own draw, which never acts, is not written.
    let n = sample.hunting.len();
    let lead: Vec<usize> = (0..n).map(acting_draw).collect();
    let acting: Vec<HuntingDraw> = lead
        .iter()
        .map(|&k| sample.hunting.get(k).copied())
        .collect::<Option<_>>()
        .ok_or_else(|| {
            VbcvError::Internal(format!(
                "{name}: {n} hunting draws do not make whole bogies (two wheelsets each)"
            ))
        })?;
    let mut t = Table::new();
    let cols: [(&str, ColumnData); 7] = [
        ("wheelset", ColumnData::U64((0..n as u64).collect())),
        (
            "draw_wheelset",
            ColumnData::U64(lead.iter().map(|&k| k as u64).collect()),
        ),
        (
            "amplitude_m",
            ColumnData::F64(acting.iter().map(|h| h.amplitude).collect()),
        ),
        (
            "phase_rad",
            ColumnData::F64(acting.iter().map(|h| h.phase).collect()),
        ),
        (
            "wavelength_m",
            ColumnData::F64(acting.iter().map(|h| h.wavelength).collect()),
        ),
        (
            "klingel_wavelength_m",
            ColumnData::F64(
                geometry
                    .wheelsets
                    .iter()
                    .map(|w| w.klingel_wavelength)
                    .collect(),
            ),
        ),
        (
            "bogie_wavelength_m",
            ColumnData::F64(
                geometry
                    .wheelsets
                    .iter()
                    .map(|w| w.bogie_wavelength)
                    .collect(),
            ),
        ),
    ];
    for (n, c) in cols {
        t.push(n, c).map_err(|e| schema_error(name, e))?;
    }
    Ok(t)
}
