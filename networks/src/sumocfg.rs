//! A user's own SUMO scenario: a `.sumocfg` run as SUMO would run it (its net, routes,
//! additionals, begin, end and step length, its own demand), given to `--network` as the
//! configuration's path or as a recipe of kind `sumocfg` (the configuration plus extra SUMO
//! options).
//!
//! dreamr reads the configuration only for what it needs itself (the net the bridge parses,
//! begin/end, the step length, the options it sets on SUMO's command line); SUMO loads it with
//! `-c`, so every option SUMO knows applies.
//!
//! ```toml
//! # my-city.toml
//! name = "my-city"
//! description = "the calibrated morning peak"
//! [source]
//! kind = "sumocfg"
//! file = "scenario/city.sumocfg"        # relative to this file
//! options = ["--scale", "1.2", "--time-to-teleport", "300"]
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::NetworkError;

/// What dreamr reads of a `.sumocfg` (with a recipe's options applied over it).
#[derive(Debug, Clone, PartialEq)]
pub struct SumoConfig {
    /// The configuration file.
    pub file: PathBuf,
    /// The road network (`net-file`), resolved against the configuration's directory.
    pub net_file: PathBuf,
    /// The route files (`route-files`), resolved.
    pub route_files: Vec<PathBuf>,
    /// The additional files (`additional-files`), resolved.
    pub additional_files: Vec<PathBuf>,
    /// Simulation begin (s; SUMO's default 0).
    pub begin: f64,
    /// Simulation end (s), if the configuration sets one.
    pub end: Option<f64>,
    /// Step length (s; SUMO's default 1).
    pub step_length: f64,
    /// Every option of the configuration as (name, value), in file order; options of the
    /// `gui_only` section are in [`SumoConfig::gui_only`] instead.
    pub options: Vec<(String, String)>,
    /// Options of the `gui_only` section (sumo-gui reads them, `sumo` ignores them).
    pub gui_only: Vec<(String, String)>,
}

/// Option names SUMO accepts for the same option (long name first, then its synonyms).
const SYNONYMS: [&[&str]; 6] = [
    &["net-file", "n", "net"],
    &["route-files", "r", "routes"],
    &["additional-files", "a", "additional"],
    &["begin", "b"],
    &["end", "e"],
    &["step-length"],
];

/// The long name of option `name` (itself when it has no synonym listed).
fn long_name(name: &str) -> &str {
    SYNONYMS
        .iter()
        .find(|s| s.contains(&name))
        .map_or(name, |s| s[0])
}

impl SumoConfig {
    /// Reads `file`, then applies `extra` (SUMO command-line options, `--name value` or
    /// `--name=value`) over it, as SUMO does when both are given.
    pub fn read(file: &Path, extra: &[String]) -> Result<SumoConfig, NetworkError> {
        let text = std::fs::read_to_string(file).map_err(NetworkError::io(file))?;
        let bad = |problem: String| NetworkError::Recipe {
            file: file.display().to_string(),
            problem,
        };
        let (mut options, gui_only) = parse_options(&text).map_err(bad)?;
        options.extend(command_line_options(extra).map_err(bad)?);
        let dir = file.parent().unwrap_or(Path::new("."));
        let last = |name: &str| {
            options
                .iter()
                .rev()
                .find(|(n, _)| long_name(n) == name)
                .map(|(_, v)| v.as_str())
        };
        let files = |name: &str| -> Vec<PathBuf> {
            last(name)
                .map(|v| {
                    v.split(',')
                        .map(str::trim)
                        .filter(|f| !f.is_empty())
                        .map(|f| dir.join(f))
                        .collect()
                })
                .unwrap_or_default()
        };
        let time = |name: &str| -> Result<Option<f64>, NetworkError> {
            last(name)
                .map(|v| {
                    parse_time(v).ok_or_else(|| {
                        bad(format!("{name} {v:?} is not a time (seconds, or h:m:s)"))
                    })
                })
                .transpose()
        };
        let net_file = files("net-file").into_iter().next().ok_or_else(|| {
            bad(
                "no net-file: dreamr needs the road network (<input><net-file value=\"...\"/>)"
                    .into(),
            )
        })?;
        let begin = time("begin")?.unwrap_or(0.0);
        let end = time("end")?.filter(|&e| e >= 0.0);
        let step_length = time("step-length")?.unwrap_or(1.0);
        if step_length.is_nan() || step_length <= 0.0 {
            return Err(bad(format!("step-length {step_length} must be positive")));
        }
        if let Some(end) = end.filter(|&e| e <= begin) {
            return Err(bad(format!(
                "end {end} is not after begin {begin}: nothing would be simulated"
            )));
        }
        Ok(SumoConfig {
            file: file.to_path_buf(),
            net_file,
            route_files: files("route-files"),
            additional_files: files("additional-files"),
            begin,
            end,
            step_length,
            options,
            gui_only,
        })
    }

    /// The value the configuration (or the extra options) give option `name` (any synonym).
    pub fn option(&self, name: &str) -> Option<&str> {
        let name = long_name(name);
        self.options
            .iter()
            .rev()
            .find(|(n, _)| long_name(n) == name)
            .map(|(_, v)| v.as_str())
    }
}

/// Options as (name, value), in order.
type Options = Vec<(String, String)>;

/// The options of a configuration's text: (options, gui-only options), as (name, value).
fn parse_options(text: &str) -> Result<(Options, Options), String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut depth = 0usize;
    let mut section = String::new();
    let mut root = false;
    let (mut options, mut gui) = (Vec::new(), Vec::new());
    loop {
        let at = reader.buffer_position();
        let event = reader
            .read_event()
            .map_err(|e| format!("not XML at byte {at}: {e}"))?;
        let (element, empty) = match &event {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(_) => {
                depth = depth.saturating_sub(1);
                if depth == 1 {
                    section.clear();
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = String::from_utf8_lossy(element.name().as_ref()).into_owned();
        if depth == 0 {
            if name != "configuration" && name != "sumoConfiguration" {
                return Err(format!(
                    "the root element is <{name}>, not <configuration>: is this a SUMO configuration?"
                ));
            }
            root = true;
        } else {
            let mut value = None;
            for a in element.attributes() {
                let a = a.map_err(|e| format!("<{name}>: {e}"))?;
                if a.key.as_ref() == b"value" || a.key.as_ref() == b"v" {
                    let v = a.unescape_value().map_err(|e| format!("<{name}>: {e}"))?;
                    value = Some(v.into_owned());
                }
            }
            if depth == 1 && value.is_none() {
                section = name.clone();
            } else if let Some(v) = value {
                let into = if section == "gui_only" {
                    &mut gui
                } else {
                    &mut options
                };
                into.push((name, v));
            }
        }
        if !empty {
            depth += 1;
        }
    }
    if !root {
        return Err("empty: no <configuration> element".into());
    }
    Ok((options, gui))
}

/// `--name value` / `--name=value` / `-n value` options as (name, value); a flag followed by
/// another option (or nothing) is `true`.
fn command_line_options(args: &[String]) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < args.len() {
        let a = &args[i];
        let Some(name) = a.strip_prefix("--").or_else(|| a.strip_prefix('-')) else {
            return Err(format!(
                "option {a:?}: expected SUMO options (--name value), found a bare value"
            ));
        };
        if let Some((n, v)) = name.split_once('=') {
            out.push((n.to_owned(), v.to_owned()));
            i += 1;
        } else {
            match args
                .get(i + 1)
                .filter(|v| !v.starts_with('-') || v.parse::<f64>().is_ok())
            {
                Some(v) => {
                    out.push((name.to_owned(), v.clone()));
                    i += 2;
                }
                None => {
                    out.push((name.to_owned(), "true".into()));
                    i += 1;
                }
            }
        }
    }
    Ok(out)
}

/// A SUMO time: seconds (`25200`, `0.25`), or `h:m:s` / `d:h:m:s` (`7:00:00`).
pub fn parse_time(v: &str) -> Option<f64> {
    let v = v.trim();
    if let Ok(s) = v.parse::<f64>() {
        return s.is_finite().then_some(s);
    }
    let parts: Vec<f64> = v
        .split(':')
        .map(|p| p.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()?;
    let weights: &[f64] = match parts.len() {
        3 => &[3600.0, 60.0, 1.0],
        4 => &[86400.0, 3600.0, 60.0, 1.0],
        _ => return None,
    };
    Some(parts.iter().zip(weights).map(|(p, w)| p * w).sum())
}

/// A scenario to run: a `.sumocfg` (given directly, or by a recipe of kind `sumocfg`) with the
/// extra options to give SUMO.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Short name (the recipe's, or the configuration's file stem).
    pub name: String,
    /// One line for listings.
    pub description: String,
    /// Data licence attribution, if the recipe gives one.
    pub attribution: Option<String>,
    /// Extra SUMO options, after `-c` on its command line.
    pub options: Vec<String>,
    /// The configuration as read (options applied).
    pub config: SumoConfig,
}

/// A recipe of kind `sumocfg` (see the module doc).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioRecipe {
    name: String,
    #[serde(default)]
    description: Option<String>,
    #[serde(default)]
    attribution: Option<String>,
    source: ScenarioSource,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioSource {
    kind: String,
    file: PathBuf,
    #[serde(default)]
    options: Vec<String>,
}

impl Scenario {
    /// The scenario of `path`: a `.sumocfg`, or a recipe `.toml` whose source is of kind
    /// `sumocfg` (`None` for any other recipe: [`crate::Recipe::load`] reads those).
    pub fn load(path: &Path) -> Result<Option<Scenario>, NetworkError> {
        let is = |ext: &str| {
            path.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case(ext))
        };
        if is("sumocfg") || is("xml") {
            let config = SumoConfig::read(path, &[])?;
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".into());
            return Ok(Some(Scenario {
                description: format!("the SUMO scenario {}", path.display()),
                name,
                attribution: None,
                options: Vec::new(),
                config,
            }));
        }
        if !is("toml") {
            return Ok(None);
        }
        let text = std::fs::read_to_string(path).map_err(NetworkError::io(path))?;
        let bad = |problem: String| NetworkError::Recipe {
            file: path.display().to_string(),
            problem,
        };
        // Only a recipe of kind sumocfg is read here.
        let kind = toml::from_str::<toml::Table>(&text)
            .ok()
            .and_then(|t| t.get("source")?.get("kind")?.as_str().map(str::to_owned));
        if kind.as_deref() != Some("sumocfg") {
            return Ok(None);
        }
        let r: ScenarioRecipe = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        if r.source.kind != "sumocfg" {
            return Ok(None);
        }
        let file = path.parent().unwrap_or(Path::new(".")).join(&r.source.file);
        let config = SumoConfig::read(&file, &r.source.options)?;
        Ok(Some(Scenario {
            description: r
                .description
                .unwrap_or_else(|| format!("the SUMO scenario {}", file.display())),
            name: r.name,
            attribution: r.attribution,
            options: r.source.options,
            config,
        }))
    }
}

#[cfg(test)]
mod tests;
