//! Gauss quadrature rules on the reference cells of [`super::element`].
//!
//! Hexahedra: tensor-product Gauss–Legendre 1, 2×2×2, 3×3×3 points
//! (exact for polynomials of degree 1, 3, 5 per direction).
//! Tetrahedra (reference volume 1/6): 1 point (degree 1), 4 points
//! (degree 2), 5 points (degree 3, one negative weight).
//! Faces: Gauss 2×2 / 3×3 on quads, 3-point (degree 2) and 6-point
//! (degree 4, Dunavant) rules on triangles (reference area 1/2).

use super::element::{ElementKind, FaceKind};

/// A quadrature point: natural coordinates and weight.
#[derive(Clone, Copy, Debug)]
pub struct QuadPoint {
    pub xi: [f64; 3],
    pub weight: f64,
}

/// Full or reduced integration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Integration {
    /// hex8 2×2×2, hex20 3×3×3, tet4 1, tet10 4 points.
    #[default]
    Full,
    /// hex8 1 point (rank deficient: hourglass modes, use with care),
    /// hex20 2×2×2 (the classical 20-node reduced rule), tet4 1, tet10 4.
    Reduced,
}

fn gauss_legendre(n: usize) -> (&'static [f64], &'static [f64]) {
    const X1: [f64; 1] = [0.0];
    const W1: [f64; 1] = [2.0];
    const X2: [f64; 2] = [-0.577_350_269_189_625_8, 0.577_350_269_189_625_8];
    const W2: [f64; 2] = [1.0, 1.0];
    const X3: [f64; 3] = [-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4];
    const W3: [f64; 3] = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
    match n {
        1 => (&X1, &W1),
        2 => (&X2, &W2),
        _ => (&X3, &W3),
    }
}

/// Tensor-product Gauss rule with `n` (1, 2 or 3) points per direction on
/// `[-1, 1]³`.
pub fn hex_rule(n: usize) -> Vec<QuadPoint> {
    let (x, w) = gauss_legendre(n);
    let mut pts = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                pts.push(QuadPoint {
                    xi: [x[i], x[j], x[k]],
                    weight: w[i] * w[j] * w[k],
                });
            }
        }
    }
    pts
}

/// Tetrahedron rules with 1, 4 or 5 points on the unit simplex.
pub fn tet_rule(n: usize) -> Vec<QuadPoint> {
    match n {
        1 => vec![QuadPoint {
            xi: [0.25; 3],
            weight: 1.0 / 6.0,
        }],
        4 => {
            let (a, b) = (0.585_410_196_624_968_5, 0.138_196_601_125_010_5);
            [[b, b, b], [a, b, b], [b, a, b], [b, b, a]]
                .into_iter()
                .map(|xi| QuadPoint {
                    xi,
                    weight: 1.0 / 24.0,
                })
                .collect()
        }
        _ => {
            let (a, b) = (0.5, 1.0 / 6.0);
            let mut v = vec![QuadPoint {
                xi: [0.25; 3],
                weight: -2.0 / 15.0,
            }];
            for xi in [[b, b, b], [a, b, b], [b, a, b], [b, b, a]] {
                v.push(QuadPoint {
                    xi,
                    weight: 3.0 / 40.0,
                });
            }
            v
        }
    }
}

/// The volume rule used for an element type.
pub fn element_rule(kind: ElementKind, integration: Integration) -> Vec<QuadPoint> {
    match (kind, integration) {
        (ElementKind::Hex8, Integration::Full) => hex_rule(2),
        (ElementKind::Hex8, Integration::Reduced) => hex_rule(1),
        (ElementKind::Hex20, Integration::Full) => hex_rule(3),
        (ElementKind::Hex20, Integration::Reduced) => hex_rule(2),
        (ElementKind::Tet4, _) => tet_rule(1),
        (ElementKind::Tet10, _) => tet_rule(4),
    }
}

/// Face rule: the third natural coordinate is unused (0).
pub fn face_rule(kind: FaceKind) -> Vec<QuadPoint> {
    match kind {
        FaceKind::Quad4 | FaceKind::Quad8 => {
            let n = if kind == FaceKind::Quad4 { 2 } else { 3 };
            let (x, w) = gauss_legendre(n);
            let mut v = Vec::with_capacity(n * n);
            for j in 0..n {
                for i in 0..n {
                    v.push(QuadPoint {
                        xi: [x[i], x[j], 0.0],
                        weight: w[i] * w[j],
                    });
                }
            }
            v
        }
        FaceKind::Tri3 => [
            [1.0 / 6.0, 1.0 / 6.0],
            [2.0 / 3.0, 1.0 / 6.0],
            [1.0 / 6.0, 2.0 / 3.0],
        ]
        .into_iter()
        .map(|p| QuadPoint {
            xi: [p[0], p[1], 0.0],
            weight: 1.0 / 6.0,
        })
        .collect(),
        FaceKind::Tri6 => {
            let (a, wa) = (0.445_948_490_915_965, 0.223_381_589_678_011);
            let (b, wb) = (0.091_576_213_509_771, 0.109_951_743_655_322);
            let mut v = Vec::with_capacity(6);
            for (c, w) in [(a, wa), (b, wb)] {
                for p in [[c, c], [1.0 - 2.0 * c, c], [c, 1.0 - 2.0 * c]] {
                    v.push(QuadPoint {
                        xi: [p[0], p[1], 0.0],
                        weight: 0.5 * w,
                    });
                }
            }
            v
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ x^a y^b z^c over the unit simplex = a! b! c! / (a+b+c+3)!.
    fn simplex_monomial(a: u32, b: u32, c: u32) -> f64 {
        let f = |n: u32| (1..=n).map(f64::from).product::<f64>();
        f(a) * f(b) * f(c) / f(a + b + c + 3)
    }

    #[test]
    fn tet_rules_integrate_monomials_of_their_degree_exactly() {
        for (n, degree) in [(1, 1), (4, 2), (5, 3)] {
            let rule = tet_rule(n);
            for a in 0..=degree {
                for b in 0..=(degree - a) {
                    for c in 0..=(degree - a - b) {
                        let q: f64 = rule
                            .iter()
                            .map(|p| {
                                p.weight
                                    * p.xi[0].powi(a as i32)
                                    * p.xi[1].powi(b as i32)
                                    * p.xi[2].powi(c as i32)
                            })
                            .sum();
                        assert!(
                            (q - simplex_monomial(a, b, c)).abs() < 1e-14,
                            "n={n} {a}{b}{c}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn hex_rules_integrate_odd_degree_polynomials_exactly() {
        for (n, degree) in [(1usize, 1i32), (2, 3), (3, 5)] {
            let q: f64 = hex_rule(n)
                .iter()
                .map(|p| {
                    p.weight * p.xi[0].powi(degree - 1) * p.xi[1].powi(degree - 1) * (1.0 + p.xi[2])
                })
                .sum();
            // ∫ x^(d-1) dx over [-1,1] is 2/d for odd d-1 even, i.e. d odd
            let exact = (2.0 / f64::from(degree)).powi(2) * 2.0;
            assert!((q - exact).abs() < 1e-14, "n={n}");
        }
    }

    #[test]
    fn triangle_rules_integrate_monomials_exactly() {
        for (kind, degree) in [(FaceKind::Tri3, 2u32), (FaceKind::Tri6, 4)] {
            let rule = face_rule(kind);
            for a in 0..=degree {
                for b in 0..=(degree - a) {
                    let q: f64 = rule
                        .iter()
                        .map(|p| p.weight * p.xi[0].powi(a as i32) * p.xi[1].powi(b as i32))
                        .sum();
                    let f = |n: u32| (1..=n).map(f64::from).product::<f64>();
                    let exact = f(a) * f(b) / f(a + b + 2);
                    assert!((q - exact).abs() < 1e-12, "{kind:?} {a}{b}");
                }
            }
        }
    }
}
