//! Built-in surfaces: icosphere, perturbed sphere, and the shipped Stanford bunny meshes.

use super::TriMesh;

/// The exact surface a built-in mesh approximates, used to place the P_k nodes on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExactSurface {
    /// The unit sphere.
    UnitSphere,
    /// X = r X_S with r = 1 + 0.4 cos θ sin 3ψ (θ azimuth, ψ polar angle), method §7.
    PerturbedSphere,
}

/// Amplitude r₀ of the perturbed sphere.
pub const PERTURBATION: f64 = 0.4;

impl ExactSurface {
    /// Maps a point (projected radially to the unit sphere first) onto the exact surface.
    pub fn lift(&self, p: [f64; 3]) -> [f64; 3] {
        let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let s = [p[0] / r, p[1] / r, p[2] / r];
        match self {
            ExactSurface::UnitSphere => s,
            ExactSurface::PerturbedSphere => {
                let rad = perturbed_radius(s);
                [rad * s[0], rad * s[1], rad * s[2]]
            }
        }
    }
}

/// r(θ, ψ) = 1 + 0.4 cos θ sin 3ψ at the unit vector `s`.
pub fn perturbed_radius(s: [f64; 3]) -> f64 {
    let theta = s[1].atan2(s[0]);
    let psi = s[2].clamp(-1.0, 1.0).acos();
    1.0 + PERTURBATION * theta.cos() * (3.0 * psi).sin()
}

/// Icosphere after `level` midpoint subdivisions, vertices on the unit sphere, outward CCW.
pub fn icosphere(level: usize) -> TriMesh {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = vec![
        [-1.0, phi, 0.0],
        [1.0, phi, 0.0],
        [-1.0, -phi, 0.0],
        [1.0, -phi, 0.0],
        [0.0, -1.0, phi],
        [0.0, 1.0, phi],
        [0.0, -1.0, -phi],
        [0.0, 1.0, -phi],
        [phi, 0.0, -1.0],
        [phi, 0.0, 1.0],
        [-phi, 0.0, -1.0],
        [-phi, 0.0, 1.0],
    ];
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let normalize = |p: [f64; 3]| {
        let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        [p[0] / r, p[1] / r, p[2] / r]
    };
    for p in v.iter_mut() {
        *p = normalize(*p);
    }
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut nf = Vec::with_capacity(f.len() * 4);
        for t in &f {
            let mut m = [0usize; 3];
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                let key = (a.min(b), a.max(b));
                m[e] = *mid.entry(key).or_insert_with(|| {
                    let p = normalize([
                        0.5 * (v[a][0] + v[b][0]),
                        0.5 * (v[a][1] + v[b][1]),
                        0.5 * (v[a][2] + v[b][2]),
                    ]);
                    v.push(p);
                    v.len() - 1
                });
            }
            nf.push([t[0], m[0], m[2]]);
            nf.push([t[1], m[1], m[0]]);
            nf.push([t[2], m[2], m[1]]);
            nf.push([m[0], m[1], m[2]]);
        }
        f = nf;
    }
    TriMesh {
        vertices: v,
        triangles: f,
    }
}

/// Resolutions of the shipped bunny meshes.
pub const BUNNY_RESOLUTIONS: [&str; 5] = ["500", "1500", "5k", "20k", "70k"];

/// The OFF text of a shipped bunny mesh (data/meshes, see its README for provenance).
pub fn bunny_off(res: &str) -> Option<&'static str> {
    Some(match res {
        "500" => include_str!("../../data/meshes/bunny-500.off"),
        "1500" => include_str!("../../data/meshes/bunny-1500.off"),
        "5k" => include_str!("../../data/meshes/bunny-5k.off"),
        "20k" => include_str!("../../data/meshes/bunny-20k.off"),
        "70k" => include_str!("../../data/meshes/bunny-70k.off"),
        _ => return None,
    })
}
