//! Forwarding between the vehicle's links, as PX4's `Mavlink::forward_message`
//! does on links started with `-f` (every link of PX4's SITL,
//! `init.d-posix/px4-rc.mavlink`): a frame heard on one link that is not
//! for the autopilot alone (target system and component both its own) goes
//! on, unchanged, to each other link that has heard the component it is
//! addressed to (any component, for a broadcast), heartbeats included
//! (PX4's MAV_HB_FORW_EN default 1; the parameter is kept without effect).
//! So a companion's or payload's messages on one link reach the ground
//! station on another.

use super::Link;
use mavlink::{MAVLinkMessageRaw, Message};
use std::sync::{Arc, Mutex, Weak};

/// Frames per second forwarded into one link at most, and the burst: a
/// flood on one link reaches another's peers at this rate, not its own
/// (PX4 bounds it by each link's data rate and buffer).
pub const RATE_PER_S: f64 = 200.0;
pub const BURST: f64 = 50.0;

/// Components a link remembers having heard (PX4 keeps 16 per receiver;
/// more here, for a fleet of ground stations).
pub const SEEN_MAX: usize = 64;

/// The links of one vehicle.
pub struct Router {
    links: Mutex<Vec<Weak<Link>>>,
}

impl std::fmt::Debug for Router {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.links.lock().map_or(0, |v| v.len());
        f.debug_struct("Router").field("links", &n).finish()
    }
}

/// The (system, component) a frame is addressed to ((0, 0): none, a
/// broadcast), read from its payload as the dialect defines it.
pub fn target_of(raw: &MAVLinkMessageRaw) -> (u8, u8) {
    let version = match raw {
        MAVLinkMessageRaw::V1(_) => mavlink::MavlinkVersion::V1,
        MAVLinkMessageRaw::V2(_) => mavlink::MavlinkVersion::V2,
    };
    match mavlink::dialects::common::MavMessage::parse(version, raw.message_id(), raw.payload()) {
        Ok(m) => (
            m.target_system_id().unwrap_or(0),
            m.target_component_id().unwrap_or(0),
        ),
        Err(_) => (0, 0),
    }
}

impl Router {
    pub fn new() -> Arc<Router> {
        Arc::new(Router {
            links: Mutex::new(Vec::new()),
        })
    }

    pub(super) fn register(&self, l: &Arc<Link>) {
        let mut v = self.links.lock().unwrap_or_else(|e| e.into_inner());
        v.retain(|w| w.strong_count() > 0);
        v.push(Arc::downgrade(l));
    }

    /// Passes `raw`, heard on `from`, to the other links that should see it.
    pub(super) fn forward(&self, from: &Link, raw: &MAVLinkMessageRaw) {
        // the other links that have heard anyone (none: nothing to parse)
        let links: Vec<Arc<Link>> = self
            .links
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .filter_map(Weak::upgrade)
            .filter(|l| !std::ptr::eq(Arc::as_ptr(l), from) && l.component_was_seen(0, 0))
            .collect();
        if links.is_empty() {
            return;
        }
        let (ts, tc) = target_of(raw);
        if ts == from.sysid && tc == from.compid {
            return;
        }
        let bytes = match raw {
            MAVLinkMessageRaw::V1(m) => m.raw_bytes(),
            MAVLinkMessageRaw::V2(m) => m.raw_bytes(),
        };
        for l in links.iter().filter(|l| l.component_was_seen(ts, tc)) {
            l.forward_out(bytes, raw.message_id());
        }
    }
}
