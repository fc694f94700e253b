//! Network recipes and their builder: turns a declarative recipe into a ready `.net.xml`, `.rou.xml` and `.sumocfg`.
//!
//! A recipe (`networks/recipes/<name>.toml`, embedded in the binary, or any file of the same
//! format) names the source of a road network (netgenerate options, a SUMO net or a raw OSM file,
//! with its lon/lat bounding box), the netconvert options, a seeded random demand and the
//! simulation settings. [`build`] runs SUMO's own tools on it, stage by stage:
//!
//! 1. `osmGet.py` (only with [`BuildOptions::download`]) fetches the bounding box from Overpass;
//! 2. `netgenerate` / `netconvert` writes `<name>.net.xml`;
//! 3. `randomTrips.py` writes seeded, validated trips;
//! 4. `duarouter` routes them into `<name>.rou.xml`;
//! 5. `<name>.sumocfg` ties them together (seed, step length, begin/end).
//!
//! Output goes to `<project cache>/networks/<name>/` (git-ignored). A build key over the recipe,
//! the SUMO version and the input bytes makes a second build of an unchanged recipe a no-op, and
//! the dated headers SUMO writes are replaced by a fixed comment, so the same seed gives the same
//! bytes.
//!
//! ```no_run
//! use dreamr_networks::{BuildOptions, Recipe};
//! let sumo = dreamr_networks::sumo::locate(&Default::default())?;
//! let recipe = Recipe::builtin("grid")?;
//! let net = dreamr_networks::build(&sumo, &recipe, &BuildOptions::default(), &mut |p| eprintln!("{p:?}"))?;
//! println!("{} -> {}", net.sumocfg.display(), net.stats);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod build;
pub mod cache;
mod error;
pub mod lock;
pub mod paths;
pub mod process;
mod recipe;
pub mod scenario;
pub mod stats;
pub mod sumo;
pub mod sumocfg;
mod tool;

pub use build::{BuildOptions, BuiltNetwork, Download, Progress, Stage, build, check_inputs};
pub use error::NetworkError;
pub use recipe::{BBox, DEFAULT_NETWORK, Demand, DownloadSpec, Recipe, Simulation, Source, list};
pub use stats::NetStats;

/// The attribution the OpenStreetMap-based networks must carry (ODbL 1.0).
pub const OSM_ATTRIBUTION: &str =
    "Map data (c) OpenStreetMap contributors, ODbL 1.0, https://www.openstreetmap.org/copyright";
