//! A model written out by the user (`model = "explicit"`): nodes,
//! materials, sections, elements, links, lumped masses, supports, rails.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::bearing::{LrbModel, LrbParams, equivalent_dashpot};
use super::fe::{
    BearingLink, DOF_NAMES, DampingAnchor, Element, ElementKind, FeModel, LumpedMass, Material,
    Node, Rail, RailSide, Section, Support,
};
use crate::error::Refusal;

/// A node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitNode {
    /// Identifier, unique.
    pub id: i64,
    /// x (m), along the bridge.
    pub x: f64,
    /// y (m), up.
    pub y: f64,
    /// z (m), lateral.
    #[serde(default)]
    pub z: f64,
}

/// A material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitMaterial {
    /// Name, unique.
    pub name: String,
    /// Young's modulus (Pa).
    #[serde(rename = "E")]
    pub e: f64,
    /// Shear modulus (Pa).
    #[serde(rename = "G")]
    pub g: f64,
    /// Density (kg/m³).
    pub density: f64,
}

/// A section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitSection {
    /// Name, unique.
    pub name: String,
    /// Area (m²).
    #[serde(rename = "A")]
    pub a: f64,
    /// I_y (m⁴), about local y.
    #[serde(rename = "Iy", default)]
    pub iy: f64,
    /// I_z (m⁴), about local z.
    #[serde(rename = "Iz", default)]
    pub iz: f64,
    /// Torsion constant (m⁴).
    #[serde(rename = "J", default)]
    pub j: f64,
    /// Non-structural mass (kg/m).
    #[serde(default)]
    pub extra_mass_per_length: f64,
}

/// Element type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExplicitElementType {
    /// 3D frame.
    Frame,
    /// Truss bar.
    Truss,
}

/// A frame or truss element.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitElement {
    /// `frame` or `truss`.
    #[serde(rename = "type")]
    pub kind: ExplicitElementType,
    /// The two node ids.
    pub nodes: [i64; 2],
    /// Section name.
    pub section: String,
    /// Material name.
    pub material: String,
    /// Orientation vector in the local x–y plane (frames only); default
    /// global y, or global x for vertical members.
    #[serde(default)]
    pub orientation: Option<[f64; 3]>,
    /// Member group (for reports).
    #[serde(default)]
    pub group: Option<String>,
}

/// A link (spring–dashpot, bearing) between two nodes, in global axes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitLink {
    /// The two node ids.
    pub nodes: [i64; 2],
    /// Stiffness for ux, uy, uz, rx, ry, rz (N/m, N·m/rad); with `lrb` the
    /// horizontal values are replaced by K_eff.
    #[serde(default)]
    pub stiffness: [f64; 6],
    /// Damping for the six DOFs (N·s/m, N·m·s/rad).
    #[serde(default)]
    pub damping: [f64; 6],
    /// An LRB: its vertical and rotational stiffness, and horizontally
    /// K_u with the bilinear hysteretic law (`model = "bilinear"`, the
    /// default) or K_eff with a dashpot set at `lrb_frequency_hz`
    /// (`model = "equivalent-linear"`).
    #[serde(default)]
    pub lrb: Option<LrbParams>,
    /// Frequency (Hz) at which the LRB dashpot gives ξ_eff (required with
    /// an equivalent-linear `lrb`, unused by the bilinear one).
    #[serde(default)]
    pub lrb_frequency_hz: Option<f64>,
}

/// A lumped mass.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitMass {
    /// Node id.
    pub node: i64,
    /// Mass (kg).
    pub mass: f64,
    /// Rotary inertias about x, y, z (kg·m²).
    #[serde(default)]
    pub inertia: [f64; 3],
}

/// A support.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitSupport {
    /// Node id.
    pub node: i64,
    /// Fixed DOFs: names among ux uy uz rx ry rz, or "all", or "pin"
    /// (translations).
    pub fixed: Vec<String>,
}

/// A rail.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitRail {
    /// Line, 1-based.
    pub line: u32,
    /// `left` or `right`.
    pub side: RailSide,
    /// Node ids in increasing x, joined by frame elements.
    pub nodes: Vec<i64>,
}

/// The explicit model as written in TOML under `[case.bridge]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitModel {
    /// Span (m), for the deflection limits.
    pub span: f64,
    /// Rayleigh damping ratio [0.02].
    #[serde(default = "default_damping")]
    pub damping_ratio: f64,
    /// Rayleigh anchor frequencies (Hz); default: the lowest mode and the
    /// first vertical mode.
    #[serde(default)]
    pub rayleigh_frequencies_hz: Option<[f64; 2]>,
    /// Nodes.
    pub nodes: Vec<ExplicitNode>,
    /// Materials.
    #[serde(default)]
    pub materials: Vec<ExplicitMaterial>,
    /// Sections.
    #[serde(default)]
    pub sections: Vec<ExplicitSection>,
    /// Frame and truss elements.
    #[serde(default)]
    pub elements: Vec<ExplicitElement>,
    /// Links.
    #[serde(default)]
    pub links: Vec<ExplicitLink>,
    /// Lumped masses.
    #[serde(default)]
    pub masses: Vec<ExplicitMass>,
    /// Supports.
    #[serde(default)]
    pub supports: Vec<ExplicitSupport>,
    /// Rails.
    #[serde(default)]
    pub rails: Vec<ExplicitRail>,
    /// Mid-span reference node of each line (ids, index = line − 1).
    #[serde(default)]
    pub midspan_nodes: Vec<i64>,
}

fn default_damping() -> f64 {
    0.02
}

fn pos(key: String, v: f64) -> Result<(), Refusal> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Refusal::new(key, v, "must be positive and finite"))
    }
}

fn non_neg(key: String, v: f64) -> Result<(), Refusal> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Refusal::new(key, v, "must be zero or positive and finite"))
    }
}

impl ExplicitModel {
    /// Validate and convert into an [`FeModel`], naming keys under `prefix`.
    pub fn build(&self, prefix: &str) -> Result<FeModel, Refusal> {
        pos(format!("{prefix}.span"), self.span)?;
        if !(0.0..1.0).contains(&self.damping_ratio) {
            return Err(Refusal::new(
                format!("{prefix}.damping_ratio"),
                self.damping_ratio,
                "must lie in [0, 1)",
            ));
        }
        let mut m = FeModel {
            description: format!(
                "explicit model, {} nodes, {} elements",
                self.nodes.len(),
                self.elements.len() + self.links.len()
            ),
            span: self.span,
            damping_ratio: self.damping_ratio,
            damping_anchor: match self.rayleigh_frequencies_hz {
                Some(f) => {
                    for (i, v) in f.iter().enumerate() {
                        pos(format!("{prefix}.rayleigh_frequencies_hz[{i}]"), *v)?;
                    }
                    DampingAnchor::Frequencies(f)
                }
                None => DampingAnchor::LowestAndFirstVertical,
            },
            ..FeModel::default()
        };
        // The sections in the order of the checks, so the first bad key
        // named is the first in the file's own order of tables.
        let ids = self.build_nodes(prefix, &mut m)?;
        let (mats, secs) = self.build_materials_sections(prefix, &mut m)?;
        self.build_elements(prefix, &mut m, &ids, &mats, &secs)?;
        self.build_links(prefix, &mut m, &ids)?;
        self.build_masses_supports(prefix, &mut m, &ids)?;
        self.build_rails(prefix, &mut m, &ids)?;
        if m.nodes.is_empty() {
            return Err(Refusal::new(
                format!("{prefix}.nodes"),
                "[]",
                "the model has no nodes",
            ));
        }
        Ok(m)
    }

    /// `nodes`: finite coordinates and unique ids; returns id → index.
    fn build_nodes(&self, prefix: &str, m: &mut FeModel) -> Result<HashMap<i64, usize>, Refusal> {
        let mut ids = HashMap::new();
        for (i, n) in self.nodes.iter().enumerate() {
            for (c, v) in [("x", n.x), ("y", n.y), ("z", n.z)] {
                if !v.is_finite() {
                    return Err(Refusal::new(
                        format!("{prefix}.nodes[{i}].{c}"),
                        v,
                        "must be finite",
                    ));
                }
            }
            if ids.insert(n.id, i).is_some() {
                return Err(Refusal::new(
                    format!("{prefix}.nodes[{i}].id"),
                    n.id,
                    "duplicate node id",
                ));
            }
            m.nodes.push(Node {
                id: n.id,
                position: [n.x, n.y, n.z],
            });
        }
        Ok(ids)
    }

    /// `materials` and `sections`: positive moduli and areas, unique names;
    /// returns name → index for each.
    #[allow(clippy::type_complexity)]
    fn build_materials_sections(
        &self,
        prefix: &str,
        m: &mut FeModel,
    ) -> Result<(HashMap<String, usize>, HashMap<String, usize>), Refusal> {
        let mut mats = HashMap::new();
        for (i, mt) in self.materials.iter().enumerate() {
            let k = |f: &str| format!("{prefix}.materials[{i}].{f}");
            pos(k("E"), mt.e)?;
            pos(k("G"), mt.g)?;
            non_neg(k("density"), mt.density)?;
            if mats.insert(mt.name.clone(), i).is_some() {
                return Err(Refusal::new(k("name"), &mt.name, "duplicate material name"));
            }
            m.materials.push(Material {
                name: mt.name.clone(),
                youngs_modulus: mt.e,
                shear_modulus: mt.g,
                density: mt.density,
            });
        }
        let mut secs = HashMap::new();
        for (i, s) in self.sections.iter().enumerate() {
            let k = |f: &str| format!("{prefix}.sections[{i}].{f}");
            pos(k("A"), s.a)?;
            non_neg(k("Iy"), s.iy)?;
            non_neg(k("Iz"), s.iz)?;
            non_neg(k("J"), s.j)?;
            non_neg(k("extra_mass_per_length"), s.extra_mass_per_length)?;
            if secs.insert(s.name.clone(), i).is_some() {
                return Err(Refusal::new(k("name"), &s.name, "duplicate section name"));
            }
            m.sections.push(Section {
                name: s.name.clone(),
                area: s.a,
                iy: s.iy,
                iz: s.iz,
                j: s.j,
                extra_mass_per_length: s.extra_mass_per_length,
            });
        }
        Ok((mats, secs))
    }

    /// `elements`: two different existing nodes, a named section and
    /// material; a frame needs positive Iy, Iz, J and gets its default
    /// orientation vector.
    fn build_elements(
        &self,
        prefix: &str,
        m: &mut FeModel,
        ids: &HashMap<i64, usize>,
        mats: &HashMap<String, usize>,
        secs: &HashMap<String, usize>,
    ) -> Result<(), Refusal> {
        let node = |key: String, id: i64| node_index(ids, key, id);
        for (i, e) in self.elements.iter().enumerate() {
            let k = |f: &str| format!("{prefix}.elements[{i}].{f}");
            let a = node(k("nodes"), e.nodes[0])?;
            let b = node(k("nodes"), e.nodes[1])?;
            if a == b {
                return Err(Refusal::new(
                    k("nodes"),
                    format!("{:?}", e.nodes),
                    "an element needs two different nodes",
                ));
            }
            let section = *secs.get(&e.section).ok_or_else(|| {
                Refusal::new(k("section"), &e.section, "no section has this name")
            })?;
            let material = *mats.get(&e.material).ok_or_else(|| {
                Refusal::new(k("material"), &e.material, "no material has this name")
            })?;
            let kind = match e.kind {
                ExplicitElementType::Truss => ElementKind::Truss { section, material },
                ExplicitElementType::Frame => {
                    let s = &m.sections[section];
                    for (f, v) in [("Iy", s.iy), ("Iz", s.iz), ("J", s.j)] {
                        if !(v > 0.0) {
                            return Err(Refusal::new(
                                format!("{prefix}.sections[{section}].{f}"),
                                v,
                                format!("frame element {i} needs a positive {f}"),
                            ));
                        }
                    }
                    let pa = m.nodes[a].position;
                    let pb = m.nodes[b].position;
                    let d = [pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]];
                    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    let vertical = len > 0.0 && (d[1].abs() / len) > 0.999;
                    let orientation = e.orientation.unwrap_or(if vertical {
                        [1.0, 0.0, 0.0]
                    } else {
                        [0.0, 1.0, 0.0]
                    });
                    ElementKind::Frame {
                        section,
                        material,
                        orientation,
                    }
                }
            };
            m.elements.push(Element {
                nodes: [a, b],
                kind,
                group: e.group.clone().unwrap_or_else(|| "element".into()),
            });
        }
        Ok(())
    }

    /// `links`: six-DOF springs and dashpots, or a lead-rubber bearing
    /// whose linear stiffnesses (and, equivalent-linear, dashpot) they get.
    fn build_links(
        &self,
        prefix: &str,
        m: &mut FeModel,
        ids: &HashMap<i64, usize>,
    ) -> Result<(), Refusal> {
        let node = |key: String, id: i64| node_index(ids, key, id);
        for (i, l) in self.links.iter().enumerate() {
            let k = |f: &str| format!("{prefix}.links[{i}].{f}");
            let a = node(k("nodes"), l.nodes[0])?;
            let b = node(k("nodes"), l.nodes[1])?;
            let mut stiffness = l.stiffness;
            let mut damping = l.damping;
            for d in 0..6 {
                non_neg(format!("{}[{d}]", k("stiffness")), stiffness[d])?;
                non_neg(format!("{}[{d}]", k("damping")), damping[d])?;
            }
            if let Some(lrb) = &l.lrb {
                lrb.validate(&k("lrb"))?;
                stiffness[0] = lrb.linear_horizontal_stiffness();
                stiffness[2] = lrb.linear_horizontal_stiffness();
                stiffness[1] = lrb.vertical_stiffness;
                for k in &mut stiffness[3..] {
                    *k = lrb.rotational_stiffness;
                }
                m.bearings.push(BearingLink {
                    element: m.elements.len(),
                    params: *lrb,
                });
                if lrb.model == LrbModel::EquivalentLinear {
                    // The bilinear hysteresis dissipates by itself: no
                    // dashpot, no frequency.
                    let f = l.lrb_frequency_hz.ok_or_else(|| {
                        Refusal::new(
                            k("lrb_frequency_hz"),
                            "missing",
                            "an equivalent-linear LRB link needs the frequency (Hz) at which its dashpot gives ξ_eff",
                        )
                    })?;
                    pos(k("lrb_frequency_hz"), f)?;
                    let e = lrb.equivalent();
                    let c = equivalent_dashpot(
                        e.effective_stiffness,
                        e.effective_damping_ratio,
                        2.0 * std::f64::consts::PI * f,
                    );
                    damping[0] += c;
                    damping[2] += c;
                }
            }
            m.elements.push(Element {
                nodes: [a, b],
                kind: ElementKind::Link { stiffness, damping },
                group: format!("link-{}", i + 1),
            });
        }
        Ok(())
    }

    /// `masses` and `supports`: lumped masses on nodes, and the fixed DOFs
    /// by name.
    fn build_masses_supports(
        &self,
        prefix: &str,
        m: &mut FeModel,
        ids: &HashMap<i64, usize>,
    ) -> Result<(), Refusal> {
        let node = |key: String, id: i64| node_index(ids, key, id);
        for (i, lm) in self.masses.iter().enumerate() {
            let k = |f: &str| format!("{prefix}.masses[{i}].{f}");
            let n = node(k("node"), lm.node)?;
            non_neg(k("mass"), lm.mass)?;
            for d in 0..3 {
                non_neg(format!("{}[{d}]", k("inertia")), lm.inertia[d])?;
            }
            m.masses.push(LumpedMass {
                node: n,
                mass: lm.mass,
                inertia: lm.inertia,
            });
        }
        for (i, s) in self.supports.iter().enumerate() {
            let k = |f: &str| format!("{prefix}.supports[{i}].{f}");
            let n = node(k("node"), s.node)?;
            let mut fixed = [false; 6];
            for name in &s.fixed {
                match name.as_str() {
                    "all" => fixed = [true; 6],
                    "pin" => fixed[..3].iter_mut().for_each(|f| *f = true),
                    other => match DOF_NAMES.iter().position(|d| *d == other) {
                        Some(d) => fixed[d] = true,
                        None => {
                            return Err(Refusal::new(
                                k("fixed"),
                                other,
                                "expected ux, uy, uz, rx, ry, rz, pin or all",
                            ));
                        }
                    },
                }
            }
            m.supports.push(Support { node: n, fixed });
        }
        Ok(())
    }

    /// `rails` and `midspan_nodes`: each rail's nodes in increasing x,
    /// joined by frame elements, on a line that `midspan_nodes` names.
    fn build_rails(
        &self,
        prefix: &str,
        m: &mut FeModel,
        ids: &HashMap<i64, usize>,
    ) -> Result<(), Refusal> {
        let node = |key: String, id: i64| node_index(ids, key, id);
        for (i, r) in self.rails.iter().enumerate() {
            let k = |f: &str| format!("{prefix}.rails[{i}].{f}");
            if r.line == 0 {
                return Err(Refusal::new(k("line"), r.line, "lines are numbered from 1"));
            }
            let nodes = r
                .nodes
                .iter()
                .map(|&id| node(k("nodes"), id))
                .collect::<Result<Vec<_>, _>>()?;
            if nodes.len() < 2 {
                return Err(Refusal::new(
                    k("nodes"),
                    format!("{:?}", r.nodes),
                    "a rail needs at least two nodes",
                ));
            }
            for w in nodes.windows(2) {
                if m.nodes[w[1]].position[0] <= m.nodes[w[0]].position[0] {
                    return Err(Refusal::new(
                        k("nodes"),
                        format!("{:?}", r.nodes),
                        "rail nodes must have increasing x",
                    ));
                }
                let joined = m.elements.iter().any(|e| {
                    matches!(e.kind, ElementKind::Frame { .. })
                        && (e.nodes == [w[0], w[1]] || e.nodes == [w[1], w[0]])
                });
                if !joined {
                    return Err(Refusal::new(
                        k("nodes"),
                        format!("{} – {}", m.nodes[w[0]].id, m.nodes[w[1]].id),
                        "consecutive rail nodes must be joined by a frame element",
                    ));
                }
            }
            m.rails.push(Rail {
                line: r.line,
                side: r.side,
                nodes,
            });
        }
        for (i, &id) in self.midspan_nodes.iter().enumerate() {
            m.midspan_nodes
                .push(node(format!("{prefix}.midspan_nodes[{i}]"), id)?);
        }
        let lines = m.midspan_nodes.len() as u32;
        for (i, r) in m.rails.iter().enumerate() {
            if r.line > lines {
                return Err(Refusal::new(
                    format!("{prefix}.rails[{i}].line"),
                    r.line,
                    format!("midspan_nodes names {lines} line(s)"),
                ));
            }
        }
        Ok(())
    }
}

/// The index of the node with this id, or a refusal naming `key`.
fn node_index(ids: &HashMap<i64, usize>, key: String, id: i64) -> Result<usize, Refusal> {
    ids.get(&id)
        .copied()
        .ok_or_else(|| Refusal::new(key, id, "no node has this id"))
}
