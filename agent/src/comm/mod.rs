//! Collaboration over the radio (the book's Ch. 10): sharing map facts, aligning private
//! references, merging what peers know.

pub mod align;
pub mod evidence;
pub mod history;
pub mod maps;
pub mod matching;
pub mod predict;
pub mod repeats;
pub mod silence;
pub mod team;
