//! Compiles the MUMPS shim (csrc/mumps_shim.c) when the `mumps` feature is on and the
//! sequential MUMPS headers and libraries are installed (Debian: libmumps-seq-dev). Without
//! them the crate still builds, with faer's LU only, and says so: a laptop without MUMPS
//! gets a slower but working solver instead of a link error.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=csrc/mumps_shim.c");
    println!("cargo:rerun-if-env-changed=MUMPS_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=MUMPS_LIB_DIR");
    println!("cargo::rustc-check-cfg=cfg(fds_mumps)");
    if std::env::var_os("CARGO_FEATURE_MUMPS").is_none() {
        return;
    }
    let include = std::env::var_os("MUMPS_INCLUDE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/include"));
    let lib_dirs: Vec<PathBuf> = match std::env::var_os("MUMPS_LIB_DIR") {
        Some(d) => vec![PathBuf::from(d)],
        None => [
            "/usr/lib/x86_64-linux-gnu",
            "/usr/lib/aarch64-linux-gnu",
            "/usr/lib64",
            "/usr/lib",
        ]
        .iter()
        .map(PathBuf::from)
        .collect(),
    };
    let header = include.join("dmumps_c.h");
    // Look again when an installed MUMPS changes or goes. (A missing file would make cargo
    // rerun this script, and rebuild the crate, on every build: after installing MUMPS later,
    // `touch build.rs`.)
    if header.exists() {
        println!("cargo:rerun-if-changed={}", header.display());
    }
    // The sequential build ships a dummy MPI header in a subdirectory.
    let mpi_seq = include.join("mumps_seq");
    let lib_dir = lib_dirs
        .iter()
        .find(|d| d.join("libdmumps_seq.so").exists() || d.join("libdmumps_seq.a").exists());
    let (Some(lib_dir), true, true) = (lib_dir, header.exists(), mpi_seq.join("mpi.h").exists())
    else {
        println!(
            "cargo:warning=MUMPS not found ({} or lib dmumps_seq missing): building without the \
             mumps solver; install libmumps-seq-dev (or set MUMPS_INCLUDE_DIR/MUMPS_LIB_DIR) for the fast solve",
            header.display()
        );
        return;
    };
    cc::Build::new()
        .file("csrc/mumps_shim.c")
        .include(&include)
        .include(&mpi_seq)
        .opt_level(2)
        .compile("fds_mumps_shim");
    println!("cargo:rustc-link-search=native={}", lib_dir.display());
    for lib in ["dmumps_seq", "mumps_common_seq", "pord_seq", "mpiseq_seq"] {
        println!("cargo:rustc-link-lib={lib}");
    }
    println!("cargo:rustc-cfg=fds_mumps");
}
