//! Checking the offsets agents found between their private references against the world's
//! ground truth: agent B's frame origin seen from agent A's must be `origin(B) − origin(A)`.

use robowire_proto::geom::Pos;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One offset an agent found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FoundOffset {
    /// The agent that found it.
    pub agent: u16,
    /// The peer whose frame it locates.
    pub peer: u16,
    /// The peer's origin in the agent's frame.
    pub offset: Pos,
    /// How: "rendezvous", "relayed", "match" or "oracle".
    pub method: String,
    /// The tick it was found at.
    pub tick: u64,
    /// The tick the agent took it back at, if it did.
    pub retracted: Option<u64>,
}

/// The run's offset figures, as `summary.json` reports them.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct OffsetStats {
    /// Offsets found, by method.
    pub found: BTreeMap<String, u64>,
    /// Offsets that disagree with the ground truth (should be 0).
    pub wrong: u64,
    /// The first tick any agent knew any offset.
    pub first_tick: Option<u64>,
    /// Robot-ticks during which a robot held at least one wrong offset (should be 0): an offset
    /// found in tick t is in use from tick t + 1 to the run's last tick, or to the tick before
    /// the one it was taken back in.
    #[serde(default)]
    pub wrong_offset_ticks: u64,
    /// Offsets taken back (right or wrong).
    #[serde(default)]
    pub retracted: u64,
}

/// Checks every found offset against the world's `origins`; `ticks` is the number of ticks
/// the run played.
pub fn check(found: &[FoundOffset], origins: &[Pos], ticks: u64) -> OffsetStats {
    let mut s = OffsetStats::default();
    // Per agent, the ticks [from, to) it held a wrong offset in.
    let mut wrong_held: BTreeMap<u16, Vec<(u64, u64)>> = BTreeMap::new();
    for f in found {
        *s.found.entry(f.method.clone()).or_default() += 1;
        s.retracted += u64::from(f.retracted.is_some());
        if !is_right(f, origins) {
            s.wrong += 1;
            let to = f.retracted.unwrap_or(u64::MAX).min(ticks.saturating_add(1));
            let from = f.tick.saturating_add(1);
            wrong_held
                .entry(f.agent)
                .or_default()
                .push((from, to.max(from)));
        }
        s.first_tick = Some(s.first_tick.map_or(f.tick, |t| t.min(f.tick)));
    }
    s.wrong_offset_ticks = wrong_held.into_values().map(covered).sum();
    s
}

/// How many ticks the half-open spans cover together.
fn covered(mut spans: Vec<(u64, u64)>) -> u64 {
    spans.sort_unstable();
    let (mut total, mut reached) = (0, 0);
    for (from, to) in spans {
        let from = from.max(reached);
        if to > from {
            total += to - from;
            reached = to;
        }
    }
    total
}

/// Whether `f` agrees with the true frame origins (`origin(peer) − origin(agent)`).
pub fn is_right(f: &FoundOffset, origins: &[Pos]) -> bool {
    match (origins.get(f.peer as usize), origins.get(f.agent as usize)) {
        (Some(b), Some(a)) => b.minus(*a) == f.offset,
        _ => false,
    }
}

/// The columns of `offsets.csv`, in order.
pub const CSV_HEADER: &str = "tick,robot,peer,method,x,y,right,retracted";

/// `offsets.csv`: one line per offset found, by tick, then robot, then peer: when robot
/// found where peer's frame origin lies in its own frame (`x`, `y`), how, and whether that
/// agrees with the truth (`right`: `true` or `false`), and the tick it took it back at
/// (`retracted`, empty if it kept it).
pub fn to_csv(found: &[FoundOffset], origins: &[Pos]) -> String {
    let mut sorted: Vec<&FoundOffset> = found.iter().collect();
    sorted.sort_by_key(|f| (f.tick, f.agent, f.peer));
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for f in sorted {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            f.tick,
            f.agent,
            f.peer,
            f.method,
            f.offset.x,
            f.offset.y,
            is_right(f, origins),
            f.retracted.map(|t| t.to_string()).unwrap_or_default()
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_are_checked_against_the_origins() {
        let origins = [Pos::new(10, 5), Pos::new(4, 9)];
        let ok = FoundOffset {
            agent: 0,
            peer: 1,
            offset: Pos::new(-6, 4),
            method: "rendezvous".into(),
            tick: 30,
            retracted: None,
        };
        let bad = FoundOffset {
            agent: 1,
            peer: 0,
            offset: Pos::new(6, -3),
            method: "relayed".into(),
            tick: 12,
            retracted: None,
        };
        let later = FoundOffset {
            tick: 40,
            ..bad.clone()
        };
        let s = check(&[ok, bad, later], &origins, 100);
        assert_eq!(s.wrong, 2);
        assert_eq!(s.found.get("rendezvous"), Some(&1));
        assert_eq!(s.first_tick, Some(12));
        // Agent 1 held a wrong offset from tick 13 to 100: 88 robot-ticks (the second wrong
        // one, from tick 40, adds none); agent 0's offset is right.
        assert_eq!(s.wrong_offset_ticks, 88);
    }

    #[test]
    fn the_csv_lists_offsets_by_tick_and_marks_the_wrong_ones() {
        let origins = [Pos::new(10, 5), Pos::new(4, 9)];
        let found = [
            FoundOffset {
                agent: 0,
                peer: 1,
                offset: Pos::new(-6, 4),
                method: "rendezvous".into(),
                tick: 30,
                retracted: None,
            },
            FoundOffset {
                agent: 1,
                peer: 0,
                offset: Pos::new(6, -3),
                method: "match".into(),
                tick: 12,
                retracted: Some(50),
            },
        ];
        assert_eq!(
            to_csv(&found, &origins),
            "tick,robot,peer,method,x,y,right,retracted\n12,1,0,match,6,-3,false,50\n\
             30,0,1,rendezvous,-6,4,true,\n"
        );
    }

    #[test]
    fn a_wrong_offset_taken_back_counts_only_the_ticks_it_was_held() {
        let origins = [Pos::new(0, 0), Pos::new(4, 9), Pos::new(1, 1)];
        let wrong = |peer: u16, tick: u64, retracted: Option<u64>| FoundOffset {
            agent: 0,
            peer,
            offset: Pos::new(50, 50),
            method: "match".into(),
            tick,
            retracted,
        };
        // Agent 0 held a wrong offset of peer 1 in ticks 11..=19 (found in 10, taken back in
        // 20): 9 ticks; one of peer 2 in ticks 16..=29 overlaps it: together ticks 11..=29, 19.
        let found = [wrong(1, 10, Some(20)), wrong(2, 15, Some(30))];
        let s = check(&found, &origins, 100);
        assert_eq!((s.wrong, s.retracted, s.wrong_offset_ticks), (2, 2, 19));
        // Kept to the end of a 100-tick run, the second makes it ticks 11..=100: 90.
        let found = [wrong(1, 10, Some(20)), wrong(2, 15, None)];
        assert_eq!(check(&found, &origins, 100).wrong_offset_ticks, 90);
        // Taken back in the tick after it was found: never in use.
        assert_eq!(
            check(&[wrong(1, 10, Some(11))], &origins, 100).wrong_offset_ticks,
            0
        );
    }
}
