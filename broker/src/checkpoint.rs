//! The broker's checkpoint: what a restarted broker takes up — the fusion center's state
//! ([`crate::fusion::FusionState`]; with `vertical`, the split model and its version) and the
//! newest update round each robot aired — written
//! atomically by the process shell every K ticks. Not kept, and rebuilt: frames in flight
//! (robots resend an unacknowledged update), the links' tallies.
//!
//! On disk: `RWBC`, the wire version, then the body (bincode), checked like a message: a
//! truncated, foreign or corrupt file gives an error, never a panic.

use crate::fusion::FusionState;
use crate::relay::Broker;
use robowire_proto::codec::{self, DecodeError};
use robowire_proto::ids::{AgentId, Tick};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The first four bytes of a broker checkpoint file.
pub const BROKER_CHECKPOINT_MAGIC: [u8; 4] = *b"RWBC";

/// The broker's state at the end of a tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BrokerCheckpoint {
    /// The tick it was taken after.
    pub tick: Tick,
    /// A digest of the resolved scenario: a checkpoint of another scenario is refused.
    pub scenario: u64,
    /// A digest of the run's key, drawn afresh by every run: another run's is refused.
    pub run: u64,
    /// The fusion center's state (`fedavg`).
    pub fusion: Option<FusionState>,
    /// The newest update round each robot aired.
    pub aired_rounds: BTreeMap<AgentId, u32>,
    /// `vertical`: the split model's version and joined weights.
    pub vertical: Option<(u32, Vec<f32>)>,
}

/// A digest of the run's master key, which every run draws afresh, for
/// [`BrokerCheckpoint::run`].
pub fn run_digest(key: &[u8; robowire_proto::learning::KEY_LEN]) -> u64 {
    robowire_proto::hash::fnv1a(key)
}

impl BrokerCheckpoint {
    /// The file's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        codec::encode_tagged(BROKER_CHECKPOINT_MAGIC, self, &mut out);
        out
    }

    /// Reads a broker checkpoint file's bytes.
    pub fn decode(bytes: &[u8]) -> Result<BrokerCheckpoint, DecodeError> {
        codec::decode_tagged(BROKER_CHECKPOINT_MAGIC, bytes)
    }
}

impl Broker {
    /// Its state after tick `tick`, in a run of the scenario with digest `scenario` and key
    /// digest `run`.
    pub fn checkpoint(&self, tick: Tick, scenario: u64, run: u64) -> BrokerCheckpoint {
        BrokerCheckpoint {
            tick,
            scenario,
            run,
            fusion: self.fusion_center().map(|f| f.state()),
            aired_rounds: self.aired_rounds().clone(),
            vertical: self.vertical_center().map(|v| v.state()),
        }
    }

    /// Resumes from `cp`: refused (and nothing changed) when it is of another scenario or run,
    /// or its fusion state does not fit this center.
    pub fn restore(
        &mut self,
        cp: &BrokerCheckpoint,
        scenario: u64,
        run: u64,
    ) -> Result<(), String> {
        if cp.scenario != scenario {
            return Err("the checkpoint is of another scenario".into());
        }
        if cp.run != run {
            return Err("the checkpoint is of another run (its key differs)".into());
        }
        match (self.fusion_center_mut(), &cp.fusion) {
            (Some(f), Some(s)) => f.resume(s)?,
            (None, None) => {}
            (Some(_), None) => return Err("the checkpoint has no fusion center".into()),
            (None, Some(_)) => {
                return Err("the checkpoint has a fusion center, the run none".into())
            }
        }
        match (self.vertical_center_mut(), &cp.vertical) {
            (Some(v), Some(s)) => v.resume(s)?,
            (None, None) => {}
            _ => return Err("the checkpoint's vertical center does not fit the run's".into()),
        }
        self.set_aired_rounds(cp.aired_rounds.clone());
        self.mark_begun();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::HeldState;
    use robowire_proto::learning::{Sample, FEATURES, KEY_LEN};
    use robowire_proto::scenario::{FlMode, Scenario, Schedule};

    fn broker() -> Broker {
        let grid = robowire_proto::map::Grid::from_rows(&["@@@@@@", "@....@", "@@@@@@"]).unwrap();
        let mut s = Scenario::default();
        s.fl.mode = FlMode::Fedavg;
        s.fl.schedule = Schedule::Async;
        let test = vec![Sample {
            x: vec![0.5; FEATURES],
            y: 1,
        }];
        Broker::with_fusion(&s, &grid, [5; KEY_LEN], test)
    }

    /// A center at version 2 holding one update of agent 1, acknowledged.
    fn state(dim: usize) -> FusionState {
        let w = |v: f32| vec![v; dim];
        FusionState {
            version: 2,
            global: w(0.3),
            past: [(1, w(0.1)), (2, w(0.3))].into_iter().collect(),
            held: [(
                AgentId(1),
                HeldState {
                    weights: w(0.4),
                    samples: 9,
                    base: 2,
                    round: 3,
                },
            )]
            .into_iter()
            .collect(),
            latest: BTreeMap::new(),
            taken: [(AgentId(1), 3)].into_iter().collect(),
            aggregated_rounds: [(AgentId(1), 2)].into_iter().collect(),
            last_out: Some(40),
        }
    }

    #[test]
    fn a_checkpoint_round_trips_and_a_restarted_broker_takes_up_the_centers_versions() {
        let dim = broker().fusion_center().unwrap().global().weights().len();
        let mut before = broker();
        before
            .fusion_center_mut()
            .unwrap()
            .resume(&state(dim))
            .unwrap();
        let cp = before.checkpoint(Tick(50), 7, 8);
        let bytes = cp.encode();
        assert_eq!(&bytes[..4], b"RWBC");
        let back = BrokerCheckpoint::decode(&bytes).unwrap();
        assert_eq!(back, cp);
        let mut after = broker();
        assert_eq!(after.fusion_center().unwrap().version(), 0);
        after.restore(&back, 7, 8).unwrap();
        let f = after.fusion_center().unwrap();
        assert_eq!(f.version(), 2, "the versions robots hold are known again");
        assert_eq!(f.state(), state(dim));
    }

    #[test]
    fn another_scenarios_or_runs_or_a_misshapen_checkpoint_is_refused_and_changes_nothing() {
        let dim = broker().fusion_center().unwrap().global().weights().len();
        let mut src = broker();
        src.fusion_center_mut()
            .unwrap()
            .resume(&state(dim))
            .unwrap();
        let cp = src.checkpoint(Tick(50), 7, 8);
        let mut sut = broker();
        let fresh = sut.fusion_center().unwrap().state();
        assert!(sut
            .restore(&cp, 6, 8)
            .unwrap_err()
            .contains("another scenario"));
        assert!(sut.restore(&cp, 7, 9).unwrap_err().contains("another run"));
        let mut bad = cp.clone();
        bad.fusion
            .as_mut()
            .unwrap()
            .held
            .get_mut(&AgentId(1))
            .unwrap()
            .weights
            .pop();
        assert!(sut.restore(&bad, 7, 8).unwrap_err().contains("weights"));
        let mut bad = cp.clone();
        bad.fusion.as_mut().unwrap().taken.insert(AgentId(40), 1);
        assert!(sut.restore(&bad, 7, 8).unwrap_err().contains("agent 40"));
        let mut bad = cp.clone();
        bad.fusion.as_mut().unwrap().version = 5;
        assert!(sut.restore(&bad, 7, 8).unwrap_err().contains("version 5"));
        assert_eq!(sut.fusion_center().unwrap().state(), fresh, "nothing taken");
        let bytes = cp.encode();
        assert!(BrokerCheckpoint::decode(&bytes[..bytes.len() - 1]).is_err());
        assert!(
            BrokerCheckpoint::decode(b"RWCK\x12\x00").is_err(),
            "a robot's is not the broker's"
        );
    }

    /// A broker whose first tick is the run's first begins as it is; one whose first tick
    /// comes later, with no checkpoint taken up, came back without its state, and its center
    /// starts afresh (versions from 16 × 60 = 960); one that took up a checkpoint goes on
    /// from the checkpoint's versions.
    #[test]
    fn a_broker_back_without_its_checkpoint_starts_its_center_afresh() {
        let start = |t| robowire_proto::world_to_broker::TickStart {
            tick: Tick(t),
            live: vec![AgentId(0)],
            poses: vec![robowire_proto::geom::Pos::new(1, 1)],
            deadline_ms: 100,
        };
        let version = |b: &Broker| b.fusion_center().unwrap().version();
        let mut first = broker();
        first.step(&start(1), &[]);
        first.step(&start(60), &[]);
        assert_eq!(version(&first), 0);
        let mut back = broker();
        back.step(&start(60), &[]);
        assert_eq!(version(&back), 960);
        let dim = broker().fusion_center().unwrap().global().weights().len();
        let mut src = broker();
        let f = src.fusion_center_mut().unwrap();
        f.resume(&state(dim)).unwrap();
        let cp = src.checkpoint(Tick(50), 7, 8);
        let mut restored = broker();
        restored.restore(&cp, 7, 8).unwrap();
        restored.step(&start(60), &[]);
        assert_eq!(version(&restored), 2);
    }
}
