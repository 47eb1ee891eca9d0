//! Dependency-free SVG plotting for `vbcv`.
//!
//! Three kinds of figure are supported, each rendered to a self-contained SVG
//! string (no fonts, scripts or external references; text uses
//! `font-family="sans-serif"`):
//!
//! * [`LinePlot`]: time histories and PSDs — axes with 1-2-5 "nice" ticks,
//!   optional log axes, a legend placed where it does not cover data, and
//!   optional reference lines such as a deflection limit "L/900 = 36 mm".
//! * [`Figure`]: several [`LinePlot`] panels laid out in a grid in one SVG.
//! * [`ContourPlot`]: a "safe zone" map of `z[iy][ix]` over a rectilinear grid,
//!   with filled contour bands (viridis-like colours), a colour bar, the limit
//!   contour drawn thick and the safe side (`z < limit`) hatched and labelled.
//!
//! The building blocks [`nice_ticks`], [`log_ticks`] and [`contour_segments`]
//! are public as well. No function in this module panics on bad input: invalid
//! data are reported as a [`PlotError`].
//!
//! Coordinates in the output are rounded to 0.1 px to keep files compact.
//!
//! The module is split by plot kind: [`line`] (line plots and figures of
//! panels), [`contour`] (the filled contour maps); this file holds what
//! both draw with (ticks, axes, text, colours, clipping). Each renderer is
//! split by drawing stage (layout; fills or series; axes; reference lines,
//! legend or colour bar and key; labels).
//!
//! Why this is hand-written and not `plotters` (tried for the line plots,
//! issue 16): with its SVG backend and no font features it prints raw `f64`
//! tick labels on log axes, cannot choose 1-2-5 ticks within a decade, uses
//! fixed margins that clipped the labels, and puts the legend in a fixed corner
//! over the data. docs/DESIGN.md §9 gives the details.

use std::fmt::{self, Write as _};

/// `write!` into a `String`, ignoring the (impossible) formatting error.
macro_rules! w {
    ($dst:expr, $($arg:tt)*) => {{
        let _ = write!($dst, $($arg)*);
    }};
}

pub mod contour;
pub mod line;
#[cfg(test)]
mod tests;

pub use contour::{ContourPlot, contour_segments};
pub use line::{Figure, LinePlot, LineStyle, ReferenceLine, Series};

// ---------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------

/// Why a plot could not be rendered.
#[derive(Debug, Clone, PartialEq)]
pub enum PlotError {
    /// There is nothing to plot (no series, no finite points, no panels, …).
    Empty(String),
    /// Two arrays that must have the same length do not.
    LengthMismatch {
        /// What was being compared.
        what: String,
        /// The required length.
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// A value that must be finite (axis range, reference line, limit, level,
    /// grid coordinate, …) is NaN or infinite.
    NonFinite(String),
    /// An axis range is empty, inverted, or not positive on a log axis.
    InvalidRange(String),
    /// The requested picture size (or grid layout) is unusable.
    InvalidSize(String),
    /// Grid coordinates of a contour plot are not strictly monotonic.
    NotMonotonic(String),
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::Empty(s) => write!(f, "nothing to plot: {s}"),
            PlotError::LengthMismatch {
                what,
                expected,
                found,
            } => write!(
                f,
                "length mismatch in {what}: expected {expected}, found {found}"
            ),
            PlotError::NonFinite(s) => write!(f, "non-finite value: {s}"),
            PlotError::InvalidRange(s) => write!(f, "invalid axis range: {s}"),
            PlotError::InvalidSize(s) => write!(f, "invalid size: {s}"),
            PlotError::NotMonotonic(s) => write!(f, "grid not strictly monotonic: {s}"),
        }
    }
}

impl std::error::Error for PlotError {}

// ---------------------------------------------------------------------------
// Small helpers: numbers, text, colours
// ---------------------------------------------------------------------------

/// Tick-label font size (px).
const FONT_TICK: f64 = 11.0;
/// Axis-label font size (px).
const FONT_LABEL: f64 = 12.0;

/// The space below a plot area (px): the tick labels, and the axis label
/// when there is one. Shared by the line and contour plots.
fn bottom_margin(x_label: &str) -> f64 {
    10.0 + FONT_TICK
        + if x_label.is_empty() {
            4.0
        } else {
            FONT_LABEL + 10.0
        }
}
/// Title font size (px).
const FONT_TITLE: f64 = 14.0;
/// Average glyph advance of a sans-serif font, in em (slightly generous).
const CHAR_EM: f64 = 0.58;
/// Colour cycle of the series (colour-blind-friendly "tab10").
const PALETTE: [&str; 10] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];
/// Colour of reference lines and the limit contour.
const LIMIT_COLOUR: &str = "#e0002a";
/// White outline drawn under text that may sit on top of data.
const HALO: &str =
    r#" stroke="white" stroke-width="3" stroke-linejoin="round" paint-order="stroke""#;
/// Fill of missing (NaN) contour cells.
const MISSING_COLOUR: &str = "#bbbbbb";
/// Viridis sampled at 0, 1/8, …, 1.
const VIRIDIS: [(f64, f64, f64); 9] = [
    (68.0, 1.0, 84.0),
    (71.0, 45.0, 123.0),
    (59.0, 82.0, 139.0),
    (44.0, 114.0, 142.0),
    (33.0, 145.0, 140.0),
    (40.0, 174.0, 128.0),
    (94.0, 201.0, 98.0),
    (173.0, 220.0, 48.0),
    (253.0, 231.0, 37.0),
];

/// A pixel coordinate, displayed rounded to 0.1 without trailing ".0".
#[derive(Clone, Copy)]
struct P(f64);

impl fmt::Display for P {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = if self.0.is_finite() {
            self.0.clamp(-1e8, 1e8)
        } else {
            0.0
        };
        let t = (v * 10.0).round() as i64;
        if t < 0 {
            f.write_str("-")?;
        }
        let a = t.unsigned_abs();
        write!(f, "{}", a / 10)?;
        if !a.is_multiple_of(10) {
            write!(f, ".{}", a % 10)?;
        }
        Ok(())
    }
}

/// Escape text for XML character data and attribute values; characters that
/// are not allowed in XML 1.0 are dropped.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            '\t' | '\n' | '\r' => o.push(' '),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => {}
            c => o.push(c),
        }
    }
    o
}

/// Estimated rendered width (px) of `s` at font size `font`.
fn text_width(s: &str, font: f64) -> f64 {
    s.chars().count() as f64 * CHAR_EM * font
}

/// `10^e`, correctly rounded (0 / inf outside the f64 range).
fn pow10(e: i32) -> f64 {
    format!("1e{e}").parse().unwrap_or(1.0)
}

/// `k * m * 10^e` computed so that e.g. `3 * 2 * 10^-1` is exactly `0.6`.
fn scaled(km: i64, e: i32) -> f64 {
    if e >= 0 {
        km as f64 * pow10(e)
    } else if e >= -22 {
        km as f64 / pow10(-e)
    } else {
        km as f64 * pow10(e)
    }
}

/// Plain shortest formatting, switching to exponent notation for very large or
/// small magnitudes.
fn fmt_general(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v.is_nan() { "NaN".into() } else { "0".into() };
    }
    let a = v.abs();
    if (1e-4..1e6).contains(&a) {
        // Trim float noise such as 0.30000000000000004.
        let s = format!("{:.10}", v);
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        trim_exp(&format!("{:.6e}", v))
    }
}

/// Remove trailing zeros from the mantissa of an exponent-format number.
fn trim_exp(s: &str) -> String {
    match s.split_once('e') {
        Some((m, e)) => {
            let m = if m.contains('.') {
                m.trim_end_matches('0').trim_end_matches('.')
            } else {
                m
            };
            format!("{m}e{e}")
        }
        None => s.to_string(),
    }
}

/// Viridis-like colour for `t` in [0, 1].
fn viridis(t: f64) -> String {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = t * (VIRIDIS.len() - 1) as f64;
    let i = (s.floor() as usize).min(VIRIDIS.len() - 2);
    let f = s - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let c = |u: f64, v: f64| (u + (v - u) * f).round().clamp(0.0, 255.0) as u8;
    format!("#{:02x}{:02x}{:02x}", c(a.0, b.0), c(a.1, b.1), c(a.2, b.2))
}

/// Write a `<text>` element. `markup` must already be XML-escaped.
fn text(out: &mut String, x: f64, y: f64, size: f64, anchor: &str, markup: &str, extra: &str) {
    w!(
        out,
        r#"<text x="{}" y="{}" font-size="{}" text-anchor="{}"{}>{}</text>"#,
        P(x),
        P(y),
        P(size),
        anchor,
        extra,
        markup
    );
}

/// `s`, shortened with "…" so that it fits in `avail` px at size `font`.
fn truncate(s: &str, font: f64, avail: f64) -> String {
    if text_width(s, font) <= avail {
        return s.to_string();
    }
    let n = ((avail / (CHAR_EM * font)) as usize)
        .saturating_sub(1)
        .max(1);
    let mut t: String = s.chars().take(n).collect();
    t.push('…');
    t
}

/// Largest font size ≤ `size` (but ≥ 8) at which `s` fits in `avail` px.
fn fit_font(s: &str, size: f64, avail: f64) -> f64 {
    let wdt = text_width(s, size);
    if wdt <= avail || wdt <= 0.0 {
        size
    } else {
        (size * avail / wdt).max(8.0)
    }
}

fn check_size(w: f64, h: f64) -> Result<(), PlotError> {
    if !(w.is_finite() && h.is_finite()) || w < 60.0 || h < 60.0 || w > 1e5 || h > 1e5 {
        return Err(PlotError::InvalidSize(format!(
            "width and height must be finite and within 60..100000 px, got {w} x {h}"
        )));
    }
    Ok(())
}

fn svg_open(out: &mut String, w: f64, h: f64) {
    w!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{0}" height="{1}" viewBox="0 0 {0} {1}" font-family="sans-serif">"#,
        P(w),
        P(h)
    );
    out.push('\n');
    w!(
        out,
        r#"<rect width="{}" height="{}" fill="white"/>"#,
        P(w),
        P(h)
    );
    out.push('\n');
}

// ---------------------------------------------------------------------------
// Ticks
// ---------------------------------------------------------------------------

/// Split a raw step into a nice `m * 10^e` with `m` in {1, 2, 5}.
fn nice_step(raw: f64) -> (i64, i32) {
    let mut e = raw.log10().floor() as i32;
    let mut m = raw / pow10(e);
    if m < 1.0 {
        e -= 1;
        m *= 10.0;
    } else if m >= 10.0 {
        e += 1;
        m /= 10.0;
    }
    // Nearest of 1, 2, 5, 10 in the log sense.
    if m < 2f64.sqrt() {
        (1, e)
    } else if m < 10f64.sqrt() {
        (2, e)
    } else if m < 50f64.sqrt() {
        (5, e)
    } else {
        (1, e + 1)
    }
}

/// Pad a degenerate (empty or nearly empty) range so that it can be plotted.
fn pad_degenerate(lo: f64, hi: f64) -> (f64, f64) {
    let mid = 0.5 * lo + 0.5 * hi;
    if hi - lo > mid.abs() * 1e-12 && hi - lo > f64::MIN_POSITIVE {
        return (lo, hi);
    }
    let pad = if mid == 0.0 { 1.0 } else { mid.abs() * 0.1 };
    (mid - pad, mid + pad)
}

/// Nice tick positions covering `[lo, hi]` with about `target` ticks.
///
/// The step is `m * 10^e` with `m` in {1, 2, 5}; the ticks are the multiples
/// of the step from the largest one `<= lo` to the smallest one `>= hi`, so the
/// first tick is `<= lo` and the last `>= hi` (ticks that lie within rounding
/// noise of `lo`/`hi` count as `lo`/`hi`). Values are computed as
/// `k * m / 10^-e`, so `nice_ticks(0.0, 1.0, 5)` gives exactly
/// `[0, 0.2, 0.4, 0.6, 0.8, 1]`. `lo > hi` is accepted (swapped); a degenerate
/// range is padded; non-finite input gives an empty vector. For logarithmic
/// axes see [`log_ticks`].
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !lo.is_finite() || !hi.is_finite() {
        return Vec::new();
    }
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let (lo, hi) = pad_degenerate(lo, hi);
    let intervals = target.max(2) - 1;
    let raw = (hi / 2.0 - lo / 2.0) / intervals as f64 * 2.0;
    if !(raw.is_finite() && raw > 0.0) {
        return vec![lo, hi];
    }
    let (m, e) = nice_step(raw);
    let step = scaled(m, e);
    if !(step.is_finite() && step > 0.0) {
        return vec![lo, hi];
    }
    let k0 = (lo / step + 1e-9).floor();
    let k1 = (hi / step - 1e-9).ceil();
    if !(k0.is_finite() && k1.is_finite()) || k1 - k0 > 10_000.0 || k0.abs() > 1e15 {
        return vec![lo, hi];
    }
    let (k0, k1) = (k0 as i64, k1 as i64);
    (k0..=k1.max(k0 + 1)).map(|k| scaled(k * m, e)).collect()
}

/// Logarithmic-axis ticks covering `[lo, hi]` (both must be `> 0`).
///
/// Returns the decades `10^k` from the one `<= lo` to the one `>= hi`; when
/// the range spans at most three decades the 2× and 5× sub-ticks are included,
/// and when it spans more than ten only every n-th decade is kept. Invalid
/// input (non-finite or non-positive) gives an empty vector.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > 0.0) {
        return Vec::new();
    }
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let k0 = (lo.log10() + 1e-9).floor() as i32;
    let mut k1 = (hi.log10() - 1e-9).ceil() as i32;
    if k1 <= k0 {
        k1 = k0 + 1;
    }
    let n = k1 - k0;
    let mut out = Vec::new();
    if n <= 3 {
        for k in k0..k1 {
            for m in [1, 2, 5] {
                out.push(format!("{m}e{k}").parse().unwrap_or(0.0));
            }
        }
        out.push(pow10(k1));
    } else {
        let stride = (n + 9) / 10;
        let mut k = k0.div_euclid(stride) * stride;
        loop {
            out.push(pow10(k));
            if k >= k1 {
                break;
            }
            k += stride;
        }
    }
    out.retain(|v: &f64| v.is_finite() && *v > 0.0);
    out
}

/// A tick label: XML markup and its estimated width in em.
#[derive(Debug, Clone)]
struct TickLabel {
    markup: String,
    em: f64,
}

impl TickLabel {
    fn plain(s: &str) -> Self {
        TickLabel {
            markup: esc(s),
            em: s.chars().count() as f64 * CHAR_EM,
        }
    }
}

/// Format linear tick values that are multiples of `step`.
fn linear_labels(ticks: &[f64], step: f64) -> Vec<TickLabel> {
    let e = if step > 0.0 && step.is_finite() {
        (step.log10() + 1e-6).floor() as i32
    } else {
        0
    };
    let maxabs = ticks.iter().fold(0.0f64, |a, t| a.max(t.abs()));
    let sci = maxabs >= 1e6 || (maxabs > 0.0 && maxabs < 1e-3);
    ticks
        .iter()
        .map(|&v| {
            let s = if v.abs() < step.abs() * 1e-6 || v == 0.0 {
                "0".to_string()
            } else if sci {
                let own = (v.abs().log10() + 1e-9).floor() as i32;
                let p = (own - e).clamp(0, 15) as usize;
                trim_exp(&format!("{:.*e}", p, v))
            } else {
                let d = (-e).clamp(0, 15) as usize;
                let s = format!("{:.*}", d, v);
                if s.trim_start_matches('-')
                    .chars()
                    .all(|c| c == '0' || c == '.')
                {
                    "0".to_string()
                } else {
                    s
                }
            };
            TickLabel::plain(&s)
        })
        .collect()
}

/// Label of a log-axis tick: plain for moderate magnitudes, `m×10^k` otherwise.
fn log_label(v: f64) -> TickLabel {
    let k = (v.log10() + 1e-9).floor() as i32;
    let m = v / pow10(k);
    let mr = m.round();
    if (-3..=4).contains(&k) || (m - mr).abs() > 1e-6 {
        return TickLabel::plain(&fmt_general(v));
    }
    let ks = k.to_string();
    let sup = format!(r#"<tspan dy="-5" font-size="8">{ks}</tspan>"#);
    let exp_em = ks.len() as f64 * CHAR_EM * 0.75;
    if mr == 1.0 {
        TickLabel {
            markup: format!("10{sup}"),
            em: 2.0 * CHAR_EM + exp_em,
        }
    } else {
        TickLabel {
            markup: format!("{}×10{sup}", mr as i64),
            em: 4.0 * CHAR_EM + exp_em,
        }
    }
}

/// One plot axis: range, ticks inside the range, and their labels.
#[derive(Debug, Clone)]
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
    ticks: Vec<f64>,
    labels: Vec<TickLabel>,
}

impl Axis {
    fn new(lo: f64, hi: f64, log: bool, target: usize) -> Axis {
        let mut ax = Axis {
            lo,
            hi,
            log,
            ticks: Vec::new(),
            labels: Vec::new(),
        };
        if log {
            let (a, b) = (lo.log10(), hi.log10());
            let tol = (b - a) * 1e-9;
            let ticks: Vec<f64> = log_ticks(lo, hi)
                .into_iter()
                .filter(|t| {
                    let l = t.log10();
                    l >= a - tol && l <= b + tol
                })
                .collect();
            if ticks.len() >= 2 {
                ax.labels = ticks.iter().map(|&t| log_label(t)).collect();
                ax.ticks = ticks;
                return ax;
            }
        }
        let all = nice_ticks(lo, hi, target);
        let step = if all.len() >= 2 {
            all[1] - all[0]
        } else {
            hi - lo
        };
        let tol = (hi - lo) * 1e-9;
        ax.ticks = all
            .into_iter()
            .filter(|&t| t >= lo - tol && t <= hi + tol)
            .collect();
        ax.labels = linear_labels(&ax.ticks, step);
        ax
    }

    /// Position of `v` as a fraction of the axis length (0 at `lo`).
    fn frac(&self, v: f64) -> f64 {
        let f = if self.log {
            let (a, b) = (self.lo.log10(), self.hi.log10());
            (v.log10() - a) / (b - a)
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        if f.is_finite() {
            f.clamp(-1e9, 1e9)
        } else if f > 0.0 {
            1e9
        } else {
            -1e9
        }
    }

    fn max_label_width(&self, font: f64) -> f64 {
        self.labels.iter().fold(0.0, |a, l| a.max(l.em * font))
    }
}

/// Choose a target tick count for an axis of `len` px whose labels are about
/// `spacing` px apart, and build the axis; for horizontal axes labels must not
/// overlap.
fn build_axis(lo: f64, hi: f64, log: bool, len: f64, spacing: f64, horizontal: bool) -> Axis {
    let mut target = ((len / spacing) as usize).clamp(2, 10);
    // Prefer at least three labelled ticks.
    for t in target..target + 6 {
        if Axis::new(lo, hi, log, t).ticks.len() >= 3 {
            target = t;
            break;
        }
    }
    loop {
        let ax = Axis::new(lo, hi, log, target);
        if !horizontal || target <= 2 || ax.ticks.len() < 2 {
            return ax;
        }
        // Smallest pixel gap between neighbouring ticks vs widest label.
        let gap = ax
            .ticks
            .windows(2)
            .map(|p| (ax.frac(p[1]) - ax.frac(p[0])).abs() * len)
            .fold(f64::INFINITY, f64::min);
        let widest = ax.max_label_width(FONT_TICK);
        if gap >= widest + 8.0 {
            return ax;
        }
        target -= 1;
    }
}

/// Axis range from an optional user range and the data bounds.
fn axis_range(
    user: Option<(f64, f64)>,
    data: (f64, f64),
    log: bool,
    pad: f64,
    name: &str,
) -> Result<(f64, f64), PlotError> {
    if let Some((a, b)) = user {
        if !(a.is_finite() && b.is_finite()) {
            return Err(PlotError::NonFinite(format!("{name}_range ({a}, {b})")));
        }
        if a >= b {
            return Err(PlotError::InvalidRange(format!(
                "{name}_range ({a}, {b}) must have lo < hi"
            )));
        }
        if log && a <= 0.0 {
            return Err(PlotError::InvalidRange(format!(
                "{name}_range ({a}, {b}) must be positive on a log axis"
            )));
        }
        return Ok((a, b));
    }
    let (lo, hi) = data;
    if log {
        let k0 = ((lo.log10() + 1e-9).floor() as i32).clamp(-307, 307);
        let mut k1 = ((hi.log10() - 1e-9).ceil() as i32).clamp(-307, 308);
        if k1 <= k0 {
            k1 = k0 + 1;
        }
        return Ok((pow10(k0), pow10(k1)));
    }
    let (lo, hi) = pad_degenerate(lo, hi);
    let span = hi - lo;
    let (a, b) = (lo - pad * span, hi + pad * span);
    if !(span.is_finite() && a.is_finite() && b.is_finite() && a < b) {
        return Err(PlotError::InvalidRange(format!(
            "{name} data range ({lo}, {hi}) is too large to plot"
        )));
    }
    Ok((a, b))
}

// ---------------------------------------------------------------------------
// Geometry helpers
// ---------------------------------------------------------------------------

type Pt = (f64, f64);

/// Liang–Barsky clipping of segment `a`–`b` to the rectangle
/// `[x0, x1] × [y0, y1]`.
fn clip_segment(a: Pt, b: Pt, r: (f64, f64, f64, f64)) -> Option<(Pt, Pt)> {
    let (x0, y0, x1, y1) = r;
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                if t > t1 {
                    return None;
                }
                t0 = t0.max(t);
            } else {
                if t < t0 {
                    return None;
                }
                t1 = t1.min(t);
            }
        }
    }
    let pa = (a.0 + t0 * dx, a.1 + t0 * dy);
    let pb = (a.0 + t1 * dx, a.1 + t1 * dy);
    if pa.0.is_finite() && pa.1.is_finite() && pb.0.is_finite() && pb.1.is_finite() {
        Some((pa, pb))
    } else {
        None
    }
}

/// Split a sequence of points (None = break) into clipped runs.
fn clipped_runs(pts: &[Option<Pt>], r: (f64, f64, f64, f64)) -> Vec<Vec<Pt>> {
    let mut runs: Vec<Vec<Pt>> = Vec::new();
    let mut cur: Vec<Pt> = Vec::new();
    let inside = |p: Pt| p.0 >= r.0 && p.0 <= r.2 && p.1 >= r.1 && p.1 <= r.3;
    let mut prev: Option<Pt> = None;
    for p in pts {
        match (prev, *p) {
            (_, None) => {
                if !cur.is_empty() {
                    runs.push(std::mem::take(&mut cur));
                }
                prev = None;
            }
            (None, Some(q)) => {
                if inside(q) {
                    cur.push(q);
                }
                prev = Some(q);
            }
            (Some(a), Some(b)) => {
                match clip_segment(a, b, r) {
                    Some((ca, cb)) => {
                        let joined = cur.last().is_some_and(|l| l.0 == ca.0 && l.1 == ca.1);
                        if !joined {
                            if !cur.is_empty() {
                                runs.push(std::mem::take(&mut cur));
                            }
                            cur.push(ca);
                        }
                        cur.push(cb);
                        if cb != b && !cur.is_empty() {
                            // Left the rectangle.
                            runs.push(std::mem::take(&mut cur));
                        }
                    }
                    None => {
                        if !cur.is_empty() {
                            runs.push(std::mem::take(&mut cur));
                        }
                    }
                }
                prev = Some(b);
            }
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

/// Visually lossless decimation of an x-monotonic pixel polyline: per 1-px
/// column keep the first, lowest, highest and last point (M4).
fn decimate(run: &[Pt]) -> Vec<Pt> {
    if run.len() < 16 || !run.windows(2).all(|p| p[1].0 >= p[0].0) {
        return run.to_vec();
    }
    let mut out = Vec::with_capacity(run.len().min(4096));
    let mut i = 0;
    while i < run.len() {
        let col = run[i].0.floor();
        let (mut imin, mut imax, mut j) = (i, i, i);
        while j < run.len() && run[j].0.floor() == col {
            if run[j].1 < run[imin].1 {
                imin = j;
            }
            if run[j].1 > run[imax].1 {
                imax = j;
            }
            j += 1;
        }
        let mut idx = [i, imin, imax, j - 1];
        idx.sort_unstable();
        let mut last = usize::MAX;
        for k in idx {
            if k != last {
                out.push(run[k]);
                last = k;
            }
        }
        i = j;
    }
    out
}

/// Append a circle (radius `r`) as a path sub-command.
fn circle_path(d: &mut String, x: f64, y: f64, r: f64) {
    w!(
        d,
        "M{},{}a{r},{r} 0 1,0 {},0a{r},{r} 0 1,0 -{},0",
        P(x - r),
        P(y),
        P(2.0 * r),
        P(2.0 * r),
        r = P(r)
    );
}

/// Append a closed polygon as path sub-commands.
fn poly_path(d: &mut String, pts: &[Pt]) {
    for (k, p) in pts.iter().enumerate() {
        if k == 0 {
            w!(d, "M{},{}", P(p.0), P(p.1));
        } else {
            w!(d, " {},{}", P(p.0), P(p.1));
        }
    }
    d.push('Z');
}

/// Append an axis-aligned rectangle as path sub-commands.
fn rect_path(d: &mut String, x0: f64, y0: f64, x1: f64, y1: f64) {
    w!(d, "M{},{}H{}V{}H{}Z", P(x0), P(y0), P(x1), P(y1), P(x0));
}

/// Do two rectangles `(x0, y0, x1, y1)` overlap?
fn rects_overlap(a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)) -> bool {
    a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
}

// ---------------------------------------------------------------------------
// Line plots
// ---------------------------------------------------------------------------

/// Pixel frame of a plot area.
#[derive(Debug, Clone, Copy)]
struct Frame {
    left: f64,
    top: f64,
    w: f64,
    h: f64,
}

impl Frame {
    fn px(&self, fx: f64, fy: f64) -> Pt {
        (self.left + fx * self.w, self.top + (1.0 - fy) * self.h)
    }
    fn right(&self) -> f64 {
        self.left + self.w
    }
    fn bottom(&self) -> f64 {
        self.top + self.h
    }
}

/// Draw gridlines, tick marks, tick labels and the frame of a plot area.
fn draw_axes(out: &mut String, fr: Frame, xa: &Axis, ya: &Axis, grid: bool) {
    if grid {
        out.push_str(r##"<g stroke="#e4e4e4" stroke-width="1">"##);
        for &t in &xa.ticks {
            let (x, _) = fr.px(xa.frac(t), 0.0);
            w!(
                out,
                r#"<line x1="{0}" y1="{1}" x2="{0}" y2="{2}"/>"#,
                P(x),
                P(fr.top),
                P(fr.bottom())
            );
        }
        for &t in &ya.ticks {
            let (_, y) = fr.px(0.0, ya.frac(t));
            w!(
                out,
                r#"<line x1="{0}" y1="{1}" x2="{2}" y2="{1}"/>"#,
                P(fr.left),
                P(y),
                P(fr.right())
            );
        }
        out.push_str("</g>\n");
    }
    out.push_str(r##"<g stroke="#000" stroke-width="1">"##);
    for &t in &xa.ticks {
        let (x, _) = fr.px(xa.frac(t), 0.0);
        w!(
            out,
            r#"<line x1="{0}" y1="{1}" x2="{0}" y2="{2}"/>"#,
            P(x),
            P(fr.bottom()),
            P(fr.bottom() + 4.0)
        );
    }
    for &t in &ya.ticks {
        let (_, y) = fr.px(0.0, ya.frac(t));
        w!(
            out,
            r#"<line x1="{0}" y1="{1}" x2="{2}" y2="{1}"/>"#,
            P(fr.left - 4.0),
            P(y),
            P(fr.left)
        );
    }
    out.push_str("</g>\n");
    w!(
        out,
        r#"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="black"/>"#,
        P(fr.left),
        P(fr.top),
        P(fr.w),
        P(fr.h)
    );
    out.push('\n');
    out.push_str("<g fill=\"#222\">");
    for (t, l) in xa.ticks.iter().zip(&xa.labels) {
        let (x, _) = fr.px(xa.frac(*t), 0.0);
        text(
            out,
            x,
            fr.bottom() + 6.0 + FONT_TICK,
            FONT_TICK,
            "middle",
            &l.markup,
            "",
        );
    }
    for (t, l) in ya.ticks.iter().zip(&ya.labels) {
        let (_, y) = fr.px(0.0, ya.frac(*t));
        text(
            out,
            fr.left - 7.0,
            y + 0.35 * FONT_TICK,
            FONT_TICK,
            "end",
            &l.markup,
            "",
        );
    }
    out.push_str("</g>\n");
}

/// Width of the left margin: y label, gap, widest tick label, tick marks.
fn left_margin(y_label: &str, ya: &Axis) -> f64 {
    let label = if y_label.is_empty() {
        0.0
    } else {
        FONT_LABEL + 12.0
    };
    12.0 + label + ya.max_label_width(FONT_TICK)
}

/// Title and axis labels (`[title, x_label, y_label]`) around a plot area
/// inside a `w` × `h` box.
fn draw_labels(
    out: &mut String,
    fr: Frame,
    (w, h): (f64, f64),
    labels: [&str; 3],
    title_font: f64,
) {
    let [title, x_label, y_label] = labels;
    if !title.is_empty() {
        let f = fit_font(title, title_font, w - 10.0);
        text(
            out,
            w / 2.0,
            6.0 + f,
            f,
            "middle",
            &esc(title),
            r#" font-weight="bold""#,
        );
    }
    if !x_label.is_empty() {
        let f = fit_font(x_label, FONT_LABEL, fr.w);
        text(
            out,
            fr.left + fr.w / 2.0,
            h - 8.0,
            f,
            "middle",
            &esc(x_label),
            "",
        );
    }
    if !y_label.is_empty() {
        let f = fit_font(y_label, FONT_LABEL, fr.h);
        let cy = fr.top + fr.h / 2.0;
        w!(
            out,
            r#"<text transform="translate({},{}) rotate(-90)" font-size="{}" text-anchor="middle">{}</text>"#,
            P(6.0 + f),
            P(cy),
            P(f),
            esc(y_label)
        );
    }
    out.push('\n');
}
