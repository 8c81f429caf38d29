//! MAVLink 2 frames built and read by hand: raw frames for messages and
//! ids the dialect does not carry, signed frames, little-endian field reads.
#![allow(deprecated)]

use mavlink::dialects::common::*;
use mavlink::MavHeader;

pub(crate) fn f32_at(p: &[u8], o: usize) -> f32 {
    f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]])
}
pub(crate) fn i32_at(p: &[u8], o: usize) -> i32 {
    i32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]])
}

/// Builds a MAVLink 2 frame from a payload (trailing zeros truncated).
pub fn raw_v2_frame(
    seq: u8,
    sysid: u8,
    compid: u8,
    msgid: u32,
    payload: &[u8],
    extra: u8,
) -> Vec<u8> {
    raw_v2_frame_flags(seq, sysid, compid, msgid, payload, extra, false)
}

/// As [`raw_v2_frame`]; with `signed` the frame carries the signed flag and
/// 13 zero bytes for the signature, to be filled by
/// [`super::signing::Signer::sign_bytes`].
pub fn raw_v2_frame_flags(
    seq: u8,
    sysid: u8,
    compid: u8,
    msgid: u32,
    payload: &[u8],
    extra: u8,
    signed: bool,
) -> Vec<u8> {
    let mut len = payload.len();
    while len > 1 && payload[len - 1] == 0 {
        len -= 1;
    }
    let mut f = Vec::with_capacity(25 + len);
    f.push(0xFD);
    f.push(len as u8);
    f.push(u8::from(signed));
    f.push(0);
    f.push(seq);
    f.push(sysid);
    f.push(compid);
    f.extend_from_slice(&msgid.to_le_bytes()[..3]);
    f.extend_from_slice(&payload[..len]);
    let crc = mavlink::calculate_crc(&f[1..], extra);
    f.extend_from_slice(&crc.to_le_bytes());
    if signed {
        f.extend_from_slice(&[0u8; 13]);
    }
    f
}

/// Serialises a typed message as MAVLink 2, signed when `signing` is given.
pub fn encode_signed(
    seq: u8,
    sysid: u8,
    compid: u8,
    msg: &MavMessage,
    signing: Option<&super::signing::Signer>,
) -> Vec<u8> {
    let header = MavHeader {
        system_id: sysid as u32,
        component_id: compid,
        sequence: seq,
    };
    let mut raw = mavlink::MAVLinkV2MessageRaw::new();
    match signing {
        Some(s) => {
            raw.serialize_message_for_signing(header, msg);
            s.sign(&mut raw, super::signing::wall_timestamp());
        }
        None => raw.serialize_message(header, msg),
    }
    raw.raw_bytes().to_vec()
}
