//! Validates the local error estimate of adaptive runs (method §10) against the true local
//! error: runs a scene with fixed τ₀ to t₀, then from that state (with its history) takes
//! one step of τ for each τ given, and compares the estimate with the difference to a fine
//! reference over the same interval from the same state (m = 16 and 32 substeps of the
//! same scheme, Richardson-extrapolated: 2 y₃₂ − y₁₆, whose own error is O(τ³)).
//! Components as the estimator has them: the normal part of X (RMS over the nodes of
//! (X − X_ref)·ν, relative to L), the displacement error of u (τ · RMS of |u − u_ref|,
//! relative to L) and u relative to the estimator's velocity scale.
//!
//! `cargo run --release --example estimator_check -- SCENE MESH T0 TAU0 D TAU[,TAU...]`
//! (D: mesh diffusivity of the rate form, or `K` for the paper's (K)); e.g.
//! `... -- perturbed-sphere perturbed-sphere:2 0.1 1e-3 10 1e-3,3e-3,1e-2`.
//! Prints one CSV row per τ: the estimate, the true error and their ratio per component.

use fds_gpu::fe::geometry::{ReferenceElement, Vec3};
use fds_gpu::mesh::Surface;
use fds_gpu::run::estimate::{estimate, rms_norm, Scales};
use fds_gpu::run::{Run, RunOptions};
use fds_gpu::scheme::{diagnostics, State};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() < 6 {
        return Err("usage: estimator_check SCENE MESH T0 TAU0 D|K TAU[,TAU...]".into());
    }
    let (t0, tau0): (f64, f64) = (a[2].parse()?, a[3].parse()?);
    let d = if a[4] == "K" {
        None
    } else {
        Some(a[4].parse::<f64>()?)
    };
    let taus: Vec<f64> = a[5].split(',').map(str::parse).collect::<Result<_, _>>()?;
    let tmp = tempfile::tempdir()?;
    let opts = RunOptions {
        scenario: Some(a[0].clone()),
        mesh: Some(a[1].clone()),
        tau: Some(tau0),
        t_end: Some(t0),
        mesh_diffusivity: d,
        vtu: Some(false),
        quiet: Some(true),
        out: Some(tmp.path().join("run")),
        ..Default::default()
    };
    let mut run = Run::new(opts.resolve()?, Arc::new(AtomicBool::new(false)))?;
    let s = run.execute(&mut |_| {})?;
    if s.status != "completed" {
        return Err(format!("the run to t0 did not complete: {}", s.status).into());
    }
    let re = ReferenceElement::new(run.config.order);
    let (re_n, be) = (run.config.re, run.config.be);
    let d0 = run.diag0;
    let scales = Scales {
        length: (d0.area / (4.0 * std::f64::consts::PI)).sqrt(),
        area0: d0.area,
        volume0: d0.volume,
        u_peak: run.control.u_peak,
    };
    let base_nodes = run.surface.nodes.clone();
    let base_state = run.state.clone();
    let d_before = run.diag;
    // m steps of τ/m from the base state.
    let mut advance =
        |tau: f64, m: usize| -> Result<(Surface, State), Box<dyn std::error::Error>> {
            let mut surface = run.surface.clone();
            surface.nodes = base_nodes.clone();
            let mut state = base_state.clone();
            run.stepper.params.tau = tau / m as f64;
            for _ in 0..m {
                run.stepper.step(&mut surface, &mut state)?;
            }
            Ok((surface, state))
        };
    println!("# {} {} t0 = {t0} (τ0 = {tau0}), BGN {:?}", a[0], a[1], d);
    println!("tau,est_shape,true_shape,ratio_shape,est_velocity,true_velocity,ratio_velocity,est_velocity_rel,true_velocity_rel,ratio_velocity_rel");
    for &tau in &taus {
        let (sb, xb) = advance(tau, 1)?;
        let (s16, x16) = advance(tau, 16)?;
        let (s32, x32) = advance(tau, 32)?;
        let normals = fds_gpu::measure::nodal_normals(&sb, &re);
        let d_after = diagnostics(&sb, &re, &xb, re_n, be)?;
        let est = estimate(
            &base_state,
            &xb,
            &normals,
            tau,
            &d_before,
            &d_after,
            &scales,
        );
        let extrap = |a: &[Vec3], b: &[Vec3]| -> Vec<Vec3> {
            a.iter()
                .zip(b)
                .map(|(p, q)| std::array::from_fn(|i| 2.0 * q[i] - p[i]))
                .collect()
        };
        let x_ref = extrap(&s16.nodes, &s32.nodes);
        let u_ref = extrap(&x16.u, &x32.u);
        let dot = |a: Vec3, b: Vec3| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let true_shape = rms(sb
            .nodes
            .iter()
            .zip(&x_ref)
            .zip(&normals)
            .map(|((p, q), n)| dot([p[0] - q[0], p[1] - q[1], p[2] - q[2]], *n)))
            / scales.length;
        let scale = rms_norm(&base_state.u).max(rms_norm(&xb.u)) + 1e-2 * scales.u_peak;
        let du =
            rms(xb.u.iter().zip(&u_ref).map(|(p, q)| {
                fds_gpu::fe::geometry::norm([p[0] - q[0], p[1] - q[1], p[2] - q[2]])
            }));
        let true_vel = tau * du / scales.length;
        let true_rel = du / scale;
        println!(
            "{tau:e},{:.3e},{true_shape:.3e},{:.3},{:.3e},{true_vel:.3e},{:.3},{:.3e},{true_rel:.3e},{:.3}",
            est.shape,
            est.shape / true_shape,
            est.velocity,
            est.velocity / true_vel,
            est.velocity_rel,
            est.velocity_rel / true_rel
        );
    }
    Ok(())
}
