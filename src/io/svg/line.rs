//! Line plots ([`LinePlot`]: time histories, PSDs) and figures of several
//! panels ([`Figure`]).

use std::fmt::Write as _;

use super::*;

// ---------------------------------------------------------------------------
// Public data types
// ---------------------------------------------------------------------------

/// How a [`Series`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LineStyle {
    /// A continuous solid line.
    #[default]
    Solid,
    /// A dashed line.
    Dashed,
    /// Filled circles at the data points, no connecting line.
    Markers,
}

/// One curve. `x`, `y` are in user units; NaN (or infinite) points break the
/// line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text; an empty label keeps the series out of the legend.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates, same length as `x`.
    pub y: Vec<f64>,
    /// Line style.
    pub style: LineStyle,
}

impl Series {
    /// A solid-line series.
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Series {
            label: label.into(),
            x,
            y,
            style: LineStyle::Solid,
        }
    }

    /// The same series with another line style.
    pub fn with_style(mut self, style: LineStyle) -> Self {
        self.style = style;
        self
    }
}

/// A straight reference line across the plot, e.g. a limit "L/900 = 36 mm".
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReferenceLine {
    /// Position in user units (a y value if `horizontal`, else an x value).
    pub value: f64,
    /// Text written next to the line.
    pub label: String,
    /// `true`: the line is `y = value`; `false`: the line is `x = value`.
    pub horizontal: bool,
}

impl ReferenceLine {
    /// A horizontal line `y = value`.
    pub fn horizontal(value: f64, label: impl Into<String>) -> Self {
        ReferenceLine {
            value,
            label: label.into(),
            horizontal: true,
        }
    }

    /// A vertical line `x = value`.
    pub fn vertical(value: f64, label: impl Into<String>) -> Self {
        ReferenceLine {
            value,
            label: label.into(),
            horizontal: false,
        }
    }
}

/// A line plot with axes, 1-2-5 "nice" ticks, tick labels, axis labels, title,
/// legend, optional log axes and optional reference lines.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinePlot {
    /// Title above the plot (may be empty).
    pub title: String,
    /// Label of the x axis (may be empty).
    pub x_label: String,
    /// Label of the y axis (may be empty).
    pub y_label: String,
    /// The curves, drawn in order with a fixed colour cycle.
    pub series: Vec<Series>,
    /// Horizontal / vertical reference lines.
    pub reference_lines: Vec<ReferenceLine>,
    /// Logarithmic x axis (points with `x <= 0` are skipped).
    pub log_x: bool,
    /// Logarithmic y axis (points with `y <= 0` are skipped).
    pub log_y: bool,
    /// Fixed x range `(lo, hi)`, `lo < hi`; `None` = fit the data.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range `(lo, hi)`, `lo < hi`; `None` = fit the data (5 % padding).
    pub y_range: Option<(f64, f64)>,
}

/// Several [`LinePlot`] panels in a grid (row-major), one SVG.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Figure {
    /// Overall title (may be empty).
    pub title: String,
    /// The panels, filled row by row.
    pub panels: Vec<LinePlot>,
    /// Number of panel columns (at least 1).
    pub columns: usize,
}

/// A series prepared for drawing: points in user units (None = break).
struct Prepared {
    pts: Vec<Option<Pt>>,
}

/// Prepared series plus the x and y data bounds `(min, max)`.
type PreparedPlot = (Vec<Prepared>, (f64, f64), (f64, f64));

impl LinePlot {
    /// An empty plot with the given title and axis labels (linear axes, auto
    /// ranges, no series).
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        LinePlot {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Default::default()
        }
    }

    /// The same plot with one more series.
    pub fn with_series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    /// The same plot with one more reference line.
    pub fn with_reference_line(mut self, r: ReferenceLine) -> Self {
        self.reference_lines.push(r);
        self
    }

    /// Render as a standalone SVG document of `width` × `height` px.
    ///
    /// Errors: no series, a series with mismatched `x`/`y` lengths or without
    /// any finite point (on a log axis: positive point), a non-finite
    /// reference line, a non-finite / inverted / non-positive-on-log axis
    /// range, or an unusable size.
    pub fn to_svg(&self, width: f64, height: f64) -> Result<String, PlotError> {
        check_size(width, height)?;
        let mut body = String::new();
        self.render(&mut body, width, height)?;
        let mut out = String::with_capacity(body.len() + 256);
        svg_open(&mut out, width, height);
        out.push_str(&body);
        out.push_str("</svg>\n");
        Ok(out)
    }

    /// Validate the series; returns prepared points and data bounds.
    fn prepare(&self) -> Result<PreparedPlot, PlotError> {
        if self.series.is_empty() {
            return Err(PlotError::Empty(format!(
                "line plot '{}' has no series",
                self.title
            )));
        }
        let mut xb = (f64::INFINITY, f64::NEG_INFINITY);
        let mut yb = (f64::INFINITY, f64::NEG_INFINITY);
        let mut prepared = Vec::with_capacity(self.series.len());
        for (i, s) in self.series.iter().enumerate() {
            if s.x.len() != s.y.len() {
                return Err(PlotError::LengthMismatch {
                    what: format!("series {i} ('{}') y vs x", s.label),
                    expected: s.x.len(),
                    found: s.y.len(),
                });
            }
            let mut pts = Vec::with_capacity(s.x.len());
            let mut any = false;
            for (&x, &y) in s.x.iter().zip(&s.y) {
                let ok = x.is_finite()
                    && y.is_finite()
                    && (!self.log_x || x > 0.0)
                    && (!self.log_y || y > 0.0);
                if ok {
                    any = true;
                    xb = (xb.0.min(x), xb.1.max(x));
                    yb = (yb.0.min(y), yb.1.max(y));
                    pts.push(Some((x, y)));
                } else {
                    pts.push(None);
                }
            }
            if !any {
                let what = if self.log_x || self.log_y {
                    "finite points plottable on the log axis"
                } else {
                    "finite points"
                };
                return Err(PlotError::Empty(format!(
                    "series {i} ('{}') has no {what}",
                    s.label
                )));
            }
            prepared.push(Prepared { pts });
        }
        for r in &self.reference_lines {
            if !r.value.is_finite() {
                return Err(PlotError::NonFinite(format!(
                    "reference line '{}' = {}",
                    r.label, r.value
                )));
            }
            if r.horizontal && (!self.log_y || r.value > 0.0) {
                yb = (yb.0.min(r.value), yb.1.max(r.value));
            } else if !r.horizontal && (!self.log_x || r.value > 0.0) {
                xb = (xb.0.min(r.value), xb.1.max(r.value));
            }
        }
        Ok((prepared, xb, yb))
    }

    /// Render the plot body (no `<svg>` wrapper) into a `w` × `h` box at the
    /// origin: layout, legend placement, then frame/axes, series, reference
    /// lines, legend and labels.
    fn render(&self, out: &mut String, w: f64, h: f64) -> Result<(), PlotError> {
        check_size(w, h)?;
        let (prepared, xb, yb) = self.prepare()?;
        let markers = self.series.iter().any(|s| s.style == LineStyle::Markers);
        let xr = axis_range(
            self.x_range,
            xb,
            self.log_x,
            if markers { 0.03 } else { 0.0 },
            "x",
        )?;
        let (ylo, yhi) = axis_range(self.y_range, yb, self.log_y, 0.05, "y")?;

        let title_font = if w < 420.0 { 13.0 } else { FONT_TITLE };
        let top = if self.title.is_empty() {
            12.0
        } else {
            16.0 + title_font
        };
        let bottom = bottom_margin(&self.x_label);
        let ph = h - top - bottom;
        if ph < 20.0 {
            return Err(PlotError::InvalidSize(format!(
                "height {h} px leaves no room for the plot"
            )));
        }
        let ya = build_axis(ylo, yhi, self.log_y, ph, 45.0, false);
        let left = left_margin(&self.y_label, &ya);
        let legend = self.legend(w, left);
        let layout = |right_extra: f64| self.frame_layout(w, (left, top, ph), xr, right_extra);

        let (mut fr, mut xa) = layout(0.0)?;
        // Series in normalised plot coordinates, clipped to the frame.
        let to_frac = |xa: &Axis, p: &Prepared| -> Vec<Option<Pt>> {
            p.pts
                .iter()
                .map(|q| q.map(|(x, y)| (xa.frac(x), ya.frac(y))))
                .collect()
        };
        let mut fracs: Vec<Vec<Option<Pt>>> = prepared.iter().map(|p| to_frac(&xa, p)).collect();

        // Legend placement: a corner with no data under it, else outside.
        let mut legend_at: Option<(f64, f64)> = None;
        if !legend.entries.is_empty() {
            legend_at = Some(
                match self.legend_spot(fr, &xa, &ya, &fracs, &legend, (w, left)) {
                    LegendSpot::At(x, y) => (x, y),
                    LegendSpot::OutsideRight => {
                        let (f2, x2) = layout(legend.w + 10.0)?;
                        fr = f2;
                        xa = x2;
                        fracs = prepared.iter().map(|p| to_frac(&xa, p)).collect();
                        (fr.right() + 10.0, fr.top)
                    }
                },
            );
        }

        draw_axes(out, fr, &xa, &ya, true);
        self.draw_series(out, fr, &fracs);
        self.draw_reference_lines(out, fr, &xa, &ya);
        if let Some(at) = legend_at {
            draw_legend(out, &legend, at);
        }
        draw_labels(
            out,
            fr,
            (w, h),
            [&self.title, &self.x_label, &self.y_label],
            title_font,
        );
        Ok(())
    }

    /// The legend's entries (labelled series, labels truncated to the
    /// room left of the frame) and its size.
    fn legend(&self, w: f64, left: f64) -> Legend<'_> {
        let font = 11.0;
        let max_text = (w - left - 70.0).max(30.0);
        let entries: Vec<(usize, &Series, String)> = self
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.label.is_empty())
            .map(|(i, s)| (i, s, truncate(&s.label, font, max_text)))
            .collect();
        let row_h = 16.0;
        let lw = 44.0
            + entries
                .iter()
                .map(|(_, _, t)| text_width(t, font))
                .fold(0.0, f64::max);
        let lh = 6.0 + row_h * entries.len() as f64;
        Legend {
            entries,
            font,
            row_h,
            w: lw,
            h: lh,
        }
    }

    /// The frame and x axis for a `w` px wide plot whose frame starts at
    /// (`left`, `top`) and is `ph` high, leaving `right_extra` px on the
    /// right (for an outside legend): the right margin grows, once, when
    /// the last x tick label would stick out.
    fn frame_layout(
        &self,
        w: f64,
        (left, top, ph): (f64, f64, f64),
        (xlo, xhi): (f64, f64),
        right_extra: f64,
    ) -> Result<(Frame, Axis), PlotError> {
        let mut right = 14.0 + right_extra;
        let mut res = None;
        for _ in 0..2 {
            let pw = w - left - right;
            if pw < 20.0 {
                return Err(PlotError::InvalidSize(format!(
                    "width {w} px leaves no room for the plot"
                )));
            }
            let xa = build_axis(xlo, xhi, self.log_x, pw, 75.0, true);
            // The last tick label may stick out to the right of the frame.
            let overhang = match (xa.ticks.last(), xa.labels.last()) {
                (Some(&t), Some(l)) => {
                    (l.em * FONT_TICK / 2.0 - (1.0 - xa.frac(t)) * pw + 4.0).max(0.0)
                }
                _ => 0.0,
            };
            let fr = Frame {
                left,
                top,
                w: pw,
                h: ph,
            };
            let need = 14.0f64.max(overhang) + right_extra;
            res = Some((fr, xa));
            if need <= right + 0.5 {
                break;
            }
            right = need;
        }
        res.ok_or_else(|| PlotError::InvalidSize("layout failed".into()))
    }

    /// How many series segments, markers and reference-line labels the px
    /// box `bx` would cover.
    fn legend_collisions(
        &self,
        fr: Frame,
        fracs: &[Vec<Option<Pt>>],
        ref_boxes: &[(f64, f64, f64, f64)],
        bx: (f64, f64, f64, f64),
    ) -> usize {
        // bx in px -> fractions
        let fx0 = (bx.0 - fr.left) / fr.w;
        let fx1 = (bx.2 - fr.left) / fr.w;
        let fy0 = 1.0 - (bx.3 - fr.top) / fr.h;
        let fy1 = 1.0 - (bx.1 - fr.top) / fr.h;
        let rect = (fx0, fy0, fx1, fy1);
        let mut n = 0usize;
        for (s, f) in self.series.iter().zip(fracs) {
            if s.style == LineStyle::Markers {
                let mx = 4.0 / fr.w;
                let my = 4.0 / fr.h;
                n += f
                    .iter()
                    .flatten()
                    .filter(|p| {
                        p.0 > fx0 - mx && p.0 < fx1 + mx && p.1 > fy0 - my && p.1 < fy1 + my
                    })
                    .count();
            } else {
                let mut prev: Option<Pt> = None;
                for q in f {
                    let hit = match (prev, *q) {
                        (Some(a), Some(b)) => clip_segment(a, b, rect).is_some(),
                        (None, Some(b)) => b.0 >= fx0 && b.0 <= fx1 && b.1 >= fy0 && b.1 <= fy1,
                        _ => false,
                    };
                    n += usize::from(hit);
                    prev = *q;
                }
            }
        }
        n += ref_boxes.iter().filter(|r| rects_overlap(**r, bx)).count();
        n
    }

    /// Where the legend goes: the first free spot of a grid of candidates
    /// inside the frame, else outside on the right when there is room,
    /// else the corner that covers least.
    fn legend_spot(
        &self,
        fr: Frame,
        xa: &Axis,
        ya: &Axis,
        fracs: &[Vec<Option<Pt>>],
        legend: &Legend<'_>,
        (w, left): (f64, f64),
    ) -> LegendSpot {
        let (lw, lh) = (legend.w, legend.h);
        let ref_boxes = self.reference_boxes(fr, xa, ya);
        let collides = |bx| self.legend_collisions(fr, fracs, &ref_boxes, bx);
        // Candidate positions on a grid: corners first, then positions
        // along the frame edges, then interior ones; top and right first.
        let m = 6.0;
        let (ni, nj) = (6usize, 8usize);
        let mut cands: Vec<(usize, usize, usize)> = Vec::new();
        for j in 0..nj {
            for i in 0..ni {
                let ei = i == 0 || i == ni - 1;
                let ej = j == 0 || j == nj - 1;
                let prio = match (ei, ej) {
                    (true, true) => 0,
                    (true, false) | (false, true) => 1,
                    _ => 2,
                };
                cands.push((prio, j, ni - 1 - i));
            }
        }
        cands.sort_unstable();
        let fits = lw + 2.0 * m <= fr.w && lh + 2.0 * m <= fr.h;
        let pad = 3.0;
        let found = cands.iter().find_map(|&(_, j, ri)| {
            let i = ni - 1 - ri;
            let x = fr.left + m + (fr.w - 2.0 * m - lw) * i as f64 / (ni - 1) as f64;
            let y = fr.top + m + (fr.h - 2.0 * m - lh) * j as f64 / (nj - 1) as f64;
            let bx = (x - pad, y - pad, x + lw + pad, y + lh + pad);
            (collides(bx) == 0).then_some((x, y))
        });
        match found {
            Some((x, y)) if fits => LegendSpot::At(x, y),
            _ if w - left - 24.0 - lw >= (0.55 * (w - left - 14.0)).max(60.0) => {
                LegendSpot::OutsideRight
            }
            _ => {
                let corners = [
                    (fr.right() - m - lw, fr.top + m),
                    (fr.left + m, fr.top + m),
                    (fr.right() - m - lw, fr.bottom() - m - lh),
                    (fr.left + m, fr.bottom() - m - lh),
                ];
                let (x, y) = corners
                    .iter()
                    .map(|&(x, y)| {
                        let x = x.max(fr.left + 2.0);
                        let y = y.max(fr.top + 2.0);
                        (collides((x, y, x + lw, y + lh)), (x, y))
                    })
                    .min_by_key(|c| c.0)
                    .map_or(corners[0], |c| c.1);
                LegendSpot::At(x, y)
            }
        }
    }

    /// The series: marker paths, or clipped, decimated polylines.
    fn draw_series(&self, out: &mut String, fr: Frame, fracs: &[Vec<Option<Pt>>]) {
        let clip_rect = (-0.002, -0.002, 1.002, 1.002);
        for (i, (s, f)) in self.series.iter().zip(fracs).enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let mut d = String::new();
            match s.style {
                LineStyle::Markers => {
                    for p in f.iter().flatten() {
                        if p.0 >= clip_rect.0
                            && p.0 <= clip_rect.2
                            && p.1 >= clip_rect.1
                            && p.1 <= clip_rect.3
                        {
                            let (x, y) = fr.px(p.0, p.1);
                            circle_path(&mut d, x, y, 3.0);
                        }
                    }
                    w!(
                        out,
                        r#"<path data-series="{}" fill="{}" fill-opacity="0.85" stroke="none" d="{}"/>"#,
                        esc(&s.label),
                        colour,
                        d
                    );
                }
                LineStyle::Solid | LineStyle::Dashed => {
                    for run in clipped_runs(f, clip_rect) {
                        let px: Vec<Pt> = run.iter().map(|p| fr.px(p.0, p.1)).collect();
                        let px = decimate(&px);
                        for (k, p) in px.iter().enumerate() {
                            let cmd = if k == 0 { 'M' } else { 'L' };
                            w!(d, "{cmd}{},{}", P(p.0), P(p.1));
                        }
                        if px.len() == 1 {
                            d.push_str("h0");
                        }
                    }
                    let dash = if s.style == LineStyle::Dashed {
                        r#" stroke-dasharray="6 4""#
                    } else {
                        ""
                    };
                    w!(
                        out,
                        r#"<path data-series="{}" fill="none" stroke="{}" stroke-width="1.5" stroke-linejoin="round" stroke-linecap="round"{} d="{}"/>"#,
                        esc(&s.label),
                        colour,
                        dash,
                        d
                    );
                }
            }
            out.push('\n');
        }
    }

    /// Position of each visible reference line and its label (px).
    /// Returns `(line endpoints, label anchor, rotated?)`.
    fn reference_geometry(&self, fr: Frame, xa: &Axis, ya: &Axis) -> Vec<(usize, Pt, Pt, Pt)> {
        let mut v = Vec::new();
        for (i, r) in self.reference_lines.iter().enumerate() {
            if !r.value.is_finite() {
                continue;
            }
            if r.horizontal {
                if (self.log_y && r.value <= 0.0) || r.value < ya.lo || r.value > ya.hi {
                    continue;
                }
                let (_, y) = fr.px(0.0, ya.frac(r.value));
                // Label above the line, or below if too close to the top.
                let ly = if y - fr.top > FONT_TICK + 6.0 {
                    y - 4.0
                } else {
                    y + FONT_TICK + 2.0
                };
                v.push((i, (fr.left, y), (fr.right(), y), (fr.right() - 5.0, ly)));
            } else {
                if (self.log_x && r.value <= 0.0) || r.value < xa.lo || r.value > xa.hi {
                    continue;
                }
                let (x, _) = fr.px(xa.frac(r.value), 0.0);
                let lx = if fr.right() - x > FONT_TICK + 6.0 {
                    x + FONT_TICK
                } else {
                    x - 4.0
                };
                v.push((i, (x, fr.top), (x, fr.bottom()), (lx, fr.top + 5.0)));
            }
        }
        v
    }

    /// Bounding boxes (px) of reference lines and their labels, for legend
    /// placement.
    fn reference_boxes(&self, fr: Frame, xa: &Axis, ya: &Axis) -> Vec<(f64, f64, f64, f64)> {
        self.reference_geometry(fr, xa, ya)
            .into_iter()
            .flat_map(|(i, a, b, l)| {
                let r = &self.reference_lines[i];
                let tw = text_width(&r.label, FONT_TICK);
                let label = if r.horizontal {
                    (l.0 - tw, l.1 - FONT_TICK, l.0, l.1 + 2.0)
                } else {
                    (l.0 - FONT_TICK, l.1, l.0 + 2.0, l.1 + tw)
                };
                let line = (a.0 - 1.0, a.1 - 1.0, b.0 + 1.0, b.1 + 1.0);
                [label, line]
            })
            .collect()
    }

    fn draw_reference_lines(&self, out: &mut String, fr: Frame, xa: &Axis, ya: &Axis) {
        for (i, a, b, l) in self.reference_geometry(fr, xa, ya) {
            let r = &self.reference_lines[i];
            w!(
                out,
                r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{}" stroke-width="1.5" stroke-dasharray="8 3 2 3"/>"#,
                P(a.0),
                P(a.1),
                P(b.0),
                P(b.1),
                LIMIT_COLOUR
            );
            if !r.label.is_empty() {
                if r.horizontal {
                    text(
                        out,
                        l.0,
                        l.1,
                        FONT_TICK,
                        "end",
                        &esc(&r.label),
                        &format!(r#" fill="{LIMIT_COLOUR}"{HALO}"#),
                    );
                } else {
                    w!(
                        out,
                        r#"<text transform="translate({},{}) rotate(-90)" font-size="{}" text-anchor="end" fill="{}"{}>{}</text>"#,
                        P(l.0),
                        P(l.1),
                        P(FONT_TICK),
                        LIMIT_COLOUR,
                        HALO,
                        esc(&r.label)
                    );
                }
            }
            out.push('\n');
        }
    }
}

// ---------------------------------------------------------------------------
// Figures
// ---------------------------------------------------------------------------

impl Figure {
    /// A figure with the given title, panels and number of columns.
    pub fn new(title: impl Into<String>, panels: Vec<LinePlot>, columns: usize) -> Self {
        Figure {
            title: title.into(),
            panels,
            columns,
        }
    }

    /// Render all panels, each `panel_width` × `panel_height` px, in a grid of
    /// `columns` columns (row-major) below the figure title.
    ///
    /// Errors: no panels, `columns == 0`, an unusable panel size, or any
    /// panel's own error.
    pub fn to_svg(&self, panel_width: f64, panel_height: f64) -> Result<String, PlotError> {
        if self.panels.is_empty() {
            return Err(PlotError::Empty(format!(
                "figure '{}' has no panels",
                self.title
            )));
        }
        if self.columns == 0 {
            return Err(PlotError::InvalidSize(
                "figure needs at least one column".into(),
            ));
        }
        check_size(panel_width, panel_height)?;
        let cols = self.columns.min(self.panels.len());
        let rows = self.panels.len().div_ceil(cols);
        let title_h = if self.title.is_empty() { 0.0 } else { 30.0 };
        let tw = panel_width * cols as f64;
        let th = title_h + panel_height * rows as f64;
        if tw > 1e5 || th > 1e5 {
            return Err(PlotError::InvalidSize(format!(
                "figure would be {tw} x {th} px"
            )));
        }
        let mut out = String::new();
        svg_open(&mut out, tw, th);
        if !self.title.is_empty() {
            let f = fit_font(&self.title, 16.0, tw - 10.0);
            text(
                &mut out,
                tw / 2.0,
                8.0 + f,
                f,
                "middle",
                &esc(&self.title),
                r#" font-weight="bold""#,
            );
            out.push('\n');
        }
        for (i, p) in self.panels.iter().enumerate() {
            let (r, c) = (i / cols, i % cols);
            let x = c as f64 * panel_width;
            let y = title_h + r as f64 * panel_height;
            w!(out, r#"<g transform="translate({},{})">"#, P(x), P(y));
            out.push('\n');
            p.render(&mut out, panel_width, panel_height)?;
            out.push_str("</g>\n");
        }
        out.push_str("</svg>\n");
        Ok(out)
    }
}

/// A plot's legend: the labelled series and the box size.
struct Legend<'a> {
    /// (series index, series, shown label).
    entries: Vec<(usize, &'a Series, String)>,
    /// Font size (px).
    font: f64,
    /// Row height (px).
    row_h: f64,
    /// Box width (px).
    w: f64,
    /// Box height (px).
    h: f64,
}

/// Where a legend is drawn.
enum LegendSpot {
    /// Top-left corner of the box (px).
    At(f64, f64),
    /// Outside the frame on the right: the frame must shrink.
    OutsideRight,
}

/// The legend box at `(lx, ly)`: one row per entry, a line or marker
/// sample and the label.
fn draw_legend(out: &mut String, legend: &Legend<'_>, (lx, ly): (f64, f64)) {
    let (lw, lh, row_h, legend_font) = (legend.w, legend.h, legend.row_h, legend.font);
    w!(
        out,
        r##"<rect x="{}" y="{}" width="{}" height="{}" fill="white" fill-opacity="0.9" stroke="#999"/>"##,
        P(lx),
        P(ly),
        P(lw),
        P(lh)
    );
    for (row, (i, s, label)) in legend.entries.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let cy = ly + 3.0 + row_h * (row as f64 + 0.5);
        match s.style {
            LineStyle::Markers => w!(
                out,
                r#"<circle cx="{}" cy="{}" r="3" fill="{}"/>"#,
                P(lx + 19.0),
                P(cy),
                colour
            ),
            st => w!(
                out,
                r#"<line x1="{0}" y1="{2}" x2="{1}" y2="{2}" stroke="{3}" stroke-width="1.5"{4}/>"#,
                P(lx + 7.0),
                P(lx + 31.0),
                P(cy),
                colour,
                if st == LineStyle::Dashed {
                    r#" stroke-dasharray="6 4""#
                } else {
                    ""
                }
            ),
        }
        text(
            out,
            lx + 37.0,
            cy + 0.35 * legend_font,
            legend_font,
            "start",
            &esc(label),
            "",
        );
    }
    out.push('\n');
}
