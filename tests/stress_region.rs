//! Sub-regions of a state as RVEs of their own.

mod stress_common;

use fexdem::stress::formulas::all_tensors;
use fexdem::stress::input::ExternalSource;
use fexdem::stress::region::plane_area_in_box;
use fexdem::stress::{evaluate, restrict_to_region, RegionError};
use stress_common::*;

const TOL: f64 = 1e-12;

/// A uniformly squeezed simple cubic lattice (6×6×6, all contacts along
/// axis k carrying F_k) has the uniform stress σ = diag(−F_k / (4r²)). A
/// region whose faces pass through contact planes (x = 2r, 10r, ...) is an
/// RVE of the same field: it holds 4×4×4 particles, 16 contacts are cut on
/// each face (96 in all, now external with source Region, at their contact
/// points on the box faces, pushing inward), and its Bagi stress over the
/// box volume (8r)³ equals the whole specimen's: the cut contacts contribute
/// exactly the gap terms f (x^c − x_p) = −F_k r that the lost half branches
/// did.
#[test]
fn interior_region_of_uniform_lattice_has_the_same_bagi_stress() {
    let (r, forces) = (1e-3, [0.3, 0.1, 0.2]);
    let whole = cubic_lattice([6; 3], r, forces);
    let region = restrict_to_region(&whole, V3::repeat(2.0 * r), V3::repeat(10.0 * r)).unwrap();
    region.validate().unwrap();
    assert_eq!(region.particles.len(), 64);
    assert_eq!(region.internal.len(), 3 * 16 * 3);
    assert_eq!(region.external.len(), 96);
    assert!(region.walls.is_empty());
    assert!((region.volume - (8.0 * r).powi(3)).abs() <= TOL * region.volume);
    assert!((region.origin - V3::repeat(6.0 * r)).norm() <= TOL * r);
    for e in &region.external {
        assert_eq!(e.source, ExternalSource::Region);
        let x = region.particles[e.particle].position;
        // the contact point lies on a box face, r from the centroid
        let gap = e.point - x;
        assert!((gap.norm() - r).abs() <= TOL * r);
        let on_face = (0..3)
            .any(|k| (e.point[k] - 2.0 * r).abs() < 1e-15 || (e.point[k] - 10.0 * r).abs() < 1e-15);
        assert!(on_face, "cut contact point {} not on the box", e.point);
        // compressive: the outside neighbour pushes the particle inward
        assert!(e.force.dot(&gap) < 0.0);
    }
    let (a, b) = (all_tensors(&whole).bagi, all_tensors(&region).bagi);
    assert!(rel(&a, &b, 0.0) <= TOL, "whole {a} region {b}");
    for (k, f) in forces.iter().enumerate() {
        assert!((b[(k, k)] + f / (4.0 * r * r)).abs() <= TOL * f / (r * r));
    }
}

/// A region against the walls keeps the wall contacts of its particles and
/// the walls they touch (re-indexed), with the wall force of the region's
/// particles and the wall area inside the box. Region [0, 6r] × [2r, 10r] ×
/// [0, 12r] of the 6×6×6 lattice: 3×4×6 particles; walls x = 0, z = 0,
/// z = 12r. The x = 0 wall inside the box is 8r × 12r and carries 4·6
/// contacts of F_x: traction −24 F_x / (96 r²) = −F_x/(4r²) = σ_xx, so the
/// Cauchy check holds on the region too.
#[test]
fn region_against_walls_keeps_touched_walls_and_passes_cauchy_check() {
    let (r, forces) = (1e-3, [0.3, 0.1, 0.2]);
    let whole = cubic_lattice([6; 3], r, forces);
    let (lo, hi) = (
        V3::new(0.0, 2.0 * r, 0.0),
        V3::new(6.0 * r, 10.0 * r, 12.0 * r),
    );
    let region = restrict_to_region(&whole, lo, hi).unwrap();
    region.validate().unwrap();
    assert_eq!(region.particles.len(), 72);
    assert_eq!(region.walls.len(), 3);
    let mut normals: Vec<V3> = region.walls.iter().map(|w| w.normal).collect();
    normals.sort_by(|a, b| a.z.total_cmp(&b.z).then(a.x.total_cmp(&b.x)));
    assert_eq!(normals, vec![-V3::z(), V3::x(), V3::z()]);
    let report = evaluate(&region);
    for w in &report.walls {
        let traction = V3::from(w.traction.unwrap());
        let bagi = V3::from(w.sigma_n.bagi);
        assert!(
            (traction - bagi).norm() <= TOL * traction.norm(),
            "wall {}",
            w.id
        );
    }
    let x_wall = region.walls.iter().find(|w| w.normal == V3::x()).unwrap();
    assert!((x_wall.area - 96.0 * r * r).abs() <= TOL * x_wall.area);
    assert!((x_wall.force + V3::x() * 24.0 * forces[0]).norm() <= TOL * forces[0]);
    let b = all_tensors(&region).bagi;
    let a = all_tensors(&whole).bagi;
    assert!(rel(&a, &b, 0.0) <= TOL);
}

#[test]
fn bad_regions_are_errors() {
    let whole = cubic_lattice([2; 3], 1e-3, [1.0; 3]);
    let inverted = restrict_to_region(&whole, V3::new(0.0, 1.0, 0.0), V3::new(1.0, 0.0, 1.0));
    assert!(matches!(
        inverted,
        Err(RegionError::Inverted { axis: 1, .. })
    ));
    let flat = restrict_to_region(&whole, V3::zeros(), V3::new(1.0, 1.0, 0.0));
    assert!(matches!(flat, Err(RegionError::Inverted { axis: 2, .. })));
    let empty = restrict_to_region(&whole, V3::repeat(10.0), V3::repeat(11.0));
    assert!(matches!(empty, Err(RegionError::Empty { .. })));
    let nan = restrict_to_region(&whole, V3::repeat(f64::NAN), V3::repeat(1.0));
    assert!(matches!(nan, Err(RegionError::NotFinite { .. })));
    let message = empty.unwrap_err().to_string();
    assert!(message.contains("no particle"), "{message}");
}

/// Plane sections of the unit cube, by elementary geometry: a face (1), a
/// diagonal plane x + y = 1 (rectangle √2 × 1), the plane x + y + z = 3/2
/// through the centre (regular hexagon of side √2/2, area 3√3/4), a plane
/// missing the cube (0).
#[test]
fn plane_sections_of_a_box() {
    let (lo, hi) = (V3::zeros(), V3::repeat(1.0));
    let c = V3::repeat(0.5);
    let cases = [
        (V3::zeros(), V3::x(), 1.0),
        (c, V3::new(1.0, 1.0, 0.0).normalize(), 2f64.sqrt()),
        (c, V3::repeat(1.0).normalize(), 3.0 * 3f64.sqrt() / 4.0),
        (V3::repeat(2.0), V3::z(), 0.0),
    ];
    for (point, normal, area) in cases {
        let a = plane_area_in_box(&point, &normal, &lo, &hi);
        assert!((a - area).abs() <= 1e-14, "normal {normal}: {a} vs {area}");
    }
}
