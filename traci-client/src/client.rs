//! The blocking TraCI client: owns the TCP stream, writes each message with one `write_all`,
//! reads replies with timeouts and hands them to the `proto` decoders. After an IO failure or a
//! timeout the client refuses further use instead of reading a half-received message.

use crate::batch::{Batch, BatchReply, Entry, Handle, Kind, decode_commands, decode_reply};
use crate::proto::constants as c;
use crate::proto::frame::{self, DEFAULT_MAX_MESSAGE, payload_len};
use crate::proto::response::{read_status, read_version};
use crate::proto::typed::{Domain, Var, VarError, VarType};
use crate::proto::{Column, ProtoError, Reader, SubscriptionResults, TableView, request};
use std::cell::Cell;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

/// Connection settings.
#[derive(Debug, Clone)]
pub struct ClientOptions {
    /// Read and write timeout per message (a step of a large scenario stays far below it).
    pub timeout: Duration,
    /// Largest accepted reply.
    pub max_message: usize,
}

impl Default for ClientOptions {
    fn default() -> Self {
        ClientOptions {
            timeout: Duration::from_secs(60),
            max_message: DEFAULT_MAX_MESSAGE,
        }
    }
}

/// A client-level failure.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The socket failed.
    #[error("traci io error")]
    Io(#[from] std::io::Error),
    /// SUMO did not answer in time.
    #[error("no reply from sumo within {0:?}")]
    Timeout(Duration),
    /// SUMO closed the connection (it exited or was killed).
    #[error("sumo closed the connection")]
    Closed,
    /// An earlier failure left the stream mid-message; the client cannot be used any more.
    #[error("connection unusable after an earlier error")]
    Broken,
    /// SUMO's reply could not be decoded.
    #[error("traci protocol error")]
    Proto(#[from] ProtoError),
    /// SUMO answered the command with an error.
    #[error("sumo rejected command 0x{cmd:02x}: {message}")]
    Sumo {
        /// Command id.
        cmd: u8,
        /// SUMO's error text.
        message: String,
    },
    /// A call out of order with a pipelined step or batch ([`Client::send_step`] /
    /// [`Client::recv_step`], [`Client::send_batch`] / [`Client::recv_batch`]): a command while
    /// a reply is unread, or a receive without a send.
    #[error("traci call out of order: {0}")]
    StepOrder(&'static str),
    /// The server speaks another TraCI API version.
    #[error(
        "traci api version mismatch: client speaks {expected}, server ({server}) speaks {found}"
    )]
    VersionMismatch {
        /// Our version.
        expected: i32,
        /// The server's version.
        found: i32,
        /// The server's identification string.
        server: String,
    },
}

/// Key of one of our subscriptions, to find its result in [`SubscriptionResults`].
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct SubscriptionKey {
    /// Response command id.
    pub response: u8,
    /// Subscribed object id.
    pub object: String,
}

impl SubscriptionKey {
    /// This subscription's result in `results`, if SUMO sent one.
    pub fn find<'r>(
        &self,
        results: &'r SubscriptionResults,
    ) -> Option<crate::proto::SubscriptionView<'r>> {
        results.find(self.response, &self.object)
    }

    /// This subscription's fast-path table in `results` (see
    /// [`Client::subscribe_all_vehicles_table`]), if SUMO sent it and it decoded.
    pub fn table<'r>(&self, results: &'r SubscriptionResults) -> Option<TableView<'r>> {
        results.table(self.response, &self.object)
    }
}

/// The answer to [`Client::step_with`]: the batch's results and the step's subscription results.
#[derive(Debug, Clone, Copy)]
pub struct StepReply<'c> {
    /// Answers to the commands queued before the step.
    pub batch: BatchReply<'c>,
    /// Subscription results of the step.
    pub results: &'c SubscriptionResults,
}

/// A blocking TraCI connection to one SUMO.
#[derive(Debug)]
pub struct Client {
    stream: TcpStream,
    opts: ClientOptions,
    wbuf: Vec<u8>,
    rbuf: Vec<u8>,
    single: Batch,
    entries: Vec<Entry>,
    results: SubscriptionResults,
    /// Cells: [`Client::send_step`] writes through `&self`, so that a caller can send the next
    /// step while it still reads the last step's results.
    broken: Cell<bool>,
    server: String,
    /// Time spent writing requests and waiting for and reading replies.
    io_wait: Cell<Duration>,
    /// A `simulationStep` was sent by [`Client::send_step`] and its reply is not read yet.
    step_sent: Cell<bool>,
    /// A batch was sent by [`Client::send_batch`] and its reply is not read yet.
    batch_sent: Cell<bool>,
    /// A message was sent by [`Client::send_message`] and its reply is not read yet.
    message_sent: Cell<bool>,
    /// Time a request was outstanding at SUMO (see [`Client::sumo_busy`]), and when the
    /// pending step was sent.
    busy: Cell<Duration>,
    sent_at: Cell<Option<Instant>>,
}

impl Client {
    /// Connects to `addr` and checks the API version.
    pub fn connect(addr: SocketAddr, opts: &ClientOptions) -> Result<Client, ClientError> {
        let stream = TcpStream::connect_timeout(&addr, opts.timeout)?;
        Self::from_stream(stream, opts)
    }

    /// Wraps a connected stream: sets TCP_NODELAY and timeouts, then checks the API version.
    pub fn from_stream(stream: TcpStream, opts: &ClientOptions) -> Result<Client, ClientError> {
        stream.set_nodelay(true)?;
        stream.set_read_timeout(Some(opts.timeout))?;
        stream.set_write_timeout(Some(opts.timeout))?;
        let mut client = Client {
            stream,
            opts: opts.clone(),
            wbuf: Vec::with_capacity(64),
            rbuf: Vec::with_capacity(4096),
            single: Batch::new(),
            entries: Vec::new(),
            results: SubscriptionResults::new(),
            broken: Cell::new(false),
            server: String::new(),
            io_wait: Cell::new(Duration::ZERO),
            step_sent: Cell::new(false),
            batch_sent: Cell::new(false),
            message_sent: Cell::new(false),
            busy: Cell::new(Duration::ZERO),
            sent_at: Cell::new(None),
        };
        let (api, server) = client.version()?;
        if api != c::TRACI_VERSION {
            return Err(ClientError::VersionMismatch {
                expected: c::TRACI_VERSION,
                found: api,
                server,
            });
        }
        client.server = server;
        Ok(client)
    }

    /// The server's identification string, e.g. `"SUMO 1.28.0"`.
    pub fn server(&self) -> &str {
        &self.server
    }

    /// Total time this client spent in socket writes and reads (sending requests, waiting for
    /// SUMO's answers, receiving them) since it connected. What a caller measures around a call
    /// minus the growth of this is the client's own CPU time (encoding and decoding).
    pub fn io_wait(&self) -> Duration {
        self.io_wait.get()
    }

    /// Total time a request of this client was outstanding at SUMO, from the start of its
    /// write to the end of its reply's read. For a round trip this is its [`Client::io_wait`];
    /// for a step sent by [`Client::send_step`] it runs until [`Client::recv_step`] has read
    /// the reply, so what the caller did meanwhile is in it: what a caller measures around a
    /// call minus the growth of this is the time SUMO waited for the caller.
    pub fn sumo_busy(&self) -> Duration {
        self.busy.get()
    }

    /// Runs one socket operation: refused on a broken client, timed into `io_wait`, and any
    /// failure breaks the client (the stream may be mid-message).
    fn io<T>(&self, op: impl FnOnce() -> Result<T, ClientError>) -> Result<T, ClientError> {
        if self.broken.get() {
            return Err(ClientError::Broken);
        }
        let clock = Instant::now();
        let res = op();
        self.io_wait.set(self.io_wait.get() + clock.elapsed());
        if res.is_err() {
            self.broken.set(true);
        }
        res
    }

    /// Whether a step, batch or message was sent ahead and its reply is not read yet.
    fn reply_pending(&self) -> bool {
        self.step_sent.get() || self.batch_sent.get() || self.message_sent.get()
    }

    /// Sends `msg` (already framed) and reads the reply payload into `rbuf`.
    fn round_trip(&mut self, msg: &[u8]) -> Result<(), ClientError> {
        if self.reply_pending() {
            return Err(ClientError::StepOrder(
                "a command while a step's or batch's reply is unread",
            ));
        }
        let t = self.opts.timeout;
        let clock = Instant::now();
        let res = self
            .io(|| (&self.stream).write_all(msg).map_err(|e| io_error(e, t)))
            .and_then(|()| self.receive());
        self.busy.set(self.busy.get() + clock.elapsed());
        res
    }

    /// Reads one reply payload into `rbuf`.
    fn receive(&mut self) -> Result<(), ClientError> {
        if self.broken.get() {
            return Err(ClientError::Broken);
        }
        let clock = Instant::now();
        let res = self.read_reply();
        self.io_wait.set(self.io_wait.get() + clock.elapsed());
        if res.is_err() {
            self.broken.set(true);
        }
        res
    }

    fn read_reply(&mut self) -> Result<(), ClientError> {
        let t = self.opts.timeout;
        let mut prefix = [0u8; 4];
        self.stream
            .read_exact(&mut prefix)
            .map_err(|e| io_error(e, t))?;
        let len = payload_len(prefix, self.opts.max_message)?;
        self.rbuf.clear();
        // `take` + `read_to_end` grows the buffer only as bytes arrive, so a hostile prefix
        // below the cap still cannot make us allocate more than was actually sent.
        let got = (&mut self.stream)
            .take(len as u64)
            .read_to_end(&mut self.rbuf)
            .map_err(|e| io_error(e, t))?;
        if got < len {
            return Err(ClientError::Closed);
        }
        Ok(())
    }

    fn simple(&mut self, cmd: u8, encode: impl FnOnce(&mut Vec<u8>)) -> Result<(), ClientError> {
        let mut w = std::mem::take(&mut self.wbuf);
        frame::begin_message(&mut w);
        encode(&mut w);
        frame::finish_message(&mut w);
        let res = self.round_trip(&w);
        self.wbuf = w;
        res?;
        let mut r = Reader::new(&self.rbuf);
        let st = read_status(&mut r, cmd)?;
        if !st.is_ok() {
            return Err(ClientError::Sumo {
                cmd,
                message: st.description.to_owned(),
            });
        }
        Ok(())
    }

    /// `getVersion`: API version and server string.
    pub fn version(&mut self) -> Result<(i32, String), ClientError> {
        self.simple(c::CMD_GETVERSION, request::get_version)?;
        let mut r = Reader::new(&self.rbuf);
        read_status(&mut r, c::CMD_GETVERSION)?;
        let (api, name) = read_version(&mut r)?;
        Ok((api, name.to_owned()))
    }

    /// `setOrder(order)`: required first call of each client when SUMO has several.
    pub fn set_order(&mut self, order: i32) -> Result<(), ClientError> {
        self.simple(c::CMD_SETORDER, |w| request::set_order(w, order))
    }

    /// `load(args)`: restarts the simulation with new SUMO arguments (single client only).
    pub fn load<S: AsRef<str>>(&mut self, args: &[S]) -> Result<(), ClientError> {
        self.simple(c::CMD_LOAD, |w| request::load(w, args))
    }

    /// `simulationStep(target)` (0 = one step); returns this step's subscription results.
    pub fn simulation_step(&mut self, target: f64) -> Result<&SubscriptionResults, ClientError> {
        self.simple(c::CMD_SIMSTEP, |w| request::simulation_step(w, target))?;
        self.decode_step_reply()
    }

    /// Sends `simulationStep(target)` without waiting for its reply, which
    /// [`Client::recv_step`] reads. Takes `&self`, so the caller may still be reading the last
    /// step's results meanwhile: SUMO steps while the caller works. Any other command before
    /// that receive is refused ([`ClientError::StepOrder`]), since SUMO answers in order.
    pub fn send_step(&self, target: f64) -> Result<(), ClientError> {
        if self.reply_pending() {
            return Err(ClientError::StepOrder(
                "a step sent while another reply is unread",
            ));
        }
        let mut w = Vec::with_capacity(32);
        frame::begin_message(&mut w);
        request::simulation_step(&mut w, target);
        frame::finish_message(&mut w);
        let t = self.opts.timeout;
        self.sent_at.set(Some(Instant::now()));
        self.io(|| (&self.stream).write_all(&w).map_err(|e| io_error(e, t)))?;
        self.step_sent.set(true);
        Ok(())
    }

    /// The reply of the step [`Client::send_step`] sent: that step's subscription results,
    /// the same as [`Client::simulation_step`] returns.
    pub fn recv_step(&mut self) -> Result<&SubscriptionResults, ClientError> {
        if !self.step_sent.get() {
            return Err(ClientError::StepOrder(
                "a step's reply received without a step sent",
            ));
        }
        self.step_sent.set(false);
        let res = self.receive();
        if let Some(at) = self.sent_at.take() {
            self.busy.set(self.busy.get() + at.elapsed());
        }
        res?;
        self.decode_step_reply()
    }

    /// Decodes the step reply in `rbuf` into `results`.
    fn decode_step_reply(&mut self) -> Result<&SubscriptionResults, ClientError> {
        let mut r = Reader::new(&self.rbuf);
        read_status(&mut r, c::CMD_SIMSTEP)?;
        let at = r.position();
        self.results.decode_step(&mut self.rbuf, at)?;
        Ok(&self.results)
    }

    /// The subscription results of the last step.
    pub fn results(&self) -> &SubscriptionResults {
        &self.results
    }

    /// `close`: ends this client's session (SUMO exits when its last client closes).
    pub fn close(mut self) -> Result<(), ClientError> {
        self.simple(c::CMD_CLOSE, request::close)
    }

    /// Sends a batch as one message and decodes every answer.
    pub fn execute(&mut self, batch: &mut Batch) -> Result<BatchReply<'_>, ClientError> {
        if batch.is_empty() {
            self.entries.clear();
            return Ok(BatchReply {
                buf: &self.rbuf,
                entries: &self.entries,
            });
        }
        self.round_trip(batch.message())?;
        decode_reply(batch, &self.rbuf, &mut self.entries)?;
        Ok(BatchReply {
            buf: &self.rbuf,
            entries: &self.entries,
        })
    }

    /// Sends `batch` without waiting for its answers, which [`Client::recv_batch`] reads (as
    /// [`Client::send_step`] for a step: the caller works while SUMO answers). An empty batch
    /// sends nothing.
    pub fn send_batch(&self, batch: &mut Batch) -> Result<(), ClientError> {
        if self.reply_pending() {
            return Err(ClientError::StepOrder(
                "a batch sent while another reply is unread",
            ));
        }
        if !batch.is_empty() {
            let t = self.opts.timeout;
            let msg = batch.message();
            self.sent_at.set(Some(Instant::now()));
            self.io(|| (&self.stream).write_all(msg).map_err(|e| io_error(e, t)))?;
        }
        self.batch_sent.set(true);
        Ok(())
    }

    /// Whether the reply to the step or batch sent ahead has begun to arrive (SUMO answers a
    /// message only once it has run all of it, so then SUMO is done with it). A caller working
    /// while SUMO answers polls this to stop handing SUMO's idle time to its own work. `false`
    /// when nothing was sent ahead; `true` when the socket cannot be polled (stop overlapping).
    pub fn reply_arrived(&self) -> bool {
        if !self.reply_pending() {
            return false;
        }
        if self.stream.set_nonblocking(true).is_err() {
            return true;
        }
        let arrived = !matches!(
            self.stream.peek(&mut [0u8; 1]),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock
        );
        // Blocking again, or the next read would fail with WouldBlock.
        if self.stream.set_nonblocking(false).is_err() {
            self.broken.set(true);
        }
        arrived
    }

    /// Sends `msg`, a whole framed message (a [`Batch::message`], or commands framed with
    /// [`crate::proto::frame`]), without waiting for its reply, which [`Client::recv_reply`]
    /// reads: for a caller that encodes and decodes with [`crate::proto`] itself (a sans-IO
    /// core), the client is then only the socket. As [`Client::send_step`], nothing else may
    /// be sent before the reply is read.
    pub fn send_message(&self, msg: &[u8]) -> Result<(), ClientError> {
        if self.reply_pending() {
            return Err(ClientError::StepOrder(
                "a message sent while another reply is unread",
            ));
        }
        let t = self.opts.timeout;
        self.sent_at.set(Some(Instant::now()));
        self.io(|| (&self.stream).write_all(msg).map_err(|e| io_error(e, t)))?;
        self.message_sent.set(true);
        Ok(())
    }

    /// Reads the reply to the message sent by [`Client::send_message`]: its payload (the bytes
    /// after the length prefix) is swapped into `into`, whose old buffer the client keeps for
    /// the next reply (no copy, no allocation once warm).
    pub fn recv_reply(&mut self, into: &mut Vec<u8>) -> Result<(), ClientError> {
        if !self.message_sent.get() {
            return Err(ClientError::StepOrder(
                "a reply received without a message sent",
            ));
        }
        self.message_sent.set(false);
        let res = self.receive();
        if let Some(at) = self.sent_at.take() {
            self.busy.set(self.busy.get() + at.elapsed());
        }
        res?;
        std::mem::swap(&mut self.rbuf, into);
        Ok(())
    }

    /// The answers to `batch`, sent by [`Client::send_batch`].
    pub fn recv_batch(&mut self, batch: &Batch) -> Result<BatchReply<'_>, ClientError> {
        if !self.batch_sent.get() {
            return Err(ClientError::StepOrder(
                "a batch's reply received without a batch sent",
            ));
        }
        self.batch_sent.set(false);
        self.entries.clear();
        if !batch.is_empty() {
            let res = self.receive();
            if let Some(at) = self.sent_at.take() {
                self.busy.set(self.busy.get() + at.elapsed());
            }
            res?;
            decode_reply(batch, &self.rbuf, &mut self.entries)?;
        }
        Ok(BatchReply {
            buf: &self.rbuf,
            entries: &self.entries,
        })
    }

    /// Sends `batch` and `simulationStep(target)` as one message: the batch's answers and the
    /// step's subscription results arrive in one round trip. Subscriptions queued in the batch
    /// (e.g. for vehicles that departed in the previous step) report from this step on.
    /// The batch always sees the state before the step: SUMO 1.28 defers a `simulationStep` to
    /// the end of its message (verified: `[step, getTime]` is answered `getTime` first, with the
    /// old time), so post-step values only come through subscriptions.
    pub fn step_with(
        &mut self,
        batch: &mut Batch,
        target: f64,
    ) -> Result<StepReply<'_>, ClientError> {
        batch.message();
        let at = batch.buf.len();
        request::simulation_step(&mut batch.buf, target);
        crate::proto::frame::finish_message(&mut batch.buf);
        let sent = self.round_trip(&batch.buf);
        batch.buf.truncate(at);
        sent?;
        let after = {
            let mut r = decode_commands(batch, &self.rbuf, &mut self.entries)?;
            let st = read_status(&mut r, c::CMD_SIMSTEP)?;
            if !st.is_ok() {
                return Err(ClientError::Sumo {
                    cmd: c::CMD_SIMSTEP,
                    message: st.description.to_owned(),
                });
            }
            r.position()
        };
        for (kind, entry) in batch.kinds.iter().zip(&self.entries) {
            if let (Kind::Subscribe { response, on, .. }, Entry::Done) = (kind, entry) {
                let id = batch.object_of(kind);
                if *on {
                    self.results.register(*response, id);
                } else {
                    self.results.unregister(*response, id);
                }
            }
        }
        self.results.decode_step(&mut self.rbuf, after)?;
        Ok(StepReply {
            batch: BatchReply {
                buf: self.results.raw(),
                entries: &self.entries,
            },
            results: &self.results,
        })
    }

    /// Forgets one of our subscriptions (e.g. of a vehicle that arrived, which SUMO drops
    /// itself), so its key no longer counts as ours.
    pub fn forget(&mut self, key: &SubscriptionKey) {
        self.results.unregister(key.response, &key.object);
    }

    /// Runs a one-command batch built by `build` and returns its owned result.
    pub fn one<T: VarType>(
        &mut self,
        build: impl FnOnce(&mut Batch) -> Handle<T>,
    ) -> Result<T::Owned, ClientError> {
        let mut b = std::mem::take(&mut self.single);
        b.clear();
        let h = build(&mut b);
        let res = self
            .execute(&mut b)
            .and_then(|r| r.owned(h).map_err(|e| command_error(&b, e)));
        self.single = b;
        res
    }

    /// Runs a one-command SET batch built by `build`.
    pub fn one_set(
        &mut self,
        build: impl FnOnce(&mut Batch) -> Handle<()>,
    ) -> Result<(), ClientError> {
        let mut b = std::mem::take(&mut self.single);
        b.clear();
        let h = build(&mut b);
        let res = self
            .execute(&mut b)
            .and_then(|r| r.status(h).map_err(|e| command_error(&b, e)));
        self.single = b;
        res
    }

    /// GETs one variable: `client.get(vars::vehicle::SPEED, "v0")`.
    pub fn get<T: VarType>(&mut self, var: Var<T>, id: &str) -> Result<T::Owned, ClientError> {
        self.one(|b| b.get(var, id))
    }

    /// Subscribes to `vars` of `id` in `domain`; results arrive with every step.
    pub fn subscribe(
        &mut self,
        domain: Domain,
        id: &str,
        vars: &[u8],
    ) -> Result<SubscriptionKey, ClientError> {
        let (b, e) = (request::SUBSCRIBE_BEGIN, request::SUBSCRIBE_END);
        self.subscribe_raw(
            domain.subscribe,
            domain.subscribe_response,
            id,
            !vars.is_empty(),
            |w| request::subscribe(w, domain, id, vars, b, e),
        )
    }

    /// Context subscription: `vars` of every `target` object within `range` metres of `id`.
    pub fn subscribe_context(
        &mut self,
        domain: Domain,
        id: &str,
        target: Domain,
        range: f64,
        vars: &[u8],
    ) -> Result<SubscriptionKey, ClientError> {
        let (b, e) = (request::SUBSCRIBE_BEGIN, request::SUBSCRIBE_END);
        self.subscribe_raw(
            domain.context,
            domain.context_response,
            id,
            !vars.is_empty(),
            |w| request::subscribe_context(w, domain, id, target, range, vars, b, e),
        )
    }

    /// Subscribes to `vars` of every vehicle in the network (a simulation context subscription).
    pub fn subscribe_all_vehicles(&mut self, vars: &[u8]) -> Result<SubscriptionKey, ClientError> {
        self.subscribe_context(Domain::SIMULATION, "", Domain::VEHICLE, ALL_RANGE, vars)
    }

    /// Subscribes to `columns` of every vehicle in the network and decodes each step's result
    /// through the typed fast path (columns of values, strings as unvalidated byte ranges):
    /// read it with [`SubscriptionKey::table`] after [`Self::simulation_step`].
    ///
    /// ```no_run
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use traci_client::proto::Column;
    /// use traci_client::vars::vehicle;
    /// let opts = traci_client::LaunchOptions::new("sumo").config("scenario.sumocfg");
    /// let mut sim = traci_client::launch(&opts)?;
    /// let client = sim.client();
    /// let key = client.subscribe_all_vehicles_table(&[Column::of(vehicle::SPEED)])?;
    /// let res = client.simulation_step(0.0)?;
    /// if let Some(t) = key.table(res) {
    ///     let speeds = t.doubles(vehicle::SPEED).unwrap_or(&[]);
    ///     for (row, v) in speeds.iter().enumerate() {
    ///         println!("{:?}: {v} m/s", t.ids().str(row));
    ///     }
    /// }
    /// # Ok(()) }
    /// ```
    pub fn subscribe_all_vehicles_table(
        &mut self,
        columns: &[Column],
    ) -> Result<SubscriptionKey, ClientError> {
        let vars: Vec<u8> = columns.iter().map(|k| k.var).collect();
        let key = self.subscribe_all_vehicles(&vars)?;
        if !vars.is_empty() {
            self.results
                .register_table(key.response, &key.object, columns);
        }
        Ok(key)
    }

    fn subscribe_raw(
        &mut self,
        cmd: u8,
        response: u8,
        id: &str,
        on: bool,
        enc: impl FnOnce(&mut Vec<u8>),
    ) -> Result<SubscriptionKey, ClientError> {
        self.simple(cmd, enc)?;
        let mut r = Reader::new(&self.rbuf);
        read_status(&mut r, cmd)?;
        if on {
            // The immediate result is checked for its id; values arrive with the next step.
            let answer = frame::read_command(&mut r)?;
            if answer.id != response {
                return Err(ProtoError::UnexpectedCommand {
                    expected: response,
                    found: answer.id,
                }
                .into());
            }
            self.results.register(response, id);
        } else {
            self.results.unregister(response, id);
        }
        Ok(SubscriptionKey {
            response,
            object: id.to_owned(),
        })
    }
}

/// Context range covering any network (10^9 m), for the all-vehicles simulation context
/// subscription.
pub const ALL_RANGE: f64 = 1e9;

fn command_error(b: &Batch, e: VarError) -> ClientError {
    let cmd = b.kinds.first().map_or(0, |k| k.cmd());
    match e {
        VarError::Sumo(message) => ClientError::Sumo { cmd, message },
        VarError::Proto(p) => ClientError::Proto(p),
        VarError::Missing(v) => ClientError::Proto(ProtoError::UnexpectedCommand {
            expected: v,
            found: 0,
        }),
    }
}

fn io_error(e: std::io::Error, timeout: Duration) -> ClientError {
    use std::io::ErrorKind as K;
    match e.kind() {
        K::WouldBlock | K::TimedOut => ClientError::Timeout(timeout),
        K::UnexpectedEof | K::ConnectionReset | K::ConnectionAborted | K::BrokenPipe => {
            ClientError::Closed
        }
        _ => ClientError::Io(e),
    }
}
