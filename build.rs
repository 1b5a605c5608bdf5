//! Compiles the MUMPS shim (csrc/mumps_shim.c) when the `mumps` feature is on and the
//! sequential MUMPS headers and libraries are installed (Debian: libmumps-seq-dev). Without
//! them the crate still builds, with faer's LU only, and says so: a laptop without MUMPS
//! gets a slower but working solver instead of a link error.
//!
//! With the `mpi` feature the shim is compiled against the MPI MUMPS instead (Debian:
//! libmumps-dev with OpenMPI's libopenmpi-dev); there a missing library is an error, since
//! the build was asked for MPI by name.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=csrc/mumps_shim.c");
    println!("cargo:rerun-if-env-changed=MUMPS_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=MUMPS_LIB_DIR");
    println!("cargo::rustc-check-cfg=cfg(fds_mumps)");
    println!("cargo::rustc-check-cfg=cfg(fds_mpi)");
    println!("cargo:rerun-if-env-changed=MPI_INCLUDE_DIRS");
    println!("cargo:rerun-if-env-changed=MPI_LIB_DIRS");
    if std::env::var_os("CARGO_FEATURE_MPI").is_some() {
        if let Err(e) = build_mpi() {
            // The user asked for MPI by name: a build without it would be a silent stand-in.
            panic!("the `mpi` feature: {e}");
        }
        return;
    }
    if std::env::var_os("CARGO_FEATURE_MUMPS").is_none() {
        return;
    }
    let include = std::env::var_os("MUMPS_INCLUDE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/include"));
    let lib_dirs = default_lib_dirs();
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

fn default_lib_dirs() -> Vec<PathBuf> {
    match std::env::var_os("MUMPS_LIB_DIR") {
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
    }
}

/// Asks the MPI compiler wrapper (`mpicc --showme:incdirs` / `--showme:libdirs`, OpenMPI's
/// interface) unless MPI_INCLUDE_DIRS / MPI_LIB_DIRS (space separated) are given.
fn mpi_dirs(var: &str, showme: &str) -> Result<Vec<PathBuf>, String> {
    let text = match std::env::var(var) {
        Ok(v) => v,
        Err(_) => {
            let out = std::process::Command::new("mpicc")
                .arg(format!("--showme:{showme}"))
                .output()
                .map_err(|e| {
                    format!(
                        "cannot run mpicc ({e}); install OpenMPI (apt-get install openmpi-bin \
                         libopenmpi-dev) or set {var}"
                    )
                })?;
            if !out.status.success() {
                return Err(format!("mpicc --showme:{showme} failed; set {var}"));
            }
            String::from_utf8_lossy(&out.stdout).into_owned()
        }
    };
    Ok(text.split_whitespace().map(PathBuf::from).collect())
}

fn build_mpi() -> Result<(), String> {
    let include = std::env::var_os("MUMPS_INCLUDE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/include"));
    let header = include.join("dmumps_c.h");
    if !header.exists() {
        return Err(format!(
            "{} missing: apt-get install libmumps-dev (or set MUMPS_INCLUDE_DIR)",
            header.display()
        ));
    }
    println!("cargo:rerun-if-changed={}", header.display());
    let lib_dir = default_lib_dirs()
        .into_iter()
        .find(|d| d.join("libdmumps.so").exists() || d.join("libdmumps.a").exists())
        .ok_or("the MPI MUMPS library (libdmumps.so) not found: apt-get install libmumps-dev (or set MUMPS_LIB_DIR)")?;
    let mpi_inc = mpi_dirs("MPI_INCLUDE_DIRS", "incdirs")?;
    let mpi_lib = mpi_dirs("MPI_LIB_DIRS", "libdirs")?;
    let mut b = cc::Build::new();
    b.file("csrc/mumps_shim.c")
        .include(&include)
        .define("FDS_MPI", None)
        .opt_level(2);
    for d in &mpi_inc {
        b.include(d);
    }
    b.try_compile("fds_mumps_shim")
        .map_err(|e| format!("compiling csrc/mumps_shim.c against MPI: {e}"))?;
    println!("cargo:rustc-link-search=native={}", lib_dir.display());
    for d in &mpi_lib {
        println!("cargo:rustc-link-search=native={}", d.display());
    }
    for lib in ["dmumps", "mumps_common", "pord", "mpi"] {
        println!("cargo:rustc-link-lib={lib}");
    }
    println!("cargo:rustc-cfg=fds_mumps");
    println!("cargo:rustc-cfg=fds_mpi");
    Ok(())
}
