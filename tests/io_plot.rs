//! PNG plots: the file is a PNG of the announced size, the curves are drawn
//! in their colours, and undrawable points (NaN, y ≤ 0 on a log axis) are
//! skipped instead of failing.

use fexdem::io::plot::{line_plot, render_rgb, series_color, LinePlot, PLOT_SIZE};
use std::path::{Path, PathBuf};

fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("io_plot-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// Number of pixels of exactly this RGB colour.
fn count_color(rgb: &[u8], (r, g, b): (u8, u8, u8)) -> usize {
    rgb.chunks_exact(3).filter(|p| p == &[r, g, b]).count()
}

/// Width and height from the IHDR chunk, which the PNG standard requires to
/// follow the 8-byte signature (bytes 16..24, big-endian).
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR", "first chunk is IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().expect("4 bytes"));
    let h = u32::from_be_bytes(bytes[20..24].try_into().expect("4 bytes"));
    (w, h)
}

fn stress_path() -> Vec<(f64, f64)> {
    (0..=50)
        .map(|k| {
            let p = 1e4 * k as f64;
            (p, 0.6 * p)
        })
        .collect()
}

#[test]
fn line_plot_writes_a_png_of_the_announced_size() {
    let dir = scratch_dir("png");
    let path = dir.join("stress_path.png");
    let path_pq = stress_path();
    let mut rai: Vec<(f64, f64)> = (1..=40)
        .map(|k| (k as f64 * 1e-3, 1.0 / k as f64))
        .collect();
    rai[5].1 = f64::NAN;
    rai[9].1 = -1.0; // skipped on the log axis
    line_plot(
        &path,
        "Triaxial stress path",
        "p (Pa)",
        "q (Pa)",
        &[("bagi", &path_pq), ("nicot_modified", &path_pq[10..])],
        false,
    )
    .expect("linear plot");
    let bytes = std::fs::read(&path).expect("png written");
    assert_eq!(png_size(&bytes), PLOT_SIZE);
    // A 1024×768 white image compresses to a few kB; text, axes and curves
    // make the file clearly larger.
    assert!(bytes.len() > 10_000, "PNG only {} bytes", bytes.len());

    let log_path = dir.join("rai.png");
    line_plot(&log_path, "RAI", "time (s)", "RAI", &[("bagi", &rai)], true).expect("log plot");
    assert_eq!(png_size(&std::fs::read(&log_path).expect("png")), PLOT_SIZE);
    let leftovers = std::fs::read_dir(&dir)
        .expect("dir")
        .filter(|e| {
            e.as_ref()
                .map(|e| e.file_name().to_string_lossy().contains(".tmp-"))
                .unwrap_or(false)
        })
        .count();
    assert_eq!(leftovers, 0, "no temporary file left");
}

#[test]
fn curves_appear_in_their_colours_and_undrawable_series_do_not() {
    let good = stress_path();
    let all_nan = vec![(f64::NAN, 1.0), (2.0, f64::NAN)];
    let negative = vec![(1.0, -1.0), (2.0, 0.0)];
    let series = [
        ("drawn", good.as_slice()),
        ("nan", all_nan.as_slice()),
        ("non-positive", negative.as_slice()),
    ];
    let plot = LinePlot {
        title: "colours",
        x_label: "x",
        y_label: "y",
        series: &series,
        log_y: true,
    };
    let rgb = render_rgb(&plot, (640, 480)).expect("render");
    assert_eq!(rgb.len(), 640 * 480 * 3);
    // Series 0 is positive except its first point (y = 0), and drawn; series 1
    // has no finite point and series 2 no positive y: neither line nor legend
    // entry may appear.
    assert!(count_color(&rgb, series_color(0)) > 200, "series 0 drawn");
    assert_eq!(
        count_color(&rgb, series_color(1)),
        0,
        "all-NaN series skipped"
    );
    assert_eq!(
        count_color(&rgb, series_color(2)),
        0,
        "y <= 0 skipped on log axis"
    );
    // The background is white and there is dark text/axes on it.
    let white = count_color(&rgb, (255, 255, 255));
    assert!(
        white > 640 * 480 / 2 && white < 640 * 480,
        "mostly white, not blank"
    );
    assert!(count_color(&rgb, (0, 0, 0)) > 100, "black axes and labels");
}

#[test]
fn empty_and_degenerate_plots_are_drawn_without_error() {
    let dir = scratch_dir("empty");
    line_plot(&dir.join("empty.png"), "no series", "x", "y", &[], false).expect("no series");
    let empty: Vec<(f64, f64)> = Vec::new();
    line_plot(
        &dir.join("empty_log.png"),
        "empty",
        "x",
        "y",
        &[("e", &empty)],
        true,
    )
    .expect("empty series on log axis");
    let single = vec![(1.0, 5.0)];
    line_plot(
        &dir.join("single.png"),
        "one point",
        "x",
        "y",
        &[("s", &single)],
        false,
    )
    .expect("zero-width range");
    let flat = vec![(0.0, 3.0), (1.0, 3.0)];
    line_plot(
        &dir.join("flat_log.png"),
        "flat",
        "x",
        "y",
        &[("f", &flat)],
        true,
    )
    .expect("constant y on log axis");
    for name in ["empty.png", "empty_log.png", "single.png", "flat_log.png"] {
        let bytes = std::fs::read(dir.join(name)).expect("png");
        assert_eq!(png_size(&bytes), PLOT_SIZE, "{name}");
    }
}

/// A `history.csv` of a drained triaxial path σ = diag(σ1, σ3, σ3) with
/// σ3 = −100 kPa and σ1 = σ3 − 1 kPa·k; Bagi also carries a skew part
/// (σ_xy = −σ_yx = 50 Pa), which must not change q.
fn write_triaxial_history(path: &Path) {
    let mut header = vec!["step".to_owned(), "time".to_owned()];
    for key in ["weber", "bagi"] {
        for c in [
            "xx", "yy", "zz", "xy", "yz", "zx", "yx", "zy", "xz", "rai", "aa",
        ] {
            header.push(format!("{key}_{c}"));
        }
    }
    header.push("kinetic_energy".into());
    let mut text = header.join(",") + "\n";
    for k in 0..20 {
        let (s1, s3) = (-1e5 - 1e3 * k as f64, -1e5);
        let mut row = vec![k.to_string(), format!("{}", k as f64 * 1e-3)];
        for (skew, rai) in [
            (0.0, "null".to_owned()),
            (50.0, format!("{}", 1e-3 / (k + 1) as f64)),
        ] {
            let comps = [s1, s3, s3, skew, 0.0, 0.0, -skew, 0.0, 0.0];
            row.extend(comps.iter().map(|c| format!("{c}")));
            row.push(rai);
            row.push("0".into());
        }
        row.push("1e-9".into());
        text += &(row.join(",") + "\n");
    }
    std::fs::write(path, text).expect("write history");
}

#[test]
fn rve_history_plots_follow_the_triaxial_stress_path() {
    use fexdem::io::csv::read_table;
    use fexdem::io::rve_plots::{formula_histories, plot_rve_history};
    let dir = scratch_dir("history");
    let history = dir.join("history.csv");
    write_triaxial_history(&history);
    let table = read_table(&history).expect("table");
    let curves = formula_histories(&history, &table).expect("histories");
    let keys: Vec<&str> = curves.iter().map(|h| h.key.as_str()).collect();
    assert_eq!(keys, vec!["weber", "bagi"]);
    for h in &curves {
        for (k, &(p, q)) in h.stress_path.iter().enumerate() {
            let (s1, s3) = (-1e5 - 1e3 * k as f64, -1e5);
            // p = (σ1 + 2σ3)/3, q = |σ1 − σ3| for a triaxial state.
            assert!(
                (p - (s1 + 2.0 * s3) / 3.0).abs() < 1e-9,
                "{} p at {k}",
                h.key
            );
            assert!((q - (s1 - s3).abs()).abs() < 1e-9, "{} q at {k}", h.key);
        }
    }
    assert!(
        curves[0].rai.iter().all(|(_, r)| r.is_nan()),
        "null RAI reads as NaN"
    );
    let written = plot_rve_history(&history, &dir.join("plots")).expect("plots");
    assert_eq!(written.len(), 3);
    for path in &written {
        assert_eq!(png_size(&std::fs::read(path).expect("png")), PLOT_SIZE);
    }
}

#[test]
fn volumetric_strain_follows_the_void_ratio_at_constant_solid_volume() {
    use fexdem::io::csv::read_table;
    use fexdem::io::rve_plots::{plot_rve_history, volumetric_strain};
    // V = V_s (1 + e): from e0 = 0.7 to e = 0.7 − 0.01 k the volume change
    // is ΔV/V0 = −0.01 k / 1.7 exactly.
    let dir = scratch_dir("volumetric");
    let history = dir.join("history.csv");
    let mut text = String::from("step,time,void_ratio\n");
    for k in 0..10 {
        text += &format!("{k},{},{}\n", k as f64 * 1e-3, 0.7 - 0.01 * k as f64);
    }
    std::fs::write(&history, text).expect("write history");
    let table = read_table(&history).expect("table");
    let strain = volumetric_strain(&table).expect("void_ratio column");
    assert_eq!(strain.len(), 10);
    for (k, &(t, ev)) in strain.iter().enumerate() {
        assert!((t - k as f64 * 1e-3).abs() < 1e-15);
        let expected = -0.01 * k as f64 / 1.7;
        assert!(
            (ev - expected).abs() < 1e-14,
            "ε_v at {k}: {ev} vs {expected}"
        );
    }
    let written = plot_rve_history(&history, &dir.join("plots")).expect("plots");
    let png = dir.join("plots").join("volumetric_strain.png");
    assert!(written.contains(&png), "{written:?}");
    assert_eq!(png_size(&std::fs::read(&png).expect("png")), PLOT_SIZE);
}
