//! Points on the rails: where a wheel stands, and how the rail displacement
//! there follows from the nodal DOFs (Hermite cubic shape functions of the
//! rail's frame elements, docs/DESIGN.md §3.3).

use super::assembly::DofMap;
use super::elements::{hermite, hermite_slope};
use super::fe::{FeModel, Rail};

/// Weights mapping equations to the vertical (y) and lateral (z)
/// displacement of one rail point: u_y = Σ w·q over `vertical`, likewise
/// `lateral`. Empty when the point is off the bridge.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RailInterpolation {
    /// (equation, weight) pairs for the vertical displacement.
    pub vertical: Vec<(usize, f64)>,
    /// (equation, weight) pairs for the lateral displacement.
    pub lateral: Vec<(usize, f64)>,
    /// (equation, weight) pairs for the vertical slope du_y/dx.
    pub vertical_slope: Vec<(usize, f64)>,
    /// (equation, weight) pairs for the lateral slope du_z/dx.
    pub lateral_slope: Vec<(usize, f64)>,
}

/// Which generalized contact coordinate a rail interpolation feeds.
impl RailInterpolation {
    /// Append `scale ×` this point's vertical weights to `out`.
    pub fn add_vertical(&self, scale: f64, out: &mut Vec<(usize, f64)>) {
        out.extend(self.vertical.iter().map(|&(e, w)| (e, w * scale)));
    }

    /// Append `scale ×` this point's lateral weights to `out`.
    pub fn add_lateral(&self, scale: f64, out: &mut Vec<(usize, f64)>) {
        out.extend(self.lateral.iter().map(|&(e, w)| (e, w * scale)));
    }
}

impl RailInterpolation {
    /// Empty every list, keeping the allocations.
    pub fn clear(&mut self) {
        self.vertical.clear();
        self.lateral.clear();
        self.vertical_slope.clear();
        self.lateral_slope.clear();
    }

    /// True when the point is off the bridge (no DOF moves it).
    pub fn is_off_bridge(&self) -> bool {
        self.vertical.is_empty() && self.lateral.is_empty()
    }
}

/// The x-range covered by a rail.
pub fn rail_extent(model: &FeModel, rail: &Rail) -> (f64, f64) {
    let first = rail
        .nodes
        .first()
        .map(|&n| model.nodes[n].position[0])
        .unwrap_or(0.0);
    let last = rail
        .nodes
        .last()
        .map(|&n| model.nodes[n].position[0])
        .unwrap_or(0.0);
    (first, last)
}

/// Interpolation of the rail displacement at `x` (m along the bridge).
///
/// Vertical: v(ξ) = N₀ u_y1 + N₁ θ_z1 + N₂ u_y2 + N₃ θ_z2 (θ_z = dv/dx).
/// Lateral: w(ξ) = N₀ u_z1 − N₁ θ_y1 + N₂ u_z2 − N₃ θ_y2 (θ_y = −dw/dx).
/// A DOF that is restrained or inactive contributes nothing.
pub fn interpolate(model: &FeModel, map: &DofMap, rail: &Rail, x: f64) -> RailInterpolation {
    let mut out = RailInterpolation::default();
    interpolate_into(model, map, rail, x, &mut out);
    out
}

/// [`interpolate`] into reused buffers (the stepper calls it for every
/// wheelset at every step; reusing `out` avoids four allocations a call).
pub fn interpolate_into(
    model: &FeModel,
    map: &DofMap,
    rail: &Rail,
    x: f64,
    out: &mut RailInterpolation,
) {
    out.clear();
    let xs = |i: usize| model.nodes[rail.nodes[i]].position[0];
    let n = rail.nodes.len();
    if n < 2 || x < xs(0) || x > xs(n - 1) {
        return;
    }
    // Segment k with xs(k) ≤ x ≤ xs(k+1).
    let k = match rail
        .nodes
        .partition_point(|&nd| model.nodes[nd].position[0] <= x)
    {
        0 => 0,
        p if p >= n => n - 2,
        p => p - 1,
    };
    let (a, b) = (rail.nodes[k], rail.nodes[k + 1]);
    let l = xs(k + 1) - xs(k);
    let xi = ((x - xs(k)) / l).clamp(0.0, 1.0);
    let nh = hermite(xi, l);
    let ns = hermite_slope(xi, l);
    let push = |list: &mut Vec<(usize, f64)>, node: usize, dof: usize, w: f64| {
        if w != 0.0
            && let Some(e) = map.eq(node, dof)
        {
            list.push((e, w));
        }
    };
    push(&mut out.vertical, a, 1, nh[0]);
    push(&mut out.vertical, a, 5, nh[1]);
    push(&mut out.vertical, b, 1, nh[2]);
    push(&mut out.vertical, b, 5, nh[3]);
    push(&mut out.lateral, a, 2, nh[0]);
    push(&mut out.lateral, a, 4, -nh[1]);
    push(&mut out.lateral, b, 2, nh[2]);
    push(&mut out.lateral, b, 4, -nh[3]);
    push(&mut out.vertical_slope, a, 1, ns[0]);
    push(&mut out.vertical_slope, a, 5, ns[1]);
    push(&mut out.vertical_slope, b, 1, ns[2]);
    push(&mut out.vertical_slope, b, 5, ns[3]);
    push(&mut out.lateral_slope, a, 2, ns[0]);
    push(&mut out.lateral_slope, a, 4, -ns[1]);
    push(&mut out.lateral_slope, b, 2, ns[2]);
    push(&mut out.lateral_slope, b, 4, -ns[3]);
}
