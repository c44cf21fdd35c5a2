//! Gmsh files written by the installed gmsh (meshes/*.msh, regenerate with
//! the commands at the top of each .geo), malformed files, problem files,
//! and the end-to-end `run_problem`.
#![allow(clippy::needless_range_loop)] // index loops over xyz components

use std::path::{Path, PathBuf};

use fexdem::fem::assembly::{element_coords, point_gradients};
use fexdem::fem::element::ElementKind;
use fexdem::fem::generate::box_mesh;
use fexdem::fem::mesh::{parse_msh, Mesh};
use fexdem::fem::quadrature::{element_rule, Integration};
use fexdem::fem::solver::{Model, RunOptions};
use fexdem::fem::{driver, run_problem, FemError, Problem};

fn meshes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("meshes")
}

fn volume(mesh: &Mesh) -> f64 {
    let mut v = 0.0;
    for (e, el) in mesh.elements.iter().enumerate() {
        let x = element_coords(mesh, e);
        for qp in element_rule(el.kind, Integration::Full) {
            v += point_gradients(el.kind, &x[..el.kind.node_count()], qp.xi)
                .unwrap()
                .det_j
                * qp.weight;
        }
    }
    v
}

#[test]
fn shipped_gmsh_meshes_load_with_their_groups_and_volumes() {
    let column = Mesh::read_msh(&meshes().join("column.msh")).unwrap();
    assert_eq!(column.elements.len(), 16);
    assert!(column.elements.iter().all(|e| e.kind == ElementKind::Hex8));
    assert_eq!(column.volume_group("soil").unwrap().len(), 16);
    assert_eq!(column.surface_group("bottom").unwrap().len(), 4);
    assert_eq!(column.surface_group("top").unwrap().len(), 4);
    assert_eq!(column.surface_group("lateral").unwrap().len(), 32);
    assert!((volume(&column) - 2.0).abs() < 1e-12);

    let footing = Mesh::read_msh(&meshes().join("footing.msh")).unwrap();
    assert!(
        (volume(&footing) - 50.0).abs() < 1e-10,
        "footing volume {}",
        volume(&footing)
    );
    for g in [
        "footing", "ground", "bottom", "symmetry", "far", "front", "back",
    ] {
        assert!(!footing.surface_group(g).unwrap().is_empty(), "{g}");
    }

    let plate = Mesh::read_msh(&meshes().join("plate_hole.msh")).unwrap();
    assert!(plate.elements.iter().all(|e| e.kind == ElementKind::Tet10));
    // curved hole approximated by quadratic faces: volume to ~1e-4
    let exact = 0.1 * (1.0 - std::f64::consts::PI * 0.04 / 4.0);
    let v = volume(&plate);
    println!("plate volume {v} vs {exact}");
    assert!(((v - exact) / exact).abs() < 1e-4);
    assert!(!plate.surface_group("hole").unwrap().is_empty());
}

#[test]
fn binary_and_ascii_variants_are_identical() {
    let a = Mesh::read_msh(&meshes().join("column.msh")).unwrap();
    let b = Mesh::read_msh(&meshes().join("column_binary.msh")).unwrap();
    assert_eq!(a.nodes, b.nodes);
    assert_eq!(a.groups, b.groups);
    assert_eq!(a.entity_groups, b.entity_groups);
    assert_eq!(a.elements.len(), b.elements.len());
    for (x, y) in a.elements.iter().zip(&b.elements) {
        assert_eq!((x.kind, x.nodes(), x.entity), (y.kind, y.nodes(), y.entity));
    }
    for (x, y) in a.surfaces.iter().zip(&b.surfaces) {
        assert_eq!((x.kind, x.nodes(), x.entity), (y.kind, y.nodes(), y.entity));
    }
}

fn bad_input(data: &[u8]) -> String {
    match parse_msh(data, "bad.msh") {
        Err(e @ FemError::BadInput(_)) => {
            assert_eq!(e.exit_code(), 2);
            e.to_string()
        }
        Err(e) => panic!("expected a bad-input error, got {e}"),
        Ok(_) => panic!("malformed file accepted"),
    }
}

#[test]
fn malformed_files_give_bad_input_errors_naming_the_line() {
    let text = std::fs::read_to_string(meshes().join("column.msh")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // a node coordinate that is not a number, on a known line
    let node_line = lines.iter().position(|l| *l == "1 1 0").unwrap();
    let mut broken = lines.clone();
    broken[node_line] = "1 abc 0";
    let msg = bad_input(broken.join("\n").as_bytes());
    println!("{msg}");
    assert!(
        msg.contains(&format!("line {}", node_line + 1))
            && msg.contains("abc")
            && msg.contains("node y"),
        "{msg}"
    );
    // truncated in the middle of $Nodes
    let cut = text.find("$EndNodes").unwrap() - 20;
    let msg = bad_input(&text.as_bytes()[..cut]);
    println!("{msg}");
    assert!(
        msg.contains("bad.msh: line ") && msg.contains("end of file"),
        "{msg}"
    );
    // old format
    let msg = bad_input(text.replacen("4.1 0 8", "2.2 0 8", 1).as_bytes());
    assert!(msg.contains("line 2") && msg.contains("4.1"), "{msg}");
    // unsupported element type (prism) in an element block header
    let header = lines.iter().position(|l| l.starts_with("3 1 5 ")).unwrap();
    let mut broken = lines.clone();
    let replaced = lines[header].replacen("3 1 5 ", "3 1 6 ", 1);
    broken[header] = &replaced;
    let msg = bad_input(broken.join("\n").as_bytes());
    assert!(
        msg.contains("unsupported element type 6") && msg.contains(&format!("line {}", header + 1)),
        "{msg}"
    );
    // absurd node count: refused before allocating
    let msg = bad_input(
        text.replacen("27 45 1 45", "27 99999999999999 1 45", 1)
            .as_bytes(),
    );
    assert!(
        msg.contains("number of nodes") && msg.contains("remaining bytes"),
        "{msg}"
    );
    // truncated binary file: the error gives the byte offset
    let bin = std::fs::read(meshes().join("column_binary.msh")).unwrap();
    let msg = bad_input(&bin[..bin.len() / 2]);
    println!("{msg}");
    assert!(msg.contains("(byte "), "{msg}");
}

const COLUMN_PROBLEM: &str = r#"
mesh = "MESH"
[[material]]
group = "soil"
model = "elastic"
young = 1.0e7
poisson = 0.0
[[boundary]]
group = "bottom"
displacement = { x = 0.0, y = 0.0, z = 0.0 }
[[boundary]]
group = "top"
pressure = 2.0e4
[steps]
count = 2
"#;

fn write_problem(dir: &Path, mesh: &str, extra: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("problem.toml");
    let text = COLUMN_PROBLEM.replace("MESH", &meshes().join(mesh).display().to_string()) + extra;
    std::fs::write(&p, text).unwrap();
    p
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fexdem_fem_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Uniaxial compression with ν = 0 and a rough base is still homogeneous:
/// u_z = −p z / E exactly, and the base reaction balances the load p A.
#[test]
fn run_problem_on_ascii_and_binary_meshes_gives_identical_exact_results() {
    let mut csv = Vec::new();
    for mesh in ["column.msh", "column_binary.msh"] {
        let dir = scratch(mesh);
        let problem = write_problem(&dir, mesh, "");
        let out = dir.join("out");
        let summary = run_problem(&problem, &out, &RunOptions::default()).unwrap();
        assert_eq!(summary.steps.len(), 2);
        for f in [
            "convergence.csv",
            "load_displacement.csv",
            "mesh.pvd",
            "mesh_0000.vtu",
            "mesh_0001.vtu",
            "mesh_0002.vtu",
        ] {
            assert!(out.join(f).is_file(), "{f} missing");
        }
        let ld = std::fs::read_to_string(out.join("load_displacement.csv")).unwrap();
        let header: Vec<&str> = ld.lines().next().unwrap().split(',').collect();
        let last: Vec<f64> = ld
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        let col = |name: &str| last[header.iter().position(|h| *h == name).unwrap()];
        let (p, e, h, area) = (2.0e4, 1.0e7, 2.0, 1.0);
        assert!(
            (col("top_uz") - (-p * h / e)).abs() < 1e-10 * p * h / e,
            "top_uz {}",
            col("top_uz")
        );
        assert!(
            (col("bottom_fz") - p * area).abs() < 1e-8 * p * area,
            "bottom reaction {}",
            col("bottom_fz")
        );
        assert!(
            (col("top_fz") + p * area).abs() < 1e-8 * p * area,
            "top load {}",
            col("top_fz")
        );
        csv.push(ld);
        let _ = std::fs::remove_dir_all(&dir);
    }
    assert_eq!(
        csv[0], csv[1],
        "ASCII and binary meshes must give identical results"
    );
}

#[test]
fn problem_file_errors_name_the_file_and_the_key() {
    let dir = scratch("keys");
    let p = write_problem(
        &dir,
        "column.msh",
        "\n[gravity]\ng = [0.0, 0.0, -9.81]\ngravity_factor = 2\n",
    );
    let err = Problem::load(&p).unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    assert_eq!(err.exit_code(), 2);
    assert!(
        msg.contains("problem.toml") && msg.contains("gravity_factor"),
        "{msg}"
    );

    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("gravity_factor = 2\n", "")
        .replace("poisson = 0.0", "poisson = 0.7");
    std::fs::write(&p, text).unwrap();
    let msg = Problem::load(&p).unwrap_err().to_string();
    assert!(
        msg.contains("material[0]") && msg.contains("poisson"),
        "{msg}"
    );

    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("poisson = 0.7", "poisson = 0.2")
        .replace("group = \"top\"", "group = \"roof\"");
    std::fs::write(&p, text).unwrap();
    let err = run_problem(&p, &dir.join("out"), &RunOptions::default()).unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    assert_eq!(err.exit_code(), 2);
    assert!(
        msg.contains("boundary[1]") && msg.contains("'roof'") && msg.contains("top"),
        "{msg}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// All-round confining pressure on a cube with three symmetry planes: the
/// state is uniform, σ = −p I, u_i = −p (1 − 2ν) x_i / E.
#[test]
fn confining_pressure_gives_uniform_isotropic_compression() {
    let toml = r#"
mesh = "generated"
[[material]]
group = "volume"
model = "elastic"
young = 5.0e7
poisson = 0.25
[[boundary]]
group = "xmin"
displacement = { x = 0.0 }
[[boundary]]
group = "ymin"
displacement = { y = 0.0 }
[[boundary]]
group = "zmin"
displacement = { z = 0.0 }
[confining]
pressure = 1.0e5
"#;
    let problem = Problem::from_toml(toml, Path::new("confining.toml")).unwrap();
    let mesh = box_mesh(ElementKind::Tet10, [0.0; 3], [1.0, 2.0, 1.5], [2, 2, 2]);
    let owner = problem.element_materials(&mesh).unwrap();
    let loads = problem.load_case(&mesh, &owner).unwrap();
    let mut model = Model::new(mesh, loads, problem.integration, |e, g| {
        driver::classical_factory(&problem.material[owner[e]], e, g)
    })
    .unwrap();
    model
        .run(&problem.steps.settings(), &mut |_, _| Ok(()), &mut |_| {})
        .unwrap();
    let (p, e, nu) = (1.0e5, 5.0e7, 0.25);
    let strain = -p * (1.0 - 2.0 * nu) / e;
    for (n, x) in model.mesh.nodes.iter().enumerate() {
        for (d, xd) in x.iter().enumerate() {
            assert!(
                (model.u[3 * n + d] - strain * xd).abs() < 1e-10 * strain.abs() * 2.0,
                "node {n}"
            );
        }
    }
    for st in &model.states {
        for mp in &st.materials {
            let s = mp.stress();
            for i in 0..3 {
                assert!((s[i] + p).abs() < 1e-8 * p && s[i + 3].abs() < 1e-8 * p);
            }
        }
    }
}

/// The VTU files are read back by VTK itself (system python3 with
/// python3-vtk9): point and cell counts, the quadratic cell type and the
/// arrays.
#[test]
fn vtu_output_is_read_by_vtk() {
    let python = "/usr/bin/python3";
    let has_vtk = std::process::Command::new(python)
        .args(["-c", "import vtk"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_vtk {
        println!("SKIPPED: {python} with the vtk module (Debian python3-vtk9) is not installed");
        return;
    }
    let dir = scratch("vtk");
    let p = dir.join("plate.toml");
    std::fs::create_dir_all(&dir).unwrap();
    let text = format!(
        r#"
mesh = "{}"
[[material]]
group = "plate"
model = "drucker_prager"
young = 2.0e7
poisson = 0.3
friction_angle = 30.0
cohesion = 2.0e4
hardening = 1.0e6
[[boundary]]
group = "left"
displacement = {{ x = 0.0 }}
[[boundary]]
group = "bottom"
displacement = {{ y = 0.0 }}
[[boundary]]
group = "front"
displacement = {{ z = 0.0 }}
[[boundary]]
group = "right"
traction = [1.5e4, 0.0, 0.0]
[steps]
count = 2
"#,
        meshes().join("plate_hole.msh").display()
    );
    std::fs::write(&p, text).unwrap();
    let out = dir.join("out");
    run_problem(&p, &out, &RunOptions::default()).unwrap();
    let script = r#"
import sys, vtk
r = vtk.vtkXMLUnstructuredGridReader()
r.SetFileName(sys.argv[1])
r.Update()
g = r.GetOutput()
cd = g.GetCellData()
print(g.GetNumberOfPoints(), g.GetNumberOfCells(), g.GetCellType(0),
      cd.GetArray("stress").GetNumberOfComponents(), cd.GetArray("plastic_strain").GetRange()[1] > 0,
      g.GetPointData().GetArray("displacement").GetNumberOfComponents())
"#;
    let o = std::process::Command::new(python)
        .args(["-c", script])
        .arg(out.join("mesh_0002.vtu"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    println!("vtk: {stdout} {}", String::from_utf8_lossy(&o.stderr));
    let plate = Mesh::read_msh(&meshes().join("plate_hole.msh")).unwrap();
    let expected = format!("{} {} 24 9 True 3", plate.nodes.len(), plate.elements.len());
    assert_eq!(stdout.trim(), expected);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The Gmsh→VTK node reordering of hex20 and tet10 is right if VTK itself
/// sums the cell volumes of a sheared mesh to the value our own quadrature
/// gives. (vtkCellSizeFilter triangulates quadratic cells into linear tets
/// through their mid-edge nodes, so the mesh is kept affine, where that is
/// exact; a wrong node order gives overlapping sub-tets and a wrong volume.)
#[test]
fn vtk_computes_the_same_cell_volumes_as_our_quadrature() {
    let python = "/usr/bin/python3";
    let has_vtk = std::process::Command::new(python)
        .args(["-c", "import vtk"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_vtk {
        println!("SKIPPED: {python} with the vtk module (Debian python3-vtk9) is not installed");
        return;
    }
    let dir = scratch("vtkorder");
    std::fs::create_dir_all(&dir).unwrap();
    for kind in [
        ElementKind::Hex8,
        ElementKind::Hex20,
        ElementKind::Tet4,
        ElementKind::Tet10,
    ] {
        let mut mesh = box_mesh(kind, [1.0, 0.0, 0.0], [2.0, 1.2, 0.5], [2, 2, 1]);
        mesh.map_nodes(|[x, y, z]| [x + 0.3 * y - 0.2 * z, 0.9 * y + 0.1 * z, z + 0.25 * x]);
        let ours = volume(&mesh);
        let model = Model::new(mesh, Default::default(), Integration::Full, |_, _| {
            Ok(Box::new(fexdem::fem::LinearElastic::new(1.0, 0.0))
                as Box<dyn fexdem::fem::MaterialPoint>)
        })
        .unwrap();
        let file = dir.join(format!("{kind:?}.vtu"));
        fexdem::fem::output::write_vtu(&file, &model).unwrap();
        let script = r#"
import sys, vtk
r = vtk.vtkXMLUnstructuredGridReader()
r.SetFileName(sys.argv[1])
r.Update()
f = vtk.vtkCellSizeFilter()
f.SetInputConnection(r.GetOutputPort())
f.Update()
v = f.GetOutput().GetCellData().GetArray("Volume")
print(repr(sum(v.GetValue(i) for i in range(v.GetNumberOfTuples()))))
"#;
        let o = std::process::Command::new(python)
            .args(["-c", script])
            .arg(&file)
            .output()
            .unwrap();
        let theirs: f64 = String::from_utf8_lossy(&o.stdout)
            .trim()
            .parse()
            .unwrap_or(f64::NAN);
        println!("{kind:?}: our volume {ours:.12}, VTK {theirs:.12}");
        assert!(
            ((theirs - ours) / ours).abs() < 1e-9,
            "{kind:?}: VTK volume {theirs} vs {ours}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn column(ld: &str, name: &str) -> Vec<f64> {
    let header: Vec<&str> = ld.lines().next().unwrap().split(',').collect();
    let k = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    ld.lines()
        .skip(1)
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
}

/// The shipped example problems run to the end; with a hardening soil the
/// force on the loaded boundary grows monotonically with its displacement.
#[test]
fn shipped_example_problems_run_with_monotone_load_displacement_curves() {
    let options = RunOptions {
        write_vtk: false,
        verbose: false,
    };
    for (file, group) in [
        ("column_triaxial.toml", "top"),
        ("footing_strip.toml", "footing"),
    ] {
        let out = scratch(file);
        let summary = run_problem(&meshes().join(file), &out, &options).unwrap();
        assert_eq!(summary.final_time, 1.0);
        let ld = std::fs::read_to_string(out.join("load_displacement.csv")).unwrap();
        let (uz, fz) = (
            column(&ld, &format!("{group}_uz")),
            column(&ld, &format!("{group}_fz")),
        );
        println!(
            "{file}: {} steps, {} iterations, {} cuts; {group} uz {:?}\n  fz {:?}",
            summary.steps.len(),
            summary.total_iterations,
            summary.total_cuts,
            uz,
            fz
        );
        // loading phase: displacement downwards, the body pushes back harder
        let moving: Vec<usize> = (1..uz.len()).filter(|&i| uz[i] < uz[i - 1]).collect();
        assert!(moving.len() >= 5);
        for &i in &moving {
            assert!(
                fz[i] < fz[i - 1],
                "{file}: force must grow in compression at step {i}"
            );
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}
