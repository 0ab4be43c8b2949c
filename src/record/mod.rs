//! `run.mcap`: a recording of the run in the MCAP format with Foxglove's message schemas
//! (protobuf), which Foxglove and Rerun open as it is. Tick `t` is logged at `t × 100 ms`.
//!
//! Each process of a run records what only it knows into a part file beside the others (the
//! world: the floor's cleaning state, the robots, coverage and learning rounds; the broker:
//! the radio links; each agent: its believed map in its own frame and its goal); the launcher
//! merges the parts into `run.mcap`, in time order, and adds the alignment events it checks
//! against the truth. The in-process engine writes the same topics into one file directly.
//! [`scene`] turns the cores' values into messages, with no I/O.

pub mod roles;
pub mod scene;

use anyhow::{Context, Result};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Simulated nanoseconds per tick: Foxglove plays ten ticks a second at 1×.
pub const TICK_NS: u64 = 100_000_000;

/// A channel's schema as the file names it.
#[derive(Clone, Debug)]
pub struct SchemaSpec {
    /// Its name, e.g. `foxglove.Grid`.
    pub name: String,
    /// `protobuf` or `jsonschema`.
    pub encoding: String,
    /// The schema itself.
    pub data: Vec<u8>,
    /// The messages' encoding: `protobuf` or `json`.
    pub message_encoding: String,
}

impl SchemaSpec {
    /// The schema of a Foxglove message type.
    pub fn of<T: foxglove::Encode>() -> SchemaSpec {
        let s = T::get_schema().expect("Foxglove's message types have schemas");
        SchemaSpec {
            name: s.name,
            encoding: s.encoding,
            data: s.data.into_owned(),
            message_encoding: T::get_message_encoding(),
        }
    }

    /// A JSON message type described by a JSON schema.
    pub fn json(name: &str, schema: &serde_json::Value) -> SchemaSpec {
        SchemaSpec {
            name: name.to_string(),
            encoding: "jsonschema".into(),
            data: schema.to_string().into_bytes(),
            message_encoding: "json".into(),
        }
    }
}

/// An MCAP file being written.
pub struct Recorder {
    w: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    channels: HashMap<String, u16>,
    sequence: u32,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Creates (or replaces) the file at `path`.
    pub fn create(path: &Path) -> Result<Recorder> {
        let file = robowire_proto::files::create_nofollow(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        // zstd in the calling thread at its fastest level: a run has one recorder per process,
        // and worker threads per recorder would crowd the cores the robots need.
        let opts = mcap::WriteOptions::new()
            .compression_threads(0)
            .compression_level(1)
            .profile("")
            .library(format!("robowire {}", env!("CARGO_PKG_VERSION")));
        let w = opts
            .create(BufWriter::new(file))
            .with_context(|| format!("{}: cannot start the recording", path.display()))?;
        Ok(Recorder {
            w,
            path: path.to_path_buf(),
            channels: HashMap::new(),
            sequence: 0,
        })
    }

    fn channel(&mut self, topic: &str, spec: &SchemaSpec) -> Result<u16> {
        if let Some(id) = self.channels.get(topic) {
            return Ok(*id);
        }
        let schema = self.w.add_schema(&spec.name, &spec.encoding, &spec.data)?;
        let id = self
            .w
            .add_channel(schema, topic, &spec.message_encoding, &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// Writes `data`, already encoded as `spec` says, on `topic` at `log_time` (ns).
    pub fn write(
        &mut self,
        topic: &str,
        spec: &SchemaSpec,
        log_time: u64,
        data: &[u8],
    ) -> Result<()> {
        let channel_id = self.channel(topic, spec)?;
        self.write_to(channel_id, topic, log_time, data)
    }

    fn write_to(&mut self, channel_id: u16, topic: &str, log_time: u64, data: &[u8]) -> Result<()> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.w
            .write_to_known_channel(&header, data)
            .with_context(|| format!("{}: cannot write {topic}", self.path.display()))
    }

    /// Logs a Foxglove message on `topic` at tick `tick`.
    pub fn log<T: foxglove::Encode>(&mut self, topic: &str, tick: u64, msg: &T) -> Result<()> {
        let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
        msg.encode(&mut buf)
            .map_err(|e| anyhow::anyhow!("{topic}: cannot encode: {e}"))?;
        if !self.channels.contains_key(topic) {
            // The schema (a descriptor of some kilobytes) is built once per channel.
            self.channel(topic, &SchemaSpec::of::<T>())?;
        }
        let id = self.channels[topic];
        self.write_to(id, topic, tick * TICK_NS, &buf)
    }

    /// Logs a JSON message of schema `spec` on `topic` at tick `tick`.
    pub fn log_json(
        &mut self,
        topic: &str,
        spec: &SchemaSpec,
        tick: u64,
        v: &serde_json::Value,
    ) -> Result<()> {
        self.write(topic, spec, tick * TICK_NS, v.to_string().as_bytes())
    }

    /// Closes the file (writes its summary and index).
    pub fn finish(mut self) -> Result<()> {
        self.w
            .finish()
            .with_context(|| format!("{}: cannot finish the recording", self.path.display()))?;
        Ok(())
    }
}

/// Copies every message of the part files `parts` (each in time order) into `rec`, in time
/// order across them (ties: the order of `parts`). A part that is missing (its process died
/// before it wrote one) is left out, one cut short (a killed process) is kept up to where it
/// breaks; each is said in the result: `(messages copied, what was wrong with which part)`.
pub fn merge(parts: &[PathBuf], rec: &mut Recorder) -> Result<(u64, Vec<String>)> {
    let mut bad = Vec::new();
    let mut all: Vec<(u64, usize, String, SchemaSpec, Vec<u8>)> = Vec::new();
    for (k, part) in parts.iter().enumerate() {
        let Ok(bytes) = std::fs::read(part) else {
            bad.push(format!("{} is missing: left out", part.display()));
            continue;
        };
        let stream = match mcap::MessageStream::new(&bytes) {
            Ok(s) => s,
            Err(e) => {
                bad.push(format!("{} is not MCAP ({e}): left out", part.display()));
                continue;
            }
        };
        for m in stream {
            let m = match m {
                Ok(m) => m,
                Err(e) => {
                    bad.push(format!(
                        "{} is cut short ({e}): its messages up to there are kept",
                        part.display()
                    ));
                    break;
                }
            };
            let spec = m.channel.schema.as_ref().map_or_else(
                || SchemaSpec::json("", &serde_json::Value::Null),
                |s| SchemaSpec {
                    name: s.name.clone(),
                    encoding: s.encoding.clone(),
                    data: s.data.to_vec(),
                    message_encoding: m.channel.message_encoding.clone(),
                },
            );
            all.push((
                m.log_time,
                k,
                m.channel.topic.clone(),
                spec,
                m.data.into_owned(),
            ));
        }
    }
    all.sort_by_key(|(t, k, ..)| (*t, *k));
    for (t, _, topic, spec, data) in &all {
        rec.write(topic, spec, *t, data)?;
    }
    Ok((all.len() as u64, bad))
}

/// A recording that stops at its first error and keeps it, so a full disk never stops the
/// run; [`Sink::finish`] reports it.
#[derive(Debug, Default)]
pub struct Sink {
    rec: Option<Recorder>,
    error: Option<anyhow::Error>,
}

impl Sink {
    /// Records into `path`, or nothing without one.
    pub fn open(path: Option<&Path>) -> Result<Sink> {
        Ok(Sink {
            rec: path.map(Recorder::create).transpose()?,
            error: None,
        })
    }

    /// Whether it records.
    pub fn is_on(&self) -> bool {
        self.rec.is_some()
    }

    /// Runs `f` on the recorder, unless an earlier call failed.
    pub fn with(&mut self, f: impl FnOnce(&mut Recorder) -> Result<()>) {
        if let (Some(rec), None) = (&mut self.rec, &self.error) {
            if let Err(e) = f(rec) {
                self.error = Some(e);
            }
        }
    }

    /// Closes the file; the first error, if any.
    pub fn finish(self) -> Result<()> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.rec.map_or(Ok(()), Recorder::finish)
    }
}
