//! Acceptance tests of the time step (method §5, §9): rest state, energy law, volume
//! constraint. Small meshes; the longer studies are commands quoted in docs/results/time-step.md.

mod common;
use common::{run, Csv};
use fds_gpu::run::RunOptions;

fn opts(scenario: &str, mesh: &str, tau: f64, steps: usize, vc: bool) -> RunOptions {
    RunOptions {
        scenario: Some(scenario.into()),
        mesh: Some(mesh.into()),
        order: Some(2),
        tau: Some(tau),
        steps: Some(steps),
        volume_constraint: Some(vc),
        ..Default::default()
    }
}

/// A sphere at rest stays at rest up to the first-step transient (method §9): the spurious
/// velocity decays, and it and the mesh motion shrink with h (≥ 4× from level 2 to 3;
/// second-order consistency of the P2 geometry would give about 2² = 4 per halving of h).
#[test]
fn sphere_at_rest_stays_at_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let mut max_u20 = Vec::new();
    let mut max_dx = Vec::new();
    for level in [2, 3] {
        let dir = tmp.path().join(format!("l{level}"));
        let s = run(
            &dir,
            opts("custom", &format!("sphere:{level}"), 1e-3, 20, false),
        );
        assert_eq!(s.status, "completed");
        let csv = Csv::read(&dir.join("diagnostics.csv"));
        let mu = csv.col("max_u");
        println!(
            "level {level}: max|u| step 1 {:e}, step 20 {:e}, max|X−X0| {:e}",
            mu[1], mu[20], s.max_displacement
        );
        assert!(mu[20] < mu[1], "max|u| must decay after the first step");
        max_u20.push(mu[20]);
        max_dx.push(s.max_displacement);
    }
    assert!(
        max_u20[0] / max_u20[1] >= 4.0,
        "max|u|(20) ratio {}",
        max_u20[0] / max_u20[1]
    );
    assert!(
        max_dx[0] / max_dx[1] >= 4.0,
        "max|X−X0| ratio {}",
        max_dx[0] / max_dx[1]
    );
}

/// BGN's (K) sends the nodes towards its tangential equilibrium by a τ-independent amount
/// every step, so the mesh motion per unit time grows like 1/τ; the rate form
/// (`--mesh-diffusivity D`) moves them by O(τ) (Y_t ≈ Dτ × the BGN residual while Dτ
/// times the stiffest mesh mode is ≪ 1). One step from rest on the perturbed sphere with
/// the bending force off (Be = 1e12): u¹ = 0, so Y·ν = 0 and max|Y| is the tangential
/// motion alone. τ = 1e-4 against 1e-5 as an order, log₁₀ of the ratio: 0 for (K), 1 for
/// the rate form (asserted as the first-order criterion, ≥ 0.8, and ≤ 1 + 0.05).
#[test]
fn rate_form_of_bgn_moves_the_nodes_by_order_tau() {
    let tmp = tempfile::tempdir().unwrap();
    let order = |d: Option<f64>| {
        let disp = |tau: f64| {
            let mut o = opts("perturbed-sphere", "perturbed-sphere:2", tau, 1, true);
            o.mesh_diffusivity = d;
            o.be = Some(1e12);
            let dir = tmp.path().join(format!("{}-{tau}", d.unwrap_or(0.0)));
            run(&dir, o).max_displacement
        };
        (disp(1e-4) / disp(1e-5)).log10()
    };
    let (paper, rate) = (order(None), order(Some(1.0)));
    println!("order in τ of max|Y¹| (τ = 1e-4, 1e-5): (K) {paper:.4}, rate form {rate:.4}");
    assert!(
        paper.abs() < 0.2,
        "(K): the tangential motion should not scale with τ"
    );
    assert!((0.8..1.05).contains(&rate), "rate form: order {rate}");
}

/// With the constraint on, the λ guard holds λ = 0 on the sphere (Φ_δ ≈ 0, method §9), and
/// the run equals the unconstrained one.
#[test]
fn lambda_guard_on_sphere() {
    let tmp = tempfile::tempdir().unwrap();
    let on = run(
        &tmp.path().join("on"),
        opts("custom", "sphere:2", 1e-3, 20, true),
    );
    let off = run(
        &tmp.path().join("off"),
        opts("custom", "sphere:2", 1e-3, 20, false),
    );
    assert_eq!(
        on.lambda_guarded_steps, 20,
        "the guard must hold λ = 0 in every step"
    );
    assert_eq!(off.lambda_guarded_steps, 0);
    let a = Csv::read(&tmp.path().join("on/diagnostics.csv"));
    let b = Csv::read(&tmp.path().join("off/diagnostics.csv"));
    assert!(a.col("lambda").iter().all(|&l| l == 0.0));
    for name in ["area", "volume", "e_total", "max_u", "div_error"] {
        for (x, y) in a.col(name).iter().zip(b.col(name)) {
            assert!(
                (x - y).abs() <= 1e-12 * y.abs().max(1e-300),
                "{name}: {x} vs {y}"
            );
        }
    }
}

/// Energy law: E_total = ½∫|u|² + E_H may not grow by more than τ²·E_total(0) per step
/// (the semi-implicit Euler step dissipates exactly up to its O(τ²) local error from the
/// explicit geometry; relaxation times here are ≥ 1, so |d²E/dt²| ≤ E(0)).
#[test]
fn energy_law_perturbed_sphere() {
    let tmp = tempfile::tempdir().unwrap();
    let tau = 0.01;
    // The paper's (K) and the rate form of BGN (`--mesh-diffusivity`).
    for d in [None, Some(10.0)] {
        let dir = tmp.path().join(format!("{}", d.unwrap_or(0.0)));
        let mut o = opts("perturbed-sphere", "perturbed-sphere:2", tau, 30, true);
        o.mesh_diffusivity = d;
        let s = run(&dir, o);
        assert_eq!(s.status, "completed");
        let e = Csv::read(&dir.join("diagnostics.csv")).col("e_total");
        let bound = tau * tau * e[0];
        for w in e.windows(2) {
            assert!(
                w[1] - w[0] <= bound,
                "D = {d:?}: E_total grew by {} > {bound}",
                w[1] - w[0]
            );
        }
        assert!(e[e.len() - 1] < 0.95 * e[0], "bending must relax the shape");
    }
}

/// Volume constraint: |Φ(λ)| at round-off every step, and ΔV after 100 steps at least
/// 100× smaller than without the constraint.
#[test]
fn volume_constraint_holds_volume() {
    let tmp = tempfile::tempdir().unwrap();
    let on = run(
        &tmp.path().join("on"),
        opts("perturbed-sphere", "perturbed-sphere:2", 1e-3, 100, true),
    );
    let off = run(
        &tmp.path().join("off"),
        opts("perturbed-sphere", "perturbed-sphere:2", 1e-3, 100, false),
    );
    println!(
        "ΔV on {:e}, off {:e}, phi_max {:e}",
        on.e_volume, off.e_volume, on.phi_max
    );
    assert!(on.phi_max <= 1e-10, "|Φ(λ)|/∫|u| = {}", on.phi_max);
    assert_eq!(on.lambda_guarded_steps, 0);
    let dv_on = Csv::read(&tmp.path().join("on/diagnostics.csv")).col("d_volume");
    let dv_off = Csv::read(&tmp.path().join("off/diagnostics.csv")).col("d_volume");
    assert!(
        dv_off[100] >= 100.0 * dv_on[100],
        "ΔV on {} off {}",
        dv_on[100],
        dv_off[100]
    );
}

/// `--exact-volume` (method §10, *Exact volume*): λ makes the enclosed volume of the new
/// surface itself equal V^n, so over 100 steps of τ = 1e−2 (perturbed-sphere:1) the volume
/// stays at V⁰ to round-off (each step's secant stops at the volume's round-off, 16ε max|x|
/// |S|/3 ≈ 5e−15 of |Ω| here; the bound allows 100 steps of that), while the paper's linearized
/// constraint drifts by O(τ²) per step: at least 1e−6 here. E_H(T) may differ by the O(τ)
/// change of λ only (a first-order scheme's error): within 5 %.
#[test]
fn exact_volume_holds_the_enclosed_volume_to_round_off() {
    let tmp = tempfile::tempdir().unwrap();
    let o = |exact: bool, out: &str| RunOptions {
        exact_volume: Some(exact),
        mesh_diffusivity: Some(10.0),
        out: Some(tmp.path().join(out)),
        ..opts("perturbed-sphere", "perturbed-sphere:1", 1e-2, 100, true)
    };
    let lin = run(&tmp.path().join("lin"), o(false, "lin"));
    let exact = run(&tmp.path().join("exact"), o(true, "exact"));
    let dv = |d: &str| {
        Csv::read(&tmp.path().join(d).join("diagnostics.csv"))
            .col("d_volume")
            .iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()))
    };
    let (dv_lin, dv_exact) = (dv("lin"), dv("exact"));
    println!("max ΔV: linearized {dv_lin:e}, exact {dv_exact:e}");
    assert!(dv_exact <= 1e-12, "max ΔV with --exact-volume {dv_exact:e}");
    assert!(
        dv_lin >= 1e-6,
        "the linearized constraint's drift {dv_lin:e}"
    );
    let rel = (exact.e_helfrich_final - lin.e_helfrich_final).abs() / lin.e_helfrich_final;
    assert!(rel < 0.05, "E_H(T) moved by {rel:e}");
}

/// First order in τ on a fixed mesh: the Killing scene on sphere:1 (k = 2) to T = 0.5,
/// against τ = 5e−4. Euler's error is O(τ), so the EOC of u(T), E_H(T) and E_kin(T) must
/// be ≥ 0.8 (the bound). The nodal positions X(T) are not asserted: the BGN
/// equation (K) slides the nodes tangentially by a τ-independent amount per step (docs/results/time-step.md,
/// `examples/bgn_creep.rs`), which spoils the EOC of X on coarse meshes.
#[test]
fn first_order_in_tau_on_the_killing_scene() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rows = fds_gpu::study::time_convergence(
        &fds_gpu::study::TimeStudy::new(
            "killing",
            "sphere:1",
            2,
            &[0.04, 0.02, 0.01, 0.005, 0.0005],
            0.5,
        ),
        dir.path(),
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    )
    .expect("study");
    assert_eq!(rows.len(), 4);
    for r in &rows[1..] {
        println!(
            "τ = {}: err u {:.3e} (EOC {:.2}), E_H {:.3e} ({:.2}), E_kin {:.3e} ({:.2}), X EOC {:.2}, dist {:.3e} ({:.2}); successive EOC {:.2?}",
            r.tau, r.err_u, r.eoc[1], r.err_e_helfrich, r.eoc[2], r.err_e_kinetic, r.eoc[3], r.eoc[0], r.err_dist, r.eoc[5], r.eoc_diff
        );
        for c in 1..4 {
            assert!(r.eoc[c] >= 0.8, "τ = {}: EOC {:?} below 0.8", r.tau, r.eoc);
        }
    }
}

/// First order in τ on the perturbed sphere (volume constraint on, Re = 1) with the rate
/// form of BGN, which makes the τ → 0 limit exist (the paper's (K) moves the nodes by a
/// τ-independent amount per step; on this mesh its runs blow up below τ ≈ 8e−6, docs/results/time-step.md).
/// Neighbour differences (no reference) of E_H(T), E_kin(T) and the surface at T, with the
/// order measured against τ_j − τ_{j+1}: EOC ≥ 0.8 for the finest pair (E_H(T) reaches it
/// last, below τ ≈ 3e−5 on this mesh; docs/results/time-step.md).
#[test]
fn first_order_in_tau_on_the_perturbed_sphere_with_the_rate_form() {
    let eoc = finest_neighbour_eocs(None, None, &[3.125e-5, 1.5625e-5, 7.8125e-6], 0.1);
    for c in 0..3 {
        assert!(
            eoc[c] >= 0.8,
            "EOC of the neighbour differences {eoc:?} below 0.8"
        );
    }
}

/// Second order in τ with `--time-scheme bdf2` (method §11) on the same setting: the
/// neighbour differences of E_H(T), E_kin(T) and the surface at T between τ = 2.5e−4,
/// 1.25e−4 and 6.25e−5 have EOC ≥ 1.8 (theory 2; measured 1.93, 2.01, 1.89,
/// docs/results/time-step.md). The first step is an Euler step, whose O(τ²) local error
/// enters once and keeps the order. The first-order scheme fails this test at any of
/// these τ (its EOC there is below 1.1), so it can fail.
#[test]
fn second_order_in_tau_with_bdf2_on_the_perturbed_sphere() {
    let eoc = finest_neighbour_eocs(
        Some(fds_gpu::scheme::step::TimeScheme::Bdf2),
        None,
        &[2.5e-4, 1.25e-4, 6.25e-5],
        0.1,
    );
    for c in 0..3 {
        assert!(
            eoc[c] >= 1.8,
            "EOC of the neighbour differences {eoc:?} below 1.8"
        );
    }
}

/// The predicted S* (`--bdf2-surface predicted`, method §11) keeps the second order: its
/// corrector's surface is O(τ²) from S^{n+1}. Its asymptotic range starts at smaller τ than
/// the extrapolated S*'s, because the predictor's tangential positions lag by a whole
/// step's node motion, which the rate form makes large right after the start (measured at
/// T = 0.1: neighbour EOCs of E_H 1.61, 1.73, 1.81, 1.89 over τ = 2.5e−4 … 1.5625e−5).
/// T = 0.05 halves the cost; measured there: 1.85, 1.98, 1.85.
#[test]
fn second_order_in_tau_with_the_predicted_bdf2_surface() {
    let eoc = finest_neighbour_eocs(
        Some(fds_gpu::scheme::step::TimeScheme::Bdf2),
        Some(fds_gpu::scheme::step::Bdf2Surface::Predicted),
        &[6.25e-5, 3.125e-5, 1.5625e-5],
        0.05,
    );
    for c in 0..3 {
        assert!(
            eoc[c] >= 1.8,
            "EOC of the neighbour differences {eoc:?} below 1.8"
        );
    }
}

/// The EOCs of the finest neighbour pair (E_H(T), E_kin(T), distance) of a time study on
/// perturbed-sphere:1 (k = 2, rate form D = 10) with three τ to `t_end`; the rows printed.
fn finest_neighbour_eocs(
    time_scheme: Option<fds_gpu::scheme::step::TimeScheme>,
    bdf2_surface: Option<fds_gpu::scheme::step::Bdf2Surface>,
    taus: &[f64],
    t_end: f64,
) -> [f64; 3] {
    let dir = tempfile::tempdir().expect("tempdir");
    let rows = fds_gpu::study::time_convergence(
        &fds_gpu::study::TimeStudy {
            base: RunOptions {
                mesh_diffusivity: Some(10.0),
                time_scheme,
                bdf2_surface,
                ..Default::default()
            },
            ..fds_gpu::study::TimeStudy::new(
                "perturbed-sphere",
                "perturbed-sphere:1",
                2,
                taus,
                t_end,
            )
        },
        dir.path(),
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    )
    .expect("study");
    assert_eq!(rows.len(), 2);
    for r in &rows {
        println!(
            "{:?} τ = {} → {}: |ΔE_H| {:.3e}, |ΔE_kin| {:.3e}, Δdistance {:.3e}; EOC {:.3?}",
            time_scheme, r.tau, r.next_tau, r.diff[0], r.diff[1], r.diff[2], r.eoc_diff
        );
    }
    rows[1].eoc_diff
}

/// The first-step kick of the Killing scene is the bending force acting on the
/// discrete-curvature noise of the interpolated sphere (O(h^{k−1}); with Be → ∞ it is gone),
/// and `--relax` removes it: after relaxation ‖div_P u‖ in step 1 is at least a factor h
/// below the unrelaxed kick (the kick is O(h^{k−1}), the smooth flow's error O(h^k)).
#[test]
fn relaxation_removes_the_killing_first_step_kick() {
    let tmp = tempfile::tempdir().unwrap();
    let h = 0.16464716006392044; // sphere:3
    let mut e1 = Vec::new();
    for relax in [0, 4] {
        let dir = tmp.path().join(format!("r{relax}"));
        let s = run(
            &dir,
            RunOptions {
                relax: Some(relax),
                ..opts("killing", "sphere:3", h * h * h, 2, false)
            },
        );
        assert_eq!(s.status, "completed");
        let div = Csv::read(&dir.join("diagnostics.csv")).col("div_error");
        println!("relax {relax}: ‖div u‖ per step {div:?}");
        // Step 0 is the Killing field itself, exactly divergence-free at any nodes.
        assert!(div[0] < 1e-12, "div u⁰ = {:e}", div[0]);
        e1.push(div[1]);
    }
    assert!(
        e1[1] <= h * e1[0],
        "relaxed {:e} vs kick {:e}",
        e1[1],
        e1[0]
    );
}

/// `--relax-tau`: the pseudo-steps take that τ, not the run's, so two runs with different
/// τ start from the same relaxed surface, bit for bit (row 0 of diagnostics.csv; the
/// relaxation moved it, so it differs from the unrelaxed start).
#[test]
fn relax_tau_gives_every_run_the_same_start() {
    let tmp = tempfile::tempdir().unwrap();
    let row0 = |name: &str, tau: f64, relax: usize| {
        let dir = tmp.path().join(name);
        let s = run(
            &dir,
            RunOptions {
                relax: Some(relax),
                relax_tau: Some(0.01),
                ..opts("killing", "sphere:1", tau, 1, false)
            },
        );
        assert_eq!(s.status, "completed");
        let csv = Csv::read(&dir.join("diagnostics.csv"));
        ["e_helfrich", "area", "volume", "q_s"].map(|c| csv.col(c)[0])
    };
    let a = row0("a", 0.01, 3);
    let b = row0("b", 0.002, 3);
    let unrelaxed = row0("c", 0.01, 0);
    assert_eq!(a, b, "the relaxed start depends on the run's τ");
    assert_ne!(a, unrelaxed, "the pseudo-steps did not move the surface");
}

/// `study time --reuse` re-evaluates finished runs instead of repeating them: a second pass
/// over the same directory succeeds (a new run there would be refused, the directory holds
/// one) with bit-identical errors, and a run of another configuration in the same
/// directory is not adopted (it is refused, not overwritten).
#[test]
fn time_study_reuses_finished_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let study = |be: Option<f64>| fds_gpu::study::TimeStudy {
        base: RunOptions {
            be,
            ..Default::default()
        },
        reuse: true,
        ..fds_gpu::study::TimeStudy::new("killing", "sphere:1", 2, &[0.04, 0.02, 0.01], 0.08)
    };
    let flag = || std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let first = fds_gpu::study::time_convergence(&study(None), dir.path(), flag()).expect("study");
    let again = fds_gpu::study::time_convergence(&study(None), dir.path(), flag()).expect("reuse");
    assert_eq!(first.len(), 2);
    for (a, b) in first.iter().zip(&again) {
        assert_eq!(a.errors(), b.errors());
        assert_eq!(a.diff, b.diff);
    }
    assert!(fds_gpu::study::time_convergence(&study(Some(5.0)), dir.path(), flag()).is_err());
}

/// The Richardson reference of `study work-precision`: from fixed τ and τ/2 of a
/// first-order scheme the extrapolated E_H is E_f + (E_f − E_c), so the coarse run's E_H
/// error is exactly twice the fine run's (|E_c − E_ref| = 2 |E_f − E_c|); every row is
/// measured from it, and a study that lets the runs remesh is refused before it runs.
#[test]
fn work_precision_richardson_reference() {
    let dir = tempfile::tempdir().expect("tempdir");
    let flag = || std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let study = |remesh: Option<bool>| fds_gpu::study::WorkPrecision {
        scenario: "perturbed-sphere",
        mesh: Some("sphere:1"),
        t_end: 0.04,
        taus: &[0.01, 0.005, 0.0025],
        tols: &[1e-2],
        reference: fds_gpu::study::Reference::Richardson,
        base: RunOptions {
            mesh_diffusivity: Some(10.0),
            remesh,
            ..Default::default()
        },
        reuse: false,
        schemes: &[],
        fixed_schemes: &[],
        adaptive_schemes: &[],
    };
    let refused = fds_gpu::study::work_precision(&study(None), &dir.path().join("a"), flag());
    assert!(
        matches!(refused, Err(fds_gpu::run::RunError::StudyReference(_))),
        "a study whose runs may remesh was not refused"
    );
    let rows = fds_gpu::study::work_precision(&study(Some(false)), &dir.path().join("b"), flag())
        .expect("study");
    let names: Vec<_> = rows.iter().map(|r| (r.method, r.param)).collect();
    assert_eq!(
        names,
        [
            ("reference", 0.0025),
            ("fixed", 0.01),
            ("fixed", 0.005),
            ("fixed", 0.0025),
            ("adaptive", 1e-2)
        ]
    );
    let (coarse, fine) = (&rows[2], &rows[3]);
    assert!(fine.err_e_helfrich > 0.0);
    let ratio = coarse.err_e_helfrich / fine.err_e_helfrich;
    assert!((ratio - 2.0).abs() < 1e-6, "E_H error ratio {ratio}, not 2");
    let ratio = coarse.err_e_kinetic / fine.err_e_kinetic;
    assert!(
        (ratio - 2.0).abs() < 1e-6,
        "E_kin error ratio {ratio}, not 2"
    );
    // The reference's own cost is the two runs it is made of.
    assert_eq!(rows[0].steps, coarse.steps + fine.steps);
    let csv = std::fs::read_to_string(dir.path().join("b/work_precision.csv")).expect("csv");
    assert!(csv.contains("reference: Richardson extrapolation (order 1)"));
    assert!(csv.contains("observed order from tau"));
    assert!(csv.contains(fds_gpu::study::WORK_PRECISION_HEADER));
}

/// The adaptive reference of `study work-precision` (`--reference-tol`): an adaptive run
/// with the ladder's options at the reference's tolerance. A ladder run at the same
/// tolerance is the same computation, and runs are deterministic, so its errors are 0
/// exactly; a looser ladder run's are not; a reference looser than a ladder run is refused
/// before anything runs.
#[test]
fn work_precision_adaptive_reference() {
    let dir = tempfile::tempdir().expect("tempdir");
    let flag = || std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let study = |tols: &'static [f64], reference: f64| fds_gpu::study::WorkPrecision {
        scenario: "perturbed-sphere",
        mesh: Some("perturbed-sphere:1"),
        t_end: 0.5,
        taus: &[0.01],
        tols,
        reference: fds_gpu::study::Reference::Adaptive(reference),
        base: RunOptions {
            mesh_diffusivity: Some(10.0),
            remesh: Some(false),
            ..Default::default()
        },
        reuse: false,
        schemes: &[],
        fixed_schemes: &[],
        adaptive_schemes: &[],
    };
    let refused =
        fds_gpu::study::work_precision(&study(&[1e-4], 1e-2), &dir.path().join("a"), flag());
    assert!(
        matches!(refused, Err(fds_gpu::run::RunError::StudyReference(_))),
        "a reference looser than a ladder run was not refused"
    );
    // A ladder scheme that is not one of the study's would silently not run.
    let stray = fds_gpu::study::WorkPrecision {
        fixed_schemes: &[fds_gpu::scheme::step::TimeScheme::Bdf2],
        ..study(&[1e-2], 1e-2)
    };
    assert!(
        fds_gpu::study::work_precision(&stray, &dir.path().join("c"), flag()).is_err(),
        "a fixed ladder of a scheme outside the study was not refused"
    );
    // A Richardson reference needs the fixed ladder of the reference scheme (the last).
    use fds_gpu::scheme::step::TimeScheme::{Bdf1, Bdf2};
    let no_ladder = fds_gpu::study::WorkPrecision {
        schemes: &[Bdf1, Bdf2],
        fixed_schemes: &[Bdf1],
        reference: fds_gpu::study::Reference::Richardson,
        taus: &[0.01, 0.005],
        ..study(&[1e-2], 1e-2)
    };
    assert!(
        matches!(
            fds_gpu::study::work_precision(&no_ladder, &dir.path().join("d"), flag()),
            Err(fds_gpu::run::RunError::StudyReference(_))
        ),
        "a Richardson reference without its scheme's fixed ladder was not refused"
    );
    assert!(!dir.path().join("d").exists(), "a refused study ran");
    let rows =
        fds_gpu::study::work_precision(&study(&[1e-2, 1e-4], 1e-4), &dir.path().join("b"), flag())
            .expect("study");
    let names: Vec<_> = rows.iter().map(|r| (r.method, r.param)).collect();
    assert_eq!(
        names,
        [
            ("reference", 1e-4),
            ("fixed", 0.01),
            ("adaptive", 1e-2),
            ("adaptive", 1e-4)
        ]
    );
    let same = &rows[3];
    assert_eq!(
        (same.err_dist, same.err_e_helfrich, same.err_e_kinetic),
        (0.0, 0.0, 0.0),
        "the ladder's run at the reference's tolerance differs from it"
    );
    assert_eq!(same.steps, rows[0].steps);
    assert!(
        rows[2].err_e_helfrich > 0.0 && rows[1].err_e_helfrich > 0.0,
        "{rows:?}"
    );
    let csv = std::fs::read_to_string(dir.path().join("b/work_precision.csv")).expect("csv");
    assert!(
        csv.contains("reference: adaptive tol = 0.0001 (bdf1"),
        "{csv}"
    );
}

/// The drift correction keeps its rate when τ falls at once (method §10, the horizon
/// t_c): 20 steps of τ = 1e−2 on perturbed-sphere:1, then 300 steps of τ = 1e−4 from that
/// checkpoint, with the surface's own energy law (no lag to allow for). Removing the long
/// steps' deficit within t_c = max(τ_n, τ_{n−1}) = 1e−4 once gave the state an impulse that
/// did not shrink with τ: E_total rose by 4.3e−4 in the second step (bound 4e−6) and the run
/// stopped. Now the run completes, and E_total may not rise in any of the 300 steps beyond
/// the energy law's floor (1e−6 relative), the whole horizon (about 2 × 1e−2, 200 steps) and
/// its end included.
#[test]
fn the_drift_correction_keeps_its_rate_when_tau_falls() {
    use fds_gpu::run::config::EnergyLaw;
    use fds_gpu::run::Run;
    let dir = tempfile::tempdir().expect("tempdir");
    let flag = || std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let o = |tau: f64, steps: usize, out: &str| RunOptions {
        mesh_diffusivity: Some(10.0),
        hold_invariants: Some(true),
        energy_law: Some(EnergyLaw::Surface),
        out: Some(dir.path().join(out)),
        ..opts("perturbed-sphere", "perturbed-sphere:1", tau, steps, true)
    };
    let mut long =
        Run::new(o(1e-2, 20, "long").resolve().expect("config"), flag()).expect("set-up");
    long.execute(&mut |_| {}).expect("long steps");
    let opts_short = RunOptions {
        start: Some(dir.path().join("long")),
        ..o(1e-4, 300, "short")
    };
    let mut short = Run::new(opts_short.resolve().expect("config"), flag()).expect("set-up");
    let mut energies = vec![long.diag.e_total_law()];
    let summary = short
        .execute(&mut |p| energies.push(p.diag.e_total_law()))
        .expect("short steps");
    assert_eq!(summary.status, "completed", "{}", summary.status);
    let csv = std::fs::read_to_string(dir.path().join("short/diagnostics.csv")).expect("csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "lambda")
        .expect("lambda column");
    // Row 0 is the start state (λ = 0 there); rows 1.. are the steps.
    let lambdas: Vec<f64> = lines
        .skip(1)
        .map(|l| {
            l.split(',')
                .nth(col)
                .expect("field")
                .parse()
                .expect("number")
        })
        .collect();
    assert_eq!(lambdas.len(), 300);
    for (n, w) in energies.windows(2).enumerate() {
        assert!(
            w[1] <= w[0] * (1.0 + 1e-6),
            "E_total rose in step {n}: {} -> {}",
            w[0],
            w[1]
        );
    }
    // λ is not bounded here: near a sphere Φ_δ is small (method §5), and the step of the
    // area correction's rate when the horizon reaches τ moves λ from 8.2 to 2.8 and back
    // within ten steps, while E_total keeps falling.
    assert!(lambdas.iter().all(|l| l.is_finite()));
}

/// `--start`: a run that continues another run's checkpoint with the same τ is that run's
/// trajectory, bit for bit (the whole state, its step history included, carries over); a
/// continuation of another problem is refused naming the field; a work-precision study from
/// the checkpoint counts its fixed runs' steps from the checkpoint's t.
#[test]
fn a_run_continued_from_a_checkpoint_is_the_same_trajectory() {
    use fds_gpu::run::Run;
    let dir = tempfile::tempdir().expect("tempdir");
    let flag = || std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let o = |steps: usize, out: &str| RunOptions {
        mesh_diffusivity: Some(10.0),
        out: Some(dir.path().join(out)),
        ..opts("perturbed-sphere", "sphere:1", 1e-3, steps, true)
    };
    let run = |opts: RunOptions| {
        let mut r = Run::new(opts.resolve().expect("config"), flag()).expect("set-up");
        r.execute(&mut |_| {}).expect("run");
        r
    };
    let whole = run(o(12, "whole"));
    let _first = run(o(5, "first"));
    let rest = run(RunOptions {
        start: Some(dir.path().join("first")),
        ..o(7, "rest")
    });
    assert_eq!(rest.state.step, 7);
    assert_eq!(rest.state.t.to_bits(), whole.state.t.to_bits());
    assert_eq!(
        rest.diag.e_helfrich.to_bits(),
        whole.diag.e_helfrich.to_bits()
    );
    assert_eq!(
        rest.diag.e_kinetic.to_bits(),
        whole.diag.e_kinetic.to_bits()
    );
    assert!(rest
        .surface
        .nodes
        .iter()
        .zip(&whole.surface.nodes)
        .all(|(a, b)| a.map(f64::to_bits) == b.map(f64::to_bits)));
    // ΔA is still measured against t = 0.
    assert_eq!(rest.diag0.area.to_bits(), whole.diag0.area.to_bits());

    let other = RunOptions {
        mesh_diffusivity: Some(100.0),
        start: Some(dir.path().join("first")),
        ..o(7, "other")
    }
    .resolve()
    .expect("config");
    match Run::new(other, flag()) {
        Err(e) => assert!(
            e.to_string().contains("mesh-diffusivity"),
            "the refusal does not name the field: {e}"
        ),
        Ok(_) => panic!("a continuation with another D was not refused"),
    }

    let t0 = 5.0 * 1e-3;
    let study = fds_gpu::study::WorkPrecision {
        scenario: "perturbed-sphere",
        mesh: Some("sphere:1"),
        t_end: t0 + 0.004,
        taus: &[0.002, 0.001],
        tols: &[],
        reference: fds_gpu::study::Reference::Richardson,
        base: RunOptions {
            mesh_diffusivity: Some(10.0),
            remesh: Some(false),
            start: Some(dir.path().join("first")),
            ..Default::default()
        },
        reuse: false,
        schemes: &[],
        fixed_schemes: &[],
        adaptive_schemes: &[],
    };
    let rows =
        fds_gpu::study::work_precision(&study, &dir.path().join("wp"), flag()).expect("study");
    let steps: Vec<_> = rows[1..].iter().map(|r| r.steps).collect();
    assert_eq!(
        steps,
        [2, 4],
        "fixed steps not counted from the checkpoint's t"
    );
    let csv = std::fs::read_to_string(dir.path().join("wp/work_precision.csv")).expect("csv");
    assert!(
        csv.contains("from the state of"),
        "the CSV does not name the start"
    );
}

/// `--hold-momentum` (method §5, *Momentum*): from rest the continuous model keeps ∫u = 0
/// and ∫x × u = 0; with the hold the run's are round-off of the quadrature sums
/// (≤ 1e−10 of ‖u‖_{L¹} ~ √(2 E_kin |S|) |S|^{1/2}), and its E_kin has no rigid part. Without
/// it the step makes momentum well above that floor, so the check is not vacuous.
#[test]
fn hold_momentum_keeps_the_momenta_of_a_body_at_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let mut o = opts("perturbed-sphere", "perturbed-sphere:1", 0.005, 100, true);
    let mut get = |hold: bool| {
        o.hold_momentum = Some(hold);
        let dir = tmp.path().join(format!("hold-{hold}"));
        let s = run(&dir, o.clone());
        assert_eq!(s.status, "completed", "hold {hold}");
        let floor = 1e-10 * (2.0 * s.e_kinetic_final * s.area0).sqrt() * s.area0.sqrt();
        println!(
            "hold {hold}: |∫u| {:e}, |∫x×u| {:e}, rigid E_kin {:e} of {:e}, floor {floor:e}",
            s.momentum_final, s.angular_momentum_final, s.rigid_kinetic_final, s.e_kinetic_final
        );
        (s, floor)
    };
    let (on, floor) = get(true);
    assert!(on.momentum_final < floor && on.angular_momentum_final < floor);
    assert!(on.rigid_kinetic_final < 1e-16 * on.e_kinetic_final);
    let (off, floor) = get(false);
    assert!(off.momentum_final.max(off.angular_momentum_final) > 1e3 * floor);
}

/// The drift correction's work (method §10, *the correction's work in the energy law*).
/// From rest, a step that is asked for an area rate g and a volume rate Φ* is, as τ → 0,
/// the M-projection of u = 0 onto {B u = (g, Φ*)}: with the impulses μ = (τp, τλ) it gives
/// ½∫|u^{n+1}|² = ½ rᵀS⁻¹r, while the work W = τ(g∫p − λΦ*) that the step reports is
/// rᵀS⁻¹r. So 2 ΔE_kin / W → 1, up to O(τ) (the bending force) and the O(deficit) change of
/// the surface between S^n and S^{n+1}, here both ≤ 1e−4. A wrong sign or a missing term
/// of W breaks it; the guard adds max(W, 0) to the bound, so W must be this work.
#[test]
fn the_drift_corrections_work_is_the_energy_it_puts_into_the_flow() {
    use fds_gpu::fe::geometry::ReferenceElement;
    use fds_gpu::mesh::builtin::{icosphere, ExactSurface};
    use fds_gpu::mesh::Surface;
    use fds_gpu::scheme::step::InvariantTargets;
    use fds_gpu::scheme::{diagnostics, State, StepParams, Stepper};
    let k = 2;
    let re_el = ReferenceElement::new(k);
    let mut s = Surface::new("p", icosphere(2), k, Some(ExactSurface::PerturbedSphere));
    let n = s.velocity.n_nodes;
    let mut st = State {
        u: vec![[0.0; 3]; n],
        y: vec![[0.0; 3]; n],
        h: fds_gpu::scheme::curvature::discrete_mean_curvature(&s, &re_el).expect("curvature"),
        p: vec![0.0; s.pressure.n_nodes],
        ..Default::default()
    };
    let (area, volume) = fds_gpu::measure::area_volume(&s, &re_el).expect("measure");
    let params = StepParams {
        time_scheme: Default::default(),
        mesh_velocity: Default::default(),
        bdf2_surface: Default::default(),
        tau: 1e-8,
        re: 1.0,
        be: 2.0,
        volume_constraint: true,
        mesh_diffusivity: Some(10.0),
    };
    let mut stepper = Stepper::new(&s, params).expect("stepper");
    // Deficits of 1e−5 (area) and −1e−5 (volume): the rates are 1e−5/τ.
    stepper.targets = Some(InvariantTargets {
        area: area * (1.0 + 1e-5),
        volume: volume * (1.0 - 1e-5),
        horizon_min: 0.0,
    });
    let report = stepper.step(&mut s, &mut st).expect("step");
    let d = diagnostics(&s, &re_el, &st, 1.0, 2.0).expect("diagnostics");
    let half_u2 = d.e_total - d.e_helfrich;
    let w = report.correction_work;
    eprintln!(
        "½∫|u|² = {half_u2:.6e}, W = {w:.6e}, ratio {:.6}",
        2.0 * half_u2 / w
    );
    assert!(w > 0.0, "the work from rest is positive: {w}");
    assert!(
        (2.0 * half_u2 / w - 1.0).abs() < 1e-3,
        "2 ΔE_kin / W = {} (½∫|u|² = {half_u2:e}, W = {w:e})",
        2.0 * half_u2 / w
    );
}

/// `--exact-volume` at a τ where the linearized λ's volume error, O(τ²), is below the
/// volume's round-off: there is nothing to correct, and λ must be the linearized one bit for
/// bit. A secant step on round-off alone divides noise by the slope τΦ_δ = O(τ²) (measured
/// before this guard: bunny:5k at τ = 1e−14, λ = −1.2e13 and an impulse λτ that raised
/// ½∫|u|² by 1.4e−3).
#[test]
fn exact_volume_leaves_round_off_alone_at_tiny_steps() {
    let tmp = tempfile::tempdir().unwrap();
    let o = |exact: bool, out: &str| RunOptions {
        exact_volume: Some(exact),
        mesh_diffusivity: Some(10.0),
        out: Some(tmp.path().join(out)),
        ..opts("perturbed-sphere", "perturbed-sphere:1", 1e-13, 3, true)
    };
    run(&tmp.path().join("lin"), o(false, "lin"));
    run(&tmp.path().join("exact"), o(true, "exact"));
    let col = |d: &str, c: &str| Csv::read(&tmp.path().join(d).join("diagnostics.csv")).col(c);
    for c in ["lambda", "e_kinetic", "volume"] {
        assert_eq!(col("lin", c), col("exact", c), "column {c}");
    }
    assert!(col("lin", "lambda")[1] != 0.0, "λ is active");
}

/// The (u, Y) block of `--mesh-velocity implicit` (method §10, *Mesh velocity*) is
/// −(φ_a φ_b, ∂_j u^n_i): tested with Σ_a φ_a = 1 against a constant Y = e_j it gives
/// −∫ ((e_j·∇_S) u^n)_i, which for u^n = A x (exact in the isoparametric P_k space) is
/// −Σ_k A_ik ∫ P_kj with P = I − ν⊗ν. Per element of perturbed-sphere:1, k = 2 and 3, with a
/// non-symmetric A (a transposed or sign-flipped block fails), to round-off; and the rest of
/// the element's entries are bit-identical to the paper's layout.
#[test]
#[allow(clippy::needless_range_loop)] // index notation, as in the formula
fn the_implicit_mesh_velocity_block_is_minus_the_velocity_gradient() {
    use fds_gpu::assembly::step::{
        field, step_element, ElementOutput, KernelParams, StepLayout, FIELDS,
    };
    use fds_gpu::fe::geometry::{point_geometry, ReferenceElement};
    use fds_gpu::mesh::builtin::{icosphere, ExactSurface};
    use fds_gpu::mesh::Surface;
    let a = [[0.3, -1.1, 0.4], [0.9, 0.2, -0.7], [-0.5, 0.8, 0.1]];
    for k in [2, 3] {
        let re = ReferenceElement::new(k);
        let s = Surface::new("p", icosphere(1), k, Some(ExactSurface::PerturbedSphere));
        let plain = StepLayout::new(&re);
        let with = StepLayout::with_mesh_velocity(&re, true);
        let nl = with.nl;
        let kp = KernelParams {
            tau: 1e-3,
            re: 1.0,
            be: 2.0,
            convection: true,
            mesh_drag: 0.1,
            bdf2: None,
        };
        let mut worst: f64 = 0.0;
        for e in 0..s.n_cells() {
            let cell = s.velocity.cell(e);
            let x: Vec<_> = cell.iter().map(|&g| s.nodes[g]).collect();
            let u: Vec<_> = x
                .iter()
                .map(|p| {
                    let mut r = [0.0; 3];
                    for i in 0..3 {
                        for j in 0..3 {
                            r[i] += a[i][j] * p[j];
                        }
                    }
                    r
                })
                .collect();
            let eval = |layout: &StepLayout| {
                let mut m = vec![0.0; layout.len()];
                let mut r = vec![0.0; layout.local_dofs()];
                let mut rl = vec![0.0; layout.local_dofs()];
                step_element(
                    &re,
                    layout,
                    &kp,
                    e,
                    &x,
                    &u,
                    &u,
                    None,
                    ElementOutput {
                        matrix: &mut m,
                        rhs: &mut r,
                        rhs_lambda: &mut rl,
                    },
                )
                .expect("element");
                (m, r)
            };
            let (m0, r0) = eval(&plain);
            let (m1, r1) = eval(&with);
            assert_eq!(
                m0[..],
                m1[..plain.len()],
                "element {e}: the paper's entries changed"
            );
            assert_eq!(r0, r1, "element {e}: the loads changed");
            // ∫_T P over the element, by the same quadrature.
            let mut ip = [[0.0; 3]; 3];
            for (q, ev) in re.evals.iter().enumerate() {
                let g = point_geometry(ev, &x, re.quad.weights[q]).expect("geometry");
                for i in 0..3 {
                    for j in 0..3 {
                        ip[i][j] += g.projection[i][j] * g.da;
                    }
                }
            }
            let base = with.mesh_velocity_base();
            for i in 0..3 {
                for j in 0..3 {
                    // Row u_i, column Y_j, summed over every (a, b): the layout's own map.
                    let mut sum = 0.0;
                    for l in base..with.len() {
                        let (row, col) = with.entry(l);
                        if row % FIELDS == field::U + i && col % FIELDS == field::Y + j {
                            sum += m1[l];
                        }
                    }
                    let want: f64 = -(0..3).map(|c| a[i][c] * ip[c][j]).sum::<f64>();
                    worst = worst.max((sum - want).abs());
                }
            }
            assert_eq!(with.len() - base, nl * nl * 9);
        }
        eprintln!("k = {k}: max |Σ block − (−A ∫P)| = {worst:.2e}");
        assert!(worst < 1e-13, "k = {k}: {worst:e}");
    }
}

/// `--bdf2-surface predicted` keeps the curved elements from folding where the extrapolated
/// S* folds them (method §11, *Stability*). perturbed-sphere:2, τ = 1e−2 = 0.086 h³, D = 10:
/// with S* = X^n + ωY^n the mid-edge nodes of a few edges slide towards a vertex (min √g
/// 0.034 → 0.0016 by t = 1.87, where the energy law stops the run). With the predicted S*
/// the tangential node motion is solved for, not extrapolated: the run completes t = 2 and
/// min √g stays above half its initial value (a folding element drives it to 0).
#[test]
fn the_predicted_bdf2_surface_keeps_the_elements_from_folding() {
    use fds_gpu::scheme::step::{Bdf2Surface, TimeScheme};
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("predicted");
    let mut o = opts("perturbed-sphere", "perturbed-sphere:2", 1e-2, 200, true);
    o.time_scheme = Some(TimeScheme::Bdf2);
    o.bdf2_surface = Some(Bdf2Surface::Predicted);
    o.mesh_diffusivity = Some(10.0);
    let s = run(&dir, o);
    assert_eq!(s.status, "completed");
    let g = Csv::read(&dir.join("diagnostics.csv")).col("min_sqrt_g");
    let worst = g.iter().copied().fold(f64::INFINITY, f64::min);
    println!("min √g: {} at t = 0, {worst} at worst", g[0]);
    assert!(worst >= 0.5 * g[0], "min √g fell from {} to {worst}", g[0]);
}

/// `--drift-horizon-min`: far below the rate form's mesh time scale h²/D (here τ = 2e−6
/// against h²/D ≈ 1e−2), a drift-correction horizon of about τ turns the discrete area's
/// drift while the interpolated mesh relaxes into an impulse on the flow, and the energy law
/// stops the run in its second step (the control). With the horizon held at 5e−3 the same
/// run completes and E_total never grows by more than the method's τ²E_total per step
/// (results/adaptive.md, session 24).
#[test]
fn a_horizon_floor_keeps_the_drift_correction_from_kicking_the_flow() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = |floor: Option<f64>| RunOptions {
        mesh_diffusivity: Some(10.0),
        hold_invariants: Some(true),
        drift_horizon_min: floor,
        remesh: Some(false),
        ..opts("perturbed-sphere", "perturbed-sphere:1", 2e-6, 20, true)
    };
    let control = run(&tmp.path().join("control"), o(None));
    assert!(
        control.status.starts_with("stopped"),
        "the control did not show the impulse: {}",
        control.status
    );
    // The stop names the remedy.
    assert!(
        control.status.contains("--drift-horizon-min"),
        "the stop does not name the floor: {}",
        control.status
    );
    let dir = tmp.path().join("floor");
    let s = run(&dir, o(Some(5e-3)));
    assert_eq!(s.status, "completed", "{}", s.status);
    let e = Csv::read(&dir.join("diagnostics.csv")).col("e_total");
    assert_eq!(e.len(), 21);
    for (n, w) in e.windows(2).enumerate() {
        assert!(
            w[1] <= w[0] * (1.0 + 2e-6 * 2e-6),
            "E_total rose in step {}: {} -> {}",
            n + 1,
            w[0],
            w[1]
        );
    }
}
