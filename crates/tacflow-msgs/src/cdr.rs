//! The serialized form of a ROS 2 message: a 4-byte encapsulation header (the representation
//! id, CDR little- or big-endian, and two option bytes), then the message in OMG CDR. This is
//! what travels in a DDS sample of a ROS 2 topic and what an MCAP recording of `cdr` channels
//! stores per message.

use serde::{de::DeserializeOwned, Serialize};

/// The encapsulation header of little-endian CDR (the representation id 0x0001).
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// The encapsulation header of big-endian CDR (the representation id 0x0000).
pub const CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Why a payload could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum MsgError {
    /// Fewer than the 4 bytes of the encapsulation header.
    #[error("a {len}-byte payload is shorter than its 4-byte CDR header")]
    Short {
        /// The payload's length, bytes.
        len: usize,
    },
    /// An encapsulation other than plain CDR (XCDR2, parameter lists).
    #[error("representation {id:#06x} is not plain CDR (0x0000 or 0x0001)")]
    Representation {
        /// The representation id.
        id: u16,
    },
    /// The CDR body does not hold the message (truncated, a wrong type, a bad string).
    #[error("the CDR body does not hold a {type_name}")]
    Body {
        /// The message type expected.
        type_name: &'static str,
        /// What the decoder said.
        #[source]
        source: cdr_encoding::Error,
    },
    /// Bytes left after the message, beyond CDR's final alignment padding.
    #[error("{extra} bytes follow the {type_name} in its payload")]
    Trailing {
        /// The message type.
        type_name: &'static str,
        /// Bytes left, beyond padding.
        extra: usize,
    },
    /// The message could not be written (a sequence longer than CDR's 32-bit length).
    #[error("encoding a {type_name}")]
    Encode {
        /// The message type.
        type_name: &'static str,
        /// What the encoder said.
        #[source]
        source: cdr_encoding::Error,
    },
}

/// Largest alignment CDR pads to (8-byte primitives): a payload may end with up to this many
/// bytes less one of padding, which ROS 2's own writers add.
const MAX_ALIGN: usize = 8;

/// `message` as a ROS 2 payload: the little-endian CDR header, then the CDR body.
pub fn encode<M: Serialize + crate::Message>(message: &M) -> Result<Vec<u8>, MsgError> {
    let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message).map_err(|source| {
        MsgError::Encode {
            type_name: M::NAME,
            source,
        }
    })?;
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes a ROS 2 payload of `M` (CDR of either byte order). A truncated body, a wrong
/// representation or bytes beyond the message's padding are errors, never a partial message.
pub fn decode<M: DeserializeOwned + crate::Message>(payload: &[u8]) -> Result<M, MsgError> {
    if payload.len() < 4 {
        return Err(MsgError::Short { len: payload.len() });
    }
    let id = u16::from_be_bytes([payload[0], payload[1]]);
    let body = &payload[4..];
    let (message, used) = match id {
        0x0001 => cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body),
        0x0000 => cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body),
        id => return Err(MsgError::Representation { id }),
    }
    .map_err(|source| MsgError::Body {
        type_name: M::NAME,
        source,
    })?;
    let extra = body.len().saturating_sub(used);
    if extra >= MAX_ALIGN {
        return Err(MsgError::Trailing {
            type_name: M::NAME,
            extra,
        });
    }
    Ok(message)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor_msgs::CompressedImage;
    use crate::std_msgs::{Header, Time};

    fn image() -> CompressedImage {
        CompressedImage {
            header: Header {
                stamp: Time {
                    sec: 3,
                    nanosec: 500,
                },
                frame_id: "cam0".into(),
            },
            format: "jpeg".into(),
            data: vec![1, 2, 3],
        }
    }

    #[test]
    fn the_body_is_plain_cdr_field_by_field() {
        let b = encode(&image()).unwrap();
        let mut want = CDR_LE.to_vec();
        want.extend(3i32.to_le_bytes()); // stamp.sec
        want.extend(500u32.to_le_bytes()); // stamp.nanosec
        want.extend(5u32.to_le_bytes()); // frame_id: length with the NUL
        want.extend(b"cam0\0");
        want.extend([0, 0, 0]); // padding to 4
        want.extend(5u32.to_le_bytes());
        want.extend(b"jpeg\0");
        want.extend([0, 0, 0]);
        want.extend(3u32.to_le_bytes()); // data: length, bytes
        want.extend([1, 2, 3]);
        assert_eq!(b, want);
    }

    #[test]
    fn big_endian_payloads_decode_too() {
        let body = cdr_encoding::to_vec::<CompressedImage, byteorder::BigEndian>(&image()).unwrap();
        let mut b = CDR_BE.to_vec();
        b.extend(body);
        assert_eq!(decode::<CompressedImage>(&b).unwrap(), image());
    }

    #[test]
    fn damaged_payloads_are_errors() {
        let b = encode(&image()).unwrap();
        assert!(matches!(
            decode::<CompressedImage>(&b[..3]),
            Err(MsgError::Short { len: 3 })
        ));
        for cut in 4..b.len() {
            assert!(
                decode::<CompressedImage>(&b[..cut]).is_err(),
                "cut at {cut} decoded"
            );
        }
        let mut xcdr2 = b.clone();
        xcdr2[1] = 0x07;
        assert!(matches!(
            decode::<CompressedImage>(&xcdr2),
            Err(MsgError::Representation { id: 7 })
        ));
        let mut long = b.clone();
        long.extend([0u8; 16]);
        assert!(matches!(
            decode::<CompressedImage>(&long),
            Err(MsgError::Trailing { .. })
        ));
        // A data length claiming 4 GB in a short payload: an error, no allocation of it.
        let mut huge = b.clone();
        let at = huge.len() - 7;
        huge[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode::<CompressedImage>(&huge).is_err());
    }
}
