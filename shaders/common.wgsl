// Shared declarations of the fds-gpu compute kernels.
//
// The host (src/gpu/shaders.rs) compiles every kernel as
//     prelude ++ common.wgsl ++ <kernel>.wgsl
// where the generated prelude fixes the precision and the element order and declares every
// layout constant, generated from the Rust definitions (one source of truth):
//     alias REAL = f64;            // or f32: the one switch between the two instantiations
//     const REAL_MAX: REAL = ...;  // largest finite REAL (degenerate-element test)
//     const NL, NP, NQ: u32        // P_k nodes, P_{k-1} pressure nodes, quadrature points
//     GEOMETRY_WORKGROUP_SIZE, ELEMENT_WORKGROUP_SIZE   (fds_gpu::gpu::layout)
//     TAB_*  offsets of the reference tables            (fds_gpu::gpu::layout)
//     GEO_*  offsets within a geometry record           (fds_gpu::gpu::layout::geo)
//     FIELDS, FIELD_U/H/Y, PAIR_ENTRIES, PRESSURE_ENTRIES and one PAIR_* / PRESSURE_*
//            constant per local entry                   (fds_gpu::assembly::layout)
//     PAIR_BASE, LOCAL_ENTRIES, LOCAL_DOFS, ITEMS_PER_ELEMENT   (per-element output sizes)
// Float literals in the kernels are abstract (`0.5`, no suffix) and take the type REAL
// from their context; every `var` is declared with an explicit REAL type.
//
// All buffers are flat `array<REAL>` / `array<u32>` (no vec3 members, whose 16/32-byte
// alignment would differ between f32 and f64).
//
// The geometry kernel runs one invocation per (element, quadrature point), the element
// kernel one workgroup per element.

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
    // BDF2 (method §11): α₀ (1 for the Euler step), α₂, the step ratio ω
    alpha0: REAL,
    alpha2: REAL,
    omega: REAL,
    // nonzero: assemble the convection term (G(u) v^n, φ)
    convection: u32,
    // nonzero: the BDF2 step's history terms (u*, Y^n in the loads)
    bdf2: u32,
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

fn dot3(a: vec3<REAL>, b: vec3<REAL>) -> REAL {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

fn cross3(a: vec3<REAL>, b: vec3<REAL>) -> vec3<REAL> {
    return vec3<REAL>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
