//! One plot of a diagnostics column over t for several runs (the paper's figure of the
//! perturbed sphere: E_H(t) and E_kin(t) for Re = 1 and Re = 0.1).
//!
//! `cargo run --release --example compare_runs -- OUT.png COLUMN[,COLUMN...] [log] DIR=LABEL ...`
//! e.g. `... -- energies_re.png e_helfrich,e_kinetic log runs/ps-re1=Re=1 runs/ps-re01=Re=0.1`
//! (one line per run and column; `log` for a logarithmic y axis).

use fds_gpu::io::plot::{line_plot, read_csv, Series};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() < 3 {
        return Err("usage: compare_runs OUT.png COLUMN[,COLUMN...] [log] DIR=LABEL ...".into());
    }
    let columns: Vec<&str> = a[1].split(',').collect();
    let log = a.get(2).is_some_and(|s| s == "log");
    let runs = &a[if log { 3 } else { 2 }..];
    let mut data = Vec::new();
    for r in runs {
        let (dir, label) = r.split_once('=').unwrap_or((r.as_str(), r.as_str()));
        let t = read_csv(&Path::new(dir).join("diagnostics.csv"))?;
        for c in &columns {
            let x = t.column("t").ok_or("no column t")?.to_vec();
            let y = t
                .column(c)
                .ok_or_else(|| format!("{dir}: no column {c}"))?
                .to_vec();
            data.push((format!("{c}, {label}"), x, y));
        }
    }
    let series: Vec<Series> = data
        .iter()
        .map(|(l, x, y)| Series { label: l, x, y })
        .collect();
    line_plot(
        Path::new(&a[0]),
        &columns.join(", "),
        "t",
        &columns.join(", "),
        &series,
        log,
    )?;
    println!("wrote {}", a[0]);
    Ok(())
}
