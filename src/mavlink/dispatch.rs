//! Inbound: datagrams decoded (signing, filters, bad frames counted),
//! each message dispatched: commands to their ACK, setpoints, sticks,
//! parameters, missions and logs.

use super::*;

/// A message with targets `to` (system, component) is for `us`: 0 is a
/// broadcast in either place.
pub(super) fn addressed_to(to: (u8, u8), us: (u8, u8)) -> bool {
    (to.0 == 0 || to.0 == us.0) && (to.1 == 0 || to.1 == us.1)
}

impl Link {
    pub(super) async fn recv_loop(self: Arc<Self>, sim: SimHandle) {
        let mut buf = vec![0u8; 65_536];
        loop {
            let (n, from) = match self.sock.recv_from(&mut buf).await {
                Ok(x) => x,
                Err(e) => {
                    // ICMP port-unreachable from a silent default target
                    // surfaces here on Linux: not fatal.
                    tracing::debug!(link = self.name, error = %e, "recv error");
                    tokio::time::sleep(Duration::from_millis(1)).await;
                    continue;
                }
            };
            let frames = self.decode_datagram(&buf[..n]);
            if frames.is_empty() {
                continue;
            }
            let identified = frames
                .iter()
                .any(|f| f.message_id() == HEARTBEAT_DATA::ID && peers::identifies(f.payload()));
            self.lock_state()
                .peers
                .heard(from, identified, Instant::now());
            for raw in frames {
                self.stats.rx_frames.fetch_add(1, Ordering::Relaxed);
                self.record(match &raw {
                    MAVLinkMessageRaw::V1(m) => m.raw_bytes(),
                    MAVLinkMessageRaw::V2(m) => m.raw_bytes(),
                });
                self.saw(raw.system_id() as u8, raw.component_id());
                self.handle_frame(&sim, &raw, from).await;
                if let Some(r) = &self.router {
                    r.forward(&self, &raw);
                }
            }
        }
    }

    /// The frames of one datagram that pass CRC and, on a signed link, the
    /// signature checks (at most 64 per datagram); refusals are counted.
    pub(super) fn decode_datagram(&self, bytes: &[u8]) -> Vec<MAVLinkMessageRaw> {
        let mut frames = Vec::new();
        let mut any = false;
        let mut r = mavlink::MavlinkReader::new(bytes);
        let signer = self.signer();
        let now = signer.as_ref().map(|_| signing::wall_timestamp());
        for _ in 0..64 {
            match r.read_any_raw_message::<MavMessage>() {
                Ok(raw) => {
                    any = true;
                    match (&signer, now) {
                        (Some(s), Some(now)) => match s.verify(&raw, now) {
                            Ok(()) => frames.push(raw),
                            Err(e) => {
                                let n = self
                                    .stats
                                    .rx_unauthenticated
                                    .fetch_add(1, Ordering::Relaxed)
                                    + 1;
                                tracing::debug!(link = self.name, why = %e, rx_unauthenticated = n, "frame refused by signing");
                            }
                        },
                        _ => frames.push(raw),
                    }
                }
                Err(mavlink::error::MessageReadError::Io(_)) => break,
                Err(_) => self.bad_frame("undecodable frame"),
            }
        }
        if !any {
            self.bad_frame("datagram without a valid frame");
        }
        frames
    }

    pub(super) fn for_us(&self, ts: u8, tc: u8) -> bool {
        addressed_to((ts, tc), (self.sysid, self.compid))
    }

    pub(super) async fn handle_frame(
        &self,
        sim: &SimHandle,
        raw: &MAVLinkMessageRaw,
        from: SocketAddr,
    ) {
        let src_sys = raw.system_id() as u8;
        let src_comp = raw.component_id();
        let msgid = raw.message_id();
        let signed = signing::is_signed(raw);
        tracing::trace!(link = self.name, msgid, src_sys, src_comp, %from, "frame in");
        let obeyed = self.obeys(src_sys);
        if msgid == COMMAND_LONG_DATA::ID || msgid == COMMAND_INT_DATA::ID {
            if let Some(c) = command::decode_command(msgid, raw.payload()) {
                if self.for_us(c.target_system, c.target_component) {
                    if obeyed || command::is_read_only_command(c.command) {
                        self.handle_command(sim, c, src_sys, src_comp, from).await;
                    } else {
                        self.filtered(msgid, src_sys);
                        let why = format!("system {src_sys} may not command (command_sysids)");
                        self.ack(
                            c.command,
                            (AckResult::Denied, Some(why)),
                            src_sys,
                            src_comp,
                            from,
                        )
                        .await;
                    }
                }
            }
            return;
        }
        if !obeyed && command::is_state_changing(msgid) {
            self.filtered(msgid, src_sys);
            self.refuse_filtered(msgid, raw.payload(), src_sys, src_comp, from)
                .await;
            return;
        }
        if let Some((ts, tc, t)) = mission::raw_mission_type(msgid, raw.payload()) {
            if !mission::known_mission_type(t) {
                if self.for_us(ts, tc) {
                    let f = mission::ack_frame(
                        self.next_seq(),
                        self.sysid,
                        self.compid,
                        MavMissionResult::MAV_MISSION_UNSUPPORTED as u8,
                        t,
                        src_sys,
                        src_comp,
                        self.signer().is_some(),
                    );
                    self.send_to(&self.finish(f), from).await;
                }
                return;
            }
        }
        if msgid == MISSION_ITEM_INT_DATA::ID || msgid == MISSION_ITEM_DATA::ID {
            if let Some(it) = mission::decode_item(msgid, raw.payload()) {
                if self.for_us(it.target_system, it.target_component) {
                    self.mission_item(sim, it, from).await;
                }
            }
            return;
        }
        if msgid == HEARTBEAT_DATA::ID && raw.payload().get(4) == Some(&6) {
            // a ground station (MAV_TYPE_GCS) is alive: the data-link
            // failsafe hears of it at most twice a second, however many send
            let due = {
                let mut last = match self.last_gcs_forward.lock() {
                    Ok(g) => g,
                    Err(p) => p.into_inner(),
                };
                let now = Instant::now();
                let due = last.is_none_or(|t| now.duration_since(t) >= Duration::from_millis(500));
                if due {
                    *last = Some(now);
                }
                due
            };
            if due {
                let _ = sim
                    .command(crate::sim::vehicle::Command::GroundStationAlive)
                    .await;
            }
            return;
        }
        if msgid == PARAM_SET_DATA::ID {
            // raw: a param_type outside MAV_PARAM_TYPE must still be answered
            let m = params::decode_param_set(raw.payload());
            if self.for_us(m.target_system, m.target_component) {
                self.param_set(sim, m, src_sys, src_comp, from).await;
            }
            return;
        }
        let msg = match MavMessage::parse(MavlinkVersion::V2, msgid, raw.payload()) {
            Ok(m) => m,
            Err(_) => {
                self.bad_frame("payload does not parse");
                return;
            }
        };
        match msg {
            MavMessage::LOG_REQUEST_LIST(m) if self.for_us(m.target_system, m.target_component) => {
                self.log_list(m.start, m.end, from).await;
            }
            MavMessage::LOG_REQUEST_DATA(m) if self.for_us(m.target_system, m.target_component) => {
                self.log_request_data(m.id, m.ofs, m.count, from).await;
            }
            MavMessage::LOG_REQUEST_END(m) if self.for_us(m.target_system, m.target_component) => {
                self.log_request_end(from);
            }
            MavMessage::LOG_ERASE(m) if self.for_us(m.target_system, m.target_component) => {
                self.log_erase();
            }
            MavMessage::PARAM_REQUEST_LIST(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.param_list_request(sim, from).await;
            }
            MavMessage::PARAM_REQUEST_READ(m) => {
                if !self.for_us(m.target_system, m.target_component) {
                    return;
                }
                let p = if m.param_index >= 0 {
                    sim.param_by_index(m.param_index as usize).await
                } else {
                    sim.param_by_name(&params::param_name(&m.param_id[..]))
                        .await
                };
                match p {
                    Some(p) => self.reply(&params::param_value_msg(&p), from).await,
                    None => {
                        let e = params::param_error(
                            m.param_index,
                            &m.param_id[..],
                            MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
                            src_sys,
                            src_comp,
                        );
                        self.reply(&e, from).await;
                    }
                }
            }
            MavMessage::SET_MODE(m) => {
                if m.target_system != self.sysid && m.target_system != 0 {
                    return;
                }
                let main = (m.custom_mode >> 16) & 0xff;
                let sub = m.custom_mode >> 24;
                let result = match modes::mode_from_px4(main, sub) {
                    Some(mode) => ack_of(
                        sim.command(crate::sim::vehicle::Command::SetMode(mode))
                            .await,
                    ),
                    None => (
                        AckResult::Denied,
                        Some(format!("mode {main}/{sub} not supported")),
                    ),
                };
                self.ack(176, result, src_sys, src_comp, from).await;
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) => {
                if !self.for_us(m.target_system, m.target_component) {
                    return;
                }
                let snap = sim.snapshot();
                let r = setpoint::setpoint_local(&m, &snap);
                self.apply_setpoint(sim, r, from).await;
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m) => {
                if !self.for_us(m.target_system, m.target_component) {
                    return;
                }
                let snap = sim.snapshot();
                let r = setpoint::setpoint_global(&m, &snap, &self.home);
                self.apply_setpoint(sim, r, from).await;
            }
            MavMessage::SET_ATTITUDE_TARGET(m) => {
                if !self.for_us(m.target_system, m.target_component) {
                    return;
                }
                let r = setpoint::attitude_target(&m);
                self.apply_setpoint(sim, r, from).await;
            }
            MavMessage::FOLLOW_TARGET(m) => {
                // PX4 takes it from any sender (it has no target fields)
                if let Some(c) = setpoint::follow_target(&m, &self.home) {
                    if let Err(e) = sim.command(c).await {
                        tracing::debug!(link = self.name, ?e, "follow target refused");
                    }
                }
            }
            MavMessage::MANUAL_CONTROL(m) => {
                if m.target != self.sysid {
                    return;
                }
                let s = setpoint::sticks(&m);
                if let Err(e) = sim.command(crate::sim::vehicle::Command::Sticks(s)).await {
                    tracing::debug!(link = self.name, ?e, "sticks refused");
                }
            }
            MavMessage::PING(m) if m.target_system == 0 && m.target_component == 0 => {
                let r = MavMessage::PING(PING_DATA {
                    time_usec: m.time_usec,
                    seq: m.seq,
                    target_system: src_sys,
                    target_component: src_comp,
                });
                self.reply(&r, from).await;
            }
            MavMessage::TIMESYNC(m) if m.tc1 == 0 => {
                let now = sim.snapshot().time_s;
                let r = MavMessage::TIMESYNC(TIMESYNC_DATA {
                    tc1: ((now * 1e9) as i64).max(1), // 0 would mean "request"
                    ts1: m.ts1,
                    target_system: src_sys,
                    target_component: src_comp,
                });
                self.reply(&r, from).await;
            }
            MavMessage::MISSION_REQUEST_LIST(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.mission_list(sim, m.mission_type, src_sys, src_comp, from)
                    .await;
            }
            MavMessage::MISSION_COUNT(m) if self.for_us(m.target_system, m.target_component) => {
                self.mission_count(sim, m, src_sys, src_comp, from).await;
            }
            MavMessage::MISSION_REQUEST_INT(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.mission_send_item(sim, m.seq, m.mission_type as u8, src_sys, src_comp, from)
                    .await;
            }
            MavMessage::MISSION_REQUEST(m) if self.for_us(m.target_system, m.target_component) => {
                self.mission_send_item(sim, m.seq, m.mission_type as u8, src_sys, src_comp, from)
                    .await;
            }
            MavMessage::MISSION_SET_CURRENT(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.mission_set_current(sim, m.seq, from).await;
            }
            MavMessage::MISSION_CLEAR_ALL(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                let r = self.mission_clear(sim, m.mission_type as u8).await;
                self.mission_ack(r, m.mission_type, src_sys, src_comp, from)
                    .await;
            }
            MavMessage::SETUP_SIGNING(m) if self.for_us(m.target_system, m.target_component) => {
                self.setup_signing(sim, &m, signed, from).await;
            }
            MavMessage::FILE_TRANSFER_PROTOCOL(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.ftp_request(sim, &m, src_sys, src_comp, from).await;
            }
            _ => {}
        }
    }

    /// Answers a state-changing message from a system outside
    /// `command_sysids` where the protocol has an answer.
    pub(super) async fn refuse_filtered(
        &self,
        msgid: u32,
        payload: &[u8],
        ss: u8,
        sc: u8,
        from: SocketAddr,
    ) {
        if msgid == PARAM_SET_DATA::ID {
            let m = params::decode_param_set(payload);
            if self.for_us(m.target_system, m.target_component) {
                let e = params::param_error(
                    -1,
                    &m.param_id,
                    MavParamError::MAV_PARAM_ERROR_PERMISSION_DENIED,
                    ss,
                    sc,
                );
                self.reply(&e, from).await;
            }
        } else if msgid == SET_MODE_DATA::ID {
            self.ack(
                176,
                (
                    AckResult::Denied,
                    Some(format!(
                        "mode changes from system {ss} refused (service.command_sysids)"
                    )),
                ),
                ss,
                sc,
                from,
            )
            .await;
        } else if let Some((ts, tc, t)) = mission::raw_mission_type(msgid, payload) {
            let item = msgid == MISSION_ITEM_DATA::ID || msgid == MISSION_ITEM_INT_DATA::ID;
            if self.for_us(ts, tc) && !item {
                let f = mission::ack_frame(
                    self.next_seq(),
                    self.sysid,
                    self.compid,
                    MavMissionResult::MAV_MISSION_DENIED as u8,
                    t,
                    ss,
                    sc,
                    self.signer().is_some(),
                );
                self.send_to(&self.finish(f), from).await;
            }
        }
        // setpoints and mission items are dropped silently (counted):
        // they stream at 20 Hz and an answer to each would be a flood
    }

    pub(super) async fn apply_setpoint(
        &self,
        sim: &SimHandle,
        r: Result<crate::sim::vehicle::Command, String>,
        from: SocketAddr,
    ) {
        let why = match r {
            Ok(c) => match sim.command(c).await {
                Ok(()) => return,
                Err(e) => reject_text(&e),
            },
            Err(e) => e,
        };
        self.text(crate::sim::vehicle::Severity::Warning, &why, from)
            .await;
    }

    pub(crate) async fn text(
        &self,
        sev: crate::sim::vehicle::Severity,
        text: &str,
        to: SocketAddr,
    ) {
        for m in telemetry::statustext(sev, text) {
            self.reply(&m, to).await;
        }
    }

    pub(super) async fn handle_command(
        &self,
        sim: &SimHandle,
        c: command::CommandIn,
        ss: u8,
        sc: u8,
        from: SocketAddr,
    ) {
        let snap = sim.snapshot();
        tracing::debug!(link = self.name, command = c.command, params = ?c.params, int = ?c.int, "command in");
        let action = command::command_action(&c, &snap, &self.home);
        let mut then_send: Option<u32> = None;
        let mut then_meta: Option<MavMessage> = None;
        let result = match action {
            Action::Ack(r, why) => (r, why),
            Action::Vehicle(cmd) => ack_of(sim.command(cmd).await),
            Action::Vehicles(cmds) => {
                let mut r = Ok(());
                for cmd in cmds {
                    r = sim.command(cmd).await;
                    if r.is_err() {
                        break;
                    }
                }
                ack_of(r)
            }
            Action::Fault { motor, lost } => ack_of(sim.fault(motor, lost).await),
            Action::Storage(op) => self.storage(sim, op).await,
            Action::Mission(seq) => {
                use crate::sim::vehicle::{Command, FlightMode};
                match sim.command(Command::SetMissionCurrent(seq)).await {
                    Ok(()) => ack_of(sim.command(Command::SetMode(FlightMode::Mission)).await),
                    Err(e) => ack_of(Err(e)),
                }
            }
            Action::Interval(id, iv) => {
                if self.set_interval(id, iv) {
                    (AckResult::Accepted, None)
                } else {
                    (
                        AckResult::Unsupported,
                        Some(format!("message {id} cannot be streamed")),
                    )
                }
            }
            Action::Request(id) if id == COMPONENT_METADATA_DATA::ID => {
                match self.component_metadata(&snap) {
                    Some(m) => {
                        then_meta = Some(m);
                        (AckResult::Accepted, None)
                    }
                    None => (AckResult::Unsupported, None),
                }
            }
            Action::Request(id) => {
                if STREAMS.iter().any(|(s, _)| *s == id) {
                    then_send = Some(id);
                    (AckResult::Accepted, None)
                } else {
                    (AckResult::Unsupported, None)
                }
            }
        };
        self.ack(c.command, result, ss, sc, from).await;
        if let Some(m) = then_meta {
            self.reply(&m, from).await;
        }
        if let Some(id) = then_send {
            let snap = sim.snapshot();
            for m in self.messages(id, &snap) {
                self.reply(&m, from).await;
            }
        }
    }

    /// Whether `sysid` may change the vehicle's state (`command_sysids`).
    pub(super) fn obeys(&self, sysid: u8) -> bool {
        self.command_sysids.is_empty() || self.command_sysids.contains(&sysid)
    }

    pub(super) fn filtered(&self, msgid: u32, sysid: u8) {
        let n = self.stats.rx_filtered.fetch_add(1, Ordering::Relaxed) + 1;
        tracing::debug!(
            link = self.name,
            msgid,
            sysid,
            rx_filtered = n,
            "sender not in command_sysids"
        );
    }

    /// Counts and skips a bad input frame.
    pub(super) fn bad_frame(&self, why: &str) {
        let bad = self.stats.rx_bad.fetch_add(1, Ordering::Relaxed) + 1;
        let good = self.stats.rx_frames.load(Ordering::Relaxed);
        tracing::debug!(
            link = self.name,
            rx_bad = bad,
            rx_frames = good,
            why,
            "bad frame skipped"
        );
    }

    pub(crate) async fn send_to(&self, bytes: &[u8], to: SocketAddr) {
        if self.sock.send_to(bytes, to).await.is_err() {
            let n = self.stats.tx_errors.fetch_add(1, Ordering::Relaxed) + 1;
            tracing::debug!(link = self.name, %to, tx_errors = n, "send failed");
        }
    }

    pub(crate) async fn reply(&self, m: &MavMessage, to: SocketAddr) {
        let b = self.encode(m);
        self.send_to(&b, to).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn broadcasts_and_our_own_address_are_for_us() {
        assert!(addressed_to((0, 0), (1, 1)));
        assert!(addressed_to((1, 0), (1, 1)));
        assert!(addressed_to((1, 1), (1, 1)));
        assert!(!addressed_to((2, 1), (1, 1)), "another vehicle");
        assert!(!addressed_to((1, 190), (1, 1)), "another component");
    }
}
