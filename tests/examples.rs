//! The example configs at the paper's settings parse, resolve and run a short time.

use std::process::Command;

fn run_config(name: &str, extra: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name);
    let out = Command::new(env!("CARGO_BIN_EXE_fds-gpu"))
        .arg("run")
        .arg("--config")
        .arg(&cfg)
        .args(extra)
        .args(["--quiet", "--out"])
        .arg(tmp.path().join("r"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("r/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["status"], "completed");
    let resolved = std::fs::read_to_string(tmp.path().join("r/config.toml")).unwrap();
    assert!(resolved.contains("order = "), "resolved config written");
}

/// One step at the paper's mesh and k = 3.
#[test]
fn killing_example_runs() {
    run_config("killing.toml", &["--t-end", "0.004"]);
}

/// One step at the paper's mesh and k = 3.
#[test]
fn perturbed_sphere_example_runs() {
    run_config("perturbed-sphere.toml", &["--t-end", "0.005"]);
}

/// The paper's bunny (70k triangles, k = 3: 2.5 million unknowns) does not fit a test
/// machine; its config is run with the coarsest shipped mesh and k = 2 for one step, which
/// checks every other key of the file.
#[test]
fn bunny_example_parses_and_runs_coarse() {
    run_config(
        "bunny.toml",
        &["--mesh", "bunny:500", "--order", "2", "--t-end", "1e-5"],
    );
}

/// The adaptive config at the paper's mesh and k = 3, for a few steps.
#[test]
fn perturbed_sphere_adaptive_example_runs() {
    run_config("perturbed-sphere-adaptive.toml", &["--t-end", "0.02"]);
}
