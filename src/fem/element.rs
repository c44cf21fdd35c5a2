//! Isoparametric 3D elements (hex8, hex20 serendipity, tet4, tet10) and
//! their boundary faces (quad4, quad8, tri3, tri6), in Gmsh node order.
//!
//! Reference cells: hexahedra on `[-1, 1]³`; tetrahedra on the unit simplex
//! `ξ, η, ζ ≥ 0, ξ + η + ζ ≤ 1` with barycentric `L0 = 1 - ξ - η - ζ,
//! L1 = ξ, L2 = η, L3 = ζ`. Faces: quads on `[-1, 1]²`, triangles on the
//! unit triangle.

/// Largest number of nodes of a supported volume element (hex20).
pub const MAX_NODES: usize = 20;
/// Largest number of nodes of a supported face (quad8).
pub const MAX_FACE_NODES: usize = 8;

/// Supported volume element types.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum ElementKind {
    Hex8,
    Hex20,
    Tet4,
    Tet10,
}

/// Supported face (surface element) types.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FaceKind {
    Tri3,
    Tri6,
    Quad4,
    Quad8,
}

/// Natural coordinates of the hex20 nodes in Gmsh order (corners 0–7, then
/// the edge midpoints 8:(0,1) 9:(0,3) 10:(0,4) 11:(1,2) 12:(1,5) 13:(2,3)
/// 14:(2,6) 15:(3,7) 16:(4,5) 17:(4,7) 18:(5,6) 19:(6,7)).
pub const HEX20_NODES: [[f64; 3]; 20] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
    [0.0, -1.0, -1.0],
    [-1.0, 0.0, -1.0],
    [-1.0, -1.0, 0.0],
    [1.0, 0.0, -1.0],
    [1.0, -1.0, 0.0],
    [0.0, 1.0, -1.0],
    [1.0, 1.0, 0.0],
    [-1.0, 1.0, 0.0],
    [0.0, -1.0, 1.0],
    [-1.0, 0.0, 1.0],
    [1.0, 0.0, 1.0],
    [0.0, 1.0, 1.0],
];

/// Edges of the hex20 in Gmsh order: mid-edge node `8 + k` sits on
/// `HEX20_EDGES[k]`.
pub const HEX20_EDGES: [[usize; 2]; 12] = [
    [0, 1],
    [0, 3],
    [0, 4],
    [1, 2],
    [1, 5],
    [2, 3],
    [2, 6],
    [3, 7],
    [4, 5],
    [4, 7],
    [5, 6],
    [6, 7],
];

/// Edges of the tet10 in Gmsh order: mid-edge node `4 + k` on `TET10_EDGES[k]`.
pub const TET10_EDGES: [[usize; 2]; 6] = [[0, 1], [1, 2], [0, 2], [0, 3], [2, 3], [1, 3]];

/// Faces of each element as local node lists (corners first, then the
/// mid-edge nodes in face-edge order), plus the face type.
pub fn faces(kind: ElementKind) -> &'static [(FaceKind, &'static [usize])] {
    match kind {
        ElementKind::Hex8 => &[
            (FaceKind::Quad4, &[0, 3, 2, 1]),
            (FaceKind::Quad4, &[4, 5, 6, 7]),
            (FaceKind::Quad4, &[0, 1, 5, 4]),
            (FaceKind::Quad4, &[2, 3, 7, 6]),
            (FaceKind::Quad4, &[0, 4, 7, 3]),
            (FaceKind::Quad4, &[1, 2, 6, 5]),
        ],
        ElementKind::Hex20 => &[
            (FaceKind::Quad8, &[0, 3, 2, 1, 9, 13, 11, 8]),
            (FaceKind::Quad8, &[4, 5, 6, 7, 16, 18, 19, 17]),
            (FaceKind::Quad8, &[0, 1, 5, 4, 8, 12, 16, 10]),
            (FaceKind::Quad8, &[2, 3, 7, 6, 13, 15, 19, 14]),
            (FaceKind::Quad8, &[0, 4, 7, 3, 10, 17, 15, 9]),
            (FaceKind::Quad8, &[1, 2, 6, 5, 11, 14, 18, 12]),
        ],
        ElementKind::Tet4 => &[
            (FaceKind::Tri3, &[0, 2, 1]),
            (FaceKind::Tri3, &[0, 1, 3]),
            (FaceKind::Tri3, &[0, 3, 2]),
            (FaceKind::Tri3, &[1, 2, 3]),
        ],
        ElementKind::Tet10 => &[
            (FaceKind::Tri6, &[0, 2, 1, 6, 5, 4]),
            (FaceKind::Tri6, &[0, 1, 3, 4, 9, 7]),
            (FaceKind::Tri6, &[0, 3, 2, 7, 8, 6]),
            (FaceKind::Tri6, &[1, 2, 3, 5, 8, 9]),
        ],
    }
}

impl ElementKind {
    /// Number of nodes.
    pub fn node_count(self) -> usize {
        match self {
            ElementKind::Hex8 => 8,
            ElementKind::Hex20 => 20,
            ElementKind::Tet4 => 4,
            ElementKind::Tet10 => 10,
        }
    }

    /// Number of corner (vertex) nodes.
    pub fn corner_count(self) -> usize {
        match self {
            ElementKind::Hex8 | ElementKind::Hex20 => 8,
            ElementKind::Tet4 | ElementKind::Tet10 => 4,
        }
    }

    /// Gmsh element type number (MSH format).
    pub fn gmsh_type(self) -> i32 {
        match self {
            ElementKind::Hex8 => 5,
            ElementKind::Hex20 => 17,
            ElementKind::Tet4 => 4,
            ElementKind::Tet10 => 11,
        }
    }

    /// Natural coordinates of the element centroid.
    pub fn centroid(self) -> [f64; 3] {
        match self {
            ElementKind::Hex8 | ElementKind::Hex20 => [0.0; 3],
            ElementKind::Tet4 | ElementKind::Tet10 => [0.25; 3],
        }
    }

    /// Shape functions `n[a] = N_a(ξ)` and derivatives `dn[a][k] = ∂N_a/∂ξ_k`
    /// at the natural point `xi`; only the first `node_count()` entries are
    /// written.
    pub fn shape(self, xi: [f64; 3], n: &mut [f64; MAX_NODES], dn: &mut [[f64; 3]; MAX_NODES]) {
        match self {
            ElementKind::Hex8 => hex8(xi, n, dn),
            ElementKind::Hex20 => hex20(xi, n, dn),
            ElementKind::Tet4 => tet4(xi, n, dn),
            ElementKind::Tet10 => tet10(xi, n, dn),
        }
    }
}

impl FaceKind {
    /// Number of nodes.
    pub fn node_count(self) -> usize {
        match self {
            FaceKind::Tri3 => 3,
            FaceKind::Tri6 => 6,
            FaceKind::Quad4 => 4,
            FaceKind::Quad8 => 8,
        }
    }

    /// Number of corner nodes.
    pub fn corner_count(self) -> usize {
        match self {
            FaceKind::Tri3 | FaceKind::Tri6 => 3,
            FaceKind::Quad4 | FaceKind::Quad8 => 4,
        }
    }

    /// Face shape functions and their derivatives with respect to the two
    /// natural coordinates (same node order as [`faces`]).
    pub fn shape(
        self,
        xi: [f64; 2],
        n: &mut [f64; MAX_FACE_NODES],
        dn: &mut [[f64; 2]; MAX_FACE_NODES],
    ) {
        let [s, t] = xi;
        match self {
            FaceKind::Tri3 => {
                *n = [1.0 - s - t, s, t, 0.0, 0.0, 0.0, 0.0, 0.0];
                dn[..3].copy_from_slice(&[[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]]);
            }
            FaceKind::Tri6 => {
                let l = [1.0 - s - t, s, t];
                let dl = [[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]];
                for a in 0..3 {
                    n[a] = l[a] * (2.0 * l[a] - 1.0);
                    for k in 0..2 {
                        dn[a][k] = (4.0 * l[a] - 1.0) * dl[a][k];
                    }
                }
                for (m, [a, b]) in [[0usize, 1usize], [1, 2], [2, 0]].into_iter().enumerate() {
                    n[3 + m] = 4.0 * l[a] * l[b];
                    for k in 0..2 {
                        dn[3 + m][k] = 4.0 * (dl[a][k] * l[b] + l[a] * dl[b][k]);
                    }
                }
            }
            FaceKind::Quad4 => {
                const C: [[f64; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
                for (a, c) in C.iter().enumerate() {
                    n[a] = 0.25 * (1.0 + c[0] * s) * (1.0 + c[1] * t);
                    dn[a] = [
                        0.25 * c[0] * (1.0 + c[1] * t),
                        0.25 * c[1] * (1.0 + c[0] * s),
                    ];
                }
            }
            FaceKind::Quad8 => {
                const C: [[f64; 2]; 8] = [
                    [-1.0, -1.0],
                    [1.0, -1.0],
                    [1.0, 1.0],
                    [-1.0, 1.0],
                    [0.0, -1.0],
                    [1.0, 0.0],
                    [0.0, 1.0],
                    [-1.0, 0.0],
                ];
                for (a, c) in C.iter().enumerate() {
                    if a < 4 {
                        let (ps, pt) = (1.0 + c[0] * s, 1.0 + c[1] * t);
                        let m = c[0] * s + c[1] * t - 1.0;
                        n[a] = 0.25 * ps * pt * m;
                        dn[a] = [
                            0.25 * pt * (c[0] * m + c[0] * ps),
                            0.25 * ps * (c[1] * m + c[1] * pt),
                        ];
                    } else if c[0] == 0.0 {
                        n[a] = 0.5 * (1.0 - s * s) * (1.0 + c[1] * t);
                        dn[a] = [-s * (1.0 + c[1] * t), 0.5 * (1.0 - s * s) * c[1]];
                    } else {
                        n[a] = 0.5 * (1.0 + c[0] * s) * (1.0 - t * t);
                        dn[a] = [0.5 * c[0] * (1.0 - t * t), -t * (1.0 + c[0] * s)];
                    }
                }
            }
        }
    }
}

fn hex8(xi: [f64; 3], n: &mut [f64; MAX_NODES], dn: &mut [[f64; 3]; MAX_NODES]) {
    for a in 0..8 {
        let c = HEX20_NODES[a];
        let f = [1.0 + c[0] * xi[0], 1.0 + c[1] * xi[1], 1.0 + c[2] * xi[2]];
        n[a] = 0.125 * f[0] * f[1] * f[2];
        dn[a] = [
            0.125 * c[0] * f[1] * f[2],
            0.125 * c[1] * f[0] * f[2],
            0.125 * c[2] * f[0] * f[1],
        ];
    }
}

/// 20-node serendipity hexahedron: corners
/// `N = ⅛ (1+ξξ_a)(1+ηη_a)(1+ζζ_a)(ξξ_a+ηη_a+ζζ_a−2)`, mid-edge nodes
/// `N = ¼ (1−ξ²)(1+ηη_a)(1+ζζ_a)` (and permutations).
fn hex20(xi: [f64; 3], n: &mut [f64; MAX_NODES], dn: &mut [[f64; 3]; MAX_NODES]) {
    for a in 0..20 {
        let c = HEX20_NODES[a];
        let f = [1.0 + c[0] * xi[0], 1.0 + c[1] * xi[1], 1.0 + c[2] * xi[2]];
        if a < 8 {
            let m = c[0] * xi[0] + c[1] * xi[1] + c[2] * xi[2] - 2.0;
            n[a] = 0.125 * f[0] * f[1] * f[2] * m;
            for k in 0..3 {
                let (p, q) = ((k + 1) % 3, (k + 2) % 3);
                dn[a][k] = 0.125 * c[k] * f[p] * f[q] * (m + f[k]);
            }
        } else {
            // the zero natural coordinate of this mid-edge node
            let k0 = (0..3).find(|&k| c[k] == 0.0).unwrap_or(0);
            let (p, q) = ((k0 + 1) % 3, (k0 + 2) % 3);
            let b = 1.0 - xi[k0] * xi[k0];
            n[a] = 0.25 * b * f[p] * f[q];
            dn[a][k0] = -0.5 * xi[k0] * f[p] * f[q];
            dn[a][p] = 0.25 * b * c[p] * f[q];
            dn[a][q] = 0.25 * b * f[p] * c[q];
        }
    }
}

const DL: [[f64; 3]; 4] = [
    [-1.0, -1.0, -1.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
];

fn barycentric(xi: [f64; 3]) -> [f64; 4] {
    [1.0 - xi[0] - xi[1] - xi[2], xi[0], xi[1], xi[2]]
}

fn tet4(xi: [f64; 3], n: &mut [f64; MAX_NODES], dn: &mut [[f64; 3]; MAX_NODES]) {
    let l = barycentric(xi);
    n[..4].copy_from_slice(&l);
    dn[..4].copy_from_slice(&DL);
}

/// 10-node tetrahedron: corners `L(2L−1)`, mid-edge nodes `4 L_a L_b`.
fn tet10(xi: [f64; 3], n: &mut [f64; MAX_NODES], dn: &mut [[f64; 3]; MAX_NODES]) {
    let l = barycentric(xi);
    for a in 0..4 {
        n[a] = l[a] * (2.0 * l[a] - 1.0);
        for k in 0..3 {
            dn[a][k] = (4.0 * l[a] - 1.0) * DL[a][k];
        }
    }
    for (m, [a, b]) in TET10_EDGES.into_iter().enumerate() {
        n[4 + m] = 4.0 * l[a] * l[b];
        for k in 0..3 {
            dn[4 + m][k] = 4.0 * (DL[a][k] * l[b] + l[a] * DL[b][k]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn natural_nodes(kind: ElementKind) -> Vec<[f64; 3]> {
        match kind {
            ElementKind::Hex8 => HEX20_NODES[..8].to_vec(),
            ElementKind::Hex20 => HEX20_NODES.to_vec(),
            ElementKind::Tet4 | ElementKind::Tet10 => {
                let mut v = vec![
                    [0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0],
                    [0.0, 1.0, 0.0],
                    [0.0, 0.0, 1.0],
                ];
                if kind == ElementKind::Tet10 {
                    for [a, b] in TET10_EDGES {
                        let m = [0, 1, 2].map(|k| 0.5 * (v[a][k] + v[b][k]));
                        v.push(m);
                    }
                }
                v
            }
        }
    }

    /// Kronecker property N_a(x_b) = δ_ab, partition of unity and the
    /// derivative checked against central differences (O(h²) ≈ 1e-10).
    #[test]
    fn shape_functions_are_interpolating_and_consistent() {
        for kind in [
            ElementKind::Hex8,
            ElementKind::Hex20,
            ElementKind::Tet4,
            ElementKind::Tet10,
        ] {
            let nodes = natural_nodes(kind);
            let (mut n, mut dn) = ([0.0; MAX_NODES], [[0.0; 3]; MAX_NODES]);
            for (b, xb) in nodes.iter().enumerate() {
                kind.shape(*xb, &mut n, &mut dn);
                for a in 0..kind.node_count() {
                    let expected = if a == b { 1.0 } else { 0.0 };
                    assert!((n[a] - expected).abs() < 1e-14, "{kind:?} N{a}(x{b})");
                }
            }
            let x = [0.13, 0.21, 0.17];
            kind.shape(x, &mut n, &mut dn);
            let sum: f64 = n[..kind.node_count()].iter().sum();
            assert!((sum - 1.0).abs() < 1e-14);
            let h = 1e-6;
            for k in 0..3 {
                let (mut np, mut nm, mut d2) =
                    ([0.0; MAX_NODES], [0.0; MAX_NODES], [[0.0; 3]; MAX_NODES]);
                let mut xp = x;
                xp[k] += h;
                kind.shape(xp, &mut np, &mut d2);
                let mut xm = x;
                xm[k] -= h;
                kind.shape(xm, &mut nm, &mut d2);
                for a in 0..kind.node_count() {
                    let fd = (np[a] - nm[a]) / (2.0 * h);
                    assert!((fd - dn[a][k]).abs() < 1e-8, "{kind:?} dN{a}/dxi{k}");
                }
            }
        }
    }

    #[test]
    fn face_shape_functions_sum_to_one_with_zero_derivative_sum() {
        for kind in [
            FaceKind::Tri3,
            FaceKind::Tri6,
            FaceKind::Quad4,
            FaceKind::Quad8,
        ] {
            let (mut n, mut dn) = ([0.0; MAX_FACE_NODES], [[0.0; 2]; MAX_FACE_NODES]);
            kind.shape([0.2, 0.3], &mut n, &mut dn);
            let m = kind.node_count();
            assert!((n[..m].iter().sum::<f64>() - 1.0).abs() < 1e-14);
            for k in 0..2 {
                assert!(dn[..m].iter().map(|d| d[k]).sum::<f64>().abs() < 1e-14);
            }
        }
    }
}
