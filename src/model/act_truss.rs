//! The parametric truss bridge of the automated container terminal
//! (`model = "act-truss"`, docs/DESIGN.md §3.1).
//!
//! Layout (a deck truss; x along the track, y up, z lateral):
//! - two Warren main trusses with verticals at z = ±`truss_spacing`/2, of
//!   `panels` panels and depth `depth`, bottom chord at y =
//!   `column_height`; chords are frames, webs are truss bars;
//! - at every top-chord panel point a cross beam (frame) spans between the
//!   two trusses; two lines (track centres at z = ∓`line_spacing`/2, line 1
//!   at negative z) each have two rails on stringers (frames, subdivided
//!   `stringer_elements_per_panel` times per panel) carried by the cross
//!   beams; deck plates and rails are carried as non-structural mass on the
//!   stringers;
//! - X lateral bracing in the top and bottom chord planes, bottom struts
//!   and cross-frame diagonals at every panel point;
//! - a column brace (frame, fixed at the ground) of height `column_height`
//!   under each truss end, the two at each end tied by a cap beam;
//! - `support = "rigid"`: the truss end node is the column top (welded or
//!   bolted); `support = "lrb"`: a lead rubber bearing (equivalent linear
//!   link, [`LrbParams`]) joins the column top and the truss end.
//!
//! Default sections were calibrated (see the README) so that two default
//! container vehicles at mid-span deflect it about 10 mm, the first lateral
//! (sway) mode of the rigid bridge lies near 2 Hz and the first vertical
//! bending mode between 4 and 8 Hz.

use serde::{Deserialize, Serialize};

use super::bearing::LrbParams;
use super::fe::{
    BearingLink, DampingAnchor, Element, ElementKind, FeModel, Material, Rail, RailSide, Section,
    Support,
};
use crate::error::Refusal;

/// How the truss sits on its column braces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SupportType {
    /// Braces welded or bolted to the truss.
    #[default]
    Rigid,
    /// Each brace–truss connection is a lead rubber bearing.
    Lrb,
}

impl SupportType {
    /// The name used in input and outputs.
    pub fn name(self) -> &'static str {
        match self {
            SupportType::Rigid => "rigid",
            SupportType::Lrb => "lrb",
        }
    }
}

/// Section constants of a member.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectionProps {
    /// Area A (m²).
    pub area: f64,
    /// Second moment I_y about the local y axis (m⁴); for horizontal members
    /// local y is vertical, so I_y governs lateral bending.
    #[serde(default)]
    pub iy: f64,
    /// Second moment I_z about the local z axis (m⁴); vertical bending of
    /// horizontal members.
    #[serde(default)]
    pub iz: f64,
    /// Torsion constant J (m⁴).
    #[serde(default)]
    pub j: f64,
}

impl SectionProps {
    const fn new(area: f64, iy: f64, iz: f64, j: f64) -> Self {
        Self { area, iy, iz, j }
    }
}

/// Parameters of the act-truss bridge. Every key is optional; defaults in
/// brackets.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActTrussParams {
    /// `rigid` or `lrb` [rigid].
    pub support: SupportType,
    /// Span L (m) [32.4], also the basis of the L/900 and L/1800 limits.
    pub span: f64,
    /// Number of truss panels, even [12] (panel length 2.7 m).
    pub panels: usize,
    /// Truss depth between chord axes (m) [3.0].
    pub depth: f64,
    /// Distance between the two main trusses (m) [7.0].
    pub truss_spacing: f64,
    /// Distance between the two track centres (m) [4.0].
    pub line_spacing: f64,
    /// Distance between the wheel–rail contact points of a wheelset (m)
    /// [1.493: gauge 1.435 m plus a rail-head width].
    pub contact_point_distance: f64,
    /// Height of the column braces, ground to bearing (m) [10.0].
    pub column_height: f64,
    /// Frame elements per column [4].
    pub column_elements: usize,
    /// Stringer elements per panel [2].
    pub stringer_elements_per_panel: usize,
    /// Subdivide every frame member this many times more [1]; used to build
    /// refined models (e.g. 16 gives about 22,000 DOFs).
    pub mesh_refinement: usize,
    /// Young's modulus of steel (Pa) [2.06e11].
    pub youngs_modulus: f64,
    /// Shear modulus of steel (Pa) [7.9e10].
    pub shear_modulus: f64,
    /// Density of steel (kg/m³) [7850].
    pub density: f64,
    /// Deck (plates, grating, walkways) mass for the whole width (kg/m)
    /// [1500], carried on the stringers.
    pub deck_mass_per_length: f64,
    /// Mass of one rail (kg/m) [63.7, a QU80 crane rail].
    pub rail_mass_per_length: f64,
    /// Top chords [box 400×400×35 mm].
    pub top_chord: SectionProps,
    /// Bottom chords [box 400×400×35 mm].
    pub bottom_chord: SectionProps,
    /// Verticals (truss bars) [A = 0.008 m²].
    pub vertical: SectionProps,
    /// Diagonals (truss bars) [A = 0.016 m²].
    pub diagonal: SectionProps,
    /// Cross beams [welded I 700 mm].
    pub cross_beam: SectionProps,
    /// Stringers [welded I 500 mm].
    pub stringer: SectionProps,
    /// Lateral bracing, struts and cross-frame diagonals (truss bars)
    /// [A = 0.004 m²].
    pub bracing: SectionProps,
    /// Column braces [box 750×750×20 mm].
    pub column: SectionProps,
    /// Cap beams tying the column tops [box 600×600×20 mm].
    pub cap_beam: SectionProps,
    /// Lead rubber bearings (used with `support = "lrb"`).
    pub lrb: LrbParams,
    /// Rayleigh damping ratio at the lowest mode and the first vertical
    /// mode [0.02, steel].
    pub damping_ratio: f64,
}

impl Default for ActTrussParams {
    fn default() -> Self {
        Self {
            support: SupportType::Rigid,
            span: 32.4,
            panels: 12,
            depth: 3.0,
            truss_spacing: 7.0,
            line_spacing: 4.0,
            contact_point_distance: 1.493,
            column_height: 10.0,
            column_elements: 4,
            stringer_elements_per_panel: 2,
            mesh_refinement: 1,
            youngs_modulus: 2.06e11,
            shear_modulus: 7.9e10,
            density: 7850.0,
            deck_mass_per_length: 1500.0,
            rail_mass_per_length: 63.7,
            top_chord: SectionProps::new(0.0511, 1.145e-3, 1.145e-3, 1.70e-3),
            bottom_chord: SectionProps::new(0.0511, 1.145e-3, 1.145e-3, 1.70e-3),
            vertical: SectionProps::new(0.008, 0.0, 0.0, 0.0),
            diagonal: SectionProps::new(0.016, 0.0, 0.0, 0.0),
            cross_beam: SectionProps::new(0.020, 1.0e-4, 1.6e-3, 2.0e-6),
            stringer: SectionProps::new(0.012, 3.0e-5, 5.0e-4, 1.0e-6),
            bracing: SectionProps::new(0.004, 0.0, 0.0, 0.0),
            column: SectionProps::new(0.0584, 5.19e-3, 5.19e-3, 7.78e-3),
            cap_beam: SectionProps::new(0.0464, 2.6e-3, 2.6e-3, 4.0e-3),
            lrb: LrbParams::default(),
            damping_ratio: 0.02,
        }
    }
}

/// Indices of the sections the generator creates.
mod sec {
    pub const TOP: usize = 0;
    pub const BOTTOM: usize = 1;
    pub const VERTICAL: usize = 2;
    pub const DIAGONAL: usize = 3;
    pub const CROSS: usize = 4;
    pub const STRINGER: usize = 5;
    pub const BRACING: usize = 6;
    pub const COLUMN: usize = 7;
    pub const CAP: usize = 8;
}

impl ActTrussParams {
    /// Check every value, naming keys under `prefix` (e.g. `case.bridge`).
    pub fn validate(&self, prefix: &str) -> Result<(), Refusal> {
        let k = |name: &str| format!("{prefix}.{name}");
        for (name, v) in [
            ("span", self.span),
            ("depth", self.depth),
            ("truss_spacing", self.truss_spacing),
            ("line_spacing", self.line_spacing),
            ("contact_point_distance", self.contact_point_distance),
            ("column_height", self.column_height),
            ("youngs_modulus", self.youngs_modulus),
            ("shear_modulus", self.shear_modulus),
            ("density", self.density),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Refusal::new(k(name), v, "must be positive and finite"));
            }
        }
        for (name, v) in [
            ("deck_mass_per_length", self.deck_mass_per_length),
            ("rail_mass_per_length", self.rail_mass_per_length),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(Refusal::new(k(name), v, "must be zero or positive (kg/m)"));
            }
        }
        if self.panels < 2 || !self.panels.is_multiple_of(2) || self.panels > 400 {
            return Err(Refusal::new(
                k("panels"),
                self.panels,
                "must be even (a panel point at mid-span), 2 to 400",
            ));
        }
        for (name, v) in [
            ("column_elements", self.column_elements),
            (
                "stringer_elements_per_panel",
                self.stringer_elements_per_panel,
            ),
            ("mesh_refinement", self.mesh_refinement),
        ] {
            if !(1..=200).contains(&v) {
                return Err(Refusal::new(k(name), v, "must be between 1 and 200"));
            }
        }
        let half_line = self.line_spacing / 2.0;
        let outer_rail = half_line + self.contact_point_distance / 2.0;
        if outer_rail >= self.truss_spacing / 2.0 || self.contact_point_distance / 2.0 >= half_line
        {
            return Err(Refusal::new(
                k("line_spacing"),
                self.line_spacing,
                format!(
                    "the rails (contact points ±{:.3} m about each track centre) must lie between the trusses (±{:.3} m) and not cross the centre line",
                    self.contact_point_distance / 2.0,
                    self.truss_spacing / 2.0
                ),
            ));
        }
        let frames = [
            ("top_chord", self.top_chord),
            ("bottom_chord", self.bottom_chord),
            ("cross_beam", self.cross_beam),
            ("stringer", self.stringer),
            ("column", self.column),
            ("cap_beam", self.cap_beam),
        ];
        for (name, s) in frames {
            for (f, v) in [("area", s.area), ("iy", s.iy), ("iz", s.iz), ("j", s.j)] {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(Refusal::new(
                        format!("{}.{f}", k(name)),
                        v,
                        "must be positive and finite",
                    ));
                }
            }
        }
        for (name, s) in [
            ("vertical", self.vertical),
            ("diagonal", self.diagonal),
            ("bracing", self.bracing),
        ] {
            if !(s.area > 0.0 && s.area.is_finite()) {
                return Err(Refusal::new(
                    format!("{}.area", k(name)),
                    s.area,
                    "must be positive and finite",
                ));
            }
        }
        if !(0.0..1.0).contains(&self.damping_ratio) {
            return Err(Refusal::new(
                k("damping_ratio"),
                self.damping_ratio,
                "must lie in [0, 1)",
            ));
        }
        if self.support == SupportType::Lrb {
            self.lrb.validate(&k("lrb"))?;
        }
        Ok(())
    }

    /// z of the track centre of a line (1-based): line 1 at −line_spacing/2.
    pub fn line_centre_z(&self, line: u32) -> f64 {
        if line == 1 {
            -self.line_spacing / 2.0
        } else {
            self.line_spacing / 2.0
        }
    }

    /// Build the model. With LRBs the bearing dashpots are left at zero; the
    /// caller sets them once the isolated mode's frequency is known
    /// ([`set_lrb_dashpots`]).
    pub fn build(&self) -> FeModel {
        let mut b = Builder {
            m: FeModel::default(),
        };
        let p = self;
        b.m.description = format!(
            "act-truss: {} supports, span {} m, {} panels, depth {} m",
            p.support.name(),
            p.span,
            p.panels,
            p.depth
        );
        b.m.span = p.span;
        b.m.damping_ratio = p.damping_ratio;
        b.m.damping_anchor = DampingAnchor::LowestAndFirstVertical;
        b.m.materials.push(Material {
            name: "steel".into(),
            youngs_modulus: p.youngs_modulus,
            shear_modulus: p.shear_modulus,
            density: p.density,
        });
        let stringer_extra = p.deck_mass_per_length / 4.0 + p.rail_mass_per_length;
        for (name, s, extra) in [
            ("top-chord", p.top_chord, 0.0),
            ("bottom-chord", p.bottom_chord, 0.0),
            ("vertical", p.vertical, 0.0),
            ("diagonal", p.diagonal, 0.0),
            ("cross-beam", p.cross_beam, 0.0),
            ("stringer", p.stringer, stringer_extra),
            ("bracing", p.bracing, 0.0),
            ("column", p.column, 0.0),
            ("cap-beam", p.cap_beam, 0.0),
        ] {
            b.m.sections.push(Section {
                name: name.into(),
                area: s.area,
                iy: s.iy,
                iz: s.iz,
                j: s.j,
                extra_mass_per_length: extra,
            });
        }
        let g = self.geometry();
        // Panel-point nodes of both trusses.
        let mut bot = [vec![], vec![]];
        let mut top = [vec![], vec![]];
        for t in 0..2 {
            for i in 0..=g.np {
                let x = g.dx * i as f64;
                bot[t].push(b.m.add_node([x, g.y_bot, g.zt[t]]));
                top[t].push(b.m.add_node([x, g.y_top, g.zt[t]]));
            }
        }
        // In this order, so the node and element numbering is the one the
        // committed results were computed with.
        self.build_deck(&mut b, &g, &top);
        self.build_chord_supports(&mut b, &g, &bot);
        self.build_trusses(&mut b, &g, &bot, &top);
        self.build_supports(&mut b, &g, &bot);
        b.m
    }

    /// The dimensions the members are laid out on.
    fn geometry(&self) -> Geometry {
        let p = self;
        Geometry {
            r: p.mesh_refinement,
            np: p.panels,
            dx: p.span / p.panels as f64,
            y_bot: p.column_height,
            y_top: p.column_height + p.depth,
            zt: [-p.truss_spacing / 2.0, p.truss_spacing / 2.0],
        }
    }

    /// Cross beams at each panel point through the rail and track-centre
    /// deck nodes, the stringers (rails) between them, and each line's
    /// mid-span reference node.
    fn build_deck(&self, b: &mut Builder, g: &Geometry, top: &[Vec<usize>; 2]) {
        let p = self;
        let (r, np, dx, y_top) = (g.r, g.np, g.dx, g.y_top);
        let horiz = [0.0, 1.0, 0.0];
        // Deck positions across: trusses, rails and track centres.
        let half_c = p.contact_point_distance / 2.0;
        // (z, the rail there if any, the track centre there if any)
        type DeckPosition = (f64, Option<(u32, RailSide)>, Option<u32>);
        let mut zs: Vec<DeckPosition> = Vec::new();
        for line in [1u32, 2] {
            let zc = p.line_centre_z(line);
            zs.push((zc - half_c, Some((line, RailSide::Left)), None));
            zs.push((zc, None, Some(line)));
            zs.push((zc + half_c, Some((line, RailSide::Right)), None));
        }
        zs.sort_by(|a, c| a.0.total_cmp(&c.0));
        // Cross beams at each panel point; remember the deck nodes.
        let mut deck_nodes: Vec<Vec<usize>> = vec![vec![]; zs.len()];
        for i in 0..=np {
            let x = dx * i as f64;
            let mut chain = vec![top[0][i]];
            for (k, z) in zs.iter().enumerate() {
                let n = b.m.add_node([x, y_top, z.0]);
                deck_nodes[k].push(n);
                chain.push(n);
            }
            chain.push(top[1][i]);
            for w in chain.windows(2) {
                b.frame_chain(w[0], w[1], r, sec::CROSS, horiz, "cross-beam");
            }
        }
        // Stringers (rails) and the mid-span reference nodes of each line.
        let mut midspan = [0usize; 2];
        for (k, z) in zs.iter().enumerate() {
            if let Some(line) = z.2 {
                midspan[line as usize - 1] = deck_nodes[k][np / 2];
            }
            let Some((line, side)) = z.1 else { continue };
            let mut rail_nodes = vec![deck_nodes[k][0]];
            for i in 0..np {
                let chain = b.frame_chain(
                    deck_nodes[k][i],
                    deck_nodes[k][i + 1],
                    p.stringer_elements_per_panel * r,
                    sec::STRINGER,
                    horiz,
                    "stringer",
                );
                rail_nodes.extend_from_slice(&chain[1..]);
            }
            b.m.rails.push(Rail {
                line,
                side,
                nodes: rail_nodes,
            });
        }
        b.m.rails
            .sort_by_key(|rl| (rl.line, rl.side == RailSide::Right));
        b.m.midspan_nodes = midspan.to_vec();
    }

    /// Each line's chord supports: the bottom-chord ends, weighted across
    /// to the line's track centre.
    fn build_chord_supports(&self, b: &mut Builder, g: &Geometry, bot: &[Vec<usize>; 2]) {
        let p = self;
        let (np, zt) = (g.np, g.zt);
        // The chord of each line: the truss ends over the bearings (or
        // column tops), interpolated across to the line's track centre,
        // each end with weight ½ (the mid-span node is at L/2).
        b.m.chord_supports = (1..=2u32)
            .map(|line| {
                let zl = p.line_centre_z(line);
                let s = (zl - zt[0]) / (zt[1] - zt[0]);
                let mut w = Vec::new();
                for i in [0usize, np] {
                    w.push((bot[0][i], 0.5 * (1.0 - s)));
                    w.push((bot[1][i], 0.5 * s));
                }
                w
            })
            .collect();
    }

    /// The two main Warren trusses (chords, diagonals, verticals) and the
    /// lateral bracing, struts and cross frames between them.
    fn build_trusses(
        &self,
        b: &mut Builder,
        g: &Geometry,
        bot: &[Vec<usize>; 2],
        top: &[Vec<usize>; 2],
    ) {
        let (r, np) = (g.r, g.np);
        let horiz = [0.0, 1.0, 0.0];
        // Main trusses.
        for t in 0..2 {
            for i in 0..np {
                b.frame_chain(top[t][i], top[t][i + 1], r, sec::TOP, horiz, "top-chord");
                b.frame_chain(
                    bot[t][i],
                    bot[t][i + 1],
                    r,
                    sec::BOTTOM,
                    horiz,
                    "bottom-chord",
                );
                // Warren diagonals, symmetric about mid-span.
                let (a, c) = if i < np / 2 {
                    if i % 2 == 0 {
                        (bot[t][i], top[t][i + 1])
                    } else {
                        (top[t][i], bot[t][i + 1])
                    }
                } else if (np - 1 - i).is_multiple_of(2) {
                    (top[t][i], bot[t][i + 1])
                } else {
                    (bot[t][i], top[t][i + 1])
                };
                b.truss(a, c, sec::DIAGONAL, "diagonal");
            }
            for i in 0..=np {
                b.truss(bot[t][i], top[t][i], sec::VERTICAL, "vertical");
            }
        }
        // Lateral bracing (X in each panel, top and bottom), struts and
        // cross frames.
        for i in 0..np {
            b.truss(top[0][i], top[1][i + 1], sec::BRACING, "top-bracing");
            b.truss(top[1][i], top[0][i + 1], sec::BRACING, "top-bracing");
            b.truss(bot[0][i], bot[1][i + 1], sec::BRACING, "bottom-bracing");
            b.truss(bot[1][i], bot[0][i + 1], sec::BRACING, "bottom-bracing");
        }
        for i in 0..=np {
            b.truss(bot[0][i], bot[1][i], sec::BRACING, "bottom-strut");
            let (a, c) = if i.is_multiple_of(2) {
                (bot[0][i], top[1][i])
            } else {
                (bot[1][i], top[0][i])
            };
            b.truss(a, c, sec::BRACING, "cross-frame");
        }
    }

    /// Fixed column bases, columns, cap beams and, on LRB supports, the
    /// bearing links between column heads and the bottom chords.
    fn build_supports(&self, b: &mut Builder, g: &Geometry, bot: &[Vec<usize>; 2]) {
        let p = self;
        let (r, np, dx, y_bot, zt) = (g.r, g.np, g.dx, g.y_bot, g.zt);
        let horiz = [0.0, 1.0, 0.0];
        // Column braces, cap beams and bearings.
        for (end, i) in [(0usize, 0usize), (1, np)] {
            let x = dx * i as f64;
            let mut heads = [0usize; 2];
            for t in 0..2 {
                let base = b.m.add_node([x, 0.0, zt[t]]);
                b.m.supports.push(Support {
                    node: base,
                    fixed: [true; 6],
                });
                let head = match p.support {
                    SupportType::Rigid => bot[t][i],
                    SupportType::Lrb => b.m.add_node([x, y_bot, zt[t]]),
                };
                b.frame_chain(
                    base,
                    head,
                    p.column_elements * r,
                    sec::COLUMN,
                    [1.0, 0.0, 0.0],
                    "column",
                );
                if p.support == SupportType::Lrb {
                    let k_h = p.lrb.linear_horizontal_stiffness();
                    let kr = p.lrb.rotational_stiffness;
                    b.m.bearings.push(BearingLink {
                        element: b.m.elements.len(),
                        params: p.lrb,
                    });
                    b.m.elements.push(Element {
                        nodes: [head, bot[t][i]],
                        kind: ElementKind::Link {
                            stiffness: [k_h, p.lrb.vertical_stiffness, k_h, kr, kr, kr],
                            damping: [0.0; 6],
                        },
                        group: format!("lrb-{}", end * 2 + t + 1),
                    });
                }
                heads[t] = head;
            }
            b.frame_chain(heads[0], heads[1], 2 * r, sec::CAP, horiz, "cap-beam");
        }
    }
}

/// Give every LRB link the equivalent dashpot c = 2 ξ_eff K_eff / ω in its
/// horizontal directions, where ω is the isolated (lowest lateral) mode's
/// circular frequency (docs/DESIGN.md §3.1).
pub fn set_lrb_dashpots(model: &mut FeModel, lrb: &LrbParams, isolated_omega: f64) {
    let e = lrb.equivalent();
    let c = super::bearing::equivalent_dashpot(
        e.effective_stiffness,
        e.effective_damping_ratio,
        isolated_omega,
    );
    for el in &mut model.elements {
        if el.group.starts_with("lrb-")
            && let ElementKind::Link { damping, .. } = &mut el.kind
        {
            damping[0] = c;
            damping[2] = c;
        }
    }
}

/// The layout dimensions of the act-truss, derived from its parameters.
struct Geometry {
    /// Mesh refinement: elements per member.
    r: usize,
    /// Panels along the span.
    np: usize,
    /// Panel length (m).
    dx: f64,
    /// Height of the bottom chords (m).
    y_bot: f64,
    /// Height of the top chords and deck (m).
    y_top: f64,
    /// z of the two trusses (m).
    zt: [f64; 2],
}

struct Builder {
    m: FeModel,
}

impl Builder {
    /// A straight member from node a to node c in `n` frame elements; returns
    /// the chain of nodes including both ends.
    fn frame_chain(
        &mut self,
        a: usize,
        c: usize,
        n: usize,
        section: usize,
        orientation: [f64; 3],
        group: &str,
    ) -> Vec<usize> {
        let pa = self.m.nodes[a].position;
        let pc = self.m.nodes[c].position;
        let mut chain = vec![a];
        for s in 1..n {
            let f = s as f64 / n as f64;
            chain.push(self.m.add_node([
                pa[0] + f * (pc[0] - pa[0]),
                pa[1] + f * (pc[1] - pa[1]),
                pa[2] + f * (pc[2] - pa[2]),
            ]));
        }
        chain.push(c);
        for w in chain.windows(2) {
            self.m.elements.push(Element {
                nodes: [w[0], w[1]],
                kind: ElementKind::Frame {
                    section,
                    material: 0,
                    orientation,
                },
                group: group.into(),
            });
        }
        chain
    }

    fn truss(&mut self, a: usize, c: usize, section: usize, group: &str) {
        self.m.elements.push(Element {
            nodes: [a, c],
            kind: ElementKind::Truss {
                section,
                material: 0,
            },
            group: group.into(),
        });
    }
}
