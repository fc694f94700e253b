//! `dreamr sumo locate|install`: find SUMO or install the pinned wheel project-locally.
use anyhow::Context as _;
use clap::{Args, Subcommand};
use dreamr_networks::sumo::{self, LocateOptions};

/// SUMO subcommands.
#[derive(Debug, Subcommand)]
pub enum SumoCommand {
    /// Print where SUMO is (SUMO_HOME, then PATH, then the project-local install) and its version.
    Locate(VersionArgs),
    /// Install SUMO 1.28.0 (PyPI wheel eclipse-sumo, plus traci and libsumo) into the project cache,
    /// unless a SUMO is found already. Does nothing on a second run.
    Install(InstallArgs),
}

/// The version override shared by every command that needs SUMO.
#[derive(Debug, Clone, Args)]
pub struct VersionArgs {
    /// Accept a SUMO other than 1.28.x (untested; also DREAMR_ALLOW_ANY_SUMO=1).
    #[arg(long)]
    pub allow_any_sumo_version: bool,
}

impl VersionArgs {
    /// The locate options these flags select.
    pub fn options(&self) -> LocateOptions {
        LocateOptions {
            allow_any_version: self.allow_any_sumo_version,
        }
    }
}

/// Arguments of `dreamr sumo install`.
#[derive(Debug, Args)]
pub struct InstallArgs {
    #[command(flatten)]
    version: VersionArgs,
    /// Install the project-local copy even when another SUMO is found.
    #[arg(long)]
    local: bool,
}

/// Runs a sumo subcommand.
pub fn run(cmd: SumoCommand) -> anyhow::Result<()> {
    match cmd {
        SumoCommand::Locate(v) => {
            let s = sumo::locate(&v.options())?;
            print_found(&s);
        }
        SumoCommand::Install(a) => {
            if !a.local {
                match sumo::locate(&a.version.options()) {
                    Ok(s) => {
                        eprintln!(
                            "SUMO {} found via {}; nothing to install",
                            s.version, s.source
                        );
                        print_found(&s);
                        return Ok(());
                    }
                    Err(sumo::SumoError::NotFound { .. }) => {}
                    Err(e) => return Err(e.into()),
                }
            }
            let s = sumo::install(&mut std::io::stderr()).context("installing SUMO")?;
            print_found(&s);
        }
    }
    Ok(())
}

fn print_found(s: &sumo::Sumo) {
    println!("version   {}", s.version);
    println!("found via {}", s.source);
    println!("SUMO_HOME {}", s.home.display());
    println!("sumo      {}", s.binary("sumo").display());
    println!("python    {}", s.python().display());
}
