//! Filled contour maps on rectilinear, non-uniform grids
//! ([`ContourPlot`]: the safety zones), and the contour lines of one level
//! ([`contour_segments`]).

use std::fmt::Write as _;

use super::*;

/// A "safe zone" map: filled contour bands of `z[iy][ix]` over the rectilinear
/// grid `x` × `y`, a colour bar, the limit contour drawn thick and the safe side
/// (`z < limit`) hatched and labelled "safe zone". NaN cells are drawn grey.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ContourPlot {
    /// Title above the plot (may be empty).
    pub title: String,
    /// Label of the x axis (e.g. "vehicle speed (m/s)").
    pub x_label: String,
    /// Label of the y axis (e.g. "mean wind speed (m/s)").
    pub y_label: String,
    /// Label of the colour bar (e.g. "lateral acceleration (m/s²)").
    pub colorbar_label: String,
    /// Grid abscissae, strictly monotonic, at least 2.
    pub x: Vec<f64>,
    /// Grid ordinates, strictly monotonic, at least 2.
    pub y: Vec<f64>,
    /// Values, `z[iy][ix]`; `z.len() == y.len()`, every row `x.len()` long.
    /// NaN marks a missing value; infinite values are an error.
    pub z: Vec<Vec<f64>>,
    /// Band boundaries; `None` = about 10 nice levels spanning the data.
    pub levels: Option<Vec<f64>>,
    /// Limit value: its contour is drawn thick and `z < limit` is the safe zone.
    pub limit: Option<f64>,
    /// Legend text of the limit contour (empty = `"limit = <value>"`).
    pub limit_label: String,
    /// Draw a dot at every grid point.
    pub show_points: bool,
}

impl ContourPlot {
    /// A contour plot of `z` over `x` × `y` with empty labels, automatic levels
    /// and no limit; set the public fields for the rest.
    pub fn new(x: Vec<f64>, y: Vec<f64>, z: Vec<Vec<f64>>) -> Self {
        ContourPlot {
            x,
            y,
            z,
            ..Default::default()
        }
    }
}

// ---------------------------------------------------------------------------
// Contours
// ---------------------------------------------------------------------------

/// Marching-squares iso-lines of `z` at `level`.
///
/// `z[iy][ix]` is sampled at `(x[ix], y[iy])`. Returns line segments in user
/// coordinates; crossing points are interpolated linearly along cell edges
/// (the bilinear interpolant restricted to an edge), and saddle cells are
/// disambiguated by the mean of the four corners (the cell centre value of the
/// bilinear interpolant). A corner counts as "above" when `z >= level`. Cells
/// with a non-finite corner are skipped. Malformed input (fewer than two
/// coordinates per axis, ragged `z`, non-finite coordinates or level) gives an
/// empty vector.
pub fn contour_segments(x: &[f64], y: &[f64], z: &[Vec<f64>], level: f64) -> Vec<[(f64, f64); 2]> {
    let mut segs = Vec::new();
    if !level.is_finite()
        || x.len() < 2
        || y.len() < 2
        || z.len() != y.len()
        || z.iter().any(|r| r.len() != x.len())
        || x.iter().chain(y).any(|v| !v.is_finite())
    {
        return segs;
    }
    for j in 0..y.len() - 1 {
        for i in 0..x.len() - 1 {
            // Corners counter-clockwise: 0 (i,j), 1 (i+1,j), 2 (i+1,j+1), 3 (i,j+1).
            let v = [z[j][i], z[j][i + 1], z[j + 1][i + 1], z[j + 1][i]];
            if v.iter().any(|a| !a.is_finite()) {
                continue;
            }
            let p = [
                (x[i], y[j]),
                (x[i + 1], y[j]),
                (x[i + 1], y[j + 1]),
                (x[i], y[j + 1]),
            ];
            let above = v.map(|a| a >= level);
            // Edge e joins corners e and e+1; interpolate always from the
            // left / bottom corner so that neighbouring cells produce
            // bit-identical points on their shared edge.
            let cross = |e: usize| -> Pt {
                let (a, b) = if e < 2 { (e, e + 1) } else { ((e + 1) % 4, e) };
                let t = (level - v[a]) / (v[b] - v[a]);
                if t <= 0.0 {
                    p[a]
                } else if t >= 1.0 {
                    p[b]
                } else {
                    (
                        p[a].0 + t * (p[b].0 - p[a].0),
                        p[a].1 + t * (p[b].1 - p[a].1),
                    )
                }
            };
            let mut push = |e1: usize, e2: usize| {
                let (a, b) = (cross(e1), cross(e2));
                if a != b {
                    segs.push([a, b]);
                }
            };
            let crossed: Vec<usize> = (0..4).filter(|&e| above[e] != above[(e + 1) % 4]).collect();
            match crossed.len() {
                2 => push(crossed[0], crossed[1]),
                4 => {
                    let centre_above = (v[0] + v[1] + v[2] + v[3]) / 4.0 >= level;
                    if centre_above == above[0] {
                        // Corners 0 and 2 are connected; cut off corners 1 and 3.
                        push(0, 1);
                        push(2, 3);
                    } else {
                        // Cut off corners 0 and 2.
                        push(3, 0);
                        push(1, 2);
                    }
                }
                _ => {}
            }
        }
    }
    segs
}

/// Join segments that share endpoints (bit-identical, as produced by
/// [`contour_segments`]) into polylines.
fn chain_segments(segs: &[[Pt; 2]]) -> Vec<Vec<Pt>> {
    use std::collections::HashMap;
    let key = |p: Pt| ((p.0 + 0.0).to_bits(), (p.1 + 0.0).to_bits());
    let mut at: HashMap<(u64, u64), Vec<usize>> = HashMap::new();
    for (i, s) in segs.iter().enumerate() {
        at.entry(key(s[0])).or_default().push(i);
        at.entry(key(s[1])).or_default().push(i);
    }
    let mut used = vec![false; segs.len()];
    let mut lines = Vec::new();
    for start in 0..segs.len() {
        if used[start] {
            continue;
        }
        used[start] = true;
        let mut line = vec![segs[start][0], segs[start][1]];
        for backwards in [false, true] {
            loop {
                let end = if backwards {
                    line[0]
                } else {
                    line[line.len() - 1]
                };
                let next = at
                    .get(&key(end))
                    .and_then(|c| c.iter().find(|&&i| !used[i]));
                let Some(&i) = next else { break };
                used[i] = true;
                let s = segs[i];
                let other = if key(s[0]) == key(end) { s[1] } else { s[0] };
                if backwards {
                    line.insert(0, other);
                } else {
                    line.push(other);
                }
            }
        }
        lines.push(line);
    }
    lines
}

/// Append polylines (user coordinates, mapped by `to_px`) as path commands,
/// dropping points that coincide after rounding.
fn polylines_path(d: &mut String, lines: &[Vec<Pt>], to_px: impl Fn(Pt) -> Pt) {
    for line in lines {
        let mut last = (i64::MIN, i64::MIN);
        for (k, &p) in line.iter().enumerate() {
            let q = to_px(p);
            let r = ((q.0 * 10.0).round() as i64, (q.1 * 10.0).round() as i64);
            if k > 0 && r == last && k + 1 < line.len() {
                continue;
            }
            last = r;
            if k == 0 {
                w!(d, "M{},{}", P(q.0), P(q.1));
            } else {
                w!(d, " {},{}", P(q.0), P(q.1));
            }
        }
    }
}

/// Is the cell with corner values `v` (counter-clockwise) a marching-squares
/// saddle at `level`?
fn is_saddle(v: &[f64; 4], level: f64) -> bool {
    let a = v.map(|x| x >= level);
    a[0] == a[2] && a[1] == a[3] && a[0] != a[1]
}

/// A vertex of a clipping polygon: pixel position and field value.
type Vtx = (f64, f64, f64);

/// Sutherland–Hodgman clip of a polygon against `f >= thr` (`keep_above`) or
/// `f <= thr`, interpolating linearly in `f` along the edges. Exact for convex
/// polygons whose boundary crosses `thr` at most twice (triangles, and grid
/// cells that are not saddles at `thr`).
pub(super) fn clip_poly(poly: &[Vtx], thr: f64, keep_above: bool) -> Vec<Vtx> {
    let inside = |f: f64| if keep_above { f >= thr } else { f <= thr };
    let n = poly.len();
    let mut out = Vec::with_capacity(n + 2);
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        let (ia, ib) = (inside(a.2), inside(b.2));
        if ia {
            out.push(a);
        }
        if ia != ib {
            let t = (thr - a.2) / (b.2 - a.2);
            out.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1), thr));
        }
    }
    out
}

pub(super) fn poly_area(p: &[Vtx]) -> f64 {
    let n = p.len();
    let mut a = 0.0;
    for i in 0..n {
        let (q, r) = (p[i], p[(i + 1) % n]);
        a += q.0 * r.1 - r.0 * q.1;
    }
    a.abs() / 2.0
}

/// Append the part of `poly` with `lo <= f <= hi` (either bound optional).
fn emit_clipped(d: &mut String, poly: &[Vtx], lo: Option<f64>, hi: Option<f64>) {
    let mut p = poly.to_vec();
    if let Some(lo) = lo {
        p = clip_poly(&p, lo, true);
    }
    match hi {
        Some(hi) if p.len() >= 3 => p = clip_poly(&p, hi, false),
        _ => {}
    }
    if p.len() >= 3 && poly_area(&p) > 1e-3 {
        let pts: Vec<Pt> = p.iter().map(|v| (v.0, v.1)).collect();
        poly_path(d, &pts);
    }
}

/// The four triangles (corner, corner, centre) of a grid cell in pixels.
fn cell_triangles(c: [Vtx; 4]) -> [[Vtx; 3]; 4] {
    let m = (
        (c[0].0 + c[1].0 + c[2].0 + c[3].0) / 4.0,
        (c[0].1 + c[1].1 + c[2].1 + c[3].1) / 4.0,
        (c[0].2 + c[1].2 + c[2].2 + c[3].2) / 4.0,
    );
    [
        [c[0], c[1], m],
        [c[1], c[2], m],
        [c[2], c[3], m],
        [c[3], c[0], m],
    ]
}

/// Classification of a grid cell for run-length merging.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CellKind {
    Missing,
    Uniform(usize),
    Mixed,
}

/// Validated, increasing-coordinate copy of a contour plot's grid.
struct Grid {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<Vec<f64>>,
    zmin: f64,
    zmax: f64,
    missing: bool,
}

fn check_monotonic(v: &[f64], name: &str) -> Result<bool, PlotError> {
    if let Some(bad) = v.iter().find(|a| !a.is_finite()) {
        return Err(PlotError::NonFinite(format!(
            "grid coordinate {name} = {bad}"
        )));
    }
    let inc = v.windows(2).all(|p| p[1] > p[0]);
    let dec = v.windows(2).all(|p| p[1] < p[0]);
    if !inc && !dec {
        return Err(PlotError::NotMonotonic(format!(
            "{name} must be strictly increasing or decreasing"
        )));
    }
    Ok(inc)
}

impl ContourPlot {
    fn grid(&self) -> Result<Grid, PlotError> {
        if self.x.len() < 2 || self.y.len() < 2 {
            return Err(PlotError::Empty(format!(
                "contour grid needs at least 2 x and 2 y values (got {} x {})",
                self.x.len(),
                self.y.len()
            )));
        }
        if self.z.len() != self.y.len() {
            return Err(PlotError::LengthMismatch {
                what: "number of z rows vs y".into(),
                expected: self.y.len(),
                found: self.z.len(),
            });
        }
        for (iy, row) in self.z.iter().enumerate() {
            if row.len() != self.x.len() {
                return Err(PlotError::LengthMismatch {
                    what: format!("z[{iy}] vs x"),
                    expected: self.x.len(),
                    found: row.len(),
                });
            }
        }
        let xinc = check_monotonic(&self.x, "x")?;
        let yinc = check_monotonic(&self.y, "y")?;
        let mut x = self.x.clone();
        let mut y = self.y.clone();
        let mut z = self.z.clone();
        if !xinc {
            x.reverse();
            z.iter_mut().for_each(|r| r.reverse());
        }
        if !yinc {
            y.reverse();
            z.reverse();
        }
        let (mut zmin, mut zmax, mut missing) = (f64::INFINITY, f64::NEG_INFINITY, false);
        for (iy, row) in z.iter().enumerate() {
            for (ix, &v) in row.iter().enumerate() {
                if v.is_nan() {
                    missing = true;
                } else if v.is_infinite() {
                    return Err(PlotError::NonFinite(format!(
                        "z at (x = {}, y = {}) is {v}",
                        x[ix], y[iy]
                    )));
                } else {
                    zmin = zmin.min(v);
                    zmax = zmax.max(v);
                }
            }
        }
        if zmin > zmax {
            return Err(PlotError::Empty("all z values are NaN".into()));
        }
        if !(zmax - zmin).is_finite() {
            return Err(PlotError::InvalidRange(format!(
                "z range ({zmin}, {zmax}) is too large"
            )));
        }
        Ok(Grid {
            x,
            y,
            z,
            zmin,
            zmax,
            missing,
        })
    }

    /// Band boundaries (strictly increasing, at least 2 values).
    fn boundaries(&self, g: &Grid) -> Result<Vec<f64>, PlotError> {
        let mut b: Vec<f64> = match &self.levels {
            Some(lv) => {
                if let Some(bad) = lv.iter().find(|v| !v.is_finite()) {
                    return Err(PlotError::NonFinite(format!("contour level {bad}")));
                }
                let mut lv = lv.clone();
                lv.sort_by(f64::total_cmp);
                lv.dedup();
                if lv.is_empty() {
                    return Err(PlotError::Empty("no contour levels given".into()));
                }
                if g.zmin < lv[0] {
                    lv.insert(0, g.zmin);
                }
                if g.zmax > lv[lv.len() - 1] {
                    lv.push(g.zmax);
                }
                lv
            }
            None => nice_ticks(g.zmin, g.zmax, 11),
        };
        if let Some(l) = self.limit {
            let span = b[b.len() - 1] - b[0];
            if l > b[0] && l < b[b.len() - 1] && b.iter().all(|v| (v - l).abs() > span * 1e-9) {
                b.push(l);
                b.sort_by(f64::total_cmp);
            }
        }
        if b.len() < 2 {
            let (lo, hi) = pad_degenerate(b[0], b[0]);
            b = vec![lo, hi];
        }
        Ok(b)
    }

    /// Render as a standalone SVG document of `width` × `height` px.
    ///
    /// Errors: fewer than 2 grid values per axis, `z` not `y.len()` rows of
    /// `x.len()` values, non-finite or non-monotonic grid coordinates,
    /// infinite `z`, all-NaN `z`, non-finite levels or limit, or an unusable
    /// size.
    pub fn to_svg(&self, width: f64, height: f64) -> Result<String, PlotError> {
        check_size(width, height)?;
        let g = self.grid()?;
        if let Some(l) = self.limit.filter(|l| !l.is_finite()) {
            return Err(PlotError::NonFinite(format!("limit = {l}")));
        }
        let b = self.boundaries(&g)?;
        let lay = self.layout(&g, &b, width, height)?;
        let fr = lay.fr;
        let px: Vec<f64> = g.x.iter().map(|&v| fr.px(lay.xa.frac(v), 0.0).0).collect();
        let py: Vec<f64> = g.y.iter().map(|&v| fr.px(0.0, lay.ya.frac(v)).1).collect();
        let to_px = |p: Pt| fr.px(lay.xa.frac(p.0), lay.ya.frac(p.1));
        let fills = self.fill_cells(&g, &b, &px, &py);

        let mut out = String::new();
        svg_open(&mut out, width, height);
        draw_fills(&mut out, &fills);
        self.draw_iso_lines(&mut out, &g, &b, to_px);
        let limit_pts = self.draw_limit(&mut out, &g, &fills.safe_d, to_px);
        if self.show_points {
            draw_points(&mut out, &g, &px, &py);
        }
        draw_axes(&mut out, fr, &lay.xa, &lay.ya, false);
        if self.limit.is_some() {
            draw_safe_label(&mut out, fr, &fills, &limit_pts);
        }
        self.draw_colorbar(&mut out, &lay, &b);
        if lay.key_h > 0.0 {
            self.draw_key(&mut out, fr, g.missing);
        }
        draw_labels(
            &mut out,
            fr,
            (width, height),
            [&self.title, &self.x_label, &self.y_label],
            lay.title_font,
        );
        out.push_str("</svg>\n");
        Ok(out)
    }

    /// Margins, frame and axes: the title and key row on top, the colour
    /// bar and its labels on the right.
    fn layout(&self, g: &Grid, b: &[f64], w: f64, h: f64) -> Result<Layout, PlotError> {
        let nb = b.len() - 1;
        let (nx, ny) = (g.x.len(), g.y.len());
        let title_font = if w < 420.0 { 13.0 } else { FONT_TITLE };
        let key_h = if self.limit.is_some() || g.missing {
            22.0
        } else {
            0.0
        };
        let top = if self.title.is_empty() {
            12.0
        } else {
            16.0 + title_font
        } + key_h;
        let bottom = bottom_margin(&self.x_label);
        let ph = h - top - bottom;
        if ph < 30.0 {
            return Err(PlotError::InvalidSize(format!(
                "height {h} px leaves no room for the plot"
            )));
        }
        let ya = build_axis(g.y[0], g.y[ny - 1], false, ph, 45.0, false);
        let cba = build_axis(b[0], b[nb], false, ph, 40.0, false);
        let limit_text = self.limit.map(fmt_general);
        let cb_label_w = cba.max_label_width(FONT_TICK).max(
            limit_text
                .as_deref()
                .map_or(0.0, |t| text_width(t, FONT_TICK)),
        );
        let left = left_margin(&self.y_label, &ya);
        let bar_w = 16.0;
        let right = 16.0
            + bar_w
            + 6.0
            + cb_label_w
            + 8.0
            + if self.colorbar_label.is_empty() {
                0.0
            } else {
                FONT_LABEL + 6.0
            };
        let pw = w - left - right;
        if pw < 30.0 {
            return Err(PlotError::InvalidSize(format!(
                "width {w} px leaves no room for the plot"
            )));
        }
        let xa = build_axis(g.x[0], g.x[nx - 1], false, pw, 75.0, true);
        Ok(Layout {
            fr: Frame {
                left,
                top,
                w: pw,
                h: ph,
            },
            xa,
            ya,
            cba,
            title_font,
            key_h,
            bar_w,
            cb_label_w,
            limit_text,
        })
    }

    /// The filled bands, missing cells and safe zone of every grid cell as
    /// path data, uniform runs of cells merged into rectangles.
    fn fill_cells(&self, g: &Grid, b: &[f64], px: &[f64], py: &[f64]) -> Fills {
        let nb = b.len() - 1;
        let (nx, ny) = (g.x.len(), g.y.len());
        let band_of = |v: f64| b[1..nb].partition_point(|&t| t <= v);
        let mut band_d = vec![String::new(); nb];
        let mut missing_d = String::new();
        let mut safe_d = String::new();
        let mut safe_cells: Vec<Pt> = Vec::new();
        let mut boundary_cells: Vec<Pt> = Vec::new();
        for j in 0..ny - 1 {
            let mut kinds = Vec::with_capacity(nx - 1);
            let mut safe_kinds = Vec::with_capacity(nx - 1);
            for i in 0..nx - 1 {
                let v = [g.z[j][i], g.z[j][i + 1], g.z[j + 1][i + 1], g.z[j + 1][i]];
                let centre = ((px[i] + px[i + 1]) / 2.0, (py[j] + py[j + 1]) / 2.0);
                if v.iter().any(|a| a.is_nan()) {
                    kinds.push(CellKind::Missing);
                    safe_kinds.push(CellKind::Missing);
                    boundary_cells.push(centre);
                    continue;
                }
                let bands = v.map(band_of);
                let (bmin, bmax) = (
                    *bands.iter().min().unwrap_or(&0),
                    *bands.iter().max().unwrap_or(&0),
                );
                let corners = [
                    (px[i], py[j], v[0]),
                    (px[i + 1], py[j], v[1]),
                    (px[i + 1], py[j + 1], v[2]),
                    (px[i], py[j + 1], v[3]),
                ];
                if bmin == bmax {
                    kinds.push(CellKind::Uniform(bmin));
                } else {
                    kinds.push(CellKind::Mixed);
                    // Non-saddle cells: clip the quad itself, whose band edges
                    // are then exactly the marching-squares chords; saddle
                    // cells: four triangles around the centre mean.
                    let saddle = b[bmin + 1..=bmax].iter().any(|&l| is_saddle(&v, l));
                    for (k, d) in band_d.iter_mut().enumerate().take(bmax + 1).skip(bmin) {
                        let lo = (k > 0).then(|| b[k]);
                        let hi = (k + 1 < nb).then(|| b[k + 1]);
                        if saddle {
                            for tri in cell_triangles(corners) {
                                emit_clipped(d, &tri, lo, hi);
                            }
                        } else {
                            emit_clipped(d, &corners, lo, hi);
                        }
                    }
                }
                if let Some(l) = self.limit {
                    let vmax = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    let vmin = v.iter().copied().fold(f64::INFINITY, f64::min);
                    if vmax < l {
                        safe_kinds.push(CellKind::Uniform(1));
                        safe_cells.push(centre);
                    } else if vmin >= l {
                        safe_kinds.push(CellKind::Uniform(0));
                    } else {
                        safe_kinds.push(CellKind::Mixed);
                        boundary_cells.push(centre);
                        if is_saddle(&v, l) {
                            for tri in cell_triangles(corners) {
                                emit_clipped(&mut safe_d, &tri, None, Some(l));
                            }
                        } else {
                            emit_clipped(&mut safe_d, &corners, None, Some(l));
                        }
                    }
                }
            }
            // Run-length merge of uniform cells into rectangles.
            let mut i = 0;
            while i < kinds.len() {
                let k = kinds[i];
                let mut e = i + 1;
                while e < kinds.len() && kinds[e] == k && k != CellKind::Mixed {
                    e += 1;
                }
                match k {
                    CellKind::Missing => rect_path(&mut missing_d, px[i], py[j], px[e], py[j + 1]),
                    CellKind::Uniform(bk) => {
                        rect_path(&mut band_d[bk], px[i], py[j], px[e], py[j + 1])
                    }
                    CellKind::Mixed => {}
                }
                i = e;
            }
            let mut i = 0;
            while i < safe_kinds.len() {
                let k = safe_kinds[i];
                let mut e = i + 1;
                while e < safe_kinds.len() && safe_kinds[e] == k {
                    e += 1;
                }
                if k == CellKind::Uniform(1) {
                    rect_path(&mut safe_d, px[i], py[j], px[e], py[j + 1]);
                }
                i = e;
            }
        }
        Fills {
            band_d,
            missing_d,
            safe_d,
            safe_cells,
            boundary_cells,
        }
    }

    /// Thin iso-lines at the band boundaries other than the limit.
    fn draw_iso_lines(
        &self,
        out: &mut String,
        g: &Grid,
        b: &[f64],
        to_px: impl Fn(Pt) -> Pt + Copy,
    ) {
        let nb = b.len() - 1;
        let mut iso_d = String::new();
        for &lv in &b[1..nb] {
            if self.limit.is_some_and(|l| l == lv) {
                continue;
            }
            let segs = contour_segments(&g.x, &g.y, &g.z, lv);
            polylines_path(&mut iso_d, &chain_segments(&segs), to_px);
        }
        if !iso_d.is_empty() {
            w!(
                out,
                r#"<path class="iso" fill="none" stroke="black" stroke-opacity="0.35" stroke-width="0.6" d="{}"/>"#,
                iso_d
            );
            out.push('\n');
        }
    }

    /// The safe-zone hatch and the limit contour (white halo under a thick
    /// line); returns the limit contour's points in px.
    fn draw_limit(
        &self,
        out: &mut String,
        g: &Grid,
        safe_d: &str,
        to_px: impl Fn(Pt) -> Pt + Copy,
    ) -> Vec<Pt> {
        let mut limit_pts: Vec<Pt> = Vec::new();
        if let Some(l) = self.limit {
            if !safe_d.is_empty() {
                w!(
                    out,
                    r#"<path class="safe" fill="url(#hatch)" stroke="none" d="{}"/>"#,
                    safe_d
                );
                out.push('\n');
            }
            let mut d = String::new();
            let segs = contour_segments(&g.x, &g.y, &g.z, l);
            for s in &segs {
                limit_pts.push(to_px(s[0]));
                limit_pts.push(to_px(s[1]));
            }
            polylines_path(&mut d, &chain_segments(&segs), to_px);
            if !d.is_empty() {
                w!(
                    out,
                    r#"<path class="limit-halo" fill="none" stroke="white" stroke-width="5" stroke-linecap="round" stroke-linejoin="round" stroke-opacity="0.8" d="{}"/>"#,
                    d
                );
                out.push('\n');
                w!(
                    out,
                    r#"<path class="limit" fill="none" stroke="{}" stroke-width="2.6" stroke-linecap="round" stroke-linejoin="round" d="{}"/>"#,
                    LIMIT_COLOUR,
                    d
                );
                out.push('\n');
            }
        }
        limit_pts
    }

    /// The colour bar: one rectangle per band, ticks, the limit marked on
    /// it, and its label.
    fn draw_colorbar(&self, out: &mut String, lay: &Layout, b: &[f64]) {
        let nb = b.len() - 1;
        let (fr, bar_w, cba) = (lay.fr, lay.bar_w, &lay.cba);
        let (limit_text, cb_label_w) = (&lay.limit_text, lay.cb_label_w);
        let cb_x = fr.right() + 16.0;
        let cb_y = |v: f64| fr.bottom() - (v - b[0]) / (b[nb] - b[0]) * fr.h;
        out.push_str(r#"<g class="colorbar">"#);
        for k in 0..nb {
            let (y0, y1) = (cb_y(b[k + 1]), cb_y(b[k]));
            w!(
                out,
                r#"<rect x="{}" y="{}" width="{}" height="{}" fill="{}"/>"#,
                P(cb_x),
                P(y0),
                P(bar_w),
                P((y1 - y0).max(0.0)),
                band_colour(k, nb)
            );
        }
        w!(
            out,
            r#"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="black"/>"#,
            P(cb_x),
            P(fr.top),
            P(bar_w),
            P(fr.h)
        );
        let limit_y = self.limit.filter(|&l| l >= b[0] && l <= b[nb]).map(&cb_y);
        for (t, lab) in cba.ticks.iter().zip(&cba.labels) {
            let y = cb_y(*t);
            w!(
                out,
                r#"<line x1="{0}" y1="{1}" x2="{2}" y2="{1}" stroke="black"/>"#,
                P(cb_x + bar_w),
                P(y),
                P(cb_x + bar_w + 4.0)
            );
            if limit_y.is_some_and(|ly| (ly - y).abs() < FONT_TICK + 1.0) {
                continue;
            }
            text(
                out,
                cb_x + bar_w + 6.0,
                y + 0.35 * FONT_TICK,
                FONT_TICK,
                "start",
                &lab.markup,
                "",
            );
        }
        if let (Some(ly), Some(lt)) = (limit_y, &limit_text) {
            w!(
                out,
                r#"<line x1="{0}" y1="{1}" x2="{2}" y2="{1}" stroke="{3}" stroke-width="2.6"/>"#,
                P(cb_x - 3.0),
                P(ly),
                P(cb_x + bar_w + 4.0),
                LIMIT_COLOUR
            );
            text(
                out,
                cb_x + bar_w + 6.0,
                ly + 0.35 * FONT_TICK,
                FONT_TICK,
                "start",
                &esc(lt),
                &format!(r#" fill="{LIMIT_COLOUR}" font-weight="bold""#),
            );
        }
        if !self.colorbar_label.is_empty() {
            let f = fit_font(&self.colorbar_label, FONT_LABEL, fr.h);
            w!(
                out,
                r#"<text transform="translate({},{}) rotate(-90)" font-size="{}" text-anchor="middle">{}</text>"#,
                P(cb_x + bar_w + 6.0 + cb_label_w + 8.0 + f * 0.8),
                P(fr.top + fr.h / 2.0),
                P(f),
                esc(&self.colorbar_label)
            );
        }
        out.push_str("</g>\n");
    }

    /// The key row above the plot: limit line, safe zone, missing data.
    fn draw_key(&self, out: &mut String, fr: Frame, missing: bool) {
        let kf = 11.0;
        let ky = fr.top - 8.0;
        let mut items: Vec<(&str, String)> = Vec::new();
        if let Some(l) = self.limit {
            let lab = if self.limit_label.is_empty() {
                format!("limit = {}", fmt_general(l))
            } else {
                self.limit_label.clone()
            };
            items.push(("limit", lab));
            items.push(("safe", "safe zone (below limit)".to_string()));
        }
        if missing {
            items.push(("missing", "no data".to_string()));
        }
        let total: f64 = items
            .iter()
            .map(|(_, t)| 26.0 + text_width(t, kf) + 10.0)
            .sum();
        let mut x = (fr.right() - total).max(fr.left);
        out.push_str(r#"<g class="key">"#);
        for (kind, t) in &items {
            match *kind {
                "limit" => w!(
                    out,
                    r#"<line x1="{0}" y1="{2}" x2="{1}" y2="{2}" stroke="{3}" stroke-width="2.6"/>"#,
                    P(x),
                    P(x + 20.0),
                    P(ky - 0.35 * kf),
                    LIMIT_COLOUR
                ),
                "safe" => {
                    w!(
                        out,
                        r#"<rect x="{}" y="{}" width="20" height="11" fill="{}"/>"#,
                        P(x),
                        P(ky - 10.0),
                        viridis(0.15)
                    );
                    w!(
                        out,
                        r#"<rect x="{}" y="{}" width="20" height="11" fill="url(#hatch)" stroke="black" stroke-width="0.5"/>"#,
                        P(x),
                        P(ky - 10.0)
                    );
                }
                _ => w!(
                    out,
                    r#"<rect x="{}" y="{}" width="20" height="11" fill="{}" stroke="black" stroke-width="0.5"/>"#,
                    P(x),
                    P(ky - 10.0),
                    MISSING_COLOUR
                ),
            }
            text(out, x + 26.0, ky, kf, "start", &esc(t), "");
            x += 26.0 + text_width(t, kf) + 10.0;
        }
        out.push_str("</g>\n");
    }
}

/// Pixel layout of a contour plot.
struct Layout {
    /// The plot frame.
    fr: Frame,
    /// The x axis.
    xa: Axis,
    /// The y axis.
    ya: Axis,
    /// The colour-bar axis over the band boundaries.
    cba: Axis,
    /// Title font size (px).
    title_font: f64,
    /// Height of the key row above the frame (px; 0 = no key).
    key_h: f64,
    /// Width of the colour bar (px).
    bar_w: f64,
    /// Widest colour-bar tick or limit label (px).
    cb_label_w: f64,
    /// The limit as colour-bar text.
    limit_text: Option<String>,
}

/// The filled areas of a contour plot as SVG path data.
struct Fills {
    /// One path per band.
    band_d: Vec<String>,
    /// Cells with a NaN corner.
    missing_d: String,
    /// The safe side of the limit.
    safe_d: String,
    /// Centres of the fully safe cells (px).
    safe_cells: Vec<Pt>,
    /// Centres of the cells the limit crosses and of the missing cells (px).
    boundary_cells: Vec<Pt>,
}

/// The colour of band `k` of `nb`.
fn band_colour(k: usize, nb: usize) -> String {
    viridis((k as f64 + 0.5) / nb as f64)
}

/// The hatch pattern, the missing cells and the bands.
fn draw_fills(out: &mut String, f: &Fills) {
    let nb = f.band_d.len();
    w!(
        out,
        r#"<defs><pattern id="hatch" patternUnits="userSpaceOnUse" width="7" height="7" patternTransform="rotate(45)"><line x1="0" y1="0" x2="0" y2="7" stroke="white" stroke-width="1.6" stroke-opacity="0.75"/></pattern></defs>"#
    );
    out.push('\n');
    if !f.missing_d.is_empty() {
        w!(
            out,
            r#"<path class="missing" fill="{0}" stroke="{0}" stroke-width="0.5" d="{1}"/>"#,
            MISSING_COLOUR,
            f.missing_d
        );
        out.push('\n');
    }
    for (k, d) in f.band_d.iter().enumerate() {
        if !d.is_empty() {
            w!(
                out,
                r#"<path class="band" fill="{0}" stroke="{0}" stroke-width="0.5" stroke-linejoin="round" d="{1}"/>"#,
                band_colour(k, nb),
                d
            );
            out.push('\n');
        }
    }
}

/// A dot at every grid point, a ring where the value is missing.
fn draw_points(out: &mut String, g: &Grid, px: &[f64], py: &[f64]) {
    let (mut dots, mut holes) = (String::new(), String::new());
    for (j, row) in g.z.iter().enumerate() {
        for (i, v) in row.iter().enumerate() {
            if v.is_nan() {
                circle_path(&mut holes, px[i], py[j], 2.0);
            } else {
                circle_path(&mut dots, px[i], py[j], 1.6);
            }
        }
    }
    w!(
        out,
        r#"<path class="points" fill="black" fill-opacity="0.7" d="{}"/>"#,
        dots
    );
    if !holes.is_empty() {
        w!(
            out,
            r##"<path class="points-missing" fill="none" stroke="#333" d="{}"/>"##,
            holes
        );
    }
    out.push('\n');
}

/// "safe zone" label at the safe spot farthest from the boundary.
fn draw_safe_label(out: &mut String, fr: Frame, f: &Fills, limit_pts: &[Pt]) {
    let label = "safe zone";
    let lf = 13.0;
    let hw = text_width(label, lf) / 2.0 + 6.0;
    let hh = lf / 2.0 + 4.0;
    let mut candidates = f.safe_cells.clone();
    if candidates.is_empty() {
        // No fully safe cell: fall back to safe spots on the limit contour side.
        candidates = limit_pts.to_vec();
    }
    let stride_c = candidates.len() / 600 + 1;
    let mut obstacles: Vec<Pt> = f.boundary_cells.clone();
    obstacles.extend(limit_pts.iter().copied());
    let stride_o = obstacles.len() / 3000 + 1;
    let mut best: Option<(f64, Pt)> = None;
    for c in candidates.iter().step_by(stride_c) {
        let mut s = ((c.0 - fr.left) / hw)
            .min((fr.right() - c.0) / hw)
            .min((c.1 - fr.top) / hh)
            .min((fr.bottom() - c.1) / hh);
        for o in obstacles.iter().step_by(stride_o) {
            let d = ((c.0 - o.0).abs() / hw).max((c.1 - o.1).abs() / hh);
            s = s.min(d);
        }
        if best.is_none_or(|(bs, _)| s > bs) {
            best = Some((s, *c));
        }
    }
    if let Some((_, c)) = best {
        let (cx, cy) = (
            c.0.clamp(fr.left + hw, fr.right() - hw),
            c.1.clamp(fr.top + hh, fr.bottom() - hh),
        );
        w!(
            out,
            r#"<rect x="{}" y="{}" width="{}" height="{}" rx="3" fill="white" fill-opacity="0.85"/>"#,
            P(cx - hw + 2.0),
            P(cy - hh + 2.0),
            P(2.0 * hw - 4.0),
            P(2.0 * hh - 4.0)
        );
        text(
            out,
            cx,
            cy + 0.35 * lf,
            lf,
            "middle",
            label,
            r##" font-weight="bold" fill="#222""##,
        );
        out.push('\n');
    }
}
