//! BGN tangential creep: repeats the redistribution step of (N)+(K) with u = 0 (what one
//! time step does to the nodes in the limit τ → 0) and prints max|Y| per sweep and the
//! relative area change (BGN's Dirichlet-energy minimisation lowers the area; with the
//! constraint (Y·ν, h) = 0 only weak, the shape itself slowly changes). A mesh in
//! BGN equilibrium would give Y → 0; on the P_k meshes here the nodes keep sliding by a
//! τ-independent amount per step, so with the paper's (K) the mesh velocity Y/τ grows like
//! 1/τ and the perturbed sphere has no τ → 0 limit (docs/results/time-step.md, *Convergence in τ*; the rate
//! form `--mesh-diffusivity` removes it). Also prints q_S.
//!
//! A fourth argument `lumped` uses BGN's P1 structure instead (HRZ-lumped mass, nodal
//! normals; `NormalForm::LumpedNodal`), to see whether it stops the creep: it does not
//! (docs/results/time-step.md).
//!
//! `cargo run --release --example bgn_creep -- [MESH] [K] [SWEEPS] [consistent|lumped]`
//! (default perturbed-sphere:1 2 600 consistent).

use fds_gpu::fe::geometry::ReferenceElement;
use fds_gpu::mesh::load_surface;
use fds_gpu::scheme::curvature::{bgn_system_with, NormalForm};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mesh = args.first().map_or("perturbed-sphere:1", String::as_str);
    let k: usize = args.get(1).map_or(Ok(2), |s| s.parse())?;
    let sweeps: usize = args.get(2).map_or(Ok(600), |s| s.parse())?;
    let form = match args.get(3).map_or("consistent", String::as_str) {
        "consistent" => NormalForm::Consistent,
        "lumped" => NormalForm::LumpedNodal,
        other => return Err(format!("unknown form {other:?}: consistent or lumped").into()),
    };
    let (mut s, _) = load_surface(mesh, k)?;
    let re = ReferenceElement::new(k);
    println!("# {mesh}, k = {k}, h = {:.4}, {form:?}", s.mesh_size());
    let area0 = fds_gpu::measure::surface_area(&s, &re);
    println!("sweep,max_abs_y,area_change,q_s");
    for it in 0..sweeps {
        let (_, y) = bgn_system_with(&s, &re, form, 0.0)?;
        let m = y
            .iter()
            .map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt())
            .fold(0.0, f64::max);
        if it % 25 == 0 || it + 1 == sweeps || m < 1e-13 {
            let da = fds_gpu::measure::surface_area(&s, &re) / area0 - 1.0;
            println!("{it},{m:e},{da:e},{:.4}", s.edge_stats().1);
        }
        if m < 1e-13 {
            break;
        }
        for (x, d) in s.nodes.iter_mut().zip(&y) {
            for c in 0..3 {
                x[c] += d[c];
            }
        }
    }
    Ok(())
}
