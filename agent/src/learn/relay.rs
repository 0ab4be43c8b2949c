//! Store-carry-forward relaying of learning frames (`fl.relay_hops` > 0). A robot keeps the
//! newest update of each other robot it heard (directly or relayed) and the newest global
//! model, and airs each again every `fl.retry` ticks, one hop further, until
//! - an update is acknowledged by a global model, replaced by a newer one of its origin, or
//!   too old for the center to take (the rule of the robot's own outbox);
//! - a global model is replaced by a newer one, or `fl.round` ticks have passed since it was
//!   heard.
//!
//! Duplicates are suppressed by (origin, round) for updates and by version for global models:
//! what is not newer than what the robot holds is ignored, and nothing goes beyond the hop
//! limit. A relay cannot change what it carries without the center noticing: updates carry
//! their origin's MAC and global models the center's signature. Pure: no I/O.

use robowire_proto::frame::{RelayItem, Relayed};
use robowire_proto::ids::{AgentId, CENTER};
use robowire_proto::learning::{GlobalModel, ModelUpdate};
use robowire_proto::scenario::{FlConfig, Schedule};
use std::collections::BTreeMap;

/// One carried frame: what, its hops so far, and the tick it was heard.
#[derive(Clone, Debug, PartialEq)]
struct Carried<T> {
    item: T,
    hops: u8,
    heard: u64,
}

impl<T> Carried<T> {
    /// Due at the tick after it was heard and every `retry` ticks from then.
    fn due(&self, now: u64, retry: u64) -> bool {
        now > self.heard && (now - self.heard - 1).is_multiple_of(retry.max(1))
    }
}

/// What a relay store carries, as a checkpoint keeps it: each update with its origin, hops
/// and the tick it was heard, and the global model likewise.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Carrying {
    /// Other robots' updates: (origin, update, hops, tick heard).
    pub updates: Vec<(AgentId, ModelUpdate, u8, u64)>,
    /// The newest global model: (model, hops, tick heard).
    pub global: Option<(GlobalModel, u8, u64)>,
}

/// What a robot carries for others.
#[derive(Clone, Debug)]
pub struct RelayStore {
    cfg: FlConfig,
    me: AgentId,
    updates: BTreeMap<AgentId, Carried<ModelUpdate>>,
    global: Option<Carried<GlobalModel>>,
    /// Frames aired for others.
    pub forwarded: u64,
}

impl RelayStore {
    /// An empty store for robot `me`.
    pub fn new(cfg: &FlConfig, me: AgentId) -> RelayStore {
        RelayStore {
            cfg: cfg.clone(),
            me,
            updates: BTreeMap::new(),
            global: None,
            forwarded: 0,
        }
    }

    fn on(&self) -> bool {
        self.cfg.relay_hops > 0
    }

    /// What it carries now, for a checkpoint.
    pub fn carrying(&self) -> Carrying {
        Carrying {
            updates: self
                .updates
                .iter()
                .map(|(a, c)| (*a, c.item.clone(), c.hops, c.heard))
                .collect(),
            global: self
                .global
                .as_ref()
                .map(|c| (c.item.clone(), c.hops, c.heard)),
        }
    }

    /// Carries `c` on after a restart: what is not another robot's or is past the hop limit
    /// is left out, as [`RelayStore::hear_update`] would leave it.
    pub fn carry_on(&mut self, c: &Carrying) {
        let fits = |origin: AgentId, hops: u8| {
            self.on()
                && origin != self.me
                && origin != CENTER
                && (hops as u32) < self.cfg.relay_hops
        };
        self.updates = c
            .updates
            .iter()
            .filter(|(a, _, hops, _)| fits(*a, *hops))
            .map(|(a, u, hops, heard)| {
                let item = u.clone();
                (
                    *a,
                    Carried {
                        item,
                        hops: *hops,
                        heard: *heard,
                    },
                )
            })
            .collect();
        self.global = c
            .global
            .as_ref()
            .filter(|(_, hops, _)| self.on() && (*hops as u32) < self.cfg.relay_hops)
            .map(|(g, hops, heard)| Carried {
                item: g.clone(),
                hops: *hops,
                heard: *heard,
            });
    }

    /// Takes an update of `origin` heard at `now` after `hops` relays (0: from its origin):
    /// kept if relaying is on, another robot's, within the hop limit and newer than the one
    /// held. Returns whether it was kept.
    pub fn hear_update(&mut self, now: u64, origin: AgentId, hops: u8, u: &ModelUpdate) -> bool {
        if !self.on() || origin == self.me || origin == CENTER {
            return false;
        }
        if hops as u32 >= self.cfg.relay_hops {
            return false;
        }
        if self
            .updates
            .get(&origin)
            .is_some_and(|c| c.item.round >= u.round)
        {
            return false;
        }
        let carried = Carried {
            item: u.clone(),
            hops,
            heard: now,
        };
        self.updates.insert(origin, carried);
        true
    }

    /// Takes a global model (its signature checked by the caller) heard after `hops` relays,
    /// and its acknowledgements: carried updates the center took are dropped.
    pub fn hear_global(&mut self, now: u64, hops: u8, g: &GlobalModel) {
        for (a, r) in &g.acked {
            if self.updates.get(a).is_some_and(|c| c.item.round <= *r) {
                self.updates.remove(a);
            }
        }
        if !self.on() || hops as u32 >= self.cfg.relay_hops {
            return;
        }
        if self
            .global
            .as_ref()
            .is_some_and(|c| c.item.round >= g.round)
        {
            return;
        }
        self.global = Some(Carried {
            item: g.clone(),
            hops,
            heard: now,
        });
    }

    /// What is due for relaying at `now`, given the newest global version the robot knows
    /// (for the staleness rule); drops what has run out.
    pub fn due(&mut self, now: u64, newest: u32) -> Vec<Relayed> {
        let c = &self.cfg;
        let retry = c.retry.max(1) as u64;
        let (schedule, deadline, staleness) = (c.schedule, c.deadline as u64, c.staleness);
        let keep_global = c.round as u64;
        self.updates.retain(|_, k| match schedule {
            Schedule::Sync => now.saturating_sub(k.heard) < deadline,
            Schedule::Async => newest.saturating_sub(k.item.base) <= staleness,
        });
        if self
            .global
            .as_ref()
            .is_some_and(|g| now.saturating_sub(g.heard) > keep_global)
        {
            self.global = None;
        }
        let mut out: Vec<Relayed> = Vec::new();
        if let Some(g) = self.global.as_ref().filter(|g| g.due(now, retry)) {
            out.push(Relayed {
                origin: CENTER,
                hops: g.hops + 1,
                item: RelayItem::Global(g.item.clone()),
            });
        }
        for (origin, k) in &self.updates {
            if k.due(now, retry) {
                out.push(Relayed {
                    origin: *origin,
                    hops: k.hops + 1,
                    item: RelayItem::Update(k.item.clone()),
                });
            }
        }
        self.forwarded += out.len() as u64;
        out
    }

    /// Updates carried now.
    pub fn carried(&self) -> usize {
        self.updates.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robowire_proto::learning::{Weights, KEY_LEN};
    use robowire_proto::scenario::FlMode;

    fn cfg(hops: u32) -> FlConfig {
        FlConfig {
            mode: FlMode::Fedavg,
            schedule: Schedule::Async,
            retry: 5,
            staleness: 2,
            round: 100,
            relay_hops: hops,
            ..FlConfig::default()
        }
    }

    fn update(origin: u16, round: u32, base: u32) -> ModelUpdate {
        let w = Weights::F32(vec![0.0; 4]);
        ModelUpdate::signed(&[1; KEY_LEN], AgentId(origin), (round, base), 1, w)
    }

    fn global(round: u32, acked: Vec<(AgentId, u32)>) -> GlobalModel {
        GlobalModel {
            round,
            weights: Weights::F32(vec![0.0; 4]),
            acked,
            sig: vec![],
        }
    }

    #[test]
    fn an_update_goes_on_one_hop_further_every_retry_ticks_until_acknowledged() {
        let mut sut = RelayStore::new(&cfg(3), AgentId(0));
        assert!(sut.hear_update(10, AgentId(4), 1, &update(4, 2, 0)));
        assert!(sut.due(10, 0).is_empty(), "not in the tick it was heard");
        let out = sut.due(11, 0);
        assert_eq!(out.len(), 1);
        assert_eq!((out[0].origin, out[0].hops), (AgentId(4), 2));
        assert!(matches!(&out[0].item, RelayItem::Update(u) if u.round == 2));
        assert!(sut.due(12, 0).is_empty());
        assert_eq!(sut.due(16, 0).len(), 1, "5 ticks later");
        // An acknowledgement of round 2 (or newer) ends it.
        sut.hear_global(17, 0, &global(1, vec![(AgentId(4), 2)]));
        assert_eq!(sut.carried(), 0);
        assert_eq!(sut.forwarded, 2);
    }

    #[test]
    fn duplicates_own_updates_and_the_hop_limit_are_refused() {
        let mut sut = RelayStore::new(&cfg(2), AgentId(0));
        assert!(
            !sut.hear_update(1, AgentId(0), 0, &update(0, 1, 0)),
            "its own"
        );
        assert!(
            !sut.hear_update(1, AgentId(3), 2, &update(3, 1, 0)),
            "2 hops of 2 made"
        );
        assert!(sut.hear_update(1, AgentId(3), 1, &update(3, 1, 0)));
        assert!(
            !sut.hear_update(2, AgentId(3), 0, &update(3, 1, 0)),
            "a duplicate"
        );
        assert!(sut.hear_update(3, AgentId(3), 0, &update(3, 2, 0)), "newer");
        let mut off = RelayStore::new(&cfg(0), AgentId(0));
        assert!(
            !off.hear_update(1, AgentId(3), 0, &update(3, 1, 0)),
            "relaying off"
        );
    }

    #[test]
    fn stale_updates_and_old_global_models_are_dropped() {
        let mut sut = RelayStore::new(&cfg(3), AgentId(0));
        sut.hear_update(1, AgentId(5), 0, &update(5, 1, 0));
        // Staleness 2: still carried when version 2 is the newest known, dropped at 3.
        assert_eq!(sut.due(2, 2).len(), 1);
        assert!(sut.due(7, 3).is_empty());
        assert_eq!(sut.carried(), 0);
        sut.hear_global(10, 0, &global(3, vec![]));
        sut.hear_global(10, 0, &global(2, vec![]));
        let out = sut.due(11, 3);
        assert!(
            matches!(&out[..], [Relayed { origin: CENTER, hops: 1, item: RelayItem::Global(g) }] if g.round == 3)
        );
        // fl.round (100) ticks after it was heard it is no longer relayed.
        assert!(sut.due(111, 3).is_empty());
    }
}
