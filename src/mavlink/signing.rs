//! MAVLink 2 message signing, per link, following the specification
//! (<https://mavlink.io/en/guide/message_signing.html>): SHA-256/48 over
//! key + frame + link id + 48-bit timestamp in 10 us units since
//! 2015-01-01, a timestamp per stream (link id, system id, component id)
//! that must increase, and new streams no more than a minute behind.
//!
//! Written here instead of using the mavlink crate's `SigningData`, which
//! lets one valid frame move the link's own timestamp to any value it
//! carries: a frame dated a year ahead locked out every correctly clocked
//! ground station, and one dated 2^48 - 1 wrapped the vehicle's outgoing
//! timestamp to a few counts, so every signing peer dropped its traffic.
//! Here the outgoing timestamp comes only from the host clock (kept
//! strictly increasing), received timestamps more than [`FUTURE_WINDOW`]
//! ahead of it are refused, and the stream table is bounded.
//! The clock is passed in (`now`), so every rule is tested without waiting.

use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw};
use std::collections::HashMap;
use std::sync::Mutex;

/// One minute in signing-timestamp units (10 us).
pub const MINUTE: u64 = 6_000_000;
/// How far ahead of the host clock a received timestamp may be.
pub const FUTURE_WINDOW: u64 = MINUTE;
/// How far behind the host clock a new stream may start (the spec's minute).
pub const NEW_STREAM_WINDOW: u64 = MINUTE;
/// Streams remembered per link; the one heard longest ago is forgotten
/// first (only frames with a valid signature create streams).
pub const MAX_STREAMS: usize = 256;
/// Largest 48-bit timestamp.
pub const TIMESTAMP_MAX: u64 = (1 << 48) - 1;
/// MAVLink 2 incompatibility flag: the frame is signed.
const IFLAG_SIGNED: u8 = 0x01;

/// Why a received frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SignError {
    #[error("unsigned frame on a signed link")]
    Unsigned,
    #[error("signature does not match the link's key")]
    BadSignature,
    #[error("timestamp not newer than the stream's last (replay)")]
    Replay,
    #[error("new stream more than a minute behind the link's clock")]
    TooOld,
    #[error("timestamp more than a minute ahead of the link's clock")]
    Future,
}

#[derive(Debug)]
struct State {
    /// last timestamp put on an outgoing frame
    last_tx: u64,
    /// (link id, system id, component id) -> (last timestamp, last heard as local time)
    streams: HashMap<(u8, u8, u8), (u64, u64)>,
}

/// The signing state of one link.
#[derive(Debug)]
pub struct Signer {
    key: [u8; 32],
    link_id: u8,
    allow_unsigned: bool,
    state: Mutex<State>,
}

/// The host clock as a signing timestamp (10 us units since 2015-01-01).
pub fn wall_timestamp() -> u64 {
    const EPOCH_2015_S: u64 = 1_420_070_400;
    let us = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0);
    (us.saturating_sub(EPOCH_2015_S * 1_000_000) / 10).min(TIMESTAMP_MAX)
}

/// A vehicle's signing key as SETUP_SIGNING sets it, shared by its links:
/// each link rebuilds its [`Signer`] when the generation moves.
#[derive(Debug, Default)]
pub struct KeySlot {
    gen: std::sync::atomic::AtomicU64,
    key: Mutex<Option<[u8; 32]>>,
}

impl KeySlot {
    /// The generation (0: never set; the links keep their configured keys).
    pub fn generation(&self) -> u64 {
        self.gen.load(std::sync::atomic::Ordering::Acquire)
    }
    pub fn key(&self) -> Option<[u8; 32]> {
        match self.key.lock() {
            Ok(k) => *k,
            Err(p) => *p.into_inner(),
        }
    }
    /// Sets (Some) or removes (None) the key of every link.
    pub fn set(&self, key: Option<[u8; 32]>) {
        match self.key.lock() {
            Ok(mut k) => *k = key,
            Err(p) => *p.into_inner() = key,
        }
        self.gen.fetch_add(1, std::sync::atomic::Ordering::AcqRel);
    }
}

/// Whether a frame carries a signature.
pub fn is_signed(raw: &MAVLinkMessageRaw) -> bool {
    matches!(raw, MAVLinkMessageRaw::V2(m) if m.incompatibility_flags() & IFLAG_SIGNED != 0)
}

impl Signer {
    /// The secret key (to compare a rebuilt signer with).
    pub fn key(&self) -> [u8; 32] {
        self.key
    }

    pub fn new(key: [u8; 32], link_id: u8, allow_unsigned: bool) -> Signer {
        Signer {
            key,
            link_id,
            allow_unsigned,
            state: Mutex::new(State {
                last_tx: 0,
                streams: HashMap::new(),
            }),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        match self.state.lock() {
            Ok(s) => s,
            Err(p) => p.into_inner(),
        }
    }

    /// Checks a received frame against the key and the timestamp rules,
    /// with the host clock at `now`. Only a frame that passes updates state.
    pub fn verify(&self, raw: &MAVLinkMessageRaw, now: u64) -> Result<(), SignError> {
        let v2 = match raw {
            MAVLinkMessageRaw::V2(m) if m.incompatibility_flags() & IFLAG_SIGNED != 0 => m,
            _ if self.allow_unsigned => return Ok(()),
            _ => return Err(SignError::Unsigned),
        };
        let ts = v2.signature_timestamp();
        let stream = (
            v2.signature_link_id(),
            v2.system_id() as u8,
            v2.component_id(),
        );
        if ts > now.saturating_add(FUTURE_WINDOW) {
            return Err(SignError::Future);
        }
        let mut sig = [0u8; 6];
        v2.calculate_signature(&self.key, &mut sig);
        if sig != v2.signature_value() {
            return Err(SignError::BadSignature);
        }
        let mut st = self.lock();
        match st.streams.get(&stream) {
            Some((last, _)) if ts <= *last => return Err(SignError::Replay),
            Some(_) => {}
            None if ts.saturating_add(NEW_STREAM_WINDOW) < now => return Err(SignError::TooOld),
            None if st.streams.len() >= MAX_STREAMS => {
                if let Some(k) = st
                    .streams
                    .iter()
                    .min_by_key(|(_, (_, heard))| *heard)
                    .map(|(k, _)| *k)
                {
                    st.streams.remove(&k);
                }
            }
            None => {}
        }
        st.streams.insert(stream, (ts, now));
        Ok(())
    }

    /// The next outgoing timestamp: the host clock, strictly increasing.
    fn next_tx(&self, now: u64) -> u64 {
        let mut st = self.lock();
        let ts = now.max(st.last_tx + 1).min(TIMESTAMP_MAX);
        st.last_tx = ts;
        ts
    }

    /// Signs a MAVLink 2 frame whose header already carries the signed flag
    /// (the flag is covered by the CRC, so it is set before signing).
    pub fn sign(&self, m: &mut MAVLinkV2MessageRaw, now: u64) {
        let ts = self.next_tx(now);
        m.signature_timestamp_bytes_mut()
            .copy_from_slice(&ts.to_le_bytes()[..6]);
        *m.signature_link_id_mut() = self.link_id;
        let mut sig = [0u8; 6];
        m.calculate_signature(&self.key, &mut sig);
        m.signature_value_mut().copy_from_slice(&sig);
    }

    /// Signs a complete frame built with the signed flag and 13 spare bytes.
    pub fn sign_bytes(&self, frame: &[u8], now: u64) -> Vec<u8> {
        let mut raw = MAVLinkV2MessageRaw::new();
        let n = frame.len().min(raw.as_mut_slice().len());
        raw.as_mut_slice()[..n].copy_from_slice(&frame[..n]);
        self.sign(&mut raw, now);
        raw.raw_bytes().to_vec()
    }

    /// Streams currently remembered.
    pub fn stream_count(&self) -> usize {
        self.lock().streams.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavMessage, HEARTBEAT_DATA};
    use mavlink::MavHeader;

    const KEY: [u8; 32] = [7; 32];
    const T0: u64 = 37_600_000_000_000; // late 2026

    /// A heartbeat from (sys, comp) signed by a peer whose clock reads `ts`.
    fn signed(sys: u8, comp: u8, ts: u64, key: [u8; 32]) -> MAVLinkMessageRaw {
        let mut m = MAVLinkV2MessageRaw::new();
        let h = MavHeader {
            system_id: sys as u32,
            component_id: comp,
            sequence: 0,
        };
        m.serialize_message_for_signing(h, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
        let peer = Signer::new(key, 0, false);
        peer.sign(&mut m, ts);
        MAVLinkMessageRaw::V2(m)
    }

    #[test]
    fn accepts_valid_and_refuses_wrong_key_and_replay() {
        let s = Signer::new(KEY, 0, false);
        assert_eq!(s.verify(&signed(255, 190, T0, KEY), T0), Ok(()));
        assert_eq!(
            s.verify(&signed(255, 190, T0, KEY), T0),
            Err(SignError::Replay)
        );
        assert_eq!(s.verify(&signed(255, 190, T0 + 1, KEY), T0), Ok(()));
        assert_eq!(
            s.verify(&signed(255, 190, T0 + 2, [8; 32]), T0),
            Err(SignError::BadSignature)
        );
    }

    #[test]
    fn future_timestamps_are_refused_and_never_move_the_clock() {
        let s = Signer::new(KEY, 0, false);
        let year = 365 * 24 * 60 * MINUTE;
        assert_eq!(
            s.verify(&signed(1, 1, T0 + year, KEY), T0),
            Err(SignError::Future)
        );
        assert_eq!(
            s.verify(&signed(2, 1, TIMESTAMP_MAX, KEY), T0),
            Err(SignError::Future)
        );
        // a correctly clocked ground station is still accepted
        assert_eq!(s.verify(&signed(255, 190, T0, KEY), T0), Ok(()));
        // and the vehicle's own timestamps follow the host clock
        let mut out = MAVLinkV2MessageRaw::new();
        out.serialize_message_for_signing(
            MavHeader::default(),
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
        );
        s.sign(&mut out, T0);
        assert_eq!(out.signature_timestamp(), T0);
        s.sign(&mut out, T0); // same clock reading: still increases
        assert_eq!(out.signature_timestamp(), T0 + 1);
        // within the window is accepted (clocks differ by seconds)
        assert_eq!(s.verify(&signed(3, 1, T0 + 30 * 100_000, KEY), T0), Ok(()));
    }

    #[test]
    fn new_streams_may_not_start_more_than_a_minute_behind() {
        let s = Signer::new(KEY, 0, false);
        assert_eq!(
            s.verify(&signed(4, 1, T0 - 2 * MINUTE, KEY), T0),
            Err(SignError::TooOld)
        );
        assert_eq!(s.verify(&signed(4, 1, T0 - MINUTE / 2, KEY), T0), Ok(()));
    }

    #[test]
    fn unsigned_frames_follow_allow_unsigned_and_streams_are_bounded() {
        let v1 = MAVLinkMessageRaw::V1(mavlink::MAVLinkV1MessageRaw::new());
        assert_eq!(
            Signer::new(KEY, 0, false).verify(&v1, T0),
            Err(SignError::Unsigned)
        );
        assert_eq!(Signer::new(KEY, 0, true).verify(&v1, T0), Ok(()));
        let s = Signer::new(KEY, 0, false);
        for i in 0..(MAX_STREAMS + 40) {
            let (sys, comp) = ((i % 250) as u8 + 1, (i / 250) as u8 + 1);
            assert_eq!(s.verify(&signed(sys, comp, T0, KEY), T0 + i as u64), Ok(()));
        }
        assert_eq!(s.stream_count(), MAX_STREAMS);
    }
}
