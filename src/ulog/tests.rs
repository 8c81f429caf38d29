use super::format::*;
use super::*;
use crate::config::{UlogConfig, UlogMode};

/// A reader of the messages a writer produced: (type, payload) in order,
/// stopping at the last whole one, as pyulog does with a cut file.
fn messages(b: &[u8]) -> Vec<(u8, Vec<u8>)> {
    assert_eq!(&b[..7], &MAGIC);
    let mut i = 16;
    let mut out = Vec::new();
    while i + 3 <= b.len() {
        let n = u16::from_le_bytes([b[i], b[i + 1]]) as usize;
        if i + 3 + n > b.len() {
            break;
        }
        out.push((b[i + 2], b[i + 3..i + 3 + n].to_vec()));
        i += 3 + n;
    }
    out
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flqr-ulog-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn home() -> Home {
    Home {
        lat_deg: 47.397742,
        lon_deg: 8.545594,
        alt_m: 488.0,
    }
}

#[test]
fn a_flight_is_logged_from_arming_to_disarming_in_pxs_layout() {
    use crate::sim::vehicle::{Command, Vehicle};
    let d = tmp("flight");
    let cfg = crate::config::Config::default();
    let ulog = Ulog::new(
        &d,
        &UlogConfig {
            mode: UlogMode::Armed,
            max_file_mb: 64.0,
            max_files: 5,
        },
        home(),
        std::sync::Arc::new(vec![("MPC_XY_CRUISE", 4.0)]),
    )
    .unwrap();
    let mut v = Vehicle::new(&cfg, crate::sim::vehicle::options_from_config(&cfg)).unwrap();
    let p = crate::service::params::ParamState::new(&cfg, 1);
    let params = p.list(&v);
    for _ in 0..100 {
        v.step();
        ulog.tick(&v.snapshot(), &params, &[]);
    }
    assert!(ulog.list().is_empty(), "logged before arming");
    v.apply(Command::Arm { force: false }).unwrap();
    v.apply(Command::Takeoff {
        altitude_m: Some(3.0),
    })
    .unwrap();
    for k in 0..(4.0 / v.dt()) as usize {
        v.step();
        let texts = if k == 10 {
            vec![(4u8, "a warning".to_string())]
        } else {
            vec![]
        };
        ulog.tick(&v.snapshot(), &params, &texts);
    }
    v.apply(Command::Disarm { force: true }).unwrap();
    v.step();
    ulog.tick(&v.snapshot(), &params, &[]);
    let logs = ulog.list();
    assert_eq!(logs.len(), 1);
    let path = &logs[0].path;
    // /fs/microsd/log/YYYY-MM-DD/HH_MM_SS.ulg
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let day = path
        .parent()
        .unwrap()
        .file_name()
        .unwrap()
        .to_string_lossy()
        .to_string();
    assert!(
        name.ends_with(".ulg") && name.len() >= 12 && &name[2..3] == "_",
        "{name}"
    );
    assert!(day.len() == 10 && &day[4..5] == "-", "{day}");
    let b = std::fs::read(path).unwrap();
    let m = messages(&b);
    assert_eq!(m[0].0, b'B');
    let first_a = m.iter().position(|(t, _)| *t == b'A').unwrap();
    // every format and parameter before the first subscription
    assert!(m[..first_a]
        .iter()
        .all(|(t, _)| matches!(t, b'B' | b'I' | b'F' | b'P' | b'Q' | b'M')));
    // compat flag: defaults present; the changed one has its default
    assert_eq!(m[0].1[0], 1);
    let q: Vec<&Vec<u8>> = m
        .iter()
        .filter(|(t, _)| *t == b'Q')
        .map(|(_, p)| p)
        .collect();
    assert_eq!(q.len(), 1);
    assert!(String::from_utf8_lossy(q[0]).contains("float MPC_XY_CRUISE"));
    assert_eq!(&q[0][q[0].len() - 4..], &4.0f32.to_le_bytes());
    assert_eq!(m.iter().filter(|(t, _)| *t == b'M').count(), 2);
    assert_eq!(
        m.iter().filter(|(t, _)| *t == b'F').count(),
        topics::TOPICS.len()
    );
    assert_eq!(m.iter().filter(|(t, _)| *t == b'P').count(), params.len());
    // data: each record the size its format says, timestamps rising per topic
    let mut last = vec![0u64; topics::TOPICS.len()];
    let mut n = vec![0usize; topics::TOPICS.len()];
    for (t, p) in &m {
        if *t == b'D' {
            let id = u16::from_le_bytes([p[0], p[1]]) as usize;
            assert_eq!(p.len() - 2, topics::TOPICS[id].data_size());
            let ts = u64::from_le_bytes(p[2..10].try_into().unwrap());
            assert!(ts >= last[id]);
            last[id] = ts;
            n[id] += 1;
        }
    }
    // 50 Hz over the 4 s flight
    assert!(n.iter().all(|k| (195..=210).contains(k)), "{n:?}");
    let logged: Vec<String> = m
        .iter()
        .filter(|(t, _)| *t == b'L')
        .map(|(_, p)| String::from_utf8_lossy(&p[9..]).to_string())
        .collect();
    assert!(logged.contains(&"a warning".to_string()), "{logged:?}");
    assert!(m.iter().filter(|(t, _)| *t == b'S').count() >= 7);
    // a cut file still reads to its last whole message
    let cut = &b[..b.len() - 5];
    assert_eq!(messages(cut).len(), m.len() - 1);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn full_files_continue_in_new_ones_and_the_oldest_go() {
    let d = tmp("rotate");
    let cfg = crate::config::Config::default();
    let ulog = Ulog::new(
        &d,
        &UlogConfig {
            mode: UlogMode::Run,
            max_file_mb: 0.05,
            max_files: 3,
        },
        home(),
        std::sync::Arc::new(vec![("MPC_XY_CRUISE", 4.0)]),
    )
    .unwrap();
    let mut v =
        crate::sim::vehicle::Vehicle::new(&cfg, crate::sim::vehicle::options_from_config(&cfg))
            .unwrap();
    for _ in 0..(30.0 / v.dt()) as usize {
        v.step();
        ulog.tick(&v.snapshot(), &[], &[]);
    }
    ulog.close();
    let logs = ulog.list();
    assert_eq!(logs.len(), 3, "{logs:?}");
    for l in &logs {
        assert!(l.size < 60_000 && l.size > 40_000, "{l:?}");
        assert_eq!(&std::fs::read(&l.path).unwrap()[..7], &MAGIC);
    }
    assert_eq!(ulog.erase(), 3);
    let _ = std::fs::remove_dir_all(&d);
}
