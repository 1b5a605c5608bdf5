//! The `fds-gpu` command line: parse and dispatch (the commands live in `cli`).

mod cli;

use anyhow::{bail, Result};
use clap::Parser;
use cli::args::{Cli, Command};
use cli::{report, run, study};
use fds_gpu::run::Run;
use std::path::PathBuf;

fn main() {
    let runtime_dir = quiet_headless_vulkan();
    let result = real_main();
    if let Some(d) = runtime_dir {
        let _ = std::fs::remove_dir_all(d);
    }
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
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

fn real_main() -> Result<()> {
    let cli = Cli::parse();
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
        Some(Command::Study { what }) => study::study_cmd(what),
        Some(Command::Plot { dir }) => {
            for p in fds_gpu::io::plot::plot_run_dir(&dir)? {
                println!("{}", p.display());
            }
            Ok(())
        }
    }
}
