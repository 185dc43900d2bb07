//! CDR (XCDR1, plain final types) encoding of wire structs, with the 4-byte
//! RTPS encapsulation header that ROS 2 puts in front of every serialized
//! message (in DDS samples, rosbag2 bags and MCAP files alike).
//!
//! The body is (de)serialized by `cdr-encoding`, the serde CDR implementation
//! the node's DDS stack uses too, so bytes written here are the bytes the node publishes.
//! Alignment is relative to the first byte after the encapsulation header.

use byteorder::{BigEndian, LittleEndian};
use serde::Serialize;

use super::schema::WireMessage;

/// Encapsulation identifier of plain CDR, big-endian.
pub const CDR_BE: [u8; 2] = [0x00, 0x00];
/// Encapsulation identifier of plain CDR, little-endian (what ROS 2 writes on x86/ARM).
pub const CDR_LE: [u8; 2] = [0x00, 0x01];
/// Bytes of the encapsulation header (identifier + options).
pub const ENCAPSULATION_LEN: usize = 4;
/// Bytes a writer may pad the body with so its length is a multiple of 4
/// (RTPS 9.4.2.12; the options' low bits count them).
const MAX_TRAILING_PADDING: usize = 3;

#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("CDR message of {len} bytes is shorter than its 4-byte encapsulation header")]
    MissingEncapsulation { len: usize },
    #[error("unsupported encapsulation {id:#06x} (only plain CDR 0x0000/0x0001 is supported)")]
    UnsupportedEncapsulation { id: u16 },
    #[error("CDR bytes do not decode as {type_name}: {source}")]
    Decode {
        type_name: &'static str,
        #[source]
        source: cdr_encoding::Error,
    },
    #[error("CDR bytes of {type_name} have {trailing} bytes left over after the message (expected at most {MAX_TRAILING_PADDING} of padding)")]
    TrailingBytes { type_name: &'static str, trailing: usize },
    #[error("cannot CDR-encode {type_name}: {source}")]
    Encode {
        type_name: &'static str,
        #[source]
        source: cdr_encoding::Error,
    },
}

/// Serializes `msg` as little-endian CDR with its encapsulation header.
pub fn encode<T: WireMessage>(msg: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = Vec::with_capacity(64);
    encode_into(msg, &mut out)?;
    Ok(out)
}

/// Appends the encapsulated CDR of `msg` to `out` (reuse `out` to avoid allocations).
pub fn encode_into<T: Serialize + WireMessage>(msg: &T, out: &mut Vec<u8>) -> Result<(), CdrError> {
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&[0, 0]);
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut *out, msg)
        .map_err(|source| CdrError::Encode { type_name: T::TYPE_NAME, source })
}

/// Decodes an encapsulated CDR message (either byte order). Bad bytes give an
/// error, never a panic; sequence lengths are bounded by the input length.
pub fn decode<T: WireMessage>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() < ENCAPSULATION_LEN {
        return Err(CdrError::MissingEncapsulation { len: bytes.len() });
    }
    let (header, body) = bytes.split_at(ENCAPSULATION_LEN);
    let id = [header[0], header[1]];
    let decoded = match id {
        CDR_LE => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        CDR_BE => cdr_encoding::from_bytes::<T, BigEndian>(body),
        _ => return Err(CdrError::UnsupportedEncapsulation { id: u16::from_be_bytes(id) }),
    };
    let (msg, consumed) =
        decoded.map_err(|source| CdrError::Decode { type_name: T::TYPE_NAME, source })?;
    let trailing = body.len().saturating_sub(consumed);
    if trailing > MAX_TRAILING_PADDING {
        return Err(CdrError::TrailingBytes { type_name: T::TYPE_NAME, trailing });
    }
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{AudioData, Header, Image, Time};

    fn image() -> Image {
        Image {
            header: Header { stamp: Time { sec: 7, nanosec: 9 }, frame_id: "cam".into() },
            height: 2,
            width: 1,
            encoding: "mono8".into(),
            is_bigendian: 0,
            step: 1,
            data: vec![10, 20],
        }
    }

    #[test]
    fn image_bytes_follow_xcdr1_alignment() {
        let bytes = encode(&image()).unwrap();
        #[rustfmt::skip]
        let expected: Vec<u8> = vec![
            0, 1, 0, 0,                // encapsulation: CDR_LE
            7, 0, 0, 0, 9, 0, 0, 0,    // stamp
            4, 0, 0, 0, b'c', b'a', b'm', 0, // frame_id with NUL
            2, 0, 0, 0, 1, 0, 0, 0,    // height, width
            6, 0, 0, 0, b'm', b'o', b'n', b'o', b'8', 0, // encoding
            0,                         // is_bigendian
            0,                         // pad to 4
            1, 0, 0, 0,                // step
            2, 0, 0, 0, 10, 20,        // data
        ];
        assert_eq!(bytes, expected);
        assert_eq!(decode::<Image>(&bytes).unwrap(), image());
    }

    #[test]
    fn big_endian_decodes_too() {
        let bytes = [0u8, 0, 0, 0, 0, 0, 0, 3, 1, 2, 3];
        assert_eq!(decode::<AudioData>(&bytes).unwrap().data, vec![1, 2, 3]);
    }

    #[test]
    fn bad_bytes_give_typed_errors() {
        assert!(matches!(decode::<Image>(&[0, 1]), Err(CdrError::MissingEncapsulation { len: 2 })));
        assert!(matches!(
            decode::<Image>(&[0, 7, 0, 0, 1]),
            Err(CdrError::UnsupportedEncapsulation { id: 7 })
        ));
        let bytes = encode(&image()).unwrap();
        for cut in ENCAPSULATION_LEN..bytes.len() {
            assert!(
                matches!(decode::<Image>(&bytes[..cut]), Err(CdrError::Decode { .. })),
                "truncated at {cut}"
            );
        }
        // A huge sequence length must fail on the input length, not allocate.
        let huge = [0u8, 1, 0, 0, 0xff, 0xff, 0xff, 0xff];
        assert!(matches!(decode::<AudioData>(&huge), Err(CdrError::Decode { .. })));
        let mut long = bytes.clone();
        long.extend_from_slice(&[0; 8]);
        assert!(matches!(decode::<Image>(&long), Err(CdrError::TrailingBytes { trailing: 8, .. })));
    }
}
