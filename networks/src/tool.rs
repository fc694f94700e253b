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
pub(crate) fn run(
    tool: &str,
    mut cmd: Command,
    cwd: &Path,
    log: &Path,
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
}
