//! Small scenarios generated with SUMO's own tools for the tests and the benchmarks, the one
//! place that builds them: seeded random-trip grids ([`GridScenario`]: `netgenerate`,
//! `randomTrips.py`; same seed and sizes, same files) and hand-written demand on a generated
//! network ([`Scripted`]).

use crate::sumo::Sumo;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A grid network with random trips.
#[derive(Debug, Clone)]
pub struct GridScenario {
    /// Junctions per side.
    pub grid: u32,
    /// Edge length in metres.
    pub edge_length: f64,
    /// Lanes per edge.
    pub lanes: u32,
    /// Seconds between two departures (randomTrips `--period`).
    pub period: f64,
    /// Last departure time in seconds.
    pub end: f64,
    /// Seed for randomTrips and SUMO.
    pub seed: u64,
}

impl Default for GridScenario {
    fn default() -> Self {
        GridScenario {
            grid: 5,
            edge_length: 200.0,
            lanes: 1,
            period: 1.0,
            end: 100.0,
            seed: 42,
        }
    }
}

/// The files of a generated scenario.
#[derive(Debug, Clone)]
pub struct ScenarioFiles {
    /// The `.sumocfg`.
    pub config: PathBuf,
    /// The network.
    pub net: PathBuf,
    /// The routes.
    pub routes: PathBuf,
}

/// A scenario generation failure.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// A tool could not be run.
    #[error("cannot run {tool}: {source}")]
    Spawn {
        /// The tool.
        tool: String,
        /// Why.
        source: std::io::Error,
    },
    /// A tool failed.
    #[error("{tool} failed: {stderr}")]
    Failed {
        /// The tool.
        tool: String,
        /// Its stderr.
        stderr: String,
    },
    /// Writing the configuration failed.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

fn run(tool: &str, mut cmd: Command) -> Result<(), ScenarioError> {
    let out = cmd.output().map_err(|source| ScenarioError::Spawn {
        tool: tool.to_owned(),
        source,
    })?;
    if !out.status.success() {
        return Err(ScenarioError::Failed {
            tool: tool.to_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_owned(),
        });
    }
    Ok(())
}

/// A `netgenerate` network with hand-written routes (vehicles, types, stops).
#[derive(Debug, Clone)]
pub struct Scripted {
    /// `netgenerate` options (`-o` is added).
    pub netgenerate: Vec<String>,
    /// The `<routes>` element's content.
    pub routes: String,
    /// Content of the configuration's `<processing>` element (e.g. `<time-to-teleport .../>`).
    pub processing: String,
}

impl Scripted {
    /// Writes `<name>.net.xml`, `<name>.rou.xml` and `<name>.sumocfg` into `dir`.
    pub fn generate(
        &self,
        sumo: &Sumo,
        dir: &Path,
        name: &str,
    ) -> Result<ScenarioFiles, ScenarioError> {
        let net = dir.join(format!("{name}.net.xml"));
        let routes = dir.join(format!("{name}.rou.xml"));
        let config = dir.join(format!("{name}.sumocfg"));
        let mut ng = sumo.command("netgenerate");
        ng.args(&self.netgenerate).arg("-o").arg(&net);
        run("netgenerate", ng)?;
        let write = |path: &Path, text: String| {
            std::fs::write(path, text).map_err(|source| ScenarioError::Write {
                path: path.to_path_buf(),
                source,
            })
        };
        write(&routes, format!("<routes>\n{}\n</routes>\n", self.routes))?;
        write(
            &config,
            format!(
                "<configuration><input><net-file value=\"{name}.net.xml\"/><route-files value=\"{name}.rou.xml\"/></input>\
                 <processing>{}</processing></configuration>",
                self.processing
            ),
        )?;
        Ok(ScenarioFiles {
            config,
            net,
            routes,
        })
    }
}

impl GridScenario {
    /// Generates the network, routes and configuration in `dir`.
    pub fn generate(&self, sumo: &Sumo, dir: &Path) -> Result<ScenarioFiles, ScenarioError> {
        let net = dir.join("grid.net.xml");
        let routes = dir.join("grid.rou.xml");
        let config = dir.join("grid.sumocfg");
        let mut ng = sumo.command("netgenerate");
        ng.arg("--grid")
            .arg(format!("--grid.number={}", self.grid))
            .arg(format!("--grid.length={}", self.edge_length))
            .arg(format!("--default.lanenumber={}", self.lanes))
            .arg("--seed")
            .arg(self.seed.to_string())
            .arg("-o")
            .arg(&net);
        run("netgenerate", ng)?;
        let mut rt = sumo.tool_command("randomTrips.py");
        rt.arg("-n")
            .arg(&net)
            .arg("-r")
            .arg(&routes)
            .arg("-o")
            .arg(dir.join("grid.trips.xml"))
            .arg("--seed")
            .arg(self.seed.to_string())
            .arg("--period")
            .arg(self.period.to_string())
            .arg("--end")
            .arg(self.end.to_string())
            .arg("--validate");
        run("randomTrips.py", rt)?;
        let cfg = format!(
            "<configuration>\n  <input>\n    <net-file value=\"{}\"/>\n    <route-files value=\"{}\"/>\n  </input>\n  \
             <random_number>\n    <seed value=\"{}\"/>\n  </random_number>\n  <report>\n    <no-step-log value=\"true\"/>\n    \
             <no-warnings value=\"true\"/>\n  </report>\n</configuration>\n",
            net.display(),
            routes.display(),
            self.seed
        );
        std::fs::write(&config, cfg).map_err(|source| ScenarioError::Write {
            path: config.clone(),
            source,
        })?;
        Ok(ScenarioFiles {
            config,
            net,
            routes,
        })
    }
}
