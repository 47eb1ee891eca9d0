//! Assembly of the global stiffness, mass and damping matrices, and the
//! numbering of equations (free DOFs). Assembly is separate from solving.

use faer::sparse::{SparseColMat, Triplet};

use super::elements::{
    ElementIssue, FrameProperties, Mat12, frame_matrices, link_matrix, truss_matrices,
};
use super::fe::{DOF_NAMES, DOFS_PER_NODE, ElementKind, FeModel};
use crate::error::{Result, VbcvError};

/// Sparse symmetric matrix, both triangles stored.
pub type SparseSym = SparseColMat<usize, f64>;

/// Map between nodal DOFs and equation numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct DofMap {
    /// For each nodal DOF (`node * 6 + dof`), its equation, or `None` when the
    /// DOF is restrained or inactive (rotations of nodes that only truss bars
    /// or translational links reach carry neither stiffness nor mass).
    pub equation: Vec<Option<usize>>,
    /// For each equation, its `(node, dof)`.
    pub dofs: Vec<(usize, usize)>,
}

impl DofMap {
    /// Number of equations.
    pub fn len(&self) -> usize {
        self.dofs.len()
    }

    /// True when there are no equations.
    pub fn is_empty(&self) -> bool {
        self.dofs.is_empty()
    }

    /// The equation of a node's DOF.
    pub fn eq(&self, node: usize, dof: usize) -> Option<usize> {
        self.equation
            .get(node * DOFS_PER_NODE + dof)
            .copied()
            .flatten()
    }
}

/// The assembled model: equations and matrices over the free DOFs.
#[derive(Clone, Debug)]
pub struct Assembled {
    /// Equation numbering.
    pub dof_map: DofMap,
    /// Stiffness K (N/m, …).
    pub stiffness: SparseSym,
    /// Mass M (kg, …), consistent.
    pub mass: SparseSym,
    /// Discrete dampers of the links (bearings), N·s/m; Rayleigh damping is
    /// applied in modal coordinates.
    pub link_damping: SparseSym,
}

/// Frame properties of a frame element of the model.
pub fn frame_properties(model: &FeModel, section: usize, material: usize) -> FrameProperties {
    let s = &model.sections[section];
    let m = &model.materials[material];
    FrameProperties {
        ea: m.youngs_modulus * s.area,
        eiy: m.youngs_modulus * s.iy,
        eiz: m.youngs_modulus * s.iz,
        gj: m.shear_modulus * s.j,
        mass_per_length: m.density * s.area + s.extra_mass_per_length,
        polar_inertia_per_length: m.density * (s.iy + s.iz),
    }
}

/// Element matrices (stiffness, mass, damping) in global axes over the two
/// nodes' 12 DOFs.
pub fn element_matrices(model: &FeModel, index: usize) -> Result<(Mat12, Mat12, Option<Mat12>)> {
    let e = &model.elements[index];
    let p1 = model.nodes[e.nodes[0]].position;
    let p2 = model.nodes[e.nodes[1]].position;
    let issue = |i: ElementIssue| VbcvError::Invalid {
        file: "<model>".into(),
        key: format!(
            "element {} ({}, {} – {})",
            index + 1,
            e.group,
            model.node_label(e.nodes[0]),
            model.node_label(e.nodes[1])
        ),
        value: format!("{:?}", e.kind),
        reason: match i {
            ElementIssue::ZeroLength => {
                "the two nodes coincide; a frame or truss needs a length".into()
            }
            ElementIssue::OrientationParallel => {
                "the orientation vector is parallel to the member".into()
            }
        },
    };
    match &e.kind {
        ElementKind::Frame {
            section,
            material,
            orientation,
        } => {
            let p = frame_properties(model, *section, *material);
            let (k, m) = frame_matrices(&p, p1, p2, *orientation).map_err(issue)?;
            Ok((k, m, None))
        }
        ElementKind::Truss { section, material } => {
            let s = &model.sections[*section];
            let mat = &model.materials[*material];
            let (k, m) = truss_matrices(
                mat.youngs_modulus * s.area,
                mat.density * s.area + s.extra_mass_per_length,
                p1,
                p2,
            )
            .map_err(issue)?;
            Ok((k, m, None))
        }
        ElementKind::Link { stiffness, damping } => {
            let c = if damping.iter().any(|&c| c != 0.0) {
                Some(link_matrix(damping))
            } else {
                None
            };
            Ok((link_matrix(stiffness), Mat12::zeros(), c))
        }
    }
}

/// Number the equations: supports fix DOFs; rotations of nodes that no frame
/// element, rotational link or rotary inertia reaches are inactive.
pub fn number_dofs(model: &FeModel) -> DofMap {
    let n = model.nodes.len();
    let mut rot_active = vec![false; n];
    for e in &model.elements {
        match &e.kind {
            ElementKind::Frame { .. } => {
                rot_active[e.nodes[0]] = true;
                rot_active[e.nodes[1]] = true;
            }
            ElementKind::Link { stiffness, .. } => {
                if stiffness[3..].iter().any(|&k| k != 0.0) {
                    rot_active[e.nodes[0]] = true;
                    rot_active[e.nodes[1]] = true;
                }
            }
            ElementKind::Truss { .. } => {}
        }
    }
    for m in &model.masses {
        if m.inertia.iter().any(|&j| j != 0.0) {
            rot_active[m.node] = true;
        }
    }
    let mut fixed = vec![false; n * DOFS_PER_NODE];
    for s in &model.supports {
        for d in 0..DOFS_PER_NODE {
            if s.fixed[d] {
                fixed[s.node * DOFS_PER_NODE + d] = true;
            }
        }
    }
    let mut equation = vec![None; n * DOFS_PER_NODE];
    let mut dofs = Vec::new();
    for node in 0..n {
        for d in 0..DOFS_PER_NODE {
            let g = node * DOFS_PER_NODE + d;
            if fixed[g] || (d >= 3 && !rot_active[node]) {
                continue;
            }
            equation[g] = Some(dofs.len());
            dofs.push((node, d));
        }
    }
    DofMap { equation, dofs }
}

/// Name an equation for messages: "node 12 at (…) uy".
pub fn dof_label(model: &FeModel, map: &DofMap, eq: usize) -> String {
    let (node, d) = map.dofs[eq];
    format!("{} {}", model.node_label(node), DOF_NAMES[d])
}

fn to_sparse(n: usize, t: &[Triplet<usize, usize, f64>]) -> Result<SparseSym> {
    SparseColMat::try_new_from_triplets(n, n, t)
        .map_err(|e| VbcvError::eigen(format!("sparse assembly: {e:?}")))
}

/// Assemble K, M and the link damping over the free DOFs.
pub fn assemble(model: &FeModel) -> Result<Assembled> {
    let dof_map = number_dofs(model);
    let n = dof_map.len();
    let mut kt = Vec::new();
    let mut mt = Vec::new();
    let mut ct = Vec::new();
    for index in 0..model.elements.len() {
        let (k, m, c) = element_matrices(model, index)?;
        let e = &model.elements[index];
        let mut eqs = [None; 12];
        for (a, &node) in e.nodes.iter().enumerate() {
            for d in 0..DOFS_PER_NODE {
                eqs[6 * a + d] = dof_map.eq(node, d);
            }
        }
        for i in 0..12 {
            let Some(r) = eqs[i] else { continue };
            for j in 0..12 {
                let Some(col) = eqs[j] else { continue };
                if k[(i, j)] != 0.0 {
                    kt.push(Triplet::new(r, col, k[(i, j)]));
                }
                if m[(i, j)] != 0.0 {
                    mt.push(Triplet::new(r, col, m[(i, j)]));
                }
                if let Some(c) = &c
                    && c[(i, j)] != 0.0
                {
                    ct.push(Triplet::new(r, col, c[(i, j)]));
                }
            }
        }
    }
    for lm in &model.masses {
        for d in 0..3 {
            if let Some(e) = dof_map.eq(lm.node, d) {
                mt.push(Triplet::new(e, e, lm.mass));
            }
            if let Some(e) = dof_map.eq(lm.node, 3 + d)
                && lm.inertia[d] != 0.0
            {
                mt.push(Triplet::new(e, e, lm.inertia[d]));
            }
        }
    }
    let stiffness = to_sparse(n, &kt)?;
    let mass = to_sparse(n, &mt)?;
    let link_damping = to_sparse(n, &ct)?;
    let assembled = Assembled {
        dof_map,
        stiffness,
        mass,
        link_damping,
    };
    check_unconnected(model, &assembled)?;
    Ok(assembled)
}

/// Diagonal of a sparse matrix.
pub fn diagonal(a: &SparseSym) -> Vec<f64> {
    let n = a.nrows();
    let mut d = vec![0.0; n];
    let cp = a.symbolic().col_ptr();
    let ri = a.symbolic().row_idx();
    let v = a.val();
    for j in 0..n {
        for p in cp[j]..cp[j + 1] {
            if ri[p] == j {
                d[j] += v[p];
            }
        }
    }
    d
}

/// y = A x for a sparse matrix.
pub fn sparse_mul(a: &SparseSym, x: &[f64], y: &mut [f64]) {
    y.iter_mut().for_each(|v| *v = 0.0);
    let cp = a.symbolic().col_ptr();
    let ri = a.symbolic().row_idx();
    let v = a.val();
    for j in 0..a.ncols() {
        let xj = x[j];
        if xj == 0.0 {
            continue;
        }
        for p in cp[j]..cp[j + 1] {
            y[ri[p]] += v[p] * xj;
        }
    }
}

/// A free DOF without any stiffness is a mechanism found without
/// factorising: name every such DOF.
fn check_unconnected(model: &FeModel, a: &Assembled) -> Result<()> {
    let dk = diagonal(&a.stiffness);
    let scale = dk.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let free: Vec<String> = dk
        .iter()
        .enumerate()
        .filter(|(_, k)| !(**k > 1e-14 * scale))
        .map(|(e, _)| dof_label(model, &a.dof_map, e))
        .collect();
    if a.dof_map.is_empty() {
        return Err(VbcvError::Singular {
            detail: "the model has no free DOF".into(),
            free_dofs: vec![],
        });
    }
    if !free.is_empty() {
        return Err(VbcvError::Singular {
            detail: format!(
                "{} free DOF(s) have no stiffness at all (an unconnected node or a missing support)",
                free.len()
            ),
            free_dofs: free,
        });
    }
    Ok(())
}
