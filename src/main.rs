//! The `fds-gpu` command line: parse and dispatch (the commands live in `cli`).

mod cli;

use anyhow::{bail, Result};
use clap::Parser;
use cli::args::{Cli, Command};
use cli::{report, run, study};
use fds_gpu::run::Run;
use std::path::PathBuf;

pub fn main() {
    // Before anything large is allocated (the MPI ranks' MUMPS workspaces included).
    fds_gpu::solve::retain_freed_memory();
    #[cfg(fds_mpi)]
    mpi_start();
    let runtime_dir = quiet_headless_vulkan();
    // Parse without letting clap exit the process: under MPI rank 0 must finalize first.
    let code = match Cli::try_parse() {
        Err(e) => {
            let _ = e.print();
            e.exit_code()
        }
        Ok(cli) => match real_main(cli) {
            Ok(()) => 0,
            // The status line ("interrupted at step …; resume with …"), as before.
            Err(e) if e.downcast_ref::<run::Interrupted>().is_some() => {
                eprintln!("{e}");
                130
            }
            Err(e) => {
                eprintln!("error: {e:#}");
                1
            }
        },
    };
    if let Some(d) = runtime_dir {
        let _ = std::fs::remove_dir_all(d);
    }
    // Rank 0, success or error: the other ranks leave their loop and all finalize, so
    // mpirun reports this rank's exit status and one message.
    #[cfg(fds_mpi)]
    fds_gpu::solve::mpi::finalize();
    std::process::exit(code);
}

/// MPI builds: ranks other than 0 serve rank 0's MUMPS calls and never run the program
/// (they print nothing and write nothing); a panic on rank 0 aborts every rank.
#[cfg(fds_mpi)]
fn mpi_start() {
    let world = match fds_gpu::solve::mpi::init() {
        Ok(w) => w,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    if world.rank != 0 {
        std::process::exit(fds_gpu::solve::mpi::serve());
    }
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        report(info);
        fds_gpu::solve::mpi::abort(101);
    }));
}

/// Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid" on headless machines
/// where the variable is unset, which reads like an error of ours while the adapter is only
/// being probed. Give them a private runtime directory (0700) for this process.
fn quiet_headless_vulkan() -> Option<PathBuf> {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return None;
    }
    let dir = std::env::temp_dir().join(format!("fds-gpu-runtime-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_ok() {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
        return Some(dir);
    }
    None
}

fn real_main(cli: Cli) -> Result<()> {
    match cli.command {
        None => {
            if cli.run.options.scenario.is_none()
                && cli.run.config.is_none()
                && cli.run.options.mesh.is_none()
            {
                bail!("nothing to do: give --scenario killing|perturbed-sphere|bunny (or a subcommand; see --help)");
            }
            run::run_cmd(&cli.run)
        }
        Some(Command::Run(a)) => run::run_cmd(&a),
        Some(Command::Resume { dir, t_end, quiet }) => {
            let mut run = Run::resume(&dir, t_end, run::interrupt_flag()?)?;
            run.config.quiet = quiet;
            run::execute(run)
        }
        Some(Command::MeshInfo { mesh, order, json }) => report::mesh_info(&mesh, order, json),
        Some(Command::Verify {
            what,
            order,
            levels,
            json,
        }) => report::verify_cmd(what, order, &levels, json),
        Some(Command::Study { what }) => study::study_cmd(*what),
        Some(Command::Plot { dir }) => {
            for p in fds_gpu::io::plot::plot_run_dir(&dir)? {
                println!("{}", p.display());
            }
            Ok(())
        }
    }
}
