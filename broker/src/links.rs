//! Frames per link (`links.csv`): for every sender and receiver, the deliveries made and the
//! ones dropped, by reason. The medium judges each frame once per receiver, so a row counts
//! what one receiver got from one sender; frames dropped from a sender's airtime queue never
//! reached the air and have no receiver.

use robowire_proto::broker_to_world::DropReason;
use robowire_proto::ids::{AgentId, CENTER};
use std::fmt::Write;

/// The columns of `links.csv`, in order: robots by number, the fusion center as `center`; a
/// row with an empty `to` counts a sender's frames dropped from its queue.
pub const HEADER: &str = "from,to,delivered,loss,range,queue,malformed";

/// One link's counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkCount {
    /// Frames delivered.
    pub delivered: u64,
    /// Lost by the channel model.
    pub loss: u64,
    /// The receiver was out of range.
    pub range: u64,
    /// Dropped from the sender's airtime queue (only in the row without a receiver).
    pub queue: u64,
    /// The frame did not decode, or claimed another sender.
    pub malformed: u64,
}

impl LinkCount {
    fn is_zero(&self) -> bool {
        *self == LinkCount::default()
    }
}

/// A dense matrix of [`LinkCount`]s over the senders and receivers seen (the center at slot
/// 0, robot `i` at slot `i + 1`), and per sender the frames its queue dropped.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Links {
    slots: usize,
    cells: Vec<LinkCount>,
    queued: Vec<u64>,
    /// This tick's fates in the order judged, when asked for ([`Links::keep_tick_log`]).
    tick_log: Option<Vec<Fate>>,
}

/// One frame's fate on one link: sender, receiver, and delivered or why not.
pub type Fate = (AgentId, AgentId, Result<(), DropReason>);

fn slot(a: AgentId) -> usize {
    if a == CENTER {
        0
    } else {
        a.0 as usize + 1
    }
}

fn of_slot(s: usize) -> AgentId {
    if s == 0 {
        CENTER
    } else {
        AgentId((s - 1) as u16)
    }
}

impl Links {
    /// Makes room for `needed` slots (the common case, room enough, inlined).
    #[inline]
    fn grow(&mut self, needed: usize) {
        if needed > self.slots {
            self.grow_to(needed);
        }
    }

    /// Grows the table to at least `needed` slots, keeping every count.
    #[cold]
    fn grow_to(&mut self, needed: usize) {
        let n = needed.max(2 * self.slots);
        let mut cells = vec![LinkCount::default(); n * n];
        for f in 0..self.slots {
            let row = &self.cells[f * self.slots..(f + 1) * self.slots];
            cells[f * n..f * n + self.slots].copy_from_slice(row);
        }
        self.cells = cells;
        self.queued.resize(n, 0);
        self.slots = n;
    }

    /// From now on, keeps each tick's fates for [`Links::take_tick_log`] (for a recording).
    pub fn keep_tick_log(&mut self) {
        self.tick_log = Some(Vec::new());
    }

    /// The fates counted since the last call (empty unless [`Links::keep_tick_log`]).
    pub fn take_tick_log(&mut self) -> Vec<Fate> {
        self.tick_log
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// Counts one frame's fate on the link `from` → `to`.
    pub fn count(&mut self, from: AgentId, to: AgentId, verdict: Result<(), DropReason>) {
        if let Some(log) = &mut self.tick_log {
            log.push((from, to, verdict));
        }
        let (f, t) = (slot(from), slot(to));
        self.grow(f.max(t) + 1);
        let c = &mut self.cells[f * self.slots + t];
        match verdict {
            Ok(()) => c.delivered += 1,
            Err(DropReason::Loss) => c.loss += 1,
            Err(DropReason::Range) => c.range += 1,
            Err(DropReason::Queue) => c.queue += 1,
            Err(DropReason::Malformed) => c.malformed += 1,
        }
    }

    /// Counts a frame of `from` dropped from its queue before it aired.
    pub fn queued(&mut self, from: AgentId) {
        let f = slot(from);
        self.grow(f + 1);
        self.queued[f] += 1;
    }

    /// The links that carried or dropped anything, by sender then receiver (the center
    /// first), then each sender's queue drops as `(from, None, count)`.
    pub fn rows(&self) -> Vec<(AgentId, Option<AgentId>, LinkCount)> {
        let mut out = Vec::new();
        for f in 0..self.slots {
            for t in 0..self.slots {
                let c = self.cells[f * self.slots + t];
                if !c.is_zero() {
                    out.push((of_slot(f), Some(of_slot(t)), c));
                }
            }
        }
        for (f, q) in self.queued.iter().enumerate().filter(|(_, q)| **q > 0) {
            let c = LinkCount {
                queue: *q,
                ..LinkCount::default()
            };
            out.push((of_slot(f), None, c));
        }
        out
    }

    /// The CSV text: [`HEADER`], then [`Links::rows`].
    pub fn to_csv(&self) -> String {
        let name = |a: AgentId| {
            if a == CENTER {
                "center".to_string()
            } else {
                a.0.to_string()
            }
        };
        let mut out = String::from(HEADER);
        out.push('\n');
        for (f, t, c) in self.rows() {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{}",
                name(f),
                t.map(name).unwrap_or_default(),
                c.delivered,
                c.loss,
                c.range,
                c.queue,
                c.malformed
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_count_each_fate_per_sender_and_receiver_and_grow_as_needed() {
        let mut l = Links::default();
        l.count(AgentId(0), AgentId(1), Ok(()));
        l.count(AgentId(0), AgentId(1), Err(DropReason::Loss));
        l.count(AgentId(5), AgentId(0), Err(DropReason::Range));
        l.count(AgentId(0), CENTER, Ok(()));
        l.count(CENTER, AgentId(5), Err(DropReason::Malformed));
        l.queued(AgentId(1));
        l.queued(AgentId(1));
        let csv = l.to_csv();
        assert!(l.take_tick_log().is_empty(), "no log unless asked");
        l.keep_tick_log();
        l.count(AgentId(2), AgentId(3), Ok(()));
        assert_eq!(l.take_tick_log(), [(AgentId(2), AgentId(3), Ok(()))]);
        assert!(l.take_tick_log().is_empty());
        l.count(AgentId(2), AgentId(3), Err(DropReason::Loss));
        let lines: Vec<String> = l.to_csv().lines().map(str::to_string).collect();
        // By sender: the center, robots 0, 2 and 5, then the queue drops.
        assert_eq!(lines[4], "2,3,1,1,0,0,0");
        assert_eq!(
            csv.lines().collect::<Vec<_>>(),
            [
                HEADER,
                "center,5,0,0,0,0,1",
                "0,center,1,0,0,0,0",
                "0,1,1,1,0,0,0",
                "5,0,0,0,1,0,0",
                "1,,0,0,0,2,0",
            ]
        );
    }
}
