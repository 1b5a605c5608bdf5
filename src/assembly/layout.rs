//! The one table of the time step's local element entries (method §5), shared by the CPU
//! kernel (`assembly::step`), the WGSL kernel (`shaders/element_step.wgsl`) and the scatter
//! map (`StepLayout::entry`).
//!
//! Unknowns are interleaved by P_k node: (u₀, u₁, u₂, H, Y₀, Y₁, Y₂) at 7g … 7g+6, then one
//! pressure unknown per P_{k−1} node. Interleaving keeps every node's unknowns adjacent, so
//! the column ordering of the LU sees the node graph (the surface mesh) directly.
//!
//! Per node pair (a = test, b = trial) the kernel writes only the blocks the equations
//! couple: u–u and u–H of (M), H–u and H–Y of (N), Y–H and Y–Y (diagonal) of (K): the 24
//! entries of [`PAIR_TABLE`], in its order. Per (velocity node a, pressure node c) it writes
//! the 6 entries of [`PRESSURE_TABLE`]: (u_i a, p c) of (M) and (p c, u_i a) of (D).
//!
//! With the step's own mesh velocity in the convection (`--mesh-velocity implicit`, method
//! §10) each node pair also has the 9 entries of [`MESH_VELOCITY_TABLE`], (u_i a, Y_j b) of
//! (M), after all pair and pressure entries; without it they are not in the pattern at all.
//!
//! The order lives in these tables only. The CPU kernel addresses entries through the
//! offset arrays computed from them at compile time ([`pair`], [`pressure`]); the WGSL
//! kernels through constants generated from them ([`wgsl_constants`], prepended to every
//! kernel by `gpu::shaders::compose`). A new term is placed by adding a table entry.

/// Unknowns per P_k node.
pub const FIELDS: usize = 7;

/// Field offsets within a node's unknowns.
pub mod field {
    /// Velocity component i is at `U + i`.
    pub const U: usize = 0;
    /// Mean curvature.
    pub const H: usize = 3;
    /// Mesh update component i is at `Y + i`.
    pub const Y: usize = 4;
}

/// One local entry of a node pair: which equation row and which unknown column it couples
/// (components i, j ∈ 0..3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PairEntry {
    /// (M) row u_i, column u_j.
    Uu(usize, usize),
    /// (M) row u_i, column H (bending).
    Uh(usize),
    /// (N) row H, column u_j.
    Hu(usize),
    /// (N) row H, column Y_j.
    Hy(usize),
    /// (K) row Y_i, column H.
    Yh(usize),
    /// (K) row Y_i, column Y_i.
    Yy(usize),
    /// (M) row u_i, column Y_j: the step's mesh velocity Y/τ in the convection
    /// (`--mesh-velocity implicit` only, [`MESH_VELOCITY_TABLE`]).
    Uy(usize, usize),
}

use PairEntry::{Hu, Hy, Uh, Uu, Uy, Yh, Yy};

/// The local entries of one node pair, in the order the kernels write them.
pub const PAIR_TABLE: [PairEntry; 24] = [
    Uu(0, 0),
    Uu(0, 1),
    Uu(0, 2),
    Uh(0),
    Uu(1, 0),
    Uu(1, 1),
    Uu(1, 2),
    Uh(1),
    Uu(2, 0),
    Uu(2, 1),
    Uu(2, 2),
    Uh(2),
    Hu(0),
    Hu(1),
    Hu(2),
    Hy(0),
    Hy(1),
    Hy(2),
    Yh(0),
    Yy(0),
    Yh(1),
    Yy(1),
    Yh(2),
    Yy(2),
];

/// Local entries per node pair.
pub const PAIR_ENTRIES: usize = PAIR_TABLE.len();

/// The local entries of one node pair that only `--mesh-velocity implicit` adds: −(φ_a φ_b
/// ∂_j u^n_i), the linearization −((Y^{n+1}/τ)·∇_S) u^n of the mesh velocity's part of the
/// convection (method §10). Row-major in (i, j).
pub const MESH_VELOCITY_TABLE: [PairEntry; 9] = [
    Uy(0, 0),
    Uy(0, 1),
    Uy(0, 2),
    Uy(1, 0),
    Uy(1, 1),
    Uy(1, 2),
    Uy(2, 0),
    Uy(2, 1),
    Uy(2, 2),
];

/// Local entries per node pair of [`MESH_VELOCITY_TABLE`].
pub const MESH_VELOCITY_ENTRIES: usize = MESH_VELOCITY_TABLE.len();

/// One local entry of a (velocity node, pressure node) pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PressureEntry {
    /// (M) row u_i, column p: −τ(p, div_P φ).
    Up(usize),
    /// (D) row p, column u_i: (div_P u, q).
    Pu(usize),
}

/// The local entries of one (velocity node, pressure node) pair, in output order.
pub const PRESSURE_TABLE: [PressureEntry; 6] = [
    PressureEntry::Up(0),
    PressureEntry::Up(1),
    PressureEntry::Up(2),
    PressureEntry::Pu(0),
    PressureEntry::Pu(1),
    PressureEntry::Pu(2),
];

/// Local entries per (velocity node, pressure node) pair.
pub const PRESSURE_ENTRIES: usize = PRESSURE_TABLE.len();

impl PairEntry {
    /// (row field, column field) within the node's unknowns.
    pub const fn fields(self) -> (usize, usize) {
        match self {
            Uu(i, j) => (field::U + i, field::U + j),
            Uh(i) => (field::U + i, field::H),
            Hu(j) => (field::H, field::U + j),
            Hy(j) => (field::H, field::Y + j),
            Yh(i) => (field::Y + i, field::H),
            Yy(i) => (field::Y + i, field::Y + i),
            Uy(i, j) => (field::U + i, field::Y + j),
        }
    }

    /// Name of the generated WGSL constant (`PAIR_UU_0_1`, `PAIR_UH_2`, …).
    pub fn wgsl_name(self) -> String {
        match self {
            Uu(i, j) => format!("PAIR_UU_{i}_{j}"),
            Uh(i) => format!("PAIR_UH_{i}"),
            Hu(j) => format!("PAIR_HU_{j}"),
            Hy(j) => format!("PAIR_HY_{j}"),
            Yh(i) => format!("PAIR_YH_{i}"),
            Yy(i) => format!("PAIR_YY_{i}"),
            Uy(i, j) => format!("MESH_VELOCITY_UY_{i}_{j}"),
        }
    }

    /// Whether two entries are the same (usable in `const fn`).
    const fn same(self, other: PairEntry) -> bool {
        matches!(
            (self, other),
            (Uu(a, b), Uu(c, d)) if a == c && b == d
        ) || matches!((self, other), (Uh(a), Uh(c)) if a == c)
            || matches!((self, other), (Hu(a), Hu(c)) if a == c)
            || matches!((self, other), (Hy(a), Hy(c)) if a == c)
            || matches!((self, other), (Yh(a), Yh(c)) if a == c)
            || matches!((self, other), (Yy(a), Yy(c)) if a == c)
            || matches!((self, other), (Uy(a, b), Uy(c, d)) if a == c && b == d)
    }
}

impl PressureEntry {
    /// Name of the generated WGSL constant (`PRESSURE_UP_0`, `PRESSURE_PU_2`, …).
    pub fn wgsl_name(self) -> String {
        match self {
            PressureEntry::Up(i) => format!("PRESSURE_UP_{i}"),
            PressureEntry::Pu(i) => format!("PRESSURE_PU_{i}"),
        }
    }
}

/// Offset of `entry` in [`PAIR_TABLE`] (compile-time lookup; a missing entry fails the build).
pub const fn pair_offset(entry: PairEntry) -> usize {
    let mut l = 0;
    while l < PAIR_ENTRIES {
        if PAIR_TABLE[l].same(entry) {
            return l;
        }
        l += 1;
    }
    panic!("entry missing from PAIR_TABLE")
}

/// Offset of `entry` in [`PRESSURE_TABLE`].
pub const fn pressure_offset(entry: PressureEntry) -> usize {
    let mut l = 0;
    while l < PRESSURE_ENTRIES {
        let hit = match (PRESSURE_TABLE[l], entry) {
            (PressureEntry::Up(a), PressureEntry::Up(b)) => a == b,
            (PressureEntry::Pu(a), PressureEntry::Pu(b)) => a == b,
            _ => false,
        };
        if hit {
            return l;
        }
        l += 1;
    }
    panic!("entry missing from PRESSURE_TABLE")
}

/// Offsets of the pair entries by block, for the CPU kernel's hot loop (evaluated at
/// compile time from [`PAIR_TABLE`]).
pub mod pair {
    use super::{pair_offset, PairEntry::*};

    /// `UU[i][j]`: (M) row u_i, column u_j.
    pub const UU: [[usize; 3]; 3] = [
        [
            pair_offset(Uu(0, 0)),
            pair_offset(Uu(0, 1)),
            pair_offset(Uu(0, 2)),
        ],
        [
            pair_offset(Uu(1, 0)),
            pair_offset(Uu(1, 1)),
            pair_offset(Uu(1, 2)),
        ],
        [
            pair_offset(Uu(2, 0)),
            pair_offset(Uu(2, 1)),
            pair_offset(Uu(2, 2)),
        ],
    ];
    /// `UH[i]`: (M) row u_i, column H.
    pub const UH: [usize; 3] = [pair_offset(Uh(0)), pair_offset(Uh(1)), pair_offset(Uh(2))];
    /// `HU[j]`: (N) row H, column u_j.
    pub const HU: [usize; 3] = [pair_offset(Hu(0)), pair_offset(Hu(1)), pair_offset(Hu(2))];
    /// `HY[j]`: (N) row H, column Y_j.
    pub const HY: [usize; 3] = [pair_offset(Hy(0)), pair_offset(Hy(1)), pair_offset(Hy(2))];
    /// `YH[i]`: (K) row Y_i, column H.
    pub const YH: [usize; 3] = [pair_offset(Yh(0)), pair_offset(Yh(1)), pair_offset(Yh(2))];
    /// `YY[i]`: (K) row Y_i, column Y_i.
    pub const YY: [usize; 3] = [pair_offset(Yy(0)), pair_offset(Yy(1)), pair_offset(Yy(2))];
}

/// Offsets of the pressure-pair entries.
pub mod pressure {
    use super::{pressure_offset, PressureEntry::*};

    /// `UP[i]`: (M) row u_i, column p.
    pub const UP: [usize; 3] = [
        pressure_offset(Up(0)),
        pressure_offset(Up(1)),
        pressure_offset(Up(2)),
    ];
    /// `PU[i]`: (D) row p, column u_i.
    pub const PU: [usize; 3] = [
        pressure_offset(Pu(0)),
        pressure_offset(Pu(1)),
        pressure_offset(Pu(2)),
    ];
}

/// WGSL declarations of the layout: `FIELDS`, `FIELD_U/H/Y`, `PAIR_ENTRIES`,
/// `PRESSURE_ENTRIES` and one constant per table entry, generated from the tables above so
/// that the kernels cannot disagree with the CPU twin and the scatter map.
pub fn wgsl_constants() -> String {
    let mut s = String::from("// generated by fds_gpu::assembly::layout::wgsl_constants\n");
    let mut c = |name: &str, v: usize| s.push_str(&format!("const {name}: u32 = {v}u;\n"));
    c("FIELDS", FIELDS);
    c("FIELD_U", field::U);
    c("FIELD_H", field::H);
    c("FIELD_Y", field::Y);
    c("PAIR_ENTRIES", PAIR_ENTRIES);
    c("PRESSURE_ENTRIES", PRESSURE_ENTRIES);
    c("MESH_VELOCITY_ENTRIES", MESH_VELOCITY_ENTRIES);
    for (l, e) in PAIR_TABLE.iter().enumerate() {
        c(&e.wgsl_name(), l);
    }
    for (l, e) in PRESSURE_TABLE.iter().enumerate() {
        c(&e.wgsl_name(), l);
    }
    for (l, e) in MESH_VELOCITY_TABLE.iter().enumerate() {
        c(&e.wgsl_name(), l);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_coupled_block_appears_once() {
        // The blocks the equations couple, each exactly once: 9 + 3 + 3 + 3 + 3 + 3 = 24.
        let mut seen = std::collections::HashSet::new();
        for e in PAIR_TABLE {
            assert!(seen.insert(e.fields()), "{e:?} twice");
        }
        assert_eq!(seen.len(), 24);
        for i in 0..3 {
            assert_eq!(PAIR_TABLE[pair::UH[i]], Uh(i));
            assert_eq!(PAIR_TABLE[pair::YY[i]], Yy(i));
            for j in 0..3 {
                assert_eq!(PAIR_TABLE[pair::UU[i][j]], Uu(i, j));
            }
        }
        assert_eq!(pressure::PU, [3, 4, 5]);
        // The mesh velocity's block couples rows no pair entry of the same columns has.
        for (l, e) in MESH_VELOCITY_TABLE.iter().enumerate() {
            assert_eq!(*e, Uy(l / 3, l % 3));
            assert!(seen.insert(e.fields()), "{e:?} is also a pair entry");
        }
    }
}
