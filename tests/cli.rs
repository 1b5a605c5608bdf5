//! The command line: bad input gives a clear error and a non-zero exit, never a panic.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fds-gpu"))
}

/// Every broken mesh in tests/data/bad: `mesh-info` exits 1 (not 101, a panic) and the
/// message names the file.
#[test]
fn mesh_info_rejects_every_bad_file() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let out = bin().arg("mesh-info").arg(&path).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        assert_eq!(
            out.status.code(),
            Some(1),
            "{name}: exit {:?}, stderr {err}",
            out.status
        );
        assert!(err.starts_with("error: "), "{name}: {err}");
        assert!(
            err.contains(&name),
            "{name}: message does not name the file: {err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
        n += 1;
    }
    assert!(n >= 20, "only {n} broken meshes");
}

#[test]
fn mesh_info_reports_good_meshes() {
    let good = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/good");
    let out = bin()
        .args(["mesh-info", "--json"])
        .arg(good.join("torus.off"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["genus"], 1);
    for spec in ["sphere:2", "perturbed-sphere:1", "bunny:500"] {
        let out = bin().args(["mesh-info", spec, "--json"]).output().unwrap();
        assert!(out.status.success());
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["genus"], 0, "{spec}");
        assert!(v["area"].as_f64().unwrap() > 0.0);
    }
    let out = bin().args(["mesh-info", "bunny:123"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("known: 500, 1500"));
}

/// Every run parameter is validated with a message that names it.
#[test]
fn run_rejects_bad_parameters() {
    let cases: &[(&[&str], &str)] = &[
        (&["--scenario", "nope"], "unknown scenario 'nope'"),
        (&["--scenario", "killing", "--re=-1"], "re"),
        (&["--scenario", "killing", "--be", "0"], "be"),
        (&["--scenario", "killing", "--tau", "NaN"], "tau"),
        (&["--scenario", "killing", "--t-end", "inf"], "t-end"),
        (&["--scenario", "killing", "--order", "4"], "order"),
        (
            &["--scenario", "custom", "--mesh", "/nonexistent/x.off"],
            "x.off",
        ),
        (
            &[
                "--scenario",
                "killing",
                "--out",
                "/proc/fds-gpu-not-writable",
            ],
            "output directory",
        ),
        (
            &["--scenario", "killing", "--config", "/nonexistent.toml"],
            "config file",
        ),
        (
            &[
                "--scenario",
                "killing",
                "--mesh-velocity",
                "implicit",
                "--time-scheme",
                "bdf2",
            ],
            "mesh-velocity",
        ),
    ];
    for (args, want) in cases {
        let out = bin().args(*args).arg("--quiet").output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: expected '{want}' in: {err}");
    }
    // A value that the parser itself refuses is a usage error (exit 2), named as well.
    let out = bin()
        .args([
            "--scenario",
            "killing",
            "--mesh-velocity",
            "forward",
            "--quiet",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("expected lagged or implicit"), "{err}");
}

#[test]
fn unknown_config_keys_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("run.toml");
    std::fs::write(&cfg, "scenario = \"killing\"\nreynolds = 3\n").unwrap();
    let out = bin()
        .arg("run")
        .arg("--config")
        .arg(&cfg)
        .arg("--quiet")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(err.contains("reynolds"), "{err}");
}

/// `study stability --steps-min N` judges every τ over at least N steps: with a horizon
/// shorter than one step, each run still goes N steps, and the CSV header says so.
#[test]
fn stability_study_runs_at_least_steps_min_steps() {
    let out = std::env::temp_dir().join(format!("fds-stab-steps-min-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let status = bin()
        .args([
            "study",
            "stability",
            "--mesh",
            "perturbed-sphere:1",
            "--re",
            "1",
            "--be",
            "2",
            "--tau-over-h3",
            "0.01,0.03",
            "--t-end",
            "1e-9",
            "--steps-min",
            "3",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    for i in 0..2 {
        let text = std::fs::read_to_string(out.join(format!("re1-be2-{i}/summary.json"))).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["steps"], 3, "run {i}: {text}");
    }
    let csv = std::fs::read_to_string(out.join("stability.csv")).unwrap();
    assert!(
        csv.starts_with("# mesh perturbed-sphere:1") && csv.contains("or 3 steps"),
        "{csv}"
    );
    let _ = std::fs::remove_dir_all(&out);
}
