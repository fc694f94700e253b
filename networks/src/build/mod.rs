//! The builder: recipe in, ready `.net.xml`, `.rou.xml` and `.sumocfg` out, in stages (download,
//! network, trips, routing, config), skipped entirely when the build key is unchanged.
//!
//! The build key hashes everything the output depends on: the canonical recipe, the SUMO version,
//! the builder's own version and the bytes of the input data (or, for `--download`, the bounding
//! box). An unchanged key means the files on disk are what a rebuild would write.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::sumo::Sumo;
use sha2::{Digest, Sha256};

use crate::error::NetworkError;
use crate::lock::BuildLock;
use crate::recipe::{Recipe, Source};
use crate::stats::NetStats;
use crate::{paths, stats};

/// Bump when the builder's output changes for the same recipe, so old caches are rebuilt.
const BUILDER_VERSION: &str = "dreamr-networks build 1";

/// The file holding the key of the build and the checksums of its outputs in a network's
/// directory; written last (see [`manifest`]).
const KEY_FILE: &str = "build.key";

/// How to build.
#[derive(Debug, Clone, Default)]
pub struct BuildOptions {
    /// Data directory; `None`: `DREAMR_OSM_DIR`, else `../shared/data/osm` (see [`paths::data_dir`]).
    pub data_dir: Option<PathBuf>,
    /// Directory of built networks; `None`: `<project cache>/networks`.
    pub cache_dir: Option<PathBuf>,
    /// Rebuild even when the build key is unchanged.
    pub force: bool,
    /// Download the recipe's bounding box from an Overpass server instead of reading the data file.
    pub download: Option<Download>,
}

/// Where `--download` fetches OSM data.
#[derive(Debug, Clone, Default)]
pub struct Download {
    /// Overpass interpreter URL; `None`: osmGet.py's default servers.
    pub overpass_url: Option<String>,
}

/// A stage of a build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// osmGet.py fetches the bounding box.
    Download,
    /// netgenerate or netconvert writes the `.net.xml`.
    Network,
    /// randomTrips.py writes seeded, validated trips.
    Trips,
    /// duarouter turns the trips into routes.
    Routing,
    /// The `.sumocfg` is written.
    Config,
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stage::Download => "download",
            Stage::Network => "network",
            Stage::Trips => "trips",
            Stage::Routing => "routing",
            Stage::Config => "config",
        })
    }
}

/// What the builder reports while it works.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// The files on disk match the build key; nothing to do.
    UpToDate,
    /// Stage `index` (1-based) of `total` starts.
    Started {
        /// The stage.
        stage: Stage,
        /// The SUMO tool it runs (`netconvert`, `randomTrips.py`, ...; `dreamr` for the config).
        tool: &'static str,
        /// Its position, from 1.
        index: usize,
        /// Number of stages of this build.
        total: usize,
    },
    /// A stage finished.
    Finished {
        /// The stage.
        stage: Stage,
        /// The tool it ran.
        tool: &'static str,
        /// How long it took.
        elapsed: Duration,
    },
}

/// A ready network.
#[derive(Debug, Clone)]
pub struct BuiltNetwork {
    /// Its directory in the cache.
    pub dir: PathBuf,
    /// `<name>.net.xml`.
    pub net_file: PathBuf,
    /// `<name>.rou.xml`.
    pub route_file: PathBuf,
    /// `<name>.sumocfg`, referring to the two files above by relative name.
    pub sumocfg: PathBuf,
    /// The recipe it was built from.
    pub recipe: Recipe,
    /// Its figures.
    pub stats: NetStats,
    /// The build key (hex SHA-256).
    pub key: String,
    /// Whether this call built it (false: it was up to date).
    pub rebuilt: bool,
    /// Set when the cached copy was damaged (a file missing, truncated or changed, or a build
    /// that never finished) and this call built it again: what was wrong.
    pub healed: Option<String>,
}

impl BuiltNetwork {
    /// The files of the cache entry that the build key vouches for, checked by their
    /// checksums on every use (see `manifest`).
    pub fn files(&self) -> Vec<PathBuf> {
        vec![
            self.net_file.clone(),
            self.route_file.clone(),
            self.sumocfg.clone(),
        ]
    }
}

/// Where the network's road data comes from in this build.
#[derive(Debug)]
enum Input {
    /// Local data (or none: netgenerate).
    Net(NetInput),
    /// The recipe's bounding box, fetched first.
    Download(Download),
}

/// The input of the network stage.
#[derive(Debug)]
enum NetInput {
    /// netgenerate with these options.
    Generate { options: Vec<String> },
    /// netconvert reading `file` through `flag` (`--osm-files`, `--sumo-net-file`).
    Convert {
        flag: &'static str,
        file: PathBuf,
        options: Vec<String>,
    },
}

/// Builds `recipe` (or finds it up to date), reporting stages to `progress`.
pub fn build(
    sumo: &Sumo,
    recipe: &Recipe,
    opts: &BuildOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<BuiltNetwork, NetworkError> {
    let input = resolve_input(recipe, opts)?;
    let key = build_key(recipe, &sumo.version, &input)?;
    let dir = paths::networks_dir(opts.cache_dir.as_deref()).join(&recipe.name);
    let mut built = BuiltNetwork {
        net_file: dir.join(format!("{}.net.xml", recipe.name)),
        route_file: dir.join(format!("{}.rou.xml", recipe.name)),
        sumocfg: dir.join(format!("{}.sumocfg", recipe.name)),
        dir,
        recipe: recipe.clone(),
        stats: NetStats::default(),
        key,
        rebuilt: false,
        healed: None,
    };
    // Checked under the lock: a concurrent build of the same network may just have finished it.
    let _lock = BuildLock::acquire(&built.dir.with_extension("lock"))?;
    crate::cache::remove_stale_temporaries(&built.dir);
    let state = manifest::check(&built.dir, &built.key, &built.files());
    if let CacheState::Damaged(why) = &state {
        tracing::warn!(
            "the cached network {} is damaged ({why}); building it again",
            recipe.name
        );
        built.healed = Some(why.clone());
    }
    if !opts.force && state == CacheState::Valid {
        progress(Progress::UpToDate);
    } else {
        let stages = if matches!(input, Input::Download(_)) {
            5
        } else {
            4
        };
        Builder::new(sumo, &built, stages, progress)?.run(input)?;
        built.rebuilt = true;
    }
    built.stats = stats::read(&built.net_file, &built.route_file)?;
    Ok(built)
}

/// Checks what [`build`] needs besides SUMO (the data file, a bbox for `--download`), so a caller
/// can report a missing file before locating or installing SUMO.
pub fn check_inputs(recipe: &Recipe, opts: &BuildOptions) -> Result<(), NetworkError> {
    resolve_input(recipe, opts).map(|_| ())
}

fn resolve_input(recipe: &Recipe, opts: &BuildOptions) -> Result<Input, NetworkError> {
    if let Some(d) = &opts.download {
        if recipe.bbox().is_none() {
            return Err(NetworkError::NoBBox {
                name: recipe.name.clone(),
            });
        }
        return Ok(Input::Download(d.clone()));
    }
    let (flag, file, options) = match &recipe.source {
        Source::Netgenerate { options } => {
            let options = options.clone();
            return Ok(Input::Net(NetInput::Generate { options }));
        }
        Source::SumoNet { file, options, .. } => ("--sumo-net-file", file, options),
        Source::Osm { file, options, .. } => ("--osm-files", file, options),
    };
    let dir = paths::data_dir(opts.data_dir.as_deref());
    let path = paths::data_file(&dir, file);
    if !path.is_file() {
        return Err(NetworkError::MissingData { path, dir });
    }
    Ok(Input::Net(NetInput::Convert {
        flag,
        file: path,
        options: options.clone(),
    }))
}

/// The hex SHA-256 of everything the build output depends on.
fn build_key(recipe: &Recipe, sumo_version: &str, input: &Input) -> Result<String, NetworkError> {
    let mut h = Sha256::new();
    h.update(format!("{BUILDER_VERSION}\nsumo {sumo_version}\n").as_bytes());
    h.update(recipe.canonical().as_bytes());
    match input {
        Input::Net(NetInput::Generate { .. }) => h.update(b"input generated\n"),
        Input::Net(NetInput::Convert { file: path, .. }) => {
            let mut f = std::fs::File::open(path).map_err(NetworkError::io(path))?;
            h.update(b"input file\n");
            std::io::copy(&mut f, &mut h).map_err(NetworkError::io(path))?;
        }
        Input::Download(_) => {
            let bbox = recipe.bbox().map(|b| b.to_osm_get()).unwrap_or_default();
            h.update(format!("input download {bbox}\n").as_bytes());
        }
    }
    Ok(hex(&h.finalize()))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// One build in progress: the stages and the files they pass along.
struct Builder<'a> {
    sumo: &'a Sumo,
    out: &'a BuiltNetwork,
    progress: &'a mut dyn FnMut(Progress),
    work: PathBuf,
    logs: PathBuf,
    trips: PathBuf,
    header: String,
    total: usize,
    index: usize,
}

impl<'a> Builder<'a> {
    fn new(
        sumo: &'a Sumo,
        out: &'a BuiltNetwork,
        total: usize,
        progress: &'a mut dyn FnMut(Progress),
    ) -> Result<Self, NetworkError> {
        let work = out.dir.join("work");
        let logs = out.dir.join("logs");
        let key_file = out.dir.join(KEY_FILE);
        if key_file.exists() {
            std::fs::remove_file(&key_file).map_err(NetworkError::io(&key_file))?;
        }
        if work.exists() {
            std::fs::remove_dir_all(&work).map_err(NetworkError::io(&work))?;
        }
        for d in [&work, &logs] {
            std::fs::create_dir_all(d).map_err(NetworkError::io(d))?;
        }
        Ok(Builder {
            header: header_comment(&out.recipe, &out.key, &sumo.version),
            trips: out.dir.join(format!("{}.trips.xml", out.recipe.name)),
            sumo,
            out,
            progress,
            work,
            logs,
            total,
            index: 0,
        })
    }

    fn run(mut self, input: Input) -> Result<(), NetworkError> {
        let net_input = match input {
            Input::Net(n) => n,
            Input::Download(d) => NetInput::Convert {
                flag: "--osm-files",
                file: self.stage(Stage::Download, "osmGet.py", |b| b.download(&d))?,
                options: self.out.recipe.download_options().to_vec(),
            },
        };
        let net_tool = match net_input {
            NetInput::Generate { .. } => "netgenerate",
            NetInput::Convert { .. } => "netconvert",
        };
        self.stage(Stage::Network, net_tool, |b| b.network(&net_input))?;
        self.stage(Stage::Trips, "randomTrips.py", Builder::trips)?;
        self.stage(Stage::Routing, "duarouter", Builder::routing)?;
        self.stage(Stage::Config, "dreamr", Builder::config)?;
        manifest::write(&self.out.dir, &self.out.key, &self.out.files())?;
        // The work directory only holds intermediates; the logs stay for diagnosis.
        std::fs::remove_dir_all(&self.work).map_err(NetworkError::io(&self.work))
    }

    fn stage<T>(
        &mut self,
        stage: Stage,
        tool: &'static str,
        f: impl FnOnce(&mut Self) -> Result<T, NetworkError>,
    ) -> Result<T, NetworkError> {
        self.index += 1;
        (self.progress)(Progress::Started {
            stage,
            tool,
            index: self.index,
            total: self.total,
        });
        let t0 = Instant::now();
        let value = f(self)?;
        (self.progress)(Progress::Finished {
            stage,
            tool,
            elapsed: t0.elapsed(),
        });
        Ok(value)
    }

    fn log(&self, stage: &str) -> PathBuf {
        self.logs.join(format!("{stage}.log"))
    }
}

/// The comment that replaces SUMO's dated header: names the recipe, key, SUMO and the licence.
fn header_comment(recipe: &Recipe, key: &str, sumo_version: &str) -> String {
    let mut c = format!(
        "built by dreamr networks from recipe {} (build key {}) with SUMO {}",
        recipe.name,
        &key[..key.len().min(16)],
        sumo_version
    );
    if let Some(a) = &recipe.attribution {
        c.push_str(". ");
        c.push_str(a);
    }
    c
}

mod manifest;
mod stages;

use manifest::CacheState;

#[cfg(test)]
mod tests {
    use super::*;

    fn generated(recipe: &Recipe) -> Input {
        let Source::Netgenerate { options } = &recipe.source else {
            panic!("grid is generated");
        };
        Input::Net(NetInput::Generate {
            options: options.clone(),
        })
    }

    #[test]
    fn build_key_follows_recipe_sumo_version_and_input() {
        let grid = Recipe::builtin("grid").unwrap();
        let key = |r: &Recipe, v: &str, i: &Input| build_key(r, v, i).unwrap();
        let base = key(&grid, "1.28.0", &generated(&grid));
        assert_eq!(base.len(), 64);
        assert_eq!(base, key(&grid, "1.28.0", &generated(&grid)));
        assert_ne!(base, key(&grid, "1.29.0", &generated(&grid)));
        let mut reseeded = grid.clone();
        reseeded.seed += 1;
        assert_ne!(base, key(&reseeded, "1.28.0", &generated(&grid)));

        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.osm.xml");
        let convert = |bytes: &str| {
            std::fs::write(&file, bytes).unwrap();
            let input = Input::Net(NetInput::Convert {
                flag: "--osm-files",
                file: file.clone(),
                options: Vec::new(),
            });
            key(&grid, "1.28.0", &input)
        };
        assert_ne!(convert("<osm/>"), convert("<osm></osm>"));
    }

    #[test]
    fn missing_data_and_download_without_bbox_are_caught_before_sumo() {
        let dir = tempfile::tempdir().unwrap();
        let opts = BuildOptions {
            data_dir: Some(dir.path().to_path_buf()),
            ..BuildOptions::default()
        };
        let sf = Recipe::builtin("sf-north").unwrap();
        let err = check_inputs(&sf, &opts).unwrap_err();
        let e = err.to_string();
        assert!(
            e.contains("sf_northeast_ncst_parking_2019.net.xml.gz"),
            "{e}"
        );
        let fix = err.fix();
        assert!(
            fix.contains("DREAMR_OSM_DIR") && fix.contains("--data-dir"),
            "{fix}"
        );
        let download = BuildOptions {
            download: Some(Download::default()),
            ..opts.clone()
        };
        assert!(check_inputs(&sf, &download).is_ok());
        let grid = Recipe::builtin("grid").unwrap();
        assert!(check_inputs(&grid, &opts).is_ok());
        let e = check_inputs(&grid, &download).unwrap_err();
        assert!(matches!(e, NetworkError::NoBBox { .. }), "{e}");
    }
}
