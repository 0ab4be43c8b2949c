//! Checkpoints: what a robot keeps across a restart of its process — its private map (the
//! belief, in its own frame), its dirt-sensor model and samples, the newest global round it
//! adopted, the Q-table of a Q-learning policy, its frame counters, its update not yet
//! acknowledged and what it relays for other robots — written atomically by the process shell
//! every K ticks and read back by a restarted process. Its pose is not kept: the world tells a rejoining
//! robot where it stands in its own frame, so the map, and the offsets peers know to that
//! frame, stay right. Not kept either, and rebuilt after a restart: offsets to peers (found
//! again, by relay at the first beacon that names them), peers' maps, a policy's plan.
//!
//! On disk: `RWCK`, the wire version, then the body (bincode), checked like a message: a
//! truncated, foreign or corrupt file gives an error, never a panic.

use crate::belief::Belief;
use crate::brain::Agent;
use crate::learn::sensor::ModelFile;
use robowire_proto::codec::{self, DecodeError};
use robowire_proto::ids::{AgentId, Tick};
use serde::{Deserialize, Serialize};

/// The first four bytes of a checkpoint file.
pub const CHECKPOINT_MAGIC: [u8; 4] = *b"RWCK";

/// A robot's state at the end of a tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The robot.
    pub agent: AgentId,
    /// The tick it was taken after.
    pub tick: Tick,
    /// A digest of the resolved scenario: a checkpoint of another scenario is refused.
    pub scenario: u64,
    /// A digest of the robot's key, which every run draws afresh: a checkpoint of another run
    /// (left in a reused run folder, or copied in) is refused.
    pub run: u64,
    /// The private map.
    pub belief: Belief,
    /// The dirt-sensor model and samples.
    pub model: ModelFile,
    /// The newest global round adopted.
    pub adopted: Option<u32>,
    /// The policy's learned state: the Q-table of `q`, `q-fdp` and `q-cep` (empty otherwise).
    pub q_table: Vec<(robowire_proto::geom::Pos, robowire_proto::geom::Action, f64)>,
    /// The next frame sequence numbers.
    pub seq: u32,
    /// The next map-frame sequence number.
    pub map_seq: u32,
    /// Its update not yet acknowledged, with the tick it was made.
    pub outbox: Option<(robowire_proto::learning::ModelUpdate, u64)>,
    /// What it carries for other robots (relaying).
    pub relay: crate::learn::relay::Carrying,
}

impl Checkpoint {
    /// The file's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        codec::encode_tagged(CHECKPOINT_MAGIC, self, &mut out);
        out
    }

    /// Reads a checkpoint file's bytes.
    pub fn decode(bytes: &[u8]) -> Result<Checkpoint, DecodeError> {
        codec::decode_tagged(CHECKPOINT_MAGIC, bytes)
    }
}

/// A digest of a resolved scenario's TOML, for [`Checkpoint::scenario`].
pub use robowire_proto::hash::scenario_digest;

impl Agent {
    /// A digest of its MAC key, drawn afresh by every run ([`Checkpoint::run`]).
    fn run_digest(&self) -> u64 {
        robowire_proto::hash::fnv1a(&self.keys().mac)
    }

    /// Its state after tick `tick`, for a run of the scenario with digest `scenario`.
    pub fn checkpoint(&self, tick: Tick, scenario: u64) -> Checkpoint {
        let (seq, map_seq) = self.counters();
        Checkpoint {
            agent: self.id(),
            tick,
            scenario,
            run: self.run_digest(),
            belief: self.belief().clone(),
            model: self.learner().model_file(),
            adopted: self.learner().adopted(),
            q_table: self.policy_learned(),
            seq,
            map_seq,
            outbox: self.learner().outbox().cloned(),
            relay: self.learner().relay.carrying(),
        }
    }

    /// Resumes from `cp`: refused (and nothing changed) when it is another robot's, of another
    /// scenario, or holds a model of another shape.
    pub fn restore(&mut self, cp: &Checkpoint, scenario: u64) -> Result<(), String> {
        if cp.agent != self.id() {
            return Err(format!(
                "the checkpoint is agent {}'s, not agent {}'s",
                cp.agent.0,
                self.id().0
            ));
        }
        if cp.scenario != scenario {
            return Err("the checkpoint is of another scenario".into());
        }
        if cp.run != self.run_digest() {
            return Err("the checkpoint is of another run (its key differs)".into());
        }
        self.resume(cp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brain::AgentConfig;
    use robowire_proto::broker_to_agent::Inbox;
    use robowire_proto::learning::{ModelUpdate, Weights};
    use robowire_proto::scenario::Scenario;

    fn stepped(id: u16, ticks: u64) -> Agent {
        let s = Scenario::default();
        let mut a = Agent::new(AgentConfig::from_scenario(&s, AgentId(id)));
        for t in 1..=ticks {
            let mut obs = crate::policy::test_observation();
            obs.tick = Tick(t);
            obs.here_dirty = t % 3 == 0;
            a.step(&obs, &Inbox::default());
        }
        a
    }

    #[test]
    fn a_checkpoint_round_trips_and_restores_map_model_and_counters() {
        let a = stepped(2, 20);
        let cp = a.checkpoint(Tick(20), 99);
        let bytes = cp.encode();
        assert_eq!(&bytes[..4], b"RWCK");
        let back = Checkpoint::decode(&bytes).unwrap();
        assert_eq!(back, cp);
        let mut fresh = stepped(2, 0);
        assert_ne!(fresh.belief(), a.belief());
        fresh.restore(&back, 99).unwrap();
        assert_eq!(fresh.belief(), a.belief());
        assert_eq!(fresh.counters(), a.counters());
        assert_eq!(fresh.learner().model_file(), a.learner().model_file());
    }

    #[test]
    fn another_robots_or_scenarios_or_a_corrupt_checkpoint_is_refused_and_changes_nothing() {
        let cp = stepped(2, 10).checkpoint(Tick(10), 99);
        let mut other = stepped(3, 0);
        let before = other.belief().clone();
        assert!(other
            .restore(&cp, 99)
            .unwrap_err()
            .contains("agent 2's, not agent 3's"));
        let mut same = stepped(2, 0);
        assert!(same
            .restore(&cp, 98)
            .unwrap_err()
            .contains("another scenario"));
        let mut c = AgentConfig::from_scenario(&Scenario::default(), AgentId(2));
        c.keys = robowire_proto::trust::RobotKeys::of(&[9; 32], AgentId(2));
        let mut next_run = Agent::new(c);
        assert!(next_run
            .restore(&cp, 99)
            .unwrap_err()
            .contains("another run"));
        let foreign =
            ModelUpdate::signed(&[1; 32], AgentId(2), (1, 0), 3, Weights::F32(vec![0.0; 21]));
        let mut bad = cp.clone();
        bad.outbox = Some((foreign, 5));
        assert!(same
            .restore(&bad, 99)
            .unwrap_err()
            .contains("not this robot's"));
        let mut bad = cp.clone();
        bad.model.weights.pop();
        assert!(same.restore(&bad, 99).unwrap_err().contains("weights"));
        assert_eq!(other.belief(), &before);
        assert_eq!(
            same.belief(),
            stepped(2, 0).belief(),
            "nothing taken from a refused one"
        );
        let bytes = cp.encode();
        assert!(Checkpoint::decode(&bytes[..bytes.len() - 1]).is_err());
        assert!(
            Checkpoint::decode(b"RWIR\x0c\x00").is_err(),
            "a message is not a checkpoint"
        );
    }

    #[test]
    fn an_unacknowledged_update_and_what_it_carries_for_others_survive_a_restart() {
        let mut s = Scenario::default();
        s.fl.relay_hops = 2;
        let robot = || Agent::new(AgentConfig::from_scenario(&s, AgentId(2)));
        let a = robot();
        let mut cp = a.checkpoint(Tick(20), 99);
        let w = || Weights::F32(vec![0.0; 21]);
        let own = ModelUpdate::signed(&a.keys().mac, AgentId(2), (1, 0), 3, w());
        cp.outbox = Some((own, 17));
        let other = ModelUpdate::signed(&[1; 32], AgentId(4), (1, 0), 3, w());
        cp.relay.updates = vec![
            (AgentId(4), other.clone(), 1, 18),
            (AgentId(2), other.clone(), 0, 18),
            (AgentId(5), other, 2, 18),
        ];
        let back = Checkpoint::decode(&cp.encode()).unwrap();
        let mut fresh = robot();
        fresh.restore(&back, 99).unwrap();
        assert_eq!(fresh.learner().outbox(), cp.outbox.as_ref());
        let carried = fresh.learner().relay.carrying();
        assert_eq!(
            carried
                .updates
                .iter()
                .map(|u| (u.0, u.2, u.3))
                .collect::<Vec<_>>(),
            vec![(AgentId(4), 1, 18)],
            "another robot's update is carried on; its own and one at the hop limit are not"
        );
    }

    #[test]
    fn a_q_learning_robots_table_survives_a_restart() {
        let s = Scenario {
            policy: "q".parse().unwrap(),
            ..Scenario::default()
        };
        let mut a = Agent::new(AgentConfig::from_scenario(&s, AgentId(0)));
        for t in 1..=30 {
            let mut obs = crate::policy::test_observation();
            obs.tick = Tick(t);
            a.step(&obs, &Inbox::default());
        }
        let cp = a.checkpoint(Tick(30), 1);
        assert!(!cp.q_table.is_empty(), "the Q-learning policy learned");
        let back = Checkpoint::decode(&cp.encode()).unwrap();
        let mut b = Agent::new(AgentConfig::from_scenario(&s, AgentId(0)));
        b.restore(&back, 1).unwrap();
        assert_eq!(b.policy_learned(), a.policy_learned());
        let mut nan = back.clone();
        nan.q_table[0].2 = f64::NAN;
        assert!(b.restore(&nan, 1).unwrap_err().contains("Q-table"));
    }

    #[test]
    fn a_restarted_robot_carries_on_at_the_pose_the_world_tells_it() {
        let mut a = stepped(1, 0);
        let mut obs = crate::policy::test_observation();
        obs.pose = Some(robowire_proto::geom::Pos::new(-7, 4));
        a.step(&obs, &Inbox::default());
        assert_eq!(a.pos(), robowire_proto::geom::Pos::new(-7, 4));
    }
}
