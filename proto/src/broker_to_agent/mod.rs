//! What the medium hands an agent: the frames that reached it.

use crate::codec::{self, DecodeError};
use crate::frame::RadioFrame;
use crate::ids::{AgentId, Tick};
use serde::Serialize;
use std::sync::Arc;

mod wire;

/// One frame that reached its receiver: a handle on its airing, which every receiver of
/// one airing shares (one reference count per delivery, the bytes and their decoding held
/// once). On the wire it is the sender and the byte sequence, as a `Vec<u8>` would be.
///
/// A handle points at one item of a block of airings: a block of one airing where the
/// broker airs a frame, a block of the whole inbox where an agent process reads its inbox
/// off the wire (one allocation for all its frames, not two per frame).
#[derive(Clone)]
pub struct Delivered {
    block: Arc<Block>,
    at: u32,
}

/// Airings held together. What the receivers read starts a cache line after the reference
/// counts before it (which receivers on other cores change as they drop their handles), and
/// ends a cache line before whatever the allocator puts next: padding, not a 64-byte
/// alignment, which would take the allocator's slow aligned path.
#[repr(C)]
struct Block {
    /// Keeps the fields below off the reference counts' cache line.
    _head: [u8; 48],
    /// Every airing's encoded [`RadioFrame`], one after another.
    bytes: Box<[u8]>,
    /// The airings.
    items: Items,
    /// Keeps the next allocation's reference counts off the last line of these fields.
    _tail: [u8; 64],
}

/// A block's airings: one in place, or many.
enum Items {
    One(Airing),
    Many(Box<[Airing]>),
}

/// One airing of a frame.
struct Airing {
    /// The agent that sent it.
    from: AgentId,
    /// Where its bytes lie in the block's.
    start: u32,
    end: u32,
    /// What the bytes decode to, when whoever aired them decoded them already (the broker of
    /// the in-process engine): every receiver reads it instead of decoding the same bytes
    /// again. Never on the wire: a receiver over iceoryx2 decodes the bytes itself.
    decoded: Option<RadioFrame>,
}

impl Block {
    fn new(bytes: Box<[u8]>, items: Items) -> Arc<Block> {
        Arc::new(Block {
            _head: [0; 48],
            bytes,
            items,
            _tail: [0; 64],
        })
    }
}

/// Handles on every airing of `block` (whose items are `n` airings), in order.
fn handles(block: Arc<Block>, n: usize) -> Vec<Delivered> {
    (0..n as u32)
        .map(|at| Delivered {
            block: block.clone(),
            at,
        })
        .collect()
}

impl Delivered {
    /// `bytes` from `from`, to be decoded by the receiver.
    pub fn new(from: AgentId, bytes: impl Into<Box<[u8]>>) -> Delivered {
        Delivered::one(from, bytes.into(), None)
    }

    /// `bytes` from `from` with `decoded`, which must be what [`codec::decode_frame`] makes
    /// of them (the broker decoded them as it aired them).
    pub fn decoded(from: AgentId, bytes: impl Into<Box<[u8]>>, decoded: RadioFrame) -> Delivered {
        let bytes = bytes.into();
        debug_assert_eq!(codec::decode_frame(&bytes).as_ref(), Ok(&decoded));
        Delivered::one(from, bytes, Some(decoded))
    }

    fn one(from: AgentId, bytes: Box<[u8]>, decoded: Option<RadioFrame>) -> Delivered {
        let airing = Airing {
            from,
            start: 0,
            end: bytes.len() as u32,
            decoded,
        };
        Delivered {
            block: Block::new(bytes, Items::One(airing)),
            at: 0,
        }
    }

    fn airing(&self) -> &Airing {
        match &self.block.items {
            Items::One(a) => a,
            Items::Many(all) => &all[self.at as usize],
        }
    }

    /// The agent that sent it.
    pub fn from(&self) -> AgentId {
        self.airing().from
    }

    /// The encoded frame.
    pub fn bytes(&self) -> &[u8] {
        let a = self.airing();
        &self.block.bytes[a.start as usize..a.end as usize]
    }

    /// The frame the bytes hold: [`codec::decode_frame`]'s answer, without decoding again
    /// what the broker decoded.
    pub fn frame(&self) -> Result<RadioFrame, DecodeError> {
        self.frame_ref().map(std::borrow::Cow::into_owned)
    }

    /// [`Delivered::frame`], borrowed from the broker's decoding when there is one (nothing
    /// copied), else decoded now.
    pub fn frame_ref(&self) -> Result<std::borrow::Cow<'_, RadioFrame>, DecodeError> {
        match &self.airing().decoded {
            Some(f) => Ok(std::borrow::Cow::Borrowed(f)),
            None => codec::decode_frame(self.bytes()).map(std::borrow::Cow::Owned),
        }
    }
}

impl std::fmt::Debug for Delivered {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Delivered")
            .field("from", &self.from())
            .field("bytes", &self.bytes())
            .field("decoded", &self.airing().decoded.is_some())
            .finish()
    }
}

impl PartialEq for Delivered {
    /// The frame as sent: the decoding only saves work.
    fn eq(&self, other: &Delivered) -> bool {
        self.from() == other.from() && self.bytes() == other.bytes()
    }
}

impl Eq for Delivered {}

/// `Inbox(t)`: the frames an agent receives at the start of tick `t` (possibly none).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Inbox {
    /// The tick at which these frames are read.
    pub tick: Tick,
    /// The frames, in a deterministic order (by sender, then sequence).
    pub frames: Vec<Delivered>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What receivers read lies a whole cache line after the start of the `Arc`'s allocation
    /// (its two counts, 16 bytes, come first) and a whole line before its end.
    #[test]
    fn a_block_keeps_its_fields_off_the_neighbouring_cache_lines() {
        use std::mem::{offset_of, size_of};
        let counts = 2 * size_of::<usize>();
        assert!(counts + offset_of!(Block, bytes) >= 64);
        assert!(counts + offset_of!(Block, items) >= 64);
        let end = [
            offset_of!(Block, bytes) + size_of::<Box<[u8]>>(),
            offset_of!(Block, items) + size_of::<Items>(),
        ];
        assert!(size_of::<Block>() - end.iter().max().unwrap() >= 64);
        assert!(std::mem::align_of::<Block>() <= 16, "no aligned allocation");
    }

    use crate::frame::{Beacon, FrameBody, FrameHeader};
    use crate::geom::Pos;

    /// A frame the broker decoded reads the same at the receiver as one it decodes itself,
    /// compares equal, and travels as the same bytes (the decoded frame stays behind), laid out
    /// as a sender and a byte sequence.
    #[test]
    fn a_delivery_with_its_decoded_frame_is_the_same_delivery() {
        let frame = RadioFrame {
            header: FrameHeader {
                sender: AgentId(2),
                tick: Tick(7),
                seq: 3,
            },
            body: FrameBody::Beacon(Beacon {
                pos: Pos::new(1, -4),
                goal: Some(Pos::new(2, 2)),
                offsets: vec![(AgentId(5), Pos::new(9, 9))],
                proposals: Vec::new(),
            }),
        };
        let bytes = codec::encode_frame(&frame);
        let plain = Delivered::new(AgentId(2), bytes.clone());
        let decoded = Delivered::decoded(AgentId(2), bytes.clone(), frame.clone());
        assert_eq!(plain.frame(), Ok(frame.clone()));
        assert_eq!(decoded.frame(), Ok(frame));
        assert_eq!(plain, decoded);
        let inbox = |d: Delivered| Inbox {
            tick: Tick(8),
            frames: vec![d],
        };
        let mut wire = (Vec::new(), Vec::new());
        codec::encode_tagged(*b"TEST", &inbox(plain), &mut wire.0);
        codec::encode_tagged(*b"TEST", &inbox(decoded), &mut wire.1);
        assert_eq!(wire.0, wire.1);
        let back: Inbox = codec::decode_tagged(*b"TEST", &wire.1).unwrap();
        assert!(back.frames[0].airing().decoded.is_none());
        assert_eq!(back.frames[0].from(), AgentId(2));
        // The wire layout of a sender and a byte sequence, as before airings were shared.
        #[derive(Serialize)]
        struct Plain {
            from: AgentId,
            bytes: Vec<u8>,
        }
        #[derive(Serialize)]
        struct PlainInbox {
            tick: Tick,
            frames: Vec<Plain>,
        }
        let plain = PlainInbox {
            tick: Tick(8),
            frames: vec![Plain {
                from: AgentId(2),
                bytes,
            }],
        };
        let mut old = Vec::new();
        codec::encode_tagged(*b"TEST", &plain, &mut old);
        assert_eq!(old, wire.1);
        // A format without byte strings writes the bytes as numbers and reads them back.
        let json = serde_json::to_string(&back).unwrap();
        let again: Inbox = serde_json::from_str(&json).unwrap();
        assert_eq!(again, back);
        assert!(serde_json::from_str::<Inbox>(
            r#"{"tick":1,"frames":[{"from":2,"bytes":[1,300]}]}"#
        )
        .is_err());
        let twice = r#"{"tick":1,"frames":[{"from":2,"from":3,"bytes":[]}]}"#;
        let e = serde_json::from_str::<Inbox>(twice)
            .unwrap_err()
            .to_string();
        assert!(e.contains("duplicate field `from`"), "{e}");
    }

    /// An inbox read off the wire holds its frames in one block, each with its own sender and
    /// bytes (an empty one too), equal to what was sent; cut short anywhere, it is an error.
    #[test]
    fn an_inbox_off_the_wire_is_one_block_of_its_frames() {
        let sent = Inbox {
            tick: Tick(3),
            frames: vec![
                Delivered::new(AgentId(1), vec![1, 2, 3]),
                Delivered::new(AgentId(7), Vec::new()),
                Delivered::new(AgentId(300), vec![9; 200]),
            ],
        };
        let mut wire = Vec::new();
        codec::encode_tagged(*b"TEST", &sent, &mut wire);
        let back: Inbox = codec::decode_tagged(*b"TEST", &wire).unwrap();
        assert_eq!(back, sent);
        assert_eq!(back.frames[2].from(), AgentId(300));
        assert_eq!(back.frames[0].bytes(), &[1, 2, 3]);
        assert!(back.frames[1].bytes().is_empty());
        assert_eq!(back.frames[2].bytes(), &[9; 200][..]);
        assert!(back
            .frames
            .iter()
            .all(|d| Arc::ptr_eq(&d.block, &back.frames[0].block)));
        assert_eq!(Arc::strong_count(&back.frames[0].block), 3);
        for cut in 6..wire.len() {
            assert!(
                codec::decode_tagged::<Inbox>(*b"TEST", &wire[..cut]).is_err(),
                "{cut}"
            );
        }
        let json = serde_json::to_string(&back).unwrap();
        assert_eq!(serde_json::from_str::<Inbox>(&json).unwrap(), sent);
        let none: Inbox = codec::decode_tagged(*b"TEST", &{
            let mut w = Vec::new();
            codec::encode_tagged(*b"TEST", &Inbox::default(), &mut w);
            w
        })
        .unwrap();
        assert!(none.frames.is_empty());
    }
}
