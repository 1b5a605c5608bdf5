//! The stability guard checked after every step (non-finite values, inverted elements, ΔA,
//! ΔV, q_S beyond their bounds, and the energy law: E_total may grow by no more than the
//! step's local error estimate) and the bookkeeping of the extrema it
//! and the summary read.

use super::config::EnergyLaw;
use super::estimate::{estimate, Estimate, Scales};
use super::Run;
use crate::fe::geometry::{norm, Vec3};
use crate::scheme::{diagnostics, Diagnostics, State, StepReport};

impl Run {
    pub(super) fn account(&mut self, r: &StepReport) {
        let e = &mut self.extrema;
        let d = &self.diag;
        let d0 = &self.diag0;
        e.e_div = e.e_div.max(r.div_error);
        if self.state.step >= 2 {
            e.e_div_after_first = e.e_div_after_first.max(r.div_error);
        }
        e.e_area = e.e_area.max(((d.area - d0.area) / d0.area).abs());
        e.e_volume = e.e_volume.max(((d.volume - d0.volume) / d0.volume).abs());
        e.q_s_max = e.q_s_max.max(d.q_s);
        if r.u_l1 > 0.0 {
            e.phi_max = e.phi_max.max(r.phi / r.u_l1);
        }
        if r.lambda_guarded {
            e.lambda_guarded_steps += 1;
        }
        e.e_total_before_last = e.last_e_total;
        e.last_e_total = d.e_total_law();
        let disp = self
            .surface
            .nodes
            .iter()
            .zip(&self.nodes0)
            .map(|(a, b)| norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]]))
            .fold(0.0, f64::max);
        e.max_displacement = e.max_displacement.max(disp);
        let tau = self.stepper.params.tau;
        e.tau_min_used = if e.tau_min_used > 0.0 {
            e.tau_min_used.min(tau)
        } else {
            tau
        };
        e.seconds.assembly += r.seconds[0];
        e.seconds.factorization += r.seconds[1];
        e.seconds.solve += r.seconds[2];
        e.seconds.other += r.seconds[3];
    }

    /// The stability guard (checked every step), with the step's local error estimate (which
    /// the energy bound needs). Updates `self.diag` on success.
    pub(super) fn guard(
        &mut self,
        r: &StepReport,
        before: &State,
        d_before: &Diagnostics,
    ) -> Result<Checked, Trip> {
        let other = |why: String| Trip { why, energy: None };
        let finite = |v: &[Vec3]| v.iter().flatten().all(|x| x.is_finite());
        if !finite(&self.state.u) || !finite(&self.state.y) || !finite(&self.surface.nodes) {
            return Err(other("non-finite velocity or mesh update".into()));
        }
        if !self
            .state
            .h
            .iter()
            .chain(&self.state.p)
            .all(|x| x.is_finite())
            || !r.lambda.is_finite()
        {
            return Err(other("non-finite mean curvature, pressure or λ".into()));
        }
        let mut d = match diagnostics(
            &self.surface,
            &self.re_el,
            &self.state,
            self.config.re,
            self.config.be,
        ) {
            Ok(d) => d,
            Err(e) => {
                return Err(other(format!(
                    "inverted element {} after the mesh update (√g ≤ 0)",
                    e.element
                )))
            }
        };
        let c = &self.config;
        let d0 = &self.diag0;
        if d.min_sqrt_g < 1e-6 * d0.min_sqrt_g {
            let (e, x) = d.min_sqrt_g_at;
            return Err(other(format!(
                "collapsed element {e} near ({:.4}, {:.4}, {:.4}): min √g = {:e} (initial {:e})",
                x[0], x[1], x[2], d.min_sqrt_g, d0.min_sqrt_g
            )));
        }
        let da = ((d.area - d0.area) / d0.area).abs();
        if da.is_nan() || da > c.max_d_area {
            return Err(other(format!(
                "ΔA = {da:e} beyond the bound {}",
                c.max_d_area
            )));
        }
        let dv = ((d.volume - d0.volume) / d0.volume).abs();
        if dv.is_nan() || dv > c.max_d_volume {
            return Err(other(format!(
                "ΔV = {dv:e} beyond the bound {}",
                c.max_d_volume
            )));
        }
        if d.q_s.is_nan() || d.q_s > c.max_q_s {
            return Err(other(format!(
                "q_S = {} beyond the bound {}",
                d.q_s, c.max_q_s
            )));
        }
        // The surface's own E_H (one mass solve) only for a step the cheap checks passed.
        d.e_helfrich_surface = super::surface_energy(
            &self.config,
            &self.surface,
            &self.re_el,
            &mut self.curvature,
        )
        .map_err(|e| other(format!("the surface's curvature: {e}")))?;
        let t = std::time::Instant::now();
        let normals = crate::measure::nodal_normals(&self.surface, &self.re_el);
        let est = estimate(
            before,
            &self.state,
            &normals,
            self.stepper.params.tau,
            d_before,
            &d,
            &Scales {
                length: (d0.area / (4.0 * std::f64::consts::PI)).sqrt(),
                area0: d0.area,
                volume0: d0.volume,
                u_peak: self.control.u_peak,
            },
        );
        let est_seconds = t.elapsed().as_secs_f64();
        let mut bound = self.energy_bound(&est, before);
        // BDF2's energy law (method §11): E^{n+1} against max(E^n, E^{n−1}). The two-step
        // method answers the stiff modes (the mesh-scale curvature relaxing after the start)
        // with a decaying period-2 ringing that lifts every other step a little (measured on
        // the Killing scene, rate form, τ = 2.5e−3: +2.6e−5 of E_total in step 3, above the
        // one-step bound 2.3e−5 and below E_total(1)); a growing envelope is still caught.
        let bdf2_step = self.stepper.bdf2_coefficients(before).is_some();
        let prev = if bdf2_step && self.extrema.e_total_before_last > 0.0 {
            self.extrema
                .last_e_total
                .max(self.extrema.e_total_before_last)
        } else {
            self.extrema.last_e_total
        };
        let e_new = d.e_total_law();
        let growth = (e_new - prev) / prev.abs().max(f64::MIN_POSITIVE);
        // `--energy-law scheme`, a retry after an energy-law rejection: the part of the
        // growth that does not vanish as τ → 0, extrapolated linearly from the two attempts,
        // is the semi-implicit lag (see `energy_bound`), not a time error; the bound takes it
        // in, up to the cap. (Uncapped, it once let a bunny run through E_total = 52 → 8.7e7
        // at τ → 0, a blow-up that this extrapolation cannot tell from a lag; measured.) The
        // surface's own energy (the adaptive default) has no lag to allow for.
        let (g1, t1, tau) = (
            self.control.trip_growth,
            self.control.trip_tau,
            self.stepper.params.tau,
        );
        if t1 > tau && growth.is_finite() && self.config.energy_law == EnergyLaw::Scheme {
            let lag = ((growth * t1 - g1 * tau) / (t1 - tau)).max(0.0);
            bound = bound.max(lag.min(self.config.max_energy_growth));
        }
        // The drift correction is a forcing of the model (method §10): the energy its
        // constraint forces put into the flow is allowed on top, up to the cap. Its impulse
        // does not vanish as τ → 0, so without it a step after a sizeable deficit can be
        // rejected at every τ (measured with `--energy-law scheme`: bunny:5k at the cap
        // 16 h³, t = 0.078, E_total +1.90e−3 at τ → 0 against a work of 2.62e−3 and a
        // bound of 1.35e−3). `tests/time_step.rs` checks that W is this work.
        let work = r.correction_work.max(0.0) / prev.abs().max(f64::MIN_POSITIVE);
        if work > 0.0 {
            bound = (bound + work).min(self.config.max_energy_growth.max(bound));
        }
        // The relative 1e−9 keeps a bound extrapolated from the attempt itself (then equal to
        // its growth up to rounding) from rejecting it.
        if d.e_total_law().is_nan() || growth > bound * (1.0 + 1e-9) + ENERGY_ROUND_OFF {
            self.control.trip_growth = growth;
            self.control.trip_tau = tau;
            return Err(Trip {
                why: format!(
                    "E_total grew from {prev:e} to {e_new:e} in one step, by {growth:.3e} relative, beyond the energy law's bound {bound:.3e}{} (½∫|u|² {:.6e} → {:.6e}, E_H {:.6e} → {:.6e}){}",
                    if work > 0.0 {
                        format!(" (with the drift correction's work {work:.3e})")
                    } else {
                        String::new()
                    },
                    self.diag.e_total - self.diag.e_helfrich,
                    d.e_total - d.e_helfrich,
                    self.diag.e_total_law() - (self.diag.e_total - self.diag.e_helfrich),
                    e_new - (d.e_total - d.e_helfrich),
                    self.horizon_hint(tau, work),
                ),
                energy: Some(growth / bound.max(f64::MIN_POSITIVE)),
            });
        }
        self.diag = d;
        Ok(Checked {
            est,
            bound,
            est_seconds,
        })
    }

    /// A hint for an energy-law stop or rejection that the drift correction may have
    /// caused: with the correction on, no horizon floor and its horizon t_c (τ at constant
    /// τ) below the rate form's mesh time scale (min h_T)²/D, the correction turns the
    /// discrete area's fast drift while the mesh relaxes into an impulse on the flow
    /// (method §10, *A floor on the horizon*; measured: bunny:5k at τ = 1e−7 stops in step
    /// 2 without the floor and runs with it). min h_T is that of the attempted surface,
    /// which the q_S guard has already passed. Empty otherwise.
    fn horizon_hint(&self, tau: f64, work: f64) -> String {
        let c = &self.config;
        let Some(d) = c.mesh_diffusivity else {
            return String::new();
        };
        if !c.hold_invariants || c.drift_horizon_min > 0.0 || work <= 0.0 {
            return String::new();
        }
        let (h, q_s, _) = self.surface.edge_stats();
        let t_mesh = (h / q_s).powi(2) / d;
        // The floor acts on the horizon, which stays above τ for a while after τ falls.
        let t_c = self.state.drift_horizon.max(tau);
        if t_c < t_mesh {
            format!(
                "; the drift correction's horizon {t_c:.2e} is below the rate form's mesh time \
                 scale (min h_T)²/D = {t_mesh:.2e}, where the correction can kick the flow: \
                 --drift-horizon-min {t_mesh:.2e} keeps it from doing so"
            )
        } else {
            String::new()
        }
    }

    /// The energy law's allowance for one step: E_total^{n+1} ≤ E_total^n (1 + b) plus
    /// round-off, with
    ///
    ///   b = max(ε_n, ε_{n−1}, ½ (|ΔE_H| + |ΔE_kin|)_{n−1}/E_total),  capped by
    ///   `--max-energy-growth`,
    ///
    /// ε the relative local error estimates of this step and the one before (O(τ²) for the
    /// first-order step) and ΔE_H, ΔE_kin the last step's changes of the two energies. The last two enter
    /// because the step is semi-implicit: H^{n+1}, p^{n+1} and the divergence-free
    /// projection of u^{n+1} are computed on S^n, so E_total after a step still carries the
    /// previous step's geometry change, a lag that a smaller τ now does not remove
    /// (measured on the perturbed sphere: after a step of τ = 0.021 a retry with τ → 0 still
    /// raises E_total by 1.4e−3, while ε_{n−1} = 2.9e−4 and that step moved E_H and E_kin by
    /// 2.2e−3 of E_total each, in opposite directions). Both energies enter, since each
    /// carries a lag (H, and the projection of u) and their changes can cancel in E_total.
    /// With the half, growth cannot persist unnoticed: a step may undo at most half of what
    /// the one before changed. The first step with the paper's (K) from a mesh that is not in
    /// BGN equilibrium gets the cap alone: its tangential jump to equilibrium changes the
    /// discrete energy by an amount that does not vanish with τ (method §9), not by a time
    /// error.
    fn energy_bound(&self, est: &Estimate, before: &State) -> f64 {
        let cap = self.config.max_energy_growth;
        // BDF2's first BDF2 step extrapolates the Euler start step, whose response to the
        // discrete-curvature noise of S⁰ (method §9) does not shrink with τ: it gets the cap
        // alone too (measured on perturbed-sphere:2, τ = 3.125e−5: +3.4e−5 of E_total in
        // step 2 against a bound of 3.0e−5; later steps are bounded as usual, method §11).
        let bdf2_start =
            before.step == 1 && self.config.time_scheme == crate::scheme::step::TimeScheme::Bdf2;
        if (before.step == 0 && self.config.mesh_diffusivity.is_none()) || bdf2_start {
            cap
        } else if self.config.energy_law == EnergyLaw::Surface {
            // The surface's own energy carries no lag: the step's local error alone.
            est.energy().max(self.control.eps_prev).min(cap)
        } else {
            est.energy()
                .max(self.control.eps_prev)
                .max(0.5 * self.control.de_prev)
                .min(cap)
        }
    }
}

/// Relative growth of E_total allowed on top of the energy bound: near equilibrium a step's
/// energy change is at the level of the scheme's consistency error, not of ε (measured: the
/// perturbed sphere at fixed τ = 1e−3, D = 1, t = 4.02: E_total rose by 2.5e−7 with
/// ε = 1.8e−7 and stopped a run that is otherwise monotone).
pub const ENERGY_ROUND_OFF: f64 = 1e-6;

/// A step the guard passed: its local error estimate and the energy bound it met.
pub(super) struct Checked {
    pub est: Estimate,
    pub bound: f64,
    pub est_seconds: f64,
}

/// Why the guard failed a step; `energy` is the growth over the bound for an energy-law trip.
pub(super) struct Trip {
    pub why: String,
    pub energy: Option<f64>,
}
