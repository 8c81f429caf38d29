//! Replies: frames encoded (signed where the link signs), recorded in the
//! flight log and sent to a peer or every peer; COMMAND_ACK and events.

use super::*;

impl Link {
    /// One outgoing frame (recorded in the flight log once, however many
    /// peers it goes to).
    pub(super) fn encode(&self, m: &MavMessage) -> Vec<u8> {
        let f = frame::encode_signed(
            self.next_seq(),
            self.sysid,
            self.compid,
            m,
            self.signer().as_deref(),
        );
        self.record(&f);
        f
    }

    /// Signs a hand-built frame when this link signs (and records it).
    pub(crate) fn finish(&self, frame: Vec<u8>) -> Vec<u8> {
        let f = match self.signer() {
            Some(s) => s.sign_bytes(&frame, signing::wall_timestamp()),
            None => frame,
        };
        self.record(&f);
        f
    }

    pub(super) fn record(&self, frame: &[u8]) {
        if let Some(t) = &self.tlog {
            t.record(frame);
        }
    }

    pub(super) async fn broadcast(&self, m: &MavMessage) {
        let b = self.encode(m);
        for t in self.targets(m.message_id()) {
            self.send_to(&b, t).await;
        }
    }

    /// One event of the simulation on the wire: MISSION_ITEM_REACHED (with
    /// MISSION_CURRENT) and the STATUSTEXT chunks.
    pub(super) async fn send_event(&self, sim: &SimHandle, e: crate::sim::vehicle::Event) {
        if let Some(seq) = e.reached {
            let m = MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq });
            self.broadcast(&m).await;
            let s = sim.snapshot();
            for m in telemetry::telemetry(MISSION_CURRENT_DATA::ID, &s, &self.home, &self.ident()) {
                self.broadcast(&m).await;
            }
        }
        if e.text.is_empty() {
            return;
        }
        for m in telemetry::statustext(e.severity, &e.text) {
            self.broadcast(&m).await;
        }
    }

    pub(super) async fn ack(
        &self,
        cmd: u16,
        r: (AckResult, Option<String>),
        ts: u8,
        tc: u8,
        to: SocketAddr,
    ) {
        let f = command::command_ack_frame(
            self.next_seq(),
            self.sysid,
            self.compid,
            cmd,
            r.0,
            ts,
            tc,
            self.signer().is_some(),
        );
        self.send_to(&self.finish(f), to).await;
        if let Some(text) = r.1 {
            let sev = if r.0 == AckResult::Accepted {
                crate::sim::vehicle::Severity::Info
            } else {
                crate::sim::vehicle::Severity::Warning
            };
            self.text(sev, &text, to).await;
        }
    }
}

pub(crate) fn reject_text(r: &crate::sim::vehicle::Reject) -> String {
    r.text().to_string()
}

pub(super) fn ack_of(r: Result<(), crate::sim::vehicle::Reject>) -> (AckResult, Option<String>) {
    use crate::sim::vehicle::Reject;
    match r {
        Ok(()) => (AckResult::Accepted, None),
        Err(Reject::Denied(s)) => (AckResult::Denied, Some(s)),
        Err(Reject::Failed(s)) => (AckResult::Failed, Some(s)),
        Err(Reject::Temporarily(s)) => (AckResult::TemporarilyRejected, Some(s)),
        Err(Reject::Cancelled(s)) => (AckResult::Cancelled, Some(s)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::vehicle::Reject;

    #[test]
    fn every_answer_maps_to_its_result_and_keeps_the_reason() {
        assert_eq!(ack_of(Ok(())), (AckResult::Accepted, None));
        for (r, want) in [
            (Reject::Denied("d".into()), AckResult::Denied),
            (Reject::Failed("f".into()), AckResult::Failed),
            (
                Reject::Temporarily("t".into()),
                AckResult::TemporarilyRejected,
            ),
            (Reject::Cancelled("c".into()), AckResult::Cancelled),
        ] {
            let text = reject_text(&r);
            assert_eq!(ack_of(Err(r)), (want, Some(text)));
        }
    }
}
