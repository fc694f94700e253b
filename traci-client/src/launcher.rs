//! Starting SUMO for a TraCI session: the given `sumo` (or `sumo-gui`) binary on a free port
//! (retried if SUMO cannot bind it), its output captured to a log file, a bounded number of
//! connection attempts, and SUMO's own `Error:` lines when it exits during start-up. The process
//! is killed when the [`Simulation`] is dropped, and nothing is global, so several simulations
//! can run in one process.

use crate::client::{Client, ClientError, ClientOptions};
use std::ffi::{OsStr, OsString};
use std::fs::File;
use std::net::{Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// How to start SUMO.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// The SUMO binary: a path, or a name looked up on `PATH` (default `sumo`).
    pub program: PathBuf,
    /// Environment variables set for SUMO (e.g. `SUMO_HOME`), on top of this process's.
    pub env: Vec<(OsString, OsString)>,
    /// `program` is `sumo-gui`: it gets `--start`, so it runs without waiting for a click.
    pub gui: bool,
    /// SUMO arguments, e.g. `["-c", "scenario.sumocfg"]` (the port options are added).
    pub args: Vec<OsString>,
    /// Number of TraCI clients to connect (`--num-clients`); with more than one, client `k`
    /// (0-based) gets `setOrder(k + 1)`.
    pub num_clients: u32,
    /// Where to write SUMO's stdout and stderr (default: a fresh file in the temp dir).
    pub log_path: Option<PathBuf>,
    /// Connection attempts per port before giving up.
    pub connect_attempts: u32,
    /// Pause between connection attempts.
    pub retry_delay: Duration,
    /// Ports to try when SUMO cannot bind the chosen one (another process took it first).
    pub port_attempts: u32,
    /// Options for the connected clients.
    pub client: ClientOptions,
}

impl Default for LaunchOptions {
    fn default() -> Self {
        LaunchOptions {
            program: PathBuf::from("sumo"),
            env: Vec::new(),
            gui: false,
            args: Vec::new(),
            num_clients: 1,
            log_path: None,
            connect_attempts: 200,
            retry_delay: Duration::from_millis(50),
            port_attempts: 5,
            client: ClientOptions::default(),
        }
    }
}

impl LaunchOptions {
    /// Options starting the SUMO binary `program` (a path, or a name looked up on `PATH`).
    pub fn new(program: impl Into<PathBuf>) -> Self {
        LaunchOptions {
            program: program.into(),
            ..Self::default()
        }
    }

    /// Runs the configuration file `cfg` (`-c cfg`).
    pub fn config(self, cfg: impl AsRef<Path>) -> Self {
        self.arg("-c").arg(cfg.as_ref().as_os_str())
    }

    /// Appends a SUMO argument.
    pub fn arg(mut self, a: impl Into<OsString>) -> Self {
        self.args.push(a.into());
        self
    }

    /// Sets an environment variable for SUMO.
    pub fn env(mut self, key: impl AsRef<OsStr>, value: impl AsRef<OsStr>) -> Self {
        let key = key.as_ref().to_owned();
        self.env.retain(|(k, _)| *k != key);
        self.env.push((key, value.as_ref().to_owned()));
        self
    }

    /// The command that starts `program` with `env` (the launcher adds the arguments).
    fn command(&self) -> Command {
        let mut c = Command::new(&self.program);
        c.envs(self.env.iter().map(|(k, v)| (k, v)));
        c
    }
}

/// A failure to start SUMO or to connect to it.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// The executable could not be started.
    #[error("cannot start {program}")]
    Spawn {
        /// What was started.
        program: String,
        /// Why it failed.
        source: std::io::Error,
    },
    /// The log file could not be created or read.
    #[error("sumo log {}", path.display())]
    Log {
        /// The log path.
        path: PathBuf,
        /// Why it failed.
        source: std::io::Error,
    },
    /// SUMO exited before accepting the connection.
    #[error("sumo exited during start-up ({status}){}", quoted(errors))]
    Exited {
        /// Exit status.
        status: String,
        /// SUMO's `Error:` lines (or its last lines when there were none).
        errors: Vec<String>,
        /// The full log.
        log: PathBuf,
    },
    /// SUMO kept running but never accepted a connection.
    #[error("sumo did not accept connections on port {port} after {attempts} attempts (log {})", log.display())]
    NoConnection {
        /// The port tried last.
        port: u16,
        /// Attempts made.
        attempts: u32,
        /// The full log.
        log: PathBuf,
    },
    /// Connected, but the TraCI handshake failed.
    #[error("traci handshake failed")]
    Client(#[from] ClientError),
}

/// A running SUMO process; killed on drop.
#[derive(Debug)]
pub struct SumoProcess {
    child: Child,
    port: u16,
    log: PathBuf,
}

impl SumoProcess {
    /// The TraCI port.
    pub fn port(&self) -> u16 {
        self.port
    }
    /// The log file holding SUMO's output.
    pub fn log_path(&self) -> &Path {
        &self.log
    }
    /// The OS process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }
    /// SUMO's exit status if it has exited.
    pub fn try_wait(&mut self) -> std::io::Result<Option<ExitStatus>> {
        self.child.try_wait()
    }
    /// Waits up to `timeout` for SUMO to exit on its own, then kills it.
    pub fn wait_or_kill(&mut self, timeout: Duration) -> std::io::Result<ExitStatus> {
        let step = Duration::from_millis(20);
        let mut waited = Duration::ZERO;
        while waited < timeout {
            if let Some(s) = self.child.try_wait()? {
                return Ok(s);
            }
            std::thread::sleep(step);
            waited += step;
        }
        self.kill()
    }
    /// Kills SUMO and reaps it.
    pub fn kill(&mut self) -> std::io::Result<ExitStatus> {
        if let Some(s) = self.child.try_wait()? {
            return Ok(s);
        }
        let _ = self.child.kill();
        self.child.wait()
    }
}

impl Drop for SumoProcess {
    fn drop(&mut self) {
        let _ = self.kill();
    }
}

/// A launched SUMO with its connected clients.
#[derive(Debug)]
pub struct Simulation {
    /// Connected clients, `num_clients` of them, in connection order.
    pub clients: Vec<Client>,
    /// The SUMO process (killed when dropped).
    pub process: SumoProcess,
}

impl Simulation {
    /// The first client (panics only if `clients` was emptied by hand).
    pub fn client(&mut self) -> &mut Client {
        &mut self.clients[0]
    }

    /// Closes every client and waits (up to 10 s) for SUMO to exit.
    pub fn close(mut self) -> Result<(), ClientError> {
        let mut first_err = None;
        for c in self.clients.drain(..) {
            if let Err(e) = c.close() {
                first_err.get_or_insert(e);
            }
        }
        self.process.wait_or_kill(Duration::from_secs(10))?;
        first_err.map_or(Ok(()), Err)
    }
}

/// Starts `opts.program` and connects `opts.num_clients` clients.
pub fn launch(opts: &LaunchOptions) -> Result<Simulation, LaunchError> {
    launch_with(|| opts.command(), opts)
}

/// Like [`launch`] with a caller-built command (a wrapper such as `taskset`, or a stub);
/// `make` is called once per port attempt, `opts.program` and `opts.env` are not used.
pub fn launch_with(
    make: impl Fn() -> Command,
    opts: &LaunchOptions,
) -> Result<Simulation, LaunchError> {
    let log = opts.log_path.clone().unwrap_or_else(default_log_path);
    let mut last = None;
    for _ in 0..opts.port_attempts.max(1) {
        let port = free_port().map_err(|source| LaunchError::Log {
            path: log.clone(),
            source,
        })?;
        let mut process = spawn(make(), port, &log, opts)?;
        match connect_all(&mut process, opts) {
            Ok(streams) => {
                let clients = handshake(streams, opts)?;
                return Ok(Simulation { clients, process });
            }
            Err(e @ LaunchError::Exited { .. }) if port_taken(&e) => last = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last.unwrap_or(LaunchError::NoConnection {
        port: 0,
        attempts: 0,
        log,
    }))
}

fn spawn(
    mut cmd: Command,
    port: u16,
    log: &Path,
    opts: &LaunchOptions,
) -> Result<SumoProcess, LaunchError> {
    let log_err = |source| LaunchError::Log {
        path: log.to_owned(),
        source,
    };
    let out = File::create(log).map_err(log_err)?;
    let err = out.try_clone().map_err(log_err)?;
    cmd.args(&opts.args)
        .arg("--remote-port")
        .arg(port.to_string())
        .arg("--num-clients")
        .arg(opts.num_clients.max(1).to_string());
    if opts.gui {
        cmd.arg("--start");
    }
    cmd.stdin(Stdio::null()).stdout(out).stderr(err);
    let program = cmd.get_program().to_string_lossy().into_owned();
    let child = cmd
        .spawn()
        .map_err(|source| LaunchError::Spawn { program, source })?;
    tracing::debug!(port, pid = child.id(), log = %log.display(), "started sumo");
    Ok(SumoProcess {
        child,
        port,
        log: log.to_owned(),
    })
}

/// Checks each client's version and, with several clients, gives them orders `1..=n` in
/// connection order: SUMO answers the next client only once the previous one set its order.
fn handshake(streams: Vec<TcpStream>, opts: &LaunchOptions) -> Result<Vec<Client>, LaunchError> {
    let several = streams.len() > 1;
    let mut clients = Vec::with_capacity(streams.len());
    for (k, s) in streams.into_iter().enumerate() {
        let mut c = Client::from_stream(s, &opts.client)?;
        if several {
            c.set_order(k as i32 + 1)?;
        }
        clients.push(c);
    }
    Ok(clients)
}

fn connect_all(p: &mut SumoProcess, opts: &LaunchOptions) -> Result<Vec<TcpStream>, LaunchError> {
    let addr = SocketAddr::from((Ipv4Addr::LOCALHOST, p.port));
    let mut streams = Vec::new();
    let mut attempts = 0;
    while streams.len() < opts.num_clients.max(1) as usize {
        if let Some(status) = p.try_wait().map_err(|source| LaunchError::Log {
            path: p.log.clone(),
            source,
        })? {
            return Err(exited(status, &p.log));
        }
        if attempts >= opts.connect_attempts {
            return Err(LaunchError::NoConnection {
                port: p.port,
                attempts,
                log: p.log.clone(),
            });
        }
        attempts += 1;
        match TcpStream::connect_timeout(&addr, Duration::from_secs(1)) {
            Ok(s) => streams.push(s),
            Err(_) => std::thread::sleep(opts.retry_delay),
        }
    }
    Ok(streams)
}

fn exited(status: ExitStatus, log: &Path) -> LaunchError {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    LaunchError::Exited {
        status: status.to_string(),
        errors: error_lines(&text),
        log: log.to_owned(),
    }
}

/// SUMO's `Error:` lines, or its last five lines when it printed none.
pub fn error_lines(log: &str) -> Vec<String> {
    let errors: Vec<String> = log
        .lines()
        .filter(|l| l.trim_start().starts_with("Error:"))
        .map(|l| l.trim().to_owned())
        .collect();
    if !errors.is_empty() {
        return errors;
    }
    let lines: Vec<&str> = log.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(5)..]
        .iter()
        .map(|l| l.trim().to_owned())
        .collect()
}

/// `": a | b"` for SUMO's lines, nothing when it printed none.
fn quoted(lines: &[String]) -> String {
    if lines.is_empty() {
        String::new()
    } else {
        format!(": {}", lines.join(" | "))
    }
}

fn port_taken(e: &LaunchError) -> bool {
    match e {
        LaunchError::Exited { errors, .. } => errors
            .iter()
            .any(|l| l.contains("Address already in use") || l.contains("listening socket")),
        _ => false,
    }
}

/// A port that was free a moment ago (SUMO binds it; a lost race is retried by the launcher).
fn free_port() -> std::io::Result<u16> {
    let l = TcpListener::bind((Ipv4Addr::LOCALHOST, 0))?;
    Ok(l.local_addr()?.port())
}

fn default_log_path() -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!("traci-sumo-{}-{n}.log", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_lines_prefer_sumo_errors() {
        let log =
            "Loading net...\nError: File 'x.net.xml' is not accessible.\nQuitting (on error).\n";
        assert_eq!(
            error_lines(log),
            vec!["Error: File 'x.net.xml' is not accessible."]
        );
        let log = "a\nb\nc\nd\ne\nf\n";
        assert_eq!(error_lines(log), vec!["b", "c", "d", "e", "f"]);
    }

    #[test]
    fn a_taken_port_is_recognised_from_sumo_s_message() {
        // SUMO 1.28's output when the port is already bound by someone else.
        let log = "Error: tcpip::Socket::accept() Unable to create listening socket: Address already in use\nQuitting (on error).\n";
        let e = LaunchError::Exited {
            status: "exit status: 1".into(),
            errors: error_lines(log),
            log: PathBuf::from("x.log"),
        };
        assert!(port_taken(&e));
        let other = LaunchError::Exited {
            status: "exit status: 1".into(),
            errors: error_lines("Error: No network file given.\n"),
            log: PathBuf::from("x.log"),
        };
        assert!(!port_taken(&other));
    }
}
