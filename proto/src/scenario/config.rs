//! The scenario's sub-tables (`[learning]`, `[fl]`, `[medium]`, `[medium.multiwall]`) and their
//! defaults.

use super::{
    Aggregator, Average, Correction, FlMode, MediumKind, ModelKind, Schedule, SensorModel, Suites,
};
use serde::{Deserialize, Serialize};

/// The `[learning]` table: Q-learning's parameters (defaults as the book's Fig. 8.11).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearningConfig {
    /// Exploration probability ε (Eq. 8.21), in [0, 1].
    pub epsilon: f64,
    /// Learning rate α (Eq. 8.20), in (0, 1].
    pub alpha: f64,
    /// Discount γ, in [0, 1).
    pub gamma: f64,
    /// Reward of a cell believed dirty, R+ = Rgood − E1 (Eq. 8.17).
    pub r_plus: f64,
    /// Reward of a cell believed clean, R− = −E1 (Eq. 8.17), below 0.
    pub r_minus: f64,
    /// Value of a state-action pair not yet seen.
    pub q0: f64,
}

impl Default for LearningConfig {
    fn default() -> Self {
        LearningConfig {
            epsilon: 0.1,
            alpha: 0.1,
            gamma: 0.9,
            r_plus: 1.0,
            r_minus: -0.5,
            q0: 1.0,
        }
    }
}

/// The `[fl]` table: the dirt-sensing mission and federated learning.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlConfig {
    /// `mode` (`--fl`).
    pub mode: FlMode,
    /// A round every this many ticks (`--fl-round`), ≥ 2.
    pub round: u32,
    /// Ticks after a round's start by which updates must reach the center, ≥ 1 and < round.
    pub deadline: u32,
    /// `--aggregator`.
    pub aggregator: Aggregator,
    /// When the center aggregates (`--fl-schedule`).
    pub schedule: Schedule,
    /// `async`: what a new version averages (`--fl-average`).
    pub average: Average,
    /// `async`: updates folded into the global model at a time (`--fl-buffer`); 0: half the
    /// robots, ⌈N/2⌉.
    pub buffer: u32,
    /// `async`: the oldest global version an update may have been trained from, counted back
    /// from the center's current one (`--fl-staleness`).
    pub staleness: u32,
    /// Store-and-forward: a robot sends its unacknowledged update again every this many ticks
    /// until the center's acknowledgement reaches it, a newer update replaces it or it is too
    /// old to be taken (`--fl-retry`; 0: sent once).
    pub retry: u32,
    /// `async`: the server learning rate η of the FedBuff step, in (0, 1].
    pub server_lr: f64,
    /// The access points' cells, all wired to the one fusion center; empty: one at the free
    /// cell nearest the floor's centre.
    pub access_points: Vec<[i32; 2]>,
    /// The robots' dirt sensor (`--fl-sensor`).
    pub sensor: SensorModel,
    /// The robots' dirt classifier (`--fl-model`).
    pub model: ModelKind,
    /// The robots' sensor suites (`--fl-suites`); `vertical` splits them whatever this says.
    pub suites: Suites,
    /// Relaying: robots carry each other's updates toward the center and the center's global
    /// model out, each at most this many hops (`--fl-relay-hops`; 0: no relaying).
    pub relay_hops: u32,
    /// Fraction trimmed at each end by `trimmed` (`--trim`), in [0, 0.5).
    pub trim: f64,
    /// 0 for f32 weights, 8 for 8-bit quantised updates (`--fl-quant`).
    pub quant: u8,
    /// Agents 0..K send poisoned updates (`--byzantine`).
    pub byzantine: u16,
    /// The center rejects updates whose L2 norm exceeds this.
    pub norm_bound: f64,
    /// SGD learning rate.
    pub lr: f64,
    /// Local epochs per round.
    pub epochs: u32,
    /// Mini-batch size, ≥ 1.
    pub batch: u32,
    /// L2 weight.
    pub l2: f64,
    /// `fedavg`: SCAFFOLD's drift correction or none.
    pub correction: Correction,
}

impl Default for FlConfig {
    fn default() -> Self {
        FlConfig {
            mode: FlMode::None,
            round: 100,
            deadline: 5,
            aggregator: Aggregator::Mean,
            schedule: Schedule::Sync,
            average: Average::Latest,
            buffer: 4,
            staleness: 4,
            retry: 0,
            server_lr: 1.0,
            access_points: Vec::new(),
            sensor: SensorModel::Iid,
            model: ModelKind::Softmax,
            suites: Suites::All,
            relay_hops: 0,
            trim: 0.2,
            quant: 0,
            byzantine: 0,
            norm_bound: 100.0,
            lr: 0.5,
            epochs: 5,
            batch: 16,
            l2: 1e-3,
            correction: Correction::None,
        }
    }
}

impl FlConfig {
    /// Whether robots carry one sensor suite each ([`Suites::Split`], or `vertical`).
    pub fn split(&self) -> bool {
        self.suites == Suites::Split || self.mode == FlMode::Vertical
    }
}

/// The `[medium.multiwall]` table. Distances are in cells (d0 = 1 cell).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MultiWallConfig {
    /// Transmit power, dBm.
    pub tx_dbm: f64,
    /// Noise floor, dBm.
    pub noise_dbm: f64,
    /// Path loss at the reference distance of 1 cell, dB.
    pub pl0_db: f64,
    /// Path-loss exponent n.
    pub exponent: f64,
    /// Loss per obstacle cell on the straight line between the two cells, dB.
    pub wall_db: f64,
    /// Standard deviation of log-normal shadowing, dB (0: none).
    pub shadowing_db: f64,
}

impl Default for MultiWallConfig {
    /// Defaults that make a 10-cell link through two walls marginal: PL = 40 + 30 + 2 · 7 =
    /// 84 dB, SNR = 0 − 84 + 90 = 6 dB, and a 64-byte frame is lost with probability 0.71.
    fn default() -> Self {
        MultiWallConfig {
            tx_dbm: 0.0,
            noise_dbm: -90.0,
            pl0_db: 40.0,
            exponent: 3.0,
            wall_db: 7.0,
            shadowing_db: 0.0,
        }
    }
}

/// The `[medium]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MediumConfig {
    /// The model (`--medium`).
    pub kind: MediumKind,
    /// `fixed`: packet error rate (`--per`), in [0, 1].
    pub per: f64,
    /// `disk`: range in cells (`--range`), > 0.
    pub range: f64,
    /// Ticks from sending to reading (`--latency`), ≥ 1.
    pub latency: u32,
    /// Bytes an agent may put on the air per tick (`--airtime`); 0 means unlimited. Frames
    /// beyond it wait in the sender's queue.
    pub airtime: u32,
    /// Frames that may wait per agent; when full, the oldest is dropped and counted.
    pub queue: u32,
    /// `multiwall`'s parameters.
    pub multiwall: MultiWallConfig,
}

impl Default for MediumConfig {
    fn default() -> Self {
        MediumConfig {
            kind: MediumKind::Ideal,
            per: 0.1,
            range: 20.0,
            latency: 1,
            airtime: 0,
            queue: 64,
            multiwall: MultiWallConfig::default(),
        }
    }
}
