//! Structured meshes built in code (for tests, benchmarks and quick
//! problems): a box of hex8/hex20/tet4/tet10 elements with the physical
//! volume group "volume" and the six surface groups "xmin", "xmax",
//! "ymin", "ymax", "zmin", "zmax". Map the nodes afterwards
//! ([`Mesh::map_nodes`]) to distort it or to bend it into a cylinder.

use std::collections::HashMap;

use super::element::{ElementKind, HEX20_EDGES, MAX_FACE_NODES, MAX_NODES, TET10_EDGES};
use super::mesh::{Element, Mesh, PhysicalGroup, SurfaceElement};

/// Names of the six box faces, in the order of their surface entity tags 1..=6.
pub const BOX_FACES: [&str; 6] = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"];

/// A box `[lo, hi]` divided into `n[0] × n[1] × n[2]` cells of the given
/// element type (each cell is one hex or six Kuhn tetrahedra sharing its
/// main diagonal; this triangulation is conforming).
pub fn box_mesh(kind: ElementKind, lo: [f64; 3], hi: [f64; 3], n: [usize; 3]) -> Mesh {
    let [nx, ny, nz] = n.map(|k| k.max(1));
    let id = |i: usize, j: usize, k: usize| i + (nx + 1) * (j + (ny + 1) * k);
    let mut nodes = Vec::with_capacity((nx + 1) * (ny + 1) * (nz + 1));
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                let f = [
                    i as f64 / nx as f64,
                    j as f64 / ny as f64,
                    k as f64 / nz as f64,
                ];
                nodes.push([0, 1, 2].map(|d| lo[d] + f[d] * (hi[d] - lo[d])));
            }
        }
    }
    let mut elements = Vec::new();
    let linear = match kind {
        ElementKind::Hex8 | ElementKind::Hex20 => ElementKind::Hex8,
        ElementKind::Tet4 | ElementKind::Tet10 => ElementKind::Tet4,
    };
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let h = [
                    id(i, j, k),
                    id(i + 1, j, k),
                    id(i + 1, j + 1, k),
                    id(i, j + 1, k),
                    id(i, j, k + 1),
                    id(i + 1, j, k + 1),
                    id(i + 1, j + 1, k + 1),
                    id(i, j + 1, k + 1),
                ];
                if linear == ElementKind::Hex8 {
                    let mut nd = [0usize; MAX_NODES];
                    nd[..8].copy_from_slice(&h);
                    elements.push(Element {
                        kind: linear,
                        nodes: nd,
                        entity: 1,
                    });
                } else {
                    for t in [
                        [0, 1, 2, 6],
                        [0, 2, 3, 6],
                        [0, 3, 7, 6],
                        [0, 7, 4, 6],
                        [0, 4, 5, 6],
                        [0, 5, 1, 6],
                    ] {
                        let mut nd = [0usize; MAX_NODES];
                        for (a, &l) in t.iter().enumerate() {
                            nd[a] = h[l];
                        }
                        if tet_volume(&nodes, &nd) < 0.0 {
                            nd.swap(1, 2);
                        }
                        elements.push(Element {
                            kind: linear,
                            nodes: nd,
                            entity: 1,
                        });
                    }
                }
            }
        }
    }
    let mut mesh = Mesh {
        source: format!("generated {kind:?} box {nx}x{ny}x{nz}"),
        nodes,
        elements,
        ..Mesh::default()
    };
    if kind != linear {
        make_quadratic(&mut mesh);
    }
    mesh.groups.push(PhysicalGroup {
        dim: 3,
        tag: 1,
        name: "volume".to_owned(),
    });
    mesh.entity_groups.insert((3, 1), vec![1]);
    for (s, name) in BOX_FACES.iter().enumerate() {
        let tag = 11 + s as i32;
        mesh.groups.push(PhysicalGroup {
            dim: 2,
            tag,
            name: (*name).to_owned(),
        });
        mesh.entity_groups.insert((2, 1 + s as i32), vec![tag]);
    }
    add_box_surfaces(&mut mesh, lo, hi);
    mesh
}

fn tet_volume(x: &[[f64; 3]], nd: &[usize]) -> f64 {
    let a = [0, 1, 2].map(|d| x[nd[1]][d] - x[nd[0]][d]);
    let b = [0, 1, 2].map(|d| x[nd[2]][d] - x[nd[0]][d]);
    let c = [0, 1, 2].map(|d| x[nd[3]][d] - x[nd[0]][d]);
    (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
        + a[2] * (b[0] * c[1] - b[1] * c[0]))
        / 6.0
}

/// Turn hex8 into hex20 and tet4 into tet10 by adding straight-edge
/// mid-edge nodes (shared between neighbouring elements).
pub fn make_quadratic(mesh: &mut Mesh) {
    let mut mid: HashMap<(usize, usize), usize> = HashMap::new();
    for e in 0..mesh.elements.len() {
        let el = mesh.elements[e].clone();
        let (edges, new_kind, base): (&[[usize; 2]], ElementKind, usize) = match el.kind {
            ElementKind::Hex8 => (&HEX20_EDGES, ElementKind::Hex20, 8),
            ElementKind::Tet4 => (&TET10_EDGES, ElementKind::Tet10, 4),
            _ => continue,
        };
        let mut nd = el.nodes;
        for (m, [a, b]) in edges.iter().enumerate() {
            let (p, q) = (el.nodes[*a], el.nodes[*b]);
            let key = (p.min(q), p.max(q));
            let idx = *mid.entry(key).or_insert_with(|| {
                let x = [0, 1, 2].map(|d| 0.5 * (mesh.nodes[p][d] + mesh.nodes[q][d]));
                mesh.nodes.push(x);
                mesh.nodes.len() - 1
            });
            nd[base + m] = idx;
        }
        mesh.elements[e] = Element {
            kind: new_kind,
            nodes: nd,
            entity: el.entity,
        };
    }
}

fn add_box_surfaces(mesh: &mut Mesh, lo: [f64; 3], hi: [f64; 3]) {
    let faces = mesh.exterior_faces();
    for f in faces {
        let nn = f.kind.corner_count();
        let c = [0, 1, 2]
            .map(|d| f.nodes[..nn].iter().map(|&i| mesh.nodes[i][d]).sum::<f64>() / nn as f64);
        for d in 0..3 {
            let tol = 1e-9 * (hi[d] - lo[d]).abs();
            for (side, plane) in [(0, lo[d]), (1, hi[d])] {
                if (c[d] - plane).abs() <= tol {
                    let mut nodes = [0usize; MAX_FACE_NODES];
                    nodes[..f.kind.node_count()].copy_from_slice(f.nodes());
                    mesh.surfaces.push(SurfaceElement {
                        kind: f.kind,
                        nodes,
                        entity: 1 + (2 * d + side) as i32,
                    });
                }
            }
        }
    }
}

impl Mesh {
    /// Move every node: `x ← f(x)` (distortion, curved geometries).
    pub fn map_nodes(&mut self, f: impl Fn([f64; 3]) -> [f64; 3]) {
        for x in &mut self.nodes {
            *x = f(*x);
        }
    }
}
