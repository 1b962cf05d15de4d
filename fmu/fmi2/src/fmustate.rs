//! FMU-state blobs: the layer's own fields plus the model's bytes, wrapped
//! in a header and a checksum.
//!
//! Layout (all integers little-endian):
//!
//! | offset | size | field |
//! |-------:|-----:|-------|
//! | 0  | 8 | magic `b"MFRFMU2S"` |
//! | 8  | 4 | format version ([`FORMAT_VERSION`]) |
//! | 12 | 8 | FNV-1a 64 of the instance's GUID |
//! | 20 | 1 | state-machine state |
//! | 21 | 1 | flags: bit 0 terminated, bit 1 stop time defined, bit 2 experiment set up |
//! | 22 | 2 | reserved, zero |
//! | 24 | 8 | current time (f64 bits) |
//! | 32 | 8 | start time |
//! | 40 | 8 | stop time (0 when undefined) |
//! | 48 | 8 | last successful time |
//! | 56 | 8 | model payload length *n* |
//! | 64 | *n* | model payload ([`crate::Model::save_state`]) |
//! | 64+*n* | 8 | [`checksum`] of bytes 0 .. 64+*n* |
//!
//! The checksum is not cryptographic; it detects corruption and truncation, and
//! the GUID hash detects blobs of another FMU (or another version of it).
//! Format 1 (a byte-wise FNV-1a checksum, about 1.5 ns per byte: most of the
//! cost of fmi2GetFMUstate and fmi2SetFMUstate) is refused as unsupported.

use crate::state::State;

pub const MAGIC: [u8; 8] = *b"MFRFMU2S";
pub const FORMAT_VERSION: u32 = 2;
pub const HEADER_LEN: usize = 64;
pub const TRAILER_LEN: usize = 8;

/// 64-bit FNV-1a (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(FNV_BASIS, |h, &b| (h ^ b as u64).wrapping_mul(FNV_PRIME))
}

const FNV_BASIS: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// Blob checksum: the FNV-1a step applied to little-endian 64-bit words instead of bytes, in
/// four interleaved lanes (word i in lane i mod 4; the tail zero-padded), the lanes and the
/// length folded in at the end. Each step is a bijection of the lane, so a change confined to
/// one word always changes the sum; a kilobyte costs about 0.1 µs, not 1.5 µs byte-wise.
pub fn checksum(bytes: &[u8]) -> u64 {
    let step = |h: u64, w: u64| (h ^ w).wrapping_mul(FNV_PRIME);
    let word = |c: &[u8], i: usize| {
        let mut w = [0u8; 8];
        w.copy_from_slice(&c[8 * i..8 * i + 8]);
        u64::from_le_bytes(w)
    };
    let mut lanes = [FNV_BASIS; 4];
    let mut chunks = bytes.chunks_exact(32);
    for c in &mut chunks {
        for (i, h) in lanes.iter_mut().enumerate() {
            *h = step(*h, word(c, i));
        }
    }
    let mut tail = [0u8; 32];
    tail[..chunks.remainder().len()].copy_from_slice(chunks.remainder());
    for (i, h) in lanes.iter_mut().enumerate() {
        *h = step(*h, word(&tail, i));
    }
    let folded = lanes.into_iter().fold(FNV_BASIS, step);
    step(folded, bytes.len() as u64)
}

/// The layer's part of an FMU state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayerState {
    pub state: State,
    pub terminated: bool,
    pub stop_time: Option<f64>,
    pub experiment_set_up: bool,
    pub time: f64,
    pub start_time: f64,
    pub last_successful_time: f64,
}

/// Why a blob was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BlobError {
    TooShort(usize),
    BadMagic,
    UnsupportedVersion(u32),
    ForeignModel,
    LengthMismatch { declared: u64, actual: usize },
    Checksum,
    BadLayerField(&'static str),
}

impl std::fmt::Display for BlobError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BlobError::TooShort(n) => write!(f, "truncated FMU state ({n} bytes)"),
            BlobError::BadMagic => write!(f, "not an FMU state of this layer (bad magic)"),
            BlobError::UnsupportedVersion(v) => {
                write!(f, "unsupported FMU state format version {v}")
            }
            BlobError::ForeignModel => {
                write!(f, "FMU state belongs to another FMU (GUID hash mismatch)")
            }
            BlobError::LengthMismatch { declared, actual } => write!(
                f,
                "FMU state length mismatch (payload declares {declared} bytes, blob holds {actual})"
            ),
            BlobError::Checksum => write!(f, "FMU state checksum mismatch (corrupt)"),
            BlobError::BadLayerField(w) => write!(f, "FMU state has an invalid {w}"),
        }
    }
}

/// Appends a complete blob to `out` (cleared first). `write_payload`
/// appends the model bytes.
pub fn encode(
    out: &mut Vec<u8>,
    guid_hash: u64,
    l: &LayerState,
    write_payload: impl FnOnce(&mut Vec<u8>),
) {
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&guid_hash.to_le_bytes());
    out.push(l.state as u8);
    let flags = (l.terminated as u8)
        | ((l.stop_time.is_some() as u8) << 1)
        | ((l.experiment_set_up as u8) << 2);
    out.push(flags);
    out.extend_from_slice(&[0, 0]);
    for x in [
        l.time,
        l.start_time,
        l.stop_time.unwrap_or(0.0),
        l.last_successful_time,
    ] {
        out.extend_from_slice(&x.to_bits().to_le_bytes());
    }
    let len_at = out.len();
    out.extend_from_slice(&0u64.to_le_bytes());
    debug_assert_eq!(out.len(), HEADER_LEN);
    write_payload(out);
    let n = (out.len() - HEADER_LEN) as u64;
    out[len_at..len_at + 8].copy_from_slice(&n.to_le_bytes());
    let sum = checksum(out);
    out.extend_from_slice(&sum.to_le_bytes());
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

/// Checks a blob and splits it into the layer state and the model payload.
pub fn decode(blob: &[u8], guid_hash: u64) -> Result<(LayerState, &[u8]), BlobError> {
    if blob.len() < 8 || blob[..8] != MAGIC {
        return Err(if blob.len() < 8 {
            BlobError::TooShort(blob.len())
        } else {
            BlobError::BadMagic
        });
    }
    if blob.len() < HEADER_LEN + TRAILER_LEN {
        return Err(BlobError::TooShort(blob.len()));
    }
    let version = u32::from_le_bytes([blob[8], blob[9], blob[10], blob[11]]);
    if version != FORMAT_VERSION {
        return Err(BlobError::UnsupportedVersion(version));
    }
    let declared = u64_at(blob, 56);
    let actual = blob.len() - HEADER_LEN - TRAILER_LEN;
    if declared != actual as u64 {
        return Err(BlobError::LengthMismatch { declared, actual });
    }
    let body_end = blob.len() - TRAILER_LEN;
    if checksum(&blob[..body_end]) != u64_at(blob, body_end) {
        return Err(BlobError::Checksum);
    }
    if u64_at(blob, 12) != guid_hash {
        return Err(BlobError::ForeignModel);
    }
    let state = State::from_u8(blob[20]).ok_or(BlobError::BadLayerField("state"))?;
    if matches!(
        state,
        State::StepInProgress | State::StepCanceled | State::Fatal
    ) {
        return Err(BlobError::BadLayerField("state"));
    }
    let flags = blob[21];
    if flags & !0b111 != 0 || blob[22] != 0 || blob[23] != 0 {
        return Err(BlobError::BadLayerField("flags"));
    }
    let f = |at| f64::from_bits(u64_at(blob, at));
    let (time, start_time, stop, last) = (f(24), f(32), f(40), f(48));
    if !(time.is_finite() && start_time.is_finite() && stop.is_finite() && last.is_finite()) {
        return Err(BlobError::BadLayerField("time"));
    }
    Ok((
        LayerState {
            state,
            terminated: flags & 1 != 0,
            stop_time: (flags & 2 != 0).then_some(stop),
            experiment_set_up: flags & 4 != 0,
            time,
            start_time,
            last_successful_time: last,
        },
        &blob[HEADER_LEN..body_end],
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer() -> LayerState {
        LayerState {
            state: State::StepComplete,
            terminated: false,
            stop_time: Some(10.0),
            experiment_set_up: true,
            time: 1.25,
            start_time: 0.0,
            last_successful_time: 1.25,
        }
    }

    fn blob(payload: &[u8]) -> Vec<u8> {
        let mut v = Vec::new();
        encode(&mut v, 42, &layer(), |o| o.extend_from_slice(payload));
        v
    }

    #[test]
    fn fnv_known_values() {
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
    }

    #[test]
    fn checksum_sees_every_single_word_change_and_the_length() {
        let base: Vec<u8> = (0..203u32).map(|i| (i * 37 % 251) as u8).collect();
        let sum = checksum(&base);
        for i in 0..base.len() {
            for bit in [0x01, 0x80] {
                let mut c = base.clone();
                c[i] ^= bit;
                assert_ne!(checksum(&c), sum, "flip {bit:#x} at {i}");
            }
        }
        // Zero padding of the tail is not mistaken for data.
        let mut longer = base.clone();
        longer.push(0);
        assert_ne!(checksum(&longer), sum);
        assert_ne!(checksum(&[]), checksum(&[0]));
    }

    #[test]
    fn roundtrip() {
        let b = blob(b"model-bytes");
        let (l, p) = decode(&b, 42).unwrap();
        assert_eq!(l, layer());
        assert_eq!(p, b"model-bytes");
        let e = blob(b"");
        assert_eq!(decode(&e, 42).unwrap().1, b"");
    }

    #[test]
    fn refusals() {
        let b = blob(b"payload");
        assert_eq!(decode(&b, 43), Err(BlobError::ForeignModel));
        for n in [0, 4, 8, 20, 63, b.len() - 1] {
            assert!(decode(&b[..n], 42).is_err(), "truncated to {n}");
        }
        let mut extra = b.clone();
        extra.push(0);
        assert!(decode(&extra, 42).is_err());
        // flipping any single byte is detected
        for i in 0..b.len() {
            let mut c = b.clone();
            c[i] ^= 0x01;
            assert!(decode(&c, 42).is_err(), "flip at {i}");
        }
        let mut v = b.clone();
        v[8] = 1;
        assert!(matches!(
            decode(&v, 42),
            Err(BlobError::UnsupportedVersion(1)) | Err(BlobError::Checksum)
        ));
        assert_eq!(
            decode(b"not a blob at all, not at all....", 42),
            Err(BlobError::BadMagic)
        );
    }
}
