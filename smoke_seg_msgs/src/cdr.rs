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
    cdr_encoding::to_writer::<T, LittleEndian, _>(out, msg)
        .map_err(|source| CdrError::Encode { type_name: T::type_name(), source })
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

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::*;
    use crate::builtin_interfaces::Time;
    use crate::sensor_msgs::{CameraInfo, CompressedImage, Image};
    use crate::smoke_seg_msgs::{SmokeAlert, SmokeDetection, SmokeDetectionArray};
    use crate::std_msgs::Header;
    use crate::vision_msgs::{Detection2D, Detection2DArray, ObjectHypothesisWithPose};

    fn image() -> Image {
        Image {
            header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "cam".into() },
            height: 2,
            width: 3,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 9,
            data: (0..18).collect(),
        }
    }

    #[test]
    fn image_round_trips_with_length_prefix_and_header() {
        let bytes = encode(&image()).unwrap();
        assert_eq!(&bytes[..4], &CDR_LE_HEADER);
        // encapsulation (4), stamp (8), frame_id (4 + "cam\0"), height and width (8),
        // encoding (4 + "rgb8\0"), is_bigendian (1), padding to 4 (2), step (4), then the length.
        let data_len_at = 4 + 8 + 8 + 8 + 9 + 1 + 2 + 4;
        assert_eq!(&bytes[data_len_at..data_len_at + 4], &18u32.to_le_bytes());
        assert_eq!(&bytes[data_len_at + 4..], &image().data[..]);
        assert_eq!(decode::<Image>(&bytes).unwrap(), image());
    }

    #[test]
    fn big_endian_cdr_decodes() {
        let mut bytes = CDR_BE_HEADER.to_vec();
        bytes.extend_from_slice(&7i32.to_be_bytes());
        bytes.extend_from_slice(&9u32.to_be_bytes());
        assert_eq!(decode::<Time>(&bytes).unwrap(), Time { sec: 7, nanosec: 9 });
    }

    #[test]
    fn malformed_inputs_are_errors() {
        let good = encode(&image()).unwrap();
        assert!(matches!(decode::<Image>(&good[..2]), Err(CdrError::MissingHeader(2))));
        assert!(matches!(decode::<Image>(&good[..good.len() - 1]), Err(CdrError::Malformed { .. })));
        let mut xcdr2 = good.clone();
        xcdr2[1] = 0x07;
        assert!(matches!(decode::<Image>(&xcdr2), Err(CdrError::Encapsulation(0x00, 0x07))));
        // data length prefix pointing past the end
        let mut past_end = good.clone();
        let at = good.len() - 18 - 4;
        past_end[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let err = decode::<Image>(&past_end).unwrap_err();
        assert!(err.to_string().contains("sensor_msgs/msg/Image"), "{err}");
        // a sequence count far larger than the input
        let mut arr = encode(&Detection2DArray::default()).unwrap();
        let n = arr.len();
        arr[n - 4..].copy_from_slice(&0x7fff_ffffu32.to_le_bytes());
        assert!(decode::<Detection2DArray>(&arr).is_err());
    }

    /// Decodes `bytes` as every message type; the point is that none panics.
    fn decode_as_everything(bytes: &[u8]) -> usize {
        [
            decode::<Image>(bytes).is_ok(),
            decode::<CompressedImage>(bytes).is_ok(),
            decode::<CameraInfo>(bytes).is_ok(),
            decode::<Detection2DArray>(bytes).is_ok(),
            decode::<SmokeDetectionArray>(bytes).is_ok(),
            decode::<SmokeAlert>(bytes).is_ok(),
        ]
        .iter()
        .filter(|ok| **ok)
        .count()
    }

    #[test]
    fn random_and_mutated_inputs_never_panic() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(0x5eed);
        let det = Detection2D { results: vec![ObjectHypothesisWithPose::default(); 2], ..Default::default() };
        let seeds: Vec<Vec<u8>> = vec![
            encode(&image()).unwrap(),
            encode(&CompressedImage { format: "jpeg".into(), data: vec![0xff; 40], ..Default::default() }).unwrap(),
            encode(&CameraInfo { d: vec![1.0; 5], ..Default::default() }).unwrap(),
            encode(&Detection2DArray { detections: vec![det; 3], ..Default::default() }).unwrap(),
            encode(&SmokeDetectionArray { detections: vec![SmokeDetection::default(); 2], ..Default::default() })
                .unwrap(),
        ];
        let mut decoded_some = 0;
        for round in 0..4000 {
            let bytes: Vec<u8> = if round % 4 == 0 {
                let n = rng.random_range(0..300);
                let mut v: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                if v.len() >= 2 && rng.random_bool(0.5) {
                    v[0] = 0;
                    v[1] = 1;
                }
                v
            } else {
                let mut v = seeds[rng.random_range(0..seeds.len())].clone();
                match rng.random_range(0..4) {
                    0 => v.truncate(rng.random_range(0..v.len())),
                    1 => {
                        for _ in 0..rng.random_range(1..8) {
                            let i = rng.random_range(0..v.len());
                            v[i] = rng.random();
                        }
                    }
                    2 => {
                        // a random u32 written where length prefixes live (4-aligned)
                        let i = 4 + 4 * rng.random_range(0..(v.len() - 4) / 4);
                        let end = (i + 4).min(v.len());
                        let word = rng.random::<u32>().to_le_bytes();
                        v[i..end].copy_from_slice(&word[..end - i]);
                    }
                    _ => {
                        let i = rng.random_range(0..v.len());
                        let extra: Vec<u8> = (0..rng.random_range(1..16)).map(|_| rng.random()).collect();
                        v.splice(i..i, extra);
                    }
                }
                v
            };
            decoded_some += decode_as_everything(&bytes);
        }
        // Mutations that keep a message valid exist; all-failure would mean decoding is broken.
        assert!(decoded_some > 0);
    }
}
