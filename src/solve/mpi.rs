//! MPI for the distributed MUMPS solve (cargo feature `mpi`): `mpirun -np N fds-gpu ...`.
//!
//! Rank 0 runs the program (reads the mesh, assembles, drives the time loop, writes every
//! file); ranks 1..N wait in [`serve`] and take part in each MUMPS analysis, factorization
//! and solve (the MUMPS host is rank 0 with PAR = 1, the matrix is given centrally on it:
//! ICNTL(18) = 0). The protocol lives in `csrc/mumps_shim.c`: before each collective MUMPS
//! call rank 0 broadcasts one command, which the other ranks answer with the same call.
//!
//! Why the C shim, not the `mpi` crate (rsmpi): MUMPS needs the Fortran handle of the
//! communicator (MPI_Comm_c2f), a C macro world; the shim already compiles against the
//! installed MUMPS headers, and rsmpi would add a bindgen/libclang build dependency for the
//! four calls used here (init, broadcast, finalize, abort).

use super::SolveError;
use std::ffi::c_int;
use std::sync::OnceLock;

extern "C" {
    fn fds_mpi_init(rank: *mut c_int, size: *mut c_int) -> c_int;
    fn fds_mpi_serve() -> c_int;
    fn fds_mpi_finalize();
    fn fds_mpi_abort(code: c_int);
}

/// This process's place in MPI_COMM_WORLD.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct World {
    /// This rank (0 runs the program).
    pub rank: usize,
    /// Number of ranks.
    pub size: usize,
}

static WORLD: OnceLock<World> = OnceLock::new();

/// MPI_Init (once per process; later calls return the first answer).
pub fn init() -> Result<World, SolveError> {
    if let Some(w) = WORLD.get() {
        return Ok(*w);
    }
    let (mut rank, mut size) = (0, 0);
    // SAFETY: plain integer outputs; called once (guarded by WORLD).
    let rc = unsafe { fds_mpi_init(&mut rank, &mut size) };
    if rc != 0 {
        return Err(SolveError::Backend {
            backend: "MPI",
            message: if rc == -1 {
                "the MPI library does not offer MPI_THREAD_SERIALIZED".into()
            } else {
                format!("MPI_Init_thread failed (error code {rc})")
            },
        });
    }
    let w = World {
        rank: rank.max(0) as usize,
        size: size.max(1) as usize,
    };
    Ok(*WORLD.get_or_init(|| w))
}

/// The world, once [`init`] has run.
pub fn world() -> Option<World> {
    WORLD.get().copied()
}

/// Ranks other than 0: take part in rank 0's MUMPS calls until it finalizes; then
/// MPI_Finalize. Returns the exit status (0).
pub fn serve() -> i32 {
    // SAFETY: MPI is initialized (callers come from `init`); the loop only makes the
    // collective calls rank 0 announces.
    unsafe { fds_mpi_serve() }
}

/// Rank 0 at the end of the program, whatever its outcome: the other ranks leave
/// [`serve`], and every rank finalizes. Idempotent.
pub fn finalize() {
    if WORLD.get().is_some() {
        // SAFETY: the shim finalizes once (it clears its own flag).
        unsafe { fds_mpi_finalize() };
    }
}

/// Ends every rank at once (a panic on rank 0: the others would wait forever).
pub fn abort(code: i32) -> ! {
    // SAFETY: MPI_Abort does not return.
    unsafe { fds_mpi_abort(code) };
    std::process::exit(code)
}
