//! Foundation acceptance: geometry of the curved P_k sphere converges at the rates of
//! method §8 (area, volume ≥ k+1; ν ≥ k; B + P ≥ k−1; discrete H ≥ k−1, the last also on the
//! perturbed sphere against its exact mean curvature), each with the
//! issue's 0.3 allowance, measured on the asymptotic EOC (levels 3→4).

use fds_gpu::measure::eoc;
use fds_gpu::verify::geometry::{perturbed_level, perturbed_sphere_exact, sphere_level};

#[test]
fn unit_sphere_rates() {
    for k in 1..=3 {
        let lv: Vec<_> = (1..=4).map(|l| sphere_level(l, k).unwrap()).collect();
        let h: Vec<f64> = lv.iter().map(|l| l.h).collect();
        let last = |f: fn(&fds_gpu::verify::geometry::GeometryLevel) -> f64| {
            let e: Vec<f64> = lv.iter().map(f).collect();
            *eoc(&h, &e).last().unwrap()
        };
        let kf = k as f64;
        let (a, v, n) = (
            last(|l| l.area_error),
            last(|l| l.volume_error),
            last(|l| l.normal_error),
        );
        println!("k={k}: area {a:.2} volume {v:.2} normal {n:.2}");
        assert!(a >= kf + 1.0 - 0.3 && v >= kf + 1.0 - 0.3 && n >= kf - 0.3);
        if k >= 2 {
            let (b, hh) = (last(|l| l.shape_error), last(|l| l.curvature_error));
            println!("k={k}: B+P {b:.2} H+2 {hh:.2}");
            assert!(b >= kf - 1.0 - 0.3 && hh >= kf - 1.0 - 0.3);
        }
    }
}

/// The exact values come from an independent quadrature of the parametrization; its own
/// convergence is checked by doubling the resolution.
#[test]
fn perturbed_sphere_area_volume_converge() {
    let exact = perturbed_sphere_exact(200, 400);
    let fine = perturbed_sphere_exact(400, 800);
    assert!((exact.0 - fine.0).abs() < 1e-12 && (exact.1 - fine.1).abs() < 1e-12);
    // The paper quotes |Ω| = 4.70 and |S| = 15.64, measured on its mesh (h = 0.188), to
    // 3–4 digits; the exact values must agree to that precision (0.2 %).
    assert!(
        (fine.0 / 15.64 - 1.0).abs() < 2e-3 && (fine.1 / 4.70 - 1.0).abs() < 2e-3,
        "{fine:?}"
    );
    for k in 2..=3 {
        let lv: Vec<_> = (1..=4)
            .map(|l| perturbed_level(l, k, fine).unwrap())
            .collect();
        let h: Vec<f64> = lv.iter().map(|l| l.h).collect();
        let ea: Vec<f64> = lv.iter().map(|l| l.area_error).collect();
        let ev: Vec<f64> = lv.iter().map(|l| l.volume_error).collect();
        let eh: Vec<f64> = lv.iter().map(|l| l.curvature_error).collect();
        let (oa, ov, oh) = (eoc(&h, &ea), eoc(&h, &ev), eoc(&h, &eh));
        println!("k={k}: area errors {ea:?} eoc {oa:?}; volume errors {ev:?} eoc {ov:?}");
        println!("k={k}: discrete H errors {eh:?} eoc {oh:?}");
        let kf = k as f64;
        assert!(*oa.last().unwrap() >= kf + 1.0 - 0.3 && *ov.last().unwrap() >= kf + 1.0 - 0.3);
        // The discrete H of (N)+(K) (Dziuk's weak Laplacian of X) converges like h^{k−1} on
        // a generic curved P_k surface; the sphere's k = 2 superconvergence (h²) is absent.
        assert!(*oh.last().unwrap() >= kf - 1.0 - 0.3);
    }
}

/// The exact mean curvature used above (level-set form) against an independent evaluation
/// from the parametrization X(θ, ψ) = r X_S and its fundamental forms,
/// H = (E N − 2F M + G L)/(EG − F²) with E = X_θ·X_θ, L = X_θθ·ν, …, at points away from
/// the poles. Both use central differences (step 1e−4), so they agree to about 1e−6.
#[test]
fn perturbed_sphere_exact_curvature_matches_the_parametrization() {
    use fds_gpu::verify::geometry::perturbed_sphere_mean_curvature;
    let x = |th: f64, ps: f64| {
        let r = 1.0 + 0.4 * th.cos() * (3.0 * ps).sin();
        [
            r * ps.sin() * th.cos(),
            r * ps.sin() * th.sin(),
            r * ps.cos(),
        ]
    };
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let d = 1e-4;
    for &(th, ps) in &[(0.7, 1.1), (2.5, 0.4), (-1.9, 2.6), (0.0, 1.3)] {
        let xt = sub(x(th + d, ps), x(th - d, ps)).map(|v| v / (2.0 * d));
        let xp = sub(x(th, ps + d), x(th, ps - d)).map(|v| v / (2.0 * d));
        let x0 = x(th, ps);
        let second =
            |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|c| (a[c] - 2.0 * x0[c] + b[c]) / (d * d));
        let xtt = second(x(th + d, ps), x(th - d, ps));
        let xpp = second(x(th, ps + d), x(th, ps - d));
        let xtp = [0, 1, 2].map(|c| {
            (x(th + d, ps + d)[c] - x(th + d, ps - d)[c] - x(th - d, ps + d)[c]
                + x(th - d, ps - d)[c])
                / (4.0 * d * d)
        });
        // Outward normal X_ψ × X_θ (the orientation of `perturbed_sphere_exact`).
        let n = [
            xp[1] * xt[2] - xp[2] * xt[1],
            xp[2] * xt[0] - xp[0] * xt[2],
            xp[0] * xt[1] - xp[1] * xt[0],
        ];
        let nn = dot(n, n).sqrt();
        let n = n.map(|v| v / nn);
        let (e, f, g) = (dot(xt, xt), dot(xt, xp), dot(xp, xp));
        let (l, m, nf) = (dot(xtt, n), dot(xtp, n), dot(xpp, n));
        let h_param = (e * nf - 2.0 * f * m + g * l) / (e * g - f * f);
        let h_level = perturbed_sphere_mean_curvature(x0);
        println!(
            "θ = {th}, ψ = {ps}: H = {h_param:.9} (parametrization), {h_level:.9} (level set)"
        );
        assert!((h_param - h_level).abs() < 1e-5, "{h_param} vs {h_level}");
    }
}
