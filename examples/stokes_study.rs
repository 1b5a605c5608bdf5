//! Stationary surface Stokes on the unit sphere with the manufactured solution
//! (docs/manufactured-solution.md): errors and EOCs for k = 2, 3.
//! Run: `cargo run --release --example stokes_study`.
use fds_gpu::measure::eoc;
use fds_gpu::verify::stokes::stokes_level_with;

fn main() -> anyhow::Result<()> {
    let cd: f64 = std::env::var("CD")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1.0);
    for k in 2..=3 {
        let lv: Vec<_> = (1..=3)
            .map(|l| stokes_level_with(l, k, 1.0, cd, cd))
            .collect::<Result<_, _>>()?;
        let h: Vec<f64> = lv.iter().map(|l| l.h).collect();
        let eu: Vec<f64> = lv.iter().map(|l| l.velocity_error).collect();
        let ed: Vec<f64> = lv.iter().map(|l| l.divergence_error).collect();
        let ep: Vec<f64> = lv.iter().map(|l| l.pressure_error).collect();
        println!(
            "k={k} dofs {:?} secs {:?}",
            lv.iter().map(|l| l.dofs).collect::<Vec<_>>(),
            lv.iter().map(|l| l.seconds).collect::<Vec<_>>()
        );
        println!("  u   {eu:?}\n      {:?}", eoc(&h, &eu));
        println!("  div {ed:?}\n      {:?}", eoc(&h, &ed));
        println!("  p   {ep:?}\n      {:?}", eoc(&h, &ep));
    }
    Ok(())
}
