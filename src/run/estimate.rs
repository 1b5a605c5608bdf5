//! The local error estimate of a step, for error-controlled adaptive τ (method §10) and the
//! energy guard's bound.
//!
//! The step is first order (semi-implicit Euler), so its local error is (τ²/2) y'' + O(τ³)
//! for every smooth component y of the state. The estimate compares the new value y^{n+1}
//! with the linear extrapolation of the last two, y_pred = y^n + r (y^n − y^{n−1}),
//! r = τ_n/τ_{n−1}: y^{n+1} − y_pred = τ_n (τ_n + τ_{n−1})/2 · y'' + O(τ³), hence
//!
//!   est(y) = τ_n / (τ_n + τ_{n−1}) · |y^{n+1} − y_pred|  ≈  (τ_n²/2) |y''|,
//!
//! at no extra solve. The components:
//!
//! - **shape**: the normal part of the surface motion. X^{n+1} − X^n = Y^{n+1}, so
//!   X^{n+1} − X_pred = Y^{n+1} − r Y^n, taken along the nodal normals ν of S^{n+1}: the
//!   tangential node motion of BGN carries no physics and is left out. RMS over the nodes,
//!   relative to the length scale L = (|S⁰|/4π)^{1/2}.
//! - **velocity**: the displacement error of the material points over the step that the
//!   velocity's local error makes, τ_n · c |u^{n+1} − u_pred| (RMS over the nodes),
//!   relative to L. The velocity is weighted by τ because its own local error is not
//!   O(τ²): H^{n+1}, p^{n+1} and λ are solved on S^n, so every step re-equilibrates the
//!   quasi-static part of the flow to the geometry the last step made, a jump that does not
//!   shrink with the step taken now (measured: on the bunny's burst a retry with τ = 6e−9
//!   after a step of 1e−5 still changes E_total by 3 %; on the perturbed sphere the true
//!   local error of u goes like τ^1.15, docs/results/adaptive.md). Such a lag does not
//!   accumulate (the scheme stays first order globally); what the velocity error moves,
//!   τ times it, is what does.
//! - **velocity_rel**: the same difference relative to the velocity's own scale,
//!   max(RMS|u^n|, RMS|u^{n+1}|) + 10⁻² · (the largest RMS|u| of the run so far). Reported
//!   only (diagnostics.csv): neither controlled nor part of the energy bound, since it
//!   contains the re-equilibration (measured: bounding E_total's growth by it let an
//!   instability of bunny:1500 raise E_total by 2–3 % per step).
//! - **area** and **volume**: their drift in the step, |A^{n+1} − A^n|/|S⁰| and
//!   |V^{n+1} − V^n|/|Ω⁰| (the exact flow keeps both: inextensibility and the constraint).
//!
//! Without history (the first step, τ_{n−1} unknown) the predictor is y^n (r = 0) with the
//! factor 1/2, a first-order estimate that errs on the large side; a first step from rest
//! leaves velocity_rel out (u⁰ = 0 makes it ½ whatever τ is).
//!
//! **BDF2** (method §11). The local error of the variable-step BDF2 step is
//! −L y''' + O(τ⁴), L = τ_n³ (1+ω)² / (6 ω (1+2ω)), ω = τ_n/τ_{n−1} (2τ³/9 at ω = 1). The
//! quadratic through y^{n−2}, y^{n−1}, y^n extrapolates to t_{n+1} with error P y''',
//! P = τ_n (τ_n + τ_{n−1}) (τ_n + τ_{n−1} + τ_{n−2}) / 6, so y^{n+1} − y_pred = (P + L) y'''
//! and (Milne's device)
//!
//!   est(y) = L/(P + L) · |y^{n+1} − y_pred|,
//!
//! again at no extra solve, with the same components. A BDF2 run's steps before the third
//! (no y^{n−2} yet) take the first-order estimate above, which errs on the large side.

use crate::fe::geometry::Vec3;
use crate::scheme::{Diagnostics, State};
use serde::{Deserialize, Serialize};

/// The components of a step's local error estimate, each relative (dimensionless).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Normal surface motion, relative to the length scale L.
    pub shape: f64,
    /// Displacement error of the material points from the velocity's error, relative to L.
    pub velocity: f64,
    /// The velocity's local error relative to the velocity's scale (energy bound only).
    pub velocity_rel: f64,
    /// Area drift of the step, relative to |S⁰|.
    pub area: f64,
    /// Volume drift of the step, relative to |Ω⁰|.
    pub volume: f64,
}

impl Estimate {
    /// The largest controlled component: the step's relative local error ε, which the
    /// controller holds below the tolerance.
    pub fn max(&self) -> f64 {
        self.shape
            .max(self.velocity)
            .max(self.area)
            .max(self.volume)
    }

    /// The relative order by which the step may change E_total beyond the energy law: the
    /// controlled estimate ε (O(τ²)).
    pub fn energy(&self) -> f64 {
        self.max()
    }
}

/// Scales of the estimate that belong to the run, not to the step.
#[derive(Clone, Copy, Debug)]
pub struct Scales {
    /// L = (|S⁰|/4π)^{1/2}.
    pub length: f64,
    /// |S⁰|.
    pub area0: f64,
    /// |Ω⁰|.
    pub volume0: f64,
    /// The largest RMS|u| of the run before this step.
    pub u_peak: f64,
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in values {
        s += v * v;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

/// RMS over the nodes of |u|.
pub fn rms_norm(u: &[Vec3]) -> f64 {
    rms(u.iter().map(|v| crate::fe::geometry::norm(*v)))
}

fn ratio(num: f64, den: f64) -> f64 {
    if num == 0.0 {
        0.0
    } else {
        num / den
    }
}

/// The estimate of the step from `before` (state n, whose `u_prev` is u^{n−1} and whose
/// `prev_tau` is τ_{n−1}) to `after` (state n+1, taken with τ_n = `tau`), with `normals` the
/// nodal normals of S^{n+1} and `d_before`, `d_after` the diagnostics of S^n and S^{n+1}.
pub fn estimate(
    before: &State,
    after: &State,
    normals: &[Vec3],
    tau: f64,
    d_before: &Diagnostics,
    d_after: &Diagnostics,
    scales: &Scales,
) -> Estimate {
    let n = before.u.len();
    // A BDF2 run keeps Y^{n−1} (`after.y_prev`); its step from `before` had the history of
    // two steps if τ_{n−2} and u^{n−2} are there too.
    if !after.y_prev.is_empty()
        && before.prev_tau > 0.0
        && before.prev_tau2 > 0.0
        && before.u_prev.len() == n
        && before.u_prev2.len() == n
        && before.y_prev.len() == n
    {
        return estimate_bdf2(before, after, normals, tau, d_before, d_after, scales);
    }
    let history = before.prev_tau > 0.0;
    let (r, c) = if history {
        (tau / before.prev_tau, tau / (tau + before.prev_tau))
    } else {
        (0.0, 0.5)
    };
    let dot = |a: Vec3, b: Vec3| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let shape = c * rms(after
        .y
        .iter()
        .zip(&before.y)
        .zip(normals)
        .map(|((y1, y0), n)| {
            dot(
                [y1[0] - r * y0[0], y1[1] - r * y0[1], y1[2] - r * y0[2]],
                *n,
            )
        }));
    // u^{n−1}, or u^n itself (the constant predictor) without history.
    let (prev, ru) = if history && before.u_prev.len() == before.u.len() {
        (&before.u_prev, r)
    } else {
        (&before.u, 0.0)
    };
    let du = c * rms(after
        .u
        .iter()
        .zip(&before.u)
        .zip(prev)
        .map(|((u1, u0), um)| {
            let e: Vec3 = std::array::from_fn(|i| u1[i] - u0[i] - ru * (u0[i] - um[i]));
            crate::fe::geometry::norm(e)
        }));
    let from_rest = before.u.iter().flatten().all(|&x| x == 0.0);
    let velocity_rel = if !history && from_rest {
        0.0
    } else {
        let scale = rms_norm(&before.u).max(rms_norm(&after.u)) + 1e-2 * scales.u_peak;
        ratio(du, scale)
    };
    Estimate {
        shape: ratio(shape, scales.length),
        velocity: ratio(tau * du, scales.length),
        velocity_rel,
        area: ratio((d_after.area - d_before.area).abs(), scales.area0),
        volume: ratio((d_after.volume - d_before.volume).abs(), scales.volume0),
    }
}

/// The BDF2 estimate (module doc): Milne's device against the quadratic predictor.
fn estimate_bdf2(
    before: &State,
    after: &State,
    normals: &[Vec3],
    tau: f64,
    d_before: &Diagnostics,
    d_after: &Diagnostics,
    scales: &Scales,
) -> Estimate {
    let (t, tp, tpp) = (tau, before.prev_tau, before.prev_tau2);
    let c = bdf2_milne_factor(t, tp, tpp);
    // Newton form of the quadratic predictor: y^n + τ D₁ + τ (τ + τ_{n−1}) D₂, with
    // D₁ = (y^n − y^{n−1})/τ_{n−1}, D₂ = (D₁ − (y^{n−1} − y^{n−2})/τ_{n−2})/(τ_{n−1} + τ_{n−2}).
    let (f1, f2) = (t, t * (t + tp));
    let dot = |a: Vec3, b: Vec3| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    // X: the increments are Y^{n+1}, Y^n, Y^{n−1}.
    let shape = c * rms(after
        .y
        .iter()
        .zip(&before.y)
        .zip(&before.y_prev)
        .zip(normals)
        .map(|(((y1, y0), ym), nrm)| {
            let e: Vec3 = std::array::from_fn(|i| {
                let d1 = y0[i] / tp;
                let d2 = (d1 - ym[i] / tpp) / (tp + tpp);
                y1[i] - f1 * d1 - f2 * d2
            });
            dot(e, *nrm)
        }));
    let du = c * rms(after
        .u
        .iter()
        .zip(&before.u)
        .zip(&before.u_prev)
        .zip(&before.u_prev2)
        .map(|(((u1, u0), um), umm)| {
            let e: Vec3 = std::array::from_fn(|i| {
                let d1 = (u0[i] - um[i]) / tp;
                let d2 = (d1 - (um[i] - umm[i]) / tpp) / (tp + tpp);
                u1[i] - u0[i] - f1 * d1 - f2 * d2
            });
            crate::fe::geometry::norm(e)
        }));
    let scale = rms_norm(&before.u).max(rms_norm(&after.u)) + 1e-2 * scales.u_peak;
    Estimate {
        shape: ratio(shape, scales.length),
        velocity: ratio(tau * du, scales.length),
        velocity_rel: ratio(du, scale),
        area: ratio((d_after.area - d_before.area).abs(), scales.area0),
        volume: ratio((d_after.volume - d_before.volume).abs(), scales.volume0),
    }
}

/// L/(P + L) of the BDF2 estimate for steps τ_n, τ_{n−1}, τ_{n−2} (2/11 for equal steps).
pub fn bdf2_milne_factor(t: f64, tp: f64, tpp: f64) -> f64 {
    let om = t / tp;
    let l = t.powi(3) * (1.0 + om).powi(2) / (6.0 * om * (1.0 + 2.0 * om));
    let p = t * (t + tp) * (t + tp + tpp) / 6.0;
    l / (p + l)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On y(t) = a + b t + c t² the estimate is exactly τ_n² |c| = (τ_n²/2)|y''| for any
    /// step ratio: the predictor is exact to first order, and the rest is the curvature.
    #[test]
    fn exact_on_quadratics_with_variable_steps() {
        let (a, b, c) = (0.3, -1.2, 0.7);
        let f = |t: f64| a + b * t + c * t * t;
        for (tp, tn) in [(1e-2, 1e-2), (1e-2, 3e-2), (4e-2, 1e-2)] {
            let t = 0.5;
            let n = [0.0, 0.0, 1.0];
            let before = State {
                u: vec![[f(t), 0.0, 0.0]],
                u_prev: vec![[f(t - tp), 0.0, 0.0]],
                y: vec![[0.0, 0.0, f(t) - f(t - tp)]],
                prev_tau: tp,
                ..Default::default()
            };
            let after = State {
                u: vec![[f(t + tn), 0.0, 0.0]],
                y: vec![[0.0, 0.0, f(t + tn) - f(t)]],
                prev_tau: tn,
                ..Default::default()
            };
            let d = Diagnostics::default();
            let scales = Scales {
                length: 1.0,
                area0: 1.0,
                volume0: 1.0,
                u_peak: 0.0,
            };
            let e = estimate(&before, &after, &[n], tn, &d, &d, &scales);
            let want = c * tn * tn;
            assert!(
                (e.shape - want).abs() < 1e-12 * want.max(1.0) + 1e-15,
                "{e:?} {want}"
            );
            let scale = f(t).abs().max(f(t + tn).abs());
            assert!((e.velocity_rel - want / scale).abs() < 1e-12, "{e:?}");
            assert!((e.velocity - tn * want).abs() < 1e-15, "{e:?}");
        }
    }

    /// The BDF2 estimate on a cubic y(t), whose third derivative is 6d: the quadratic
    /// predictor's error is exactly P·6d for any three step sizes, so the estimate is
    /// L/(P + L) · P · 6d; and the factor is 2/11 for equal steps (Milne's device for BDF2).
    #[test]
    fn bdf2_estimate_on_cubics_with_variable_steps() {
        assert!((bdf2_milne_factor(0.1, 0.1, 0.1) - 2.0 / 11.0).abs() < 1e-15);
        let (a, b, c, d) = (0.3, -1.2, 0.7, 2.5);
        let f = |t: f64| a + b * t + c * t * t + d * t * t * t;
        for (tpp, tp, tn) in [(1e-2, 1e-2, 1e-2), (2e-2, 1e-2, 2e-2), (1e-2, 4e-2, 1e-2)] {
            let t = 0.5;
            let z = |v: f64| vec![[0.0, 0.0, v]];
            let before = State {
                u: vec![[f(t), 0.0, 0.0]],
                u_prev: vec![[f(t - tp), 0.0, 0.0]],
                u_prev2: vec![[f(t - tp - tpp), 0.0, 0.0]],
                y: z(f(t) - f(t - tp)),
                y_prev: z(f(t - tp) - f(t - tp - tpp)),
                prev_tau: tp,
                prev_tau2: tpp,
                ..Default::default()
            };
            let after = State {
                u: vec![[f(t + tn), 0.0, 0.0]],
                y: z(f(t + tn) - f(t)),
                y_prev: before.y.clone(),
                prev_tau: tn,
                prev_tau2: tp,
                ..Default::default()
            };
            let dg = Diagnostics::default();
            let scales = Scales {
                length: 1.0,
                area0: 1.0,
                volume0: 1.0,
                u_peak: 0.0,
            };
            let e = estimate(&before, &after, &[[0.0, 0.0, 1.0]], tn, &dg, &dg, &scales);
            let p = tn * (tn + tp) * (tn + tp + tpp) / 6.0;
            let want = bdf2_milne_factor(tn, tp, tpp) * p * 6.0 * d;
            assert!((e.shape - want).abs() < 1e-9 * want, "{e:?} {want}");
            assert!((e.velocity - tn * want).abs() < 1e-9 * tn * want, "{e:?}");
        }
    }

    /// A first step from rest leaves velocity_rel out (its step response is not a time
    /// error that a smaller τ reduces) and takes half the motion for shape and velocity.
    #[test]
    fn first_step_from_rest() {
        let before = State {
            u: vec![[0.0; 3]],
            y: vec![[0.0; 3]],
            ..Default::default()
        };
        let after = State {
            u: vec![[2.0, 0.0, 0.0]],
            y: vec![[0.0, 0.0, 0.2]],
            ..Default::default()
        };
        let d = Diagnostics::default();
        let scales = Scales {
            length: 2.0,
            area0: 1.0,
            volume0: 1.0,
            u_peak: 0.0,
        };
        let e = estimate(&before, &after, &[[0.0, 0.0, 1.0]], 0.1, &d, &d, &scales);
        assert_eq!(e.velocity_rel, 0.0);
        assert!((e.shape - 0.05).abs() < 1e-15, "{e:?}");
        assert!((e.velocity - 0.1 * 0.5).abs() < 1e-15, "{e:?}");
    }
}
