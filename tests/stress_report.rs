//! The report: scalar measures against their definitions, the packing
//! diagnostics against closed forms, the `stress.json` layout and the
//! `history.csv` columns.

mod stress_common;

use std::collections::BTreeSet;

use fexdem::stress::diagnostics::{aa, deviatoric_q, mean_stress, rai};
use fexdem::stress::input::{ExternalContact, ExternalSource};
use fexdem::stress::{
    evaluate, format_table, history_columns, history_values, InputError, StressReport, FORMULA_KEYS,
};
use serde_json::Value;
use stress_common::*;

/// RAI and AA of σ = [[0, a+b, 0], [a−b, 0, 0], [0, 0, 0]]: the skew part has
/// entries ±b, Frobenius norm √2|b|; the symmetric shear part ±a, norm
/// √2|a|; so RAI = |b|/|a| (eq. 24) and AA = ‖σ − σᵀ‖ = 2√2|b| (eq. 25).
/// With no symmetric shear (diagonal + skew) RAI is undefined.
#[test]
fn rai_and_aa_definitions() {
    let (a, b) = (3.0, 0.25);
    let s = M3::new(0.0, a + b, 0.0, a - b, 0.0, 0.0, 0.0, 0.0, 0.0) + M3::identity() * 7.0;
    assert!((rai(&s).unwrap() - b / a).abs() < 1e-15);
    assert!((aa(&s) - 2.0 * 2f64.sqrt() * b).abs() < 1e-15);
    let no_shear = M3::new(-1.0, 0.5, 0.0, -0.5, -2.0, 0.0, 0.0, 0.0, -3.0);
    assert_eq!(rai(&no_shear), None);
    assert!(aa(&no_shear) > 0.0);
}

/// p and q: triaxial σ = diag(σ1, σ3, σ3) has p = (σ1 + 2σ3)/3 and
/// q = |σ1 − σ3|; pure shear τ (σ_xy = σ_yx = τ) has q = √3 τ; the skew
/// part does not enter q.
#[test]
fn mean_and_deviatoric_stress() {
    let (s1, s3) = (-3e5, -1e5);
    let triax = M3::from_diagonal(&V3::new(s1, s3, s3));
    assert!((mean_stress(&triax) - (s1 + 2.0 * s3) / 3.0).abs() < 1e-9);
    assert!((deviatoric_q(&triax) - (s1 - s3).abs()).abs() < 1e-9);
    let tau = 2e4;
    let mut shear = M3::zeros();
    shear[(0, 1)] = tau;
    shear[(1, 0)] = tau;
    assert!((deviatoric_q(&shear) - 3f64.sqrt() * tau).abs() < 1e-9);
    let mut skewed = shear;
    skewed[(0, 1)] += 5e3;
    skewed[(1, 0)] -= 5e3;
    assert!((deviatoric_q(&skewed) - 3f64.sqrt() * tau).abs() < 1e-9);
}

/// Packing diagnostics of the n×n×n simple cubic lattice in its box:
/// V_s / V = (4/3 π r³) / (8 r³) = π/6, so porosity 1 − π/6 and void ratio
/// 6/π − 1; 3 n²(n − 1) internal contacts give Z = 6 (n − 1)/n; equal
/// counts along the three axes give fabric I/3. One extra free particle
/// (no contact) is the only rattler and drops out of Z_m.
#[test]
fn packing_diagnostics_of_a_cubic_lattice() {
    let n = 4usize;
    let r = 1e-3;
    let mut input = cubic_lattice([n; 3], r, [1.0; 3]);
    let report = evaluate(&input);
    let pi = std::f64::consts::PI;
    assert!((report.porosity.unwrap() - (1.0 - pi / 6.0)).abs() < 1e-13);
    assert!((report.void_ratio.unwrap() - (6.0 / pi - 1.0)).abs() < 1e-13);
    let z = 6.0 * (n - 1) as f64 / n as f64;
    assert!((report.coordination.unwrap() - z).abs() < 1e-13);
    assert_eq!(report.rattlers, 0);
    let fabric = M3::from_fn(|i, j| report.fabric.unwrap()[i][j]);
    assert!((fabric - M3::identity() / 3.0).norm() < 1e-15);
    assert_eq!(report.unbalanced_force_ratio, Some(0.0));

    // a free particle: a rattler; the others keep their mechanical Z
    input.particles.push(sphere(V3::repeat(1.0), r, 2650.0));
    let report = evaluate(&input);
    assert_eq!(report.rattlers, 1);
    let np = (n * n * n) as f64;
    assert!((report.coordination.unwrap() - z * np / (np + 1.0)).abs() < 1e-13);
    assert!((report.coordination_no_rattlers.unwrap() - z).abs() < 1e-13);
}

/// Kinetic energy of one sphere: ½ m |v|² and ½ Ω·JΩ = ½ (2/5 m r²) |Ω|²;
/// unbalanced force ratio = |net force| / mean |contact force| for a single
/// particle with one load.
#[test]
fn kinetic_energy_and_unbalanced_force() {
    let mut input = empty_input(1e-6, V3::zeros(), V3::zeros());
    let r = 2e-3;
    let mut p = sphere(V3::zeros(), r, 2650.0);
    p.velocity = V3::new(0.3, -0.4, 0.0); // |v| = 0.5
    p.angular_velocity = V3::new(0.0, 0.0, 20.0);
    p.net_force = V3::new(0.0, 0.0, 0.01);
    let m = p.mass;
    input.particles.push(p);
    input.external.push(ExternalContact {
        particle: 0,
        force: V3::new(0.0, 0.0, 0.04),
        point: V3::new(0.0, 0.0, -r),
        source: ExternalSource::Load,
    });
    let report = evaluate(&input);
    let ke = &report.kinetic_energy;
    assert!((ke.translational - 0.5 * m * 0.25).abs() <= 1e-15 * m);
    assert!((ke.rotational - 0.5 * 0.4 * m * r * r * 400.0).abs() <= 1e-15 * m);
    assert!((ke.total - ke.translational - ke.rotational).abs() <= 1e-18);
    assert!((report.unbalanced_force_ratio.unwrap() - 0.25).abs() < 1e-15);
    // a load is not a contact: the lone particle is a rattler
    assert_eq!(report.rattlers, 1);
    assert_eq!(report.coordination_no_rattlers, None);
}

fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object().expect("object").keys().cloned().collect()
}

fn set(names: &[&str]) -> BTreeSet<String> {
    names.iter().map(|s| s.to_string()).collect()
}

/// `stress.json` has exactly DESIGN.md's keys (plus the documented
/// additions), `rai` is null when the symmetric shear part is zero (a
/// lattice squeezed along its axes), and the JSON reads back.
#[test]
fn json_layout_and_round_trip() {
    let input = cubic_lattice([3, 2, 2], 1e-3, [0.3, 0.1, 0.2]);
    let report = evaluate(&input);
    let json = serde_json::to_string_pretty(&report).unwrap();
    let v: Value = serde_json::from_str(&json).unwrap();
    assert_eq!(
        keys(&v),
        set(&[
            "time",
            "step",
            "volume",
            "stress",
            "moments",
            "walls",
            "void_ratio",
            "porosity",
            "coordination",
            "coordination_no_rattlers",
            "rattlers",
            "fabric",
            "kinetic_energy",
            "unbalanced_force_ratio",
        ])
    );
    assert_eq!(keys(&v["stress"]), set(&FORMULA_KEYS));
    for key in FORMULA_KEYS {
        let t = &v["stress"][key];
        assert_eq!(keys(t), set(&["tensor", "rai", "aa", "p", "q"]));
        assert!(
            t["rai"].is_null(),
            "{key}: diagonal stress has undefined RAI"
        );
        let rows = t["tensor"].as_array().unwrap();
        assert_eq!(rows.len(), 3);
        assert!(rows.iter().all(|r| r.as_array().unwrap().len() == 3));
    }
    assert_eq!(
        keys(&v["moments"]),
        set(&["volume", "boundary", "difference"])
    );
    assert_eq!(v["walls"].as_array().unwrap().len(), 6);
    for w in v["walls"].as_array().unwrap() {
        assert_eq!(
            keys(w),
            set(&["id", "force", "area", "traction", "sigma_n"])
        );
        assert_eq!(keys(&w["sigma_n"]), set(&FORMULA_KEYS));
    }
    assert_eq!(
        keys(&v["kinetic_energy"]),
        set(&["translational", "rotational", "total"])
    );

    let back: StressReport = serde_json::from_str(&json).unwrap();
    assert_eq!(back.stress.bagi.rai, None);
    assert_eq!(back.walls.len(), report.walls.len());
    for (x, y) in history_values(&back).iter().zip(history_values(&report)) {
        assert!((x - y).abs() <= 1e-15 * y.abs() || (x.is_nan() && y.is_nan()));
    }
}

/// `history.csv` formula columns: 11 per key in DESIGN.md's order, and each
/// value is the tensor component its name says (row = force component).
#[test]
fn history_columns_match_values() {
    let mut input = random_state(9, 6, 12, 4);
    make_consistent(&mut input);
    let report = evaluate(&input);
    let columns = history_columns();
    let values = history_values(&report);
    assert_eq!(columns.len(), 88);
    assert_eq!(values.len(), 88);
    assert_eq!(&columns[..11].join(","), "weber_xx,weber_yy,weber_zz,weber_xy,weber_yz,weber_zx,weber_yx,weber_zy,weber_xz,weber_rai,weber_aa");
    let axis = |c: char| "xyz".find(c).unwrap();
    for (name, value) in columns.iter().zip(&values) {
        let (key, suffix) = name.rsplit_once('_').unwrap();
        let t = report.stress.get(key).expect("known key");
        let expected = match suffix {
            "rai" => t.rai.unwrap_or(f64::NAN),
            "aa" => t.aa,
            s => {
                let mut c = s.chars();
                let (i, j) = (axis(c.next().unwrap()), axis(c.next().unwrap()));
                t.tensor[i][j]
            }
        };
        assert!(
            value == &expected || (value.is_nan() && expected.is_nan()),
            "{name}"
        );
    }
}

#[test]
fn table_lists_every_formula() {
    let report = evaluate(&cubic_lattice([2; 3], 1e-3, [1.0; 3]));
    let table = format_table(&report);
    for key in FORMULA_KEYS {
        assert!(table.contains(key), "{key} missing");
    }
    for word in [
        "RAI",
        "void ratio",
        "coordination",
        "fabric",
        "kinetic energy",
        "wall 5",
    ] {
        assert!(table.contains(word), "{word} missing");
    }
}

#[test]
fn invalid_inputs_are_named() {
    let good = cubic_lattice([2; 3], 1e-3, [1.0; 3]);
    assert_eq!(good.validate(), Ok(()));
    let mut bad = good.clone();
    bad.internal[0].b = 99;
    assert!(matches!(
        bad.validate(),
        Err(InputError::ParticleIndex { index: 99, .. })
    ));
    let mut bad = good.clone();
    bad.external[0].source = ExternalSource::Wall(6);
    assert!(matches!(
        bad.validate(),
        Err(InputError::WallIndex { index: 6, .. })
    ));
    let mut bad = good.clone();
    bad.particles[3].velocity.x = f64::NAN;
    let err = bad.validate().unwrap_err();
    assert!(err.to_string().contains("particle 3"), "{err}");
    let mut bad = good;
    bad.volume = 0.0;
    assert_eq!(bad.validate(), Err(InputError::Volume(0.0)));
}
