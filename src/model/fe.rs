//! Plain finite-element model data: nodes, materials, sections, elements,
//! lumped masses, supports and rails. Nothing here knows how it is solved.

use serde::Serialize;

/// Degrees of freedom per node: ux, uy, uz, rx, ry, rz.
pub const DOFS_PER_NODE: usize = 6;

/// Names of the six nodal DOFs, in order (x along the track, y up, z lateral).
pub const DOF_NAMES: [&str; 6] = ["ux", "uy", "uz", "rx", "ry", "rz"];

/// A node of the model.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Node {
    /// The user's identifier (explicit models) or a generated one.
    pub id: i64,
    /// Coordinates (m): x along the bridge, y up, z lateral.
    pub position: [f64; 3],
}

/// An isotropic linear-elastic material.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Material {
    /// Name used in messages and in the exported model.
    pub name: String,
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Shear modulus G (Pa).
    pub shear_modulus: f64,
    /// Mass density ρ (kg/m³).
    pub density: f64,
}

/// Cross-section properties of a frame or truss member.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Section {
    /// Name used in messages and in the exported model.
    pub name: String,
    /// Area A (m²).
    pub area: f64,
    /// Second moment about the local y axis, I_y (m⁴): bending with
    /// deflection along local z.
    pub iy: f64,
    /// Second moment about the local z axis, I_z (m⁴): bending with
    /// deflection along local y.
    pub iz: f64,
    /// Torsion constant J (m⁴).
    pub j: f64,
    /// Non-structural mass carried along the member (kg/m), e.g. deck plates.
    pub extra_mass_per_length: f64,
}

/// The kinds of element vbcv assembles.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum ElementKind {
    /// 3D Euler–Bernoulli frame, 12 DOFs, consistent mass.
    Frame {
        /// Index into [`FeModel::sections`].
        section: usize,
        /// Index into [`FeModel::materials`].
        material: usize,
        /// A vector in the local x–y plane (not parallel to the member) that
        /// fixes the local y axis.
        orientation: [f64; 3],
    },
    /// 3D truss bar (axial only), consistent mass.
    Truss {
        /// Index into [`FeModel::sections`].
        section: usize,
        /// Index into [`FeModel::materials`].
        material: usize,
    },
    /// Linear spring–dashpot link between two nodes in global axes, e.g. a
    /// bearing: stiffness (N/m, N·m/rad) and damping (N·s/m, N·m·s/rad) for
    /// ux, uy, uz, rx, ry, rz of node 2 relative to node 1.
    Link {
        /// Stiffness per global DOF.
        stiffness: [f64; 6],
        /// Viscous damping per global DOF.
        damping: [f64; 6],
    },
}

/// A two-node element.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Element {
    /// Indices into [`FeModel::nodes`].
    pub nodes: [usize; 2],
    /// What it is.
    pub kind: ElementKind,
    /// The member group it belongs to (for reports and wind areas), e.g.
    /// "top-chord", "stringer", "column".
    pub group: String,
}

/// A lumped mass at a node.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LumpedMass {
    /// Index into [`FeModel::nodes`].
    pub node: usize,
    /// Translational mass (kg), the same in x, y and z.
    pub mass: f64,
    /// Rotary inertias about x, y, z (kg·m²).
    pub inertia: [f64; 3],
}

/// Restrained DOFs of a node (true = fixed).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Support {
    /// Index into [`FeModel::nodes`].
    pub node: usize,
    /// Fixed flags for ux, uy, uz, rx, ry, rz.
    pub fixed: [bool; 6],
}

/// Which rail of a line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RailSide {
    /// The rail at the smaller z. Facing +x with y up, +z points to the
    /// right (z = x × y), so this is the left-hand rail.
    Left,
    /// The rail at the larger z (the right-hand rail facing +x).
    Right,
}

/// A rail: a chain of nodes along x joined by frame elements, on which
/// wheels run. Contact points are interpolated with the frames' Hermite
/// shape functions.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rail {
    /// Line number, 1-based.
    pub line: u32,
    /// Left or right rail.
    pub side: RailSide,
    /// Node indices in increasing x.
    pub nodes: Vec<usize>,
}

/// A complete bridge substructure model: plain data.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FeModel {
    /// A short description (e.g. "act-truss, rigid supports").
    pub description: String,
    /// Nodes.
    pub nodes: Vec<Node>,
    /// Materials.
    pub materials: Vec<Material>,
    /// Sections.
    pub sections: Vec<Section>,
    /// Elements.
    pub elements: Vec<Element>,
    /// Lumped masses.
    pub masses: Vec<LumpedMass>,
    /// Supports.
    pub supports: Vec<Support>,
    /// Rails (two per line).
    pub rails: Vec<Rail>,
    /// Reference node of each line at mid-span (index = line − 1), where
    /// deflections and accelerations are reported.
    pub midspan_nodes: Vec<usize>,
    /// Span length (m) used for the deflection limits L/900 and L/1800.
    pub span: f64,
    /// Rayleigh damping: target damping ratio.
    pub damping_ratio: f64,
    /// Rayleigh damping: how the two anchor frequencies are chosen.
    pub damping_anchor: DampingAnchor,
    /// The lead rubber bearing links (docs/DESIGN.md §3.1): their
    /// deformation is the `bearing_disp_m` indicator; with
    /// `model = "bilinear"` their horizontal force follows the hysteretic
    /// law, the link carrying K_u in the assembled (linear) model.
    pub bearings: Vec<BearingLink>,
    /// Per line (index = line − 1): the support points of the span's chord
    /// as (node, weight); Σ w·u(node) is the chord's displacement under
    /// the mid-span reference node (the straight line through the truss
    /// ends over the bearings or column tops), subtracted from the
    /// mid-span displacement to give the span's own deflection
    /// (docs/DESIGN.md §6). Empty: the supports do not move (the
    /// deflection is the absolute displacement).
    pub chord_supports: Vec<Vec<(usize, f64)>>,
}

/// A lead rubber bearing link; the deformation is that of node 2 relative
/// to node 1 in global x and z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BearingLink {
    /// Index into [`FeModel::elements`] (a [`ElementKind::Link`]).
    pub element: usize,
    /// The bearing's parameters and model.
    pub params: super::bearing::LrbParams,
}

/// How the two anchor frequencies of Rayleigh damping are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DampingAnchor {
    /// The first two vertical modes (beam models).
    #[default]
    FirstTwoVertical,
    /// The lowest mode and the first vertical mode (if the lowest mode is
    /// vertical, the first two vertical modes).
    LowestAndFirstVertical,
    /// Two given frequencies (Hz).
    Frequencies([f64; 2]),
}

impl FeModel {
    /// Number of lines (tracks).
    pub fn line_count(&self) -> usize {
        self.midspan_nodes.len()
    }

    /// The rail of a line and side, if it exists.
    pub fn rail(&self, line: u32, side: RailSide) -> Option<&Rail> {
        self.rails.iter().find(|r| r.line == line && r.side == side)
    }

    /// Describe a node for messages: its id and coordinates.
    pub fn node_label(&self, node: usize) -> String {
        match self.nodes.get(node) {
            Some(n) => format!(
                "node {} at ({:.3}, {:.3}, {:.3}) m",
                n.id, n.position[0], n.position[1], n.position[2]
            ),
            None => format!("node #{node} (missing)"),
        }
    }

    /// Add a node and return its index.
    pub fn add_node(&mut self, position: [f64; 3]) -> usize {
        let id = self.nodes.len() as i64 + 1;
        self.nodes.push(Node { id, position });
        self.nodes.len() - 1
    }
}
