//! Fuzz target: arbitrary bytes read as PLY by `read_mesh_bytes`, then `validate`d
//! when they parse. Neither may panic (a panic aborts the process: a libFuzzer crash).
//! Every error is also formatted, since its message is what a user sees, and must name the
//! input, as `MeshError` documents.
#![no_main]

use fds_gpu::mesh::io::{read_mesh_bytes, MeshFormat};
use fds_gpu::mesh::validate::validate;
use libfuzzer_sys::fuzz_target;

const NAME: &str = "fuzz-input.ply";

fuzz_target!(|data: &[u8]| {
    let result = read_mesh_bytes(data, MeshFormat::Ply, NAME)
        .and_then(|mut mesh| validate(&mut mesh, NAME).map(|_| ()));
    if let Err(e) = result {
        let message = e.to_string();
        assert!(
            message.contains(NAME),
            "error message does not name the input: {message}"
        );
    }
});
