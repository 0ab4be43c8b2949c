//! A learning setting of `robowire learn`: `MODE[:per=P|:mw][:agg=A]...`, parsed, named and
//! applied to the base scenario.

use robowire_proto::scenario::{
    Aggregator, Average, Correction, FlMode, MediumKind, ModelKind, Scenario, Schedule, SensorModel,
};

/// One learning setting.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    mode: FlMode,
    per: f64,
    aggregator: Aggregator,
    /// Agents 0..K are Byzantine.
    pub(super) byzantine: u16,
    quant: u8,
    /// Over `multiwall` (the scenario's walls) instead of `ideal` / `fixed`.
    multiwall: bool,
    /// `fl.schedule`, `fl.relay_hops`, `fl.sensor` when given.
    schedule: Option<Schedule>,
    relay: Option<u32>,
    sensor: Option<SensorModel>,
    /// `fl.buffer` when given.
    buffer: Option<u32>,
    /// `fl.average` when given.
    average: Option<Average>,
    /// `fl.model`: a tree instead of softmax.
    tree: bool,
    /// `fl.suites = "split"`: half the robots carry one sensor suite, half the other.
    split: bool,
    /// `fl.correction = "scaffold"`.
    scaffold: bool,
}

impl Setting {
    /// Parses `MODE[:per=P|:mw][:agg=A][:byz=K][:buf=K][:avg=A][:q8][:sync|:async][:relay=H][:non-iid][:tree][:split][:scaffold]`,
    /// e.g. `fedavg:per=0.3:q8`, `fedavg:mw:sync:relay=0` or `local:tree`.
    pub fn parse(s: &str) -> Result<Setting, String> {
        let mut parts = s.split(':');
        let mode: FlMode = parts.next().unwrap_or_default().parse()?;
        let mut out = Setting {
            mode,
            per: 0.0,
            aggregator: Aggregator::Mean,
            byzantine: 0,
            quant: 0,
            multiwall: false,
            schedule: None,
            relay: None,
            sensor: None,
            buffer: None,
            average: None,
            tree: false,
            split: false,
            scaffold: false,
        };
        for p in parts {
            match p.split_once('=') {
                Some(("per", v)) => {
                    out.per = v
                        .parse()
                        .ok()
                        .filter(|x: &f64| (0.0..=1.0).contains(x))
                        .ok_or(format!("`{s}`: per must be within [0, 1]"))?
                }
                Some(("agg", v)) => out.aggregator = v.parse()?,
                Some(("byz", v)) => {
                    out.byzantine = v
                        .parse()
                        .map_err(|_| format!("`{s}`: byz `{v}` is not a count"))?
                }
                Some(("buf", v)) => out.buffer = Some(count_up_to(s, "buf", v, 1024)?),
                Some(("avg", v)) => out.average = Some(v.parse()?),
                Some(("relay", v)) => out.relay = Some(count_up_to(s, "relay", v, 16)?),
                None if p == "q8" => out.quant = 8,
                None if p == "mw" => out.multiwall = true,
                None if p == "sync" || p == "async" => out.schedule = Some(p.parse()?),
                None if p == "iid" || p == "non-iid" => out.sensor = Some(p.parse()?),
                None if p == "tree" => out.tree = true,
                None if p == "split" => out.split = true,
                None if p == "scaffold" => out.scaffold = true,
                _ => {
                    return Err(format!(
                        "`{s}`: unknown part `{p}`; expected per=P, mw, agg=A, byz=K, buf=K, avg=latest|buffer, q8, sync, async, relay=H, iid, non-iid, tree, split or scaffold"
                    ))
                }
            }
        }
        if out.scaffold && out.mode != FlMode::Fedavg {
            return Err(format!(
                "`{s}`: scaffold corrects federated averaging; it goes with fedavg"
            ));
        }
        if out.tree && matches!(out.mode, FlMode::Fedavg | FlMode::Gossip | FlMode::Vertical) {
            return Err(format!(
                "`{s}`: a tree cannot be averaged; tree goes with off, local or central"
            ));
        }
        Ok(out)
    }

    /// The medium it runs over, as figure names spell it: `multiwall` or `per<P>`.
    pub(super) fn medium(&self) -> String {
        if self.multiwall {
            "multiwall".into()
        } else {
            format!("per{}", self.per)
        }
    }

    /// Its name in tables and legends.
    pub fn name(&self) -> String {
        let mut n = format!("{} per={}", self.mode.name(), self.per);
        if self.aggregator != Aggregator::Mean {
            n += &format!(" {:?}", self.aggregator).to_lowercase();
        }
        if self.byzantine > 0 {
            n += &format!(" byz={}", self.byzantine);
        }
        if self.quant == 8 {
            n += " q8";
        }
        if self.multiwall {
            n = n.replace(" per=0", " multiwall");
        }
        if let Some(sc) = self.schedule {
            n += &format!(" {}", sc.name());
        }
        if let Some(h) = self.relay {
            n += &format!(" relay={h}");
        }
        if let Some(k) = self.buffer {
            n += &format!(" buf={k}");
        }
        if let Some(a) = self.average {
            n += &format!(" avg={}", a.name());
        }
        if let Some(m) = self.sensor {
            n += &format!(" {}", m.name());
        }
        if self.tree {
            n += " tree";
        }
        if self.split {
            n += " split";
        }
        if self.scaffold {
            n += " scaffold";
        }
        n
    }

    /// `base` with this setting's learning and medium.
    pub(super) fn apply(&self, base: &Scenario) -> Scenario {
        let mut s = base.clone();
        s.fl.mode = self.mode;
        s.fl.aggregator = self.aggregator;
        s.fl.byzantine = self.byzantine;
        s.fl.quant = self.quant;
        if self.multiwall {
            s.medium.kind = MediumKind::Multiwall;
        } else if self.per > 0.0 {
            s.medium.kind = MediumKind::Fixed;
            s.medium.per = self.per;
        } else {
            s.medium.kind = MediumKind::Ideal;
        }
        if let Some(sc) = self.schedule {
            s.fl.schedule = sc;
        }
        if let Some(h) = self.relay {
            s.fl.relay_hops = h;
        }
        if let Some(k) = self.buffer {
            s.fl.buffer = k;
        }
        if self.scaffold {
            s.fl.correction = Correction::Scaffold;
        }
        if let Some(a) = self.average {
            s.fl.average = a;
        }
        if let Some(m) = self.sensor {
            s.fl.sensor = m;
        }
        if self.tree {
            s.fl.model = ModelKind::Tree;
        }
        if self.split {
            s.fl.suites = robowire_proto::scenario::Suites::Split;
        }
        s
    }
}

/// The value `v` of part `name` of setting `s`: a count within 0..=`max`.
fn count_up_to(s: &str, name: &str, v: &str, max: u32) -> Result<u32, String> {
    v.parse()
        .ok()
        .filter(|k| *k <= max)
        .ok_or(format!("`{s}`: {name} must be within 0..={max}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_parse_and_bad_ones_say_why() {
        let s = Setting::parse("fedavg:per=0.3:agg=median:byz=2:q8").unwrap();
        assert_eq!(
            (s.mode, s.per, s.aggregator, s.byzantine, s.quant),
            (FlMode::Fedavg, 0.3, Aggregator::Median, 2, 8)
        );
        assert!(Setting::parse("fedavg:per=2")
            .unwrap_err()
            .contains("[0, 1]"));
        assert!(Setting::parse("fedavg:x")
            .unwrap_err()
            .contains("unknown part"));
        assert!(Setting::parse("gossips")
            .unwrap_err()
            .contains("unknown learning mode"));
        let s = Setting::parse("fedavg:mw:sync:relay=0:non-iid").unwrap();
        assert_eq!(
            (s.multiwall, s.schedule, s.relay, s.sensor),
            (
                true,
                Some(Schedule::Sync),
                Some(0),
                Some(SensorModel::NonIid)
            )
        );
        assert_eq!(s.name(), "fedavg multiwall sync relay=0 non-iid");
        assert!(Setting::parse("fedavg:relay=17")
            .unwrap_err()
            .contains("0..=16"));
        let s = Setting::parse("central:mw:tree").unwrap();
        assert_eq!(s.name(), "central multiwall tree");
        assert_eq!(s.apply(&Scenario::default()).fl.model, ModelKind::Tree);
        assert!(Setting::parse("fedavg:tree")
            .unwrap_err()
            .contains("cannot be averaged"));
        let s = Setting::parse("fedavg:mw:avg=buffer").unwrap();
        assert_eq!(s.name(), "fedavg multiwall avg=buffer");
        assert_eq!(s.apply(&Scenario::default()).fl.average, Average::Buffer);
        assert!(Setting::parse("fedavg:avg=all")
            .unwrap_err()
            .contains("expected latest or buffer"));
        let s = Setting::parse("fedavg:mw:split").unwrap();
        assert_eq!(s.name(), "fedavg multiwall split");
        assert!(s.apply(&Scenario::default()).fl.split());
        let v = Setting::parse("vertical:mw")
            .unwrap()
            .apply(&Scenario::default());
        assert_eq!((v.fl.mode, v.fl.split()), (FlMode::Vertical, true));
    }
}
