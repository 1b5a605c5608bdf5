//! PNG plots: the standard run-directory plots, a heatmap and a log–log diagram.

use std::fmt::Write as _;
use std::path::Path;

use fds_gpu::io::atomic::IoError;
use fds_gpu::io::plot::{heatmap, line_plot, loglog_plot, plot_run_dir, Series};

const PNG_MAGIC: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Asserts `path` is a PNG of the standard size with real drawing in it.
fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(bytes[..8], PNG_MAGIC, "{} is not a PNG", path.display());
    // IHDR: width and height, big-endian, at bytes 16..24.
    let w = u32::from_be_bytes(bytes[16..20].try_into().expect("4 bytes"));
    let h = u32::from_be_bytes(bytes[20..24].try_into().expect("4 bytes"));
    assert_eq!((w, h), (1024, 768), "{}", path.display());
    // A blank 1024×768 image compresses to ~3 kB; axes, text and curves add far more.
    assert!(
        bytes.len() > 8_000,
        "{} is only {} bytes: nothing drawn?",
        path.display(),
        bytes.len()
    );
    keep(path);
}

/// Copies the plot to `$FDS_PLOT_TEST_OUT` (if set) so a person can look at it.
fn keep(path: &Path) {
    if let Some(out) = std::env::var_os("FDS_PLOT_TEST_OUT") {
        let out = Path::new(&out);
        std::fs::create_dir_all(out).expect("create FDS_PLOT_TEST_OUT");
        let name = path.file_name().expect("file name");
        std::fs::copy(path, out.join(name)).expect("copy plot");
    }
}

fn no_temp_files(dir: &Path) {
    for e in std::fs::read_dir(dir).expect("read dir").flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "temporary file left behind: {name}");
    }
}

#[test]
fn run_dir_plots() {
    let dir = tempfile::tempdir().expect("temp dir");
    let header = "step,t,area,volume,d_area,d_volume,e_helfrich,e_kinetic,e_total,div_error,\
                  q_s,q_t_max,lambda,phi,omega,l_z,aspect_ratio,d_sphere,wall_s,extra_col";
    let mut csv = format!("{header}\n");
    for i in 0..200 {
        let t = i as f64 * 0.01;
        let e_h = 8.0 * std::f64::consts::PI + (-t).exp();
        let e_k = 0.5 * (1.0 - (-t).exp()) * (-0.5 * t).exp();
        // d_area starts at exactly 0 (skipped on the log axis); one NaN and one inf row.
        let d_area = if i == 0 { 0.0 } else { 1e-10 * t };
        let d_volume = if i == 50 { f64::NAN } else { 1e-12 * (1.0 + t) };
        let q_t = if i == 120 {
            f64::INFINITY
        } else {
            1.2 + 0.1 * t.sin()
        };
        let _ = writeln!(
            csv,
            "{i},{t},{a},{v},{d_area:e},{d_volume:e},{e_h},{e_k},{e},{div:e},{qs},{q_t},\
             {lam},{phi},{om},{lz},{ar},{ds},{w},7",
            a = 4.0 * std::f64::consts::PI,
            v = 4.0 / 3.0 * std::f64::consts::PI,
            e = e_h + e_k,
            div = 1e-9,
            qs = 0.9 - 0.01 * t,
            lam = 0.1,
            phi = -0.2,
            om = 1.0 - (-t).exp(),
            lz = 0.3,
            ar = 1.0 + 0.05 * t,
            ds = 0.05 * (-t).exp(),
            w = 0.01 * i as f64,
        );
    }
    // A short last row (missing cells become NaN) and a blank line.
    csv.push_str("200,2.0,1.0\n\n");
    std::fs::write(dir.path().join("diagnostics.csv"), csv).expect("write csv");

    let written = plot_run_dir(dir.path()).expect("plot_run_dir");
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "energies.png",
            "conservation.png",
            "mesh_quality.png",
            "killing.png"
        ]
    );
    for p in &written {
        assert_eq!(p.parent(), Some(dir.path()));
        assert_png(p);
    }
    no_temp_files(dir.path());
}

#[test]
fn run_dir_with_old_columns_plots_what_exists() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut csv = String::from("step,t,e_helfrich,e_total,q_s\n");
    for i in 0..50 {
        let t = i as f64 * 0.1;
        let _ = writeln!(csv, "{i},{t},{},{},{}", 1.0 + t, 2.0 + t, 0.8);
    }
    std::fs::write(dir.path().join("diagnostics.csv"), csv).expect("write csv");
    let written = plot_run_dir(dir.path()).expect("plot_run_dir");
    let names: Vec<_> = written
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    assert_eq!(names, ["energies.png", "mesh_quality.png"]);
    for p in &written {
        assert_png(p);
    }
    assert!(!dir.path().join("conservation.png").exists());
}

#[test]
fn run_dir_without_csv_is_an_error_naming_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let err = plot_run_dir(dir.path()).expect_err("no csv");
    assert!(matches!(err, IoError::Io { .. }));
    assert!(err.to_string().contains("diagnostics.csv"), "{err}");
}

#[test]
fn loglog_with_reference_slopes() {
    let dir = tempfile::tempdir().expect("temp dir");
    let h: Vec<f64> = (0..5).map(|i| 0.5f64.powi(i + 2)).collect();
    let e2: Vec<f64> = h.iter().map(|h| 0.3 * h.powi(3)).collect();
    let e3: Vec<f64> = h.iter().map(|h| 0.2 * h.powi(4)).collect();
    let mut e_bad = e2.clone();
    e_bad[2] = f64::NAN;
    e_bad[3] = -1.0; // not plottable on a log axis
    let path = dir.path().join("convergence.png");
    loglog_plot(
        &path,
        "L2 error of the position",
        "h",
        "error",
        &[
            Series {
                label: "P2",
                x: &h,
                y: &e2,
            },
            Series {
                label: "P3",
                x: &h,
                y: &e3,
            },
            Series {
                label: "P2 (gaps)",
                x: &h,
                y: &e_bad,
            },
        ],
        &[(3.0, "O(h^3)"), (4.0, "O(h^4)")],
    )
    .expect("loglog_plot");
    assert_png(&path);
    no_temp_files(dir.path());
}

#[test]
fn heatmap_renders_linear_and_log() {
    let dir = tempfile::tempdir().expect("temp dir");
    let xs = [1e-4, 1e-3, 1e-2, 1e-1];
    let ys = [8.0, 16.0, 32.0];
    let mut values = Vec::new();
    for y in ys {
        for x in xs {
            values.push(if x > 5e-2 && y < 10.0 {
                None // e.g. a run that blew up
            } else {
                Some(x * x / y)
            });
        }
    }
    let path = dir.path().join("heatmap_log.png");
    heatmap(
        &path,
        "error vs dt and N",
        "dt",
        "N",
        &xs,
        &ys,
        &values,
        true,
    )
    .expect("heatmap");
    assert_png(&path);

    let lin_values: Vec<Option<f64>> = (0..12).map(|i| Some(i as f64 * 0.5)).collect();
    let path = dir.path().join("heatmap_lin.png");
    heatmap(
        &path,
        "linear",
        "a",
        "b",
        &[0.0, 1.0, 2.0, 3.0],
        &[3.0, 2.0, 1.0],
        &lin_values,
        false,
    )
    .expect("heatmap");
    assert_png(&path);

    // Wrong sizes and non-positive coordinates on log axes are rejected.
    let bad = dir.path().join("bad.png");
    assert!(matches!(
        heatmap(&bad, "", "", "", &xs, &ys, &values[1..], true),
        Err(IoError::Invalid { .. })
    ));
    assert!(matches!(
        heatmap(&bad, "", "", "", &[0.0, 1.0], &[1.0], &[Some(1.0); 2], true),
        Err(IoError::Invalid { .. })
    ));
    assert!(!bad.exists());
    no_temp_files(dir.path());
}

#[test]
fn line_plot_edge_cases() {
    let dir = tempfile::tempdir().expect("temp dir");
    // All values unplottable: still a (marked) plot, no panic.
    let path = dir.path().join("empty.png");
    let x = [0.0, 1.0];
    let y = [f64::NAN, -1.0];
    line_plot(
        &path,
        "empty",
        "t",
        "y",
        &[Series {
            label: "y",
            x: &x,
            y: &y,
        }],
        true,
    )
    .expect("line_plot");
    assert!(std::fs::read(&path).expect("png")[..8] == PNG_MAGIC);
    // A constant series and a single point.
    let path = dir.path().join("flat.png");
    line_plot(
        &path,
        "flat",
        "t",
        "y",
        &[
            Series {
                label: "c",
                x: &[0.0, 1.0, 2.0],
                y: &[5.0, 5.0, 5.0],
            },
            Series {
                label: "p",
                x: &[1.0],
                y: &[5.0],
            },
        ],
        false,
    )
    .expect("line_plot");
    assert_png(&path);
    // Huge values (a blown-up run) still render.
    let path = dir.path().join("huge.png");
    line_plot(
        &path,
        "blow-up",
        "t",
        "e",
        &[Series {
            label: "e",
            x: &[0.0, 1.0, 2.0],
            y: &[-1e308, 1.0, 1.7e308],
        }],
        false,
    )
    .expect("line_plot");
    assert!(std::fs::read(&path).expect("png")[..8] == PNG_MAGIC);
    // Mismatched lengths are an error.
    let r = line_plot(
        &dir.path().join("bad.png"),
        "",
        "",
        "",
        &[Series {
            label: "s",
            x: &[0.0],
            y: &[],
        }],
        false,
    );
    assert!(matches!(r, Err(IoError::Invalid { .. })));
}
