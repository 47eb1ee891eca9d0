//! §5.4 and Conclusion 4: the seismic speed limits, paper against vbcv.

use super::{
    Inputs, PAPER_SPEED_LIMITS, SweepResults, heading, label, num, opt_speed, s3, speed_limit,
    table_head,
};
use crate::error::Result;

/// One row of the speed-limit table: the limit of a support at a PGA.
#[derive(Clone, Debug)]
struct LimitsRow {
    /// `"rigid"` or `"lrb"`.
    support: &'static str,
    /// PGA (g); 0 is the wind grid's Ū = 20 m/s row.
    pga: f64,
    /// Speed limit (m/s) by all indicators (cell `safe`).
    all: Option<f64>,
    /// Speed limit (m/s) by the two lateral accelerations only.
    acc: Option<f64>,
    /// The governing indicator at the first unsafe speed.
    governing: String,
}

/// The governing indicator (and utilisation) of the first unsafe speed
/// among `rows` (sorted by speed), or "—" when all are safe.
fn first_unsafe_governing(r: &SweepResults, rows: &[usize], safe: &[bool]) -> Result<String> {
    let speed = r.f64s(&r.cells, "speed_mps")?;
    let gov = r.strs(&r.cells, "governing_indicator")?;
    let util = r.f64s(&r.cells, "governing_utilisation")?;
    let mut rows = rows.to_vec();
    rows.sort_by(|a, b| speed[*a].total_cmp(&speed[*b]));
    Ok(match rows.iter().find(|&&i| !safe[i]) {
        Some(&i) => format!(
            "{} (utilisation {}) at {} m/s",
            label(&gov[i]),
            s3(util[i]),
            num(speed[i])
        ),
        None => "—".into(),
    })
}

/// Both lateral accelerations of a cell below their limits.
fn acc_ok(r: &SweepResults, row: usize) -> Result<bool> {
    Ok(
        r.stat(row, "bridge_lat_acc_mps2", "p95")? < r.limit("bridge_lat_acc_mps2")?
            && r.stat(row, "vehicle_lat_acc_mps2", "p95")? < r.limit("vehicle_lat_acc_mps2")?,
    )
}

/// The limits row of `support` over the cells `rows` (one per speed) of
/// sweep `r`, whose `safe` column is `safe`.
fn limits_row(
    r: &SweepResults,
    support: &'static str,
    pga: f64,
    rows: &[(f64, usize)],
    safe: &[bool],
) -> Result<LimitsRow> {
    let (mut all, mut acc) = (Vec::new(), Vec::new());
    for &(v, row) in rows {
        all.push((v, safe[row]));
        acc.push((v, acc_ok(r, row)?));
    }
    let cells: Vec<usize> = rows.iter().map(|x| x.1).collect();
    Ok(LimitsRow {
        support,
        pga,
        all: speed_limit(all),
        acc: speed_limit(acc),
        governing: first_unsafe_governing(r, &cells, safe)?,
    })
}

/// Every (support, PGA) limits row: PGA 0 from the wind grid (Ū = 20 m/s,
/// at the seismic grid's speeds that it has), then each seismic PGA.
fn limits_table(inp: &Inputs<'_>) -> Result<Vec<LimitsRow>> {
    let (wind, seis) = (&inp.wind, &inp.seis);
    let speeds = seis.axis("speed_mps")?;
    let safe_s = seis.safe("paper_seismic cells")?;
    let safe_w = wind.safe("paper_wind cells")?;
    let mut out = Vec::new();
    for s in ["rigid", "lrb"] {
        let rows0: Vec<(f64, usize)> = speeds
            .iter()
            .filter_map(|&v| wind.wind_cell(v, 20.0, s).ok().map(|r| (v, r)))
            .collect();
        out.push(limits_row(wind, s, 0.0, &rows0, &safe_w)?);
        for a in seis.axis("pga_g")? {
            let mut rows = Vec::new();
            for &v in &speeds {
                rows.push((v, seis.seismic_cell(v, a, s)?));
            }
            out.push(limits_row(seis, s, a, &rows, &safe_s)?);
        }
    }
    Ok(out)
}

/// The paper's recommendation for a PGA `a`: the limit of the smallest
/// bound above it; at or above 0.3 g stop.
fn paper_limit_at(a: f64) -> String {
    let mut best = None;
    for (bound, v) in PAPER_SPEED_LIMITS {
        if a < bound - 1e-12 {
            best = Some(v);
        }
    }
    best.map(|v| format!("{v}"))
        .unwrap_or_else(|| "stop".into())
}

/// Section "§5.4 and Conclusion 4 — seismic speed limits".
pub(super) fn speed_limits_section(w: &mut String, inp: &Inputs<'_>) -> Result<()> {
    heading(w, 5);
    let speeds_s = inp.seis.axis("speed_mps")?;
    let limits = limits_table(inp)?;
    md!(
        w,
        "Paper §5.4 / Conclusion 4 (LRB supports recommended): below 0.3, 0.2, 0.1 and 0.05 g the \
         vehicle speed limit is 4, 6, 8 and 20 m/s; at 0.3 g the vehicle must stop. vbcv: the \
         highest tested speed (of {}) such that every tested speed up to it is safe, from grid \
         `paper_seismic` (PGA 0 row: grid `paper_wind`, Ū = 20 m/s). \"all\" judges by all eight \
         paper indicators (cell `safe`, p95 below every limit); \"acc.\" only by the bridge and \
         vehicle lateral accelerations, the indicators of the paper's Figs. 13–14. \"none\" = \
         even 4 m/s is unsafe.\n",
        speeds_s
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    table_head(
        w,
        &[
            "PGA",
            "paper limit",
            "vbcv rigid all",
            "rigid acc.",
            "rigid governing (first unsafe)",
            "vbcv LRB all",
            "LRB acc.",
            "LRB governing (first unsafe)",
        ],
    );
    let find = |s: &str, a: f64| {
        limits
            .iter()
            .find(|r| r.support == s && (r.pga - a).abs() < 1e-9)
    };
    let mut all_pgas = vec![0.0];
    all_pgas.extend(inp.seis.axis("pga_g")?);
    for &a in &all_pgas {
        let (Some(r), Some(l)) = (find("rigid", a), find("lrb", a)) else {
            continue;
        };
        md!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            num(a),
            paper_limit_at(a),
            opt_speed(r.all),
            opt_speed(r.acc),
            r.governing,
            opt_speed(l.all),
            opt_speed(l.acc),
            l.governing
        );
    }
    md!(w);
    let mut checks = Vec::new();
    let mut text = Vec::new();
    for (bound, v) in PAPER_SPEED_LIMITS {
        // The largest tested PGA below the bound.
        let a = all_pgas
            .iter()
            .copied()
            .filter(|a| *a < bound - 1e-12)
            .fold(f64::NAN, f64::max);
        if let Some(l) = find("lrb", a) {
            checks.push(l.acc.unwrap_or(0.0) >= v);
            text.push(format!(
                "below {bound} g (tested {} g): paper {v} m/s, vbcv LRB acc. {} / all {}",
                num(a),
                opt_speed(l.acc),
                opt_speed(l.all)
            ));
        }
    }
    md!(
        w,
        "Point by point, LRB (the paper's recommendation) at the largest tested PGA below each \
         bound: {}. vbcv meets or exceeds the paper's speed limit by the acceleration indicators \
         in {} of {} bounds.\n",
        text.join("; "),
        checks.iter().filter(|c| **c).count(),
        checks.len()
    );
    Ok(())
}
