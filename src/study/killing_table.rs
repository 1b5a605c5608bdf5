//! The paper's Table 1 for the Killing scene: the rotation ω and the Killing residuals
//! r₀…r₃ at T for (Re, Be) pairs on one mesh and k (killing_table.csv).

use super::run_one;
use crate::run::{RunError, RunOptions, Summary};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// One row of the Killing table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct KillingRow {
    /// Re.
    pub re: f64,
    /// Be.
    pub be: f64,
    /// Run summary (ω, residuals).
    pub summary: Summary,
}

/// The paper's Table 1 layout: ω and r₀…r₃ for (Re, Be) pairs on one mesh and k.
pub fn killing_table(
    mesh: &str,
    order: usize,
    tau: f64,
    t_end: f64,
    pairs: &[(f64, f64)],
    out: &Path,
    interrupt: Arc<AtomicBool>,
) -> Result<Vec<KillingRow>, RunError> {
    let mut rows = Vec::new();
    let mut text = String::from("re,be,omega,r0,r1,r2,r3,status\n");
    for (i, &(re, be)) in pairs.iter().enumerate() {
        let s = run_one(
            &out.join(format!("run{i}")),
            RunOptions {
                scenario: Some("killing".into()),
                mesh: Some(mesh.into()),
                order: Some(order),
                tau: Some(tau),
                t_end: Some(t_end),
                re: Some(re),
                be: Some(be),
                ..Default::default()
            },
            interrupt.clone(),
        )?;
        let k = s.killing_residuals.unwrap_or_default();
        text.push_str(&format!(
            "{re},{be},{},{},{},{},{},\"{}\"\n",
            s.omega_final, k.r0, k.r1, k.r2, k.r3, s.status
        ));
        rows.push(KillingRow { re, be, summary: s });
    }
    crate::io::atomic::write_atomic(&out.join("killing_table.csv"), text.as_bytes())?;
    Ok(rows)
}
