//! The report's sources table and the paper's Tables 3–5 beside vbcv's
//! numbers.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{
    Inputs, PAPER_TABLE3, PAPER_TABLE4, PAPER_TABLE5, PAPER_TABLE5_STATIC, SweepResults, Table3Row,
    heading, mm, rel, s3, static_at, support_name, table_head, table3_csv,
};
use crate::error::{Result, VbcvError};
use crate::io::table::write_csv;

/// `table3.csv`: Table 3 at full precision; returns its path.
pub(super) fn write_table3_csv(out: &Path, t3: &[Table3Row]) -> Result<PathBuf> {
    let p = out.join("table3.csv");
    write_csv(&p, &table3_csv(t3)?).map_err(|e| VbcvError::from_write(&p, e))?;
    Ok(p)
}

/// "Sources": folder, grid, counts, seed and hash of each paper sweep.
pub(super) fn sources_section(w: &mut String, inp: &Inputs<'_>) {
    heading(w, 0);
    table_head(
        w,
        &[
            "folder",
            "grid",
            "cells",
            "samples",
            "failed",
            "seed",
            "results_hash",
        ],
    );
    for r in [&inp.val, &inp.wind, &inp.seis] {
        let m = &r.manifest;
        md!(
            w,
            "| `{}` | `{}` | {} | {} | {} | {} | `{}` |",
            rel(inp.root, &r.dir),
            m["grid_file"].as_str().unwrap_or("?"),
            m["cells"],
            m["samples_in_file"],
            m["samples_failed"],
            m["seed"],
            m["results_hash"].as_str().unwrap_or("?")
        );
    }
    md!(w);
}

/// Paper simulation over vbcv mean, summed over the six Table 3 rows of
/// an indicator.
fn simulation_over_vbcv(t3: &[Table3Row], ind: &str) -> f64 {
    let rows: Vec<&Table3Row> = t3.iter().filter(|r| r.indicator == ind).collect();
    let a: f64 = rows.iter().map(|r| r.paper_simulation).sum::<f64>();
    let b: f64 = rows.iter().map(|r| r.vbcv_mean).sum::<f64>();
    a / b
}

/// Table 3: self-excitation, model test and simulation against vbcv.
pub(super) fn table3_section(w: &mut String, t3: &[Table3Row]) {
    heading(w, 1);
    md!(
        w,
        "Paper Table 3: maximum accelerations under self-excitation (track irregularity and \
         hunting), one vehicle, at 4, 6 and 8 m/s on rigid and flexible (LRB) supports. vbcv: \
         grid `paper_validation` (single running, no wind, no earthquake), {} samples per cell; \
         mean / p95 over the samples (full precision in `table3.csv`).\n",
        t3.first().map(|r| r.n_ok).unwrap_or(0)
    );
    for (title, inds) in [
        (
            "Bridge (mid-span)",
            ["bridge_vert_acc_mps2", "bridge_lat_acc_mps2"],
        ),
        (
            "Vehicle (car body)",
            ["vehicle_vert_acc_mps2", "vehicle_lat_acc_mps2"],
        ),
    ] {
        md!(w, "**{title}**\n");
        table_head(
            w,
            &[
                "v",
                "support",
                "vertical: test",
                "simulation",
                "vbcv mean",
                "vbcv p95",
                "lateral: test",
                "simulation",
                "vbcv mean",
                "vbcv p95",
            ],
        );
        for (speed, support, _) in PAPER_TABLE3 {
            let mut line = format!("| {speed} | {} |", support_name(support));
            for ind in inds {
                let r = t3
                    .iter()
                    .find(|r| r.speed_mps == speed && r.support == support && r.indicator == ind)
                    .expect("row exists");
                let _ = write!(
                    line,
                    " {} | {} | {} | {} |",
                    s3(r.paper_test),
                    s3(r.paper_simulation),
                    s3(r.vbcv_mean),
                    s3(r.vbcv_p95)
                );
            }
            md!(w, "{line}");
        }
        md!(w);
    }
    md!(
        w,
        "Paper simulation / vbcv mean, averaged over the six rows: bridge vertical {}×, bridge \
         lateral {}×, vehicle vertical {}×, vehicle lateral {}×.\n",
        s3(simulation_over_vbcv(t3, "bridge_vert_acc_mps2")),
        s3(simulation_over_vbcv(t3, "bridge_lat_acc_mps2")),
        s3(simulation_over_vbcv(t3, "vehicle_vert_acc_mps2")),
        s3(simulation_over_vbcv(t3, "vehicle_lat_acc_mps2")),
    );
}

/// The largest `<ind>_<stat>` over the wind grid's speeds at mean wind
/// `u` on `support`.
fn max_over_speeds(
    wind: &SweepResults,
    u: f64,
    support: &str,
    ind: &str,
    stat: &str,
) -> Result<f64> {
    let mut m = f64::NEG_INFINITY;
    for v in wind.axis("speed_mps")? {
        m = m.max(wind.stat(wind.wind_cell(v, u, support)?, ind, stat)?);
    }
    Ok(m)
}

/// The paragraph above Table 4: how vbcv's columns are computed, or that
/// the static solve failed.
fn table4_intro(w: &mut String, inp: &Inputs<'_>) {
    match &inp.statics {
        Ok(_) => md!(
            w,
            "Paper Table 4 (rigid, double running). vbcv static y_s, z_s: solved at report time \
             from the library on the bridge of `{}` (rigid): the two default vehicles parked with \
             their centres at mid-span (one per line, axle loads) plus the mean wind Ū(10) on the \
             truss (drag and lift per length at the deck height) and on the parked vehicles \
             (side force, lift and roll moment at yaw 90°), fluctuations zero; largest |value| over \
             the two lines' mid-span nodes. vbcv |μ_s|, |Δ|: the largest over the tested speeds \
             (4–20 m/s) of the cell mean (and of the cell p95) of the per-run maximum wheel–rail \
             relative displacement, grid `paper_wind`, rigid, double running. The dynamic maximum \
             deflections (largest cell mean over speeds) are added for reference.\n",
            rel(inp.root, &Inputs::wind_grid(inp.root, &inp.wind))
        ),
        Err(e) => md!(
            w,
            "**The static columns are missing**: the static solve failed ({e}). Only vbcv's \
             dynamic maxima are shown.\n"
        ),
    }
}

/// Table 4: static deflection and wheel–rail displacement under mean wind.
pub(super) fn table4_section(w: &mut String, inp: &Inputs<'_>) -> Result<()> {
    heading(w, 2);
    table4_intro(w, inp);
    table_head(
        w,
        &[
            "Ū",
            "y_s paper",
            "y_s vbcv",
            "z_s paper",
            "z_s vbcv",
            "\\|μ_s\\| paper",
            "\\|μ_s\\| vbcv mean (p95)",
            "\\|Δ\\| paper",
            "\\|Δ\\| vbcv mean (p95)",
            "vbcv dyn. vert. defl.",
            "vbcv dyn. lat. defl.",
        ],
    );
    let wind = &inp.wind;
    let top = |u: f64, ind: &str, stat: &str| max_over_speeds(wind, u, "rigid", ind, stat);
    for (u, ys, zs, mu, de) in PAPER_TABLE4 {
        let s = static_at(&inp.statics, u, "rigid");
        md!(
            w,
            "| {u} | {} | {} | {} | {} | {} | {} ({}) | {} | {} ({}) | {} | {} |",
            s3(ys),
            s.map(|x| mm(x.0)).unwrap_or_else(|| "missing".into()),
            s3(zs),
            s.map(|x| mm(x.1)).unwrap_or_else(|| "missing".into()),
            s3(mu),
            mm(top(u, "wheel_rail_vert_rel_disp_m", "mean")?),
            mm(top(u, "wheel_rail_vert_rel_disp_m", "p95")?),
            s3(de),
            mm(top(u, "wheel_rail_lat_rel_disp_m", "mean")?),
            mm(top(u, "wheel_rail_lat_rel_disp_m", "p95")?),
            mm(top(u, "bridge_vert_deflection_m", "mean")?),
            mm(top(u, "bridge_lat_deflection_m", "mean")?)
        );
    }
    md!(w);
    if let (Some(a), Some(b)) = (
        static_at(&inp.statics, 20.0, "rigid"),
        static_at(&inp.statics, 60.0, "rigid"),
    ) {
        md!(
            w,
            "From 20 to 60 m/s the paper's y_s grows by {} % and z_s by {}×; vbcv's y_s by {} % and \
             z_s by {}×. Both wheel–rail columns in vbcv are dynamic maxima, as in the paper (§5.2 \
             \"Vertical and lateral relative displacement maximum can be referred in Table 4\").\n",
            s3(100.0 * (11.1 / 10.1 - 1.0)),
            s3(9.78 / 4.14),
            s3(100.0 * (b.0 / a.0 - 1.0)),
            s3(b.1 / a.1),
        );
    }
    Ok(())
}

/// The two static-deflection rows of Table 5 (Ū = 60 m/s).
fn table5_static_rows(w: &mut String, inp: &Inputs<'_>) -> Result<()> {
    let (sr, sl) = (
        static_at(&inp.statics, 60.0, "rigid"),
        static_at(&inp.statics, 60.0, "lrb"),
    );
    let f = |x: Option<(f64, f64)>, k: usize| {
        x.map(|v| mm(if k == 0 { v.0 } else { v.1 }))
            .unwrap_or_else(|| "missing".into())
    };
    md!(
        w,
        "| Vertical static deflection / mm (Ū = 60) | {} | {} | {} | {} | 36 | {} |",
        s3(PAPER_TABLE5_STATIC[0]),
        s3(PAPER_TABLE5_STATIC[1]),
        f(sr, 0),
        f(sl, 0),
        mm(inp.wind.limit("bridge_vert_deflection_m")?)
    );
    md!(
        w,
        "| Lateral static deflection / mm (Ū = 60) | {} | {} | {} | {} | 18 | {} |",
        s3(PAPER_TABLE5_STATIC[2]),
        s3(PAPER_TABLE5_STATIC[3]),
        f(sr, 1),
        f(sl, 1),
        mm(inp.wind.limit("bridge_lat_deflection_m")?)
    );
    Ok(())
}

/// Table 5: the largest responses, rigid against LRB.
pub(super) fn table5_section(w: &mut String, inp: &Inputs<'_>) -> Result<()> {
    heading(w, 3);
    md!(
        w,
        "Paper Table 5: the largest responses for Ū ≤ 60 m/s and v ≤ 20 m/s, rigid against LRB \
         (§5.3). vbcv: the largest cell mean (and cell p95) over all speeds and winds of grid \
         `paper_wind` (double running), with the cell where the mean peaks; static deflections \
         at Ū = 60 m/s solved as for Table 4. Limits as used by vbcv (manifest).\n"
    );
    table_head(
        w,
        &[
            "response",
            "paper rigid",
            "paper LRB",
            "vbcv rigid mean (p95)",
            "vbcv LRB mean (p95)",
            "paper limit",
            "vbcv limit",
        ],
    );
    table5_static_rows(w, inp)?;
    let wind = &inp.wind;
    let at = |row: usize| -> Result<String> {
        Ok(format!(
            "v {} Ū {}",
            wind.f64s(&wind.cells, "speed_mps")?[row],
            wind.f64s(&wind.cells, "wind_mps")?[row]
        ))
    };
    let mut t5 = Vec::new();
    for (label, ind, pr, pl, lim) in PAPER_TABLE5 {
        let scale = if ind.ends_with("_m") { 1e3 } else { 1.0 };
        let (rm, rrow) = wind.peak("rigid", ind, "mean")?;
        let (rp, _) = wind.peak("rigid", ind, "p95")?;
        let (lm, lrow) = wind.peak("lrb", ind, "mean")?;
        let (lp, _) = wind.peak("lrb", ind, "p95")?;
        t5.push((ind, pr, pl, rm, lm));
        md!(
            w,
            "| {label} | {} | {} | {} ({}) at {} | {} ({}) at {} | {} | {} |",
            s3(pr),
            s3(pl),
            s3(rm * scale),
            s3(rp * scale),
            at(rrow)?,
            s3(lm * scale),
            s3(lp * scale),
            at(lrow)?,
            s3(lim),
            s3(wind.limit(ind)? * scale)
        );
    }
    md!(w);
    md!(
        w,
        "LRB / rigid, paper against vbcv (means): {}.\n",
        t5.iter()
            .map(|(ind, pr, pl, rm, lm)| format!("{ind} {} vs {}", s3(pl / pr), s3(lm / rm)))
            .collect::<Vec<_>>()
            .join("; ")
    );
    Ok(())
}
