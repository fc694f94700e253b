//! `dreamr networks list|build`: the built-in network recipes and building them into the cache.
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use clap::{Args, Subcommand};
use dreamr_networks::{BuildOptions, BuiltNetwork, Download, Progress, Recipe};
use indicatif::{ProgressBar, ProgressStyle};

use crate::cmd::sumo::VersionArgs;

/// Network subcommands.
#[derive(Debug, Subcommand)]
pub enum NetworksCommand {
    /// List the built-in networks.
    List,
    /// Build a network (net, seeded demand, .sumocfg) into the cache; a no-op when up to date.
    Build(BuildArgs),
}

/// Arguments of `dreamr networks build`.
#[derive(Debug, Args)]
pub struct BuildArgs {
    /// A built-in network (see `dreamr networks list`) or the path of a recipe .toml.
    network: String,
    /// Directory of the OSM data files [env: DREAMR_OSM_DIR; default: ../shared/data/osm].
    #[arg(long, value_name = "DIR")]
    data_dir: Option<PathBuf>,
    /// Rebuild even when the recipe, SUMO and the data are unchanged.
    #[arg(long)]
    force: bool,
    /// Download the recipe's bounding box from OpenStreetMap (Overpass, via osmGet.py).
    #[arg(long)]
    download: bool,
    /// Overpass interpreter URL for --download [default: osmGet.py's servers].
    #[arg(long, value_name = "URL", requires = "download")]
    overpass_url: Option<String>,
    #[command(flatten)]
    version: VersionArgs,
}

/// Runs a networks subcommand.
pub fn run(cmd: NetworksCommand) -> anyhow::Result<()> {
    match cmd {
        NetworksCommand::List => {
            list();
            Ok(())
        }
        NetworksCommand::Build(args) => build(args),
    }
}

fn list() {
    for name in dreamr_networks::list() {
        match Recipe::builtin(name) {
            Ok(r) => {
                let default = if name == dreamr_networks::DEFAULT_NETWORK {
                    " (default)"
                } else {
                    ""
                };
                println!("{name:<10} {}{default}", r.description);
            }
            Err(e) => println!("{name:<10} (broken recipe: {e})"),
        }
    }
}

fn build(args: BuildArgs) -> anyhow::Result<()> {
    let recipe = Recipe::load(&args.network)?;
    let opts = BuildOptions {
        data_dir: args.data_dir,
        cache_dir: None,
        force: args.force,
        download: args.download.then_some(Download {
            overpass_url: args.overpass_url,
        }),
    };
    // A missing data file is reported before SUMO is looked for (or installed, which takes minutes).
    dreamr_networks::check_inputs(&recipe, &opts)?;
    let sumo = dreamr_networks::sumo::locate_or_install(&args.version.options())
        .context("finding SUMO for the network build")?;
    crate::interrupt::stage("building the network");
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{pos}/{len}] {msg} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(Duration::from_millis(120));
    let built = dreamr_networks::build(&sumo, &recipe, &opts, &mut |p| show(&bar, &recipe, p));
    bar.finish_and_clear();
    let built = built.with_context(|| format!("building network {}", recipe.name))?;
    report(&built);
    Ok(())
}

/// Renders build progress: a spinner on a terminal, plain step lines otherwise (CI logs).
fn show(bar: &ProgressBar, recipe: &Recipe, p: Progress) {
    let line = |text: String| {
        if bar.is_hidden() {
            eprintln!("{text}");
        } else {
            bar.println(text);
        }
    };
    match p {
        Progress::UpToDate => line(format!("{}: up to date", recipe.name)),
        Progress::Started {
            stage,
            tool,
            index,
            total,
        } => {
            bar.set_length(total as u64);
            bar.set_position(index as u64);
            bar.set_message(format!("{}: {stage} ({tool})", recipe.name));
            if bar.is_hidden() {
                eprintln!("{}: [{index}/{total}] {stage} ({tool}) ...", recipe.name);
            }
        }
        Progress::Finished {
            stage,
            tool,
            elapsed,
        } => line(format!(
            "{}: {stage} ({tool}) done in {:.1} s",
            recipe.name,
            elapsed.as_secs_f64()
        )),
    }
}

fn report(b: &BuiltNetwork) {
    let verb = if b.rebuilt { "built" } else { "up to date" };
    println!("{} {verb}: {}", b.recipe.name, b.stats);
    println!("net      {}", b.net_file.display());
    println!("routes   {}", b.route_file.display());
    println!("sumocfg  {}", b.sumocfg.display());
    if let Some(a) = &b.recipe.attribution {
        println!("{a}");
    }
}
