//! The errors of recipe loading and network building: each names what failed, and
//! [`NetworkError::fix`] says what to do about it.

use std::path::PathBuf;

/// Everything that can go wrong between a recipe name and a ready network.
#[derive(Debug, thiserror::Error)]
pub enum NetworkError {
    /// No built-in recipe of that name.
    #[error("unknown network {name:?} (known networks: {known})")]
    UnknownNetwork {
        /// The name asked for.
        name: String,
        /// The built-in names, comma separated.
        known: String,
    },
    /// A recipe that does not parse or does not make sense.
    #[error("malformed recipe {file}: {problem}")]
    Recipe {
        /// The recipe file (or `<built-in NAME.toml>`).
        file: String,
        /// What is wrong.
        problem: String,
    },
    /// The recipe's data file is not in the data directory.
    #[error(
        "data file {} not found (data directory {})",
        .path.display(), .dir.display()
    )]
    MissingData {
        /// The file looked for.
        path: PathBuf,
        /// The data directory it was looked for in.
        dir: PathBuf,
    },
    /// `--download` for a recipe without a bounding box.
    #[error("network {name:?} has no bbox to download (only OSM-based recipes can be downloaded)")]
    NoBBox {
        /// The recipe name.
        name: String,
    },
    /// A SUMO tool failed; `lines` are its own error lines.
    #[error("{tool} {status} (its log: {}){}", .log.display(), quoted(.lines))]
    Tool {
        /// The tool (`netconvert`, `randomTrips.py`, ...).
        tool: String,
        /// How it ended, in words (`exited with status 1`, `was killed by SIGKILL`).
        status: String,
        /// The error lines it printed.
        lines: Vec<String>,
        /// The full captured output.
        log: PathBuf,
        /// The data file it read (netconvert's input), when it read one.
        input: Option<PathBuf>,
    },
    /// A SUMO tool could not be started at all.
    #[error("cannot run {tool} ({})", .program.display())]
    Spawn {
        /// The tool.
        tool: String,
        /// The program that was started.
        program: PathBuf,
        /// Why it failed.
        #[source]
        source: std::io::Error,
    },
    /// A tool succeeded but an output it should have written is missing or unreadable.
    #[error("{tool} wrote no usable {}: {problem}", .path.display())]
    BadOutput {
        /// The tool.
        tool: String,
        /// The file expected.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// Another build of the same network held its lock for too long.
    #[error("another build of this network is still running (lock {})", .path.display())]
    LockTimeout {
        /// The lock file.
        path: PathBuf,
    },
    /// Reading or writing a file of the build failed.
    #[error("{}", .path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

impl NetworkError {
    /// An [`NetworkError::Io`] for `path`.
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> NetworkError {
        let path = path.into();
        move |source| NetworkError::Io { path, source }
    }

    /// What the user can do about it.
    pub fn fix(&self) -> String {
        match self {
            NetworkError::UnknownNetwork { .. } => {
                "use a name from `dreamr networks list`, or give the path of a recipe .toml".into()
            }
            NetworkError::Recipe { .. } => {
                "correct the recipe (networks/README.md describes every key)".into()
            }
            NetworkError::MissingData { .. } => "point DREAMR_OSM_DIR or --data-dir at the directory holding it, or use --download for a recipe with a bbox".into(),
            NetworkError::NoBBox { .. } => "build it without --download".into(),
            NetworkError::Tool { tool, status, .. } if status.starts_with("was killed") => {
                format!("{tool} was stopped from outside dreamr (out of memory? killed?); build the network again")
            }
            NetworkError::Tool {
                tool,
                lines,
                log,
                input,
                ..
            } => match crate::tool::diagnose(tool, lines, input.as_deref()) {
                Some(what) => format!("{what} ({tool}'s whole output: {})", log.display()),
                None => format!(
                    "correct what {tool}'s lines above name (a recipe option, the data file); its whole output is in {}",
                    log.display()
                ),
            },
            NetworkError::Spawn { .. } => {
                "check the SUMO installation with `dreamr sumo locate` (`dreamr sumo install` makes one)".into()
            }
            NetworkError::BadOutput { path, .. } => format!(
                "build the network again with `dreamr networks build NAME --force`; the tools' logs are in {}",
                path.parent()
                    .map(|d| d.join("logs").display().to_string())
                    .unwrap_or_default()
            ),
            NetworkError::LockTimeout { path } => format!(
                "wait for the other build, or remove {} if no build runs",
                path.display()
            ),
            NetworkError::Io { .. } => {
                "check that the cache directory can be written (DREAMR_CACHE_DIR selects another)".into()
            }
        }
    }
}

/// `":\n<the lines>"`, or nothing when the tool printed none.
fn quoted(lines: &[String]) -> String {
    if lines.is_empty() {
        String::new()
    } else {
        format!(":\n{}", lines.join("\n"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tool_killed_by_a_signal_says_so_and_quotes_nothing_when_it_printed_nothing() {
        let e = NetworkError::Tool {
            tool: "netconvert".into(),
            status: "was killed by SIGKILL".into(),
            lines: Vec::new(),
            log: PathBuf::from("logs/network.log"),
            input: None,
        };
        assert_eq!(
            e.to_string(),
            "netconvert was killed by SIGKILL (its log: logs/network.log)"
        );
        assert!(e.fix().contains("build the network again"), "{}", e.fix());
    }
}
