//! A recording of the feed's TraCI traffic: every message the core had sent and SUMO's reply
//! to it, in order. The driver writes one when asked (`FeedConfig::record`); a [`Replay`]
//! feeds it back into a [`FeedCore`] without SUMO, checking that the core sends the same
//! bytes, so a run can be replayed (the benchmark, the overlap test) exactly.
//!
//! Format: the line `DREAMR-FEED-RECORDING-1`, then per message its length (u32, little
//! endian) and bytes, then its reply's length and payload.

use super::{CoreError, FeedCore, Next};
use dreamr_planner::feed::Epoch;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

const MAGIC: &[u8] = b"DREAMR-FEED-RECORDING-1\n";

/// A recording that cannot be read or replayed.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file could not be read or written.
    #[error("recording {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not a recording, or cut short.
    #[error("recording {}: {problem}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The core sent other bytes than the recorded run did at message `index`.
    #[error("replay diverged at message {index}: the core sent other bytes than the recording")]
    Diverged {
        /// The message's index (from 0).
        index: usize,
    },
    /// The core asked for more replies than the recording has.
    #[error("the recording ends after {0} messages")]
    Exhausted(usize),
    /// The core refused a recorded reply.
    #[error(transparent)]
    Core(#[from] CoreError),
}

/// Writes a recording, a message and its reply at a time.
#[derive(Debug)]
pub struct Recorder {
    out: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
}

impl Recorder {
    /// Creates the recording `path`.
    pub fn create(path: &Path) -> Result<Recorder, RecordingError> {
        let io = |source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut out = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
        out.write_all(MAGIC).map_err(io)?;
        Ok(Recorder {
            out,
            path: path.to_path_buf(),
        })
    }

    /// Appends a sent message or a reply.
    pub fn put(&mut self, bytes: &[u8]) -> Result<(), RecordingError> {
        let len = u32::try_from(bytes.len()).unwrap_or(u32::MAX).to_le_bytes();
        self.out
            .write_all(&len)
            .and_then(|()| self.out.write_all(bytes))
            .map_err(|source| RecordingError::Io {
                path: self.path.clone(),
                source,
            })
    }

    /// Flushes the file.
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        self.out.flush().map_err(|source| RecordingError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

/// A recording in memory: (sent message, reply payload) pairs in order.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The exchanges.
    pub exchanges: Vec<(Vec<u8>, Vec<u8>)>,
}

impl Recording {
    /// Reads the recording `path`.
    pub fn read(path: &Path) -> Result<Recording, RecordingError> {
        let io = |source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(io)?;
        let format = |problem: &str| RecordingError::Format {
            path: path.to_path_buf(),
            problem: problem.to_owned(),
        };
        let mut rest = bytes
            .strip_prefix(MAGIC)
            .ok_or_else(|| format("not a feed recording"))?;
        let mut next = || -> Option<Vec<u8>> {
            let (len, tail) = rest.split_first_chunk::<4>()?;
            let len = u32::from_le_bytes(*len) as usize;
            let (item, tail) = (tail.get(..len)?, tail.get(len..)?);
            rest = tail;
            Some(item.to_vec())
        };
        let mut exchanges = Vec::new();
        while let Some(sent) = next() {
            let reply = next().ok_or_else(|| format("cut short after a message"))?;
            exchanges.push((sent, reply));
        }
        if !rest.is_empty() {
            return Err(format("cut short inside a message"));
        }
        Ok(Recording { exchanges })
    }
}

/// Plays a [`Recording`] as SUMO: each message the core sends must be the recorded one, and
/// gets the recorded reply.
#[derive(Debug)]
pub struct Replay<'r> {
    rec: &'r Recording,
    next: usize,
}

impl<'r> Replay<'r> {
    /// A replay from the start.
    pub fn new(rec: &'r Recording) -> Self {
        Replay { rec, next: 0 }
    }

    /// The core sends `msg`: checked against the recording.
    pub fn send(&mut self, msg: &[u8]) -> Result<(), RecordingError> {
        match self.rec.exchanges.get(self.next) {
            Some((sent, _)) if sent == msg => Ok(()),
            Some(_) => Err(RecordingError::Diverged { index: self.next }),
            None => Err(RecordingError::Exhausted(self.next)),
        }
    }

    /// The reply to the message sent last, into `into`.
    pub fn recv(&mut self, into: &mut Vec<u8>) -> Result<(), RecordingError> {
        let (_, reply) = self
            .rec
            .exchanges
            .get(self.next)
            .ok_or(RecordingError::Exhausted(self.next))?;
        self.next += 1;
        into.clear();
        into.extend_from_slice(reply);
        Ok(())
    }

    /// Whether every exchange was played.
    pub fn done(&self) -> bool {
        self.next == self.rec.exchanges.len()
    }

    /// Runs `core` through the recording to its end (or `max_epochs` epochs), prefetching up
    /// to `prefetch` calls per chance; returns the epochs.
    pub fn run(
        &mut self,
        core: &mut FeedCore,
        max_epochs: usize,
        prefetch: usize,
    ) -> Result<Vec<Epoch>, RecordingError> {
        let mut epochs = Vec::new();
        let mut reply = Vec::new();
        while epochs.len() < max_epochs {
            match core.poll() {
                Next::Send(_, bytes) => self.send(bytes)?,
                Next::Recv(_) => {
                    self.recv(&mut reply)?;
                    core.handle(&mut reply)?;
                }
                Next::Work => core.work(),
                Next::Prefetch => for _ in (0..prefetch).take_while(|_| core.prefetch()) {},
                Next::Epoch(e) => epochs.push(e),
                Next::Idle => {
                    if self.done() || !core.begin_epoch() {
                        break;
                    }
                }
            }
        }
        Ok(epochs)
    }
}
