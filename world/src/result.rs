//! What a run reports at the end, built by either engine: the world process writes it to the run
//! folder (`world.result.json`), the in-process engine returns it, and the launcher or engine
//! completes it with the offsets and the learning evaluation.

use crate::sim::WorldOutcome;
use robowire_proto::broker_to_world::MediumTotals;
use serde::{Deserialize, Serialize};

/// What the world process reports at the end (written to the run folder as JSON).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldResult {
    /// The figures both engines agree on.
    pub outcome: WorldOutcome,
    /// Frame counts from the broker's `MediumDone`s.
    pub medium: MediumTotals,
    /// Ticks played without a broker.
    pub brokerless_ticks: u64,
    /// Samples that could not be delivered because a queue was full (should be 0).
    pub undeliverable: u64,
    /// Messages that did not decode.
    pub malformed_messages: u64,
    /// Seconds from the first tick to the end of the last (start-up excluded).
    #[serde(default)]
    pub wall_seconds: f64,
    /// Each agent's frame origin in the world, `[x, y]`, to check the offsets agents found.
    #[serde(default)]
    pub origins: Vec<[i32; 2]>,
    /// Offsets the agents found, checked against `origins` (filled in by whoever reads the
    /// agents' reports: the launcher from their logs, the in-process engine directly).
    #[serde(default)]
    pub offsets: crate::alignment_check::OffsetStats,
    /// The learning evaluation (filled in by the launcher from the agents' sample files, or by
    /// the in-process engine directly); `None` without typed dirt.
    #[serde(default)]
    pub fl: Option<FlEval>,
}

/// How well the robots' final models sense dirt, and the pooled baseline M_SUM (Eq. 9.15).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FlEval {
    /// Labelled samples the robots collected (they never left the robots during the run).
    pub samples: u64,
    /// Mean test accuracy of the robots' final models.
    pub models_accuracy: f64,
    /// Mean test loss of the robots' final models.
    pub models_loss: f64,
    /// Test accuracy of the model trained on all samples pooled, same model and budget.
    pub central_accuracy: f64,
    /// Its test loss, L_SUM.
    pub central_loss: f64,
}
