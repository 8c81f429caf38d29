//! Who receives a link's telemetry. Every sender is answered at its own
//! address; telemetry streams go to the peers in this table (and always to
//! the link's configured default target).
//!
//! Two classes, so that anonymous traffic cannot starve a real client:
//! - *identified* peers sent a HEARTBEAT as a ground station or companion
//!   (type GCS or ONBOARD_CONTROLLER, or autopilot INVALID, as MAVLink
//!   defines for non-autopilot components). They keep their place while they
//!   talk; only one silent for [`IDENTIFIED_EVICT_AFTER`] (three missed
//!   heartbeats, MAVSDK's own timeout) may be displaced by a newcomer.
//! - *unknown* peers have sent something else. They share a few slots and
//!   a short timeout, the quietest is forgotten first, and they receive only
//!   the HEARTBEAT stream (so a script can still discover the vehicle) and
//!   answers to their own requests: one spoofed datagram buys at most a few
//!   heartbeats, not seconds of full telemetry.
//!
//! Time is passed in, so the rules are tested without waiting.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// An identified peer is forgotten after this long without a datagram.
pub const IDENTIFIED_TIMEOUT: Duration = Duration::from_secs(10);
/// An identified peer silent this long may give its slot to a newcomer.
pub const IDENTIFIED_EVICT_AFTER: Duration = Duration::from_secs(3);
/// An unknown peer is forgotten after this long without a datagram.
pub const UNKNOWN_TIMEOUT: Duration = Duration::from_secs(5);
/// Slots for identified peers.
pub const MAX_IDENTIFIED: usize = 32;
/// Slots for unknown peers.
pub const MAX_UNKNOWN: usize = 8;

#[derive(Debug, Clone, Copy)]
struct Peer {
    last_seen: Instant,
    identified: bool,
}

/// The peer table of one link.
#[derive(Debug, Default)]
pub struct PeerTable {
    peers: HashMap<SocketAddr, Peer>,
}

/// Whether a HEARTBEAT payload identifies a ground station or companion.
pub fn identifies(heartbeat_payload: &[u8]) -> bool {
    const MAV_TYPE_GCS: u8 = 6;
    const MAV_TYPE_ONBOARD_CONTROLLER: u8 = 18;
    const MAV_AUTOPILOT_INVALID: u8 = 8;
    // HEARTBEAT: custom_mode u32, type u8 (4), autopilot u8 (5), ...
    let ty = heartbeat_payload.get(4).copied().unwrap_or(0);
    let ap = heartbeat_payload.get(5).copied().unwrap_or(0);
    ty == MAV_TYPE_GCS || ty == MAV_TYPE_ONBOARD_CONTROLLER || ap == MAV_AUTOPILOT_INVALID
}

impl PeerTable {
    fn prune(&mut self, now: Instant) {
        self.peers.retain(|_, p| {
            let limit = if p.identified {
                IDENTIFIED_TIMEOUT
            } else {
                UNKNOWN_TIMEOUT
            };
            now.saturating_duration_since(p.last_seen) < limit
        });
    }

    fn count(&self, identified: bool) -> usize {
        self.peers
            .values()
            .filter(|p| p.identified == identified)
            .count()
    }

    /// The peer of `class` heard longest ago, if it is older than `min_age`.
    fn quietest(&self, identified: bool, now: Instant, min_age: Duration) -> Option<SocketAddr> {
        self.peers
            .iter()
            .filter(|(_, p)| p.identified == identified)
            .filter(|(_, p)| now.saturating_duration_since(p.last_seen) >= min_age)
            .min_by_key(|(_, p)| p.last_seen)
            .map(|(a, _)| *a)
    }

    /// Records a datagram from `from`; `identified` if it carried an
    /// identifying heartbeat. Returns whether `from` is now in the table.
    pub fn heard(&mut self, from: SocketAddr, identified: bool, now: Instant) -> bool {
        if let Some(p) = self.peers.get_mut(&from) {
            p.last_seen = now;
            if identified && !p.identified {
                if self.count(true) >= MAX_IDENTIFIED {
                    self.prune(now);
                }
                if self.count(true) < MAX_IDENTIFIED {
                    if let Some(p) = self.peers.get_mut(&from) {
                        p.identified = true;
                    }
                }
            }
            return true;
        }
        let (max, evict_age) = if identified {
            (MAX_IDENTIFIED, IDENTIFIED_EVICT_AFTER)
        } else {
            (MAX_UNKNOWN, Duration::ZERO)
        };
        if self.count(identified) >= max {
            self.prune(now);
        }
        if self.count(identified) >= max {
            match self.quietest(identified, now, evict_age) {
                Some(a) => {
                    self.peers.remove(&a);
                }
                None => return false,
            }
        }
        self.peers.insert(
            from,
            Peer {
                last_seen: now,
                identified,
            },
        );
        true
    }

    /// The peers to stream to (expired ones are dropped first): every peer
    /// with `all`, else only identified ones.
    pub fn targets(&mut self, now: Instant, all: bool) -> Vec<SocketAddr> {
        self.prune(now);
        self.peers
            .iter()
            .filter(|(_, p)| all || p.identified)
            .map(|(a, _)| *a)
            .collect()
    }

    pub fn len(&self) -> usize {
        self.peers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.peers.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    #[test]
    fn identified_client_survives_a_crowd_of_strangers() {
        let t0 = Instant::now();
        let mut t = PeerTable::default();
        assert!(t.heard(addr(1), true, t0));
        // 200 ports, each sending once a second, for 30 s; the client heartbeats at 1 Hz
        for s in 0..30u64 {
            let now = t0 + Duration::from_secs(s);
            t.heard(addr(1), true, now);
            for p in 0..200u16 {
                t.heard(addr(1000 + p), false, now + Duration::from_millis(p as u64));
            }
            let targets = t.targets(now + Duration::from_millis(500), true);
            assert!(targets.contains(&addr(1)), "client dropped at {s} s");
            assert!(targets.len() <= MAX_UNKNOWN + 1);
        }
    }

    #[test]
    fn identified_crowd_cannot_displace_a_talking_client() {
        let t0 = Instant::now();
        let mut t = PeerTable::default();
        t.heard(addr(1), true, t0);
        for s in 0..20u64 {
            let now = t0 + Duration::from_secs(s);
            t.heard(addr(1), true, now);
            for p in 0..200u16 {
                t.heard(addr(2000 + p), true, now + Duration::from_millis(p as u64));
            }
            assert!(t.targets(now, false).contains(&addr(1)));
            assert!(t.len() <= MAX_IDENTIFIED + MAX_UNKNOWN);
        }
    }

    #[test]
    fn silent_peers_expire_and_free_their_slots() {
        let t0 = Instant::now();
        let mut t = PeerTable::default();
        for p in 0..MAX_IDENTIFIED as u16 {
            assert!(t.heard(addr(p), true, t0));
        }
        // full, all fresh: a newcomer is answered but not streamed to
        assert!(!t.heard(addr(999), true, t0 + Duration::from_secs(1)));
        // after three silent seconds the quietest gives way
        assert!(t.heard(addr(999), true, t0 + Duration::from_secs(4)));
        assert!(t.targets(t0 + IDENTIFIED_TIMEOUT, true).len() == 1);
        // unknown peers last UNKNOWN_TIMEOUT
        t.heard(addr(5000), false, t0);
        assert!(t.targets(t0, true).contains(&addr(5000)));
        assert!(
            !t.targets(t0, false).contains(&addr(5000)),
            "unknown peers get heartbeats only"
        );
        assert!(t
            .targets(t0 + UNKNOWN_TIMEOUT, true)
            .iter()
            .all(|a| *a != addr(5000)));
    }

    #[test]
    fn heartbeat_identification() {
        let mut hb = [0u8; 9];
        hb[4] = 6; // GCS
        assert!(identifies(&hb));
        hb[4] = 2; // quadrotor
        hb[5] = 12; // PX4
        assert!(!identifies(&hb));
        hb[5] = 8; // INVALID: not an autopilot
        assert!(identifies(&hb));
        assert!(!identifies(&[]));
    }
}
