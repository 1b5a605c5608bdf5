//! `fds-gpu` under a second name for the `mpi` feature: `cargo build --release --features
//! mpi --bin fds-gpu-mpi` puts the MPI program beside the sequential `fds-gpu` in one target
//! directory (sharing the compiled dependencies), which is how CI tests both. The program
//! is the same file.

#[path = "../main.rs"]
mod app;

fn main() {
    app::main()
}
