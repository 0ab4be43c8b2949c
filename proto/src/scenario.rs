//! The scenario: every setting of a run, read from TOML, overridden by command-line flags,
//! then validated. `ScenarioFile`-style leniency is avoided: unknown keys are errors, and
//! every value is checked by [`Scenario::validate`], whose error names the field and value.

use crate::geom::Pos;
use serde::{Deserialize, Serialize};
use std::fmt;
use thiserror::Error;

/// The robots' decision rule, selected per run with `--policy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// Uniform over the free neighbours (and stay when boxed in).
    Random,
    /// Breadth-first search through known free cells to the nearest cell believed dirty.
    Frontier,
    /// Tabular Q-learning with ε-greedy selection (Eq. 8.15–8.22).
    Q,
    /// Q-learning with fixed depth planning (Sec. 8.3.3).
    QFdp,
    /// Q-learning with conditional exhaustive planning and a learned block size (Sec. 8.3.4).
    QCep,
    /// robowire's own: nearest-dirty exploration that takes the most enclosed of equally near
    /// cells, so it sweeps along walls and leaves no holes behind.
    Tidy,
}

impl PolicyKind {
    /// Every policy, in the order reports list them.
    pub const ALL: [PolicyKind; 6] = [
        PolicyKind::Random,
        PolicyKind::Frontier,
        PolicyKind::Q,
        PolicyKind::QFdp,
        PolicyKind::QCep,
        PolicyKind::Tidy,
    ];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Random => "random",
            PolicyKind::Frontier => "frontier",
            PolicyKind::Q => "q",
            PolicyKind::QFdp => "q-fdp",
            PolicyKind::QCep => "q-cep",
            PolicyKind::Tidy => "tidy",
        }
    }
}

impl fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for PolicyKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        PolicyKind::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = PolicyKind::ALL.iter().map(|p| p.name()).collect();
                format!("unknown policy `{s}`; expected one of {}", names.join(", "))
            })
    }
}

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

/// Whether robots share what they know over the radio (`--comm`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommMode {
    /// Position beacons only (every `beacon_period` ticks); nothing is merged.
    None,
    /// Beacons every tick, map deltas and keyframes; peers' facts are merged once aligned.
    Share,
}

impl std::str::FromStr for CommMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(CommMode::None),
            "share" => Ok(CommMode::Share),
            _ => Err(format!("unknown comm mode `{s}`; expected none or share")),
        }
    }
}

/// How agents learn the offsets between their private references (`--align`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlignMode {
    /// By rendezvous (side by side) and by composing peers' offsets.
    Rendezvous,
    /// Rendezvous, and grid matching of received maps against one's own (the default).
    #[serde(rename = "rendezvous+match")]
    RendezvousMatch,
    /// From the world's ground truth: an upper bound for experiments, not a robot's ability.
    Oracle,
}

impl AlignMode {
    /// The name `--align` and the summary use.
    pub fn name(self) -> &'static str {
        match self {
            AlignMode::Rendezvous => "rendezvous",
            AlignMode::RendezvousMatch => "rendezvous+match",
            AlignMode::Oracle => "oracle",
        }
    }
}

impl std::str::FromStr for AlignMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rendezvous" => Ok(AlignMode::Rendezvous),
            "rendezvous+match" => Ok(AlignMode::RendezvousMatch),
            "oracle" => Ok(AlignMode::Oracle),
            _ => Err(format!(
                "unknown alignment `{s}`; expected rendezvous+match, rendezvous or oracle"
            )),
        }
    }
}

/// The dirt-sensing mission and its learning (`--fl`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FlMode {
    /// Untyped dirt: any robot cleans any dirty cell it stands on (the Sec. 8.3 mission).
    None,
    /// Typed dirt; each robot picks its cleaning mode with a fixed untrained prior.
    Off,
    /// Typed dirt; each robot learns alone from its own samples.
    Local,
    /// Typed dirt; federated averaging through the fusion center in the broker.
    Fedavg,
    /// Typed dirt; for comparison only, a model trained on all robots' samples pooled (M_SUM of
    /// Eq. 9.15) is evaluated at the end. NOT privacy-preserving; the robots act as `local`.
    Central,
}

impl FlMode {
    /// The name `--fl` and the summary use.
    pub fn name(self) -> &'static str {
        match self {
            FlMode::None => "none",
            FlMode::Off => "off",
            FlMode::Local => "local",
            FlMode::Fedavg => "fedavg",
            FlMode::Central => "central",
        }
    }

    /// Dirt has kinds and robots must pick the right cleaning mode.
    pub fn typed(self) -> bool {
        self != FlMode::None
    }
}

impl std::str::FromStr for FlMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(FlMode::None),
            "off" => Ok(FlMode::Off),
            "local" => Ok(FlMode::Local),
            "fedavg" => Ok(FlMode::Fedavg),
            "central" => Ok(FlMode::Central),
            _ => Err(format!(
                "unknown learning mode `{s}`; expected none, off, local, fedavg or central"
            )),
        }
    }
}

/// How the fusion center combines updates (`--aggregator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Aggregator {
    /// FedAvg: the mean weighted by sample counts.
    Mean,
    /// Coordinate-wise median.
    Median,
    /// Coordinate-wise trimmed mean, dropping `trim` of the values at each end.
    Trimmed,
}

impl std::str::FromStr for Aggregator {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "mean" => Ok(Aggregator::Mean),
            "median" => Ok(Aggregator::Median),
            "trimmed" => Ok(Aggregator::Trimmed),
            _ => Err(format!(
                "unknown aggregator `{s}`; expected mean, median or trimmed"
            )),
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
}

impl Default for FlConfig {
    fn default() -> Self {
        FlConfig {
            mode: FlMode::None,
            round: 100,
            deadline: 5,
            aggregator: Aggregator::Mean,
            trim: 0.2,
            quant: 0,
            byzantine: 0,
            norm_bound: 100.0,
            lr: 0.5,
            epochs: 5,
            batch: 16,
            l2: 1e-3,
        }
    }
}

/// The wireless medium model (`--medium`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MediumKind {
    /// Every frame delivered to every other agent, nothing lost.
    Ideal,
    /// Each frame lost independently with probability `per`, per receiver.
    Fixed,
    /// Delivered only within `range` cells (Euclidean, true positions).
    Disk,
    /// Log-distance path loss with a loss per obstacle cell crossed, SNR, and a packet error
    /// rate from the SNR and the frame's length.
    Multiwall,
}

impl std::str::FromStr for MediumKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ideal" => Ok(MediumKind::Ideal),
            "fixed" => Ok(MediumKind::Fixed),
            "disk" => Ok(MediumKind::Disk),
            "multiwall" => Ok(MediumKind::Multiwall),
            _ => Err(format!(
                "unknown medium `{s}`; expected one of ideal, fixed, disk, multiwall"
            )),
        }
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

/// Every setting of a run. Field docs give the TOML key (the same name) and the flag.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Free text naming the scenario.
    pub name: String,
    /// The seed of every random choice (`--seed`).
    pub seed: u64,
    /// Number of robots (`--agents`), 1..=1024.
    pub agents: u16,
    /// The robots' policy (`--policy`).
    pub policy: PolicyKind,
    /// The floor: `"default"` for the embedded office floor, or a MovingAI `.map` path (`--map`).
    pub map: String,
    /// Probability that a dirt reading is wrong, Eq. 8.18–8.19 (`--pe`), in [0, 1].
    pub pe: f64,
    /// The run stops after this many ticks at the latest (`--max-ticks`), ≥ 1.
    pub max_ticks: u64,
    /// The run stops at this fraction of clean reachable cells (`--target-coverage`), in (0, 1].
    pub target_coverage: f64,
    /// Start cells `[[x, y], ...]`, one per agent; empty means seeded random distinct cells.
    pub starts: Vec<[i32; 2]>,
    /// How long the world and broker wait for a tick's steps (`--tick-deadline-ms`), ≥ 1.
    pub tick_deadline_ms: u32,
    /// Agents send a position beacon every this many ticks; 0 turns beacons off (`comm = none`).
    pub beacon_period: u32,
    /// Sharing over the radio (`--comm`).
    pub comm: CommMode,
    /// With `comm = share`, a keyframe of the whole known map every this many ticks, ≥ 1.
    pub keyframe_period: u32,
    /// How offsets between private references are found (`--align`).
    pub align: AlignMode,
    /// Fixed depth planning's window d (Eq. 8.23, `--fdp-depth`), ≥ 1.
    pub fdp_depth: u32,
    /// Smallest block size A of conditional exhaustive planning (`--cep-a`), ≥ 1.
    pub cep_a: u32,
    /// Largest block size B of conditional exhaustive planning (`--cep-b`), ≥ A.
    pub cep_b: u32,
    /// Q-learning's parameters.
    pub learning: LearningConfig,
    /// The medium.
    pub medium: MediumConfig,
    /// The dirt-sensing mission and its learning.
    pub fl: FlConfig,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: "default".into(),
            seed: 1,
            agents: 8,
            policy: PolicyKind::Tidy,
            map: "default".into(),
            pe: 0.0,
            max_ticks: 20_000,
            target_coverage: 1.0,
            starts: Vec::new(),
            tick_deadline_ms: 2_000,
            beacon_period: 10,
            comm: CommMode::None,
            keyframe_period: 50,
            align: AlignMode::RendezvousMatch,
            fdp_depth: 3,
            cep_a: 4,
            cep_b: 40,
            learning: LearningConfig::default(),
            medium: MediumConfig::default(),
            fl: FlConfig::default(),
        }
    }
}

/// A value that is out of its range. `field` is the TOML key.
#[derive(Debug, Error, PartialEq, Eq)]
#[error("{field} = {value}: {reason}")]
pub struct FieldError {
    /// The TOML key (the flag is `--` plus the key with `-` for `_`).
    pub field: &'static str,
    /// The offending value as written.
    pub value: String,
    /// What it must be.
    pub reason: String,
}

/// Why a scenario could not be read.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// Not TOML, or a key or type the schema does not know; the message carries line and column.
    #[error("{origin}: {message}")]
    Parse {
        /// The file (or "embedded default scenario").
        origin: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A value out of range.
    #[error("{origin}: {error}")]
    Field {
        /// The file, or the flag that set it.
        origin: String,
        /// The field and value.
        error: FieldError,
    },
}

fn bad(field: &'static str, value: impl fmt::Display, reason: &str) -> FieldError {
    FieldError {
        field,
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

impl Scenario {
    /// Parses TOML; `origin` names the source in errors. Does not validate.
    pub fn from_toml(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })
    }

    /// The fully resolved scenario as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// The explicit start cells as positions.
    pub fn start_cells(&self) -> Vec<Pos> {
        self.starts.iter().map(|[x, y]| Pos::new(*x, *y)).collect()
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(1..=1024).contains(&self.agents) {
            return Err(bad("agents", self.agents, "must be within 1..=1024"));
        }
        if !(0.0..=1.0).contains(&self.pe) {
            return Err(bad("pe", self.pe, "must be a probability within [0, 1]"));
        }
        if self.max_ticks == 0 {
            return Err(bad("max_ticks", self.max_ticks, "must be at least 1"));
        }
        if !(self.target_coverage > 0.0 && self.target_coverage <= 1.0) {
            return Err(bad(
                "target_coverage",
                self.target_coverage,
                "must be within (0, 1]",
            ));
        }
        if self.tick_deadline_ms == 0 {
            return Err(bad("tick_deadline_ms", 0, "must be at least 1"));
        }
        if !self.starts.is_empty() && self.starts.len() != self.agents as usize {
            return Err(bad(
                "starts",
                format!("{} cells", self.starts.len()),
                &format!("must list exactly one cell per agent ({})", self.agents),
            ));
        }
        if self.keyframe_period == 0 {
            return Err(bad("keyframe_period", 0, "must be at least 1"));
        }
        let f = &self.fl;
        if f.round < 2 {
            return Err(bad("fl.round", f.round, "must be at least 2"));
        }
        if f.deadline == 0 || f.deadline >= f.round {
            return Err(bad("fl.deadline", f.deadline, "must be within 1..fl.round"));
        }
        if !(0.0..0.5).contains(&f.trim) {
            return Err(bad("fl.trim", f.trim, "must be within [0, 0.5)"));
        }
        if f.quant != 0 && f.quant != 8 {
            return Err(bad("fl.quant", f.quant, "must be 0 or 8"));
        }
        if f.byzantine > self.agents {
            return Err(bad(
                "fl.byzantine",
                f.byzantine,
                "must not exceed the agents",
            ));
        }
        if !(f.lr > 0.0 && f.lr.is_finite()) {
            return Err(bad("fl.lr", f.lr, "must be positive"));
        }
        if f.batch == 0 {
            return Err(bad("fl.batch", 0, "must be at least 1"));
        }
        if !(f.l2 >= 0.0 && f.l2.is_finite()) {
            return Err(bad("fl.l2", f.l2, "must be ≥ 0"));
        }
        if f.norm_bound.is_nan() || f.norm_bound <= 0.0 {
            return Err(bad("fl.norm_bound", f.norm_bound, "must be positive"));
        }
        if self.fdp_depth == 0 {
            return Err(bad("fdp_depth", 0, "must be at least 1"));
        }
        if self.cep_a == 0 {
            return Err(bad("cep_a", 0, "must be at least 1"));
        }
        if self.cep_b < self.cep_a {
            return Err(bad(
                "cep_b",
                self.cep_b,
                &format!("must be at least cep_a ({})", self.cep_a),
            ));
        }
        let l = &self.learning;
        if !(0.0..=1.0).contains(&l.epsilon) {
            return Err(bad("learning.epsilon", l.epsilon, "must be within [0, 1]"));
        }
        if !(l.alpha > 0.0 && l.alpha <= 1.0) {
            return Err(bad("learning.alpha", l.alpha, "must be within (0, 1]"));
        }
        if !(0.0..1.0).contains(&l.gamma) {
            return Err(bad("learning.gamma", l.gamma, "must be within [0, 1)"));
        }
        if !(l.r_minus < 0.0 && l.r_minus.is_finite()) {
            return Err(bad(
                "learning.r_minus",
                l.r_minus,
                "must be below 0 (R− = −E1)",
            ));
        }
        if !(l.r_plus > l.r_minus && l.r_plus.is_finite() && l.q0.is_finite()) {
            return Err(bad(
                "learning.r_plus",
                l.r_plus,
                "must be finite and above r_minus",
            ));
        }
        let m = &self.medium;
        if !(0.0..=1.0).contains(&m.per) {
            return Err(bad("per", m.per, "must be a probability within [0, 1]"));
        }
        if !(m.range > 0.0 && m.range.is_finite()) {
            return Err(bad("range", m.range, "must be a positive number of cells"));
        }
        if m.latency == 0 {
            return Err(bad("latency", 0, "must be at least 1 tick"));
        }
        if m.queue == 0 {
            return Err(bad("medium.queue", 0, "must be at least 1 frame"));
        }
        let w = &m.multiwall;
        if ![
            w.tx_dbm,
            w.noise_dbm,
            w.pl0_db,
            w.exponent,
            w.wall_db,
            w.shadowing_db,
        ]
        .iter()
        .all(|v| v.is_finite())
            || w.exponent <= 0.0
            || w.wall_db < 0.0
            || w.shadowing_db < 0.0
        {
            return Err(bad(
                "medium.multiwall",
                format!("{w:?}"),
                "needs finite values, exponent > 0, wall_db ≥ 0, shadowing_db ≥ 0",
            ));
        }
        if self.map.trim().is_empty() {
            return Err(bad("map", "\"\"", "must be \"default\" or a path"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_scenario_is_valid_and_round_trips_through_toml() {
        let sut = Scenario::default();
        sut.validate().unwrap();
        let back = Scenario::from_toml(&sut.to_toml(), "test").unwrap();
        assert_eq!(back, sut);
    }

    #[test]
    fn a_partial_file_takes_defaults_for_the_rest() {
        let sut = Scenario::from_toml("agents = 3\npolicy = \"random\"\n", "t.toml").unwrap();
        assert_eq!(sut.agents, 3);
        assert_eq!(sut.policy, PolicyKind::Random);
        assert_eq!(sut.seed, Scenario::default().seed);
    }

    #[test]
    fn unknown_keys_and_wrong_types_name_the_line() {
        let err = Scenario::from_toml("agents = 3\nagnets = 4\n", "t.toml").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("t.toml") && msg.contains("agnets") && msg.contains("line 2"),
            "{msg}"
        );
        let err = Scenario::from_toml("agents = -3\n", "t.toml").unwrap_err();
        assert!(err.to_string().contains("-3"), "{err}");
    }

    #[test]
    fn out_of_range_values_name_field_and_value() {
        let sut = Scenario {
            pe: 1.5,
            ..Scenario::default()
        };
        let err = sut.validate().unwrap_err();
        assert_eq!(err.field, "pe");
        assert_eq!(err.value, "1.5");
        let sut = Scenario {
            agents: 0,
            ..Scenario::default()
        };
        assert_eq!(sut.validate().unwrap_err().field, "agents");
        let sut = Scenario {
            target_coverage: 0.0,
            ..Scenario::default()
        };
        assert_eq!(sut.validate().unwrap_err().field, "target_coverage");
        let sut = Scenario {
            starts: vec![[1, 1]],
            ..Scenario::default()
        };
        assert_eq!(sut.validate().unwrap_err().field, "starts");
        let sut = Scenario {
            cep_a: 10,
            cep_b: 5,
            ..Scenario::default()
        };
        assert_eq!(sut.validate().unwrap_err().field, "cep_b");
        let mut sut = Scenario::default();
        sut.learning.gamma = 1.0;
        assert_eq!(sut.validate().unwrap_err().field, "learning.gamma");
        let mut sut = Scenario::default();
        sut.medium.per = 1.2;
        assert_eq!(sut.validate().unwrap_err().field, "per");
        let mut sut = Scenario::default();
        sut.medium.latency = 0;
        assert_eq!(sut.validate().unwrap_err().field, "latency");
        let mut sut = Scenario::default();
        sut.medium.range = -1.0;
        assert_eq!(sut.validate().unwrap_err().field, "range");
        for (f, want) in [
            (
                (|s: &mut Scenario| s.fl.round = 1) as fn(&mut Scenario),
                "fl.round",
            ),
            (|s| s.fl.deadline = 100, "fl.deadline"),
            (|s| s.fl.trim = 0.5, "fl.trim"),
            (|s| s.fl.quant = 4, "fl.quant"),
            (|s| s.fl.byzantine = 9, "fl.byzantine"),
            (|s| s.fl.lr = 0.0, "fl.lr"),
            (|s| s.fl.batch = 0, "fl.batch"),
            (|s| s.fl.l2 = f64::NAN, "fl.l2"),
            (|s| s.fl.norm_bound = 0.0, "fl.norm_bound"),
        ] {
            let mut sut = Scenario::default();
            f(&mut sut);
            assert_eq!(sut.validate().unwrap_err().field, want);
        }
    }

    #[test]
    fn an_unknown_fl_key_in_a_scenario_file_is_named_with_its_line() {
        let err = Scenario::from_toml("seed = 2\n[fl]\nmode = \"fedavg\"\nrounds = 5\n", "s.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("s.toml") && err.contains("rounds") && err.contains("line 4"),
            "{err}"
        );
        let err = Scenario::from_toml("[fl]\nmode = \"gossip\"\n", "s.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("gossip"), "{err}");
    }

    #[test]
    fn policy_names_parse_and_unknown_ones_list_the_choices() {
        assert_eq!("frontier".parse::<PolicyKind>(), Ok(PolicyKind::Frontier));
        for p in PolicyKind::ALL {
            assert_eq!(p.name().parse::<PolicyKind>(), Ok(p));
        }
        let err = "greedy".parse::<PolicyKind>().unwrap_err();
        assert!(err.contains("greedy") && err.contains("random"));
    }
}
