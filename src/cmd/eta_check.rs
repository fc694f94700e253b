//! `dreamr eta-check RUN_DIR`: every ETA a `dreamr run --sumo-outputs` exported, checked
//! against SUMO's own FCD output without the bridge's pass detection
//! (`dreamr_bridge::eta_check`), side by side with the bridge's own report from
//! `metrics.json`, by look-ahead and by time since the episode began.

use std::path::PathBuf;

use anyhow::{Context as _, bail};
use clap::Args;
use dreamr_bridge::eta_check::{CheckReport, RunFiles, check_run};
use dreamr_bridge::eta_quality::{BUCKETS, EtaReport, Stats, start_table};
use dreamr_bridge::session::SumoRun;

/// Arguments of `dreamr eta-check`.
#[derive(Debug, Args)]
pub struct EtaCheckArgs {
    /// The output directory of a `dreamr run --sumo-outputs`.
    run_dir: PathBuf,
    /// SUMO's FCD output [default: RUN_DIR/sumo/fcd.xml].
    #[arg(long)]
    fcd: Option<PathBuf>,
    /// The scenario run [default: the `.sumocfg` named in RUN_DIR/metrics.json].
    #[arg(long)]
    sumocfg: Option<PathBuf>,
    /// Where to write the checker's report as JSON [default: RUN_DIR/eta-check.json].
    #[arg(long)]
    json: Option<PathBuf>,
}

/// What `metrics.json` gives the checker.
#[derive(serde::Deserialize)]
struct Metrics {
    eta: EtaReport,
    sumo: SumoRun,
}

/// The checker's output file.
#[derive(serde::Serialize)]
struct Output<'a> {
    checker: &'a CheckReport,
    bridge: &'a EtaReport,
}

/// Runs `dreamr eta-check`.
pub fn run(args: EtaCheckArgs) -> anyhow::Result<()> {
    let dir = &args.run_dir;
    let metrics_path = dir.join("metrics.json");
    let text = std::fs::read_to_string(&metrics_path).with_context(|| {
        format!(
            "reading {} (RUN_DIR must be the output directory of a `dreamr run --sumo-outputs`)",
            metrics_path.display()
        )
    })?;
    let metrics: Metrics = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a dreamr run's metrics", metrics_path.display()))?;
    let trace = ["trace.json", "trace.json.gz"]
        .iter()
        .map(|n| dir.join(n))
        .find(|p| p.exists())
        .with_context(|| format!("no trace.json or trace.json.gz in {}", dir.display()))?;
    let fcd = args
        .fcd
        .clone()
        .unwrap_or_else(|| dir.join("sumo").join("fcd.xml"));
    if !fcd.exists() {
        bail!(
            "no FCD output at {} (run with `dreamr run --sumo-outputs`, or give --fcd)",
            fcd.display()
        );
    }
    let files = RunFiles {
        trace,
        fcd,
        sumocfg: args.sumocfg.clone().unwrap_or(metrics.sumo.sumocfg.clone()),
        clock: metrics.sumo.clock,
    };
    let checked = check_run(&files).context("checking the run's ETAs")?;
    print!("{}", side_by_side(&checked, &metrics.eta));
    println!("\nchecker, by when the prediction was made:");
    print!("{}", start_table(&checked.error_by_start));
    let out = args.json.unwrap_or_else(|| dir.join("eta-check.json"));
    let doc = Output {
        checker: &checked,
        bridge: &metrics.eta,
    };
    let json = serde_json::to_string_pretty(&doc).context("serialising the report")?;
    std::fs::write(&out, json + "\n").with_context(|| format!("writing {}", out.display()))?;
    println!("\nwritten to {}", out.display());
    Ok(())
}

/// The checker's and the bridge's errors per look-ahead bucket, as Markdown.
fn side_by_side(c: &CheckReport, b: &EtaReport) -> String {
    let mut s = String::from(
        "| look-ahead | checker n | median / p90 s | bias s | bridge n | median / p90 s | bias s |\n|---|---|---|---|---|---|---|\n",
    );
    let none = Stats::default();
    for (name, _, _) in BUCKETS {
        let find = |v: &[(String, Stats)]| {
            v.iter()
                .find(|(n, _)| n == name)
                .map_or(none, |(_, st)| *st)
        };
        let (x, y) = (find(&c.error_by_lookahead), find(&b.error_by_lookahead));
        s.push_str(&format!(
            "| {name} | {} | {:.1} / {:.1} | {:+.1} | {} | {:.1} / {:.1} | {:+.1} |\n",
            x.count, x.median_abs, x.p90_abs, x.mean, y.count, y.median_abs, y.p90_abs, y.mean
        ));
    }
    s.push_str(&format!(
        "| unresolved | {} | | | {} | | |\n",
        c.unresolved, b.unresolved
    ));
    s
}
