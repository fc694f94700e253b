//! The stages of a build, each one SUMO tool call (or one file written) with its exact options.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use super::{Builder, Download, NetInput};
use crate::error::NetworkError;
use crate::tool;

impl Builder<'_> {
    /// Fetches the bounding box with osmGet.py; returns the downloaded `.osm.xml.gz`.
    pub(super) fn download(&mut self, d: &Download) -> Result<PathBuf, NetworkError> {
        let name = &self.out.recipe.name;
        let bbox = self
            .out
            .recipe
            .bbox()
            .map(|b| b.to_osm_get())
            .unwrap_or_default();
        let mut cmd = self.sumo.tool_command("osmGet.py");
        // `--bbox=` form: argparse would take a value starting with '-' (west) for an option.
        cmd.arg(format!("--bbox={bbox}"))
            .args(["--prefix", name, "--gzip", "--output-dir"])
            .arg(&self.work);
        if let Some(url) = &d.overpass_url {
            cmd.args(["--url", url]);
        }
        tool::run("osmGet.py", cmd, &self.work, &self.log("download"), None)?;
        // osmGet.py names its output <prefix>_bbox<suffix>, and on some failures (a TLS
        // certificate error) prints a message and exits 0 without writing it.
        let osm = self.work.join(format!("{name}_bbox.osm.xml.gz"));
        expect_file("osmGet.py", &osm)?;
        Ok(osm)
    }

    /// Writes the `.net.xml` with netgenerate or netconvert.
    pub(super) fn network(&mut self, input: &NetInput) -> Result<(), NetworkError> {
        let (tool_name, mut cmd, options, data) = match input {
            NetInput::Generate { options } => (
                "netgenerate",
                self.sumo.command("netgenerate"),
                options,
                None,
            ),
            NetInput::Convert {
                flag,
                file,
                options,
            } => {
                let mut cmd = self.sumo.command("netconvert");
                cmd.arg(flag).arg(file);
                ("netconvert", cmd, options, Some(file.as_path()))
            }
        };
        cmd.args(options)
            .arg("--output-file")
            .arg(&self.out.net_file);
        tool::run(tool_name, cmd, &self.work, &self.log("network"), data)?;
        expect_file(tool_name, &self.out.net_file)?;
        tool::replace_header(&self.out.net_file, tool_name, &self.header)
    }

    /// Writes seeded trips with randomTrips.py, validated (routable) by its duarouter pass.
    pub(super) fn trips(&mut self) -> Result<(), NetworkError> {
        let r = &self.out.recipe;
        let d = &r.demand;
        let mut cmd = self.sumo.tool_command("randomTrips.py");
        // The seed fixes randomTrips' draws; a fixed hash seed also pins any set/dict order.
        cmd.env("PYTHONHASHSEED", "0");
        cmd.arg("--net-file").arg(&self.out.net_file);
        cmd.arg("--output-trip-file").arg(&self.trips);
        // With --validate randomTrips routes the trips once to drop unroutable ones; its own
        // route output (and duarouter's `NUL` alternatives file) stays in the work directory.
        cmd.arg("--route-file")
            .arg(self.work.join("validate.rou.xml"));
        cmd.args(["--validate", "--seed", &r.seed.to_string()]);
        cmd.args(["--begin", &d.begin.to_string(), "--end", &d.end.to_string()]);
        cmd.arg("--period")
            .args(d.period.iter().map(f64::to_string));
        cmd.args(["--vehicle-class", &d.vehicle_class]);
        if let Some(m) = d.min_distance {
            cmd.args(["--min-distance", &m.to_string()]);
        }
        if let Some(f) = d.fringe_factor {
            cmd.args(["--fringe-factor", &f.to_string()]);
        }
        cmd.args(&d.random_trips_options);
        tool::run("randomTrips.py", cmd, &self.work, &self.log("trips"), None)?;
        expect_file("randomTrips.py", &self.trips)?;
        tool::replace_header(&self.trips, "randomTrips.py", &self.header)
    }

    /// Routes the trips with duarouter into the `.rou.xml`.
    pub(super) fn routing(&mut self) -> Result<(), NetworkError> {
        let r = &self.out.recipe;
        let mut cmd = self.sumo.command("duarouter");
        cmd.arg("--net-file").arg(&self.out.net_file);
        cmd.arg("--route-files").arg(&self.trips);
        cmd.arg("--output-file").arg(&self.out.route_file);
        // duarouter writes <output>.alt.xml unless told otherwise; nobody needs it.
        cmd.arg("--alternatives-output")
            .arg(self.work.join("alt.rou.xml"));
        cmd.args(["--seed", &r.seed.to_string(), "--no-step-log"]);
        cmd.args(&r.demand.duarouter_options);
        tool::run("duarouter", cmd, &self.work, &self.log("routing"), None)?;
        expect_file("duarouter", &self.out.route_file)?;
        tool::replace_header(&self.out.route_file, "duarouter", &self.header)
    }

    /// Writes the `.sumocfg`: the two files by relative name, begin/end, step length, seed.
    pub(super) fn config(&mut self) -> Result<(), NetworkError> {
        let text = sumocfg(self);
        let path = &self.out.sumocfg;
        std::fs::write(path, text).map_err(NetworkError::io(path))
    }
}

fn sumocfg(b: &Builder<'_>) -> String {
    let r = &b.out.recipe;
    let s = &r.simulation;
    let file = |p: &Path| -> OsString { p.file_name().map(OsString::from).unwrap_or_default() };
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>

<!-- {header} -->

<configuration>
    <input>
        <net-file value="{net}"/>
        <route-files value="{rou}"/>
    </input>
    <time>
        <begin value="{begin}"/>
        <end value="{end}"/>
        <step-length value="{step}"/>
    </time>
    <random_number>
        <seed value="{seed}"/>
    </random_number>
{options}</configuration>
"#,
        header = b.header.replace("--", "- -"),
        net = file(&b.out.net_file).to_string_lossy(),
        rou = file(&b.out.route_file).to_string_lossy(),
        begin = s.begin,
        end = s.end,
        step = s.step_length,
        seed = r.seed,
        options = options(s),
    )
}

/// The recipe's further SUMO options as a `<processing>` section (SUMO reads an option in any
/// section), or nothing.
fn options(s: &crate::recipe::Simulation) -> String {
    // Validated with the recipe: every option is a name and a value a .sumocfg can hold.
    let pairs = s.option_pairs().unwrap_or_default();
    if pairs.is_empty() {
        return String::new();
    }
    let mut text = String::from("    <processing>\n");
    for (name, value) in pairs {
        text.push_str(&format!("        <{name} value=\"{value}\"/>\n"));
    }
    text.push_str("    </processing>\n");
    text
}

fn expect_file(tool: &str, path: &Path) -> Result<(), NetworkError> {
    match std::fs::metadata(path) {
        Ok(m) if m.len() > 0 => Ok(()),
        Ok(_) => Err(bad_output(tool, path, "the file is empty")),
        Err(e) => Err(bad_output(tool, path, &e.to_string())),
    }
}

fn bad_output(tool: &str, path: &Path, problem: &str) -> NetworkError {
    NetworkError::BadOutput {
        tool: tool.to_string(),
        path: path.to_path_buf(),
        problem: problem.to_string(),
    }
}
