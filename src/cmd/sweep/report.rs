//! `dreamr sweep report`: one or more sweeps summarised (CSV and JSON) and drawn (SVG): the
//! energy-time trade-off of every method (the paper's Fig. 6) and HHP's hops against beta
//! (Fig. 7), one panel per sweep on shared axes, so a San Francisco sweep sits beside a grid
//! sweep on the same scale.
//!
//! Means of energy and time are over the episodes that reached the goal (an episode that did
//! not has no time to goal, and its energy is cut off by the step limit); hops, aborts and
//! replans are over every episode. The counts behind each mean are in every row.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};

use super::config::{self, SweepConfig};
use super::method::Method;
use super::store::{Collected, Record, incomplete};
use crate::plot::{Figure, Panel, Point, Series};

/// What the means are over, said in every summary.
pub const MEANS: &str = "energy and time: mean over the episodes that reached the goal \
(successes); hops, aborts and replans: mean over all episodes; *_se: standard error of the \
mean (sample standard deviation / sqrt(n)), empty below 2 values";

/// One sweep to report: its label and its results.
#[derive(Debug)]
pub struct Sweep {
    /// Label in tables and figures.
    pub label: String,
    /// Its configuration.
    pub config: SweepConfig,
    /// Its results, in canonical order.
    pub records: Vec<Record>,
    /// Whether every task has a result.
    pub complete: bool,
}

/// Reads the sweep in `dir` (its results, or its logs when it was never completed in one
/// place); an incomplete one is an error unless `partial`.
pub fn load(label: Option<String>, dir: &Path, partial: bool) -> anyhow::Result<Sweep> {
    let Some(config) = config::read(dir)? else {
        bail!(
            "{} is not a sweep directory (no {})",
            dir.display(),
            config::CONFIG_FILE
        );
    };
    let mut found = Collected::default();
    found.read_dir(dir, &config)?;
    let missing = incomplete(&dir.display().to_string(), &found, &config);
    if let Some(why) = &missing {
        if !partial {
            bail!(
                "{why}: finish it (rerun its shards; `dreamr sweep merge` their directories) or \
                 report it as it is with --allow-partial"
            );
        }
        eprintln!("warning: {why}; reporting the results there are");
    }
    Ok(Sweep {
        label: label.unwrap_or_else(|| config.source.label()),
        records: found.records()?,
        complete: missing.is_none(),
        config,
    })
}

/// `LABEL=DIR` or `DIR` (an existing path is always a directory, even with a `=` in it).
pub fn parse_labelled(arg: &str) -> (Option<String>, PathBuf) {
    if !Path::new(arg).exists()
        && let Some((label, dir)) = arg.split_once('=')
        && !label.is_empty()
    {
        return (Some(label.to_owned()), PathBuf::from(dir));
    }
    (None, PathBuf::from(arg))
}

/// Mean and standard error of the mean (`None` for fewer than two values).
fn mean_se(v: &[f64]) -> (Option<f64>, Option<f64>) {
    if v.is_empty() {
        return (None, None);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (Some(mean), None);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (Some(mean), Some((var / n).sqrt()))
}

/// One method at one alpha of one sweep.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    /// The sweep's label.
    pub sweep: String,
    /// The method's name.
    pub method: &'static str,
    /// Its beta.
    pub beta: Option<f64>,
    /// The alpha.
    pub alpha: f64,
    /// Episodes run.
    pub episodes: usize,
    /// Episodes that reached the goal.
    pub successes: usize,
    /// successes / episodes.
    pub success_rate: f64,
    /// Energy, over the successes.
    pub energy_mean: Option<f64>,
    /// Its standard error.
    pub energy_se: Option<f64>,
    /// Time to goal (s), over the successes.
    pub time_mean_s: Option<f64>,
    /// Its standard error.
    pub time_se_s: Option<f64>,
    /// BOARD attempts (constrained flights flown to the end) per episode, over all.
    pub hops_attempted_mean: Option<f64>,
    /// Its standard error.
    pub hops_attempted_se: Option<f64>,
    /// Successful boardings per episode, over all.
    pub hops_successful_mean: Option<f64>,
    /// Its standard error.
    pub hops_successful_se: Option<f64>,
    /// Constrained flights aborted per episode, over all.
    pub aborts_mean: Option<f64>,
    /// Its standard error.
    pub aborts_se: Option<f64>,
    /// Searches per episode, over all.
    pub replans_mean: Option<f64>,
    /// Its standard error.
    pub replans_se: Option<f64>,
    #[serde(skip)]
    method_full: Option<Method>,
}

impl Row {
    fn new(sweep: &str, method: Method, alpha: f64, runs: &[&Record]) -> Row {
        let ok: Vec<&&Record> = runs.iter().filter(|r| r.metrics.success).collect();
        let over = |rs: &[&&Record], f: fn(&Record) -> f64| {
            mean_se(&rs.iter().map(|r| f(r)).collect::<Vec<_>>())
        };
        let all: Vec<&&Record> = runs.iter().collect();
        let (energy_mean, energy_se) = over(&ok, |r| r.metrics.energy);
        let (time_mean_s, time_se_s) = over(&ok, |r| r.metrics.time);
        let (hops_attempted_mean, hops_attempted_se) =
            over(&all, |r| f64::from(r.metrics.hops_attempted));
        let (hops_successful_mean, hops_successful_se) =
            over(&all, |r| f64::from(r.metrics.hops_successful));
        let (aborts_mean, aborts_se) = over(&all, |r| f64::from(r.metrics.aborts));
        let (replans_mean, replans_se) = over(&all, |r| f64::from(r.metrics.replans));
        Row {
            sweep: sweep.to_owned(),
            method: method.method.spec().name,
            beta: method.beta,
            alpha,
            episodes: runs.len(),
            successes: ok.len(),
            success_rate: ok.len() as f64 / runs.len().max(1) as f64,
            energy_mean,
            energy_se,
            time_mean_s,
            time_se_s,
            hops_attempted_mean,
            hops_attempted_se,
            hops_successful_mean,
            hops_successful_se,
            aborts_mean,
            aborts_se,
            replans_mean,
            replans_se,
            method_full: Some(method),
        }
    }
}

/// HHP's hops at one beta of one sweep, over every alpha's episodes.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HopsRow {
    /// The sweep's label.
    pub sweep: String,
    /// The beta.
    pub beta: f64,
    /// Episodes (every alpha's).
    pub episodes: usize,
    /// BOARD attempts per episode.
    pub hops_attempted_mean: Option<f64>,
    /// Its standard error.
    pub hops_attempted_se: Option<f64>,
    /// Successful boardings per episode.
    pub hops_successful_mean: Option<f64>,
    /// Its standard error.
    pub hops_successful_se: Option<f64>,
    /// Successful boardings / attempts, over all the episodes.
    pub hop_success_rate: Option<f64>,
}

/// The summary of some sweeps.
#[derive(Debug, serde::Serialize)]
pub struct Summary {
    /// Format of this file.
    pub format: u32,
    /// What the means are over.
    pub means: &'static str,
    /// The sweeps, as configured.
    pub sweeps: Vec<SweepInfo>,
    /// Per sweep, method and alpha.
    pub rows: Vec<Row>,
    /// HHP's hops per sweep and beta.
    pub hops_by_beta: Vec<HopsRow>,
}

/// A reported sweep's identity.
#[derive(Debug, serde::Serialize)]
pub struct SweepInfo {
    /// Its label.
    pub label: String,
    /// Results reported.
    pub results: usize,
    /// Whether that is every task.
    pub complete: bool,
    /// Its configuration.
    pub config: SweepConfig,
}

/// Rows per (sweep, method, alpha) and hops per (sweep, beta).
pub fn summarise(sweeps: &[Sweep]) -> Summary {
    let mut rows = Vec::new();
    let mut hops = Vec::new();
    for s in sweeps {
        for &m in &s.config.methods {
            for &alpha in &s.config.alphas {
                let runs: Vec<&Record> = (s.records.iter())
                    .filter(|r| r.task().method == m && r.alpha == alpha)
                    .collect();
                if !runs.is_empty() {
                    rows.push(Row::new(&s.label, m, alpha, &runs));
                }
            }
            let Some(beta) = m.beta else { continue };
            let runs: Vec<&Record> = s.records.iter().filter(|r| r.task().method == m).collect();
            if runs.is_empty() {
                continue;
            }
            let col = |f: fn(&Record) -> u32| {
                mean_se(&runs.iter().map(|r| f64::from(f(r))).collect::<Vec<_>>())
            };
            let (tried, made) = (
                runs.iter().map(|r| r.metrics.hops_attempted).sum::<u32>(),
                runs.iter().map(|r| r.metrics.hops_successful).sum::<u32>(),
            );
            let (am, ase) = col(|r| r.metrics.hops_attempted);
            let (sm, sse) = col(|r| r.metrics.hops_successful);
            hops.push(HopsRow {
                sweep: s.label.clone(),
                beta,
                episodes: runs.len(),
                hops_attempted_mean: am,
                hops_attempted_se: ase,
                hops_successful_mean: sm,
                hops_successful_se: sse,
                hop_success_rate: (tried > 0).then(|| f64::from(made) / f64::from(tried)),
            });
        }
    }
    Summary {
        format: config::FORMAT,
        means: MEANS,
        sweeps: sweeps
            .iter()
            .map(|s| SweepInfo {
                label: s.label.clone(),
                results: s.records.len(),
                complete: s.complete,
                config: s.config.clone(),
            })
            .collect(),
        rows,
        hops_by_beta: hops,
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}

/// A CSV field, quoted when it must be.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

/// `summary.csv`: one line per row.
pub fn rows_csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "sweep,method,beta,alpha,episodes,successes,success_rate,energy_mean,energy_se,\
         time_mean_s,time_se_s,hops_attempted_mean,hops_attempted_se,hops_successful_mean,\
         hops_successful_se,aborts_mean,aborts_se,replans_mean,replans_se\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            field(&r.sweep),
            r.method,
            opt(r.beta),
            r.alpha,
            r.episodes,
            r.successes,
            r.success_rate,
            opt(r.energy_mean),
            opt(r.energy_se),
            opt(r.time_mean_s),
            opt(r.time_se_s),
            opt(r.hops_attempted_mean),
            opt(r.hops_attempted_se),
            opt(r.hops_successful_mean),
            opt(r.hops_successful_se),
            opt(r.aborts_mean),
            opt(r.aborts_se),
            opt(r.replans_mean),
            opt(r.replans_se),
        );
    }
    s
}

/// `hops.csv`: one line per (sweep, beta).
pub fn hops_csv(rows: &[HopsRow]) -> String {
    let mut s = String::from(
        "sweep,beta,episodes,hops_attempted_mean,hops_attempted_se,hops_successful_mean,\
         hops_successful_se,hop_success_rate\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{}",
            field(&r.sweep),
            r.beta,
            r.episodes,
            opt(r.hops_attempted_mean),
            opt(r.hops_attempted_se),
            opt(r.hops_successful_mean),
            opt(r.hops_successful_se),
            opt(r.hop_success_rate),
        );
    }
    s
}

/// The style (palette index) of every method in `sweeps`: a method's fixed one, else the
/// next free index in canonical order, the same in every panel.
fn styles(sweeps: &[Sweep]) -> Vec<(Method, usize)> {
    let mut methods: Vec<Method> = sweeps
        .iter()
        .flat_map(|s| s.config.methods.iter().copied())
        .collect();
    methods.sort_by(Method::cmp_canonical);
    methods.dedup();
    let fixed: Vec<usize> = methods
        .iter()
        .filter_map(|m| m.method.spec().style)
        .collect();
    let mut free = (0..).filter(|i| !fixed.contains(&(i % crate::plot::PALETTE.len())));
    methods
        .into_iter()
        .map(|m| {
            let style = m
                .method
                .spec()
                .style
                .unwrap_or_else(|| free.next().unwrap_or(0));
            (m, style)
        })
        .collect()
}

/// Episodes per point of a sweep, for the figures' descriptions: `N` or `N-M`.
fn episodes_text(sweeps: &[Sweep]) -> String {
    let mut n: Vec<u32> = sweeps.iter().map(|s| s.config.episodes).collect();
    n.sort_unstable();
    n.dedup();
    match (n.first(), n.last()) {
        (Some(a), Some(b)) if a != b => format!("{a}-{b}"),
        (Some(a), _) => a.to_string(),
        _ => "0".into(),
    }
}

/// Energy against time to goal, a line per method through the alphas (Fig. 6).
pub fn tradeoff_figure(sweeps: &[Sweep], rows: &[Row]) -> Figure {
    let styles = styles(sweeps);
    let panels = sweeps
        .iter()
        .map(|s| Panel {
            title: if sweeps.len() > 1 {
                s.label.clone()
            } else {
                String::new()
            },
            series: (s.config.methods.iter())
                .map(|&m| Series {
                    name: m.label(),
                    style: styles.iter().find(|(x, _)| *x == m).map_or(0, |(_, k)| *k),
                    points: rows
                        .iter()
                        .filter(|r| r.sweep == s.label && r.method_full == Some(m))
                        .filter_map(|r| {
                            Some(Point {
                                x: r.time_mean_s?,
                                y: r.energy_mean?,
                                x_err: r.time_se_s.unwrap_or(0.0),
                                y_err: r.energy_se.unwrap_or(0.0),
                            })
                        })
                        .collect(),
                })
                .collect(),
        })
        .collect();
    Figure {
        title: "Energy-time trade-off".into(),
        desc: format!(
            "Mean energy against mean time to goal over the episodes that reached the goal \
             ({} episodes per point); bars: one standard error; each line runs through the \
             alphas, from 0 (time only, left) to 1 (energy only)",
            episodes_text(sweeps)
        ),
        x_label: "time to goal (s)".into(),
        y_label: "energy (m of flight equivalent)".into(),
        y_from_zero: false,
        panels,
    }
}

/// HHP's attempted and successful hops per episode against beta (Fig. 7), over every alpha's
/// episodes; `None` when no sweep runs HHP at a beta.
pub fn hops_figure(sweeps: &[Sweep], hops: &[HopsRow]) -> Option<Figure> {
    let panels: Vec<Panel> = sweeps
        .iter()
        .filter(|s| hops.iter().any(|h| h.sweep == s.label))
        .map(|s| {
            let mine: Vec<&HopsRow> = hops.iter().filter(|h| h.sweep == s.label).collect();
            let line = |name: &str, style, f: fn(&HopsRow) -> (Option<f64>, Option<f64>)| Series {
                name: name.into(),
                style,
                points: mine
                    .iter()
                    .filter_map(|h| {
                        let (m, se) = f(h);
                        Some(Point {
                            x: h.beta,
                            y: m?,
                            x_err: 0.0,
                            y_err: se.unwrap_or(0.0),
                        })
                    })
                    .collect(),
            };
            Panel {
                title: if sweeps.len() > 1 {
                    s.label.clone()
                } else {
                    String::new()
                },
                series: vec![
                    line("attempted", 0, |h| {
                        (h.hops_attempted_mean, h.hops_attempted_se)
                    }),
                    line("successful", 5, |h| {
                        (h.hops_successful_mean, h.hops_successful_se)
                    }),
                ],
            }
        })
        .collect();
    if panels.is_empty() {
        return None;
    }
    Some(Figure {
        title: "Hops against beta".into(),
        desc: format!(
            "HHP's boarding attempts and successful boardings per episode against the risk \
             factor beta, over every alpha's episodes ({} per alpha); bars: one standard error",
            episodes_text(sweeps)
        ),
        x_label: "risk factor β".into(),
        y_label: "hops per episode".into(),
        y_from_zero: true,
        panels,
    })
}

/// The rows as a Markdown table (stdout).
pub fn table(rows: &[Row]) -> String {
    let f = |v: Option<f64>, d: usize| v.map_or("-".into(), |x| format!("{x:.d$}"));
    let mut s = String::from(
        "| sweep | method | alpha | success | energy (se) | time s (se) | hops tried / made | aborts |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let method = r.method_full.map_or(r.method.to_owned(), |m| m.label());
        let _ = writeln!(
            s,
            "| {} | {method} | {} | {}/{} | {} ({}) | {} ({}) | {} / {} | {} |",
            r.sweep,
            r.alpha,
            r.successes,
            r.episodes,
            f(r.energy_mean, 0),
            f(r.energy_se, 0),
            f(r.time_mean_s, 0),
            f(r.time_se_s, 0),
            f(r.hops_attempted_mean, 2),
            f(r.hops_successful_mean, 2),
            f(r.aborts_mean, 2),
        );
    }
    s.push_str(
        "\nenergy and time: mean (standard error) over the episodes that reached the goal \
         (success); hops and aborts: mean over all episodes\n",
    );
    s
}

/// Writes the report of `sweeps` into `out`, prints its table, and says what it wrote.
pub fn write(sweeps: &[Sweep], out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let summary = summarise(sweeps);
    let mut files = Vec::new();
    let mut put = |name: &str, text: String| -> anyhow::Result<()> {
        let path = out.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        files.push(path);
        Ok(())
    };
    put("summary.csv", rows_csv(&summary.rows))?;
    put("hops.csv", hops_csv(&summary.hops_by_beta))?;
    let mut json = serde_json::to_string_pretty(&summary).context("the summary as JSON")?;
    json.push('\n');
    put("summary.json", json)?;
    put("tradeoff.svg", tradeoff_figure(sweeps, &summary.rows).svg())?;
    if let Some(fig) = hops_figure(sweeps, &summary.hops_by_beta) {
        put("hops.svg", fig.svg())?;
    }
    print!("{}", table(&summary.rows));
    let names: Vec<String> = files
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    eprintln!("wrote {} to {}", names.join(", "), out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_standard_error() {
        assert_eq!(mean_se(&[]), (None, None));
        assert_eq!(mean_se(&[3.0]), (Some(3.0), None));
        let (m, se) = mean_se(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, Some(2.5));
        // sample sd = sqrt(5/3); se = sd / 2
        assert!((se.unwrap() - (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
    }

    #[test]
    fn labels_and_csv_fields() {
        assert_eq!(
            parse_labelled("sf=out/a"),
            (Some("sf".into()), PathBuf::from("out/a"))
        );
        assert_eq!(parse_labelled("out/a"), (None, PathBuf::from("out/a")));
        assert_eq!(field("a,b"), "\"a,b\"");
        assert_eq!(field("plain"), "plain");
    }
}
