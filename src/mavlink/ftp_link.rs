//! The link's side of MAVLink FTP ([`super::ftp`]): requests in, replies
//! and burst packets out (paced by the telemetry tick), the packed
//! parameter file made from the live list, and COMPONENT_METADATA, which
//! points clients at the parameter metadata in the FTP tree.

use super::ftp::proto::{self, Header, Nak, PackedParam};
use super::ftp::{Requester, Server};
use super::*;
use crate::service::params::ParamKind;

/// Burst packets sent per 5 ms telemetry tick (about 1 MB/s).
pub const FTP_PACKETS_PER_TICK: usize = 20;

impl Link {
    /// Answers one FILE_TRANSFER_PROTOCOL request addressed to us.
    pub(super) async fn ftp_request(
        &self,
        sim: &SimHandle,
        m: &FILE_TRANSFER_PROTOCOL_DATA,
        ss: u8,
        sc: u8,
        from: SocketAddr,
    ) {
        let req = Header::decode(&m.payload);
        let params = if Server::wants_params(&req) {
            Some(self.param_pck(sim, &req).await)
        } else {
            None
        };
        let who = Requester {
            addr: from,
            sysid: ss,
            compid: sc,
        };
        let now = self.clock_now();
        let reply = match self.lock_state().ftp.as_mut() {
            Some(f) => f.handle(&req, who, now, params),
            // no sandbox (FTP off): every file is missing, so clients fall
            // back (QGroundControl to PARAM_REQUEST_LIST) at once
            None => Some(req.nak(Nak::FileNotFound, 0)),
        };
        if let Some(r) = reply {
            self.ftp_send(&r, who).await;
        }
    }

    async fn ftp_send(&self, h: &Header, to: Requester) {
        let m = MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: to.sysid,
            target_component: to.compid,
            payload: h.encode(),
        });
        self.reply(&m, to.addr).await;
    }

    /// The next packets of the burst reads in progress.
    pub(super) async fn ftp_tick(&self, now: Instant) {
        let out = match self.lock_state().ftp.as_mut() {
            Some(f) => f.burst_tick(now, FTP_PACKETS_PER_TICK),
            None => return,
        };
        for (to, h) in out {
            self.ftp_send(&h, to).await;
        }
    }

    /// `@PARAM/param.pck` of the live list (`?withdefaults=1`: with the
    /// defaults that differ from the values).
    async fn param_pck(&self, sim: &SimHandle, req: &Header) -> Vec<u8> {
        let values = sim.param_list().await;
        let with = req.path().to_ascii_lowercase().contains("withdefaults=1");
        let list: Vec<PackedParam> = values
            .iter()
            .map(|v| PackedParam {
                name: v.name,
                int: v.kind == ParamKind::Int,
                value: v.value,
                default: self
                    .param_defaults
                    .iter()
                    .find(|(n, _)| *n == v.name)
                    .map(|(_, d)| *d),
            })
            .collect();
        proto::param_pck(&list, with)
    }

    /// COMPONENT_METADATA: the general metadata file in the FTP tree and
    /// its CRC (None without a sandbox).
    pub(super) fn component_metadata(
        &self,
        snap: &crate::sim::vehicle::Snapshot,
    ) -> Option<MavMessage> {
        let root = self.lock_state().ftp.as_ref()?.root().to_path_buf();
        let bytes = std::fs::read(root.join(super::ftp::GENERAL_METADATA)).ok()?;
        let mut uri = [0u8; 100];
        let u = format!("mftp://{}", super::ftp::GENERAL_METADATA);
        uri[..u.len()].copy_from_slice(u.as_bytes());
        Some(MavMessage::COMPONENT_METADATA(COMPONENT_METADATA_DATA {
            time_boot_ms: (snap.time_s * 1000.0) as u32,
            file_crc: proto::crc32(0, &bytes),
            uri: uri.into(),
        }))
    }
}

/// Writes the component metadata into an FTP tree: the parameter metadata
/// in PX4's `parameters.json` schema, and the general file that points at
/// it with its CRC (what COMPONENT_METADATA names).
pub fn write_component_metadata(
    root: &std::path::Path,
    params_json: &serde_json::Value,
) -> std::io::Result<()> {
    let p = root.join(super::ftp::PARAMETER_METADATA);
    if let Some(d) = p.parent() {
        std::fs::create_dir_all(d)?;
    }
    let params = serde_json::to_vec_pretty(params_json).map_err(std::io::Error::other)?;
    std::fs::write(&p, &params)?;
    let general = serde_json::json!({
        "version": 1,
        "metadataTypes": [{
            "type": 1,
            "uri": format!("mftp://{}", super::ftp::PARAMETER_METADATA),
            "fileCrc": proto::crc32(0, &params),
        }],
    });
    let g = serde_json::to_vec_pretty(&general).map_err(std::io::Error::other)?;
    std::fs::write(root.join(super::ftp::GENERAL_METADATA), g)
}
