//! The mutator: from a corpus input, a new one by a few random edits — bit flips, interesting
//! bytes and integers (bincode's length prefixes among them), insertions, deletions, copies,
//! splices with another input and, for text, dictionary words (scenario keys, extreme numbers,
//! map headers). Pure: a seeded generator in, bytes out.

use rand::Rng;

/// The longest input the mutator makes.
pub const MAX_INPUT: usize = 1 << 20;

/// Bytes that often break decoders: zero, one, the sign boundaries, all ones, and the bytes
/// that open bincode's wider varints (0xfb: u16, 0xfc: u32, 0xfd: u64, 0xfe: u128).
const BYTES: [u8; 10] = [0, 1, 0x7f, 0x80, 0xff, 0xfb, 0xfc, 0xfd, 0xfe, b'\n'];

/// Integers written over the input (little endian), at their width.
const INTS: [u64; 8] = [
    0,
    1,
    u8::MAX as u64,
    u16::MAX as u64,
    u32::MAX as u64,
    u64::MAX,
    1 << 31,
    1 << 63,
];

/// Words for text inputs (scenario TOML, map files, key files).
const WORDS: [&str; 40] = [
    "agents = ",
    "max_ticks = ",
    "[fl]\n",
    "[medium]\n",
    "[medium.multiwall]\n",
    "[learning]\n",
    "epochs = ",
    "batch = ",
    "round = ",
    "deadline = ",
    "latency = ",
    "queue = ",
    "starts = [[0, 0], [1, 1]]\n",
    "map = \"default\"\n",
    "policy = \"q-cep\"\n",
    "kind = \"disk\"\n",
    "0",
    "-1",
    "1e309",
    "nan",
    "inf",
    "-inf",
    "18446744073709551616",
    "4294967295",
    "\"\"",
    "[]",
    "=",
    "\n",
    ".",
    "@",
    "T",
    "type octile\n",
    "height ",
    "width ",
    "map\n",
    "height 100000000\nwidth 100000000\n",
    "height 0\nwidth 0\n",
    "\u{feff}",
    "é",
    "0123456789abcdef",
];

/// A new input from `base` (and `other`, for splices): one to four random edits.
pub fn mutate(rng: &mut impl Rng, base: &[u8], other: &[u8], text: bool) -> Vec<u8> {
    let mut v = base.to_vec();
    for _ in 0..rng.gen_range(1..=4) {
        edit(rng, &mut v, other, text);
    }
    v.truncate(MAX_INPUT);
    v
}

fn edit(rng: &mut impl Rng, v: &mut Vec<u8>, other: &[u8], text: bool) {
    if v.is_empty() {
        v.push(rng.gen());
        return;
    }
    let at = rng.gen_range(0..v.len());
    match rng.gen_range(0..if text { 10 } else { 9 }) {
        0 => v[at] ^= 1 << rng.gen_range(0..8),
        1 => v[at] = BYTES[rng.gen_range(0..BYTES.len())],
        2 => {
            let n = rng.gen_range(1..=8);
            let bytes: Vec<u8> = (0..n).map(|_| rng.gen()).collect();
            v.splice(at..at, bytes);
        }
        3 => {
            let n = rng.gen_range(1..=16.min(v.len() - at));
            v.drain(at..at + n);
        }
        4 => {
            let n = rng.gen_range(1..=32.min(v.len() - at));
            let chunk = v[at..at + n].to_vec();
            let to = rng.gen_range(0..=v.len());
            v.splice(to..to, chunk);
        }
        5 => {
            let width = [1, 2, 4, 8][rng.gen_range(0..4)];
            let bytes = INTS[rng.gen_range(0..INTS.len())].to_le_bytes();
            let end = (at + width).min(v.len());
            v[at..end].copy_from_slice(&bytes[..end - at]);
        }
        6 if !other.is_empty() => {
            let from = rng.gen_range(0..other.len());
            v.truncate(at);
            v.extend_from_slice(&other[from..]);
        }
        7 => v.truncate(at),
        8 => v[at] = rng.gen(),
        _ => {
            let w = WORDS[rng.gen_range(0..WORDS.len())].as_bytes();
            v.splice(at..at, w.iter().copied());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mutations_are_seeded_bounded_and_change_the_input() {
        let base = b"RWIR\x0b\x00hello world".to_vec();
        let run = |seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            (0..200)
                .map(|_| mutate(&mut rng, &base, b"other", true))
                .collect::<Vec<_>>()
        };
        let a = run(1);
        assert_eq!(a, run(1), "the same seed, the same inputs");
        assert_ne!(a, run(2));
        let changed = a.iter().filter(|m| **m != base).count();
        assert!(changed > 180, "{changed} of 200 differ from the base");
        assert!(a.iter().all(|m| m.len() <= MAX_INPUT));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        assert!(
            !mutate(&mut rng, &[], &[], false).is_empty(),
            "grows from nothing"
        );
    }
}
