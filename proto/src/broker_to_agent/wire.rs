//! [`Delivered`] and [`Inbox`] on the wire: a delivery is its sender and its bytes as one
//! byte string (bincode lays a byte string out as a `Vec<u8>`: its length, then the bytes),
//! written and read in one copy, not byte by byte. An inbox read off the wire keeps all its
//! frames' bytes in one block.

use super::{handles, Airing, Block, Delivered, Inbox, Items};
use crate::ids::{AgentId, Tick};
use serde::de::{DeserializeSeed, Error, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// [`Delivered`] as it goes on the wire.
#[derive(Serialize)]
#[serde(rename = "Delivered")]
struct WireRef<'a> {
    from: AgentId,
    bytes: ByteRun<'a>,
}

/// Bytes that serialise as a byte string.
struct ByteRun<'a>(&'a [u8]);

impl Serialize for ByteRun<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(self.0)
    }
}

impl Serialize for Delivered {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        WireRef {
            from: self.from(),
            bytes: ByteRun(self.bytes()),
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for Delivered {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Delivered, D::Error> {
        let mut bytes = Vec::new();
        let from = OneSeed(&mut bytes).deserialize(d)?;
        Ok(Delivered::new(from, bytes))
    }
}

impl<'de> Deserialize<'de> for Inbox {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Inbox, D::Error> {
        #[derive(Deserialize)]
        #[serde(rename = "Inbox")]
        struct Wire {
            tick: Tick,
            frames: Frames,
        }
        let w = Wire::deserialize(d)?;
        Ok(Inbox {
            tick: w.tick,
            frames: w.frames.0,
        })
    }
}

/// An inbox's frames, read into one block.
struct Frames(Vec<Delivered>);

impl<'de> Deserialize<'de> for Frames {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Frames, D::Error> {
        d.deserialize_seq(FramesVisitor)
    }
}

struct FramesVisitor;

impl<'de> Visitor<'de> for FramesVisitor {
    type Value = Frames;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a sequence of deliveries")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Frames, A::Error> {
        // A length read off the wire is a claim: room for at most a few thousand up front.
        let mut items = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(4096));
        let mut bytes = Vec::new();
        loop {
            let start = bytes.len();
            let Some(from) = seq.next_element_seed(OneSeed(&mut bytes))? else {
                break;
            };
            let end = u32::try_from(bytes.len()).map_err(|_| A::Error::custom("inbox too long"))?;
            items.push(Airing {
                from,
                start: start as u32,
                end,
                decoded: None,
            });
        }
        let n = items.len();
        if n == 0 {
            return Ok(Frames(Vec::new()));
        }
        let block = Block::new(bytes.into_boxed_slice(), Items::Many(items.into()));
        Ok(Frames(handles(block, n)))
    }
}

/// Reads one delivery, appending its bytes to the buffer; its sender.
struct OneSeed<'b>(&'b mut Vec<u8>);

const FIELDS: &[&str] = &["from", "bytes"];

impl<'de> DeserializeSeed<'de> for OneSeed<'_> {
    type Value = AgentId;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<AgentId, D::Error> {
        d.deserialize_struct("Delivered", FIELDS, self)
    }
}

impl<'de> Visitor<'de> for OneSeed<'_> {
    type Value = AgentId;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a delivery: a sender and bytes")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<AgentId, A::Error> {
        let from = seq
            .next_element()?
            .ok_or_else(|| A::Error::invalid_length(0, &self))?;
        seq.next_element_seed(Append(self.0))?
            .ok_or_else(|| A::Error::invalid_length(1, &"a delivery: a sender and bytes"))?;
        Ok(from)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<AgentId, A::Error> {
        let (mut from, mut bytes) = (None, false);
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "from" if from.is_none() => from = Some(map.next_value()?),
                "bytes" if !bytes => {
                    map.next_value_seed(Append(&mut *self.0))?;
                    bytes = true;
                }
                "from" => return Err(A::Error::duplicate_field("from")),
                "bytes" => return Err(A::Error::duplicate_field("bytes")),
                other => return Err(A::Error::unknown_field(other, FIELDS)),
            }
        }
        if !bytes {
            return Err(A::Error::missing_field("bytes"));
        }
        from.ok_or_else(|| A::Error::missing_field("from"))
    }
}

/// Appends a byte string (or, from a format without them such as JSON, a sequence of
/// numbers) to the buffer.
struct Append<'b>(&'b mut Vec<u8>);

impl<'de> DeserializeSeed<'de> for Append<'_> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        // `deserialize_bytes`: bincode reading a slice lends the bytes, copied once here
        // (`deserialize_byte_buf` would zero a buffer and copy into it first).
        d.deserialize_bytes(self)
    }
}

impl<'de> Visitor<'de> for Append<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a byte string")
    }

    fn visit_bytes<E: Error>(self, v: &[u8]) -> Result<(), E> {
        self.0.extend_from_slice(v);
        Ok(())
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while let Some(b) = seq.next_element::<u8>()? {
            self.0.push(b);
        }
        Ok(())
    }
}
