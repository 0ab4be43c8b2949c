//! A broker that comes back without its state: its first tick is not the run's, and it took
//! up no checkpoint.

use super::Broker;
use robowire_proto::ids::Tick;

impl Broker {
    /// Its first tick: one after the run's first, without a checkpoint taken up, means the
    /// process came back with no state, and the fusion center starts afresh
    /// ([`crate::fusion::Fusion::start_afresh`]).
    pub(super) fn begin(&mut self, t: Tick) {
        if std::mem::replace(&mut self.begun, true) || t <= Tick::FIRST {
            return;
        }
        if let Some((f, _)) = &mut self.fusion {
            f.start_afresh(t.0);
        }
    }

    /// Takes note that its state came from a checkpoint (not a fresh start).
    pub(crate) fn mark_begun(&mut self) {
        self.begun = true;
    }
}
