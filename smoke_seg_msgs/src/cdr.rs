//! CDR encoding with the 4-byte encapsulation header ROS 2 puts in front of every message.
//!
//! `encode` writes little-endian CDR (`00 01 00 00`), as every ROS 2 middleware on x86 and ARM
//! does. `decode` reads little- and big-endian plain CDR and rejects anything else (XCDR2, a
//! short buffer) with a [`CdrError`]; it never panics on malformed input.

use byteorder::{BigEndian, LittleEndian};
use serde::{de::DeserializeOwned, Serialize};

use crate::RosMessage;

/// Encapsulation header of plain little-endian CDR.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of plain big-endian CDR.
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Why a message could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("CDR buffer of {0} bytes is too short for the 4-byte encapsulation header")]
    MissingHeader(usize),
    #[error("unsupported CDR encapsulation {0:02x} {1:02x} (expected plain CDR: 00 00 or 00 01)")]
    Encapsulation(u8, u8),
    #[error("malformed CDR for {type_name}: {source}")]
    Malformed {
        type_name: String,
        #[source]
        source: cdr_encoding::Error,
    },
    #[error("could not encode {type_name} as CDR: {source}")]
    Encode {
        type_name: String,
        #[source]
        source: cdr_encoding::Error,
    },
}

/// Encodes `msg` as little-endian CDR with its encapsulation header.
pub fn encode<T: RosMessage>(msg: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = Vec::with_capacity(4 + msg.encoded_size_hint());
    out.extend_from_slice(&CDR_LE_HEADER);
    encode_body_into(msg, &mut out)?;
    Ok(out)
}

/// Appends the CDR body of `msg` (no header) to `out`. Alignment is relative to the body's
/// start, so `out` must hold exactly the 4-byte header or nothing before the call.
pub fn encode_body_into<T: RosMessage>(msg: &T, out: &mut Vec<u8>) -> Result<(), CdrError> {
    cdr_encoding::to_writer::<T, LittleEndian, _>(out, msg).map_err(|source| CdrError::Encode {
        type_name: T::type_name(),
        source,
    })
}

/// Decodes a CDR message with its encapsulation header. Trailing bytes after the message are
/// accepted (writers pad to 4 bytes, and some pad more).
pub fn decode<T: RosMessage>(bytes: &[u8]) -> Result<T, CdrError> {
    decode_untyped(bytes).map_err(|e| match e {
        DecodeFailure::Header(h) => h,
        DecodeFailure::Body(source) => CdrError::Malformed { type_name: T::type_name(), source },
    })
}

enum DecodeFailure {
    Header(CdrError),
    Body(cdr_encoding::Error),
}

fn decode_untyped<T: DeserializeOwned + Serialize>(bytes: &[u8]) -> Result<T, DecodeFailure> {
    let (header, body) = match bytes.split_first_chunk::<4>() {
        Some(split) => split,
        None => return Err(DecodeFailure::Header(CdrError::MissingHeader(bytes.len()))),
    };
    let result = match (header[0], header[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<T, BigEndian>(body),
        (a, b) => return Err(DecodeFailure::Header(CdrError::Encapsulation(a, b))),
    };
    result.map(|(value, _consumed)| value).map_err(DecodeFailure::Body)
}
