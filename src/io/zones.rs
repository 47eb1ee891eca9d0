//! Safety-zone maps drawn as SVG (paper Figs. 11–14): the io side of
//! [`crate::aggregate::safety_zone_maps`], which returns the maps as data
//! (docs/DESIGN.md §7, §9).

use std::fmt::Write as _;

use crate::aggregate::{AggregateError, SafetyZoneMap, safety_zone_maps};
use crate::io::svg::ContourPlot;
use crate::table::Table;

/// Width (px) of the safety-zone SVGs.
const PLOT_WIDTH: f64 = 720.0;
/// Height (px) of the safety-zone SVGs.
const PLOT_HEIGHT: f64 = 520.0;

/// The safety-zone maps of `cells` drawn as SVG: `(file_stem, svg)` pairs in
/// group order. Arguments, stems, titles and errors are those of
/// [`safety_zone_maps`]; each map is drawn by [`safety_zone_svg`].
pub fn safety_zone_plots(
    cells: &Table,
    statistic: &str,
    y_axis: &str,
    limit: f64,
    title: &str,
) -> Result<Vec<(String, String)>, AggregateError> {
    Ok(safety_zone_maps(cells, statistic, y_axis, limit, title)?
        .iter()
        .map(|m| (m.stem.clone(), safety_zone_svg(m)))
        .collect())
}

/// One safety-zone map as SVG: filled contours of `z` over speed × y, the
/// limit as a thick contour with the safe side `z < limit` shaded, the grid
/// points marked and NaN cells grey ("no data"). A map that cannot be drawn
/// (every cell of the slice failed, fewer than two speeds or y values) is an
/// SVG holding the title and a note saying why: a plot never fails a sweep.
pub fn safety_zone_svg(map: &SafetyZoneMap) -> String {
    if !map.has_data() {
        return note_svg(
            &map.title,
            "no data: every cell of this slice failed (diverged or errored), \
             so there is no statistic to draw; see samples.parquet (status, reason)",
        );
    }
    let mut plot = ContourPlot::new(map.xs.clone(), map.ys.clone(), map.z.clone());
    plot.title = map.title.clone();
    plot.x_label = map.x_label.clone();
    plot.y_label = map.y_label.clone();
    plot.colorbar_label = map.colorbar_label.clone();
    plot.limit = Some(map.limit);
    plot.limit_label = map.limit_label.clone();
    plot.show_points = true;
    match plot.to_svg(PLOT_WIDTH, PLOT_HEIGHT) {
        Ok(svg) => svg,
        Err(e) => note_svg(&plot.title, &format!("the plot could not be drawn: {e}")),
    }
}

/// A plot-sized SVG holding only a title and a note, in place of a plot
/// that cannot be drawn.
fn note_svg(title: &str, note: &str) -> String {
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
            .replace('"', "&quot;")
    };
    // Wrap the note at about 80 characters.
    let mut lines: Vec<String> = vec![String::new()];
    for word in note.split_whitespace() {
        let last = lines.last_mut().expect("one line");
        if !last.is_empty() && last.len() + word.len() > 80 {
            lines.push(word.to_string());
        } else {
            if !last.is_empty() {
                last.push(' ');
            }
            last.push_str(word);
        }
    }
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{PLOT_WIDTH}\" height=\"{PLOT_HEIGHT}\" viewBox=\"0 0 {PLOT_WIDTH} {PLOT_HEIGHT}\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"30\" font-family=\"sans-serif\" font-size=\"15\" text-anchor=\"middle\">{}</text>\n",
        PLOT_WIDTH / 2.0,
        esc(title)
    );
    for (i, l) in lines.iter().enumerate() {
        let _ = writeln!(
            svg,
            "<text x=\"40\" y=\"{}\" font-family=\"sans-serif\" font-size=\"13\" fill=\"#555\">{}</text>",
            PLOT_HEIGHT / 2.0 + 18.0 * i as f64,
            esc(l)
        );
    }
    svg.push_str("</svg>\n");
    svg
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 × 2 map crossing the limit 1.4 between 12 and 16 m/s, with one
    /// grid point missing.
    fn map() -> SafetyZoneMap {
        SafetyZoneMap {
            stem: "zone_x_wind_rigid_double".into(),
            title: "Fig. 11 — rigid supports, double running".into(),
            xs: vec![4.0, 8.0, 12.0, 16.0],
            ys: vec![0.0, 10.0],
            z: vec![vec![0.6, 0.9, 1.3, 1.6], vec![f64::NAN, 1.0, 1.2, 1.8]],
            x_label: "vehicle speed v (m/s)".into(),
            y_label: "mean wind Ū(10) (m/s)".into(),
            colorbar_label: "bridge lateral acceleration, p95 (m/s²)".into(),
            limit: 1.4,
            limit_label: "limit 1.4 m/s²".into(),
        }
    }

    #[test]
    fn a_map_is_drawn_with_its_limit_and_hole() {
        let svg = safety_zone_svg(&map());
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<svg").count(), 1);
        for text in [
            "limit 1.4 m/s²",
            "safe zone",
            "vehicle speed v (m/s)",
            "Fig. 11",
            "no data",
        ] {
            assert!(svg.contains(text), "{text}");
        }
        assert!(svg.contains(r#"class="limit""#));
        assert!(svg.contains(r#"class="missing""#));
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        // Without the hole: no grey cell, no "no data" legend.
        let mut full = map();
        full.z[1][0] = 0.8;
        let svg = safety_zone_svg(&full);
        assert!(!svg.contains("no data") && !svg.contains(r#"class="missing""#));
    }

    #[test]
    fn maps_that_cannot_be_drawn_are_notes() {
        // Every value NaN: a "no data" note.
        let mut failed = map();
        failed.z.iter_mut().flatten().for_each(|v| *v = f64::NAN);
        let svg = safety_zone_svg(&failed);
        assert!(svg.contains("every cell of this slice failed"));
        assert!(svg.contains("Fig. 11"));
        // One y value only: the contour plot refuses, the note says so.
        let mut flat = map();
        flat.ys.truncate(1);
        flat.z.truncate(1);
        let svg = safety_zone_svg(&flat);
        assert!(svg.contains("could not be drawn"), "{svg}");
    }
}
