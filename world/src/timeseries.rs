//! The per-tick time series of a run (`timeseries.csv`): one row per tick played, the same
//! from both engines, so "coverage over time" is counted in ticks, never in wall time.

use crate::result::StepReport;
use robowire_proto::broker_to_world::MediumDone;
use std::fmt::Write;

/// The columns of `timeseries.csv`, in order.
pub const HEADER: &str = "tick,cleaned,clean,coverage,robots_live,late_steps,frames_sent,\
frames_delivered,frames_dropped,offsets_known,fl_round,fl_aggregated,fl_accuracy,fl_loss";

/// One tick's row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Row {
    /// The tick played.
    pub tick: u64,
    /// Cells cleaned in this tick.
    pub cleaned: usize,
    /// Clean cells after it.
    pub clean: usize,
    /// `clean` over the free cells.
    pub coverage: f64,
    /// Robots that took part.
    pub robots_live: usize,
    /// Live robots whose step missed the tick.
    pub late_steps: usize,
    /// Radio frames aired in the tick (0 without a medium).
    pub frames_sent: u32,
    /// Deliveries made (one per frame and receiver).
    pub frames_delivered: u32,
    /// Deliveries dropped, every reason together.
    pub frames_dropped: u32,
    /// Ordered pairs of robots (a, b) where a knew its offset to b's frame, summed over the
    /// robots that stepped in time.
    pub offsets_known: u64,
    /// The federated round the fusion center closed in this tick, if one did: its number,
    /// updates aggregated, and the global model's test accuracy and loss.
    pub fl: Option<(u32, u32, f64, f64)>,
}

impl Row {
    /// The row of a tick from the world's report, the live count, the medium's word (`None`
    /// without a medium) and the offsets the robots reported.
    pub fn of(
        report: &StepReport,
        robots_live: usize,
        medium: Option<&MediumDone>,
        offsets_known: u64,
    ) -> Row {
        Row {
            tick: report.tick.0,
            cleaned: report.cleaned,
            clean: report.clean,
            coverage: report.coverage,
            robots_live,
            late_steps: report.late,
            frames_sent: medium.map_or(0, |m| m.frames_sent),
            frames_delivered: medium.map_or(0, |m| m.frames_delivered),
            frames_dropped: medium.map_or(0, |m| m.frames_dropped.iter().map(|d| d.1).sum()),
            offsets_known,
            fl: medium
                .and_then(|m| m.fl.round)
                .map(|r| (r.round, r.aggregated, r.accuracy, r.loss)),
        }
    }
}

/// Every row of a run, in tick order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timeseries {
    rows: Vec<Row>,
}

impl Timeseries {
    /// Every row, in tick order.
    pub fn rows(&self) -> &[Row] {
        &self.rows
    }

    /// Adds the next tick's row.
    pub fn push(&mut self, row: Row) {
        self.rows.push(row);
    }

    /// The last row added.
    pub fn last(&self) -> Option<&Row> {
        self.rows.last()
    }

    /// The CSV text: [`HEADER`], then a line per tick; the learning columns are empty in
    /// ticks that closed no round. Floats are written in full (Rust's shortest round trip).
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(64 * (self.rows.len() + 1));
        out.push_str(HEADER);
        out.push('\n');
        for r in &self.rows {
            let _ = write!(
                out,
                "{},{},{},{},{},{},{},{},{},{},",
                r.tick,
                r.cleaned,
                r.clean,
                r.coverage,
                r.robots_live,
                r.late_steps,
                r.frames_sent,
                r.frames_delivered,
                r.frames_dropped,
                r.offsets_known
            );
            match r.fl {
                Some((round, aggregated, acc, loss)) => {
                    let _ = writeln!(out, "{round},{aggregated},{acc},{loss}");
                }
                None => out.push_str(",,,\n"),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robowire_proto::broker_to_world::{DropReason, FlTick, RoundReport};
    use robowire_proto::ids::Tick;

    fn report(tick: u64, cleaned: usize, clean: usize) -> StepReport {
        StepReport {
            tick: Tick(tick),
            cleaned,
            clean,
            coverage: clean as f64 / 8.0,
            late: 0,
            end: None,
        }
    }

    #[test]
    fn a_row_counts_the_ticks_frames_and_round_and_prints_empty_cells_otherwise() {
        let mut ts = Timeseries::default();
        ts.push(Row::of(&report(1, 1, 1), 2, None, 0));
        let done = MediumDone {
            tick: Tick(2),
            taken: Vec::new(),
            frames_sent: 3,
            frames_delivered: 4,
            frames_dropped: vec![(DropReason::Loss, 1), (DropReason::Range, 1)],
            bytes_sent: 99,
            fl: FlTick {
                round: Some(RoundReport {
                    round: 1,
                    aggregated: 2,
                    accuracy: 0.75,
                    loss: 0.5,
                }),
                ..FlTick::default()
            },
        };
        ts.push(Row::of(&report(2, 2, 3), 2, Some(&done), 2));
        let csv = ts.to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], HEADER);
        assert_eq!(lines[1], "1,1,1,0.125,2,0,0,0,0,0,,,,");
        assert_eq!(lines[2], "2,2,3,0.375,2,0,3,4,2,2,1,2,0.75,0.5");
        assert_eq!(lines[0].split(',').count(), lines[2].split(',').count());
    }
}
