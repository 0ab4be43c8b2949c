//! What is fuzzed: every decoder of foreign input, each as a function from bytes to "accepted"
//! or "refused" that must never panic, and the seed inputs a short real run produces.
//!
//! - `envelope`: a message between processes (`codec::decode`); an accepted one must encode
//!   back to a message that decodes to itself.
//! - `frame`: a radio frame (`codec::decode_frame`), the same round trip.
//! - `hearing`: a robot hearing frames: a live two-robot run in which robot 0's inbox is
//!   replaced by the input each tick (split into frames from any sender id), so decoded but
//!   absurd frames (far cells, huge keyframes, foreign updates) reach alignment, merging and
//!   learning.
//! - `scenario`: a scenario file over the embedded default, validated, and the world's check
//!   of a hello's scenario against its own (`differing_keys`).
//! - `map`: a MovingAI map file, its statistics, and a world placed on it.
//! - `key`: a key file.
//! - `checkpoint`: a robot's checkpoint file, decoded and restored into a robot.

use crate::scenario_args::DEFAULT_SCENARIO;
use robowire_agent::brain::{Agent, AgentConfig};
use robowire_broker::relay::Broker;
use robowire_proto::agent_to_broker::{AgentStep, Hello};
use robowire_proto::broker_to_agent::{Delivered, Inbox};
use robowire_proto::codec::{self, Envelope, Message, Origin};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::map::Grid;
use robowire_proto::scenario::{differing_keys, Scenario};
use robowire_proto::world_to_broker::TickStart;
use robowire_world::sim::{World, WorldConfig};

/// A decoder under test.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// Messages between processes.
    Envelope,
    /// Radio frames.
    Frame,
    /// A robot hearing frames.
    Hearing,
    /// Scenario files.
    Scenario,
    /// Map files.
    Map,
    /// Key files.
    Key,
    /// Checkpoint files: a robot's (`RWCK`) and the broker's (`RWBC`).
    Checkpoint,
}

impl Target {
    /// Every target.
    pub const ALL: [Target; 7] = [
        Target::Envelope,
        Target::Frame,
        Target::Hearing,
        Target::Scenario,
        Target::Map,
        Target::Key,
        Target::Checkpoint,
    ];

    /// Its name on the command line and in the corpus folder.
    pub fn name(self) -> &'static str {
        match self {
            Target::Envelope => "envelope",
            Target::Frame => "frame",
            Target::Hearing => "hearing",
            Target::Scenario => "scenario",
            Target::Map => "map",
            Target::Key => "key",
            Target::Checkpoint => "checkpoint",
        }
    }

    /// The target of this name.
    pub fn parse(s: &str) -> Result<Target, String> {
        Target::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Target::ALL.iter().map(|t| t.name()).collect();
                format!("`{s}`: not a fuzz target (one of {})", names.join(", "))
            })
    }

    /// Whether its inputs are text (the mutator then also inserts words).
    pub fn text(self) -> bool {
        matches!(self, Target::Scenario | Target::Map | Target::Key)
    }
}

/// What a target made of one input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Decoded (and, for a round trip, came back the same).
    Accepted,
    /// Refused with an error.
    Refused,
}

/// A target's state between inputs: the hearing target's live run.
pub struct Harness {
    target: Target,
    session: Option<Session>,
    runs: u64,
}

impl Harness {
    /// A harness for `target`.
    pub fn new(target: Target) -> Harness {
        Harness {
            target,
            session: None,
            runs: 0,
        }
    }

    /// Throws away state a panic may have left half-changed.
    pub fn reset(&mut self) {
        self.session = None;
    }

    /// Feeds one input. Panics are the finding; a round trip that does not come back is one
    /// too (it panics with what differed).
    pub fn feed(&mut self, input: &[u8]) -> Verdict {
        let text = || String::from_utf8_lossy(input);
        let ok = |b: bool| {
            if b {
                Verdict::Accepted
            } else {
                Verdict::Refused
            }
        };
        match self.target {
            Target::Envelope => ok(envelope_round_trip(input)),
            Target::Frame => ok(frame_round_trip(input)),
            Target::Scenario => ok(scenario(&text())),
            Target::Map => ok(map(&text())),
            Target::Key => ok(robowire_proto::learning::parse_key(&text()).is_ok()),
            Target::Checkpoint => ok(checkpoint(input)),
            Target::Hearing => {
                if self
                    .session
                    .as_ref()
                    .is_none_or(|s| s.world.end().is_some())
                {
                    self.runs += 1;
                    self.session = Some(Session::new(self.runs));
                }
                let s = self.session.as_mut().expect("made above");
                ok(s.tick(input))
            }
        }
    }
}

fn envelope_round_trip(input: &[u8]) -> bool {
    let Ok(env) = codec::decode(input) else {
        return false;
    };
    // Compared as bytes: a NaN weight is not equal to itself.
    let mut again = Vec::new();
    codec::encode(&env, &mut again);
    let back = codec::decode(&again).expect("an encoded envelope decodes");
    let mut twice = Vec::new();
    codec::encode(&back, &mut twice);
    assert_eq!(again, twice, "envelope round trip");
    true
}

fn frame_round_trip(input: &[u8]) -> bool {
    let Ok(frame) = codec::decode_frame(input) else {
        return false;
    };
    let again = codec::encode_frame(&frame);
    let back = codec::decode_frame(&again).expect("an encoded frame decodes");
    assert_eq!(again, codec::encode_frame(&back), "frame round trip");
    true
}

fn checkpoint(input: &[u8]) -> bool {
    use robowire_agent::checkpoint::Checkpoint;
    use robowire_broker::checkpoint::{BrokerCheckpoint, BROKER_CHECKPOINT_MAGIC};
    if input.starts_with(&BROKER_CHECKPOINT_MAGIC) {
        let Ok(cp) = BrokerCheckpoint::decode(input) else {
            return false;
        };
        let mut b = Session::new(1).broker;
        return b.restore(&cp, cp.scenario, cp.run).is_ok();
    }
    let Ok(cp) = Checkpoint::decode(input) else {
        return false;
    };
    let s = session_scenario(1);
    let mut c = AgentConfig::from_scenario(&s, cp.agent);
    c.keys = robowire_proto::trust::RobotKeys::of(&SESSION_KEY, cp.agent);
    let mut a = Agent::new(c);
    a.restore(&cp, cp.scenario).is_ok()
}

fn scenario(text: &str) -> bool {
    let base = default_scenario();
    let _ = differing_keys(&base.to_toml(), text);
    match Scenario::from_toml_over(&base, text, "fuzz.toml") {
        Ok(s) => s.validate().is_ok(),
        Err(_) => false,
    }
}

fn map(text: &str) -> bool {
    let Ok(grid) = Grid::parse(text, "fuzz.map") else {
        return false;
    };
    let _ = grid.stats();
    let s = Scenario {
        agents: 2,
        ..default_scenario()
    };
    World::new(grid, &WorldConfig::from_scenario(&s)).is_ok()
}

/// The embedded default scenario.
pub fn default_scenario() -> Scenario {
    Scenario::from_toml(DEFAULT_SCENARIO, "embedded").expect("the embedded default parses")
}

/// The scenario of the hearing target's runs and of the seed corpus: the embedded default with
/// two robots sharing over an ideal medium (every frame heard), fedavg with rounds every 20
/// ticks so updates and global models come early.
fn session_scenario(seed: u64) -> Scenario {
    let mut s = default_scenario();
    s.medium.kind = robowire_proto::scenario::MediumKind::Ideal;
    s.agents = 2;
    s.seed = seed;
    s.max_ticks = 2_000;
    s.fl.round = 20;
    s
}

/// The run key of the fuzzing session's robots (and of the checkpoints it seeds).
const SESSION_KEY: [u8; robowire_proto::learning::KEY_LEN] = [7; robowire_proto::learning::KEY_LEN];

/// A live run of world, broker and robots in one thread, as the in-process engine plays it.
struct Session {
    world: World,
    broker: Broker,
    agents: Vec<Agent>,
    inboxes: Vec<Inbox>,
    deadline_ms: u32,
}

impl Session {
    fn new(seed: u64) -> Session {
        let s = session_scenario(seed);
        let grid = Grid::default_floor();
        let key = SESSION_KEY;
        let test = robowire_world::dirt::test_samples(&grid, s.seed, s.fl.sensor, s.agents);
        let world = World::new(grid.clone(), &WorldConfig::from_scenario(&s)).expect("fits");
        let agents = (0..s.agents)
            .map(|i| {
                let mut c = AgentConfig::from_scenario(&s, AgentId(i));
                c.keys = robowire_proto::trust::RobotKeys::of(&key, AgentId(i));
                Agent::new(c)
            })
            .collect();
        Session {
            world,
            broker: Broker::with_fusion(&s, &grid, key, test),
            agents,
            inboxes: vec![Inbox::default(); s.agents as usize],
            deadline_ms: s.tick_deadline_ms,
        }
    }

    /// One tick with robot 0's inbox replaced by `input`; true when some of it decoded as a
    /// frame. With `tap`, every message of the tick is handed to it (the seed corpus).
    fn tick_tapped(&mut self, input: Option<&[u8]>, tap: &mut dyn FnMut(Message)) -> bool {
        let t = self.world.tick();
        let live = self.world.live();
        let mut decoded = false;
        if let Some(bytes) = input {
            let frames = split_frames(bytes);
            decoded = frames
                .iter()
                .any(|d| codec::decode_frame(d.bytes()).is_ok());
            self.inboxes[0] = Inbox { tick: t, frames };
        }
        let start = TickStart {
            tick: t,
            poses: live.iter().map(|a| self.world.pose(*a)).collect(),
            live: live.clone(),
            deadline_ms: self.deadline_ms,
        };
        tap(Message::TickStart(start.clone()));
        let mut steps: Vec<(AgentId, AgentStep)> = Vec::new();
        for a in &live {
            let obs = self.world.observe(*a, true);
            let inbox = std::mem::take(&mut self.inboxes[a.index()]);
            tap(Message::Inbox(inbox.clone()));
            let step = self.agents[a.index()].step(&obs, &inbox);
            tap(Message::Observation(obs));
            tap(Message::Step(step.clone()));
            steps.push((*a, step));
        }
        let closed = self.broker.step(&start, &steps);
        for (a, inbox) in closed.inboxes {
            self.inboxes[a.index()] = inbox;
        }
        let actions: Vec<_> = live
            .iter()
            .map(|a| (*a, closed.done.taken.iter().find(|x| x.agent == *a)))
            .map(|(a, x)| (a, x.map(|x| x.action)))
            .collect();
        let modes: Vec<_> = (0..self.agents.len())
            .map(|i| {
                let x = closed.done.taken.iter().find(|x| x.agent.index() == i);
                x.and_then(|x| x.mode)
            })
            .collect();
        tap(Message::MediumDone(closed.done));
        self.world.step_with_modes(&actions, &modes);
        decoded
    }

    fn tick(&mut self, input: &[u8]) -> bool {
        self.tick_tapped(Some(input), &mut |_| {})
    }
}

/// An input as an inbox: frames separated by the frame magic, each from the sender its first
/// byte names (any id, a center's or one that no robot has).
fn split_frames(bytes: &[u8]) -> Vec<Delivered> {
    let magic = robowire_proto::frame::FRAME_MAGIC;
    let mut starts: Vec<usize> = (0..bytes.len().saturating_sub(3))
        .filter(|i| bytes[*i..*i + 4] == magic)
        .collect();
    if starts.first() != Some(&0) {
        starts.insert(0, 0);
    }
    starts.push(bytes.len());
    starts
        .windows(2)
        .map(|w| {
            let from = bytes.get(w[0].saturating_sub(1)).copied().unwrap_or(1) as u16 % 4;
            Delivered::new(AgentId(from), &bytes[w[0]..w[1]])
        })
        .collect()
}

/// Seed inputs for every target from a short real run (envelopes of every kind, the frames the
/// robots sent, the inboxes robot 0 heard) and the files robowire ships or writes.
pub fn seeds(target: Target) -> Vec<Vec<u8>> {
    match target {
        Target::Scenario => vec![
            DEFAULT_SCENARIO.as_bytes().to_vec(),
            default_scenario().to_toml().into_bytes(),
            b"agents = 3\n[fl]\nmode = \"none\"\n".to_vec(),
        ],
        Target::Map => vec![
            Grid::default_floor().to_movingai().into_bytes(),
            b"type octile\nheight 2\nwidth 3\nmap\n..@\n...\n".to_vec(),
        ],
        Target::Key => vec![format!("{}\n", "0123456789abcdef".repeat(4)).into_bytes()],
        Target::Checkpoint => {
            let mut s = Session::new(1);
            (1..=120).for_each(|_| {
                s.tick_tapped(None, &mut |_| {});
            });
            let digest =
                robowire_agent::checkpoint::scenario_digest(&session_scenario(1).to_toml());
            let run = robowire_broker::checkpoint::run_digest(&SESSION_KEY);
            let broker = s.broker.checkpoint(s.world.tick(), digest, run).encode();
            s.agents
                .iter()
                .map(|a| a.checkpoint(s.world.tick(), digest).encode())
                .chain([broker])
                .collect()
        }
        Target::Envelope | Target::Frame | Target::Hearing => run_seeds(target),
    }
}

/// A beacon frame as `predict` robots send it (with a heading and a last move), a
/// retraction frame of the beacon's offsets and a vertical robot's partials of its cell, so
/// that the corpus holds those kinds too; none for other frames.
fn beacon_twins(bytes: &[u8]) -> Vec<Vec<u8>> {
    use robowire_proto::frame::{FrameBody, Tracked};
    use robowire_proto::geom::Action;
    let Ok(mut f) = codec::decode_frame(bytes) else {
        return Vec::new();
    };
    let FrameBody::Beacon(beacon) = f.body.clone() else {
        return Vec::new();
    };
    let mut twins = Vec::new();
    let mut list = beacon.offsets.clone();
    list.push((f.header.sender, beacon.pos));
    list.truncate(robowire_proto::frame::MAX_RETRACTIONS);
    f.body = FrameBody::Retracted(list);
    twins.push(codec::encode_frame(&f));
    f.body = FrameBody::Vertical(robowire_proto::vertical::VflFrame::Partials(
        robowire_proto::vertical::Partials {
            step: 1,
            base: 0,
            suite: (f.header.sender.0 % 2) as u8,
            rows: vec![(beacon.pos, 1)],
            z: robowire_proto::learning::Weights::F32(vec![0.5, -0.25, 0.0]),
            in_reach: true,
            mac: [0; 32],
        },
    ));
    twins.push(codec::encode_frame(&f));
    f.body = FrameBody::Tracked(Tracked {
        beacon,
        heading: Action::Forward,
        moved: Action::Left,
    });
    twins.push(codec::encode_frame(&f));
    twins
}

fn run_seeds(target: Target) -> Vec<Vec<u8>> {
    let mut s = Session::new(1);
    let mut out: Vec<Vec<u8>> = Vec::new();
    let hello = Message::Hello(Hello {
        scenario: session_scenario(1).to_toml(),
    });
    let keep = |m: Message, t: u64, out: &mut Vec<Vec<u8>>| match (target, &m) {
        (Target::Envelope, _) => {
            let mut bytes = Vec::new();
            let env = Envelope {
                from: Origin::World,
                tick: Tick(t),
                seq: t as u32,
                pid: 4242,
                host: 0,
                body: m,
            };
            codec::encode(&env, &mut bytes);
            out.push(bytes);
        }
        (Target::Frame, Message::Step(step)) => {
            out.extend(step.frames.iter().cloned());
            out.extend(step.frames.iter().flat_map(|f| beacon_twins(f)));
        }
        (Target::Hearing, Message::Inbox(inbox)) if !inbox.frames.is_empty() => out.push(
            inbox
                .frames
                .iter()
                .flat_map(|d| d.bytes().iter().copied())
                .collect(),
        ),
        (Target::Hearing, Message::Step(step)) if !step.frames.is_empty() => {
            out.push(step.frames.concat())
        }
        _ => {}
    };
    keep(hello, 0, &mut out);
    for t in 1..=120 {
        let mut msgs = Vec::new();
        s.tick_tapped(None, &mut |m| msgs.push(m));
        for m in msgs {
            keep(m, t, &mut out);
        }
    }
    out.sort();
    out.dedup();
    // A corpus of a few kinds of each: the shortest and the longest, and every tenth between.
    out.sort_by_key(|v| v.len());
    let n = out.len();
    out.into_iter()
        .enumerate()
        .filter(|(i, _)| i % 10 == 0 || *i + 1 == n)
        .map(|(_, v)| v)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_seed_is_accepted_by_its_target_and_a_mangled_one_refused() {
        for t in Target::ALL {
            let seeds = seeds(t);
            assert!(!seeds.is_empty(), "{t:?} has seeds");
            let mut h = Harness::new(t);
            let accepted = seeds
                .iter()
                .filter(|s| h.feed(s) == Verdict::Accepted)
                .count();
            assert_eq!(accepted, seeds.len(), "{t:?}: every seed decodes");
            assert_eq!(h.feed(b"\x00garbage"), Verdict::Refused, "{t:?}");
        }
        // Frames of both beacon kinds and retractions are among the frame seeds.
        use robowire_proto::frame::FrameBody;
        let bodies: Vec<FrameBody> = seeds(Target::Frame)
            .iter()
            .filter_map(|b| codec::decode_frame(b).ok().map(|f| f.body))
            .collect();
        let tracked = bodies.iter().any(|b| matches!(b, FrameBody::Tracked(_)));
        assert!(tracked, "a predict robot's beacon among the seeds");
        let retracted = bodies.iter().any(|b| matches!(b, FrameBody::Retracted(_)));
        assert!(retracted, "a retraction among the seeds");
        let vertical = bodies.iter().any(|b| matches!(b, FrameBody::Vertical(_)));
        assert!(vertical, "a vertical frame among the seeds");
    }

    #[test]
    fn an_input_splits_into_frames_at_the_frame_magic_with_a_sender_each() {
        let m = robowire_proto::frame::FRAME_MAGIC;
        let input = [&b"xy"[..], &m, b"ab", &m, b"c"].concat();
        let frames = split_frames(&input);
        let bytes: Vec<&[u8]> = frames.iter().map(|d| d.bytes()).collect();
        assert_eq!(
            bytes,
            vec![
                &b"xy"[..],
                &[&m[..], b"ab"].concat(),
                &[&m[..], b"c"].concat()
            ]
        );
        assert!(frames.iter().all(|d| d.from().0 < 4));
        assert!(split_frames(&[]).iter().all(|d| d.bytes().is_empty()));
    }
}
