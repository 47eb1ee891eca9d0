//! The report's comparison of the paper's single record with ground-motion
//! variability: `paper_seismic` runs every sample on El Centro 1940 (as the
//! paper did), `grids/synthetic_seismic.toml` is the same grid with a new
//! Clough–Penzien motion per sample, scaled to the cell's PGA
//! (docs/DESIGN.md §4.4). Every figure is read from the two sweep folders at
//! generation time.

use std::path::Path;

use super::{SweepResults, load_results, num, opt_speed, s3, speed_limit};
use crate::error::Result;
use crate::io::table::ColumnData;

/// The two indicators of the paper's seismic zones (Figs. 13–14).
const ZONE_INDICATORS: [&str; 2] = ["bridge_lat_acc_mps2", "vehicle_lat_acc_mps2"];

/// The point verdicts (`safe`) of the cells.
fn safe_col(r: &SweepResults) -> Result<Vec<bool>> {
    match r.cells.column("safe") {
        Some(ColumnData::Bool(b)) => Ok(b.clone()),
        _ => Err(super::out_err(format!(
            "{}: column safe missing",
            r.dir.display()
        ))),
    }
}

/// (safe, unsafe, undecided) counts of the confidence verdicts and the
/// point-safe count, over the cells of one support.
fn verdict_counts(r: &SweepResults, support: &str) -> Result<(usize, [usize; 3], usize)> {
    let sup = r.strs(&r.cells, "support")?;
    let verdict = r.strs(&r.cells, "verdict")?;
    let safe = safe_col(r)?;
    let rows: Vec<usize> = (0..sup.len()).filter(|&i| sup[i] == support).collect();
    let mut v = [0; 3];
    for &i in &rows {
        match verdict[i].as_str() {
            "safe" => v[0] += 1,
            "unsafe" => v[1] += 1,
            _ => v[2] += 1,
        }
    }
    let point = rows.iter().filter(|&&i| safe[i]).count();
    Ok((rows.len(), v, point))
}

/// Speed limits at one (support, PGA): by every indicator (point verdict)
/// and by the two lateral accelerations only (p95 below the limit).
fn limits(r: &SweepResults, support: &str, pga: f64) -> Result<(Option<f64>, Option<f64>)> {
    let rows = r.rows(&r.cells, &[("pga_g", pga)], &[("support", support)])?;
    let speed = r.f64s(&r.cells, "speed_mps")?;
    let safe = safe_col(r)?;
    let mut all = Vec::new();
    let mut acc = Vec::new();
    for i in rows {
        all.push((speed[i], safe[i]));
        let mut ok = true;
        for ind in ZONE_INDICATORS {
            ok &= r.stat(i, ind, "p95")? < r.limit(ind)?;
        }
        acc.push((speed[i], ok));
    }
    Ok((speed_limit(all), speed_limit(acc)))
}

/// Median over the cells of one support of the coefficient of variation
/// (std / mean over the samples) of an indicator.
fn median_cov(r: &SweepResults, support: &str, ind: &str) -> Result<f64> {
    let sup = r.strs(&r.cells, "support")?;
    let mut v: Vec<f64> = Vec::new();
    for i in (0..sup.len()).filter(|&i| sup[i] == support) {
        let c = r.stat(i, ind, "std")? / r.stat(i, ind, "mean")?;
        if c.is_finite() {
            v.push(c);
        }
    }
    if v.is_empty() {
        return Ok(f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    Ok(crate::aggregate::percentile(&v, 0.5))
}

/// Largest cell p95 of an indicator over the speeds at one (support, PGA).
fn peak_p95(r: &SweepResults, support: &str, pga: f64, ind: &str) -> Result<f64> {
    let rows = r.rows(&r.cells, &[("pga_g", pga)], &[("support", support)])?;
    let mut m = f64::NAN;
    for i in rows {
        m = m.max(r.stat(i, ind, "p95")?);
    }
    Ok(m)
}

/// The section "Ground-motion variability" into `w`; a note when
/// `results/synthetic_seismic` is not there.
pub(super) fn ground_motion_section(w: &mut String, root: &Path) -> Result<()> {
    let res = root.join("results");
    let (e, s) = (res.join("paper_seismic"), res.join("synthetic_seismic"));
    if !e.join("cells.parquet").exists() || !s.join("cells.parquet").exists() {
        md!(
            w,
            "The comparison needs `results/paper_seismic` and `results/synthetic_seismic` \
             (`vbcv sweep grids/synthetic_seismic.toml --out results/synthetic_seismic`); one is \
             not there.\n"
        );
        return Ok(());
    }
    let (elc, syn) = (load_results(&e)?, load_results(&s)?);
    let records = match syn.samples.column("record") {
        Some(ColumnData::Str(v)) => v.iter().filter(|r| r.as_str() == "synthetic").count(),
        _ => 0,
    };
    md!(
        w,
        "The paper runs every seismic case on one record, El Centro 1940, so its zones carry no \
         record-to-record variability. `grids/synthetic_seismic.toml` is `paper_seismic` with a \
         new synthetic motion per Monte Carlo sample ({records} of {} samples `synthetic` in \
         `samples.parquet`): Clough–Penzien filtered noise (ω_g = 5π rad/s, ζ_g = 0.6) times a \
         Jennings envelope, with new random phases per sample, scaled so that each sample's peak \
         is the cell's PGA exactly and placed with its strongest shaking on the span, as El Centro \
         is (docs/DESIGN.md §4.4). Same seed, speeds, PGAs, supports and 20 m/s wind. Verdicts at \
         {} samples per cell: point verdict (p95 below every limit) and the confidence verdict \
         (§7).\n",
        syn.samples.rows(),
        syn.manifest["samples_per_cell"]
    );
    md!(
        w,
        "| motion | support | cells | point-safe | decided safe / unsafe / undecided | median CoV \
         bridge lat. acc. | median CoV vehicle lat. acc. |\n|---|---|---|---|---|---|---|"
    );
    for (name, r) in [("El Centro", &elc), ("synthetic", &syn)] {
        for sup in ["rigid", "lrb"] {
            let (n, v, point) = verdict_counts(r, sup)?;
            md!(
                w,
                "| {name} | {} | {n} | {point} | {} / {} / {} | {} | {} |",
                super::support_name(sup),
                v[0],
                v[1],
                v[2],
                s3(median_cov(r, sup, ZONE_INDICATORS[0])?),
                s3(median_cov(r, sup, ZONE_INDICATORS[1])?),
            );
        }
    }
    md!(
        w,
        "\nPer PGA: the largest cell p95 of the bridge lateral acceleration over the speeds, and \
         the speed limits (highest tested speed up to which every cell is safe, m/s; \"all\" by \
         every indicator, \"acc.\" by the two lateral accelerations of Figs. 13–14; \"none\" = \
         even 4 m/s is unsafe).\n"
    );
    md!(
        w,
        "| PGA | support | bridge lat. acc. p95 El Centro | synthetic | limit all El Centro | \
         synthetic | limit acc. El Centro | synthetic |\n|---|---|---|---|---|---|---|---|"
    );
    let mut moved = [0usize; 3]; // lower, equal, higher (acc. limits)
    let mut lrb_ratio = [0.0f64; 2]; // Σ LRB/rigid bridge lat. acc. p95, per motion
    let pgas = elc.axis("pga_g")?;
    for &a in &pgas {
        for (k, r) in [&elc, &syn].into_iter().enumerate() {
            lrb_ratio[k] += peak_p95(r, "lrb", a, ZONE_INDICATORS[0])?
                / peak_p95(r, "rigid", a, ZONE_INDICATORS[0])?
                / pgas.len() as f64;
        }
        for sup in ["rigid", "lrb"] {
            let (le, ae) = limits(&elc, sup, a)?;
            let (ls, as_) = limits(&syn, sup, a)?;
            let key = |x: Option<f64>| x.unwrap_or(0.0);
            moved[match key(as_).total_cmp(&key(ae)) {
                std::cmp::Ordering::Less => 0,
                std::cmp::Ordering::Equal => 1,
                std::cmp::Ordering::Greater => 2,
            }] += 1;
            md!(
                w,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                num(a),
                super::support_name(sup),
                s3(peak_p95(&elc, sup, a, ZONE_INDICATORS[0])?),
                s3(peak_p95(&syn, sup, a, ZONE_INDICATORS[0])?),
                opt_speed(le),
                opt_speed(ls),
                opt_speed(ae),
                opt_speed(as_),
            );
        }
    }
    md!(
        w,
        "\nWith synthetic motions the acceleration speed limit is lower at {} of {} (PGA, support) \
         rows, equal at {} and higher at {}. LRB/rigid of the largest bridge lateral \
         acceleration p95, averaged over the PGAs: El Centro {}, synthetic {}.\n",
        moved[0],
        moved.iter().sum::<usize>(),
        moved[1],
        moved[2],
        s3(lrb_ratio[0]),
        s3(lrb_ratio[1]),
    );
    Ok(())
}
