//! The mission protocol on one link, for missions, fences and rally points
//! (MAV_MISSION_TYPE 0, 1, 2): upload (MISSION_COUNT -> MISSION_REQUEST_INT
//! per item -> MISSION_ITEM_INT -> MISSION_ACK), download, clear, set
//! current, and progress (MISSION_CURRENT, MISSION_ITEM_REACHED). Items are
//! read and validated by [`super::items`].

use super::frame::{f32_at, i32_at, raw_v2_frame_flags};
use super::items::{fence_zones, list_item, rally_points, Geometry, ItemError, ListKind};
use super::Link;
use crate::autopilot::mission::MissionItem;
use crate::service::SimHandle;
use crate::sim::vehicle::{Command, Severity};
use mavlink::dialects::common::*;
use mavlink::MessageData;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// An upload in progress.
#[derive(Debug)]
pub struct Upload {
    pub kind: ListKind,
    pub peer: SocketAddr,
    pub sys: u8,
    pub comp: u8,
    pub count: u16,
    pub items: Vec<MissionItem>,
    pub last_request: Instant,
    pub retries: u32,
}

/// A mission item decoded from MISSION_ITEM_INT (73) or MISSION_ITEM (39),
/// raw so that command ids unknown to the dialect still arrive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ItemIn {
    pub params: [f32; 4],
    pub x: i32,
    pub y: i32,
    pub z: f32,
    pub seq: u16,
    pub command: u16,
    pub target_system: u8,
    pub target_component: u8,
    pub frame: u8,
    /// the item's `current` flag
    pub current: bool,
    pub autocontinue: bool,
    pub mission_type: u8,
}

impl ItemIn {
    /// ArduPilot's convention, kept by QGC WPL 110 files and MAVProxy's
    /// `wp load`: item 0 is the home position, a NAV_WAYPOINT in the
    /// absolute frame flagged current. It is stored (and downloaded) but not
    /// flown: flying it would descend to home's altitude mid-mission.
    pub fn is_home_marker(&self) -> bool {
        self.seq == 0
            && self.command == super::ids::cmd::MAV_CMD_NAV_WAYPOINT
            && self.frame == super::ids::frame::MAV_FRAME_GLOBAL
            && self.current
    }
}

/// Decodes MISSION_ITEM_INT (73) or MISSION_ITEM (39, lat/lon as float degrees).
pub fn decode_item(msgid: u32, payload: &[u8]) -> Option<ItemIn> {
    let mut p = [0u8; 40];
    let n = payload.len().min(40);
    p[..n].copy_from_slice(&payload[..n]);
    let (x, y) = match msgid {
        MISSION_ITEM_INT_DATA::ID => (i32_at(&p, 16), i32_at(&p, 20)),
        MISSION_ITEM_DATA::ID => {
            let to_e7 = |v: f32| {
                let d = v as f64 * 1e7;
                if d.is_finite() && d.abs() < i32::MAX as f64 {
                    d.round() as i32
                } else {
                    i32::MAX
                }
            };
            (to_e7(f32_at(&p, 16)), to_e7(f32_at(&p, 20)))
        }
        _ => return None,
    };
    Some(ItemIn {
        params: [f32_at(&p, 0), f32_at(&p, 4), f32_at(&p, 8), f32_at(&p, 12)],
        x,
        y,
        z: f32_at(&p, 24),
        seq: u16::from_le_bytes([p[28], p[29]]),
        command: u16::from_le_bytes([p[30], p[31]]),
        target_system: p[32],
        target_component: p[33],
        frame: p[34],
        current: p[35] != 0,
        autocontinue: p[36] != 0,
        mission_type: p[37],
    })
}

/// MISSION_ITEM_INT frame of a stored item.
#[allow(clippy::too_many_arguments)]
pub fn item_frame(
    seq_no: u8,
    sysid: u8,
    compid: u8,
    it: &MissionItem,
    current: bool,
    ts: u8,
    tc: u8,
    mission_type: u8,
    signed: bool,
) -> Vec<u8> {
    let mut p = Vec::with_capacity(38);
    for v in it.params {
        p.extend_from_slice(&v.to_le_bytes());
    }
    p.extend_from_slice(&it.x.to_le_bytes());
    p.extend_from_slice(&it.y.to_le_bytes());
    p.extend_from_slice(&it.z.to_le_bytes());
    p.extend_from_slice(&it.seq.to_le_bytes());
    p.extend_from_slice(&it.command.to_le_bytes());
    p.extend_from_slice(&[
        ts,
        tc,
        it.frame,
        u8::from(current),
        u8::from(it.autocontinue),
        mission_type,
    ]);
    raw_v2_frame_flags(
        seq_no,
        sysid,
        compid,
        MISSION_ITEM_INT_DATA::ID,
        &p,
        MISSION_ITEM_INT_DATA::EXTRA_CRC,
        signed,
    )
}

/// MISSION_ACK frame built by hand, so any mission_type can be echoed.
#[allow(clippy::too_many_arguments)]
pub fn ack_frame(
    seq_no: u8,
    sysid: u8,
    compid: u8,
    result: u8,
    mission_type: u8,
    ts: u8,
    tc: u8,
    signed: bool,
) -> Vec<u8> {
    let p = [ts, tc, result, mission_type, 0, 0, 0, 0];
    raw_v2_frame_flags(
        seq_no,
        sysid,
        compid,
        MISSION_ACK_DATA::ID,
        &p,
        MISSION_ACK_DATA::EXTRA_CRC,
        signed,
    )
}

/// (target system, target component, mission_type) of a mission-protocol
/// request read from its payload; None for other messages.
pub fn raw_mission_type(msgid: u32, payload: &[u8]) -> Option<(u8, u8, u8)> {
    let at = |i: usize| payload.get(i).copied().unwrap_or(0);
    match msgid {
        // MISSION_REQUEST_LIST, MISSION_CLEAR_ALL: targets 0, 1; type 2
        MISSION_REQUEST_LIST_DATA::ID | MISSION_CLEAR_ALL_DATA::ID => Some((at(0), at(1), at(2))),
        // MISSION_COUNT, MISSION_REQUEST(_INT): u16 first, targets 2, 3; type 4
        MISSION_COUNT_DATA::ID | MISSION_REQUEST_INT_DATA::ID | MISSION_REQUEST_DATA::ID => {
            Some((at(2), at(3), at(4)))
        }
        // MISSION_ITEM(_INT): type 37
        MISSION_ITEM_INT_DATA::ID | MISSION_ITEM_DATA::ID => Some((at(32), at(33), at(37))),
        _ => None,
    }
}

/// MAV_MISSION_TYPE: mission 0, fence 1, rally 2, all 255.
pub fn known_mission_type(t: u8) -> bool {
    matches!(t, 0 | 1 | 2 | 255)
}

fn mission_type(t: u8) -> MavMissionType {
    match t {
        1 => MavMissionType::MAV_MISSION_TYPE_FENCE,
        2 => MavMissionType::MAV_MISSION_TYPE_RALLY,
        super::ids::mission::MAV_MISSION_TYPE_ALL => MavMissionType::MAV_MISSION_TYPE_ALL,
        _ => MavMissionType::MAV_MISSION_TYPE_MISSION,
    }
}

fn item_result(e: &ItemError) -> (MavMissionResult, &str) {
    match e {
        ItemError::Unsupported(s) => (MavMissionResult::MAV_MISSION_UNSUPPORTED, s),
        ItemError::UnsupportedFrame(s) => (MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME, s),
        ItemError::InvalidAltitude(s) => (MavMissionResult::MAV_MISSION_INVALID_PARAM7, s),
        ItemError::InvalidParam1(s) => (MavMissionResult::MAV_MISSION_INVALID_PARAM1, s),
        ItemError::Denied(s) => (MavMissionResult::MAV_MISSION_DENIED, s),
    }
}

/// Reads one uploaded item of a list (pure): a mission item is
/// interpreted and checked, a fence or rally item checked and kept; a
/// home marker is stored but not flown.
pub fn read_item(kind: ListKind, it: &ItemIn, g: &Geometry) -> Result<MissionItem, ItemError> {
    match kind {
        ListKind::Mission => {
            let mut item = MissionItem::new(
                it.seq,
                it.command,
                it.frame,
                it.params,
                it.x,
                it.y,
                it.z,
                it.autocontinue,
                g,
            )?;
            if it.is_home_marker() {
                item.step = crate::autopilot::mission::Step::Skip;
            }
            Ok(item)
        }
        _ => list_item(
            kind, it.seq, it.command, it.frame, it.params, it.x, it.y, it.z, g,
        ),
    }
}

/// Why an item was refused, as the MISSION_ACK result and its text.
pub fn item_refusal(e: &ItemError) -> (MavMissionResult, &str) {
    item_result(e)
}

/// The command that replaces a whole uploaded list (pure): a mission as
/// it is, a fence as its zones, rally points as positions.
pub fn list_command(
    kind: ListKind,
    items: Vec<MissionItem>,
    g: &Geometry,
) -> Result<Command, String> {
    Ok(match kind {
        ListKind::Mission => Command::SetMission(items),
        ListKind::Fence => match fence_zones(&items, g) {
            Ok(zones) => Command::SetFence { zones, items },
            Err(e) => return Err(item_result(&e).1.to_string()),
        },
        ListKind::Rally => match rally_points(&items, g) {
            Ok(points) => Command::SetRally { points, items },
            Err(e) => return Err(item_result(&e).1.to_string()),
        },
    })
}

impl Link {
    pub(super) async fn mission_ack(
        &self,
        r: MavMissionResult,
        t: MavMissionType,
        ts: u8,
        tc: u8,
        to: SocketAddr,
    ) {
        let m = MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: ts,
            target_component: tc,
            mavtype: r,
            mission_type: t,
            opaque_id: 0,
        });
        self.reply(&m, to).await;
    }

    async fn request_item(&self, kind: ListKind, seq: u16, ts: u8, tc: u8, to: SocketAddr) {
        let m = MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: ts,
            target_component: tc,
            mission_type: mission_type(kind.wire()),
        });
        self.reply(&m, to).await;
    }

    /// Replaces a stored list with `items` (empty: clears it).
    async fn store_list(
        &self,
        sim: &SimHandle,
        kind: ListKind,
        items: Vec<MissionItem>,
    ) -> Result<(), String> {
        let home = self.home;
        let to_world = move |lat: f64, lon: f64| home.to_world(lat, lon);
        let g = Geometry {
            home_alt_m: self.home.alt_m,
            max_alt_m: self.max_alt,
            to_world: &to_world,
        };
        let cmd = list_command(kind, items, &g)?;
        sim.command(cmd).await.map_err(|e| super::reject_text(&e))
    }

    /// MISSION_CLEAR_ALL: clears the named list (or all three).
    pub(super) async fn mission_clear(&self, sim: &SimHandle, t: u8) -> MavMissionResult {
        let kinds: Vec<ListKind> = match ListKind::from_wire(t) {
            Some(k) => vec![k],
            None => vec![ListKind::Mission, ListKind::Fence, ListKind::Rally],
        };
        for k in kinds {
            if self.store_list(sim, k, Vec::new()).await.is_err() {
                return MavMissionResult::MAV_MISSION_ERROR;
            }
        }
        MavMissionResult::MAV_MISSION_ACCEPTED
    }

    /// MISSION_COUNT: starts an upload (or clears with count 0).
    pub(super) async fn mission_count(
        &self,
        sim: &SimHandle,
        m: MISSION_COUNT_DATA,
        ss: u8,
        sc: u8,
        from: SocketAddr,
    ) {
        let Some(kind) = ListKind::from_wire(m.mission_type as u8) else {
            self.mission_ack(
                MavMissionResult::MAV_MISSION_UNSUPPORTED,
                m.mission_type,
                ss,
                sc,
                from,
            )
            .await;
            return;
        };
        if m.count == 0 {
            let r = self.mission_clear(sim, kind.wire()).await;
            self.mission_ack(r, m.mission_type, ss, sc, from).await;
            return;
        }
        if m.count > 1000 {
            self.mission_ack(
                MavMissionResult::MAV_MISSION_NO_SPACE,
                m.mission_type,
                ss,
                sc,
                from,
            )
            .await;
            return;
        }
        // an upload in progress belongs to its sender until it completes
        // or times out; the same sender may restart it
        let busy = {
            let mut up = self.lock_upload();
            let busy = up
                .as_ref()
                .is_some_and(|u| (u.peer, u.sys, u.comp) != (from, ss, sc));
            if !busy {
                *up = Some(Upload {
                    kind,
                    peer: from,
                    sys: ss,
                    comp: sc,
                    count: m.count,
                    items: Vec::with_capacity(m.count as usize),
                    last_request: Instant::now(),
                    retries: 0,
                });
            }
            busy
        };
        if busy {
            self.text(
                Severity::Warning,
                "mission upload busy: another client is uploading",
                from,
            )
            .await;
            self.mission_ack(
                MavMissionResult::MAV_MISSION_DENIED,
                m.mission_type,
                ss,
                sc,
                from,
            )
            .await;
            return;
        }
        self.request_item(kind, 0, ss, sc, from).await;
    }

    /// MISSION_ITEM_INT / MISSION_ITEM during an upload.
    pub(super) async fn mission_item(&self, sim: &SimHandle, it: ItemIn, from: SocketAddr) {
        enum Next {
            Request(u16, u8, u8),
            Done(Vec<MissionItem>, u8, u8),
            Fail(MavMissionResult, String, u8, u8),
            Ignore,
        }
        let mut kind = ListKind::Mission;
        let next = {
            let mut up = self.lock_upload();
            match up.as_mut() {
                Some(u) if u.peer == from && it.mission_type == u.kind.wire() => {
                    kind = u.kind;
                    let want = u.items.len() as u16;
                    if it.seq != want {
                        Next::Request(want, u.sys, u.comp)
                    } else {
                        let home = self.home;
                        let to_world = move |lat: f64, lon: f64| home.to_world(lat, lon);
                        let g = Geometry {
                            home_alt_m: self.home.alt_m,
                            max_alt_m: self.max_alt,
                            to_world: &to_world,
                        };
                        match read_item(kind, &it, &g) {
                            Ok(item) => {
                                u.items.push(item);
                                u.last_request = Instant::now();
                                u.retries = 0;
                                if u.items.len() as u16 == u.count {
                                    let (s, c) = (u.sys, u.comp);
                                    let items = std::mem::take(&mut u.items);
                                    *up = None;
                                    Next::Done(items, s, c)
                                } else {
                                    Next::Request(u.items.len() as u16, u.sys, u.comp)
                                }
                            }
                            Err(e) => {
                                let (r, why) = item_result(&e);
                                let (s, c) = (u.sys, u.comp);
                                let why = why.to_string();
                                *up = None;
                                Next::Fail(r, why, s, c)
                            }
                        }
                    }
                }
                _ => Next::Ignore,
            }
        };
        let t = mission_type(kind.wire());
        match next {
            Next::Request(seq, s, c) => self.request_item(kind, seq, s, c, from).await,
            Next::Done(items, s, c) => {
                let r = match self.store_list(sim, kind, items).await {
                    Ok(()) => MavMissionResult::MAV_MISSION_ACCEPTED,
                    Err(why) => {
                        self.text(Severity::Warning, &format!("{kind:?} refused: {why}"), from)
                            .await;
                        if kind == ListKind::Mission {
                            MavMissionResult::MAV_MISSION_DENIED
                        } else {
                            MavMissionResult::MAV_MISSION_INVALID
                        }
                    }
                };
                self.mission_ack(r, t, s, c, from).await;
            }
            Next::Fail(r, why, s, c) => {
                self.text(Severity::Warning, &format!("mission {why}"), from)
                    .await;
                self.mission_ack(r, t, s, c, from).await;
            }
            Next::Ignore => {}
        }
    }

    /// Re-requests a stalled upload item; gives up after 5 tries.
    pub(super) async fn mission_retry(&self) {
        let action = {
            let mut up = self.lock_upload();
            match up.as_mut() {
                Some(u) if u.last_request.elapsed() > Duration::from_millis(1500) => {
                    u.retries += 1;
                    u.last_request = Instant::now();
                    if u.retries > 5 {
                        let r = (u.kind, u.sys, u.comp, u.peer);
                        *up = None;
                        Some(Err(r))
                    } else {
                        Some(Ok((u.kind, u.items.len() as u16, u.sys, u.comp, u.peer)))
                    }
                }
                _ => None,
            }
        };
        match action {
            Some(Ok((k, seq, s, c, to))) => self.request_item(k, seq, s, c, to).await,
            Some(Err((k, s, c, to))) => {
                self.mission_ack(
                    MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                    mission_type(k.wire()),
                    s,
                    c,
                    to,
                )
                .await
            }
            None => {}
        }
    }

    /// MISSION_REQUEST_LIST: the count of the stored list of that type.
    pub(super) async fn mission_list(
        &self,
        sim: &SimHandle,
        t: MavMissionType,
        ss: u8,
        sc: u8,
        from: SocketAddr,
    ) {
        let snap = sim.snapshot();
        let n = match ListKind::from_wire(t as u8) {
            Some(ListKind::Mission) => snap.mission.len(),
            Some(ListKind::Fence) => snap.fence_items.len(),
            Some(ListKind::Rally) => snap.rally_items.len(),
            None => 0,
        } as u16;
        let m = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: n,
            target_system: ss,
            target_component: sc,
            mission_type: t,
            opaque_id: 0,
        });
        self.reply(&m, from).await;
    }

    /// MISSION_REQUEST_INT / MISSION_REQUEST: one stored item.
    pub(super) async fn mission_send_item(
        &self,
        sim: &SimHandle,
        seq: u16,
        t: u8,
        ss: u8,
        sc: u8,
        from: SocketAddr,
    ) {
        let snap = sim.snapshot();
        let list = match ListKind::from_wire(t) {
            Some(ListKind::Mission) => Some(&snap.mission),
            Some(ListKind::Fence) => Some(&snap.fence_items),
            Some(ListKind::Rally) => Some(&snap.rally_items),
            None => None,
        };
        match list.and_then(|l| l.get(seq as usize)) {
            Some(it) => {
                let f = item_frame(
                    self.next_seq(),
                    self.sysid,
                    self.compid,
                    it,
                    t == 0 && seq == snap.mission_seq,
                    ss,
                    sc,
                    t,
                    self.signer().is_some(),
                );
                self.send_to(&self.finish(f), from).await;
            }
            None => {
                self.mission_ack(
                    MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                    mission_type(t),
                    ss,
                    sc,
                    from,
                )
                .await
            }
        }
    }

    /// MISSION_SET_CURRENT: answered with MISSION_CURRENT.
    pub(super) async fn mission_set_current(&self, sim: &SimHandle, seq: u16, from: SocketAddr) {
        if let Err(e) = sim.command(Command::SetMissionCurrent(seq)).await {
            self.text(Severity::Warning, &super::reject_text(&e), from)
                .await;
        }
        let snap = sim.snapshot();
        for m in
            super::telemetry::telemetry(MISSION_CURRENT_DATA::ID, &snap, &self.home, &self.ident())
        {
            self.reply(&m, from).await;
        }
    }
}
