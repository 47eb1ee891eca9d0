//! Tests of the SVG plots: well-formed output, ticks, clipping, contours.

use super::contour::{clip_poly, poly_area};
use super::*;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// Minimal well-formedness check: one root element, balanced tags,
/// quoted attributes, and only known entities after '&'.
fn check_well_formed(s: &str) {
    assert!(s.starts_with("<svg"), "must start with <svg");
    let b = s.as_bytes();
    let mut stack: Vec<String> = Vec::new();
    let mut roots = 0;
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'<' => {
                let closing = b.get(i + 1) == Some(&b'/');
                let start = if closing { i + 2 } else { i + 1 };
                let mut j = start;
                while j < b.len() && (b[j].is_ascii_alphanumeric() || b[j] == b'-') {
                    j += 1;
                }
                let name = &s[start..j];
                assert!(!name.is_empty(), "empty tag name at byte {i}");
                // find end of tag, honouring quotes
                let mut k = j;
                let mut quote = false;
                while k < b.len() && (quote || b[k] != b'>') {
                    if b[k] == b'"' {
                        quote = !quote;
                    }
                    if !quote && b[k] == b'<' {
                        panic!("'<' inside tag at byte {k}");
                    }
                    k += 1;
                }
                assert!(k < b.len(), "unterminated tag {name}");
                let self_closing = b[k - 1] == b'/';
                if closing {
                    let top = stack.pop().expect("closing tag without opening");
                    assert_eq!(top, name, "mismatched closing tag");
                } else if !self_closing {
                    if stack.is_empty() {
                        roots += 1;
                    }
                    stack.push(name.to_string());
                } else if stack.is_empty() {
                    roots += 1;
                }
                i = k + 1;
            }
            b'&' => {
                let rest = &s[i..];
                assert!(
                    ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
                        .iter()
                        .any(|e| rest.starts_with(e)),
                    "bare & at byte {i}"
                );
                i += 1;
            }
            b'>' => panic!("stray '>' at byte {i}"),
            _ => i += 1,
        }
    }
    assert!(stack.is_empty(), "unclosed tags: {stack:?}");
    assert_eq!(roots, 1, "exactly one root element");
}

/// Numbers in the `d` attribute of the first element containing `marker`.
fn path_numbers(svg: &str, marker: &str) -> Vec<f64> {
    let at = svg.find(marker).expect("marker present");
    let rest = &svg[at..];
    let d0 = rest.find(" d=\"").expect("d attribute") + 4;
    let d1 = rest[d0..].find('"').expect("end of d") + d0;
    rest[d0..d1]
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<f64>().expect("number"))
        .collect()
}

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
        .collect()
}

// ---- ticks

#[test]
fn nice_ticks_unit_interval_exact() {
    let t = nice_ticks(0.0, 1.0, 5);
    let want = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0];
    assert_eq!(t.len(), want.len(), "{t:?}");
    for (a, b) in t.iter().zip(want) {
        assert!(close(*a, b, 1e-12), "{t:?}");
    }
}

#[test]
fn nice_ticks_steps_of_ten() {
    let t = nice_ticks(3.2, 47.9, 6);
    assert!(t.len() >= 4, "{t:?}");
    assert!(
        t[0] <= 3.2 && *t.last().unwrap() >= 47.9,
        "must cover: {t:?}"
    );
    for p in t.windows(2) {
        assert!(close(p[1] - p[0], 10.0, 1e-12), "{t:?}");
    }
    for v in &t {
        assert!(close(v / 10.0, (v / 10.0).round(), 1e-12));
    }
}

#[test]
fn nice_ticks_negative_and_swapped() {
    let t = nice_ticks(-47.9, -3.2, 6);
    assert_eq!(t.first().copied(), Some(-50.0));
    assert_eq!(t.last().copied(), Some(0.0));
    let t = nice_ticks(-1.0, 1.0, 5);
    assert_eq!(t, vec![-1.0, -0.5, 0.0, 0.5, 1.0]);
    assert_eq!(nice_ticks(1.0, -1.0, 5), t, "lo > hi is swapped");
}

#[test]
fn nice_ticks_tiny_range() {
    let t = nice_ticks(1e-6, 5e-6, 5);
    assert_eq!(t.len(), 5, "{t:?}");
    for (k, v) in t.iter().enumerate() {
        assert!(close(*v, (k + 1) as f64 * 1e-6, 1e-18), "{t:?}");
    }
    // tiny range on a large offset
    let t = nice_ticks(1.000_001, 1.000_005, 5);
    assert!(t.len() >= 4 && t.len() <= 7, "{t:?}");
    for p in t.windows(2) {
        assert!(close(p[1] - p[0], 1e-6, 1e-12), "{t:?}");
    }
    let labels = linear_labels(&t, 1e-6);
    assert_eq!(labels[0].markup, "1.000001");
    let labels = linear_labels(&nice_ticks(0.0, 4e-6, 5), 1e-6);
    let s: Vec<&str> = labels.iter().map(|l| l.markup.as_str()).collect();
    assert_eq!(s, ["0", "1e-6", "2e-6", "3e-6", "4e-6"]);
}

#[test]
fn nice_ticks_degenerate_and_invalid() {
    let t = nice_ticks(3.0, 3.0, 5);
    assert!(
        t.len() >= 2 && t[0] < 3.0 && *t.last().unwrap() > 3.0,
        "{t:?}"
    );
    let t = nice_ticks(0.0, 0.0, 5);
    assert!(t.len() >= 2 && t[0] < 0.0 && *t.last().unwrap() > 0.0);
    assert!(nice_ticks(f64::NAN, 1.0, 5).is_empty());
    assert!(nice_ticks(0.0, f64::INFINITY, 5).is_empty());
    assert!(!nice_ticks(-1e308, 1e308, 5).is_empty());
    assert!(!nice_ticks(0.0, 1.0, 0).is_empty());
}

#[test]
fn tick_labels_have_no_float_noise() {
    let t = nice_ticks(0.0, 1.0, 5);
    let s: Vec<String> = linear_labels(&t, 0.2)
        .into_iter()
        .map(|l| l.markup)
        .collect();
    assert_eq!(s, ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
    let t = nice_ticks(-30.0, 30.0, 7);
    let s: Vec<String> = linear_labels(&t, 10.0)
        .into_iter()
        .map(|l| l.markup)
        .collect();
    assert_eq!(s, ["-30", "-20", "-10", "0", "10", "20", "30"]);
}

#[test]
fn log_ticks_decades() {
    assert_eq!(
        log_ticks(0.01, 1e4),
        vec![0.01, 0.1, 1.0, 10.0, 100.0, 1000.0, 1e4]
    );
    let t = log_ticks(0.1, 10.0);
    assert_eq!(t, vec![0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]);
    let t = log_ticks(1e-30, 1e30);
    assert!(t.len() <= 12 && t[0] <= 1e-30 && *t.last().unwrap() >= 1e30);
    assert!(log_ticks(0.0, 10.0).is_empty());
    assert!(log_ticks(-1.0, 10.0).is_empty());
}

// ---- contours

#[test]
fn contour_linear_field() {
    let x: Vec<f64> = (0..6).map(|i| i as f64).collect();
    let y = vec![0.0, 0.3, 1.1, 2.0, 4.0];
    let z: Vec<Vec<f64>> = y.iter().map(|_| x.clone()).collect();
    let segs = contour_segments(&x, &y, &z, 2.5);
    assert_eq!(segs.len(), y.len() - 1);
    let mut spans: Vec<(f64, f64)> = Vec::new();
    for s in &segs {
        for p in s {
            assert!(close(p.0, 2.5, 1e-12), "x = {}", p.0);
        }
        spans.push((s[0].1.min(s[1].1), s[0].1.max(s[1].1)));
    }
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(close(spans[0].0, 0.0, 1e-12));
    let mut reach = spans[0].1;
    for s in &spans[1..] {
        assert!(s.0 <= reach + 1e-12, "gap in the contour");
        reach = reach.max(s.1);
    }
    assert!(close(reach, 4.0, 1e-12));
    // the same with decreasing x gives the same line
    let xr: Vec<f64> = x.iter().rev().copied().collect();
    let zr: Vec<Vec<f64>> = y.iter().map(|_| xr.clone()).collect();
    for s in contour_segments(&xr, &y, &zr, 2.5) {
        assert!(close(s[0].0, 2.5, 1e-12) && close(s[1].0, 2.5, 1e-12));
    }
}

#[test]
fn contour_circle_within_interpolation_error() {
    let n = 21;
    let x = linspace(-2.0, 2.0, n);
    let y = x.clone();
    let h = 4.0 / (n - 1) as f64;
    let z: Vec<Vec<f64>> = y
        .iter()
        .map(|&yy| x.iter().map(|&xx| xx * xx + yy * yy).collect())
        .collect();
    let level = 1.44;
    let segs = contour_segments(&x, &y, &z, level);
    assert!(segs.len() > 20);
    // Along an edge of length h, z = x² + y² is quadratic with z'' = 2, so
    // the linear interpolant is off by at most h²/8 · 2 = h²/4.
    let tol = h * h / 4.0 + 1e-12;
    for s in &segs {
        for p in s {
            let r2 = p.0 * p.0 + p.1 * p.1;
            assert!((r2 - level).abs() <= tol, "{p:?}: r² = {r2}");
        }
    }
    // The contour is closed: every endpoint is shared by exactly two segments.
    // Endpoints on shared edges are bit-identical (canonical interpolation).
    let key = |p: &Pt| (p.0.to_bits(), p.1.to_bits());
    let mut counts = std::collections::HashMap::new();
    for s in &segs {
        for p in s {
            *counts.entry(key(p)).or_insert(0) += 1;
        }
    }
    assert!(counts.values().all(|&c| c == 2), "contour not closed");
}

#[test]
fn contour_saddle_uses_centre_mean() {
    let x = vec![0.0, 1.0];
    let y = vec![0.0, 1.0];
    // corners: (0,0)=1, (1,0)=0, (0,1)=0, (1,1)=1.2 → mean 0.55
    let z = vec![vec![1.0, 0.0], vec![0.0, 1.2]];
    let has = |segs: &[[Pt; 2]], a: Pt, b: Pt| {
        segs.iter().any(|s| {
            let m = |p: Pt, q: Pt| close(p.0, q.0, 1e-12) && close(p.1, q.1, 1e-12);
            (m(s[0], a) && m(s[1], b)) || (m(s[0], b) && m(s[1], a))
        })
    };
    // level 0.5 < mean: high corners connected, low corners (1,0) and (0,1) cut off
    let s = contour_segments(&x, &y, &z, 0.5);
    assert_eq!(s.len(), 2);
    assert!(has(&s, (0.5, 0.0), (1.0, 0.5 / 1.2)), "{s:?}");
    assert!(has(&s, (0.0, 0.5), (0.5 / 1.2, 1.0)), "{s:?}");
    // level 0.6 > mean: low corners connected, high corners cut off
    let s = contour_segments(&x, &y, &z, 0.6);
    assert_eq!(s.len(), 2);
    assert!(has(&s, (0.4, 0.0), (0.0, 0.4)), "{s:?}");
    assert!(has(&s, (1.0, 0.6 / 1.2), (0.6 / 1.2, 1.0)), "{s:?}");
}

#[test]
fn contour_skips_nan_and_bad_input() {
    let x = vec![0.0, 1.0, 2.0];
    let y = vec![0.0, 1.0];
    let z = vec![vec![0.0, f64::NAN, 2.0], vec![0.0, 1.0, 2.0]];
    assert!(contour_segments(&x, &y, &z, 0.5).is_empty());
    let z = vec![vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 2.0]];
    assert_eq!(contour_segments(&x, &y, &z, 0.5).len(), 1);
    assert!(contour_segments(&x, &y, &z, f64::NAN).is_empty());
    assert!(contour_segments(&x, &y, &z[..1], 0.5).is_empty());
    assert!(contour_segments(&x[..2], &y, &z, 0.5).is_empty());
    assert!(contour_segments(&[], &[], &[], 0.5).is_empty());
}

#[test]
fn band_clipping_covers_cell() {
    // The band pieces of a triangle add up to the triangle's area.
    let tri = [(0.0, 0.0, 0.0), (10.0, 0.0, 3.0), (0.0, 10.0, 1.5)];
    let b = [0.0, 1.0, 2.0, 3.0];
    let mut total = 0.0;
    for k in 0..3 {
        let mut p = tri.to_vec();
        if k > 0 {
            p = clip_poly(&p, b[k], true);
        }
        if k < 2 && p.len() >= 3 {
            p = clip_poly(&p, b[k + 1], false);
        }
        if p.len() >= 3 {
            total += poly_area(&p);
        }
    }
    assert!(close(total, 50.0, 1e-9), "{total}");
}

// ---- line plots

fn sample_plot() -> LinePlot {
    let t = linspace(0.0, 10.0, 2001);
    let a: Vec<f64> = t.iter().map(|t| 20.0 * (t * 2.0).sin()).collect();
    let b: Vec<f64> = t.iter().map(|t| 10.0 * (t * 3.0).cos()).collect();
    let mut plot = LinePlot::new("Mid-span <deflection> & \"more\"", "time (s)", "u (mm)")
        .with_series(Series::new("bridge", t.clone(), a))
        .with_series(Series::new("vehicle", t.clone(), b).with_style(LineStyle::Dashed))
        .with_series(
            Series::new("measured", vec![1.0, 2.0, 3.0], vec![5.0, -5.0, 2.0])
                .with_style(LineStyle::Markers),
        );
    plot.reference_lines
        .push(ReferenceLine::horizontal(36.0, "L/900 = 36 mm"));
    plot
}

#[test]
fn line_plot_well_formed() {
    let svg = sample_plot().to_svg(640.0, 400.0).unwrap();
    check_well_formed(&svg);
    assert!(svg.contains("Mid-span &lt;deflection&gt; &amp; &quot;more&quot;"));
    assert_eq!(svg.matches("<path").count(), 3, "one path per series");
    assert!(svg.contains("L/900 = 36 mm"));
    assert!(svg.contains("font-family=\"sans-serif\""));
    // decimation keeps the file compact even with 2001 samples per series
    assert!(svg.len() < 60_000, "{} bytes", svg.len());
}

#[test]
fn line_plot_axes_not_inverted() {
    let plot = LinePlot::new("", "", "").with_series(Series::new(
        "up",
        vec![0.0, 1.0, 2.0],
        vec![0.0, 1.0, 2.0],
    ));
    let svg = plot.to_svg(300.0, 200.0).unwrap();
    check_well_formed(&svg);
    let n = path_numbers(&svg, "data-series=\"up\"");
    assert_eq!(n.len(), 6);
    assert!(n[2] > n[0] && n[4] > n[2], "x grows to the right");
    assert!(n[3] < n[1] && n[5] < n[3], "y grows upwards");
}

#[test]
fn line_plot_log_axes_and_nan_breaks() {
    let f = linspace(0.0, 50.0, 501);
    let psd: Vec<f64> = f.iter().map(|f| 1e-3 / (1.0 + f * f)).collect();
    let mut plot = LinePlot::new("PSD", "f (Hz)", "S (m²/s⁴/Hz)").with_series(Series::new(
        "psd",
        f.clone(),
        psd,
    ));
    plot.log_x = true;
    plot.log_y = true;
    let svg = plot.to_svg(500.0, 350.0).unwrap();
    check_well_formed(&svg);
    assert!(svg.contains("<tspan"), "decade labels as powers of ten");
    // NaN breaks a line into two sub-paths
    let plot = LinePlot::new("", "", "").with_series(Series::new(
        "gap",
        vec![0.0, 1.0, 2.0, 3.0, 4.0],
        vec![0.0, 1.0, f64::NAN, 3.0, 4.0],
    ));
    let svg = plot.to_svg(300.0, 200.0).unwrap();
    let at = svg.find("data-series=\"gap\"").unwrap();
    let d = &svg[at..svg[at..].find("/>").unwrap() + at];
    assert_eq!(d.matches('M').count(), 2, "{d}");
}

#[test]
fn line_plot_constant_and_single_point() {
    let plot = LinePlot::new("c", "x", "y").with_series(Series::new(
        "flat",
        vec![1.0, 2.0, 3.0],
        vec![5.0; 3],
    ));
    check_well_formed(&plot.to_svg(300.0, 200.0).unwrap());
    let plot = LinePlot::new("c", "x", "y").with_series(Series::new("one", vec![2.0], vec![2.0]));
    check_well_formed(&plot.to_svg(300.0, 200.0).unwrap());
    let plot = LinePlot::new("c", "x", "y").with_series(Series::new(
        "zero",
        vec![0.0, 0.0],
        vec![0.0, 0.0],
    ));
    check_well_formed(&plot.to_svg(300.0, 200.0).unwrap());
}

#[test]
fn fixed_ranges_clip_data() {
    let mut plot = LinePlot::new("", "", "").with_series(Series::new(
        "s",
        vec![-1e12, 0.0, 1.0, 1e300],
        vec![0.0, 1.0, 0.5, 1e300],
    ));
    plot.x_range = Some((0.0, 1.0));
    plot.y_range = Some((0.0, 1.0));
    let svg = plot.to_svg(300.0, 200.0).unwrap();
    check_well_formed(&svg);
    for v in path_numbers(&svg, "data-series=\"s\"") {
        assert!(
            (-1.0..=301.0).contains(&v),
            "coordinate {v} outside the picture"
        );
    }
}

/// The legend box `(x, y, w, h)` of a rendered line plot.
fn legend_rect(svg: &str) -> (f64, f64, f64, f64) {
    let at = svg.find("fill-opacity=\"0.9\"").expect("legend present");
    let r = svg[..at].rfind("<rect").unwrap();
    let nums: Vec<f64> = svg[r..at]
        .split('"')
        .filter_map(|t| t.parse().ok())
        .collect();
    (nums[0], nums[1], nums[2], nums[3])
}

#[test]
fn legend_avoids_data_and_reference_lines() {
    // Data fill the top-right and bottom; a limit line runs along the top.
    let x = linspace(0.0, 1.0, 50);
    let y: Vec<f64> = x.iter().map(|v| v * v).collect();
    let plot = LinePlot::new("", "", "")
        .with_series(Series::new("quadratic", x, y))
        .with_reference_line(ReferenceLine::horizontal(1.2, "limit"));
    let svg = plot.to_svg(400.0, 300.0).unwrap();
    let (lx, ly, lw, lh) = legend_rect(&svg);
    let n = path_numbers(&svg, "data-series=\"quadratic\"");
    for p in n.chunks(2) {
        let inside = p[0] > lx && p[0] < lx + lw && p[1] > ly && p[1] < ly + lh;
        assert!(!inside, "data point {p:?} under the legend");
    }
    // the reference line is the dashed <line>; its y must not cross the box
    let at = svg.find("stroke-dasharray=\"8 3 2 3\"").unwrap();
    let l = svg[..at].rfind("<line").unwrap();
    let nums: Vec<f64> = svg[l..at]
        .split('"')
        .filter_map(|t| t.parse().ok())
        .collect();
    let ry = nums[1];
    assert!(
        ry < ly || ry > ly + lh,
        "limit line y={ry} crosses legend {ly}..{}",
        ly + lh
    );
    // a plot whose data cover every spot puts the legend outside the frame
    let t = linspace(0.0, 1.0, 400);
    let noise: Vec<f64> = t.iter().map(|t| (t * 300.0).sin()).collect();
    let plot = LinePlot::new("", "", "").with_series(Series::new("dense", t, noise));
    let svg = plot.to_svg(400.0, 300.0).unwrap();
    check_well_formed(&svg);
    let (lx, _, _, _) = legend_rect(&svg);
    let at = svg.find("fill=\"none\" stroke=\"black\"/>").unwrap();
    let r = svg[..at].rfind("<rect").unwrap();
    let fr: Vec<f64> = svg[r..at]
        .split('"')
        .filter_map(|t| t.parse().ok())
        .collect();
    assert!(lx > fr[0] + fr[2], "legend outside, right of the frame");
    assert!(lx + 40.0 < 400.0);
}

#[test]
fn figure_well_formed() {
    let panels: Vec<LinePlot> = (0..4)
        .map(|i| {
            let t = linspace(0.0, 1.0, 100);
            let y: Vec<f64> = t.iter().map(|t| (t * (i + 1) as f64 * 6.0).sin()).collect();
            LinePlot::new(format!("panel {i}"), "t (s)", "a").with_series(Series::new(
                format!("s{i}"),
                t,
                y,
            ))
        })
        .collect();
    let fig = Figure::new("Four <time> histories", panels, 2);
    let svg = fig.to_svg(360.0, 220.0).unwrap();
    check_well_formed(&svg);
    assert!(svg.contains("Four &lt;time&gt; histories"));
    assert_eq!(svg.matches("<path").count(), 4);
    for i in 0..4 {
        assert!(svg.contains(&format!("panel {i}")));
    }
    assert!(svg.contains("width=\"720\" height=\"470\""));
}

#[test]
fn line_plot_errors() {
    let ok = Series::new("ok", vec![0.0, 1.0], vec![0.0, 1.0]);
    let e = LinePlot::new("", "", "").to_svg(300.0, 200.0);
    assert!(matches!(e, Err(PlotError::Empty(_))));
    let e = LinePlot::new("", "", "")
        .with_series(Series::new("nan", vec![f64::NAN; 3], vec![1.0; 3]))
        .to_svg(300.0, 200.0);
    assert!(matches!(e, Err(PlotError::Empty(_))));
    let e = LinePlot::new("", "", "")
        .with_series(Series::new("empty", vec![], vec![]))
        .to_svg(300.0, 200.0);
    assert!(matches!(e, Err(PlotError::Empty(_))));
    let e = LinePlot::new("", "", "")
        .with_series(Series::new("len", vec![0.0, 1.0], vec![0.0]))
        .to_svg(300.0, 200.0);
    assert!(matches!(
        e,
        Err(PlotError::LengthMismatch {
            expected: 2,
            found: 1,
            ..
        })
    ));
    let mut p = LinePlot::new("", "", "").with_series(ok.clone());
    p.x_range = Some((f64::NAN, 1.0));
    assert!(matches!(
        p.to_svg(300.0, 200.0),
        Err(PlotError::NonFinite(_))
    ));
    p.x_range = Some((1.0, 0.0));
    assert!(matches!(
        p.to_svg(300.0, 200.0),
        Err(PlotError::InvalidRange(_))
    ));
    p.x_range = None;
    p.log_y = true;
    p.y_range = Some((-1.0, 1.0));
    assert!(matches!(
        p.to_svg(300.0, 200.0),
        Err(PlotError::InvalidRange(_))
    ));
    // log axis: non-positive points skipped, error only if none left
    let mut p =
        LinePlot::new("", "", "").with_series(Series::new("neg", vec![1.0, 2.0], vec![-1.0, 0.0]));
    p.log_y = true;
    assert!(matches!(p.to_svg(300.0, 200.0), Err(PlotError::Empty(_))));
    p.series[0].y[1] = 3.0;
    check_well_formed(&p.to_svg(300.0, 200.0).unwrap());
    let p = LinePlot::new("", "", "")
        .with_series(ok.clone())
        .with_reference_line(ReferenceLine::horizontal(f64::INFINITY, "inf"));
    assert!(matches!(
        p.to_svg(300.0, 200.0),
        Err(PlotError::NonFinite(_))
    ));
    let p = LinePlot::new("", "", "").with_series(ok.clone());
    for (w, h) in [(f64::NAN, 200.0), (0.0, 200.0), (300.0, -1.0), (1e9, 100.0)] {
        assert!(matches!(p.to_svg(w, h), Err(PlotError::InvalidSize(_))));
    }
    let p = LinePlot::new("", "", "").with_series(Series::new(
        "huge",
        vec![-1e308, 1e308],
        vec![0.0, 1.0],
    ));
    assert!(p.to_svg(300.0, 200.0).is_err());
    let f = Figure::new("", vec![], 2);
    assert!(matches!(f.to_svg(300.0, 200.0), Err(PlotError::Empty(_))));
    let f = Figure::new("", vec![LinePlot::new("", "", "").with_series(ok)], 0);
    assert!(matches!(
        f.to_svg(300.0, 200.0),
        Err(PlotError::InvalidSize(_))
    ));
}

#[test]
fn no_panic_on_pathological_input() {
    let vals = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        1e-300,
        -1e-300,
        1e300,
        -1e300,
        f64::MIN_POSITIVE,
        f64::MAX,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for &a in &vals {
        for &b in &vals {
            let _ = nice_ticks(a, b, 5);
            let _ = log_ticks(a, b);
            for (lx, ly) in [(false, false), (true, true)] {
                let mut p = LinePlot::new("t", "x", "y").with_series(Series::new(
                    "s",
                    vec![a, b, 1.0],
                    vec![b, a, 2.0],
                ));
                p.log_x = lx;
                p.log_y = ly;
                if let Ok(s) = p.to_svg(200.0, 150.0) {
                    check_well_formed(&s);
                }
                p.x_range = Some((a, b));
                p.y_range = Some((b, a));
                if let Ok(s) = p.to_svg(200.0, 150.0) {
                    check_well_formed(&s);
                }
            }
            let c = ContourPlot {
                limit: Some(a),
                levels: Some(vec![b]),
                ..ContourPlot::new(
                    vec![0.0, 1.0],
                    vec![0.0, 1.0],
                    vec![vec![a, b], vec![1.0, a]],
                )
            };
            if let Ok(s) = c.to_svg(300.0, 200.0) {
                check_well_formed(&s);
            }
        }
    }
}

// ---- contour plots

fn sample_contour() -> ContourPlot {
    let x = linspace(4.0, 20.0, 17);
    let y = linspace(20.0, 60.0, 9);
    let z: Vec<Vec<f64>> = y
        .iter()
        .map(|&w| {
            x.iter()
                .map(|&v| 0.02 * v + 0.0006 * w * w + 0.02 * v * w / 20.0)
                .collect()
        })
        .collect();
    ContourPlot {
        title: "Safe zone <lateral> & co".into(),
        x_label: "vehicle speed (m/s)".into(),
        y_label: "mean wind speed (m/s)".into(),
        colorbar_label: "lateral acceleration (m/s²)".into(),
        limit: Some(1.4),
        limit_label: "a_lim = 1.4 m/s²".into(),
        show_points: true,
        ..ContourPlot::new(x, y, z)
    }
}

#[test]
fn contour_plot_well_formed() {
    let mut c = sample_contour();
    c.z[3][5] = f64::NAN;
    let svg = c.to_svg(700.0, 480.0).unwrap();
    check_well_formed(&svg);
    assert!(svg.contains("Safe zone &lt;lateral&gt; &amp; co"));
    assert!(svg.contains("class=\"limit\""));
    assert!(svg.contains("a_lim = 1.4 m/s²"));
    assert!(svg.contains(">safe zone<"));
    assert!(svg.contains("class=\"safe\""));
    assert!(svg.contains("class=\"colorbar\""));
    assert!(svg.contains(MISSING_COLOUR), "missing cell drawn grey");
    assert!(svg.len() < 150_000, "{} bytes", svg.len());
}

#[test]
fn contour_plot_limit_line_position() {
    // z = x: the limit contour at 2.5 is the vertical line x = 2.5, which is
    // the middle of the x range 0..5.
    let x: Vec<f64> = (0..6).map(|i| i as f64).collect();
    let y = vec![0.0, 1.0, 2.0];
    let z: Vec<Vec<f64>> = y.iter().map(|_| x.clone()).collect();
    let c = ContourPlot {
        limit: Some(2.5),
        ..ContourPlot::new(x, y, z)
    };
    let svg = c.to_svg(500.0, 300.0).unwrap();
    check_well_formed(&svg);
    let n = path_numbers(&svg, "class=\"limit\"");
    assert!(!n.is_empty());
    let xs: Vec<f64> = n.iter().step_by(2).copied().collect();
    let ys: Vec<f64> = n.iter().skip(1).step_by(2).copied().collect();
    assert!(
        xs.iter().all(|&v| (v - xs[0]).abs() <= 0.1),
        "vertical line"
    );
    // The frame is drawn as a rect with fill="none"; find its x and width.
    let at = svg.find("fill=\"none\" stroke=\"black\"/>").unwrap();
    let r = svg[..at].rfind("<rect").unwrap();
    let nums: Vec<f64> = svg[r..at]
        .split('"')
        .filter_map(|t| t.parse().ok())
        .collect();
    let (fx, fy, fw, fh) = (nums[0], nums[1], nums[2], nums[3]);
    assert!((xs[0] - (fx + fw / 2.0)).abs() <= 0.2, "limit at mid-x");
    let (ymin, ymax) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &v| {
        (a.0.min(v), a.1.max(v))
    });
    assert!((ymin - fy).abs() <= 0.2 && (ymax - (fy + fh)).abs() <= 0.2);
    // The safe side (z < 2.5) is the left half: hatch lies left of the limit.
    for (k, v) in path_numbers(&svg, "class=\"safe\"").iter().enumerate() {
        if k % 2 == 0 {
            assert!(
                *v <= xs[0] + 0.1,
                "hatch at x = {v} right of limit {}",
                xs[0]
            );
        }
    }
}

#[test]
fn contour_plot_levels_and_decreasing_grid() {
    let mut c = sample_contour();
    c.levels = Some(vec![0.5, 1.0, 1.5, 2.0, 2.5]);
    c.x.reverse();
    c.z.iter_mut().for_each(|r| r.reverse());
    let svg = c.to_svg(640.0, 420.0).unwrap();
    check_well_formed(&svg);
    assert!(svg.contains("class=\"limit\""));
}

#[test]
fn contour_plot_errors() {
    let good = sample_contour();
    let mut c = good.clone();
    c.z.pop();
    assert!(matches!(
        c.to_svg(600.0, 400.0),
        Err(PlotError::LengthMismatch { .. })
    ));
    let mut c = good.clone();
    c.z[2].pop();
    assert!(matches!(
        c.to_svg(600.0, 400.0),
        Err(PlotError::LengthMismatch { .. })
    ));
    let mut c = good.clone();
    c.x.swap(0, 1);
    assert!(matches!(
        c.to_svg(600.0, 400.0),
        Err(PlotError::NotMonotonic(_))
    ));
    let mut c = good.clone();
    c.y[0] = f64::NAN;
    assert!(matches!(
        c.to_svg(600.0, 400.0),
        Err(PlotError::NonFinite(_))
    ));
    let mut c = good.clone();
    c.z.iter_mut().for_each(|r| r.fill(f64::NAN));
    assert!(matches!(c.to_svg(600.0, 400.0), Err(PlotError::Empty(_))));
    let mut c = good.clone();
    c.z[0][0] = f64::INFINITY;
    assert!(matches!(
        c.to_svg(600.0, 400.0),
        Err(PlotError::NonFinite(_))
    ));
    let mut c = good.clone();
    c.levels = Some(vec![1.0, f64::NAN]);
    assert!(matches!(
        c.to_svg(600.0, 400.0),
        Err(PlotError::NonFinite(_))
    ));
    let mut c = good.clone();
    c.levels = Some(vec![]);
    assert!(matches!(c.to_svg(600.0, 400.0), Err(PlotError::Empty(_))));
    let mut c = good.clone();
    c.limit = Some(f64::NAN);
    assert!(matches!(
        c.to_svg(600.0, 400.0),
        Err(PlotError::NonFinite(_))
    ));
    let c = ContourPlot::new(vec![1.0], vec![1.0], vec![vec![1.0]]);
    assert!(matches!(c.to_svg(600.0, 400.0), Err(PlotError::Empty(_))));
    assert!(matches!(
        good.to_svg(600.0, f64::NAN),
        Err(PlotError::InvalidSize(_))
    ));
    assert!(matches!(
        good.to_svg(60.0, 60.0),
        Err(PlotError::InvalidSize(_))
    ));
    // constant field, limit everywhere above: still renders
    let c = ContourPlot {
        limit: Some(10.0),
        ..ContourPlot::new(vec![0.0, 1.0], vec![0.0, 1.0], vec![vec![2.0; 2]; 2])
    };
    check_well_formed(&c.to_svg(400.0, 300.0).unwrap());
}

#[test]
fn error_display() {
    let e = PlotError::LengthMismatch {
        what: "x".into(),
        expected: 2,
        found: 1,
    };
    assert_eq!(e.to_string(), "length mismatch in x: expected 2, found 1");
    assert!(PlotError::Empty("s".into()).to_string().contains("s"));
}

#[test]
fn escaping_and_pixels() {
    assert_eq!(esc("a&b<c>\"d'\u{1}"), "a&amp;b&lt;c&gt;&quot;d&apos;");
    assert_eq!(P(1.25).to_string(), "1.3");
    assert_eq!(P(-0.04).to_string(), "0");
    assert_eq!(P(-2.0).to_string(), "-2");
    assert_eq!(P(f64::NAN).to_string(), "0");
    assert_eq!(viridis(0.0), "#440154");
    assert_eq!(viridis(1.0), "#fde725");
}
