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
            .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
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
