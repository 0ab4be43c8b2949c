//! Learning rules of the book's Sec. 8.3: tabular Q-learning and the block-size learner of
//! conditional exhaustive planning.

pub mod blocksize;
pub mod dirt;
pub mod qlearning;
pub mod softmax;
