//! Figs. 11–14: the safety-zone SVGs and, beside each, the wind or PGA at
//! which the p95 reaches its limit.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::{
    Inputs, PAPER_PGA_THRESHOLDS, SweepResults, crossing, heading, num, out_err, s3, support_name,
};
use crate::error::{Result, VbcvError};
use crate::io::table::write_atomic;
use crate::io::zones::safety_zone_plots;

/// Per speed (m/s), the wind (m/s) or PGA (g) at which a p95 first
/// reaches its limit, None when it never does.
pub(super) type Thresholds = Vec<(f64, Option<f64>)>;

/// Per support: the PGA thresholds of the bridge and of the vehicle
/// lateral acceleration (Figs. 13–14), for the §6 findings.
pub(super) type PgaThresholds = Vec<(&'static str, Thresholds, Thresholds)>;

/// Section "Figs. 11–14": writes the zone SVGs into `out` (their paths
/// appended to `files`) and embeds them; returns the PGA thresholds.
pub(super) fn zones_section(
    w: &mut String,
    inp: &Inputs<'_>,
    out: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<PgaThresholds> {
    heading(w, 4);
    md!(
        w,
        "Contours of the cell p95 over speed × mean wind (Figs. 11–12, grid `paper_wind`) or \
         speed × PGA (Figs. 13–14, grid `paper_seismic`, 20 m/s wind); the limit contour is drawn \
         and the safe side hatched. Regenerated from `cells.parquet` with \
         `io::zones::safety_zone_plots`. Thresholds below are where the p95 first reaches the \
         limit, interpolated linearly along the wind or PGA axis.\n"
    );
    let svgs = write_zone_svgs(inp, out, files)?;
    wind_figures(w, &inp.wind, &svgs)?;
    seismic_figures(w, inp, &svgs)
}

/// The zone SVGs of the bridge and vehicle lateral accelerations over both
/// grids; returns the stems written.
fn write_zone_svgs(
    inp: &Inputs<'_>,
    out: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<BTreeSet<String>> {
    let mut svgs = BTreeSet::new();
    for (r, y) in [(&inp.wind, "wind_mps"), (&inp.seis, "pga_g")] {
        for ind in ["bridge_lat_acc_mps2", "vehicle_lat_acc_mps2"] {
            let lim = r.limit(ind)?;
            let title = format!(
                "{ind} (p95) over speed × {}",
                if y == "wind_mps" { "mean wind" } else { "PGA" }
            );
            for (stem, svg) in safety_zone_plots(&r.cells, &format!("{ind}_p95"), y, lim, &title)
                .map_err(|e| out_err(format!("zone plot: {e}")))?
            {
                let p = out.join(format!("{stem}.svg"));
                write_atomic(&p, svg.as_bytes()).map_err(|e| VbcvError::from_write(&p, e))?;
                files.push(p);
                svgs.insert(stem);
            }
        }
    }
    Ok(svgs)
}

/// The Markdown image of `stem`.svg, or a note that it was not produced.
fn embed(w: &mut String, svgs: &BTreeSet<String>, stem: &str, alt: &str) {
    if svgs.contains(stem) {
        md!(w, "![{alt}]({stem}.svg)\n");
    } else {
        md!(w, "*(plot {stem}.svg not produced)*\n");
    }
}

/// "v: x, …" of thresholds, "> `above`" where the limit is never reached.
fn thr_text(t: &[(f64, Option<f64>)], above: &str) -> String {
    t.iter()
        .map(|(v, x)| {
            format!(
                "{}: {}",
                num(*v),
                x.map(s3).unwrap_or_else(|| format!("> {above}"))
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The peak cell p95 of an acceleration and the cell where it is reached.
fn maxp95(r: &SweepResults, s: &str, ind: &str) -> Result<String> {
    let (m, row) = r.peak(s, ind, "p95")?;
    let y = if r.cells.column("pga_g").is_some()
        && r.f64s(&r.cells, "pga_g")?.iter().any(|x| *x > 0.0)
    {
        format!("PGA {} g", num(r.f64s(&r.cells, "pga_g")?[row]))
    } else {
        format!("Ū {} m/s", num(r.f64s(&r.cells, "wind_mps")?[row]))
    };
    Ok(format!(
        "{} m/s² (v {} m/s, {y})",
        s3(m),
        num(r.f64s(&r.cells, "speed_mps")?[row])
    ))
}

/// Per speed, the mean wind at which the p95 of `ind` reaches its limit.
fn wind_thresholds(wind: &SweepResults, s: &str, ind: &str) -> Result<Thresholds> {
    let lim = wind.limit(ind)?;
    let mut out = Vec::new();
    for v in wind.axis("speed_mps")? {
        let mut pts = Vec::new();
        for u in wind.axis("wind_mps")? {
            pts.push((u, wind.stat(wind.wind_cell(v, u, s)?, ind, "p95")?));
        }
        out.push((v, crossing(&pts, lim)));
    }
    Ok(out)
}

/// Per speed of the seismic grid, the PGA at which the p95 of `ind`
/// reaches its limit; PGA 0 is the wind grid's Ū = 20 m/s cell.
fn pga_thresholds(inp: &Inputs<'_>, s: &str, ind: &str) -> Result<Thresholds> {
    let (wind, seis) = (&inp.wind, &inp.seis);
    let lim = seis.limit(ind)?;
    let mut out = Vec::new();
    for v in seis.axis("speed_mps")? {
        let mut pts = Vec::new();
        if let Ok(r) = wind.wind_cell(v, 20.0, s) {
            pts.push((0.0, wind.stat(r, ind, "p95")?));
        }
        for a in seis.axis("pga_g")? {
            pts.push((a, seis.stat(seis.seismic_cell(v, a, s)?, ind, "p95")?));
        }
        out.push((v, crossing(&pts, lim)));
    }
    Ok(out)
}

/// Figs. 11–12: bridge and vehicle lateral acceleration under wind.
fn wind_figures(w: &mut String, wind: &SweepResults, svgs: &BTreeSet<String>) -> Result<()> {
    md!(w, "### Fig. 11 — bridge lateral acceleration, wind\n");
    for s in ["rigid", "lrb"] {
        embed(
            w,
            svgs,
            &format!("zone_bridge_lat_acc_mps2_p95_wind_{s}_double"),
            &format!(
                "Fig. 11 analogue, {}: bridge lateral acceleration p95",
                support_name(s)
            ),
        );
        md!(
            w,
            "{}: vbcv's bridge lateral acceleration p95 peaks at {}; the wind at which it reaches \
             1.4 m/s², by speed: {}. Paper Fig. 11 (rigid): rises with speed and wind, peak 1.61 \
             m/s² (Table 5; LRB 1.35) at 20 m/s and 60 m/s, beyond 1.4 m/s² only for Ū > 45 m/s at \
             v > 20 m/s or Ū > 55 m/s at v > 18 m/s.\n",
            support_name(s),
            maxp95(wind, s, "bridge_lat_acc_mps2")?,
            thr_text(&wind_thresholds(wind, s, "bridge_lat_acc_mps2")?, "60")
        );
    }
    md!(w, "### Fig. 12 — vehicle lateral acceleration, wind\n");
    for s in ["rigid", "lrb"] {
        embed(
            w,
            svgs,
            &format!("zone_vehicle_lat_acc_mps2_p95_wind_{s}_double"),
            &format!(
                "Fig. 12 analogue, {}: vehicle lateral acceleration p95",
                support_name(s)
            ),
        );
        md!(
            w,
            "{}: vbcv's vehicle lateral acceleration p95 peaks at {}; the wind at which it \
             reaches 0.5 g, by speed: {}. Paper Fig. 12 (rigid): peak 9.68 m/s² (LRB 4.64) at 20 m/s \
             and 60 m/s, beyond 0.5 g for Ū > 50 m/s at v > 18 m/s or Ū > 55 m/s at v > 14 m/s.\n",
            support_name(s),
            maxp95(wind, s, "vehicle_lat_acc_mps2")?,
            thr_text(&wind_thresholds(wind, s, "vehicle_lat_acc_mps2")?, "60")
        );
    }
    Ok(())
}

/// Figs. 13–14: lateral accelerations under El Centro + 20 m/s wind, per
/// support; returns their PGA thresholds.
fn seismic_figures(
    w: &mut String,
    inp: &Inputs<'_>,
    svgs: &BTreeSet<String>,
) -> Result<PgaThresholds> {
    let mut out = Vec::new();
    for (fig, s) in [("13", "rigid"), ("14", "lrb")] {
        md!(
            w,
            "### Fig. {fig} — lateral accelerations under El Centro + 20 m/s wind, {}\n",
            support_name(s)
        );
        for ind in ["bridge_lat_acc_mps2", "vehicle_lat_acc_mps2"] {
            embed(
                w,
                svgs,
                &format!("zone_{ind}_p95_pga_{s}_double"),
                &format!("Fig. {fig} analogue, {}: {ind} p95", support_name(s)),
            );
        }
        let tb = pga_thresholds(inp, s, "bridge_lat_acc_mps2")?;
        let tv = pga_thresholds(inp, s, "vehicle_lat_acc_mps2")?;
        let paper: Vec<String> = PAPER_PGA_THRESHOLDS
            .iter()
            .map(|(v, r, l)| format!("{v}: {}", if s == "rigid" { r } else { l }))
            .collect();
        md!(
            w,
            "{}: PGA (g) at which the p95 reaches the limit, by speed (PGA 0 = the wind grid's \
             Ū = 20 m/s cell): bridge lateral acceleration {}; vehicle lateral acceleration {}. \
             Paper §5.4 (bridge lateral acceleration): {}. Peak p95: bridge {}, vehicle {}.\n",
            support_name(s),
            thr_text(&tb, "0.35"),
            thr_text(&tv, "0.35"),
            paper.join(", "),
            maxp95(&inp.seis, s, "bridge_lat_acc_mps2")?,
            maxp95(&inp.seis, s, "vehicle_lat_acc_mps2")?,
        );
        out.push((s, tb, tv));
    }
    Ok(out)
}
