//! Shared helpers for the integration tests.
#![allow(dead_code)]

use fds_gpu::run::{Run, RunOptions, Summary};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// One diagnostics.csv as columns by name.
pub struct Csv {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub lines: Vec<String>,
}

impl Csv {
    pub fn read(path: &Path) -> Csv {
        let text = std::fs::read_to_string(path).expect("diagnostics.csv exists");
        let mut it = text.lines();
        let header: Vec<String> = it.next().unwrap().split(',').map(String::from).collect();
        let lines: Vec<String> = it.map(String::from).collect();
        let rows = lines
            .iter()
            // An empty cell (a column the run did not evaluate) reads as NaN.
            .map(|l| {
                l.split(',')
                    .map(|v| {
                        if v.is_empty() {
                            f64::NAN
                        } else {
                            v.parse::<f64>().unwrap()
                        }
                    })
                    .collect()
            })
            .collect();
        Csv {
            header,
            rows,
            lines,
        }
    }

    pub fn col(&self, name: &str) -> Vec<f64> {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("column {name}"));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

/// Runs with options (quiet, no VTU unless asked) into `dir`; returns the summary.
pub fn run(dir: &Path, mut opts: RunOptions) -> Summary {
    opts.out = Some(dir.to_path_buf());
    opts.quiet = Some(true);
    if opts.vtu.is_none() {
        opts.vtu = Some(false);
    }
    let cfg = opts.resolve().expect("valid config");
    let mut r = Run::new(cfg, Arc::new(AtomicBool::new(false))).expect("run set-up");
    r.execute(&mut |_| {}).expect("run executes")
}

/// Whether this is a CI run (`CI` set to anything but empty, `false`, `0`, `no`): there every
/// optional component must be present.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| {
        let v = v.trim().to_ascii_lowercase();
        !v.is_empty() && v != "false" && v != "0" && v != "no"
    })
}

/// A check whose component is missing: under CI it fails (a green CI must mean the check
/// ran); otherwise it prints one line straight to the process's stdout (not through
/// libtest's capture, so it shows without `--nocapture`) and the caller returns.
pub fn skip_or_fail(check: &str, why: &str) {
    use std::io::Write;
    let msg = format!("{check} NOT RUN: {why}");
    assert!(!in_ci(), "{msg} (required when CI=true; run .ci/setup)");
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "\nSKIPPED: {msg}");
    let _ = out.flush();
}

/// The first Python interpreter that imports every module of `modules`: `$FDS_PYTHON`,
/// then Debian's `/usr/bin/python3` (where .ci/setup installs python3-meshio and
/// python3-vtk9), then `python3` on PATH. `None` when none does.
pub fn python_with(modules: &[&str]) -> Option<std::path::PathBuf> {
    let mut candidates: Vec<std::path::PathBuf> = Vec::new();
    if let Some(p) = std::env::var_os("FDS_PYTHON") {
        candidates.push(p.into());
    }
    candidates.push("/usr/bin/python3".into());
    candidates.push("python3".into());
    let import = format!("import {}", modules.join(", "));
    candidates.into_iter().find(|py| {
        std::process::Command::new(py)
            .args(["-c", &import])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// One line straight to the process's stdout (visible without `--nocapture`), for a check
/// whose having run must show in CI's log.
pub fn report(line: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}
