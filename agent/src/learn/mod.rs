//! The robot's learning: the rules of the book's Sec. 8.3 (tabular Q-learning, the block-size
//! learner of conditional exhaustive planning) and its side of the dirt-sensing mission of
//! Sec. 9.4 ([`sensor`]; the model itself is `robowire_learn::softmax`).

pub mod blocksize;
pub mod gossip;
pub mod qlearning;
pub mod relay;
pub mod scaffold;
pub mod sensor;
pub mod vfl;
