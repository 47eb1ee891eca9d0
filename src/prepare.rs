//! Turning a bridge specification into an assembled structural model, done
//! once per distinct structure (rigid, LRB) and shared by every run.

use crate::error::{Refusal, Result};
use crate::input::BridgeSpec;
use crate::model::act_truss::{SupportType, set_lrb_dashpots};
use crate::model::assembly::{Assembled, assemble};
use crate::model::bearing::LrbModel;
use crate::model::fe::FeModel;
use crate::reduction::modal::{Direction, ModeRequest, modal_analysis};

/// A built and assembled bridge.
#[derive(Clone, Debug)]
pub struct PreparedBridge {
    /// The finite-element model.
    pub model: FeModel,
    /// Its assembled matrices.
    pub assembled: Assembled,
}

/// Build and assemble a bridge. For equivalent-linear LRB supports the
/// bearing dashpots are set from ξ_eff at the isolated (lowest lateral)
/// mode, found by a first modal analysis of the undamped model; bilinear
/// bearings carry K_u and no dashpot (their hysteresis dissipates).
pub fn prepare_bridge(spec: &BridgeSpec) -> Result<PreparedBridge> {
    let model = match spec {
        BridgeSpec::Beam(b) => b.build(),
        BridgeSpec::ActTruss(p) => p.build(),
        BridgeSpec::Explicit(e) => e
            .build("case.bridge")
            .map_err(|r: Refusal| r.in_file("<input>"))?,
    };
    let mut assembled = assemble(&model)?;
    let mut model = model;
    if let BridgeSpec::ActTruss(p) = spec
        && p.support == SupportType::Lrb
        && p.lrb.model == LrbModel::EquivalentLinear
    {
        let n = assembled.dof_map.len().min(20);
        let basis = modal_analysis(&model, &assembled, ModeRequest::Count(n))?;
        let omega = basis
            .modes
            .iter()
            .find(|m| m.direction == Direction::Lateral)
            .unwrap_or(&basis.modes[0])
            .omega;
        set_lrb_dashpots(&mut model, &p.lrb, omega);
        assembled = assemble(&model)?;
    }
    if model
        .bearings
        .iter()
        .any(|b| b.params.model == LrbModel::Bilinear)
    {
        let n = assembled.dof_map.len().min(20);
        let basis = modal_analysis(&model, &assembled, ModeRequest::Count(n))?;
        exclude_bearings_from_rayleigh(&mut model, basis.rayleigh.1);
        assembled = assemble(&model)?;
    }
    Ok(PreparedBridge { model, assembled })
}

/// Take the bilinear bearings out of the stiffness-proportional Rayleigh
/// damping (docs/DESIGN.md §3.1): each gets a horizontal dashpot −β K_u
/// that cancels the β K_u the Rayleigh matrix αM + βK gives its link, so
/// the bearing's damping is its hysteresis alone. Left in, β K_u (about
/// 10 kN·s/m for the default bearing) acts after yield as well, as a
/// viscous force of up to ~15 % of Q_d — the known problem of
/// initial-stiffness Rayleigh damping in isolated structures (Ryan and
/// Polanco 2008). The off-diagonal modal terms are applied as the other
/// bearing dashpots' are (§3.3).
pub fn exclude_bearings_from_rayleigh(model: &mut FeModel, beta: f64) {
    for b in &model.bearings {
        if b.params.model != LrbModel::Bilinear {
            continue;
        }
        let k = b.params.linear_horizontal_stiffness();
        if let Some(crate::model::fe::ElementKind::Link { damping, .. }) =
            model.elements.get_mut(b.element).map(|e| &mut e.kind)
        {
            damping[0] = -beta * k;
            damping[2] = -beta * k;
        }
    }
}
