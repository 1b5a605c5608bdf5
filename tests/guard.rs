//! The stability guard: each condition, provoked on purpose, ends the run with a status that
//! names it, a non-zero exit, a loadable last-good checkpoint, and no NaN in any file.

mod common;
use common::Csv;
use std::path::Path;
use std::process::Command;

fn run(dir: &Path, args: &[&str]) -> (Option<i32>, serde_json::Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_fds-gpu"))
        .args(args)
        .args(["--quiet", "--out"])
        .arg(dir)
        .output()
        .unwrap();
    let s = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    (out.status.code(), serde_json::from_str(&s).unwrap())
}

/// summary.json's keys whose value may be `null` because the Rust field is an `Option`
/// (not applicable to this run). serde_json writes a NaN or ∞ as `null` too, so a null
/// anywhere else is a non-finite number that the text search below cannot see.
const OPTIONAL_SUMMARY_KEYS: [&str; 3] = ["mesh_diffusivity", "killing_residuals", "mumps_factors"];

/// Paths of the `null` values in a JSON document.
fn nulls(v: &serde_json::Value, at: &str, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Null => out.push(at.to_string()),
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                nulls(x, &format!("{at}[{i}]"), out);
            }
        }
        serde_json::Value::Object(o) => {
            for (k, x) in o {
                nulls(x, &format!("{at}.{k}"), out);
            }
        }
        _ => {}
    }
}

#[test]
fn null_detection_sees_a_nan_in_json() {
    let v = serde_json::json!({"e_total": f64::NAN, "mesh_diffusivity": null});
    let mut found = Vec::new();
    nulls(&v, "", &mut found);
    found.retain(|p| !OPTIONAL_SUMMARY_KEYS.iter().any(|k| p == &format!(".{k}")));
    assert_eq!(found, vec![".e_total".to_string()]);
}

fn no_nan_anywhere(dir: &Path) {
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let mut found = Vec::new();
    nulls(&summary, "", &mut found);
    found.retain(|p| !OPTIONAL_SUMMARY_KEYS.iter().any(|k| p == &format!(".{k}")));
    assert!(
        found.is_empty(),
        "summary.json holds null (a NaN or ∞ written by serde_json) at {found:?}"
    );
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ["csv", "json", "toml", "pvd"].contains(&ext) {
            let t = std::fs::read_to_string(&p).unwrap().to_ascii_lowercase();
            assert!(
                !t.contains("nan") && !t.contains("inf,"),
                "{} holds a non-finite value",
                p.display()
            );
        }
    }
    let ck =
        fds_gpu::run::checkpoint::read(&dir.join("checkpoint.bin")).expect("loadable checkpoint");
    assert!(ck
        .nodes
        .iter()
        .flatten()
        .chain(ck.state.u.iter().flatten())
        .all(|x| x.is_finite()));
    assert!(ck.state.h.iter().chain(&ck.state.p).all(|x| x.is_finite()));
}

fn check(name: &str, args: &[&str], want: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join(name);
    let (code, s) = run(&dir, args);
    let status = s["status"].as_str().unwrap().to_string();
    println!("{name}: exit {code:?}, {status}");
    assert_eq!(code, Some(1), "{name}: {status}");
    assert!(
        status.starts_with("stopped: ") && status.contains(want),
        "{name}: {status}"
    );
    no_nan_anywhere(&dir);
}

const BASE: [&str; 6] = [
    "--scenario",
    "perturbed-sphere",
    "--mesh",
    "perturbed-sphere:1",
    "--steps",
    "20",
];

#[test]
fn guard_area_bound() {
    check(
        "area",
        &[&BASE[..], &["--max-d-area", "1e-9"]].concat(),
        "ΔA",
    );
}

#[test]
fn guard_volume_bound() {
    check(
        "volume",
        &[
            &BASE[..],
            &["--volume-constraint", "off", "--max-d-volume", "1e-9"],
        ]
        .concat(),
        "ΔV",
    );
}

#[test]
fn guard_mesh_quality_bound() {
    check(
        "quality",
        &[&BASE[..], &["--max-q-s", "1.01"]].concat(),
        "q_S",
    );
}

/// A huge step with stiff bending: the explicit geometry overshoots and E_total explodes (or
/// elements invert first); either way the guard names the cause.
#[test]
fn guard_stiff_huge_step() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("stiff");
    let (code, s) = run(
        &dir,
        &[&BASE[..], &["--tau", "1", "--be", "0.001"]].concat(),
    );
    let status = s["status"].as_str().unwrap();
    println!("stiff: exit {code:?}, {status}");
    assert_eq!(code, Some(1));
    assert!(
        [
            "E_total grew",
            "inverted element",
            "collapsed element",
            "non-finite",
            "ΔA",
            "ΔV",
            "q_S"
        ]
        .iter()
        .any(|w| status.contains(w)),
        "{status}"
    );
    no_nan_anywhere(&dir);
}

/// The energy bound: the coarse bunny with smooth lifting, at rest, releases its bending
/// energy in a burst and then E_total rises within a dozen steps of τ = 1e-5 (method §9, the
/// extreme case); the default 5 % bound per step catches it.
#[test]
fn guard_energy_growth_bound() {
    check(
        "energy",
        &[
            "--scenario",
            "bunny",
            "--mesh",
            "bunny:500",
            "--lift",
            "smooth",
            "--adaptive=off",
            "--tau",
            "1e-5",
            "--steps",
            "40",
            "--no-vtu",
        ],
        "E_total grew",
    );
}

/// With every bound switched off, a huge step must still end in a clear stop on the
/// geometric or numerical conditions: inverted/collapsed elements, non-finite values or a
/// failed solve — never NaN in the files.
#[test]
fn guard_inversion_or_non_finite() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("inv");
    let off = [
        "--max-d-area",
        "1e300",
        "--max-d-volume",
        "1e300",
        "--max-q-s",
        "1e300",
        "--max-energy-growth",
        "1e300",
    ];
    let (code, s) = run(
        &dir,
        &[
            &BASE[..4],
            &["--tau", "10", "--be", "0.0001", "--steps", "200"],
            &off[..],
        ]
        .concat(),
    );
    let status = s["status"].as_str().unwrap();
    println!("inversion: exit {code:?}, {status}");
    assert_eq!(code, Some(1));
    assert!(
        [
            "inverted element",
            "collapsed element",
            "non-finite",
            "linear solve failed"
        ]
        .iter()
        .any(|w| status.contains(w)),
        "{status}"
    );
    no_nan_anywhere(&dir);
}

/// The energy law on the τ = 1e−3 bunny (bunny:5k from rest, which releases its bending
/// energy in a burst): an adaptive run started at τ = 1e−3 rejects that step (and any that
/// raises E_total beyond the bound) and accepts no step whose E_total grows by more than
/// the bound it records (`e_bound`, relative, plus the guard's 1e−6 floor). The
/// growth is read before the step's remeshing event, as the guard sees it. E_total is the
/// one the scene's law checks: the bunny's is the surface's own (method §10). To T = 3e−3
/// the run has a remeshing event (measured: 27 steps, 3 rejected, 8 splits at one event),
/// and its summary counts every factorization of the run, one per attempt in direct mode,
/// across the stepper that the event replaces.
#[test]
fn adaptive_bunny_accepts_no_energy_growth_beyond_the_bound() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bunny");
    let (code, s) = run(
        &dir,
        &[
            "--scenario",
            "bunny",
            "--tau",
            "1e-3",
            "--tau-max",
            "1e-3",
            "--adaptive",
            "--t-end",
            "3e-3",
            "--no-vtu",
        ],
    );
    assert_eq!(code, Some(0), "{}", s["status"]);
    assert!(s["remesh"][0].as_u64().unwrap() > 0, "no remeshing event");
    assert_eq!(
        s["factorizations"].as_u64().unwrap(),
        s["steps"].as_u64().unwrap() + s["rejected_steps"].as_u64().unwrap(),
        "one factorization per attempt"
    );
    let csv = Csv::read(&dir.join("diagnostics.csv"));
    let e = law_energy(&csv);
    assert!(e.len() > 3);
    assert_energy_law(&csv, &e, "E_total");
    assert!(
        s["rejected_steps"].as_u64().unwrap() > 0,
        "τ = 1e-3 from rest is rejected"
    );
    println!(
        "bunny τ = 1e-3 adaptive: {} steps, {} rejected, E_total {} → {}",
        e.len() - 1,
        s["rejected_steps"],
        e[0],
        e[e.len() - 1]
    );
}

/// `--energy-law surface` (method §10): E_total with E_H of the surface's own curvature.
/// Every row carries that E_H (finite), and no accepted step raises that E_total by more
/// than the bound it records (ε alone, plus the 1e−6 floor), read before the step's
/// remeshing event.
#[test]
fn the_surface_energy_law_holds_its_bound() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ps");
    let (code, s) = run(
        &dir,
        &[
            "--scenario",
            "perturbed-sphere",
            "--mesh",
            "perturbed-sphere:1",
            "--adaptive",
            "--energy-law",
            "surface",
            "--t-end",
            "0.2",
            "--no-vtu",
        ],
    );
    assert_eq!(code, Some(0), "{}", s["status"]);
    let csv = Csv::read(&dir.join("diagnostics.csv"));
    let ehs = csv.col("e_helfrich_surface");
    assert!(ehs.len() > 3);
    for (i, e) in ehs.iter().enumerate() {
        assert!(e.is_finite(), "row {i}: no e_helfrich_surface");
    }
    assert_energy_law(&csv, &law_energy(&csv), "the surface's E_total");
}

/// The E_total that the run's energy law checks, per row: with E_H of the surface itself
/// where the run wrote it (`--energy-law surface`), else the scheme's.
fn law_energy(csv: &Csv) -> Vec<f64> {
    let (e, eh, ehs) = (
        csv.col("e_total"),
        csv.col("e_helfrich"),
        csv.col("e_helfrich_surface"),
    );
    (0..e.len())
        .map(|i| {
            if ehs[i].is_finite() {
                e[i] - eh[i] + ehs[i]
            } else {
                e[i]
            }
        })
        .collect()
}

/// No accepted step raises `energy` (one value per row) by more than the bound the row
/// records (`e_bound`, relative, plus the guard's 1e−6 floor), read before the step's
/// remeshing event (`remesh_d_energy`), as the guard sees it.
fn assert_energy_law(csv: &Csv, energy: &[f64], what: &str) {
    let (step, bound, jump) = (
        csv.col("step"),
        csv.col("e_bound"),
        csv.col("remesh_d_energy"),
    );
    for i in 1..energy.len() {
        let before_remesh = energy[i] / (1.0 + jump[i]);
        let growth = (before_remesh - energy[i - 1]) / energy[i - 1];
        assert!(
            growth <= bound[i] * (1.0 + 1e-9) + fds_gpu::run::ENERGY_FLOOR,
            "step {}: {what} grew by {growth:e}, bound {:e}",
            step[i],
            bound[i]
        );
    }
}
