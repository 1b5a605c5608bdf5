//! Checkpoint and restart: a resumed run reproduces the uninterrupted one bit for bit, and a
//! run killed at any moment leaves a loadable checkpoint.

mod common;
use common::Csv;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fds-gpu"))
}

/// Columns that measure wall time differ between runs by nature; all others must match.
const TIMING: [&str; 5] = ["wall_s", "t_assembly", "t_factor", "t_solve", "t_other"];

fn strip_timing(csv: &Csv) -> Vec<Vec<String>> {
    let keep: Vec<usize> = (0..csv.header.len())
        .filter(|&i| !TIMING.contains(&csv.header[i].as_str()))
        .collect();
    csv.lines
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i].to_string()).collect()
        })
        .collect()
}

/// Waits (at most 2 minutes, polling every `poll_ms`) until `csv` has more than `lines`
/// lines, then sends SIGTERM to `child` and returns its exit status.
fn sigterm_after_rows(
    child: &mut std::process::Child,
    csv: &std::path::Path,
    lines: usize,
    poll_ms: u64,
) -> std::process::ExitStatus {
    let t0 = std::time::Instant::now();
    while t0.elapsed().as_secs() < 120 {
        if std::fs::read_to_string(csv)
            .map(|t| t.lines().count() > lines)
            .unwrap_or(false)
        {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(poll_ms));
    }
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    child.wait().unwrap()
}

#[test]
fn resume_is_bit_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("straight"), tmp.path().join("split"));
    let common = [
        "--scenario",
        "perturbed-sphere",
        "--mesh",
        "perturbed-sphere:1",
        "--tau",
        "0.01",
        "--quiet",
    ];
    let st = bin()
        .args(common)
        .args(["--steps", "20", "--checkpoint-every", "5", "--out"])
        .arg(&a)
        .status()
        .unwrap();
    assert!(st.success());
    let st = bin()
        .args(common)
        .args(["--steps", "10", "--checkpoint-every", "5", "--out"])
        .arg(&b)
        .status()
        .unwrap();
    assert!(st.success());
    let st = bin()
        .arg("resume")
        .arg(&b)
        .args(["--t-end", "0.2", "--quiet"])
        .status()
        .unwrap();
    assert!(st.success());
    let (ca, cb) = (
        Csv::read(&a.join("diagnostics.csv")),
        Csv::read(&b.join("diagnostics.csv")),
    );
    assert_eq!(ca.rows.len(), 21);
    assert_eq!(
        strip_timing(&ca),
        strip_timing(&cb),
        "resumed diagnostics differ"
    );
    // The time series of frames continues too.
    let pvd = std::fs::read_to_string(b.join("surface.pvd")).unwrap();
    assert!(pvd.contains("surface_000020.vtu"));
}

#[test]
fn sigkill_leaves_a_loadable_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("k");
    let mut child = bin()
        .args([
            "--scenario",
            "perturbed-sphere",
            "--mesh",
            "perturbed-sphere:2",
            "--tau",
            "0.001",
            "--steps",
            "100000",
        ])
        .args([
            "--checkpoint-every",
            "1",
            "--output-every",
            "1000000",
            "--quiet",
            "--out",
        ])
        .arg(&dir)
        .spawn()
        .unwrap();
    let ck = dir.join("checkpoint.bin");
    let t0 = std::time::Instant::now();
    while !ck.exists() && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(ck.exists(), "no checkpoint within 2 minutes");
    // Let a few checkpoint writes happen, then kill without warning.
    std::thread::sleep(std::time::Duration::from_millis(1500));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let c = fds_gpu::run::checkpoint::read(&ck).expect("the last checkpoint is loadable");
    assert!(c.state.step >= 1);
    // And the run continues from it.
    let t_end = (c.state.step + 2) as f64 * 0.001;
    let out = bin()
        .arg("resume")
        .arg(&dir)
        .args(["--t-end", &t_end.to_string(), "--quiet"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn sigterm_checkpoints_and_says_interrupted() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("t");
    let mut child = bin()
        .args([
            "--scenario",
            "perturbed-sphere",
            "--mesh",
            "perturbed-sphere:2",
            "--tau",
            "0.001",
            "--steps",
            "100000",
        ])
        .args([
            "--checkpoint-every",
            "1000000",
            "--quiet",
            "--no-vtu",
            "--out",
        ])
        .arg(&dir)
        .spawn()
        .unwrap();
    let csv = dir.join("diagnostics.csv");
    let st = sigterm_after_rows(&mut child, &csv, 3, 20);
    assert_eq!(st.code(), Some(130));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(
        s["status"].as_str().unwrap().starts_with("interrupted"),
        "{}",
        s["status"]
    );
    fds_gpu::run::checkpoint::read(&dir.join("checkpoint.bin"))
        .expect("checkpoint written on SIGTERM");
}

/// An adaptive run stopped by SIGTERM part-way and resumed is bit-identical to the same
/// run straight through: τ, the controller's memory (its last error, rejections, the
/// proposed τ, the velocity scale) and u^{n−1} of the error estimate travel in the
/// checkpoint.
#[test]
fn adaptive_resume_is_bit_identical() {
    adaptive_resume(&["--tau", "0.01", "--t-end", "1", "--tol", "3e-3"]);
}

/// The same for an adaptive BDF2 run: Y^{n−1}, u^{n−2} and τ_{n−2} travel in the checkpoint
/// too (method §11), and the two-step energy law's memory in the run's extrema.
#[test]
fn bdf2_adaptive_resume_is_bit_identical() {
    // From a smaller first τ: the BDF2 cap (0.043 h³ = 0.024 here) leaves less room above.
    // (Measured: 37 steps, τ from 1e−3 to 1.6e−2, one rejection.)
    adaptive_resume(&[
        "--tau",
        "0.001",
        "--t-end",
        "0.3",
        "--tol",
        "1e-3",
        "--time-scheme",
        "bdf2",
    ]);
}

/// The same on the predicted S* (`--bdf2-surface predicted`, method §11): the predictor is
/// solved again from the checkpointed state, so it needs nothing new in the checkpoint.
/// (Measured: 176 steps, τ from 4.8e−5 to 3.7e−3, 7 rejections; at tol 1e−3 it rejects
/// none.)
#[test]
fn bdf2_predicted_adaptive_resume_is_bit_identical() {
    adaptive_resume(&[
        "--tau",
        "0.001",
        "--t-end",
        "0.3",
        "--tol",
        "1e-5",
        "--time-scheme",
        "bdf2",
        "--bdf2-surface",
        "predicted",
    ]);
}

/// The same with the edge nodes moved back (`--bdf2-recenter`, method §11): the moved
/// nodes, u, H and the history are in the checkpoint, and a resumed run moves the same
/// nodes after the same steps. (Measured: 88 steps, 3 rejections, edge nodes moved after
/// steps 50 and 51; at THETA ≤ 0.12 this coarse sphere's own P2 node offsets are moved
/// and the run stops on the energy law, method §11.) Interrupted after about 60 % of the
/// rows, so that the checkpoint it resumes from holds moved nodes.
#[test]
fn bdf2_recentered_adaptive_resume_is_bit_identical() {
    let csv = adaptive_resume_at(
        &[
            "--tau",
            "0.001",
            "--t-end",
            "0.3",
            "--tol",
            "1e-4",
            "--time-scheme",
            "bdf2",
            "--bdf2-surface",
            "predicted",
            "--bdf2-recenter",
            "0.15",
        ],
        0.6,
    );
    let moved = csv.col("recentered");
    let split = (moved.len() as f64 * 0.6) as usize;
    assert!(
        moved[..split].iter().any(|&n| n > 0.0),
        "no edge node was moved before the interruption"
    );
}

/// The same with the step's own mesh velocity and the exact volume (the bunny's adaptive
/// model, method §10): the (u, Y) block reads only u^n, and the checkpoint carries the rest.
#[test]
fn implicit_mesh_velocity_adaptive_resume_is_bit_identical() {
    adaptive_resume(&[
        "--tau",
        "0.01",
        "--t-end",
        "1",
        "--tol",
        "3e-3",
        "--mesh-velocity",
        "implicit",
        "--exact-volume",
        "on",
    ]);
}

fn adaptive_resume(extra: &[&str]) -> Csv {
    adaptive_resume_at(extra, 1.0 / 3.0)
}

/// [`adaptive_resume`], interrupted after the fraction `at` of the straight run's rows.
fn adaptive_resume_at(extra: &[&str], at: f64) -> Csv {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("straight"), tmp.path().join("split"));
    let common = [
        "--scenario",
        "perturbed-sphere",
        "--mesh",
        "perturbed-sphere:1",
        "--adaptive",
        "--mesh-diffusivity",
        "10",
        "--quiet",
        "--no-vtu",
    ];
    let st = bin()
        .args(common)
        .args(extra)
        .arg("--out")
        .arg(&a)
        .status()
        .unwrap();
    assert!(st.success());
    let rows_a = Csv::read(&a.join("diagnostics.csv")).rows.len();
    let mut child = bin()
        .args(common)
        .args(extra)
        .arg("--out")
        .arg(&b)
        .spawn()
        .unwrap();
    let csv = b.join("diagnostics.csv");
    let st = sigterm_after_rows(&mut child, &csv, (rows_a as f64 * at) as usize, 5);
    assert_eq!(
        st.code(),
        Some(130),
        "the run was to be interrupted part-way"
    );
    let st = bin().arg("resume").arg(&b).arg("--quiet").status().unwrap();
    assert!(st.success());
    let (ca, cb) = (
        Csv::read(&a.join("diagnostics.csv")),
        Csv::read(&b.join("diagnostics.csv")),
    );
    let taus = &ca.col("tau")[1..];
    let (lo, hi) = (
        taus.iter().cloned().fold(f64::INFINITY, f64::min),
        taus.iter().cloned().fold(0.0, f64::max),
    );
    assert!(hi > 4.0 * lo, "the controller changed τ: {lo:e} … {hi:e}");
    assert!(
        ca.col("rejected").last() > Some(&0.0),
        "and rejected a step"
    );
    assert_eq!(
        strip_timing(&ca),
        strip_timing(&cb),
        "resumed adaptive diagnostics differ"
    );
    ca
}

/// A header that JSON cannot hold (∞ once stood in `q_t_max` and made every checkpoint of
/// remeshed runs unloadable): writing it fails with an error that names the field, instead
/// of leaving a checkpoint that does not load.
#[test]
fn a_non_finite_header_value_is_refused_by_name() {
    use fds_gpu::run::{Run, RunOptions};
    let tmp = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        scenario: Some("perturbed-sphere".into()),
        mesh: Some("perturbed-sphere:1".into()),
        steps: Some(1),
        out: Some(tmp.path().join("r")),
        quiet: Some(true),
        vtu: Some(false),
        ..Default::default()
    };
    let cfg = opts.resolve().unwrap();
    let mut run = Run::new(
        cfg,
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    )
    .unwrap();
    let mut p = fds_gpu::mesh::remesh::RemeshParams::from_initial(
        &run.surface,
        fds_gpu::mesh::remesh::LO_FRACTION,
    );
    p.q_t_max = f64::INFINITY;
    run.remesh = Some(p);
    let err = run.checkpoint().unwrap_err().to_string();
    assert!(
        err.contains("non-finite") && err.contains("remesh.q_t_max"),
        "{err}"
    );
    p.q_t_max = f64::MAX;
    run.remesh = Some(p);
    run.checkpoint().expect("a finite header is written");
}
