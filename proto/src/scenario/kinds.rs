//! The scenario's enumerated choices (`--policy`, `--comm`, `--align`, `--fl`, `--aggregator`,
//! `--medium`): their TOML spellings, flag parsing and names.

use serde::{Deserialize, Serialize};
use std::fmt;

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

/// Whether robots share what they know over the radio (`--comm`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommMode {
    /// Position beacons only (every `beacon_period` ticks); nothing is merged.
    None,
    /// Beacons every tick, map deltas and keyframes; peers' facts are merged once aligned.
    Share,
}

impl CommMode {
    /// Its name on the command line and in the summary.
    pub fn name(self) -> &'static str {
        match self {
            CommMode::None => "none",
            CommMode::Share => "share",
        }
    }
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

/// What a robot makes of an aligned peer that fell silent (`--peer-silence`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PeerSilence {
    /// Plan around peers heard last tick only: a silent peer's cells are free to take at once
    /// (the default).
    Drop,
    /// Keep planning around a silent peer's last place while a Bayesian network, given how
    /// long it has been silent and how often it was heard before, finds it more likely alive
    /// (out of reach or on a lossy link) than stopped.
    Diagnose,
    /// Plan around where a silent peer is predicted to be, by a movement model each robot
    /// learns of its peers from their beacons (RL-DT, Sec. 9.3.7), while the predicted path is
    /// more likely than not; its goal claim holds as long.
    Predict,
}

impl PeerSilence {
    /// The name `--peer-silence` uses.
    pub fn name(self) -> &'static str {
        match self {
            PeerSilence::Drop => "drop",
            PeerSilence::Diagnose => "diagnose",
            PeerSilence::Predict => "predict",
        }
    }
}

impl std::str::FromStr for PeerSilence {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "drop" => Ok(PeerSilence::Drop),
            "diagnose" => Ok(PeerSilence::Diagnose),
            "predict" => Ok(PeerSilence::Predict),
            _ => Err(format!(
                "unknown peer silence `{s}`; expected drop, diagnose or predict"
            )),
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
    /// Typed dirt; decentralised averaging without a center: each round a robot averages its
    /// model with those of the neighbours it heard (Metropolis–Hastings weights).
    Gossip,
    /// Typed dirt; for comparison only, a model trained on all robots' samples pooled (M_SUM of
    /// Eq. 9.15) is evaluated at the end. NOT privacy-preserving; the robots act as `local`.
    Central,
    /// Typed dirt; vertical federated learning (Sec. 9.4.1): half the robots carry one sensor
    /// suite, half the other, and the softmax model split by suite is trained over the cells
    /// both kinds read (partial logits and gradients through the fusion center, never
    /// features); the robots act as `local` on their own suite.
    Vertical,
}

impl FlMode {
    /// The name `--fl` and the summary use.
    pub fn name(self) -> &'static str {
        match self {
            FlMode::None => "none",
            FlMode::Off => "off",
            FlMode::Local => "local",
            FlMode::Fedavg => "fedavg",
            FlMode::Gossip => "gossip",
            FlMode::Central => "central",
            FlMode::Vertical => "vertical",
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
            "gossip" => Ok(FlMode::Gossip),
            "central" => Ok(FlMode::Central),
            "vertical" => Ok(FlMode::Vertical),
            _ => Err(format!(
                "unknown learning mode `{s}`; expected none, off, local, fedavg, gossip, central or vertical"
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

/// When the fusion center aggregates (`--fl-schedule`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Schedule {
    /// Synchronous FedAvg: a round every `fl.round` ticks; the updates that reach the center
    /// within `fl.deadline` ticks of the round's start are averaged, later ones refused.
    Sync,
    /// Buffered asynchronous aggregation (FedBuff): the center takes updates whenever they
    /// arrive and folds every `fl.buffer` of them into the global model, each weighted down by
    /// its staleness; updates more than `fl.staleness` versions old are refused.
    Async,
}

impl Schedule {
    /// Its name, as the flag and the summary spell it.
    pub fn name(self) -> &'static str {
        match self {
            Schedule::Sync => "sync",
            Schedule::Async => "async",
        }
    }
}

impl std::str::FromStr for Schedule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sync" => Ok(Schedule::Sync),
            "async" => Ok(Schedule::Async),
            _ => Err(format!("unknown schedule `{s}`; expected sync or async")),
        }
    }
}

/// What a new global version averages under `async` (`--fl-average`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Average {
    /// Every robot's latest update still within the staleness bound, whenever a buffer is
    /// full: each version hears every robot whose update is recent, not only the ones that
    /// reached the center last, so robots that reach it often do not pull the model their way.
    Latest,
    /// Only the buffer's updates, as changes against the versions they were trained from,
    /// weighted down by staleness (the FedBuff step).
    Buffer,
}

impl Average {
    /// Its name, as the flag and the summary spell it.
    pub fn name(self) -> &'static str {
        match self {
            Average::Latest => "latest",
            Average::Buffer => "buffer",
        }
    }
}

impl std::str::FromStr for Average {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "latest" => Ok(Average::Latest),
            "buffer" => Ok(Average::Buffer),
            _ => Err(format!("unknown average `{s}`; expected latest or buffer")),
        }
    }
}

/// How `fedavg`'s local training meets client drift (`fl.correction`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Correction {
    /// Plain local SGD (FedAvg).
    None,
    /// SCAFFOLD's control variates: each local step follows the robot's gradient corrected
    /// by the center's control less its own; the controls travel after the weights in the
    /// update and in the global model, so both carry twice the weights.
    Scaffold,
}

impl Correction {
    /// Its name, as the scenario and the tables spell it.
    pub fn name(self) -> &'static str {
        match self {
            Correction::None => "none",
            Correction::Scaffold => "scaffold",
        }
    }
}

impl std::str::FromStr for Correction {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Correction::None),
            "scaffold" => Ok(Correction::Scaffold),
            _ => Err(format!(
                "unknown correction `{s}`; expected none or scaffold"
            )),
        }
    }
}

/// The robots' dirt sensor (`--fl-sensor`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorModel {
    /// Every robot's sensor reads alike: a kind's mean plus its room material's shift plus
    /// noise. Robots' samples are close to identically distributed.
    Iid,
    /// Robots differ: each robot's sensor has its own calibration offset, and materials shift
    /// readings more, so a robot's own samples mislead it in rooms it has not seen and on
    /// other robots' offsets; the held-out test set is read by the fleet's sensors.
    NonIid,
}

impl SensorModel {
    /// Its name, as the flag and the summary spell it.
    pub fn name(self) -> &'static str {
        match self {
            SensorModel::Iid => "iid",
            SensorModel::NonIid => "non-iid",
        }
    }
}

impl std::str::FromStr for SensorModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "iid" => Ok(SensorModel::Iid),
            "non-iid" => Ok(SensorModel::NonIid),
            _ => Err(format!(
                "unknown sensor model `{s}`; expected iid or non-iid"
            )),
        }
    }
}

/// The robots' dirt classifier (`--fl-model`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// Multinomial logistic regression, trained by SGD each round (the book's Sec. 9.4 local
    /// model); the one federated learning averages.
    #[default]
    Softmax,
    /// A classification tree (Sec. 9.3), grown anew on the robot's samples each round and
    /// pruned on a quarter of them; trees cannot be averaged or split by feature, so only
    /// with `off`, `local` and `central`.
    Tree,
}

impl ModelKind {
    /// Its name, as the flag and the summary spell it.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Softmax => "softmax",
            ModelKind::Tree => "tree",
        }
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "softmax" => Ok(ModelKind::Softmax),
            "tree" => Ok(ModelKind::Tree),
            _ => Err(format!("unknown model `{s}`; expected softmax or tree")),
        }
    }
}

/// Which sensors the robots carry (`--fl-suites`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Suites {
    /// Every robot reads all six features.
    #[default]
    All,
    /// Even robots carry camera and lidar, odd ones ultrasonic, moisture and roughness
    /// ([`crate::learning::SUITES`]); a robot reads only its own suite's features.
    Split,
}

impl Suites {
    /// Its name, as the flag and the summary spell it.
    pub fn name(self) -> &'static str {
        match self {
            Suites::All => "all",
            Suites::Split => "split",
        }
    }
}

impl std::str::FromStr for Suites {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "all" => Ok(Suites::All),
            "split" => Ok(Suites::Split),
            _ => Err(format!(
                "unknown sensor suites `{s}`; expected all or split"
            )),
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

impl MediumKind {
    /// Its name, as the flag and the summary spell it.
    pub fn name(self) -> &'static str {
        match self {
            MediumKind::Ideal => "ideal",
            MediumKind::Fixed => "fixed",
            MediumKind::Disk => "disk",
            MediumKind::Multiwall => "multiwall",
        }
    }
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
