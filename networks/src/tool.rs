//! Running SUMO's tools with their output captured, and making their output files reproducible.
//!
//! SUMO writes a `<!-- generated on DATE by ... -->` comment with the full configuration (absolute
//! paths included) at the top of every XML file, and has no option to leave it out. The builder
//! replaces that comment with a fixed one, so the same recipe and seed give the same bytes on any
//! machine, in any directory, on any day.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::error::NetworkError;
use crate::process;

/// How many of a tool's own lines an error carries at most.
const MAX_ERROR_LINES: usize = 12;

/// Runs `cmd` (called `tool` in messages) in `cwd`, writing its stdout and stderr to `log`.
///
/// A non-zero exit is a [`NetworkError::Tool`] holding the tool's error lines.
/// `input` is the data file the tool reads, named in the error's fix when the tool's own lines
/// do not name the file they are about.
pub(crate) fn run(
    tool: &str,
    mut cmd: Command,
    cwd: &Path,
    log: &Path,
    input: Option<&Path>,
) -> Result<(), NetworkError> {
    cmd.current_dir(cwd);
    let program = PathBuf::from(cmd.get_program());
    tracing::debug!(?cmd, "running {tool}");
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let spawn_err = |source| NetworkError::Spawn {
        tool: tool.to_string(),
        program: program.clone(),
        source,
    };
    // The tool and anything it starts are killed with this process (see `process`).
    let (child, mut group) = process::spawn_watched(&mut cmd).map_err(spawn_err)?;
    let out = child.wait_with_output().map_err(spawn_err)?;
    group.end_group();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let text = format!("$ {cmd:?}\n--- stdout\n{stdout}\n--- stderr\n{stderr}");
    std::fs::write(log, text).map_err(NetworkError::io(log))?;
    if out.status.success() {
        return Ok(());
    }
    Err(NetworkError::Tool {
        tool: tool.to_string(),
        status: process::describe_exit(out.status),
        lines: error_lines(&stderr, &stdout),
        log: log.to_path_buf(),
        input: input.map(Path::to_path_buf),
    })
}

/// What to fix, in one line naming the file (or the option) and the problem, read from a failed
/// tool's error `lines`; `None` when the lines say nothing this recognises.
///
/// SUMO reports an XML error as `Error: <problem>` / ` In file '<file>'` / ` At line/column
/// L/C.`, an unknown option as `No option with the name '<name>' exists`, a bad value as
/// `While processing option '<name>':` / ` '<value>' is not a valid <type>.`
pub(crate) fn diagnose(tool: &str, lines: &[String], input: Option<&Path>) -> Option<String> {
    let message = |l: &str| l.strip_prefix("Error:").map(|m| m.trim().to_string());
    let quoted = |l: &str, prefix: &str| -> Option<String> {
        let rest = l
            .trim()
            .strip_prefix(prefix)?
            .trim_start()
            .strip_prefix('\'')?;
        Some(rest[..rest.find('\'')?].to_string())
    };
    // An XML error at a position: the file, the line/column and the `Error:` line above them.
    for (i, line) in lines.iter().enumerate() {
        let Some(file) = quoted(line, "In file") else {
            continue;
        };
        let at = lines[i + 1..]
            .iter()
            .find_map(|l| l.trim().strip_prefix("At line/column "))
            .and_then(|p| p.trim_end_matches('.').split_once('/'))
            .map(|(l, c)| format!(" at line {l}, column {c}"))
            .unwrap_or_default();
        let problem = lines[..i]
            .iter()
            .rev()
            .find_map(|l| message(l))
            .unwrap_or_else(|| "unreadable XML".to_string());
        let shown = input
            .filter(|p| {
                p.file_name()
                    .is_some_and(|n| file.ends_with(&*n.to_string_lossy()))
            })
            .map(|p| p.display().to_string())
            .unwrap_or(file);
        let cut_short =
            problem.contains("unexpected end of input") || problem.starts_with("input ended");
        return Some(if cut_short {
            format!(
                "{shown} ends{at} before its XML does ({problem}): the file is cut short; replace it with a complete copy"
            )
        } else if shown.ends_with(".gz") {
            format!(
                "{shown} is not well-formed XML once unpacked{at} ({problem}): the file is cut short or damaged; replace it with a complete copy"
            )
        } else {
            format!(
                "{shown} is not well-formed XML{at} ({problem}): correct the file or replace it with a complete copy"
            )
        });
    }
    for (i, line) in lines.iter().enumerate() {
        let text = line.trim();
        if let Some(m) = message(text) {
            if let Some(start) = m.find("Could not open ") {
                let rest = &m[start..];
                if let Some(file) = rest.split('\'').nth(1) {
                    return Some(format!(
                        "{tool} cannot open {file}: check that the file exists and can be read"
                    ));
                }
            }
        }
        if let Some(name) = text
            .find("No option with the name ")
            .and_then(|at| quoted(&text[at..], "No option with the name"))
        {
            return Some(format!(
                "{tool} has no option --{name}: correct or remove it in the recipe's options"
            ));
        }
        if let Some(name) = message(text).and_then(|m| quoted(&m, "While processing option")) {
            let why = lines
                .get(i + 1)
                .map(|l| l.trim().trim_end_matches('.'))
                .filter(|l| !l.is_empty() && !l.starts_with("Error"))
                .unwrap_or("a value it does not accept");
            return Some(format!(
                "{tool} option --{name}: {why}; correct it in the recipe's options"
            ));
        }
    }
    if tool == "osmGet.py" {
        let last = lines.last()?;
        return Some(format!(
            "osmGet.py could not fetch the bounding box ({last}): check the connection to the Overpass server, or give another with --overpass-url"
        ));
    }
    let first = lines.iter().find_map(|l| message(l))?;
    Some(match input {
        Some(file) => format!(
            "{tool} could not use {}: {first}; check that the file is what the recipe's source kind reads (raw OSM XML for `osm`, a SUMO .net.xml for `sumo-net`) and complete",
            file.display()
        ),
        None if tool == "netgenerate" => {
            format!("netgenerate: {first}; correct the recipe's source.options")
        }
        None => return None,
    })
}

/// The lines that explain a failure: SUMO's `Error:` lines with their indented continuation
/// lines, else the tail of stderr (a python traceback ends with the exception), else of stdout.
pub(crate) fn error_lines(stderr: &str, stdout: &str) -> Vec<String> {
    let mut errors = Vec::new();
    let mut in_error = false;
    for line in stderr.lines().chain(stdout.lines()) {
        if line.starts_with("Error") {
            in_error = true;
        } else if !(in_error && line.starts_with(' ') && !line.trim().is_empty()) {
            in_error = false;
            continue;
        }
        errors.push(line.trim_end().to_string());
    }
    if !errors.is_empty() {
        return tail(errors);
    }
    let source = if stderr.trim().is_empty() {
        stdout
    } else {
        stderr
    };
    tail(
        source
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.trim_end().to_string())
            .collect(),
    )
}

fn tail(mut lines: Vec<String>) -> Vec<String> {
    if lines.is_empty() {
        lines.push("(the tool printed nothing)".to_string());
    }
    let skip = lines.len().saturating_sub(MAX_ERROR_LINES);
    lines.split_off(skip)
}

/// Replaces the `<!-- generated on ... -->` header comment of an XML file written by a SUMO tool
/// with `comment` (no `--` inside), in place.
pub(crate) fn replace_header(path: &Path, tool: &str, comment: &str) -> Result<(), NetworkError> {
    let bytes = std::fs::read(path).map_err(|e| NetworkError::BadOutput {
        tool: tool.to_string(),
        path: path.to_path_buf(),
        problem: e.to_string(),
    })?;
    let out = with_header(&bytes, comment);
    std::fs::write(path, out).map_err(NetworkError::io(path))
}

/// `xml` with its generated-on comment (if any, within the first 64 KiB) replaced by `comment`;
/// anything else, including a file without that comment, comes back unchanged.
pub(crate) fn with_header(xml: &[u8], comment: &str) -> Vec<u8> {
    let head = &xml[..xml.len().min(64 * 1024)];
    let Some(start) = find(head, b"<!-- generated on") else {
        return xml.to_vec();
    };
    let Some(len) = find(&xml[start..], b"-->") else {
        return xml.to_vec();
    };
    let end = start + len + 3;
    let mut out = Vec::with_capacity(xml.len());
    out.extend_from_slice(&xml[..start]);
    out.extend_from_slice(format!("<!-- {} -->", comment.replace("--", "- -")).as_bytes());
    out.extend_from_slice(&xml[end..]);
    out
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_replaced_and_the_rest_kept() {
        let xml = b"<?xml version=\"1.0\"?>\n\n<!-- generated on 2026-01-01 by X\n<cfg a=\"/abs/path\"/>\n-->\n\n<net/>\n";
        let out = with_header(xml, "fixed -- text");
        assert_eq!(
            out,
            b"<?xml version=\"1.0\"?>\n\n<!-- fixed - - text -->\n\n<net/>\n".to_vec()
        );
    }

    #[test]
    fn file_without_header_is_unchanged() {
        let xml = b"<?xml version=\"1.0\"?>\n<net><!-- other --></net>\n";
        assert_eq!(with_header(xml, "x"), xml.to_vec());
        assert_eq!(with_header(b"", "x"), Vec::<u8>::new());
    }

    #[test]
    fn unterminated_header_is_left_alone() {
        let xml = b"<!-- generated on 2026 and never closed";
        assert_eq!(with_header(xml, "x"), xml.to_vec());
    }

    #[test]
    fn error_lines_prefer_sumo_errors_then_the_tail() {
        let stderr = "Warning: a\nError: Could not open 'x'\nQuitting (on error).\n";
        assert_eq!(error_lines(stderr, ""), vec!["Error: Could not open 'x'"]);
        let stderr =
            "Error: invalid document structure\n In file 'a.xml'\n\nWarning: w\n  indented\n";
        assert_eq!(
            error_lines(stderr, ""),
            vec!["Error: invalid document structure", " In file 'a.xml'"]
        );
        let tb = "Traceback (most recent call last):\n  File \"a.py\"\nValueError: bad\n";
        assert_eq!(
            error_lines(tb, "").last().map(String::as_str),
            Some("ValueError: bad")
        );
        assert_eq!(error_lines("", ""), vec!["(the tool printed nothing)"]);
        let many: String = (0..30).map(|i| format!("line {i}\n")).collect();
        assert_eq!(error_lines(&many, "").len(), MAX_ERROR_LINES);
    }

    fn lines(text: &str) -> Vec<String> {
        error_lines(text, "")
    }

    #[test]
    fn a_truncated_xml_file_is_named_with_its_position_and_the_fix() {
        let stderr = "Error: unexpected end of input\n In file 'area.osm'\n At line/column 6711/34.\n\nQuitting (on error).\n";
        let input = Path::new("/data/area.osm");
        let fix = diagnose("netconvert", &lines(stderr), Some(input)).expect("diagnosis");
        assert_eq!(
            fix,
            "/data/area.osm ends at line 6711, column 34 before its XML does (unexpected end of input): the file is cut short; replace it with a complete copy"
        );
        let open_tags = "Error: input ended before all started tags were ended; last tag started is 'way'\n In file 'a.osm'\n At line/column 17/5.\n";
        let fix = diagnose("netconvert", &lines(open_tags), None).expect("diagnosis");
        assert!(
            fix.starts_with("a.osm ends at line 17, column 5 before its XML does"),
            "{fix}"
        );
        let gz = "Error: equal sign expected\n In file 'a.osm.gz'\n At line/column 3/26.\n";
        let fix = diagnose("netconvert", &lines(gz), None).expect("diagnosis");
        assert!(
            fix.starts_with("a.osm.gz is not well-formed XML once unpacked at line 3, column 26 (equal sign expected)"),
            "{fix}"
        );
    }

    #[test]
    fn options_and_missing_files_are_named() {
        let unknown = "Error: On processing option '--bogus':\n No option with the name 'bogus' exists.\nError: Could not parse commandline options.\n";
        assert_eq!(
            diagnose("netconvert", &lines(unknown), None).as_deref(),
            Some("netconvert has no option --bogus: correct or remove it in the recipe's options")
        );
        let value =
            "Error: While processing option 'junctions.join':\n 'maybe' is not a valid bool.\n";
        assert_eq!(
            diagnose("netconvert", &lines(value), None).as_deref(),
            Some(
                "netconvert option --junctions.join: 'maybe' is not a valid bool; correct it in the recipe's options"
            )
        );
        let open = "Error: Could not open osm-file 'nope.osm'.\nError: No nodes loaded.\n";
        assert_eq!(
            diagnose("netconvert", &lines(open), None).as_deref(),
            Some("netconvert cannot open nope.osm: check that the file exists and can be read")
        );
        let empty = "Error: No nodes loaded.\nQuitting (on error).\n";
        let fix = diagnose("netconvert", &lines(empty), Some(Path::new("x.net.xml")));
        assert!(
            fix.as_deref().is_some_and(
                |f| f.starts_with("netconvert could not use x.net.xml: No nodes loaded.")
            ),
            "{fix:?}"
        );
        let grid = "Error: The number of nodes must be positive.\n";
        assert_eq!(
            diagnose("netgenerate", &lines(grid), None).as_deref(),
            Some(
                "netgenerate: The number of nodes must be positive.; correct the recipe's source.options"
            )
        );
        assert_eq!(
            diagnose("duarouter", &lines("Traceback\nValueError: x\n"), None),
            None
        );
    }
}
