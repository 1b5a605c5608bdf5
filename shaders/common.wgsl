// Shared declarations of the fds-gpu compute kernels.
//
// The host (src/gpu/shaders.rs) compiles every kernel as
//     prelude ++ common.wgsl ++ <kernel>.wgsl
// where the generated prelude fixes the precision and the element order:
//     alias REAL = f64;            // or f32: the one switch between the two instantiations
//     const REAL_MAX: REAL = ...;  // largest finite REAL (degenerate-element test)
//     const NL: u32 = ...;         // P_k nodes per element
//     const NP: u32 = ...;         // P_{k-1} pressure nodes per element
//     const NQ: u32 = ...;         // quadrature points per element
// Float literals in the kernels are abstract (`0.5`, no suffix) and take the type REAL
// from their context; every `var` is declared with an explicit REAL type.
//
// All buffers are flat `array<REAL>` / `array<u32>` (no vec3 members, whose 16/32-byte
// alignment would differ between f32 and f64). The offsets below are mirrored on the host
// in src/gpu/layout.rs; a test compares the two.

// Workgroup sizes (invocations per workgroup) of the two kernels. The geometry kernel
// runs one invocation per (element, quadrature point), the element kernel one workgroup
// per element.
const GEOMETRY_WORKGROUP_SIZE: u32 = 64u;
const ELEMENT_WORKGROUP_SIZE: u32 = 64u;

// Mirrors `fds_gpu::gpu::layout::StepParamsF64` / `StepParamsF32`.
struct StepParams {
    // τ
    tau: REAL,
    // τ/Re (= (2τ/Re)·½, the factor of the symmetric-gradient form)
    visc: REAL,
    // τ/Be
    bend: REAL,
    // 1/D of the rate form of BGN (0: the paper's (K))
    mesh_drag: REAL,
    // nonzero: assemble the convection term (G(u) v^n, φ)
    convection: u32,
}

// Mirrors `fds_gpu::gpu::layout::ChunkInfo`: the elements one dispatch covers.
struct Chunk {
    // global index of the chunk's first element
    element_base: u32,
    // elements in this chunk
    n_elements: u32,
    _pad0: u32,
    _pad1: u32,
}

// Reference tables (uploaded once, built on the host from LagrangeBasis/QuadratureRule):
//   weights[q], values[q][j], grads[q][j][a], hessians[q][j][11,12,22], pressure[q][c].
const TAB_WEIGHTS: u32 = 0u;
const TAB_VALUES: u32 = TAB_WEIGHTS + NQ;
const TAB_GRADS: u32 = TAB_VALUES + NQ * NL;
const TAB_HESSIANS: u32 = TAB_GRADS + 2u * NQ * NL;
const TAB_PRESSURE: u32 = TAB_HESSIANS + 3u * NQ * NL;
const TAB_LEN: u32 = TAB_PRESSURE + NQ * NP;

// Geometry record of one quadrature point (SPEC §3), GEO_STRIDE REALs, at
// (local element · NQ + q) · GEO_STRIDE in the geometry buffer.
const GEO_X: u32 = 0u;          // X(ξ) (3)
const GEO_T1: u32 = 3u;         // t₁ = ∂X/∂ξ₁ (3)
const GEO_T2: u32 = 6u;         // t₂ = ∂X/∂ξ₂ (3)
const GEO_METRIC: u32 = 9u;     // g₁₁, g₁₂, g₂₂ (3)
const GEO_SQRT_G: u32 = 12u;    // √g; 0 marks a degenerate point
const GEO_DA: u32 = 13u;        // quadrature weight · √g
const GEO_NORMAL: u32 = 14u;    // ν (3)
const GEO_P: u32 = 17u;         // P = I − ν⊗ν, row major (9)
const GEO_B: u32 = 26u;         // shape operator B, row major (9)
const GEO_BETA: u32 = 35u;      // β = |B|² − ½ (tr B)²
const GEO_U: u32 = 36u;         // u^n at the point (3)
const GEO_V: u32 = 39u;         // v^n at the point (3)
const GEO_GRADS: u32 = 42u;     // ∇_S φ_j, j = 0..NL (3 NL)
const GEO_BGRADS: u32 = GEO_GRADS + 3u * NL; // B ∇_S φ_j (3 NL)
const GEO_GRAD_V: u32 = GEO_BGRADS + 3u * NL; // ∇_S φ_j · v^n (NL)
const GEO_STRIDE: u32 = GEO_GRAD_V + NL;

// Element output layout: the CPU twin's (src/assembly/step.rs, StepLayout).
const FIELDS: u32 = 7u;
const PAIR_ENTRIES: u32 = 24u;
const PRESSURE_ENTRIES: u32 = 6u;
const PAIR_BASE: u32 = NL * NL * PAIR_ENTRIES;          // first pressure-pair entry
const LOCAL_ENTRIES: u32 = PAIR_BASE + NL * NP * PRESSURE_ENTRIES;
const LOCAL_DOFS: u32 = FIELDS * NL + NP;
// Work items of the element kernel per element: node pairs, (velocity, pressure) pairs,
// one load item per velocity node.
const ITEMS_PER_ELEMENT: u32 = NL * NL + NL * NP + NL;

fn dot3(a: vec3<REAL>, b: vec3<REAL>) -> REAL {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

fn cross3(a: vec3<REAL>, b: vec3<REAL>) -> vec3<REAL> {
    return vec3<REAL>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
