//! What the medium hands an agent: the frames that reached it.

use crate::codec::{self, DecodeError};
use crate::frame::RadioFrame;
use crate::ids::{AgentId, Tick};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One frame that reached its receiver.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Delivered {
    /// The agent that sent it.
    pub from: AgentId,
    /// The encoded [`crate::frame::RadioFrame`], shared by every receiver of one airing (on
    /// the wire as a byte sequence, as a `Vec<u8>` would be).
    pub bytes: Arc<[u8]>,
    /// What `bytes` decode to, when whoever aired them decoded them already (the broker of
    /// the in-process engine): every receiver reads it instead of decoding the same bytes
    /// again. Never on the wire: a receiver over iceoryx2 decodes the bytes itself.
    #[serde(skip)]
    decoded: Option<Arc<RadioFrame>>,
}

impl PartialEq for Delivered {
    /// The frame as sent: `decoded` only saves work.
    fn eq(&self, other: &Delivered) -> bool {
        self.from == other.from && self.bytes == other.bytes
    }
}

impl Eq for Delivered {}

impl Delivered {
    /// `bytes` from `from`, to be decoded by the receiver.
    pub fn new(from: AgentId, bytes: Arc<[u8]>) -> Delivered {
        Delivered {
            from,
            bytes,
            decoded: None,
        }
    }

    /// `bytes` from `from` with `decoded`, which must be what [`codec::decode_frame`] makes
    /// of them (the broker decoded them as it aired them).
    pub fn decoded(from: AgentId, bytes: Arc<[u8]>, decoded: Arc<RadioFrame>) -> Delivered {
        debug_assert_eq!(codec::decode_frame(&bytes).as_ref(), Ok(&*decoded));
        Delivered {
            from,
            bytes,
            decoded: Some(decoded),
        }
    }

    /// The frame the bytes hold: [`codec::decode_frame`]'s answer, without decoding again
    /// what the broker decoded.
    pub fn frame(&self) -> Result<RadioFrame, DecodeError> {
        self.frame_ref().map(std::borrow::Cow::into_owned)
    }

    /// [`Delivered::frame`], borrowed from the broker's decoding when there is one (nothing
    /// copied), else decoded now.
    pub fn frame_ref(&self) -> Result<std::borrow::Cow<'_, RadioFrame>, DecodeError> {
        match &self.decoded {
            Some(f) => Ok(std::borrow::Cow::Borrowed(f)),
            None => codec::decode_frame(&self.bytes).map(std::borrow::Cow::Owned),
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
    /// compares equal, and travels as the same bytes (the decoded frame stays behind).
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
        let bytes: Arc<[u8]> = codec::encode_frame(&frame).into();
        let plain = Delivered::new(AgentId(2), bytes.clone());
        let decoded = Delivered::decoded(AgentId(2), bytes, Arc::new(frame.clone()));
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
        assert!(back.frames[0].decoded.is_none());
    }
}
