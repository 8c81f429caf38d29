//! Config files, `--set` overrides and campaign spec files: an error or a
//! validated config (spec), never a panic, and errors stay short.
#![no_main]
use fuzzy_lqr_sitl::config;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // the first line is a --set, the rest a config file
    let (set, file) = text.split_once('\n').unwrap_or((text, "{}"));
    let sets = vec![set.to_string()];
    // the file as a campaign spec: conditions sampled when it is valid
    // (capped, so a valid spec of a million conditions stays quick)
    match fuzzy_lqr_sitl::campaign::spec::Spec::from_json("fuzz.json", file) {
        Ok(s) => {
            assert!(s.validate().is_ok());
            if s.conditions <= 2_000 {
                let cs = s.conditions(1.4);
                assert_eq!(cs.len(), s.conditions as usize);
            }
        }
        Err(e) => assert!(e.to_string().len() < 2_000),
    }
    for r in [
        config::load_str(Some(("fuzz.json", file)), &[]),
        config::load_str(None, &sets),
        config::load_str_for(config::Airframe::X500, Some(("fuzz.json", file)), &sets),
    ] {
        match r {
            Ok(cfg) => assert!(cfg.validate().is_ok()),
            Err(e) => assert!(
                e.to_string().len() < 2_000,
                "error of {} bytes",
                e.to_string().len()
            ),
        }
    }
});
