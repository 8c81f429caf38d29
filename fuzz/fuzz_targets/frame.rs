//! A datagram as the link receives it: frame parsing (MAVLink 1 and 2),
//! signature checks on a signed link, typed parsing and the raw decoders.
#![no_main]
use fuzzy_lqr_sitl::mavlink::{command, mission, params, signing::Signer};
use libfuzzer_sys::fuzz_target;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavlinkVersion, Message};

fuzz_target!(|data: &[u8]| {
    let signer = Signer::new([7; 32], 0, data.first().is_some_and(|b| b & 1 == 1));
    let mut r = mavlink::MavlinkReader::new(data);
    for _ in 0..64 {
        let Ok(raw) = r.read_any_raw_message::<MavMessage>() else {
            break;
        };
        let _ = signer.verify(&raw, 37_600_000_000_000);
        let id = raw.message_id();
        let p = raw.payload();
        let _ = MavMessage::parse(MavlinkVersion::V2, id, p);
        let _ = command::decode_command(id, p);
        let _ = mission::decode_item(id, p);
        let _ = mission::raw_mission_type(id, p);
        if id == 23 {
            let m = params::decode_param_set(p);
            let _ = params::param_name(&m.param_id);
        }
        let _ = fuzzy_lqr_sitl::mavlink::peers::identifies(p);
    }
});
