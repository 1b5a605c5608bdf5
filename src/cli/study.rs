//! `study`: parameter and refinement studies, their argument checks and printed tables.

use super::args::{Scaling, StudyKind};
use super::report::parse_levels;
use super::run::interrupt_flag;
use anyhow::{bail, Context, Result};

/// A comma-separated list of positive, finite numbers (`name` is the flag, for the error).
pub fn parse_list(name: &str, s: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|v| {
            let x = v
                .trim()
                .parse::<f64>()
                .with_context(|| format!("{name}: '{v}' in '{s}' is not a number"))?;
            if !(x.is_finite() && x > 0.0) {
                bail!("{name}: '{v}' in '{s}' must be finite and > 0");
            }
            Ok(x)
        })
        .collect()
}

pub fn study_cmd(what: StudyKind) -> Result<()> {
    let interrupt = interrupt_flag()?;
    match what {
        StudyKind::Convergence {
            scenario,
            levels,
            order,
            tau_scaling,
            tau_c,
            t_end,
            scheme,
            out,
        } => {
            let lv = parse_levels(&levels)?;
            let out = out.unwrap_or_else(|| fds_gpu::study::default_out("convergence"));
            let scaling = match tau_scaling {
                Scaling::Cubic => fds_gpu::study::TauScaling::Cubic,
                Scaling::Fixed => fds_gpu::study::TauScaling::Fixed,
            };
            let rows = fds_gpu::study::convergence(
                &scenario,
                lv,
                order,
                scaling,
                tau_c,
                t_end,
                scheme.options(),
                &out,
                interrupt,
            )?;
            print!("{}", std::fs::read_to_string(out.join("convergence.csv"))?);
            println!("({} levels; files in {})", rows.len(), out.display());
        }
        StudyKind::Time(args) => {
            let taus = parse_list("--taus", &args.taus)?;
            if taus.len() < 3 {
                bail!("--taus: need at least three values (the last is the reference)");
            }
            if !(args.t_end.is_finite() && args.t_end > 0.0) {
                bail!("--t-end {}: must be finite and > 0", args.t_end);
            }
            // Each run takes T/τ steps: bounded like a run's (a τ typed as 1e-30 would ask
            // for 1e30 steps).
            for &tau in &taus {
                let steps = (args.t_end / tau).round();
                if steps > fds_gpu::run::config::MAX_STEPS as f64 {
                    bail!(
                        "--taus: τ = {tau:e} with --t-end {} asks for {steps:e} steps, more than {}",
                        args.t_end,
                        fds_gpu::run::config::MAX_STEPS
                    );
                }
            }
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| fds_gpu::study::default_out("time"));
            fds_gpu::study::time_convergence(&args.study(&taus), &out, interrupt)?;
            print!(
                "{}{}",
                std::fs::read_to_string(out.join("time_convergence.csv"))?,
                std::fs::read_to_string(out.join("time_successive.csv"))?
            );
        }
        StudyKind::Stability {
            scenario,
            mesh,
            order,
            be,
            re,
            tau_over_h3,
            t_end,
            steps_min,
            scheme,
            out,
        } => {
            let out = out.unwrap_or_else(|| fds_gpu::study::default_out("stability"));
            let (bes, res, taus) = (
                parse_list("--be", &be)?,
                parse_list("--re", &re)?,
                parse_list("--tau-over-h3", &tau_over_h3)?,
            );
            fds_gpu::study::stability(
                &scenario,
                &mesh,
                order,
                &bes,
                &res,
                &taus,
                t_end,
                steps_min,
                &scheme.options(),
                &out,
                interrupt,
            )?;
            print!("{}", std::fs::read_to_string(out.join("stability.csv"))?);
            println!("heat map: {}", out.join("stability.png").display());
        }
        StudyKind::WorkPrecision(a) => {
            let taus = parse_list("--taus", &a.taus)?;
            let tols = parse_list("--tols", &a.tols)?;
            if !(a.t_end.is_finite() && a.t_end > 0.0) {
                bail!("--t-end {}: must be finite and > 0", a.t_end);
            }
            for &tau in taus.iter().chain(a.reference_tau.as_ref()) {
                let steps = (a.t_end / tau).round();
                if !(tau.is_finite() && tau > 0.0) || steps > fds_gpu::run::config::MAX_STEPS as f64
                {
                    bail!(
                        "τ = {tau:e} with --t-end {}: must be > 0 and at most {} steps",
                        a.t_end,
                        fds_gpu::run::config::MAX_STEPS
                    );
                }
            }
            let out = a
                .out
                .clone()
                .unwrap_or_else(|| fds_gpu::study::default_out("work-precision"));
            let schemes = if a.time_schemes.is_empty() {
                vec![a.scheme.time_scheme.unwrap_or_default()]
            } else {
                a.time_schemes.clone()
            };
            let study = fds_gpu::study::WorkPrecision {
                scenario: &a.scenario,
                mesh: a.mesh.as_deref(),
                t_end: a.t_end,
                taus: &taus,
                tols: &tols,
                reference: match (a.reference_tau, a.reference_tol) {
                    (Some(tau), _) => fds_gpu::study::Reference::Fixed(tau),
                    (None, Some(tol)) => fds_gpu::study::Reference::Adaptive(tol),
                    (None, None) => fds_gpu::study::Reference::Richardson,
                },
                base: fds_gpu::run::RunOptions {
                    order: a.order,
                    tau: a.tau,
                    tau_max: a.tau_max,
                    re: a.re,
                    be: a.be,
                    ..a.scheme.options()
                },
                reuse: a.reuse,
                schemes: &schemes,
                fixed_schemes: &a.fixed_schemes,
                adaptive_schemes: &a.adaptive_schemes,
            };
            fds_gpu::study::work_precision(&study, &out, interrupt)?;
            print!(
                "{}",
                std::fs::read_to_string(out.join("work_precision.csv"))?
            );
            println!("plot: {}", out.join("work_precision.png").display());
        }
        StudyKind::KillingTable {
            mesh,
            order,
            tau,
            t_end,
            pairs,
            out,
        } => {
            let pairs: Vec<(f64, f64)> = pairs
                .split(',')
                .map(|p| {
                    let (a, b) = p
                        .split_once(':')
                        .ok_or_else(|| anyhow::anyhow!("pair '{p}': expected Re:Be"))?;
                    Ok((a.trim().parse()?, b.trim().parse()?))
                })
                .collect::<Result<_>>()?;
            let out = out.unwrap_or_else(|| fds_gpu::study::default_out("killing-table"));
            fds_gpu::study::killing_table(&mesh, order, tau, t_end, &pairs, &out, interrupt)?;
            print!(
                "{}",
                std::fs::read_to_string(out.join("killing_table.csv"))?
            );
        }
    }
    Ok(())
}
