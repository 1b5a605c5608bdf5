//! The scenes of method §7: initial data, which terms they need, and run-size defaults that
//! finish within minutes on a 2-core machine (the paper's setting is reachable by options).

use crate::fe::geometry::Vec3;

/// A named scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scene {
    /// Unit sphere with initial Killing field u = (x₁, −x₀, 0); no volume constraint.
    Killing,
    /// Perturbed sphere r = 1 + 0.4 cos θ sin 3ψ at rest; volume constraint on.
    PerturbedSphere,
    /// Closed Stanford bunny (|Ω| = 0.146) at rest; volume constraint on.
    Bunny,
    /// Any closed surface given by `--mesh`, at rest, volume constraint on.
    Custom,
}

/// Names accepted by `--scenario`.
pub const SCENE_NAMES: [&str; 4] = ["killing", "perturbed-sphere", "bunny", "custom"];

/// Defaults of a scene: physics from the paper, run size for a laptop.
#[derive(Clone, Debug)]
pub struct SceneDefaults {
    /// Mesh argument.
    pub mesh: &'static str,
    /// Order k.
    pub order: usize,
    /// τ.
    pub tau: f64,
    /// T of the scene's default run.
    pub t_end: f64,
    /// Whether the scene's default run is adaptive (`--adaptive` unless `--adaptive=off`).
    pub adaptive: bool,
    /// T of the scene's fixed-τ runs without `--t-end` (where `adaptive` is on; else t_end).
    pub fixed_t_end: f64,
    /// Re.
    pub re: f64,
    /// Be.
    pub be: f64,
    /// Volume constraint.
    pub volume_constraint: bool,
    /// Node lifting for file meshes.
    pub lift: crate::mesh::Lifting,
    /// D of the rate form for adaptive runs without `--mesh-diffusivity` (method §10).
    pub adaptive_mesh_diffusivity: f64,
    /// The energy law of rate-form runs (adaptive, bdf2 or `--mesh-diffusivity`) without
    /// `--energy-law` (method §10); runs with the paper's (K) take `scheme`.
    pub rate_form_energy_law: crate::run::config::EnergyLaw,
    /// Remeshing's l_lo / min h_T(0) (`mesh::remesh::RemeshParams::from_initial`).
    pub remesh_lo_fraction: f64,
    /// Whether runs hold ∫u and ∫x × u at their initial values without `--hold-momentum`.
    pub hold_momentum: bool,
    /// The factor on the measured stability cap of adaptive runs that hold the momenta
    /// (method §10; 1 where that is not measured).
    pub held_momentum_cap_scale: f64,
    /// The mesh velocity of adaptive bdf1 runs without `--mesh-velocity` (method §10).
    pub adaptive_mesh_velocity: crate::scheme::step::MeshVelocity,
    /// Whether adaptive bdf1 runs with the volume constraint hold the exact volume without
    /// `--exact-volume` (method §10).
    pub adaptive_exact_volume: bool,
    /// A further factor on the cap of runs with the implicit mesh velocity (1 where that is
    /// not measured).
    pub implicit_mesh_velocity_cap_scale: f64,
}

impl Scene {
    /// Parses a scene name.
    pub fn parse(name: &str) -> Option<Scene> {
        Some(match name {
            "killing" => Scene::Killing,
            "perturbed-sphere" => Scene::PerturbedSphere,
            "bunny" => Scene::Bunny,
            "custom" => Scene::Custom,
            _ => return None,
        })
    }

    /// The scene's name.
    pub fn name(&self) -> &'static str {
        match self {
            Scene::Killing => "killing",
            Scene::PerturbedSphere => "perturbed-sphere",
            Scene::Bunny => "bunny",
            Scene::Custom => "custom",
        }
    }

    /// Defaults (the paper's setting of each scene: examples/*.toml).
    pub fn defaults(&self) -> SceneDefaults {
        match self {
            Scene::Killing => SceneDefaults {
                mesh: "sphere:2",
                order: 2,
                tau: 0.02,
                t_end: 10.0,
                adaptive: false,
                fixed_t_end: 10.0,
                re: 1.0,
                be: 2.0,
                volume_constraint: false,
                lift: crate::mesh::Lifting::Flat,
                adaptive_mesh_diffusivity: crate::run::config::ADAPTIVE_MESH_DIFFUSIVITY,
                rate_form_energy_law: crate::run::config::EnergyLaw::Scheme,
                remesh_lo_fraction: crate::mesh::remesh::LO_FRACTION,
                hold_momentum: false,
                held_momentum_cap_scale: 1.0,
                adaptive_mesh_velocity: crate::scheme::step::MeshVelocity::Lagged,
                adaptive_exact_volume: false,
                implicit_mesh_velocity_cap_scale: 1.0,
            },
            Scene::PerturbedSphere => SceneDefaults {
                mesh: "perturbed-sphere:2",
                order: 2,
                tau: 0.01,
                t_end: 5.0,
                adaptive: false,
                fixed_t_end: 5.0,
                re: 1.0,
                be: 2.0,
                volume_constraint: true,
                lift: crate::mesh::Lifting::Flat,
                adaptive_mesh_diffusivity: crate::run::config::ADAPTIVE_MESH_DIFFUSIVITY,
                rate_form_energy_law: crate::run::config::EnergyLaw::Scheme,
                remesh_lo_fraction: crate::mesh::remesh::LO_FRACTION,
                hold_momentum: false,
                held_momentum_cap_scale: 1.0,
                adaptive_mesh_velocity: crate::scheme::step::MeshVelocity::Lagged,
                adaptive_exact_volume: false,
                implicit_mesh_velocity_cap_scale: 1.0,
            },
            // The coarse bunny (500 triangles) is the extreme case of method §9: its faceted
            // geometry releases bending energy in a burst and turns unstable after ~70 steps
            // of τ = 1e-5. The 5k mesh (h three times smaller) runs through the burst
            // stably (measured: docs/results/bunny.md), and with MUMPS a step costs about a second here.
            Scene::Bunny => SceneDefaults {
                mesh: "bunny:5k",
                order: 2,
                tau: 1e-5,
                // The paper's run, to its T = 1.4 with error-controlled τ from the paper's
                // τ = 1e−5: 1,027 steps, 16–31 minutes on 2 cores (measured,
                // docs/results/adaptive.md, sessions 21–22). At fixed τ = 1e−5 that is
                // 140,000 steps, so fixed-τ runs stop after the bending burst's first 150.
                t_end: 1.4,
                adaptive: true,
                fixed_t_end: 1.5e-3,
                re: 1.0,
                be: 2.0,
                volume_constraint: true,
                lift: crate::mesh::Lifting::Flat,
                // After the burst the flow stretches the ears and every step splits edges
                // there; with D = 10 the mesh then moves tangentially at |Y|/τ ≈ 430 (the
                // fluid at 15) and E_kin grows until the run stops at t = 0.052; with
                // D = 100 it reaches t = 0.072, D = 1000 0.068 (measured,
                // docs/results/adaptive.md). D = 100 stops the perturbed sphere at t = 55,
                // so it is the bunny's alone.
                adaptive_mesh_diffusivity: 100.0,
                // The scheme's H carries (K_D)'s drag, of order 1/D of the fast tangential
                // mesh motion at the ears: from t = 0.91 its E_H rose by 1.3–2.1e−6 per
                // attempt at any τ and τ stalled at 1e−6; with the surface's own E_H the
                // same state went on at the cap to T = 1.4, and from t = 0 the surface law
                // passes the burst without a rejection (measured, docs/results/adaptive.md).
                // The paper's (K) has no drag, and there the surface law stops the faceted
                // bunny:500 in step 2 at τ = 1e−5 (+1.6 % against a bound of 0.5 %), which the
                // scheme law passes: fixed-τ runs of the paper's (K) keep `scheme`.
                rate_form_energy_law: crate::run::config::EnergyLaw::Surface,
                // ½ min h_T(0), as the other scenes: merging every triangle below min h_T(0)
                // (session 14) held bunny:5k at 5,624 triangles at t = 0.2 instead of 6,476
                // and q_S ≤ 2.94, but the whole run then stalled at t = 0.378, three steps
                // after a merge event beside one of the slivers the burst leaves (q_T ≈ 37):
                // min √g fell 3×, and dE_total/dt > 0 at τ → 0 there. With ½ min h_T(0) the
                // same code passes t = 0.41 without a rejection (measured,
                // docs/results/adaptive.md, session 15).
                remesh_lo_fraction: crate::mesh::remesh::LO_FRACTION,
                // The step makes rigid motion that viscosity never damps: without the hold,
                // at the cap 6 h³ 58 % of E_kin at t = 0.19 was a rigid translation and
                // rotation, at 12 h³ 94 % at t = 0.33, and the sheared mesh then had 18 %
                // more triangles (7,670 against 6,494 with the hold). With it, 12 h³ runs
                // with E_kin decaying as at 6 h³ and E_H within 1.1 % of the 6 h³ run at
                // t = 0.2 (measured, docs/results/adaptive.md, session 17): the cap doubles.
                hold_momentum: true,
                held_momentum_cap_scale: 2.0,
                // The lagged mesh velocity Y^n/τ' puts kinetic energy into the flow where the
                // rate form relaxes the mesh faster than a step (the ears, after splits): the
                // adaptive run stalled at a cap of 15 h³ (t = 0.081). With the step's own
                // mesh velocity 15, 18 and 21 h³ pass t = 0.15 and 24 h³ stalls at t = 0.094;
                // the cap 18 h³ (×1.5) keeps 25 % from it. The exact volume holds ΔV to
                // round-off there, where the linearized λ passed 1e−4 above 16 h³ (measured,
                // docs/results/adaptive.md, sessions 18–21).
                adaptive_mesh_velocity: crate::scheme::step::MeshVelocity::Implicit,
                adaptive_exact_volume: true,
                implicit_mesh_velocity_cap_scale: 1.5,
            },
            Scene::Custom => SceneDefaults {
                mesh: "",
                order: 2,
                tau: 1e-3,
                t_end: 0.1,
                adaptive: false,
                fixed_t_end: 0.1,
                re: 1.0,
                be: 2.0,
                volume_constraint: true,
                lift: crate::mesh::Lifting::Flat,
                adaptive_mesh_diffusivity: crate::run::config::ADAPTIVE_MESH_DIFFUSIVITY,
                rate_form_energy_law: crate::run::config::EnergyLaw::Scheme,
                remesh_lo_fraction: crate::mesh::remesh::LO_FRACTION,
                // A closed surface from rest, as the bunny: its momenta are zero and stay so.
                hold_momentum: true,
                held_momentum_cap_scale: 1.0,
                adaptive_mesh_velocity: crate::scheme::step::MeshVelocity::Lagged,
                adaptive_exact_volume: false,
                implicit_mesh_velocity_cap_scale: 1.0,
            },
        }
    }

    /// Initial velocity at a point.
    pub fn initial_velocity(&self, x: Vec3) -> Vec3 {
        match self {
            Scene::Killing => [x[1], -x[0], 0.0],
            _ => [0.0; 3],
        }
    }
}
