//! The house rules, checked on the source tree: protocol numbers by name,
//! and the layering (no module imports one above it).

use num_traits::FromPrimitive;
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn sources() -> Vec<(String, String)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&root, &mut files);
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let rel = p
                .strip_prefix(&root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            (rel, std::fs::read_to_string(&p).unwrap())
        })
        .collect()
}

/// Match arms whose pattern is bare integers that are MAV_CMD values.
fn bare_command_arms(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let Some((pat, _)) = t.split_once(" =>") else {
            continue;
        };
        let toks: Vec<&str> = pat.split('|').map(str::trim).collect();
        if toks.is_empty()
            || !toks
                .iter()
                .all(|x| !x.is_empty() && x.bytes().all(|b| b.is_ascii_digit()))
        {
            continue;
        }
        let is_cmd = toks.iter().any(|x| {
            x.parse::<u32>()
                .ok()
                .and_then(mavlink::dialects::common::MavCmd::from_u32)
                .is_some()
        });
        if is_cmd {
            out.push((i + 1, line.to_string()));
        }
    }
    out
}

#[test]
fn no_bare_command_numbers_in_match_arms() {
    let mut found = Vec::new();
    for (name, text) in sources() {
        // the explorer's generator matches on weight buckets, not on commands
        if name == "explore/generate.rs" {
            continue;
        }
        for (line, arm) in bare_command_arms(&text) {
            found.push(format!("src/{name}:{line}: {}", arm.trim()));
        }
    }
    assert!(
        found.is_empty(),
        "bare MAV_CMD numbers:\n{}",
        found.join("\n")
    );
    // and the check sees one
    assert_eq!(bare_command_arms("        400 => {\n").len(), 1);
    assert!(bare_command_arms("        MAV_CMD_NAV_TAKEOFF => {\n").is_empty());
}

/// Layers, lowest first: a module may import its own layer and those below.
const LAYERS: &[&[&str]] = &[
    &["config"],
    &["model"],
    &["control"],
    &["world", "autopilot"],
    &["sim"],
    &["report", "campaign", "service"],
    &["mavlink", "tlog", "ulog", "state", "dashboard", "explore"],
    &["app", "cli"],
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// `use crate::` lines (before any test module) that import from a higher layer.
fn inversions(files: &[(String, String)]) -> Vec<String> {
    let mut out = Vec::new();
    for (name, text) in files {
        // test modules may reach up (they build whole vehicles)
        if name.ends_with("/tests.rs") {
            continue;
        }
        let module = name.split(['/', '.']).next().unwrap_or("");
        let Some(own) = layer(module) else { continue };
        for (i, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("#[cfg(test)]") {
                break;
            }
            let t = line.trim_start();
            let Some(rest) = t
                .strip_prefix("use crate::")
                .or_else(|| t.strip_prefix("pub use crate::"))
            else {
                continue;
            };
            let target = rest.split([':', ';', '{']).next().unwrap_or("");
            if let Some(l) = layer(target) {
                if l > own {
                    out.push(format!("src/{name}:{}: {module} imports {target}", i + 1));
                }
            }
        }
    }
    out
}

#[test]
fn no_module_imports_a_higher_layer() {
    let src = sources();
    let modules: Vec<&str> = src
        .iter()
        .map(|(n, _)| n.split(['/', '.']).next().unwrap())
        .filter(|m| !matches!(*m, "lib" | "main"))
        .collect();
    for m in &modules {
        assert!(layer(m).is_some(), "module {m} has no layer in LAYERS");
    }
    let bad = inversions(&src);
    assert!(bad.is_empty(), "layering broken:\n{}", bad.join("\n"));
}

#[test]
fn the_layer_check_catches_an_inverted_import() {
    let files = vec![
        (
            "model/mod.rs".to_string(),
            "use crate::config::Config;\n".to_string(),
        ),
        (
            "control/lqr.rs".to_string(),
            "use crate::model::Plant;\nuse crate::sim::vehicle::Vehicle;\n".to_string(),
        ),
        (
            "world/mod.rs".to_string(),
            "use crate::config::Config;\n#[cfg(test)]\nmod tests { use crate::app::X; }\n"
                .to_string(),
        ),
    ];
    let bad = inversions(&files);
    assert_eq!(
        bad,
        vec!["src/control/lqr.rs:2: control imports sim".to_string()]
    );
}

#[test]
fn the_books_parameter_chapter_is_generated_from_the_declarations() {
    use fuzzy_lqr_sitl::config::{load_with, Defaults};
    use fuzzy_lqr_sitl::service::params::{markdown, metadata};
    let cfg = load_with(Defaults::serve(), None, &[]).unwrap();
    let table = markdown(&metadata(&cfg).unwrap());
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs/parameters.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let (begin, end) = (
        "<!-- params:begin (generated: do not edit by hand) -->\n",
        "<!-- params:end -->",
    );
    let a = text.find(begin).expect("no params:begin marker") + begin.len();
    let b = text[a..].find(end).expect("no params:end marker") + a;
    if std::env::var("FLQR_BLESS").is_ok_and(|v| v == "1") {
        let new = format!("{}{}{}", &text[..a], table, &text[b..]);
        std::fs::write(&path, new).unwrap();
        return;
    }
    assert_eq!(
        &text[a..b],
        table,
        "docs/parameters.md is stale: FLQR_BLESS=1 cargo test --release --test house rewrites it"
    );
}

#[test]
fn the_parameter_metadata_is_px4s_format_and_matches_the_live_list() {
    use fuzzy_lqr_sitl::config::{load_with, Defaults};
    use fuzzy_lqr_sitl::service::params::{metadata, px4_json, ParamState};
    use fuzzy_lqr_sitl::sim::vehicle::{options_from_config, Vehicle};
    let cfg = load_with(Defaults::serve(), None, &[]).unwrap();
    let j = px4_json(&metadata(&cfg).unwrap());
    assert_eq!(j["version"], 1);
    let list = j["parameters"].as_array().unwrap();
    let v = Vehicle::new(&cfg, options_from_config(&cfg)).unwrap();
    let live = ParamState::new(&cfg, 1).list(&v);
    assert_eq!(list.len(), live.len());
    assert_eq!(list.len(), fuzzy_lqr_sitl::service::params::count());
    for (m, p) in list.iter().zip(&live) {
        assert_eq!(m["name"], p.name);
        assert_eq!(m["default"].as_f64().unwrap(), p.value, "{}", p.name);
        let ty = m["type"].as_str().unwrap();
        assert!(ty == "Int32" || ty == "Float", "{ty}");
        assert!(m["min"].as_f64().unwrap() <= m["max"].as_f64().unwrap());
        assert!(!m["shortDesc"].as_str().unwrap().is_empty(), "{}", p.name);
    }
}
