//! Config files and `--set` overrides: an error or a validated config,
//! never a panic, and errors stay short.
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
