//! `dreamr policies build`: solve the macro-action policies of one alpha and cache them.
use std::path::PathBuf;

use anyhow::Context as _;
use clap::{Args, Subcommand};
use dreamr_planner::policy::{Cached, Progress};
use indicatif::{ProgressBar, ProgressStyle};

/// Policy subcommands.
#[derive(Debug, Subcommand)]
pub enum PoliciesCommand {
    /// Solve the policy sets of one alpha and the given betas and cache them (a no-op when cached).
    Build(BuildArgs),
}

/// Arguments of `dreamr policies build`.
#[derive(Debug, Args)]
pub struct BuildArgs {
    /// Energy weight alpha of the paper's cost, in [0, 1].
    #[arg(long, value_parser = super::unit_interval)]
    alpha: f64,
    /// Abort risk factor(s) beta in [0, 1]; several solve together (`--beta 0.35,0.95`).
    #[arg(long, value_parser = super::unit_interval, value_delimiter = ',', num_args = 1.., required = true)]
    beta: Vec<f64>,
    /// Planner parameters (TOML) [default: the paper's values].
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Cache directory [default: <project cache>/policies].
    #[arg(long, value_name = "DIR")]
    cache_dir: Option<PathBuf>,
    /// Solve again even when cached.
    #[arg(long)]
    force: bool,
}

/// Runs a policies subcommand.
pub fn run(cmd: PoliciesCommand) -> anyhow::Result<()> {
    match cmd {
        PoliciesCommand::Build(args) => build(args),
    }
}

fn build(args: BuildArgs) -> anyhow::Result<()> {
    let params = super::load_params(args.params.as_deref())?;
    let dir = args
        .cache_dir
        .clone()
        .unwrap_or_else(super::policy_cache_dir);
    super::check_out_dir("--cache-dir", &dir)?;
    let cache = super::policy_cache(dir);
    // "cached" only for a file whose every byte checks out; a damaged one is solved again.
    let todo: Vec<f64> = args
        .beta
        .iter()
        .copied()
        .filter(|&b| {
            args.force
                || match cache.check(&params, args.alpha, b) {
                    Cached::Valid => false,
                    Cached::Missing => true,
                    Cached::Damaged(why) => {
                        tracing::warn!("{why}; solving it again");
                        true
                    }
                }
        })
        .collect();
    crate::interrupt::stage("solving the policies");
    if !todo.is_empty() {
        let bar = ProgressBar::new(1000);
        let style =
            ProgressStyle::with_template("solving policies [{bar:30}] {percent}% {msg} {elapsed}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        let result = cache.build_and_store(&params, args.alpha, &todo, &|p: Progress| {
            bar.set_position((p.overall * 1000.0) as u64);
            bar.set_message(p.to_string());
        });
        bar.finish_and_clear();
        let sets =
            result.with_context(|| format!("solving the policies of alpha {}", args.alpha))?;
        if let Some(s) = sets.first() {
            let st = s.stats();
            eprintln!(
                "solved in {:.1} s (sampling {:.1} s, CF {:.1} s, UF {:.1} s, {} UF sweeps)",
                st.seconds, st.sampling_seconds, st.cf_seconds, st.uf_seconds, st.uf_sweeps
            );
        }
    }
    for &b in &args.beta {
        let path = cache.path(&params, args.alpha, b);
        let state = if todo.contains(&b) {
            "solved"
        } else {
            "cached"
        };
        println!("alpha {} beta {b}: {state} {}", args.alpha, path.display());
    }
    Ok(())
}
