//! Studies: refinement sequences (error against h and against run time), time-step
//! convergence, work against precision, the paper's Table 1 layout for the Killing scene.
//!
//! One file per study: `convergence` (refinement in h), `time` (τ at a fixed mesh),
//! `stability` (the (Be, Re) stability map) and `killing_table` (Table 1); this file holds
//! the quiet runs they share (run, require completion, reuse a finished run) and the
//! default output directory.

use crate::run::{Run, RunError, RunOptions, Summary};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

mod convergence;
mod killing_table;
mod stability;
mod time;
mod work_precision;

pub use convergence::{convergence, write_convergence, StudyRow, TauScaling};
pub use killing_table::{killing_table, KillingRow};
pub use stability::{stability, StabilityCell};
pub use time::{time_convergence, TimeRow, TimeStudy};
pub use work_precision::{
    observed_order, richardson, work_precision, Reference, WorkPrecision, WorkRow,
    WORK_PRECISION_HEADER,
};

/// Runs one configuration quietly (no VTU) in `dir`; returns its summary, whatever its
/// status, and the run (its final surface and state).
fn run_with_state(
    dir: &Path,
    opts: RunOptions,
    interrupt: Arc<AtomicBool>,
) -> Result<(Summary, Run), RunError> {
    let cfg = quiet_in(dir, opts).resolve()?;
    let mut r = Run::new(cfg, interrupt)?;
    let s = r.execute(&mut |_| {})?;
    Ok((s, r))
}

/// `opts` as a study runs them: in `dir`, quiet, without VTU frames, and at fixed τ unless
/// the study asks for adaptive runs (the bunny scene's default run is adaptive).
fn quiet_in(dir: &Path, mut opts: RunOptions) -> RunOptions {
    opts.out = Some(dir.to_path_buf());
    opts.adaptive = opts.adaptive.or(Some(false));
    opts.quiet = Some(true);
    opts.vtu = Some(false);
    opts
}

/// As [`run_with_state`], the summary only.
fn run_any(dir: &Path, opts: RunOptions, interrupt: Arc<AtomicBool>) -> Result<Summary, RunError> {
    run_with_state(dir, opts, interrupt).map(|(s, _)| s)
}

/// As [`run_with_state`], but a run that did not complete is an error of the study.
fn run_state(
    dir: &Path,
    opts: RunOptions,
    interrupt: Arc<AtomicBool>,
) -> Result<(Summary, Run), RunError> {
    let (s, r) = run_with_state(dir, opts, interrupt)?;
    if s.status != "completed" {
        return Err(RunError::StudyRun {
            dir: dir.display().to_string(),
            status: s.status,
        });
    }
    Ok((s, r))
}

/// As [`run_state`], the summary only.
fn run_one(dir: &Path, opts: RunOptions, interrupt: Arc<AtomicBool>) -> Result<Summary, RunError> {
    run_state(dir, opts, interrupt).map(|(s, _)| s)
}

/// A completed run in `dir` with exactly the configuration `opts` resolves to (as
/// [`run_with_state`] sets it), resumed from its final checkpoint without a step; `None`
/// when there is none, it is of another configuration, or it did not finish.
fn finished_run(
    dir: &Path,
    opts: &RunOptions,
    interrupt: Arc<AtomicBool>,
) -> Result<Option<(Summary, Run)>, RunError> {
    let path = dir.join(crate::run::checkpoint::FILE);
    if !path.exists() {
        return Ok(None);
    }
    let mut cfg = quiet_in(dir, opts.clone()).resolve()?;
    let ck = crate::run::checkpoint::read(&path)?;
    // Where and how often the run wrote its output does not change its result (a study
    // directory may be moved, a plain `fds-gpu run` may be adopted).
    let c = &ck.config;
    cfg.out.clone_from(&c.out);
    (cfg.output_every, cfg.checkpoint_every) = (c.output_every, c.checkpoint_every);
    (cfg.quiet, cfg.vtu) = (c.quiet, c.vtu);
    let done = if cfg.adaptive {
        ck.state.t >= cfg.t_end * (1.0 - 1e-12)
    } else {
        ck.state.step == cfg.steps
    };
    if ck.config != cfg || !done {
        return Ok(None);
    }
    let mut r = Run::resume(dir, None, interrupt)?;
    let mut s = r.execute(&mut |_| {})?;
    // The run's own time, not the few seconds of reopening it.
    s.wall_seconds = ck.wall_seconds;
    Ok((s.status == "completed").then_some((s, r)))
}

/// How a study makes one run: [`run_state`] or [`run_with_state`].
type MakeRun = fn(&Path, RunOptions, Arc<AtomicBool>) -> Result<(Summary, Run), RunError>;

/// The finished run in `dir` when `reuse` asks for it and there is one of this
/// configuration ([`finished_run`]); otherwise `run` makes it ([`run_state`] or
/// [`run_with_state`]).
fn reused_or(
    dir: &Path,
    opts: RunOptions,
    reuse: bool,
    interrupt: Arc<AtomicBool>,
    run: MakeRun,
) -> Result<(Summary, Run), RunError> {
    if reuse {
        if let Some(done) = finished_run(dir, &opts, interrupt.clone())? {
            return Ok(done);
        }
    }
    run(dir, opts, interrupt)
}

/// The t at which every run of a study starts: that of `--start`'s checkpoint, else 0.
fn start_time(base: &RunOptions) -> Result<f64, RunError> {
    match &base.start {
        Some(p) => Ok(crate::run::checkpoint::read_start(p)?.state.t),
        None => Ok(0.0),
    }
}

/// The study's start t₀ ([`start_time`]) and the time from it to `t_end`, which must be
/// after it.
fn time_span(base: &RunOptions, t_end: f64) -> Result<(f64, f64), RunError> {
    let t0 = start_time(base)?;
    if t_end.is_finite() && t_end > t0 {
        Ok((t0, t_end - t0))
    } else {
        Err(RunError::Config(crate::run::ConfigError::Invalid {
            name: "t-end",
            value: t_end.to_string(),
            why: format!("must be after the study's start t = {t0}"),
        }))
    }
}

/// Default output directory of a study.
pub fn default_out(name: &str) -> PathBuf {
    let ts = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from(format!("runs/study-{name}-{ts}"))
}
