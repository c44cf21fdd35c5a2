//! VTK output read back by real readers: VTK 9 (Debian `python3-vtk9`, run
//! with `/usr/bin/python3`, override with `FEXDEM_VTK_PYTHON`) and meshio
//! (`pip install meshio`, run with `python3`, override with
//! `FEXDEM_MESHIO_PYTHON`). These tests fail, never skip, when a reader is
//! missing.
//!
//! The files store f64 bits verbatim (raw binary) and Python prints floats
//! in round-trip form, but serde_json's default float parser may be off by
//! one unit in the last place; values are therefore compared to a relative
//! 1e-15 (≈ 4.5 ulp), far below any format error.

use fexdem::io::vtk::{
    gauss_average, orientation_tensor, write_contacts_vtp, write_mesh_vtu, write_particles_vtp,
    write_point_cloud_vtp, write_walls_vtp, CellType, DataArray, MeshCell, ParticleFrame, Pvd,
    Series,
};
use fexdem::io::IoError;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("io_vtk-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

fn run_json(python: &str, script: &str, files: &[&Path], hint: &str) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/python")
        .join(script);
    let out = Command::new(python)
        .arg(&script)
        .args(files)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python} {}: {e}; {hint}", script.display()));
    assert!(
        out.status.success(),
        "{python} {} failed ({hint}):\n{}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("reader prints JSON")
}

/// What VTK reads from each file, keyed by path.
fn vtk_read(files: &[&Path]) -> Value {
    let python = std::env::var("FEXDEM_VTK_PYTHON").unwrap_or_else(|_| "/usr/bin/python3".into());
    run_json(
        &python,
        "vtk_dump.py",
        files,
        "needs Debian's python3-vtk9: apt-get install -y python3-vtk9",
    )
}

fn meshio_read(file: &Path) -> Value {
    let python = std::env::var("FEXDEM_MESHIO_PYTHON").unwrap_or_else(|_| "python3".into());
    run_json(
        &python,
        "meshio_dump.py",
        &[file],
        "needs meshio: pip install meshio",
    )
}

fn entry<'a>(dump: &'a Value, path: &Path) -> &'a Value {
    &dump[path.to_str().expect("utf-8 path")]
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// An array of [x, y, z] arrays, flattened.
fn coords(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array of points")
        .iter()
        .flat_map(numbers)
        .collect()
}

fn usizes(v: &Value) -> Vec<usize> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_u64().expect("integer") as usize)
        .collect()
}

/// Assert that `section` (point_data / cell_data) has exactly these arrays
/// with these component counts.
fn assert_arrays(data: &Value, section: &str, expected: &[(&str, u64)]) {
    let arrays = data[section].as_object().expect("attribute section");
    let mut names: Vec<&str> = arrays.keys().map(String::as_str).collect();
    let mut want: Vec<&str> = expected.iter().map(|(n, _)| *n).collect();
    names.sort_unstable();
    want.sort_unstable();
    assert_eq!(names, want, "{section} array names");
    for (name, components) in expected {
        assert_eq!(
            arrays[*name]["components"].as_u64(),
            Some(*components),
            "{section} {name} components"
        );
    }
}

/// Equal up to the JSON float parsing error (relative 1e-15).
#[track_caller]
fn assert_close(got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "lengths");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-15 * w.abs().max(f64::MIN_POSITIVE),
            "value {k}: read {g}, wrote {w}"
        );
    }
}

fn flat(v: &[Vector3<f64>]) -> Vec<f64> {
    v.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

struct Particles {
    position: Vec<Vector3<f64>>,
    radius: Vec<f64>,
    semi_axes: Vec<Vector3<f64>>,
    rotation: Vec<Matrix3<f64>>,
    velocity: Vec<Vector3<f64>>,
    angular_velocity: Vec<Vector3<f64>>,
    force: Vec<Vector3<f64>>,
    coordination: Vec<i32>,
    id: Vec<i64>,
}

impl Particles {
    /// A sphere, an ellipsoid turned 90° about z (body x along global y) and
    /// an ellipsoid with a general rotation; semi-axes 1 : 0.8 : 0.6 mm.
    fn sample() -> Self {
        let mm = 1e-3;
        let rotation = vec![
            Matrix3::identity(),
            Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2)
                .into_inner(),
            Rotation3::from_scaled_axis(Vector3::new(0.3, -0.5, 0.4)).into_inner(),
        ];
        Self {
            position: vec![
                Vector3::zeros(),
                Vector3::new(5.0 * mm, 0.0, 0.0),
                Vector3::new(0.0, 5.0 * mm, 2.0 * mm),
            ],
            radius: vec![1.2 * mm, 0.0, 0.0],
            semi_axes: vec![
                Vector3::repeat(1.2 * mm),
                Vector3::new(1.0, 0.8, 0.6) * mm,
                Vector3::new(1.0, 0.8, 0.6) * mm,
            ],
            rotation,
            velocity: vec![Vector3::new(0.1, -0.2, 0.3); 3],
            angular_velocity: vec![Vector3::new(1.0, 2.0, 3.0), Vector3::zeros(), Vector3::x()],
            force: vec![
                Vector3::new(0.0, 0.0, -9.81e-3),
                Vector3::new(1e-4, 0.0, 0.0),
                Vector3::new(0.0, -2e-4, 5e-5),
            ],
            coordination: vec![0, 3, 7],
            id: vec![0, 1, 2],
        }
    }

    fn frame(&self) -> ParticleFrame<'_> {
        ParticleFrame {
            position: &self.position,
            radius: &self.radius,
            semi_axes: &self.semi_axes,
            rotation: &self.rotation,
            velocity: &self.velocity,
            angular_velocity: &self.angular_velocity,
            force: &self.force,
            coordination: &self.coordination,
            id: &self.id,
        }
    }
}

/// Half-extent along global axis i of the ellipsoid {R S u : |u| = 1}:
/// h_i = |row i of R S| (support function of an ellipsoid).
fn ellipsoid_half_extent(r: &Matrix3<f64>, s: &Vector3<f64>) -> Vector3<f64> {
    let o = orientation_tensor(r, s);
    Vector3::from_fn(|i, _| o.row(i).norm())
}

#[test]
fn particles_vtp_is_read_by_vtk_and_tensor_glyphs_are_the_ellipsoids() {
    let dir = scratch_dir("particles");
    let path = dir.join("particles_00000.vtp");
    let p = Particles::sample();
    write_particles_vtp(&path, &p.frame()).expect("write particles");
    let dump = vtk_read(&[&path]);
    let d = entry(&dump, &path);

    assert_eq!(d["points"], 3);
    assert_eq!(d["verts"], 3);
    assert_eq!(usizes(&d["cell_types"]), vec![1, 1, 1], "VTK_VERTEX");
    assert_arrays(
        d,
        "point_data",
        &[
            ("radius", 1),
            ("semi_axes", 3),
            ("orientation", 9),
            ("velocity", 3),
            ("angular_velocity", 3),
            ("force", 3),
            ("coordination", 1),
            ("id", 1),
        ],
    );
    assert_arrays(d, "cell_data", &[]);
    let pd = &d["point_data"];
    // VTK's names of the types the header declares (Float64, Int32, Int64).
    assert_eq!(pd["radius"]["type"], "double");
    assert_eq!(pd["coordination"]["type"], "int");
    assert_eq!(pd["id"]["type"], "long long");
    assert_close(&coords(&d["coordinates"]), &flat(&p.position));
    assert_close(&numbers(&pd["radius"]["values"]), &p.radius);
    assert_close(&numbers(&pd["force"]["values"]), &flat(&p.force));
    assert_eq!(
        numbers(&pd["angular_velocity"]["values"]),
        flat(&p.angular_velocity)
    );
    assert_close(&numbers(&pd["coordination"]["values"]), &[0.0, 3.0, 7.0]);
    assert_close(&numbers(&pd["id"]["values"]), &[0.0, 1.0, 2.0]);

    // ParaView's Tensor Glyph (Extract Eigenvalues off, scale 2) must draw
    // each particle's ellipsoid: centred on the particle, with the
    // ellipsoid's half-extents h_i = |row i of R·diag(a,b,c)|. The glyph is
    // an 8×8 polygonal sphere: its vertices include the poles and the
    // equator at multiples of 45°, so for the sphere and the 90° turn the
    // extreme points are vertices (exact), and for a general rotation the
    // inscribed polyhedron reaches at least cos(22.5°)·cos(11.25°) > 0.9 of h.
    // vtkTensorGlyph outputs single-precision points: allow 2e-7 (≈ 2 float
    // ulps) of the largest coordinate magnitude involved.
    let bounds = d["glyph_bounds"].as_array().expect("glyph bounds");
    for (k, b) in bounds.iter().enumerate() {
        let b = numbers(b);
        let h = ellipsoid_half_extent(&p.rotation[k], &p.semi_axes[k]);
        let tol = 2e-7 * (p.position[k].amax() + h.amax());
        for i in 0..3 {
            let centre = 0.5 * (b[2 * i] + b[2 * i + 1]);
            let half = 0.5 * (b[2 * i + 1] - b[2 * i]);
            assert!(
                (centre - p.position[k][i]).abs() < tol,
                "particle {k} axis {i}: glyph centre {centre} vs {}",
                p.position[k][i]
            );
            if k < 2 {
                assert!(
                    (half - h[i]).abs() < tol,
                    "particle {k} axis {i}: glyph half-extent {half} vs ellipsoid {}",
                    h[i]
                );
            } else {
                assert!(
                    half <= h[i] + tol && half >= 0.9 * h[i],
                    "particle {k} axis {i}: glyph half-extent {half} vs ellipsoid {}",
                    h[i]
                );
            }
        }
    }
    // The 90°-about-z ellipsoid has its long axis a = 1 mm along y and
    // b = 0.8 mm along x (a transposed tensor would give the reverse).
    let b1 = numbers(&bounds[1]);
    assert!(
        (b1[3] - b1[2] - 2e-3).abs() < 2e-9,
        "y extent {}",
        b1[3] - b1[2]
    );
    assert!(
        (b1[1] - b1[0] - 1.6e-3).abs() < 2e-9,
        "x extent {}",
        b1[1] - b1[0]
    );
}

#[test]
fn contacts_vtp_are_force_chain_lines() {
    let dir = scratch_dir("contacts");
    let path = dir.join("contacts_00000.vtp");
    let a = vec![Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0)];
    let b = vec![Vector3::new(1.0, 0.0, 0.0), Vector3::new(1.0, 2.0, 0.5)];
    let fnorm = vec![3.5, 0.25];
    let force = vec![Vector3::new(-3.5, 0.0, 0.0), Vector3::new(0.0, -0.2, -0.15)];
    write_contacts_vtp(&path, &a, &b, &fnorm, &force).expect("write contacts");
    let dump = vtk_read(&[&path]);
    let d = entry(&dump, &path);
    assert_eq!(d["points"], 4);
    assert_eq!(d["lines"], 2);
    assert_eq!(d["verts"], 0);
    assert_eq!(usizes(&d["cell_types"]), vec![3, 3], "VTK_LINE");
    assert_eq!(usizes(&d["cell_sizes"]), vec![2, 2]);
    assert_arrays(d, "cell_data", &[("normal_force", 1), ("force", 3)]);
    assert_arrays(d, "point_data", &[("normal_force", 1)]);
    let ends: Vec<Vector3<f64>> = vec![a[0], b[0], a[1], b[1]];
    assert_close(&coords(&d["coordinates"]), &flat(&ends));
    assert_close(&numbers(&d["cell_data"]["normal_force"]["values"]), &fnorm);
    assert_close(&numbers(&d["cell_data"]["force"]["values"]), &flat(&force));
    assert_eq!(
        numbers(&d["point_data"]["normal_force"]["values"]),
        vec![3.5, 3.5, 0.25, 0.25]
    );
}

#[test]
fn walls_vtp_are_quads_with_force_and_id() {
    let dir = scratch_dir("walls");
    let path = dir.join("walls_00000.vtp");
    let bottom = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(1.0, 1.0, 0.0),
        Vector3::new(0.0, 1.0, 0.0),
    ];
    let side = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(0.0, 1.0, 1.0),
        Vector3::new(0.0, 0.0, 1.0),
    ];
    let force = vec![Vector3::new(0.0, 0.0, -10.0), Vector3::new(-2.0, 0.0, 0.0)];
    write_walls_vtp(&path, &[bottom, side], &force, &[4, 0]).expect("write walls");
    let dump = vtk_read(&[&path]);
    let d = entry(&dump, &path);
    assert_eq!(d["points"], 8);
    assert_eq!(d["polys"], 2);
    assert_eq!(usizes(&d["cell_types"]), vec![9, 9], "VTK_QUAD");
    assert_arrays(d, "cell_data", &[("force", 3), ("id", 1)]);
    assert_arrays(d, "point_data", &[]);
    assert_close(&numbers(&d["cell_data"]["force"]["values"]), &flat(&force));
    assert_close(&numbers(&d["cell_data"]["id"]["values"]), &[4.0, 0.0]);
}

/// Gmsh's hex20 edges (corner pairs) in the order of nodes 8..19 (Gmsh
/// manual, "High-order elements"), and tet10 edges for nodes 4..9.
const GMSH_HEX20_EDGES: [(usize, usize); 12] = [
    (0, 1),
    (0, 3),
    (0, 4),
    (1, 2),
    (1, 5),
    (2, 3),
    (2, 6),
    (3, 7),
    (4, 5),
    (4, 7),
    (5, 6),
    (6, 7),
];
const GMSH_TET10_EDGES: [(usize, usize); 6] = [(0, 1), (1, 2), (2, 0), (3, 0), (3, 2), (3, 1)];

/// Append the corners and Gmsh-ordered mid-edge nodes of one element to
/// `nodes`; return its Gmsh connectivity.
fn gmsh_element(
    nodes: &mut Vec<Vector3<f64>>,
    corners: &[Vector3<f64>],
    edges: &[(usize, usize)],
) -> Vec<usize> {
    let first = nodes.len();
    nodes.extend_from_slice(corners);
    nodes.extend(edges.iter().map(|&(a, b)| 0.5 * (corners[a] + corners[b])));
    (first..nodes.len()).collect()
}

/// A hexahedron with distinct, non-parallel edges (corners of the unit cube
/// moved by different amounts) shifted by `offset`.
fn skewed_hex(offset: Vector3<f64>) -> Vec<Vector3<f64>> {
    let cube = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ];
    cube.iter()
        .enumerate()
        .map(|(k, c)| {
            let k = k as f64;
            offset
                + Vector3::new(
                    c[0] + 0.05 * k,
                    c[1] - 0.03 * k * k / 7.0,
                    c[2] + 0.02 * (k - 3.0).abs(),
                )
        })
        .collect()
}

fn tet(offset: Vector3<f64>) -> Vec<Vector3<f64>> {
    vec![
        offset,
        offset + Vector3::new(1.0, 0.1, 0.0),
        offset + Vector3::new(0.2, 0.9, 0.05),
        offset + Vector3::new(0.3, 0.25, 1.1),
    ]
}

/// One cell of each type; `convert` = false writes the quadratic cells in
/// raw Gmsh order (a deliberately wrong file, to show the check has teeth).
fn sample_mesh(convert: bool) -> (Vec<Vector3<f64>>, Vec<MeshCell>) {
    let mut nodes = Vec::new();
    let mut cells = Vec::new();
    let mut add = |kind: CellType, gmsh: Vec<usize>| {
        let vtk = if convert {
            kind.gmsh_to_vtk(&gmsh).expect("node count")
        } else {
            gmsh
        };
        cells.push(MeshCell { kind, nodes: vtk });
    };
    let hex8 = skewed_hex(Vector3::zeros());
    add(CellType::Hex8, gmsh_element(&mut nodes, &hex8, &[]));
    let hex20 = skewed_hex(Vector3::new(2.0, 0.0, 0.0));
    add(
        CellType::Hex20,
        gmsh_element(&mut nodes, &hex20, &GMSH_HEX20_EDGES),
    );
    let tet4 = tet(Vector3::new(0.0, 2.0, 0.0));
    add(CellType::Tet4, gmsh_element(&mut nodes, &tet4, &[]));
    let tet10 = tet(Vector3::new(2.0, 2.0, 0.0));
    add(
        CellType::Tet10,
        gmsh_element(&mut nodes, &tet10, &GMSH_TET10_EDGES),
    );
    (nodes, cells)
}

fn mesh_fields(nodes: &[Vector3<f64>]) -> (Vec<DataArray>, Vec<DataArray>) {
    let displacement: Vec<Vector3<f64>> = nodes.iter().map(|x| 1e-3 * x).collect();
    let stress: Vec<Matrix3<f64>> = (0..4)
        .map(|k| Matrix3::from_fn(|i, j| (10 * k + 3 * i + j) as f64))
        .collect();
    let p: Vec<f64> = stress.iter().map(|s| s.trace() / 3.0).collect();
    (
        vec![DataArray::vectors("displacement", &displacement)],
        vec![
            DataArray::tensors("stress", &stress),
            DataArray::scalars("p", &p),
        ],
    )
}

#[test]
fn mesh_vtu_cell_types_and_quadratic_node_order_as_vtk_reads_them() {
    let dir = scratch_dir("mesh");
    let good = dir.join("mesh_0000.vtu");
    let bad = dir.join("mesh_gmsh_order.vtu");
    let (nodes, cells) = sample_mesh(true);
    let (point_data, cell_data) = mesh_fields(&nodes);
    write_mesh_vtu(&good, &nodes, &cells, &point_data, &cell_data).expect("write mesh");
    let (raw_nodes, raw_cells) = sample_mesh(false);
    write_mesh_vtu(&bad, &raw_nodes, &raw_cells, &point_data, &cell_data).expect("write mesh");
    let dump = vtk_read(&[&good, &bad]);
    let d = entry(&dump, &good);
    assert_eq!(d["points"], 8 + 20 + 4 + 10);
    assert_eq!(d["cells"], 4);
    assert_eq!(usizes(&d["cell_types"]), vec![12, 25, 10, 24]);
    assert_eq!(usizes(&d["cell_sizes"]), vec![8, 20, 4, 10]);
    assert_arrays(d, "point_data", &[("displacement", 3)]);
    assert_arrays(d, "cell_data", &[("stress", 9), ("p", 1)]);
    // Row-major tensor: component 3i+j of cell 1 is sigma_ij = 10 + 3i + j.
    let stress = numbers(&d["cell_data"]["stress"]["values"]);
    assert_close(
        &stress[9..18],
        &[10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0, 18.0],
    );
    // Every edge of the quadratic cells, as VTK defines its corners and
    // middle node, must have its middle node at the edge midpoint (all edges
    // are straight). Coordinates are O(1), so round-off is ~1e-16.
    let err = d["edge_midpoint_error"].as_f64().expect("number");
    assert!(
        err < 1e-12,
        "VTK edge mid-nodes off the edge midpoints by {err}"
    );
    // Without the Gmsh→VTK permutation the same check fails by O(edge length).
    let wrong = entry(&dump, &bad)["edge_midpoint_error"]
        .as_f64()
        .expect("number");
    assert!(
        wrong > 0.3,
        "Gmsh order should misplace mid-edge nodes, error {wrong}"
    );
}

#[test]
fn mesh_vtu_is_read_by_meshio() {
    let dir = scratch_dir("meshio");
    let path = dir.join("mesh_0000.vtu");
    let (nodes, cells) = sample_mesh(true);
    let (point_data, cell_data) = mesh_fields(&nodes);
    write_mesh_vtu(&path, &nodes, &cells, &point_data, &cell_data).expect("write mesh");
    let m = meshio_read(&path);
    assert_close(&coords(&m["points"]), &flat(&nodes));
    let blocks = m["cells"].as_array().expect("cell blocks");
    let types: Vec<&str> = blocks
        .iter()
        .map(|b| b["type"].as_str().expect("type"))
        .collect();
    assert_eq!(
        types,
        vec!["hexahedron", "hexahedron20", "tetra", "tetra10"]
    );
    for (block, cell) in blocks.iter().zip(&cells) {
        let conn = usizes(&block["connectivity"][0]);
        assert_eq!(conn, cell.nodes, "meshio keeps VTK node order");
    }
    assert_eq!(
        usizes(&m["point_data"]["displacement"]["shape"]),
        vec![nodes.len(), 3]
    );
    let stress_blocks = m["cell_data"]["stress"].as_array().expect("stress blocks");
    assert_eq!(stress_blocks.len(), 4);
    for b in stress_blocks {
        assert_eq!(usizes(&b["shape"]).iter().product::<usize>(), 9);
    }
    assert_eq!(m["cell_data"]["p"].as_array().map(Vec::len), Some(4));
}

#[test]
fn gauss_point_cloud_vtp() {
    let dir = scratch_dir("gauss");
    let path = dir.join("gauss_points_0000.vtp");
    // 2×2×2 Gauss points of the unit cube: coordinates (1 ± 1/√3)/2.
    let g = 0.5 / 3f64.sqrt();
    let points: Vec<Vector3<f64>> = (0..8)
        .map(|k| {
            Vector3::new(
                0.5 + if k & 1 == 0 { -g } else { g },
                0.5 + if k & 2 == 0 { -g } else { g },
                0.5 + if k & 4 == 0 { -g } else { g },
            )
        })
        .collect();
    let stress = vec![Matrix3::from_diagonal(&Vector3::new(-1e5, -1e5, -2e5)); 8];
    let p = vec![-4e5 / 3.0; 8];
    let rai = vec![0.01; 8];
    let converged: Vec<u8> = (0..8).map(|k| u8::from(k != 3)).collect();
    let fields = [
        DataArray::tensors("stress", &stress),
        DataArray::scalars("p", &p),
        DataArray::scalars("rai", &rai),
        DataArray::scalars_u8("converged", &converged),
    ];
    write_point_cloud_vtp(&path, &points, &fields).expect("write gauss points");
    let dump = vtk_read(&[&path]);
    let d = entry(&dump, &path);
    assert_eq!(d["points"], 8);
    assert_eq!(d["verts"], 8);
    assert_arrays(
        d,
        "point_data",
        &[("stress", 9), ("p", 1), ("rai", 1), ("converged", 1)],
    );
    assert_eq!(d["point_data"]["converged"]["type"], "unsigned char");
    let flags: Vec<f64> = converged.iter().map(|&c| f64::from(c)).collect();
    assert_close(&numbers(&d["point_data"]["converged"]["values"]), &flags);
    assert_close(&numbers(&d["point_data"]["p"]["values"]), &p);
    assert_eq!(coords(&d["coordinates"]), flat(&points));
}

#[test]
fn pvd_series_of_three_steps_loads_with_times() {
    let dir = scratch_dir("pvd");
    let p = Particles::sample();
    let mut pvd = Pvd::new(&dir.join("particles.pvd"));
    std::fs::create_dir_all(dir.join("vtk")).expect("mkdir");
    let times = [0.0, 5e-7, 1.5e-6];
    for (step, &t) in times.iter().enumerate() {
        let file = format!("vtk/particles_{step:05}.vtp");
        write_particles_vtp(&dir.join(&file), &p.frame()).expect("write step");
        pvd.add(t, &file).expect("add step");
    }
    assert_eq!(pvd.steps().len(), 3);
    // The same series through `Series`, whose files sit next to the .pvd.
    let mut series = Series::new(&dir.join("vtk"), "particles", "vtp", 5);
    for (step, &t) in times.iter().enumerate() {
        series
            .add(step, t, |path| write_particles_vtp(path, &p.frame()))
            .expect("series step");
    }
    assert_eq!(series.file_name(12), "particles_00012.vtp");
    let series_pvd = dir.join("vtk/particles.pvd");
    let series_dump = vtk_read(&[&series_pvd]);
    let series_steps = entry(&series_dump, &series_pvd)["steps"]
        .as_array()
        .expect("steps");
    assert_eq!(series_steps.len(), 3);
    assert_eq!(series_steps[2]["file"], "particles_00002.vtp");
    assert_eq!(series_steps[2]["data"]["points"], 3);
    let pvd_path = dir.join("particles.pvd");
    let dump = vtk_read(&[&pvd_path]);
    let steps = entry(&dump, &pvd_path)["steps"].as_array().expect("steps");
    assert_eq!(steps.len(), 3);
    for (k, s) in steps.iter().enumerate() {
        // The time read back is the simulation time.
        assert_close(&[s["timestep"].as_f64().expect("time")], &[times[k]]);
        assert_eq!(s["file"], format!("vtk/particles_{k:05}.vtp"));
        assert_eq!(s["data"]["points"], 3);
    }
    // No temporary files are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .expect("read dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn inconsistent_lengths_are_refused_with_the_field_name() {
    let dir = scratch_dir("invalid");
    let path = dir.join("particles.vtp");
    let mut p = Particles::sample();
    p.force.pop();
    let err = write_particles_vtp(&path, &p.frame()).expect_err("short force array");
    let message = err.to_string();
    assert!(matches!(err, IoError::Invalid { .. }));
    assert!(
        message.contains("force") && message.contains("particles.vtp"),
        "{message}"
    );
    assert!(!path.exists(), "nothing written on error");

    let bad_cell = [MeshCell {
        kind: CellType::Hex20,
        nodes: (0..8).collect(),
    }];
    let nodes = vec![Vector3::zeros(); 8];
    let err = write_mesh_vtu(&dir.join("m.vtu"), &nodes, &bad_cell, &[], &[])
        .expect_err("hex20 with 8 nodes");
    assert!(err.to_string().contains("expected 20"), "{err}");
    assert_eq!(CellType::Hex20.gmsh_to_vtk(&[0, 1, 2]), None);
}

/// A run directory laid out as DESIGN.md specifies (`DIR/vtk/*.pvd` with
/// particles, contacts and walls; `DIR/mesh.pvd` with `mesh_NNNN.vtu`;
/// Gauss points), filled with a synthetic lattice of ellipsoids whose
/// contact forces grow with depth like a gravity bed. Every series loads in
/// VTK with all its steps (`docs/paraview/show_run.py` opens such a
/// directory; the documentation image is from a real run).
#[test]
fn run_directory_series_all_load_in_vtk() {
    let dir = scratch_dir("run");
    let vtk = dir.join("vtk");
    std::fs::create_dir_all(&vtk).expect("mkdir vtk");
    let (n, spacing) = (5usize, 2.2e-3);
    let side = n as f64 * spacing;
    let index = |i: usize, j: usize, k: usize| (k * n + j) * n + i;
    let mut position = Vec::new();
    let mut rotation = Vec::new();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let c = (i + 3 * j + 7 * k) as f64;
                position.push(
                    Vector3::new(i as f64, j as f64, k as f64) * spacing
                        + Vector3::repeat(0.5 * spacing),
                );
                rotation.push(
                    Rotation3::from_scaled_axis(Vector3::new(0.7 * c.sin(), 0.5 * c.cos(), 0.3))
                        .into_inner(),
                );
            }
        }
    }
    let count = position.len();
    let semi_axes = vec![Vector3::new(1.0, 0.8, 0.6) * 1.3e-3; count];
    // Weight of the grains above: |f| ∝ depth below the top layer.
    let depth = |p: &Vector3<f64>| (side - p.z) / side;
    let (mut a, mut b, mut fnorm, mut fvec) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut coordination = vec![0i32; count];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let p = index(i, j, k);
                let neighbours = [(i + 1, j, k), (i, j + 1, k), (i, j, k + 1)];
                for (ni, nj, nk) in neighbours {
                    if ni < n && nj < n && nk < n {
                        let q = index(ni, nj, nk);
                        let f = 0.02 * depth(&position[p]) * if nk > k { 2.0 } else { 0.5 };
                        a.push(position[p]);
                        b.push(position[q]);
                        fnorm.push(f);
                        fvec.push((position[p] - position[q]).normalize() * f);
                        coordination[p] += 1;
                        coordination[q] += 1;
                    }
                }
            }
        }
    }
    let radius = vec![0.0; count];
    let force: Vec<Vector3<f64>> = position
        .iter()
        .map(|p| Vector3::z() * 0.01 * depth(p))
        .collect();
    let velocity = vec![Vector3::zeros(); count];
    let id: Vec<i64> = (0..count as i64).collect();
    let l = side;
    let quad = |o: Vector3<f64>, u: Vector3<f64>, v: Vector3<f64>| [o, o + u, o + u + v, o + v];
    let walls = [
        quad(Vector3::zeros(), Vector3::x() * l, Vector3::y() * l),
        quad(Vector3::zeros(), Vector3::y() * l, Vector3::z() * l),
        quad(Vector3::zeros(), Vector3::z() * l, Vector3::x() * l),
    ];
    let wall_force = vec![
        Vector3::new(0.0, 0.0, -1.0),
        -Vector3::x() * 0.3,
        -Vector3::y() * 0.3,
    ];
    let mut series: Vec<(&str, Pvd)> = ["particles", "contacts", "walls"]
        .iter()
        .map(|s| (*s, Pvd::new(&vtk.join(format!("{s}.pvd")))))
        .collect();
    for step in 0..2usize {
        let t = step as f64 * 5e-4;
        let frame = ParticleFrame {
            position: &position,
            radius: &radius,
            semi_axes: &semi_axes,
            rotation: &rotation,
            velocity: &velocity,
            angular_velocity: &velocity,
            force: &force,
            coordination: &coordination,
            id: &id,
        };
        let name = |s: &str| format!("{s}_{step:05}.{}", "vtp");
        write_particles_vtp(&vtk.join(name("particles")), &frame).expect("particles");
        write_contacts_vtp(&vtk.join(name("contacts")), &a, &b, &fnorm, &fvec).expect("contacts");
        write_walls_vtp(&vtk.join(name("walls")), &walls, &wall_force, &[0, 1, 2]).expect("walls");
        for (s, pvd) in &mut series {
            pvd.add(t, &name(s)).expect("pvd");
        }
    }
    // A 2×2×6 hex8 column, 0.1 m wide and 0.3 m high, with p(z) = -ρ g (H - z).
    let (nx, nz, h) = (2usize, 6usize, 0.05);
    let node = |i: usize, j: usize, k: usize| (k * (nx + 1) + j) * (nx + 1) + i;
    let mut nodes = Vec::new();
    for k in 0..=nz {
        for j in 0..=nx {
            for i in 0..=nx {
                nodes.push(Vector3::new(i as f64, j as f64, k as f64) * h);
            }
        }
    }
    let mut cells = Vec::new();
    let mut pressure = Vec::new();
    for k in 0..nz {
        for j in 0..nx {
            for i in 0..nx {
                let nodes8 = [
                    node(i, j, k),
                    node(i + 1, j, k),
                    node(i + 1, j + 1, k),
                    node(i, j + 1, k),
                    node(i, j, k + 1),
                    node(i + 1, j, k + 1),
                    node(i + 1, j + 1, k + 1),
                    node(i, j + 1, k + 1),
                ];
                cells.push(MeshCell {
                    kind: CellType::Hex8,
                    nodes: nodes8.to_vec(),
                });
                pressure.push(-2000.0 * 9.81 * (nz as f64 - k as f64 - 0.5) * h);
            }
        }
    }
    let displacement: Vec<Vector3<f64>> =
        nodes.iter().map(|x| Vector3::z() * -1e-4 * x.z).collect();
    let stress: Vec<Matrix3<f64>> = pressure.iter().map(|&p| Matrix3::identity() * p).collect();
    let mut mesh_pvd = Pvd::new(&dir.join("mesh.pvd"));
    for step in 0..2usize {
        let file = format!("mesh_{step:04}.vtu");
        let scale = (step + 1) as f64 / 2.0;
        let p: Vec<f64> = pressure.iter().map(|v| v * scale).collect();
        let point_data = [DataArray::vectors("displacement", &displacement)];
        let cell_data = [
            DataArray::tensors("stress", &stress),
            DataArray::scalars("p", &p),
        ];
        write_mesh_vtu(&dir.join(&file), &nodes, &cells, &point_data, &cell_data).expect("mesh");
        mesh_pvd.add(step as f64, &file).expect("mesh pvd");
    }
    let pvds: Vec<PathBuf> = [
        "vtk/particles.pvd",
        "vtk/contacts.pvd",
        "vtk/walls.pvd",
        "mesh.pvd",
    ]
    .iter()
    .map(|f| dir.join(f))
    .collect();
    let refs: Vec<&Path> = pvds.iter().map(PathBuf::as_path).collect();
    let dump = vtk_read(&refs);
    let expected_points = [count, 2 * a.len(), 12, nodes.len()];
    for (path, points) in pvds.iter().zip(expected_points) {
        let steps = entry(&dump, path)["steps"].as_array().expect("steps");
        assert_eq!(steps.len(), 2, "{}", path.display());
        for s in steps {
            assert_eq!(
                s["data"]["points"].as_u64(),
                Some(points as u64),
                "{}",
                path.display()
            );
        }
    }
    assert_eq!(
        entry(&dump, &pvds[1])["steps"][0]["data"]["lines"].as_u64(),
        Some((3 * n * n * (n - 1)) as u64)
    );
}

/// 2×2×2 Gauss quadrature integrates trilinear fields exactly, so the
/// volume average of a field linear in x over a (affinely mapped) hex equals
/// the field at the centroid.
#[test]
fn gauss_average_of_a_linear_field_is_its_centroid_value() {
    let g = 1.0 / 3f64.sqrt();
    // Hex [0,2]×[0,1]×[0,3]: detJ = (2·1·3)/8 per unit-weight Gauss point.
    let (lx, ly, lz) = (2.0, 1.0, 3.0);
    let mut points = Vec::new();
    for k in 0..8 {
        let xi = |bit: usize| if k & bit == 0 { -g } else { g };
        points.push(Vector3::new(
            0.5 * lx * (1.0 + xi(1)),
            0.5 * ly * (1.0 + xi(2)),
            0.5 * lz * (1.0 + xi(4)),
        ));
    }
    let volumes = vec![lx * ly * lz / 8.0; 8];
    let field = |x: &Vector3<f64>| 3.0 - 2.0 * x.x + 0.5 * x.y + 7.0 * x.z;
    let p: Vec<f64> = points.iter().map(field).collect();
    let centroid = Vector3::new(0.5 * lx, 0.5 * ly, 0.5 * lz);
    let mean = gauss_average(&p, &volumes).expect("average");
    assert!(
        (mean - field(&centroid)).abs() < 1e-13,
        "{mean} vs {}",
        field(&centroid)
    );
    let sigma: Vec<Matrix3<f64>> = p.iter().map(|&v| Matrix3::identity() * v).collect();
    let mean_sigma = gauss_average(&sigma, &volumes).expect("tensor average");
    assert!((mean_sigma - Matrix3::identity() * field(&centroid)).norm() < 1e-12);
    assert_eq!(gauss_average::<f64>(&[], &[]), None);
    assert_eq!(gauss_average(&[1.0], &[0.0]), None);
}
