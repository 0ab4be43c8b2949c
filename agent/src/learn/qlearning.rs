//! Tabular Q-learning over the agent's belief state (the book's Eq. 8.15–8.22).
//!
//! The belief state `b` is the agent's cell in its private reference; the actions `A(b)` are
//! the moves into known free neighbours plus stay (Eq. 8.16). Pairs never seen have the value
//! `Q0` (optimistic, so untried moves get tried).

use rand::Rng;
use robowire_proto::geom::{Action, Pos};
use std::collections::HashMap;

/// The parameters of Q-learning: the scenario's `[learning]` table (ε, α, γ, R+, R−, Q0),
/// whose defaults are those of the book's Fig. 8.11.
pub use robowire_proto::scenario::LearningConfig as QParams;

/// The reward of Eq. 8.17 for a cell the agent's reward map says is dirty or not: R+ =
/// Rgood − E1, or R− = −E1. The map's readings are wrong with probability `pe` (Eq. 8.18–8.19);
/// the reward follows the map, not the truth, exactly as the book's agent sees it.
pub fn reward(p: &QParams, believed_dirty: bool) -> f64 {
    if believed_dirty {
        p.r_plus
    } else {
        p.r_minus
    }
}

/// The Q-table.
#[derive(Clone, Debug, Default)]
pub struct QTable {
    q: HashMap<(Pos, Action), f64>,
    q0: f64,
}

impl QTable {
    /// An empty table whose unseen pairs are worth `q0`.
    pub fn new(q0: f64) -> QTable {
        QTable {
            q: HashMap::new(),
            q0,
        }
    }

    /// Every learned pair, ordered by cell and action.
    pub fn entries(&self) -> Vec<(Pos, Action, f64)> {
        let mut v: Vec<_> = self.q.iter().map(|((p, a), q)| (*p, *a, *q)).collect();
        v.sort_by_key(|x| (x.0, x.1));
        v
    }

    /// Takes learned pairs back (a checkpoint's), over what it holds.
    pub fn set_entries(&mut self, entries: &[(Pos, Action, f64)]) {
        self.q
            .extend(entries.iter().map(|(p, a, q)| ((*p, *a), *q)));
    }

    /// `Q(b, a)`.
    pub fn get(&self, b: Pos, a: Action) -> f64 {
        self.q.get(&(b, a)).copied().unwrap_or(self.q0)
    }

    /// `max_a' Q(b', a')` over `actions` (the action set of `b'`); `q0` when it is empty.
    pub fn max(&self, b: Pos, actions: &[Action]) -> f64 {
        actions
            .iter()
            .map(|a| self.get(b, *a))
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
            .unwrap_or(self.q0)
    }

    /// The update of Eq. 8.20/8.22 in its standard form:
    /// `Q(b,a) ← Q(b,a) + α [R + γ max_a' Q(b',a') − Q(b,a)]`.
    ///
    /// The book prints "arg max" where the maximum *value* is meant, and drops γ; we implement
    /// the standard Q-learning update (Watkins), which is what the text describes. Returns the
    /// change of `Q(b, a)`.
    pub fn update(
        &mut self,
        b: Pos,
        a: Action,
        reward: f64,
        b2: Pos,
        actions2: &[Action],
        p: &QParams,
    ) -> f64 {
        let (alpha, gamma) = (p.alpha, p.gamma);
        let old = self.get(b, a);
        let target = reward + gamma * self.max(b2, actions2);
        let new = old + alpha * (target - old);
        self.q.insert((b, a), new);
        new - old
    }

    /// The greedy action `a* = arg max_a Q(b, a)` over `actions`, ties broken at random.
    pub fn greedy(&self, b: Pos, actions: &[Action], rng: &mut impl Rng) -> Action {
        let best = self.max(b, actions);
        let ties: Vec<Action> = actions
            .iter()
            .copied()
            .filter(|a| self.get(b, *a) == best)
            .collect();
        ties[rng.gen_range(0..ties.len())]
    }

    /// ε-greedy selection of Eq. 8.21: `a*` with probability 1 − ε, each other action of
    /// `actions` with probability ε / (|A| − 1). With a single action, that action.
    pub fn select(&self, b: Pos, actions: &[Action], epsilon: f64, rng: &mut impl Rng) -> Action {
        assert!(!actions.is_empty(), "the action set always holds stay");
        let best = self.greedy(b, actions, rng);
        if actions.len() == 1 || !rng.gen_bool(epsilon.clamp(0.0, 1.0)) {
            return best;
        }
        let others: Vec<Action> = actions.iter().copied().filter(|a| *a != best).collect();
        others[rng.gen_range(0..others.len())]
    }

    /// Pairs in the table.
    pub fn len(&self) -> usize {
        self.q.len()
    }

    /// True before the first update.
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const B: Pos = Pos::new(0, 0);
    const B2: Pos = Pos::new(1, 0);

    #[test]
    fn one_q_update_worked_by_hand() {
        // Fig. 8.11 defaults: α = 0.1, γ = 0.9, Q0 = 1. Q(b', ·) = {stay: 2.0, left: Q0 = 1}.
        // Q(b, right) ← 1 + 0.1 · (R+ + 0.9 · 2.0 − 1) = 1 + 0.1 · (1 + 1.8 − 1) = 1.18
        let p = QParams::default();
        let mut sut = QTable::new(p.q0);
        sut.q.insert((B2, Action::Stay), 2.0);
        let delta = sut.update(
            B,
            Action::Right,
            reward(&p, true),
            B2,
            &[Action::Stay, Action::Left],
            &p,
        );
        assert!((sut.get(B, Action::Right) - 1.18).abs() < 1e-12);
        assert!((delta - 0.18).abs() < 1e-12);
        // Entering a clean cell: Q ← 1.18 + 0.1 · (−0.5 + 0.9 · 2.0 − 1.18) = 1.18 + 0.012 = 1.192
        sut.update(
            B,
            Action::Right,
            reward(&p, false),
            B2,
            &[Action::Stay, Action::Left],
            &p,
        );
        assert!((sut.get(B, Action::Right) - 1.192).abs() < 1e-12);
    }

    #[test]
    fn epsilon_greedy_follows_eq_8_21() {
        // |A| = 4, ε = 0.2: a* with 0.8, each other action with 0.2 / 3 = 0.0667.
        // Over 60 000 draws the standard deviation of a share is at most 0.0021, so a band of
        // ±0.01 (≈ 5σ) passes a right rule by certainty and fails e.g. ε / |A| = 0.05.
        let mut sut = QTable::new(0.0);
        sut.q.insert((B, Action::Left), 1.0);
        let actions = [Action::Stay, Action::Forward, Action::Left, Action::Right];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 60_000;
        let mut counts = HashMap::new();
        for _ in 0..n {
            *counts
                .entry(sut.select(B, &actions, 0.2, &mut rng))
                .or_insert(0usize) += 1;
        }
        let share = |a| counts.get(&a).copied().unwrap_or(0) as f64 / n as f64;
        assert!(
            (share(Action::Left) - 0.8).abs() < 0.01,
            "{}",
            share(Action::Left)
        );
        for a in [Action::Stay, Action::Forward, Action::Right] {
            assert!((share(a) - 0.2 / 3.0).abs() < 0.01, "{a:?}: {}", share(a));
        }
    }

    #[test]
    fn greedy_breaks_ties_at_random_and_unseen_pairs_are_worth_q0() {
        let sut = QTable::new(1.0);
        assert_eq!(sut.get(B, Action::Back), 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let picks: std::collections::HashSet<_> = (0..50)
            .map(|_| sut.greedy(B, &[Action::Left, Action::Right], &mut rng))
            .collect();
        assert_eq!(picks.len(), 2);
    }
}
