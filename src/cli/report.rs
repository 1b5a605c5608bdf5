//! `mesh-info` and `verify`: the tables they print.

use super::args::VerifyKind;
use anyhow::{bail, Result};
use fds_gpu::fe::geometry::ReferenceElement;
use fds_gpu::mesh::load::load_flat;
use fds_gpu::mesh::Surface;
use fds_gpu::verify;

pub fn mesh_info(spec: &str, order: usize, json: bool) -> Result<()> {
    if !(1..=3).contains(&order) {
        bail!("--order {order}: k must be 1, 2 or 3");
    }
    let (mesh, report, exact) = load_flat(spec)?;
    let s = Surface::new(spec, mesh, order, exact);
    let re = ReferenceElement::new(order);
    let (area, volume) = fds_gpu::measure::area_volume(&s, &re)
        .ok_or_else(|| anyhow::anyhow!("{spec}: a curved element is inverted"))?;
    let (h, q_s, q_t) = s.edge_stats();
    let h_t_min = h / q_s;
    let v_red = 6.0 * std::f64::consts::PI.sqrt() * volume / area.powf(1.5);
    let info = serde_json::json!({
        "mesh": spec, "order": order, "vertices": report.vertices, "triangles": report.triangles,
        "edges": report.edges, "genus": report.genus, "closed": true, "manifold": true,
        "orientation": if report.flipped { "outward (flipped from inward)" } else { "outward" },
        "area": area, "volume": volume, "reduced_volume": v_red, "h": h, "h_t_min": h_t_min, "q_s": q_s, "q_t_max": q_t,
        "pk_nodes": s.velocity.n_nodes, "notices": report.notices,
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        for n in &report.notices {
            println!("notice: {n}");
        }
        println!("mesh            {spec}");
        println!("vertices        {}", report.vertices);
        println!("triangles       {}", report.triangles);
        println!("edges           {}", report.edges);
        println!("genus           {}", report.genus);
        println!("closed          yes (no boundary edges)");
        println!("manifold        yes (edges and vertices)");
        println!(
            "orientation     {}",
            info["orientation"].as_str().unwrap_or("")
        );
        println!("order k         {order} ({} P_k nodes)", s.velocity.n_nodes);
        println!("area            {area:.10}");
        println!("volume          {volume:.10}");
        println!("reduced volume  {v_red:.6}");
        println!("h               {h:.6}");
        // The rate form's finest mesh time scale is (min h_T)²/D: the scale for
        // `--drift-horizon-min` (method §10).
        println!("min h_T         {h_t_min:.6}");
        println!("q_S             {q_s:.4}");
        println!("max q_T         {q_t:.4}");
    }
    Ok(())
}

pub fn parse_levels(s: &str) -> Result<(usize, usize)> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| anyhow::anyhow!("--levels {s}: expected A..B, e.g. 1..4"))?;
    let (a, b): (usize, usize) = (a.trim().parse()?, b.trim().parse()?);
    if a > b || b > 6 {
        bail!("--levels {s}: need A ≤ B ≤ 6");
    }
    Ok((a, b))
}

pub fn verify_cmd(what: VerifyKind, k: usize, levels: &str, json: bool) -> Result<()> {
    let (a, b) = parse_levels(levels)?;
    let eoc = fds_gpu::measure::eoc;
    match what {
        VerifyKind::Geometry => {
            if !(1..=3).contains(&k) {
                bail!("--order {k}: k must be 1, 2 or 3");
            }
            let lv: Vec<_> = (a..=b)
                .map(|l| verify::geometry::sphere_level(l, k))
                .collect::<Result<_, _>>()?;
            let exact = verify::geometry::perturbed_sphere_exact(400, 800);
            let pv: Vec<_> = (a..=b)
                .map(|l| verify::geometry::perturbed_level(l, k, exact))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| anyhow::anyhow!("inverted element on the perturbed sphere"))?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(
                        &serde_json::json!({"sphere": lv, "perturbed_sphere": pv, "perturbed_exact": {"area": exact.0, "volume": exact.1}})
                    )?
                );
                return Ok(());
            }
            let h: Vec<f64> = lv.iter().map(|l| l.h).collect();
            println!("unit sphere, k = {k}");
            println!("{:>5} {:>9} {:>7} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5}", "level", "h", "tris", "|dA|", "eoc", "|dV|", "eoc", "nu", "eoc", "B+P", "eoc", "H-H_ex", "eoc");
            let cols: Vec<Vec<f64>> = vec![
                lv.iter().map(|l| l.area_error).collect(),
                lv.iter().map(|l| l.volume_error).collect(),
                lv.iter().map(|l| l.normal_error).collect(),
                lv.iter().map(|l| l.shape_error).collect(),
                lv.iter().map(|l| l.curvature_error).collect(),
            ];
            let eocs: Vec<Vec<f64>> = cols.iter().map(|c| eoc(&h, c)).collect();
            for (i, l) in lv.iter().enumerate() {
                print!("{:>5} {:>9.5} {:>7}", l.level, l.h, l.triangles);
                for (c, e) in cols.iter().zip(&eocs) {
                    print!(" {:>10.3e} {:>5}", c[i], eoc_cell(e, i));
                }
                println!();
            }
            println!("perturbed sphere, k = {k} (exact area {:.12}, volume {:.12} from a 400×800 quadrature of the parametrization)", exact.0, exact.1);
            let hp: Vec<f64> = pv.iter().map(|l| l.h).collect();
            let ea: Vec<f64> = pv.iter().map(|l| l.area_error).collect();
            let ev: Vec<f64> = pv.iter().map(|l| l.volume_error).collect();
            let eh: Vec<f64> = pv.iter().map(|l| l.curvature_error).collect();
            let (oa, ov, oh) = (eoc(&hp, &ea), eoc(&hp, &ev), eoc(&hp, &eh));
            for (i, l) in pv.iter().enumerate() {
                let f = |e: &Vec<f64>| eoc_cell(e, i);
                println!(
                    "{:>5} {:>9.5} {:>7} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10.3e} {:>5}",
                    l.level,
                    l.h,
                    l.triangles,
                    ea[i],
                    f(&oa),
                    ev[i],
                    f(&ov),
                    "",
                    "",
                    "",
                    "",
                    eh[i],
                    f(&oh)
                );
            }
        }
        VerifyKind::Stokes => {
            if !(2..=3).contains(&k) {
                bail!("--order {k}: Taylor–Hood needs k = 2 or 3");
            }
            let lv: Vec<_> = (a..=b)
                .map(|l| verify::stokes::stokes_level(l, k, 1.0))
                .collect::<Result<_, _>>()?;
            if json {
                println!("{}", serde_json::to_string_pretty(&lv)?);
                return Ok(());
            }
            let h: Vec<f64> = lv.iter().map(|l| l.h).collect();
            let eu: Vec<f64> = lv.iter().map(|l| l.velocity_error).collect();
            let ed: Vec<f64> = lv.iter().map(|l| l.divergence_error).collect();
            let ep: Vec<f64> = lv.iter().map(|l| l.pressure_error).collect();
            let et: Vec<f64> = lv.iter().map(|l| l.tangential_error).collect();
            let en: Vec<f64> = lv.iter().map(|l| l.normal_error).collect();
            let (ou, od, op) = (eoc(&h, &eu), eoc(&h, &ed), eoc(&h, &ep));
            let (ot, on) = (eoc(&h, &et), eoc(&h, &en));
            println!("stationary surface Stokes on the unit sphere, Taylor–Hood P{k}/P{}, Re = 1, manufactured solution c = d = 1", k - 1);
            println!(
                "{:>5} {:>9} {:>8} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>8}",
                "level", "h", "dofs", "|u-uh|", "eoc", "|P(u-uh)|", "eoc", "|(u-uh).n|", "eoc",
                "|divu-g|", "eoc", "|p-ph|", "eoc", "secs"
            );
            for (i, l) in lv.iter().enumerate() {
                let f = |e: &Vec<f64>| eoc_cell(e, i);
                println!(
                    "{:>5} {:>9.5} {:>8} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>8.2}",
                    l.level, l.h, l.dofs, eu[i], f(&ou), et[i], f(&ot), en[i], f(&on), ed[i], f(&od),
                    ep[i], f(&op), l.seconds
                );
            }
        }
    }
    Ok(())
}

/// The EOC column of table row `i` (`-` on the first row, which has no predecessor).
fn eoc_cell(eoc: &[f64], i: usize) -> String {
    if i == 0 {
        "-".to_string()
    } else {
        format!("{:.2}", eoc[i - 1])
    }
}
