//! A full 20-step perturbed-sphere run with the GPU kernels (f64, on the software adapter
//! lavapipe in CI) matches the CPU-twin run in every diagnostics column.

mod common;
use common::Csv;
use std::process::Command;

const TIMING: [&str; 5] = ["wall_s", "t_assembly", "t_factor", "t_solve", "t_other"];

#[test]
fn gpu_f64_run_matches_cpu_run() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |backend: &str| {
        let dir = tmp.path().join(backend);
        let out = Command::new(env!("CARGO_BIN_EXE_fds-gpu"))
            .args([
                "--scenario",
                "perturbed-sphere",
                "--steps",
                "20",
                "--no-vtu",
                "--quiet",
            ])
            .args(["--backend", backend, "--precision", "f64", "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        (out, dir)
    };
    let (gpu, gdir) = run("gpu");
    if !gpu.status.success() {
        let err = String::from_utf8_lossy(&gpu.stderr);
        if err.contains("no GPU adapter") {
            common::skip_or_fail(
                "GPU run check",
                &format!("no GPU adapter (apt install mesa-vulkan-drivers libvulkan1): {err}"),
            );
            return;
        }
        panic!("GPU run failed (lavapipe needs apt mesa-vulkan-drivers libvulkan1): {err}");
    }
    let (cpu, cdir) = run("cpu");
    assert!(cpu.status.success());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(gdir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["backend"], "gpu");
    assert_eq!(s["precision"], "f64");
    let (g, c) = (
        Csv::read(&gdir.join("diagnostics.csv")),
        Csv::read(&cdir.join("diagnostics.csv")),
    );
    assert_eq!(g.rows.len(), 21);
    for (j, name) in g.header.iter().enumerate() {
        if TIMING.contains(&name.as_str()) {
            continue;
        }
        for (rg, rc) in g.rows.iter().zip(&c.rows) {
            let (a, b) = (rg[j], rc[j]);
            // A column neither run evaluated (empty cells) is equal.
            if a.is_nan() && b.is_nan() {
                continue;
            }
            // 1e-10 relative; quantities at round-off level (|Φ(λ)| ~ 1e-16, ∫u at rest)
            // get an absolute floor of 1e-13, far below anything physical here.
            assert!(
                (a - b).abs() <= 1e-10 * a.abs().max(b.abs()) + 1e-13,
                "{name}: gpu {a} cpu {b}"
            );
        }
    }
}
