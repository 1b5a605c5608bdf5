//! The stability guard checked after every step (non-finite values, inverted elements, ΔA,
//! ΔV, q_S and energy growth beyond their bounds) and the bookkeeping of the extrema it
//! and the summary read.

use super::Run;
use crate::fe::geometry::{norm, Vec3};
use crate::scheme::{diagnostics, StepReport};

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
        e.last_e_total = d.e_total;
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

    /// The stability guard (checked every step). Updates `self.diag` on success.
    pub(super) fn guard(&mut self, r: &StepReport) -> Result<(), String> {
        let finite = |v: &[Vec3]| v.iter().flatten().all(|x| x.is_finite());
        if !finite(&self.state.u) || !finite(&self.state.y) || !finite(&self.surface.nodes) {
            return Err("non-finite velocity or mesh update".into());
        }
        if !self
            .state
            .h
            .iter()
            .chain(&self.state.p)
            .all(|x| x.is_finite())
            || !r.lambda.is_finite()
        {
            return Err("non-finite mean curvature, pressure or λ".into());
        }
        let d = match diagnostics(
            &self.surface,
            &self.re_el,
            &self.state,
            self.config.re,
            self.config.be,
        ) {
            Ok(d) => d,
            Err(e) => {
                return Err(format!(
                    "inverted element {} after the mesh update (√g ≤ 0)",
                    e.element
                ))
            }
        };
        let c = &self.config;
        let d0 = &self.diag0;
        if d.min_sqrt_g < 1e-6 * d0.min_sqrt_g {
            let (e, x) = d.min_sqrt_g_at;
            return Err(format!(
                "collapsed element {e} near ({:.4}, {:.4}, {:.4}): min √g = {:e} (initial {:e})",
                x[0], x[1], x[2], d.min_sqrt_g, d0.min_sqrt_g
            ));
        }
        let da = ((d.area - d0.area) / d0.area).abs();
        if da.is_nan() || da > c.max_d_area {
            return Err(format!("ΔA = {da:e} beyond the bound {}", c.max_d_area));
        }
        let dv = ((d.volume - d0.volume) / d0.volume).abs();
        if dv.is_nan() || dv > c.max_d_volume {
            return Err(format!("ΔV = {dv:e} beyond the bound {}", c.max_d_volume));
        }
        if d.q_s.is_nan() || d.q_s > c.max_q_s {
            return Err(format!("q_S = {} beyond the bound {}", d.q_s, c.max_q_s));
        }
        let prev = self.extrema.last_e_total;
        if d.e_total.is_nan() || d.e_total > prev * (1.0 + c.max_energy_growth) + 1e-12 {
            return Err(format!(
                "E_total grew from {prev:e} to {:e} in one step (bound {} relative)",
                d.e_total, c.max_energy_growth
            ));
        }
        self.diag = d;
        Ok(())
    }
}
