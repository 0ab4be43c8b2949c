//! What the medium hands an agent: the frames that reached it.

use crate::codec::{self, DecodeError};
use crate::frame::RadioFrame;
use crate::ids::{AgentId, Tick};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One frame that reached its receiver: a handle on its airing, which every receiver of
/// one airing shares (one reference count per delivery, the bytes and their decoding held
/// once). On the wire it is the sender and the byte sequence, as a `Vec<u8>` would be.
#[derive(Clone, Debug)]
pub struct Delivered(Arc<Airing>);

/// One airing of a frame, as its receivers share it. Aligned to a cache line of its own, so
/// that the reference counts before it (which receivers on other cores change as they drop
/// their handles) do not share a line with what the receivers read.
#[derive(Debug)]
#[repr(align(64))]
struct Airing {
    /// The agent that sent it.
    from: AgentId,
    /// The encoded [`crate::frame::RadioFrame`].
    bytes: Box<[u8]>,
    /// What `bytes` decode to, when whoever aired them decoded them already (the broker of
    /// the in-process engine): every receiver reads it instead of decoding the same bytes
    /// again. Never on the wire: a receiver over iceoryx2 decodes the bytes itself.
    decoded: Option<RadioFrame>,
}

/// [`Delivered`] as it goes on the wire.
#[derive(Serialize)]
struct WireRef<'a> {
    from: AgentId,
    bytes: &'a [u8],
}

/// [`Delivered`] as it comes off the wire.
#[derive(Deserialize)]
struct WireOwned {
    from: AgentId,
    bytes: Vec<u8>,
}

impl Serialize for Delivered {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        WireRef {
            from: self.0.from,
            bytes: &self.0.bytes,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for Delivered {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Delivered, D::Error> {
        let w = WireOwned::deserialize(d)?;
        Ok(Delivered::new(w.from, w.bytes))
    }
}

impl PartialEq for Delivered {
    /// The frame as sent: the decoding only saves work.
    fn eq(&self, other: &Delivered) -> bool {
        self.0.from == other.0.from && self.0.bytes == other.0.bytes
    }
}

impl Eq for Delivered {}

impl Delivered {
    /// `bytes` from `from`, to be decoded by the receiver.
    pub fn new(from: AgentId, bytes: impl Into<Box<[u8]>>) -> Delivered {
        Delivered(Arc::new(Airing {
            from,
            bytes: bytes.into(),
            decoded: None,
        }))
    }

    /// `bytes` from `from` with `decoded`, which must be what [`codec::decode_frame`] makes
    /// of them (the broker decoded them as it aired them).
    pub fn decoded(from: AgentId, bytes: impl Into<Box<[u8]>>, decoded: RadioFrame) -> Delivered {
        let bytes = bytes.into();
        debug_assert_eq!(codec::decode_frame(&bytes).as_ref(), Ok(&decoded));
        Delivered(Arc::new(Airing {
            from,
            bytes,
            decoded: Some(decoded),
        }))
    }

    /// The agent that sent it.
    pub fn from(&self) -> AgentId {
        self.0.from
    }

    /// The encoded frame.
    pub fn bytes(&self) -> &[u8] {
        &self.0.bytes
    }

    /// The frame the bytes hold: [`codec::decode_frame`]'s answer, without decoding again
    /// what the broker decoded.
    pub fn frame(&self) -> Result<RadioFrame, DecodeError> {
        self.frame_ref().map(std::borrow::Cow::into_owned)
    }

    /// [`Delivered::frame`], borrowed from the broker's decoding when there is one (nothing
    /// copied), else decoded now.
    pub fn frame_ref(&self) -> Result<std::borrow::Cow<'_, RadioFrame>, DecodeError> {
        match &self.0.decoded {
            Some(f) => Ok(std::borrow::Cow::Borrowed(f)),
            None => codec::decode_frame(&self.0.bytes).map(std::borrow::Cow::Owned),
        }
    }
}

/// `Inbox(t)`: the frames an agent receives at the start of tick `t` (possibly none).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Inbox {
    /// The tick at which these frames are read.
    pub tick: Tick,
    /// The frames, in a deterministic order (by sender, then sequence).
    pub frames: Vec<Delivered>,
}

#[cfg(test)]
mod tests {
    use super::*;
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
        assert!(back.frames[0].0.decoded.is_none());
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
    }
}
