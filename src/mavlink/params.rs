//! The parameter protocol on the wire: PARAM_SET decoding, PARAM_VALUE
//! (integers bytewise, as PX4 sends them) and PARAM_ERROR.
#![allow(deprecated)]

use super::frame::*;
use mavlink::dialects::common::*;

/// Decodes a parameter name (NUL-padded, up to 16 bytes).
/// A parameter id up to its first NUL, exactly as sent (no trimming: " FLQR_MODE"
/// is not FLQR_MODE).
pub fn param_name(raw: &[u8]) -> String {
    let end = raw.iter().position(|b| *b == 0).unwrap_or(raw.len());
    String::from_utf8_lossy(&raw[..end]).into_owned()
}

/// A PARAM_SET decoded from its payload without the dialect, so that a
/// param_type outside MAV_PARAM_TYPE still reaches an answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSetIn {
    pub param_value: f32,
    pub target_system: u8,
    pub target_component: u8,
    pub param_id: [u8; 16],
    pub param_type: u8,
}

/// Decodes a PARAM_SET payload (zero-extended where MAVLink 2 truncated it).
pub fn decode_param_set(payload: &[u8]) -> ParamSetIn {
    let mut p = [0u8; 23];
    let n = payload.len().min(23);
    p[..n].copy_from_slice(&payload[..n]);
    let mut param_id = [0u8; 16];
    param_id.copy_from_slice(&p[6..22]);
    ParamSetIn {
        param_value: f32_at(&p, 0),
        target_system: p[4],
        target_component: p[5],
        param_id,
        param_type: p[22],
    }
}

/// MAV_PARAM_TYPE values are 1 (UINT8) to 10 (REAL64).
pub fn valid_param_type(t: u8) -> bool {
    (1..=10).contains(&t)
}

/// PARAM_VALUE for a parameter; integers bytewise-encoded.
pub fn param_value_msg(p: &crate::service::params::ParamValue) -> MavMessage {
    use crate::service::params::ParamKind;
    let (value, ty) = match p.kind {
        ParamKind::Int => (
            f32::from_bits(p.value as i32 as u32),
            MavParamType::MAV_PARAM_TYPE_INT32,
        ),
        ParamKind::Float => (p.value as f32, MavParamType::MAV_PARAM_TYPE_REAL32),
    };
    let mut id = [0u8; 16];
    let n = p.name.len().min(16);
    id[..n].copy_from_slice(&p.name.as_bytes()[..n]);
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: value,
        param_count: p.count,
        param_index: p.index,
        param_id: id.into(),
        param_type: ty,
    })
}

/// PARAM_ERROR (the protocol's answer to a read or set that failed).
pub fn param_error(index: i16, id: &[u8], error: MavParamError, ts: u8, tc: u8) -> MavMessage {
    let mut name = [0u8; 16];
    let n = id.len().min(16);
    name[..n].copy_from_slice(&id[..n]);
    MavMessage::PARAM_ERROR(PARAM_ERROR_DATA {
        param_index: index,
        target_system: ts,
        target_component: tc,
        param_id: name.into(),
        error,
    })
}

/// The value a PARAM_SET carries for a parameter of `kind`: integers are
/// bytewise-encoded (we declare PARAM_ENCODE_BYTEWISE); a client that casts
/// (value = 2.0) is recognised because its bits decode to an absurd integer.
pub fn param_set_value(raw: f32, ty: u8, kind: crate::service::params::ParamKind) -> f64 {
    use crate::service::params::ParamKind;
    match kind {
        ParamKind::Float => raw as f64,
        ParamKind::Int => {
            if ty == MavParamType::MAV_PARAM_TYPE_REAL32 as u8 {
                return raw as f64;
            }
            let bytewise = raw.to_bits() as i32;
            if bytewise.unsigned_abs() <= 1_000_000 {
                bytewise as f64
            } else {
                raw as f64
            }
        }
    }
}
