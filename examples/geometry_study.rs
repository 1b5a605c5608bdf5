//! Prints the unit-sphere geometry errors and EOCs for k = 1, 2, 3 (a newcomer's first look
//! at the curved elements). Run: `cargo run --release --example geometry_study`.
use fds_gpu::measure::eoc;
use fds_gpu::verify::geometry::sphere_level;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for k in 1..=3 {
        let levels: Vec<_> = (1..=5)
            .map(|l| sphere_level(l, k))
            .collect::<Result<_, _>>()?;
        let h: Vec<f64> = levels.iter().map(|l| l.h).collect();
        println!("k = {k}");
        for (name, f) in [
            (
                "area",
                (|l: &fds_gpu::verify::geometry::GeometryLevel| l.area_error) as fn(&_) -> f64,
            ),
            ("volume", |l| l.volume_error),
            ("normal", |l| l.normal_error),
            ("B+P", |l| l.shape_error),
            ("H+2", |l| l.curvature_error),
        ] {
            let e: Vec<f64> = levels.iter().map(f).collect();
            println!("  {name:7} err {:?}\n          eoc {:?}", e, eoc(&h, &e));
        }
    }
    Ok(())
}
