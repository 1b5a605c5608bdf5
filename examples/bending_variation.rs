//! The bending force of (M) against the first variation of the discrete Helfrich energy on
//! the perturbed sphere (see `fds_gpu::verify::bending`): the relative gap must shrink
//! under refinement.
//!
//! `cargo run --release --example bending_variation -- [K] [LEVELS]` (default 2, 1..4).

use fds_gpu::verify::bending::bending_variation;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let k: usize = args.first().map_or(Ok(2), |s| s.parse())?;
    let (a, b) = match args.get(1) {
        Some(r) => {
            let (a, b) = r.split_once("..").ok_or("LEVELS as A..B")?;
            (a.parse::<usize>()?, b.parse::<usize>()?)
        }
        None => (1, 4),
    };
    println!("level,h,dE_deps,F_W,rel_gap");
    for level in a..=b {
        let v = bending_variation(level, k)?;
        println!(
            "{level},{:.5},{:.9e},{:.9e},{:.3e}",
            v.h,
            v.energy_derivative,
            v.bending_functional,
            v.relative_gap()
        );
    }
    Ok(())
}
