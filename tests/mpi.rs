//! The MPI build (`--features mpi`, binary `fds-gpu-mpi`): `mpirun -np 2` gives the
//! sequential build's diagnostics to 1e−9 relative, and a bad mesh ends both ranks with one
//! message and a non-zero exit.
//!
//! The tests build the MPI program themselves (`cargo build --release --features mpi --bin
//! fds-gpu-mpi`, a no-op when it is up to date) in a target directory of its own,
//! `<target>/mpi`: `cargo test` holds the lock of its own target directory while the tests
//! run, and the sequential `fds-gpu` beside them must stay what it is. Nothing is skipped:
//! a failed build fails the tests with cargo's output.

mod common;

use common::Csv;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The MPI program, built once per test process.
fn mpi_bin() -> PathBuf {
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    BUILT
        .get_or_init(|| {
            let seq = PathBuf::from(env!("CARGO_BIN_EXE_fds-gpu"));
            // <target>/release/fds-gpu → <target>/mpi
            let target = seq
                .parent()
                .and_then(Path::parent)
                .ok_or("no target directory")?
                .join("mpi");
            let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
            let out = Command::new(cargo)
                .args([
                    "build",
                    "--release",
                    "--features",
                    "mpi",
                    "--bin",
                    "fds-gpu-mpi",
                ])
                .arg("--target-dir")
                .arg(&target)
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .output()
                .map_err(|e| format!("cargo: {e}"))?;
            if !out.status.success() {
                return Err(format!(
                    "building the MPI program failed (apt-get install libmumps-dev openmpi-bin \
                     libopenmpi-dev; .ci/setup):\n{}",
                    String::from_utf8_lossy(&out.stderr)
                ));
            }
            Ok(target.join("release").join("fds-gpu-mpi"))
        })
        .clone()
        .unwrap_or_else(|e| panic!("{e}"))
}

/// One mpirun at a time: two jobs of 2 ranks on this 2-core machine would each bind their
/// ranks to the same cores.
static MPI_JOBS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `cmd` to its end with a deadline: a rank left waiting would hang the suite, which
/// is itself the failure to catch.
fn watched(mut cmd: Command, what: &str, deadline: Duration) -> Output {
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: {e} (apt-get install openmpi-bin; .ci/setup)"));
    let pid = child.id();
    let start = Instant::now();
    let waiter = std::thread::spawn(move || child.wait_with_output().unwrap());
    while !waiter.is_finished() {
        if start.elapsed() > deadline {
            let _ = Command::new("kill").arg(pid.to_string()).status();
            panic!("{what} did not end within {deadline:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    waiter.join().unwrap()
}

/// `mpirun -np N fds-gpu-mpi ARGS`: root in CI, oversubscribed (this machine has 2 cores).
fn mpirun_cmd(np: usize, args: &[&str]) -> Command {
    mpirun_with(np, &[], args)
}

/// The same with extra mpirun options before the program.
fn mpirun_with(np: usize, options: &[&str], args: &[&str]) -> Command {
    let mut c = Command::new("mpirun");
    c.args(["--allow-run-as-root", "--oversubscribe"])
        .args(options)
        .arg("-np")
        .arg(np.to_string())
        .arg(mpi_bin())
        .args(args);
    c
}

fn mpirun(np: usize, args: &[&str], deadline: Duration) -> Output {
    watched(
        mpirun_cmd(np, args),
        &format!("mpirun -np {np} {args:?}"),
        deadline,
    )
}

fn seq(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fds-gpu"))
        .args(args)
        .output()
        .unwrap()
}

/// Every column but the timings agrees to `rel` relative, |a − b| ≤ rel · max(|a|, |b|,
/// s): s is the column's natural scale where the value is a cancellation of O(s) terms (the
/// momentum ∫u against max|u|·|S|, l_z against max|u|·|S|·R, ω against max|u|/R, with R
/// the radius of the sphere of the same area), else the absolute floor `floor` (the rule of
/// scripts/compare-diagnostics.py). The ranks split the fronts of the factorization
/// differently from one process, so the sums are reordered: each solve changes in
/// round-off (κ·ε ≈ 1e−12 here), far below 1e−9 over 20 steps of a stable run; an error in
/// the distributed solve (a wrong right-hand side, a rank missing its part) is O(1).
fn assert_equal_diagnostics(a: &Path, b: &Path, rel: f64, floor: f64) {
    let (ca, cb) = (
        Csv::read(&a.join("diagnostics.csv")),
        Csv::read(&b.join("diagnostics.csv")),
    );
    assert_eq!(ca.header, cb.header);
    assert_eq!(ca.rows.len(), cb.rows.len(), "{a:?} vs {b:?}: row counts");
    let mut worst = (0.0f64, String::new());
    let (max_u, area) = (ca.col("max_u"), ca.col("area"));
    let scale = |name: &str, i: usize| {
        let r = (area[i] / (4.0 * std::f64::consts::PI)).sqrt();
        match name {
            "momentum_x" | "momentum_y" | "momentum_z" => max_u[i] * area[i],
            "l_z" => max_u[i] * area[i] * r,
            "omega" => max_u[i] / r,
            _ => floor,
        }
    };
    for (j, name) in ca.header.iter().enumerate() {
        if name == "wall_s" || name.starts_with("t_") || name.ends_with("_s") {
            continue;
        }
        for (i, (ra, rb)) in ca.rows.iter().zip(&cb.rows).enumerate() {
            let (x, y) = (ra[j], rb[j]);
            if x == y || (x.is_nan() && y.is_nan()) {
                continue;
            }
            let d = (x - y).abs() / x.abs().max(y.abs()).max(scale(name, i));
            // A NaN on one side only is a difference too.
            if d.is_nan() || d > rel {
                panic!("{name} row {i}: {x:e} vs {y:e} (relative {d:.2e} > {rel:e})");
            }
            if d > worst.0 {
                worst = (d, format!("{name} row {i}"));
            }
        }
    }
    common::report(&format!(
        "mpi: {} vs {}: largest relative difference {:.2e} ({})",
        a.display(),
        b.display(),
        worst.0,
        worst.1
    ));
}

/// np = 2 against the sequential build on perturbed-sphere:2, 20 steps, k = 2 and k = 3.
#[test]
fn two_ranks_give_the_sequential_diagnostics() {
    let _one = MPI_JOBS.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    for k in ["2", "3"] {
        let s = tmp.path().join(format!("seq-k{k}"));
        let m = tmp.path().join(format!("np2-k{k}"));
        let args = [
            "--scenario",
            "perturbed-sphere",
            "--mesh",
            "perturbed-sphere:2",
            "--order",
            k,
            "--steps",
            "20",
            "--no-vtu",
            "--quiet",
            "--out",
        ];
        let out = seq(&[&args[..], &[s.to_str().unwrap()]].concat());
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let out = mpirun(
            2,
            &[&args[..], &[m.to_str().unwrap()]].concat(),
            Duration::from_secs(300),
        );
        assert!(
            out.status.success(),
            "mpirun: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(m.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["mpi_ranks"], 2, "the solve ran on two ranks");
        let f = &summary["mumps_factors"];
        assert!(
            f["max_rank_memory_mb"].as_u64().unwrap() < f["memory_mb"].as_u64().unwrap(),
            "the factors were shared: {f}"
        );
        assert_eq!(summary["status"], "completed");
        assert_equal_diagnostics(&s, &m, 1e-9, 1e-5);
    }
}

/// A mesh with a hole: rank 0 reports it once, every rank ends, the exit status is non-zero.
#[test]
fn a_bad_mesh_ends_every_rank_with_one_message() {
    let _one = MPI_JOBS.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    let mesh = tmp.path().join("open.off");
    std::fs::write(&mesh, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
    let out = mpirun(
        2,
        &[
            "--mesh",
            mesh.to_str().unwrap(),
            "--steps",
            "2",
            "--quiet",
            "--out",
            tmp.path().join("out").to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "exit {:?}: {err}", out.status);
    assert_eq!(
        err.matches("error: ").count(),
        1,
        "one message from rank 0, none from rank 1: {err}"
    );
    assert!(
        err.contains("open.off") && err.contains("open (boundary) edge"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// examples/slurm/bunny.sbatch outside Slurm (its mpirun fallback, np = 2) on a small
/// bunny for two steps: the job script's command line is one the program accepts.
#[test]
fn the_slurm_example_runs_outside_slurm() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("bunny");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let _one = MPI_JOBS.lock().unwrap_or_else(|e| e.into_inner());
    let mut cmd = Command::new("bash");
    cmd.arg(root.join("examples/slurm/bunny.sbatch"))
        .current_dir(root)
        .env_remove("SLURM_JOB_ID")
        .env("BIN", mpi_bin())
        .env("OUT", &out_dir)
        .env("MESH", "bunny:500")
        .env("ORDER", "2")
        .env("T_END", "2e-5")
        .env("MPIRUN_FLAGS", "--allow-run-as-root");
    let out = watched(cmd, "examples/slurm/bunny.sbatch", Duration::from_secs(300));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["mpi_ranks"], 2);
    assert_eq!(summary["order"], 2);
}

/// The rank processes mpirun started (its children named fds-gpu-mpi).
fn ranks_of(mpirun: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // pid (comm) state ppid …: comm may hold spaces, so split after the last ')'.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let comm = &stat[open + 1..close];
        let ppid = stat[close + 1..].split_whitespace().nth(1);
        if comm.starts_with("fds-gpu-mpi") && ppid == Some(&mpirun.to_string()) {
            out.push(pid);
        }
    }
    out
}

/// SIGTERM to every rank, as `scancel` or srun's Ctrl-C deliver it: the ranks other than 0
/// ignore it and finish the step's solve, rank 0 ends its step, writes its checkpoint, says
/// "interrupted" and finalizes MPI, and the others leave with it. mpirun runs with
/// orte_abort_on_non_zero_status = 0, srun's default behaviour: it does not kill the other
/// ranks when rank 0 exits with 130, so a rank 0 that exits without sending them the
/// finalize leaves them waiting and the test fails on its deadline (measured: the version
/// that called exit(130) inside the run command hung here). mpirun then reports 0, so the
/// status is not asserted. The sequential build resumes the checkpoint to the end.
#[test]
fn a_termination_signal_checkpoints_and_ends_every_rank() {
    let _one = MPI_JOBS.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("r");
    let mut cmd = mpirun_with(
        2,
        &["--mca", "orte_abort_on_non_zero_status", "0"],
        &[
            "--scenario",
            "perturbed-sphere",
            "--mesh",
            "perturbed-sphere:2",
            "--steps",
            "100000",
            "--checkpoint-every",
            "5",
            "--no-vtu",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    let mut child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let csv = dir.join("diagnostics.csv");
    let start = Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 12 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no progress in 120 s"
        );
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(50));
    }
    let ranks = ranks_of(child.id());
    assert_eq!(ranks.len(), 2, "two rank processes under mpirun: {ranks:?}");
    for pid in &ranks {
        let st = Command::new("kill")
            .args(["-TERM", &pid.to_string()])
            .status()
            .unwrap();
        assert!(st.success());
    }
    let waited = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if waited.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            for pid in &ranks {
                let _ = Command::new("kill")
                    .args(["-KILL", &pid.to_string()])
                    .status();
            }
            panic!("the ranks did not end within 60 s of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(
        err.contains("interrupted at step"),
        "exit {status:?}: {err}"
    );
    let out = seq(&["resume", dir.to_str().unwrap(), "--t-end", "0.2", "--quiet"]);
    assert!(
        out.status.success(),
        "the checkpoint resumes: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}
