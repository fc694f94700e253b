//! An error as the user reads it: the cause chain once, on one line, then the fix on the last
//! line. Each library error says what failed; its `fix()` says what to do about it.

use std::error::Error as StdError;
use std::fmt;

use dreamr_bridge::session::SessionError;
use dreamr_bridge::sumo_feed::BridgeError;
use dreamr_networks::NetworkError;
use dreamr_networks::sumo::SumoError;
use dreamr_planner::episode::EpisodeError;
use dreamr_planner::feed::FeedError;
use dreamr_planner::params::ParamsError;
use dreamr_planner::policy::PolicyError;

/// A bad input found by a command's validation step, before any work: what is wrong (the
/// value and what was expected) and how to fix it.
#[derive(Debug)]
pub struct Invalid {
    /// The value and what was expected.
    pub problem: String,
    /// What to do.
    pub fix: String,
}

impl fmt::Display for Invalid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.problem)
    }
}

impl StdError for Invalid {}

/// `Err(Invalid { problem, fix })` as an anyhow error.
pub fn invalid<T>(problem: impl Into<String>, fix: impl Into<String>) -> anyhow::Result<T> {
    Err(Invalid {
        problem: problem.into(),
        fix: fix.into(),
    }
    .into())
}

/// `error: <the chain, each cause once>` and, when one is known, `fix: ...` as the last line.
pub fn report(e: &anyhow::Error) -> String {
    let mut text = format!("error: {e:#}\n");
    if let Some(fix) = fix_of(e) {
        text.push_str(&format!("fix: {fix}\n"));
    }
    text
}

/// The fix of the outermost error in the chain that knows one.
fn fix_of(e: &anyhow::Error) -> Option<String> {
    e.chain().find_map(fix_one)
}

fn fix_one(c: &(dyn StdError + 'static)) -> Option<String> {
    if let Some(e) = c.downcast_ref::<Invalid>() {
        return Some(e.fix.clone());
    }
    if let Some(e) = c.downcast_ref::<NetworkError>() {
        return Some(e.fix());
    }
    if let Some(e) = c.downcast_ref::<SumoError>() {
        return Some(e.fix());
    }
    if let Some(e) = c.downcast_ref::<BridgeError>() {
        return Some(e.fix());
    }
    if let Some(SessionError::Bridge(e)) = c.downcast_ref::<SessionError>() {
        return Some(e.fix());
    }
    if let Some(e) = c.downcast_ref::<dreamr_bridge::eta_prior::PriorError>() {
        return Some(e.fix());
    }
    if let Some(e) = c.downcast_ref::<PolicyError>() {
        return Some(e.fix());
    }
    if let Some(e) = c.downcast_ref::<ParamsError>() {
        return Some(e.fix());
    }
    if let Some(e) = c.downcast_ref::<EpisodeError>() {
        return Some(e.fix());
    }
    match c.downcast_ref::<FeedError>() {
        Some(FeedError::Episode(e)) => Some(e.fix()),
        Some(FeedError::Source(inner)) => fix_one(inner.as_ref()),
        None => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context as _;

    #[test]
    fn the_chain_is_said_once_and_the_fix_is_the_last_line() {
        let e = dreamr_planner::params::Params::from_toml_str("betass = 1\n")
            .context("planner parameters p.toml")
            .unwrap_err();
        let text = report(&e);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2, "{text}");
        assert!(
            lines[0].starts_with("error: planner parameters p.toml: line 1"),
            "{text}"
        );
        assert_eq!(lines[0].matches("unknown field").count(), 1, "{text}");
        assert!(lines[1].starts_with("fix: correct line 1"), "{text}");
    }

    #[test]
    fn an_invalid_input_gives_its_fix() {
        let e: anyhow::Error =
            invalid::<()>("--goal NaN,0 is not a position", "give finite x,y").unwrap_err();
        assert_eq!(
            report(&e),
            "error: --goal NaN,0 is not a position\nfix: give finite x,y\n"
        );
    }
}
