//! "Why the magnitudes differ": the calibration and modelling reasons
//! behind the gaps, with the numbers computed.

use super::{Inputs, Statics, SweepResults, Table3Row, mm, s3};
use crate::error::Result;

/// Section "Why the magnitudes differ" (its heading written by the caller).
pub(super) fn why_section(w: &mut String, inp: &Inputs<'_>) -> Result<()> {
    calibration_and_accelerations(w, &inp.t3);
    static_deflections(w, &inp.statics);
    lrb_lateral_deflection(w, inp)?;
    wheel_rail(w, &inp.wind)?;
    seismic(w);
    Ok(())
}

/// The calibration, and the bridge and vehicle accelerations of Table 3.
fn calibration_and_accelerations(w: &mut String, t3: &[Table3Row]) {
    let avg = |ind: &str, f: &dyn Fn(&Table3Row) -> f64| {
        let r: Vec<f64> = t3.iter().filter(|r| r.indicator == ind).map(f).collect();
        r.iter().sum::<f64>() / r.len().max(1) as f64
    };
    let bv_paper = avg("bridge_vert_acc_mps2", &|r| r.paper_simulation);
    let bv_vbcv = avg("bridge_vert_acc_mps2", &|r| r.vbcv_mean);
    md!(
        w,
        "The paper gives the span (L = 32.4 m from its L/900 = 36 mm and L/1800 = 18 mm limits) \
         but not the truss sections, masses, bearing parameters, vehicle suspension or wind \
         coefficients. vbcv's default `act-truss` bridge is therefore **calibrated, not copied** \
         (`src/model/act_truss.rs`, README \"Calibration\"): two default container vehicles (one \
         per line, 109 t) parked at mid-span deflect it 10.09 mm (Table 4: y_s ≈ 10.1 mm), the \
         first lateral (sway) mode is at 2.00 Hz (El Centro's predominant period near the first \
         period, §5.4), the first vertical bending mode at 5.66 Hz; LRB supports drop the sway \
         mode to 1.00 Hz. No model number was tuned to this report. The differences follow from \
         that calibration:\n"
    );
    md!(
        w,
        "- **Bridge vertical acceleration (Table 3) is about {}× lower in vbcv** ({} m/s² mean \
         against the paper's simulated {} m/s², averaged over the six rows). The calibration fixes \
         the static stiffness (10.1 mm) and the first vertical frequency (5.66 Hz), with deck \
         plates and rails as distributed mass; the mid-span node's acceleration is then governed \
         by the first vertical modes driven by the moving load and by the irregularity band \
         (wavelengths 1–30 m: at 4–8 m/s only 0.13–8 Hz is excited). The paper's 1.32–1.65 m/s² \
         (simulation; model test 1.37–2.23) implies far more high-frequency content — local member, stringer \
         or rail vibration at the measuring point and wavelengths shorter than 1 m — which a \
         bridge calibrated to a global deflection and frequency does not have and vbcv does not \
         invent.",
        s3(bv_paper / bv_vbcv),
        s3(bv_vbcv),
        s3(bv_paper)
    );
    let vv_paper = avg("vehicle_vert_acc_mps2", &|r| r.paper_simulation);
    let vv_vbcv = avg("vehicle_vert_acc_mps2", &|r| r.vbcv_mean);
    let vl_paper = avg("vehicle_lat_acc_mps2", &|r| r.paper_simulation);
    let vl_vbcv = avg("vehicle_lat_acc_mps2", &|r| r.vbcv_mean);
    let bl_paper = avg("bridge_lat_acc_mps2", &|r| r.paper_simulation);
    let bl_vbcv = avg("bridge_lat_acc_mps2", &|r| r.vbcv_mean);
    md!(
        w,
        "- **Vehicle accelerations** (Table 3: vertical {} vs paper {}, lateral {} vs {} m/s²; \
         bridge lateral {} vs {}): the paper gives no vehicle data; vbcv's `container-vehicle` \
         preset (54.5 t, suspension stiffnesses and dampers documented in `src/model/vehicle.rs`) \
         is a reasonable container carrier, not the paper's. The car-body response is set by its \
         suspension frequencies and damping and by the hunting input (A_h ~ U(2.5, 12.5) mm, \
         Klingel wavelengths), so only the trends — not the magnitudes — are comparable.",
        s3(vv_vbcv),
        s3(vv_paper),
        s3(vl_vbcv),
        s3(vl_paper),
        s3(bl_vbcv),
        s3(bl_paper)
    );
}

/// The static deflections of Table 4.
fn static_deflections(w: &mut String, statics: &Statics) {
    if let Ok(st) = statics {
        let f = |u: f64, s: &str| st.iter().find(|d| d.wind_mps == u && d.support == s);
        if let (Some(a), Some(b), Some(c)) = (f(20.0, "rigid"), f(60.0, "rigid"), f(60.0, "lrb")) {
            md!(
                w,
                "- **Static deflections (Table 4)**: y_s at 20 m/s is {} mm against the paper's \
                 10.1 mm *by construction* (the calibration target, plus the small wind lift). \
                 The lateral z_s ({} mm at 20 m/s, {} mm at 60 m/s; paper 4.14 and 9.78) depends on \
                 the drag area (truss depth × solidity ratio, drag coefficient and leeward \
                 shielding, container side area — vbcv's documented `WindParams` defaults) and on \
                 the lateral stiffness of the column braces, which the calibration fixed through \
                 the 2.00 Hz sway frequency, not through a lateral deflection. The mean wind load \
                 grows as Ū², so z_s grows by {}× from 20 to 60 m/s in vbcv; the paper's grows \
                 only {}×, which suggests a wind-independent part in the paper's \"static\" \
                 value (its definition is not given). On LRB the \
                 static z_s at 60 m/s is {} mm (paper 14.2): the bearings' K_eff (2.2 MN/m each) \
                 adds their drift to the truss deflection.",
                mm(a.vert_m),
                mm(a.lat_m),
                mm(b.lat_m),
                s3(b.lat_m / a.lat_m),
                s3(9.78 / 4.14),
                mm(c.lat_m)
            );
        }
    }
}

/// Among the unsafe cells of `support`, those governed by `ind`, and all.
fn governed_count(r: &SweepResults, support: &str, ind: &str) -> Result<(usize, usize)> {
    let rows = r.rows(&r.cells, &[], &[("support", support)])?;
    let g = r.strs(&r.cells, "governing_indicator")?;
    let safe = r.safe("cells")?;
    let unsafe_rows: Vec<usize> = rows.into_iter().filter(|&i| !safe[i]).collect();
    Ok((
        unsafe_rows.iter().filter(|&&i| g[i] == ind).count(),
        unsafe_rows.len(),
    ))
}

/// The LRB static z_s over the rigid one at the highest wind: (difference
/// in m, share of the LRB value).
fn bearing_drift(statics: &Statics) -> Option<(f64, f64)> {
    statics.as_ref().ok().and_then(|st| {
        let f = |s: &str| {
            st.iter()
                .filter(|d| d.support == s)
                .max_by(|a, b| a.wind_mps.total_cmp(&b.wind_mps))
        };
        match (f("rigid"), f("lrb")) {
            (Some(r), Some(l)) => Some((l.lat_m - r.lat_m, (l.lat_m - r.lat_m) / l.lat_m)),
            _ => None,
        }
    })
}

/// The LRB lateral deflection that governs vbcv's LRB verdicts.
fn lrb_lateral_deflection(w: &mut String, inp: &Inputs<'_>) -> Result<()> {
    let (wind, seis) = (&inp.wind, &inp.seis);
    let drift = bearing_drift(&inp.statics);
    let (gs, ns) = governed_count(seis, "lrb", "bridge_lat_deflection_m")?;
    let (gw, nw) = governed_count(wind, "lrb", "bridge_lat_deflection_m")?;
    let lat_peak = |r: &SweepResults| r.max_over_support("lrb", "bridge_lat_deflection_m_p95");
    md!(
        w,
        "- **The LRB lateral deflection governs vbcv's LRB verdicts** ({gs} of {ns} unsafe LRB \
         cells in the seismic grid and {gw} of {nw} in the wind grid are governed by the bridge \
         lateral deflection; peak p95 {} mm seismic, {} mm wind, against L/1800 = 18 mm). This is \
         a modelling point, not a physical contradiction of the paper: vbcv's deflection \
         indicator is the mid-span displacement in the relative (moving-support) coordinates of \
         the uniform support excitation, i.e. **relative to the ground**, and so it includes the \
         column sway and the bearing drift (`src/solver/coupled.rs` records u = Φq at the \
         mid-span node; `src/response.rs` takes its maximum). On LRB supports the isolated \
         1.00 Hz mode puts most of the lateral motion into the bearings, which the paper's \
         L/1800 check (a truss-deflection limit) evidently does not count. An estimate of that \
         share from the static solve: under the 60 m/s mean wind the LRB z_s exceeds the rigid \
         one by {} mm, i.e. {} % of the LRB value comes from the bearings and the softer support. \
         A deflection measured relative to the truss ends would exclude it (not computed by the \
         committed sweeps); the \"acc.\" columns of the speed-limit table give the verdict by the \
         paper's Fig. 13–14 indicators instead.",
        mm(lat_peak(seis)?),
        mm(lat_peak(wind)?),
        drift.map(|d| mm(d.0)).unwrap_or_else(|| "—".into()),
        drift.map(|d| s3(100.0 * d.1)).unwrap_or_else(|| "—".into())
    );
    Ok(())
}

/// The wheel–rail relative displacements of Tables 4 and 5.
fn wheel_rail(w: &mut String, wind: &SweepResults) -> Result<()> {
    let lat_rel = {
        let rows = wind.rows(&wind.cells, &[], &[("support", "rigid")])?;
        let c = wind.f64s(&wind.cells, "wheel_rail_lat_rel_disp_m_mean")?;
        rows.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &i| {
                (a.min(c[i]), b.max(c[i]))
            })
    };
    md!(
        w,
        "- **Wheel–rail relative displacements (Tables 4, 5)** do not grow with the wind in vbcv \
         (|Δ| cell means {}–{} mm over Ū 20–60 m/s, rigid) while the paper's grow from 5.94 to \
         19.2 mm. With the paper's kinematic contact (Eq. 3: wheel = rail + irregularity + \
         hunting, the `kinematic` contact that runs), vbcv's relative displacement *is* the \
         prescribed irregularity plus hunting (`src/solver/coupled.rs`), set by the irregularity \
         band (±4 mm) and A_h ~ U(2.5, 12.5) mm and independent of wind and support. The paper \
         evidently measured a different relative motion; for the same reason vbcv's LRB and \
         rigid wheel–rail values are equal.",
        mm(lat_rel.0),
        mm(lat_rel.1)
    );
    Ok(())
}

/// The seismic response.
fn seismic(w: &mut String) {
    md!(
        w,
        "- **Seismic response**: the record (El Centro 1940, RSN6 component 180) is scaled to each \
         PGA and placed so that its strongest shaking meets the vehicles on the span; with the \
         sway mode at 2.00 Hz (rigid) the bridge sits near the record's predominant band, so the \
         rigid bridge's lateral acceleration grows almost in proportion to the PGA. The isolated \
         LRB bridge (1.00 Hz, ξ_eff 0.263) filters it, which is why vbcv's LRB acceleration \
         thresholds are well above the rigid ones, as in the paper.\n"
    );
}
