use super::proto::{op, Header, Nak};
use super::*;

fn who(sysid: u8) -> Requester {
    Requester {
        addr: "127.0.0.1:14550".parse().unwrap(),
        sysid,
        compid: 190,
    }
}

fn req(seq: u16, opcode: u8, session: u8, offset: u32, data: &[u8]) -> Header {
    Header {
        seq,
        session,
        opcode,
        size: data.len() as u8,
        req_opcode: 0,
        burst_complete: 0,
        offset,
        data: data.to_vec(),
    }
}

fn sandbox(tag: &str) -> (PathBuf, Server) {
    let d = std::env::temp_dir().join(format!("flqr-ftp-{tag}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    let s = Server::new(&d).unwrap();
    (d, s)
}

fn nak(h: &Header) -> Option<u8> {
    (h.opcode == op::NAK).then(|| h.data[0])
}

#[test]
fn traversal_absolute_paths_and_symlinks_out_are_refused() {
    let (d, mut s) = sandbox("trav");
    let outside = std::env::temp_dir().join(format!("flqr-ftp-outside-{}", std::process::id()));
    fs::create_dir_all(&outside).unwrap();
    fs::write(outside.join("secret"), b"key").unwrap();
    std::os::unix::fs::symlink(&outside, d.join("fs/microsd/out")).unwrap();
    std::os::unix::fs::symlink(outside.join("secret"), d.join("fs/microsd/link")).unwrap();
    let now = Instant::now();
    for (i, path) in [
        "../secret",
        "/fs/microsd/../../secret",
        "fs/microsd/log/../../../../etc/passwd",
        "/fs/microsd/out/secret",
        "/fs/microsd/link",
    ]
    .iter()
    .enumerate()
    {
        for opcode in [
            op::OPEN_FILE_RO,
            op::LIST_DIRECTORY,
            op::CALC_FILE_CRC32,
            op::REMOVE_FILE,
        ] {
            let r = s
                .handle(
                    &req(i as u16 * 10, opcode, 0, 0, path.as_bytes()),
                    who(1),
                    now,
                    None,
                )
                .unwrap();
            assert_eq!(
                nak(&r),
                Some(Nak::FileProtected as u8),
                "{path} op {opcode}"
            );
        }
    }
    // an absolute path means the sandbox's root, not the host's
    let r = s
        .handle(
            &req(100, op::OPEN_FILE_RO, 0, 0, b"/etc/passwd"),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!(nak(&r), Some(Nak::FileNotFound as u8));
    // writes outside /fs/microsd are refused
    let r = s
        .handle(
            &req(102, op::CREATE_FILE, 0, 0, b"/etc/x"),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!(nak(&r), Some(Nak::FileProtected as u8));
    assert!(outside.join("secret").exists());
    let _ = fs::remove_dir_all(&d);
    let _ = fs::remove_dir_all(&outside);
}

#[test]
fn upload_list_download_crc_rename_and_remove() {
    let (d, mut s) = sandbox("rw");
    let now = Instant::now();
    let body: Vec<u8> = (0..1000u32).map(|i| (i * 7 % 251) as u8).collect();
    let r = s
        .handle(
            &req(1, op::CREATE_FILE, 0, 0, b"/fs/microsd/a.bin\0"),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!((r.opcode, r.seq, r.session), (op::ACK, 2, 0));
    for (k, chunk) in body.chunks(200).enumerate() {
        let r = s
            .handle(
                &req(3 + k as u16, op::WRITE_FILE, 0, k as u32 * 200, chunk),
                who(1),
                now,
                None,
            )
            .unwrap();
        assert_eq!(r.opcode, op::ACK);
    }
    assert_eq!(
        s.handle(
            &req(20, op::TERMINATE_SESSION, 0, 0, &[]),
            who(1),
            now,
            None
        )
        .unwrap()
        .opcode,
        op::ACK
    );
    assert_eq!(fs::read(d.join("fs/microsd/a.bin")).unwrap(), body);
    // the listing: directories and files with sizes
    let r = s
        .handle(
            &req(22, op::LIST_DIRECTORY, 0, 0, b"/fs/microsd"),
            who(1),
            now,
            None,
        )
        .unwrap();
    let text = String::from_utf8(r.data.clone()).unwrap();
    assert_eq!(text, "Fa.bin\t1000\0Dlog\0");
    // past the last entry: EOF
    let r = s
        .handle(
            &req(24, op::LIST_DIRECTORY, 0, 2, b"/fs/microsd"),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!(nak(&r), Some(Nak::Eof as u8));
    // CRC as PX4 computes it
    let r = s
        .handle(
            &req(26, op::CALC_FILE_CRC32, 0, 0, b"/fs/microsd/a.bin"),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!(r.data, proto::crc32(0, &body).to_le_bytes());
    // read back with ReadFile, then EOF
    let r = s
        .handle(
            &req(28, op::OPEN_FILE_RO, 0, 0, b"/fs/microsd/a.bin"),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!(r.data, 1000u32.to_le_bytes());
    let mut got = Vec::new();
    let mut seq = 30;
    loop {
        let r = s
            .handle(
                &req(seq, op::READ_FILE, 0, got.len() as u32, &[0; 239][..0]),
                who(1),
                now,
                None,
            )
            .unwrap();
        seq += 2;
        if nak(&r) == Some(Nak::Eof as u8) {
            break;
        }
        assert_eq!(r.offset as usize, got.len());
        got.extend_from_slice(&r.data);
    }
    assert_eq!(got, body);
    s.handle(&req(seq, op::RESET_SESSIONS, 0, 0, &[]), who(1), now, None);
    // rename, truncate, remove
    let r = s
        .handle(
            &req(
                80,
                op::RENAME,
                0,
                0,
                b"/fs/microsd/a.bin\0/fs/microsd/b.bin",
            ),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!(r.opcode, op::ACK);
    let r = s
        .handle(
            &req(82, op::TRUNCATE_FILE, 0, 10, b"/fs/microsd/b.bin"),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!(r.opcode, op::ACK);
    assert_eq!(fs::metadata(d.join("fs/microsd/b.bin")).unwrap().len(), 10);
    let r = s
        .handle(
            &req(84, op::REMOVE_FILE, 0, 0, b"/fs/microsd/b.bin"),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!(r.opcode, op::ACK);
    let r = s
        .handle(
            &req(86, op::REMOVE_FILE, 0, 0, b"/fs/microsd/b.bin"),
            who(1),
            now,
            None,
        )
        .unwrap();
    assert_eq!(nak(&r), Some(Nak::FileNotFound as u8));
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn a_burst_streams_the_file_marks_its_bursts_and_ends_with_eof() {
    let (d, mut s) = sandbox("burst");
    let body: Vec<u8> = (0..100_000u32).map(|i| (i % 253) as u8).collect();
    fs::write(d.join("fs/microsd/log/big.ulg"), &body).unwrap();
    let now = Instant::now();
    s.handle(
        &req(1, op::OPEN_FILE_RO, 0, 0, b"/fs/microsd/log/big.ulg"),
        who(1),
        now,
        None,
    );
    let mut got = Vec::new();
    let mut seq = 5u16;
    let mut bursts = 0;
    'outer: loop {
        assert!(s
            .handle(
                &req(seq, op::BURST_READ_FILE, 0, got.len() as u32, &[]),
                who(1),
                now,
                None
            )
            .is_none());
        bursts += 1;
        let mut expect = seq.wrapping_add(1);
        loop {
            let pk = s.burst_tick(now, 50);
            assert!(!pk.is_empty(), "a burst stalled");
            for (to, h) in pk {
                assert_eq!(to.sysid, 1);
                assert_eq!(h.seq, expect);
                expect = expect.wrapping_add(1);
                if nak(&h) == Some(Nak::Eof as u8) {
                    break 'outer;
                }
                assert_eq!(h.offset as usize, got.len());
                got.extend_from_slice(&h.data);
                if h.burst_complete == 1 {
                    seq = expect;
                    continue 'outer;
                }
            }
        }
    }
    assert_eq!(got, body);
    assert_eq!(bursts, 3, "35 000 bytes a burst");
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn sessions_are_bounded_owned_and_closed_when_idle_and_retries_are_not_rerun() {
    let (d, mut s) = sandbox("sess");
    fs::write(d.join("fs/microsd/f"), b"hello").unwrap();
    let t0 = Instant::now();
    let mut ids = Vec::new();
    for i in 0..MAX_SESSIONS as u16 - 1 {
        let r = s
            .handle(
                &req(10 * i, op::OPEN_FILE_RO, 0, 0, b"/fs/microsd/f"),
                who(1),
                t0,
                None,
            )
            .unwrap();
        assert_eq!(r.opcode, op::ACK);
        ids.push(r.session);
    }
    // 0 taken: the next free one; a free id the client names is its own
    // (MAVProxy routes replies by the id it chose)
    assert_eq!(ids, vec![0, 1]);
    let r = s
        .handle(
            &req(50, op::OPEN_FILE_RO, 179, 0, b"/fs/microsd/f"),
            who(1),
            t0,
            None,
        )
        .unwrap();
    assert_eq!((r.opcode, r.session), (op::ACK, 179));
    let r = s
        .handle(
            &req(99, op::OPEN_FILE_RO, 0, 0, b"/fs/microsd/f"),
            who(1),
            t0,
            None,
        )
        .unwrap();
    assert_eq!(nak(&r), Some(Nak::NoSessionsAvailable as u8));
    // another client cannot read or close them
    let r = s
        .handle(&req(200, op::READ_FILE, 1, 0, &[]), who(2), t0, None)
        .unwrap();
    assert_eq!(nak(&r), Some(Nak::InvalidSession as u8));
    // a retried terminate (same seq) is answered again, not run twice
    let a = s
        .handle(
            &req(300, op::TERMINATE_SESSION, 1, 0, &[]),
            who(1),
            t0,
            None,
        )
        .unwrap();
    let b = s
        .handle(
            &req(300, op::TERMINATE_SESSION, 1, 0, &[]),
            who(1),
            t0,
            None,
        )
        .unwrap();
    assert_eq!((a.opcode, b.opcode, b.seq), (op::ACK, op::ACK, 301));
    let c = s
        .handle(
            &req(302, op::TERMINATE_SESSION, 1, 0, &[]),
            who(1),
            t0,
            None,
        )
        .unwrap();
    assert_eq!(nak(&c), Some(Nak::InvalidSession as u8));
    assert_eq!(s.open_sessions(), 2);
    // idle sessions close
    s.burst_tick(t0 + Duration::from_secs(IDLE_S + 1), 10);
    assert_eq!(s.open_sessions(), 0);
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn the_packed_parameters_are_a_virtual_file() {
    let (d, mut s) = sandbox("pck");
    let now = Instant::now();
    let r = req(
        1,
        op::OPEN_FILE_RO,
        0,
        0,
        b"@PARAM/param.pck?withdefaults=1",
    );
    assert!(Server::wants_params(&r));
    let bytes = proto::param_pck(
        &[proto::PackedParam {
            name: "MPC_XY_CRUISE",
            int: false,
            value: 5.0,
            default: None,
        }],
        false,
    );
    let a = s.handle(&r, who(1), now, Some(bytes.clone())).unwrap();
    assert_eq!(a.data, (bytes.len() as u32).to_le_bytes());
    let rd = s
        .handle(&req(3, op::READ_FILE, a.session, 0, &[]), who(1), now, None)
        .unwrap();
    assert_eq!(rd.data, bytes);
    // unknown opcodes and oversize data
    let u = s.handle(&req(5, 77, 0, 0, &[]), who(1), now, None).unwrap();
    assert_eq!(nak(&u), Some(Nak::UnknownCommand as u8));
    let mut big = req(7, op::OPEN_FILE_RO, 0, 0, &[]);
    big.size = 250;
    assert_eq!(
        nak(&s.handle(&big, who(1), now, None).unwrap()),
        Some(Nak::InvalidDataSize as u8)
    );
    let _ = fs::remove_dir_all(&d);
}
