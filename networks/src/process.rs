//! Child tools (netconvert, randomTrips.py, duarouter, sumo) in a process group of their own,
//! ended with the parent: on an error, on Ctrl-C or SIGTERM, and when the parent is killed.
//!
//! Linux's `PR_SET_PDEATHSIG` would need `prctl` in the child between `fork` and `exec`
//! (`CommandExt::pre_exec`, unsafe), and the workspace forbids unsafe code. So each group is
//! led by a watchdog instead: a `/bin/sh` started first in a new process group, blocked
//! reading a pipe whose only writer is this process. The tool is started into the watchdog's
//! group. When this process ends the group ([`Watchdog::end_group`], or dropping the
//! watchdog) or dies in any way, SIGKILL included, the kernel closes the pipe, the watchdog's
//! `read` returns, and it kills its whole group (`kill -KILL 0`): the tool and anything the
//! tool started (randomTrips.py's own duarouter). The watchdog exists before the tool does, so
//! there is no moment at which the tool runs unwatched, and the group outlives the tool (the
//! watchdog is a member), so its id is never reused while it is signalled.
//!
//! A child in a group of its own does not get the terminal's Ctrl-C either: the parent
//! decides (`dreamr run` finishes its epoch and closes SUMO cleanly).

use std::io;
use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};

/// The leader of a process group that is killed when this process lets go of it.
#[derive(Debug)]
pub struct Watchdog {
    child: Child,
    pipe: Option<ChildStdin>,
}

impl Watchdog {
    /// Starts a watchdog in a new process group.
    pub fn start() -> io::Result<Watchdog> {
        let mut child = Command::new("/bin/sh")
            .args(["-c", "read x; kill -KILL 0"])
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()?;
        let pipe = child.stdin.take();
        Ok(Watchdog { child, pipe })
    }

    /// The group's id: give it to [`Command::process_group`] to start a child in the group.
    pub fn group(&self) -> i32 {
        self.child.id() as i32
    }

    /// Puts `cmd` into this watchdog's group (do it before spawning).
    pub fn adopt<'c>(&self, cmd: &'c mut Command) -> &'c mut Command {
        cmd.process_group(self.group())
    }

    /// Kills every process of the group and waits for the watchdog to go.
    pub fn end_group(&mut self) {
        if self.pipe.take().is_some() {
            let _ = self.child.wait();
        }
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.end_group();
    }
}

/// Spawns `cmd` into a group of its own led by a fresh watchdog; the group (the child and
/// whatever it started) is killed when the returned watchdog is dropped or this process dies.
pub fn spawn_watched(cmd: &mut Command) -> io::Result<(Child, Watchdog)> {
    let dog = Watchdog::start()?;
    let child = dog.adopt(cmd).spawn()?;
    Ok((child, dog))
}

/// How a child ended, in words: `"exited with status 1"`, `"was killed by SIGKILL"`.
///
/// ```
/// use std::os::unix::process::ExitStatusExt;
/// use std::process::ExitStatus;
/// use dreamr_networks::process::describe_exit;
/// assert_eq!(describe_exit(ExitStatus::from_raw(9)), "was killed by SIGKILL");
/// assert_eq!(describe_exit(ExitStatus::from_raw(1 << 8)), "exited with status 1");
/// ```
pub fn describe_exit(status: ExitStatus) -> String {
    if let Some(sig) = status.signal() {
        let core = if status.core_dumped() {
            " (core dumped)"
        } else {
            ""
        };
        return format!("was killed by {}{core}", signal_name(sig));
    }
    match status.code() {
        Some(0) => "exited normally".to_string(),
        Some(c) => format!("exited with status {c}"),
        None => format!("ended ({status})"),
    }
}

/// The usual name of a signal number (Linux numbering), else `signal N`.
pub fn signal_name(sig: i32) -> String {
    let name = match sig {
        1 => "SIGHUP",
        2 => "SIGINT",
        3 => "SIGQUIT",
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        14 => "SIGALRM",
        15 => "SIGTERM",
        24 => "SIGXCPU",
        25 => "SIGXFSZ",
        _ => return format!("signal {sig}"),
    };
    name.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn alive(pid: u32) -> bool {
        // A zombie (exited, not yet reaped) counts as gone.
        std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
            !s.rsplit(')')
                .next()
                .unwrap_or("")
                .trim_start()
                .starts_with('Z')
        })
    }

    #[test]
    fn dropping_the_watchdog_kills_the_child_and_its_children() {
        if !std::path::Path::new("/proc/self").exists() {
            return;
        }
        // The shell starts a grandchild; both are in the group.
        let mut cmd = Command::new("/bin/sh");
        cmd.args(["-c", "sleep 60 & echo $!; wait"])
            .stdout(Stdio::piped());
        let (mut child, dog) = spawn_watched(&mut cmd).unwrap();
        let mut line = String::new();
        io::BufRead::read_line(
            &mut io::BufReader::new(child.stdout.take().unwrap()),
            &mut line,
        )
        .unwrap();
        let grandchild: u32 = line.trim().parse().unwrap();
        assert!(alive(grandchild));
        drop(dog);
        let status = child.wait().unwrap();
        assert_eq!(describe_exit(status), "was killed by SIGKILL");
        let deadline = Instant::now() + Duration::from_secs(5);
        while alive(grandchild) {
            assert!(
                Instant::now() < deadline,
                "the grandchild outlived its group"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    #[test]
    fn exits_and_signals_are_named() {
        assert_eq!(describe_exit(ExitStatus::from_raw(0)), "exited normally");
        assert_eq!(
            describe_exit(ExitStatus::from_raw(15)),
            "was killed by SIGTERM"
        );
        assert_eq!(
            describe_exit(ExitStatus::from_raw(3 << 8)),
            "exited with status 3"
        );
        assert_eq!(signal_name(64), "signal 64");
    }
}
