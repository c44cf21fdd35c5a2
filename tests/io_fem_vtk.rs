//! The FEM outputs of a real `fexdem couple` run (the drained triaxial
//! column, `meshes/column_triaxial.toml`: 2×2×4 hex8 on a 1 m × 1 m × 2 m
//! box, Drucker–Prager, 10 load steps) read back by VTK 9 (Debian
//! `python3-vtk9`, `/usr/bin/python3`, override with `FEXDEM_VTK_PYTHON`)
//! and meshio (`python3`, override with `FEXDEM_MESHIO_PYTHON`): the mesh
//! series `mesh.pvd` + `mesh_NNNN.vtu` and the Gauss-point series
//! `gauss_points.pvd` + `gauss_points_NNNN.vtp`. These tests fail, never
//! skip, when a reader is missing.
//!
//! Besides counts, types, names and components, the values are checked
//! against identities that hold for any correct writer:
//! * a cell value is the volume average Σ V_g a_g / Σ V_g of its Gauss points;
//! * Σ_g V_g = the volume of the box, and each element's volume-weighted
//!   Gauss-point centroid is its centroid (the elements are affine boxes,
//!   where the 2×2×2 rule integrates x exactly);
//! * p = tr σ / 3 and q = sqrt(3 J2) at every Gauss point;
//! * the divergence theorem on the discrete fields: Σ_g V_g ε_zz = ∫ ∂u_z/∂z dV
//!   = A (u_z,top − u_z,bottom), exact here (u_z is uniform on the platens,
//!   and the rule is exact for the trilinear field); and, with the virtual
//!   displacement v = z e_z, Σ_g V_g σ_zz = Σ_nodes f_int,z z = H F_top,z at
//!   equilibrium (lateral pressure has no z component, interior forces
//!   vanish to the Newton tolerance).

use fexdem::fem::Mesh;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("io_fem_vtk-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn run_json(python: &str, script: &str, files: &[&Path], hint: &str) -> Value {
    let script = manifest().join("tests/python").join(script);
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

fn vtk_read(file: &Path) -> Value {
    let python = std::env::var("FEXDEM_VTK_PYTHON").unwrap_or_else(|_| "/usr/bin/python3".into());
    let dump = run_json(
        &python,
        "vtk_dump.py",
        &[file],
        "needs Debian's python3-vtk9: apt-get install -y python3-vtk9",
    );
    dump[file.to_str().expect("utf-8 path")].clone()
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

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Run `fexdem couple meshes/column_triaxial.toml --out DIR --quiet`.
fn couple_column(name: &str) -> PathBuf {
    let out = scratch_dir(name).join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_fexdem"))
        .arg("couple")
        .arg(manifest().join("meshes/column_triaxial.toml"))
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .expect("run fexdem couple");
    assert!(
        run.status.success(),
        "fexdem couple failed:\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    out
}

/// Last row of `load_displacement.csv` as (column name → value), and all times.
fn load_displacement(out: &Path) -> (Vec<(String, f64)>, Vec<f64>) {
    let text = std::fs::read_to_string(out.join("load_displacement.csv")).expect("csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    let times = rows.iter().map(|r| r[1]).collect();
    let last = header
        .into_iter()
        .zip(rows.last().expect("a step").iter().copied())
        .collect();
    (last, times)
}

fn column(row: &[(String, f64)], name: &str) -> f64 {
    row.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("column {name}"))
        .1
}

/// Names → components of an attribute section of a vtk_dump dataset.
fn arrays(data: &Value, section: &str) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = data[section]
        .as_object()
        .expect("attribute section")
        .iter()
        .map(|(k, a)| (k.clone(), a["components"].as_u64().expect("components")))
        .collect();
    v.sort();
    v
}

fn expected(list: &[(&str, u64)]) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = list.iter().map(|(n, c)| (n.to_string(), *c)).collect();
    v.sort();
    v
}

fn values(data: &Value, section: &str, name: &str) -> Vec<f64> {
    numbers(&data[section][name]["values"])
}

/// Both series list the 11 states (t = 0 and the 10 load steps) at the
/// times of load_displacement.csv, and every file loads with the expected
/// counts, cell types, arrays and components.
#[test]
fn mesh_and_gauss_point_series_load_in_vtk_with_every_step() {
    let out = couple_column("series");
    let mesh = Mesh::read_msh(&manifest().join("meshes/column.msh")).expect("mesh");
    let (n_nodes, n_cells) = (mesh.nodes.len() as u64, mesh.elements.len() as u64);
    let gauss_per_cell = 8; // full 2×2×2 rule of hex8
    let (_, times) = load_displacement(&out);
    let want_times: Vec<f64> = std::iter::once(0.0).chain(times).collect();

    let meshes = vtk_read(&out.join("mesh.pvd"));
    let gauss = vtk_read(&out.join("gauss_points.pvd"));
    for (series, steps) in [("mesh", &meshes), ("gauss", &gauss)] {
        let steps = steps["steps"].as_array().expect("steps");
        let got_times: Vec<f64> = steps
            .iter()
            .map(|s| s["timestep"].as_f64().expect("time"))
            .collect();
        assert_eq!(got_times.len(), want_times.len(), "{series} step count");
        for (g, w) in got_times.iter().zip(&want_times) {
            assert!((g - w).abs() <= 1e-12 * w.abs().max(1.0), "{series} time");
        }
    }
    for (k, step) in meshes["steps"]
        .as_array()
        .expect("steps")
        .iter()
        .enumerate()
    {
        assert_eq!(step["file"], format!("mesh_{k:04}.vtu"));
        let d = &step["data"];
        assert_eq!(d["points"].as_u64(), Some(n_nodes));
        assert_eq!(d["cells"].as_u64(), Some(n_cells));
        assert!(d["cell_types"]
            .as_array()
            .expect("types")
            .iter()
            .all(|t| t == 12));
        assert_eq!(arrays(d, "point_data"), expected(&[("displacement", 3)]));
        assert_eq!(
            arrays(d, "cell_data"),
            expected(&[
                ("stress", 9),
                ("strain", 9),
                ("p", 1),
                ("q", 1),
                ("plastic_strain", 1)
            ])
        );
    }
    for (k, step) in gauss["steps"].as_array().expect("steps").iter().enumerate() {
        assert_eq!(step["file"], format!("gauss_points_{k:04}.vtp"));
        let d = &step["data"];
        assert_eq!(d["points"].as_u64(), Some(gauss_per_cell * n_cells));
        assert_eq!(d["verts"].as_u64(), Some(gauss_per_cell * n_cells));
        assert!(d["cell_types"]
            .as_array()
            .expect("types")
            .iter()
            .all(|t| t == 1));
        assert_eq!(
            arrays(d, "point_data"),
            expected(&[
                ("stress", 9),
                ("strain", 9),
                ("p", 1),
                ("q", 1),
                ("plastic_strain", 1),
                ("volume", 1),
                ("element", 1),
                ("gauss_point", 1)
            ])
        );
        assert_eq!(d["point_data"]["element"]["type"], "long long");
    }
}

/// The identities of the module doc on the last step (2 % axial
/// shortening, plastic).
#[test]
fn gauss_points_average_to_the_cells_and_satisfy_the_divergence_theorem() {
    let out = couple_column("identities");
    let (last, _) = load_displacement(&out);
    let cells = vtk_read(&out.join("mesh_0010.vtu"));
    let gauss = vtk_read(&out.join("gauss_points_0010.vtp"));
    let n_cells = cells["cells"].as_u64().expect("cells") as usize;
    let volume = values(&gauss, "point_data", "volume");
    let element: Vec<usize> = values(&gauss, "point_data", "element")
        .iter()
        .map(|&e| e as usize)
        .collect();
    let xg: Vec<f64> = gauss["coordinates"]
        .as_array()
        .expect("coordinates")
        .iter()
        .flat_map(numbers)
        .collect();
    let sigma = values(&gauss, "point_data", "stress");
    let eps = values(&gauss, "point_data", "strain");
    let scale = sigma.iter().fold(0.0_f64, |m, s| m.max(s.abs()));
    assert!(scale > 1e4, "the column is loaded: |σ|max = {scale} Pa");

    // Σ V_g = 1 m × 1 m × 2 m.
    let total: f64 = volume.iter().sum();
    assert!((total - 2.0).abs() < 1e-12, "Σ V_g = {total} m³");

    // Cell = volume average of its Gauss points; centroids agree.
    let cell_nodes = cells["coordinates"].as_array().expect("coordinates");
    let connectivity: Vec<Vec<usize>> = meshio_read(&out.join("mesh_0010.vtu"))["cells"][0]
        ["connectivity"]
        .as_array()
        .expect("connectivity")
        .iter()
        .map(|c| numbers(c).iter().map(|&i| i as usize).collect())
        .collect();
    for e in 0..n_cells {
        let mine: Vec<usize> = (0..volume.len()).filter(|&g| element[g] == e).collect();
        assert_eq!(mine.len(), 8, "element {e} Gauss points");
        let ve: f64 = mine.iter().map(|&g| volume[g]).sum();
        for (name, field, comps) in [
            ("stress", &sigma, 9),
            ("strain", &eps, 9),
            (
                "plastic_strain",
                &values(&gauss, "point_data", "plastic_strain"),
                1,
            ),
        ] {
            let cell = values(&cells, "cell_data", name);
            for c in 0..comps {
                let avg: f64 = mine
                    .iter()
                    .map(|&g| volume[g] * field[comps * g + c])
                    .sum::<f64>()
                    / ve;
                let want = cell[comps * e + c];
                assert!(
                    (avg - want).abs() <= 1e-12 * want.abs().max(1e-12 * scale.max(1.0)),
                    "element {e} {name}[{c}]: Gauss average {avg} vs cell {want}"
                );
            }
        }
        for k in 0..3 {
            let centroid: f64 = mine.iter().map(|&g| volume[g] * xg[3 * g + k]).sum::<f64>() / ve;
            let corners: f64 = connectivity[e]
                .iter()
                .map(|&n| cell_nodes[n][k].as_f64().expect("x"))
                .sum::<f64>()
                / 8.0;
            assert!(
                (centroid - corners).abs() < 1e-12,
                "element {e} centroid {k}"
            );
        }
    }

    // p and q from the 9 components.
    let p = values(&gauss, "point_data", "p");
    let q = values(&gauss, "point_data", "q");
    for g in 0..volume.len() {
        let s = &sigma[9 * g..9 * g + 9];
        let mean = (s[0] + s[4] + s[8]) / 3.0;
        let dev: f64 = (0..9)
            .map(|k| s[k] - if k % 4 == 0 { mean } else { 0.0 })
            .map(|d| d * d)
            .sum();
        assert!((p[g] - mean).abs() <= 1e-12 * scale, "p at {g}");
        assert!(
            (q[g] - (1.5 * dev).sqrt()).abs() <= 1e-12 * scale,
            "q at {g}"
        );
    }

    // Divergence theorem on strain: Σ V ε_zz = A (u_top − u_bottom), A = 1 m².
    let du = column(&last, "top_uz") - column(&last, "bottom_uz");
    let int_eps: f64 = (0..volume.len()).map(|g| volume[g] * eps[9 * g + 8]).sum();
    println!("Σ V ε_zz = {int_eps:e} m³, A Δu_z = {du:e} m³");
    assert!(
        (int_eps - du).abs() <= 1e-12 * du.abs(),
        "Σ V ε_zz = {int_eps} m³ vs A Δu_z = {du} m³"
    );
    // Virtual work with v = z e_z: Σ V σ_zz = H F_top,z (bottom at z = 0).
    let f_top = column(&last, "top_fz");
    let int_sigma: f64 = (0..volume.len())
        .map(|g| volume[g] * sigma[9 * g + 8])
        .sum();
    println!(
        "Σ V σ_zz = {int_sigma:e} N·m, H F_top = {:e} N·m, relative gap {:e}",
        2.0 * f_top,
        (int_sigma - 2.0 * f_top) / (2.0 * f_top)
    );
    assert!(
        (int_sigma - 2.0 * f_top).abs() <= 1e-6 * (2.0 * f_top).abs(),
        "Σ V σ_zz = {int_sigma} N·m vs H F_top = {} N·m",
        2.0 * f_top
    );
}

/// meshio reads the same mesh file: the hexahedra with VTK's connectivity,
/// the displacement and every cell array with the same shape and values.
#[test]
fn meshio_reads_the_mesh_files_like_vtk() {
    let out = couple_column("meshio");
    for file in ["mesh_0000.vtu", "mesh_0005.vtu", "mesh_0010.vtu"] {
        let path = out.join(file);
        let vtk = vtk_read(&path);
        let mio = meshio_read(&path);
        let n_cells = vtk["cells"].as_u64().expect("cells");
        let n_points = vtk["points"].as_u64().expect("points");
        assert_eq!(mio["cells"].as_array().expect("blocks").len(), 1);
        assert_eq!(mio["cells"][0]["type"], "hexahedron");
        assert_eq!(
            mio["cells"][0]["connectivity"]
                .as_array()
                .expect("cells")
                .len() as u64,
            n_cells
        );
        let disp = &mio["point_data"]["displacement"];
        assert_eq!(numbers(&disp["shape"]), vec![n_points as f64, 3.0]);
        assert_eq!(
            numbers(&disp["values"]),
            values(&vtk, "point_data", "displacement")
        );
        for (name, comps) in [("stress", 9.0), ("strain", 9.0), ("p", 1.0), ("q", 1.0)] {
            let block = &mio["cell_data"][name][0];
            let shape = numbers(&block["shape"]);
            // meshio keeps NumberOfComponents="1" as a second axis of 1.
            assert_eq!(shape, vec![n_cells as f64, comps], "{file} {name} shape");
            assert_eq!(
                numbers(&block["values"]),
                values(&vtk, "cell_data", name),
                "{file} {name}"
            );
        }
    }
}

/// The integrity check of `fexdem stress` (`io::vtk::check`) accepts every
/// file of the run with the counts VTK reads, and refuses the same files
/// cut short or with a damaged block length.
#[test]
fn the_integrity_check_accepts_the_run_files_and_refuses_damaged_ones() {
    use fexdem::io::vtk::check::{check_appended_bytes, check_appended_file, read_pvd};
    let out = couple_column("check");
    // 2×2×4 hex8: 3·3·5 = 45 nodes, 16 cells; 16 × 8 = 128 Gauss points (vertices).
    for (pvd, per_step) in [("mesh.pvd", (45, 16)), ("gauss_points.pvd", (128, 128))] {
        let steps = read_pvd(&out.join(pvd)).expect("pvd");
        assert_eq!(steps.len(), 11, "{pvd}");
        for (_, file) in &steps {
            let summary = check_appended_file(&out.join(file)).expect("intact file");
            assert_eq!((summary.points, summary.cells), per_step, "{file}");
        }
    }
    let mesh = std::fs::read(out.join("mesh_0010.vtu")).expect("read");
    let cut = check_appended_bytes(&mesh[..mesh.len() - 200]).expect_err("cut file");
    assert!(cut.contains("truncated"), "{cut}");
    let start = mesh
        .windows(30)
        .position(|w| w.starts_with(b"<AppendedData encoding=\"raw\">"))
        .expect("appended");
    let underscore = start + mesh[start..].iter().position(|&b| b == b'_').expect("_");
    let mut flipped = mesh.clone();
    flipped[underscore + 1] ^= 0x08;
    let err = check_appended_bytes(&flipped).expect_err("flipped length");
    assert!(err.contains("its header implies"), "{err}");
}

/// All four element types, on an affinely distorted box x = F X
/// (F = [[1, 0.3, −0.2], [0, 0.9, 0.1], [0.25, 0, 1]], box 2 × 1.2 × 0.5 m,
/// 2 × 2 × 1 cells) under the linear displacement u = G x: each element has
/// as many Gauss points as its full rule (8, 27, 1, 4 for hex8, hex20, tet4,
/// tet10), Σ V_g = det F × 1.2 m³, each
/// element's volume-weighted Gauss-point centroid is the mean of its corners
/// (exact for affine elements), and the strain at every Gauss point is
/// sym G in tensor components (isoparametric elements reproduce a linear
/// field exactly).
#[test]
fn gauss_point_clouds_of_all_element_types_are_exact_on_affine_meshes() {
    use fexdem::fem::element::ElementKind;
    use fexdem::fem::generate::box_mesh;
    use fexdem::fem::quadrature::Integration;
    use fexdem::fem::solver::Model;
    let f = [[1.0, 0.3, -0.2], [0.0, 0.9, 0.1], [0.25, 0.0, 1.0]];
    let det_f = f[0][0] * (f[1][1] * f[2][2] - f[1][2] * f[2][1])
        - f[0][1] * (f[1][0] * f[2][2] - f[1][2] * f[2][0])
        + f[0][2] * (f[1][0] * f[2][1] - f[1][1] * f[2][0]);
    let g = [[1e-3, 2e-4, -5e-4], [4e-4, -2e-3, 1e-4], [0.0, 3e-4, 5e-4]];
    let dir = scratch_dir("kinds");
    // (kind, Gauss points per element, corner nodes per element)
    for (kind, per_element, corners) in [
        (ElementKind::Hex8, 8, 8),
        (ElementKind::Hex20, 27, 8),
        (ElementKind::Tet4, 1, 4),
        (ElementKind::Tet10, 4, 4),
    ] {
        let mut mesh = box_mesh(kind, [0.0; 3], [2.0, 1.2, 0.5], [2, 2, 1]);
        mesh.map_nodes(|x| [0, 1, 2].map(|i| f[i][0] * x[0] + f[i][1] * x[1] + f[i][2] * x[2]));
        let mut model = Model::new(mesh, Default::default(), Integration::Full, |_, _| {
            Ok(Box::new(fexdem::fem::LinearElastic::new(1.0e6, 0.25))
                as Box<dyn fexdem::fem::MaterialPoint>)
        })
        .expect("model");
        for (n, x) in model.mesh.nodes.iter().enumerate() {
            for (i, row) in g.iter().enumerate() {
                model.u[3 * n + i] = (0..3).map(|j| row[j] * x[j]).sum();
            }
        }
        let file = dir.join(format!("mesh_{kind:?}.vtu"));
        fexdem::fem::output::write_vtu(&file, &model).expect("write");
        let cloud = vtk_read(&dir.join(format!("gauss_points_{kind:?}.vtp")));
        let cells = meshio_read(&file)["cells"][0]["connectivity"].clone();
        let nodes = vtk_read(&file)["coordinates"].clone();
        let n_cells = cells.as_array().expect("cells").len();
        let points = cloud["points"].as_u64().expect("points") as usize;
        assert_eq!(points, n_cells * per_element, "{kind:?}");
        let volume = values(&cloud, "point_data", "volume");
        let total: f64 = volume.iter().sum();
        assert!(
            (total - det_f * 1.2).abs() < 1e-12,
            "{kind:?}: Σ V_g = {total}"
        );
        let element = values(&cloud, "point_data", "element");
        let xg: Vec<f64> = cloud["coordinates"]
            .as_array()
            .expect("coordinates")
            .iter()
            .flat_map(numbers)
            .collect();
        for e in 0..n_cells {
            let mine: Vec<usize> = (0..points).filter(|&p| element[p] as usize == e).collect();
            let ve: f64 = mine.iter().map(|&p| volume[p]).sum();
            let corner_ids: Vec<usize> = numbers(&cells[e])
                .iter()
                .take(corners)
                .map(|&i| i as usize)
                .collect();
            for k in 0..3 {
                let centroid: f64 =
                    mine.iter().map(|&p| volume[p] * xg[3 * p + k]).sum::<f64>() / ve;
                let mean: f64 = corner_ids
                    .iter()
                    .map(|&n| nodes[n][k].as_f64().expect("x"))
                    .sum::<f64>()
                    / corners as f64;
                assert!(
                    (centroid - mean).abs() < 1e-12,
                    "{kind:?} element {e} axis {k}"
                );
            }
        }
        let strain = values(&cloud, "point_data", "strain");
        for p in 0..points {
            for i in 0..3 {
                for j in 0..3 {
                    let want = 0.5 * (g[i][j] + g[j][i]);
                    let got = strain[9 * p + 3 * i + j];
                    assert!(
                        // 1e-12 relative to |G| ≈ 2e-3: round-off of B u.
                        (got - want).abs() < 2e-15,
                        "{kind:?} point {p} ε_{i}{j} = {got}, want {want}"
                    );
                }
            }
        }
    }
}
