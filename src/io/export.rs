//! The assembled model as JSON, for checking in another finite-element
//! program.

use serde_json::{Value, json};

use crate::model::assembly::Assembled;
use crate::model::fe::{DOF_NAMES, ElementKind, FeModel};

/// The model as a JSON document: nodes, materials, sections, elements with
/// their section and material, links, masses, supports, rails and the DOF
/// count. Node references are the node ids.
pub fn model_json(model: &FeModel, assembled: &Assembled) -> Value {
    let id = |n: usize| model.nodes[n].id;
    let nodes: Vec<Value> = model
        .nodes
        .iter()
        .map(|n| json!({"id": n.id, "x": n.position[0], "y": n.position[1], "z": n.position[2]}))
        .collect();
    let materials: Vec<Value> = model
        .materials
        .iter()
        .map(|m| json!({"name": m.name, "E_pa": m.youngs_modulus, "G_pa": m.shear_modulus, "density_kg_m3": m.density}))
        .collect();
    let sections: Vec<Value> = model
        .sections
        .iter()
        .map(|s| {
            json!({"name": s.name, "A_m2": s.area, "Iy_m4": s.iy, "Iz_m4": s.iz, "J_m4": s.j,
                   "extra_mass_per_length_kg_m": s.extra_mass_per_length})
        })
        .collect();
    let mut elements = Vec::new();
    let mut links = Vec::new();
    for (i, e) in model.elements.iter().enumerate() {
        let ns = [id(e.nodes[0]), id(e.nodes[1])];
        match &e.kind {
            ElementKind::Frame { section, material, orientation } => elements.push(json!({
                "index": i + 1, "type": "frame", "nodes": ns, "group": e.group,
                "section": model.sections[*section].name, "material": model.materials[*material].name,
                "orientation": orientation,
            })),
            ElementKind::Truss { section, material } => elements.push(json!({
                "index": i + 1, "type": "truss", "nodes": ns, "group": e.group,
                "section": model.sections[*section].name, "material": model.materials[*material].name,
            })),
            ElementKind::Link { stiffness, damping } => {
                let mut link = json!({
                    "index": i + 1, "nodes": ns, "group": e.group,
                    "stiffness": stiffness, "damping": damping, "dofs": DOF_NAMES,
                });
                // A lead rubber bearing: its model and bilinear parameters
                // (docs/DESIGN.md §3.1), so that another program can
                // rebuild the hysteresis. With `bilinear` the horizontal
                // `stiffness` is K_u and the horizontal `damping` the
                // −β K_u that takes the bearing out of the Rayleigh
                // damping.
                if let Some(b) = model.bearings.iter().find(|b| b.element == i) {
                    let p = &b.params;
                    link["bearing"] = json!({
                        "model": p.model.name(),
                        "elastic_stiffness_K_u_n_m": p.elastic_stiffness,
                        "post_yield_stiffness_K_d_n_m": p.post_yield_stiffness,
                        "characteristic_strength_Q_d_n": p.characteristic_strength,
                        "yield_displacement_D_y_m": p.law().yield_displacement(),
                        "yield_surface": "circular (x, z coupled)",
                        "design_displacement_D_m": p.design_displacement,
                        "displacement_capacity_m": p.displacement_capacity(),
                    });
                }
                links.push(link);
            }
        }
    }
    let masses: Vec<Value> = model
        .masses
        .iter()
        .map(|m| json!({"node": id(m.node), "mass_kg": m.mass, "inertia_kg_m2": m.inertia}))
        .collect();
    let supports: Vec<Value> = model
        .supports
        .iter()
        .map(|s| {
            let fixed: Vec<&str> = (0..6)
                .filter(|&d| s.fixed[d])
                .map(|d| DOF_NAMES[d])
                .collect();
            json!({"node": id(s.node), "fixed": fixed})
        })
        .collect();
    let rails: Vec<Value> = model
        .rails
        .iter()
        .map(|r| json!({"line": r.line, "side": r.side, "nodes": r.nodes.iter().map(|&n| id(n)).collect::<Vec<_>>()}))
        .collect();
    json!({
        "description": model.description,
        "units": "SI: m, kg, s, N, Pa; x along the bridge, y up, z lateral",
        "span_m": model.span,
        "dofs": assembled.dof_map.len(),
        "nodes": nodes,
        "materials": materials,
        "sections": sections,
        "elements": elements,
        "links": links,
        "masses": masses,
        "supports": supports,
        "rails": rails,
        "midspan_nodes": model.midspan_nodes.iter().map(|&n| id(n)).collect::<Vec<_>>(),
        "chord_supports": model.chord_supports.iter().map(|c| c.iter().map(|&(n, w)| json!({"node": id(n), "weight": w})).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "damping": {"ratio": model.damping_ratio, "anchor": model.damping_anchor},
    })
}
