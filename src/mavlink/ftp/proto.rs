//! MAVLink FTP's wire format (<https://mavlink.io/en/services/ftp.html>):
//! the 12-byte header inside FILE_TRANSFER_PROTOCOL's 251-byte payload,
//! the opcodes and error codes, the CRC-32 PX4 uses for CalcFileCRC32, and
//! PX4's packed parameter file (`@PARAM/param.pck`). Pure functions: the
//! decoder takes any bytes and never panics (fuzzed).

/// Bytes of data after the header.
pub const DATA_LEN: usize = 239;
/// The payload of FILE_TRANSFER_PROTOCOL.
pub const PAYLOAD_LEN: usize = 251;

/// Request opcodes (and the two reply opcodes).
pub mod op {
    pub const NONE: u8 = 0;
    pub const TERMINATE_SESSION: u8 = 1;
    pub const RESET_SESSIONS: u8 = 2;
    pub const LIST_DIRECTORY: u8 = 3;
    pub const OPEN_FILE_RO: u8 = 4;
    pub const READ_FILE: u8 = 5;
    pub const CREATE_FILE: u8 = 6;
    pub const WRITE_FILE: u8 = 7;
    pub const REMOVE_FILE: u8 = 8;
    pub const CREATE_DIRECTORY: u8 = 9;
    pub const REMOVE_DIRECTORY: u8 = 10;
    pub const OPEN_FILE_WO: u8 = 11;
    pub const TRUNCATE_FILE: u8 = 12;
    pub const RENAME: u8 = 13;
    pub const CALC_FILE_CRC32: u8 = 14;
    pub const BURST_READ_FILE: u8 = 15;
    pub const LIST_DIRECTORY_WITH_TIME: u8 = 16;
    pub const ACK: u8 = 128;
    pub const NAK: u8 = 129;
}

/// NAK error codes (data[0] of a NAK).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Nak {
    Fail = 1,
    /// data[1] carries the errno
    FailErrno = 2,
    InvalidDataSize = 3,
    InvalidSession = 4,
    NoSessionsAvailable = 5,
    Eof = 6,
    UnknownCommand = 7,
    FileExists = 8,
    FileProtected = 9,
    FileNotFound = 10,
}

/// errno values sent with [`Nak::FailErrno`] (Linux numbering, as PX4 SITL).
pub mod errno {
    pub const EBADF: u8 = 9;
    pub const EISDIR: u8 = 21;
    pub const EINVAL: u8 = 22;
    pub const ENOSPC: u8 = 28;
    pub const ENOTEMPTY: u8 = 39;
}

/// A decoded request (any 251 bytes decode; fields are taken as they come).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    pub seq: u16,
    pub session: u8,
    pub opcode: u8,
    pub size: u8,
    pub req_opcode: u8,
    pub burst_complete: u8,
    pub offset: u32,
    pub data: Vec<u8>,
}

impl Header {
    /// Reads a payload (shorter ones are zero-extended, as MAVLink 2
    /// trims trailing zeros). `data` holds `size` bytes, at most 239.
    pub fn decode(payload: &[u8]) -> Header {
        let mut p = [0u8; PAYLOAD_LEN];
        let n = payload.len().min(PAYLOAD_LEN);
        p[..n].copy_from_slice(&payload[..n]);
        let size = p[4];
        let take = (size as usize).min(DATA_LEN);
        Header {
            seq: u16::from_le_bytes([p[0], p[1]]),
            session: p[2],
            opcode: p[3],
            size,
            req_opcode: p[5],
            burst_complete: p[6],
            offset: u32::from_le_bytes([p[8], p[9], p[10], p[11]]),
            data: p[12..12 + take].to_vec(),
        }
    }

    /// The 251-byte payload (data beyond 239 bytes is cut, the rest zero).
    pub fn encode(&self) -> [u8; PAYLOAD_LEN] {
        let mut p = [0u8; PAYLOAD_LEN];
        p[0..2].copy_from_slice(&self.seq.to_le_bytes());
        p[2] = self.session;
        p[3] = self.opcode;
        let n = self.data.len().min(DATA_LEN);
        p[4] = n as u8;
        p[5] = self.req_opcode;
        p[6] = self.burst_complete;
        p[8..12].copy_from_slice(&self.offset.to_le_bytes());
        p[12..12 + n].copy_from_slice(&self.data[..n]);
        p
    }

    /// The request's data as a path: up to the first NUL or `size` bytes
    /// (clients differ on sending the NUL), lossy UTF-8.
    pub fn path(&self) -> String {
        let end = self
            .data
            .iter()
            .position(|b| *b == 0)
            .unwrap_or(self.data.len());
        String::from_utf8_lossy(&self.data[..end]).into_owned()
    }

    /// An ACK answering this request: seq + 1, its session and offset.
    pub fn ack(&self, data: Vec<u8>) -> Header {
        Header {
            seq: self.seq.wrapping_add(1),
            session: self.session,
            opcode: op::ACK,
            size: data.len().min(DATA_LEN) as u8,
            req_opcode: self.opcode,
            burst_complete: 0,
            offset: self.offset,
            data,
        }
    }

    /// A NAK answering this request (size 1, or 2 with an errno).
    pub fn nak(&self, code: Nak, errno: u8) -> Header {
        let data = if code == Nak::FailErrno {
            vec![code as u8, errno]
        } else {
            vec![code as u8]
        };
        Header {
            opcode: op::NAK,
            ..self.ack(data)
        }
    }
}

/// PX4's CRC-32 for CalcFileCRC32 and component metadata: reflected,
/// polynomial 0xEDB88320, initial value 0, no final inversion
/// ("123456789" gives 0x2DFD2D88). Chain calls with the last result.
pub fn crc32(crc: u32, bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    let mut c = crc;
    for b in bytes {
        c = TABLE[((c ^ *b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    c
}

/// One parameter for the packed file.
#[derive(Debug, Clone, PartialEq)]
pub struct PackedParam<'a> {
    pub name: &'a str,
    /// INT32 (true) or FLOAT
    pub int: bool,
    pub value: f64,
    /// the default, written when `with_defaults` and it differs
    pub default: Option<f64>,
}

/// `@PARAM/param.pck`: a 6-byte header (magic 0x671B, or 0x671C with
/// defaults; the entry count twice) and one entry per parameter: type and
/// flags, the name's shared-prefix length with the previous name and its
/// remaining length, the rest of the name, the value and (flag 1) the
/// default. Zero bytes pad an entry so that its value never straddles a
/// 239-byte read, as PX4 writes it; readers skip zeros before an entry.
pub fn param_pck(params: &[PackedParam], with_defaults: bool) -> Vec<u8> {
    let n = params.len().min(u16::MAX as usize) as u16;
    let mut out = Vec::with_capacity(6 + params.len() * 12);
    out.extend_from_slice(&(if with_defaults { 0x671Cu16 } else { 0x671B }).to_le_bytes());
    out.extend_from_slice(&n.to_le_bytes());
    out.extend_from_slice(&n.to_le_bytes());
    let mut prev: &[u8] = &[];
    for p in params.iter().take(n as usize) {
        let name = p.name.as_bytes();
        let name = &name[..name.len().min(16)];
        let mut common = prev
            .iter()
            .zip(name)
            .take_while(|(a, b)| a == b)
            .count()
            .min(15);
        if common == name.len() {
            // the suffix may not be empty
            common = common.saturating_sub(1);
        }
        let suffix = &name[common..];
        let value = |v: f64| -> [u8; 4] {
            if p.int {
                (v.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32).to_le_bytes()
            } else {
                (v as f32).to_le_bytes()
            }
        };
        let default = p
            .default
            .filter(|d| with_defaults && value(*d) != value(p.value));
        let vlen = 4 * if default.is_some() { 2 } else { 1 };
        // keep the value (and default) inside one 239-byte block
        let head = 2 + suffix.len();
        let start = out.len() + head;
        let rem = start % DATA_LEN;
        if rem + vlen > DATA_LEN {
            out.resize(out.len() + (DATA_LEN - rem), 0);
        }
        let kind: u8 = if p.int { 3 } else { 4 };
        let flags: u8 = if default.is_some() { 1 } else { 0 };
        out.push(kind | (flags << 4));
        out.push(common as u8 | (((suffix.len() - 1) as u8) << 4));
        out.extend_from_slice(suffix);
        out.extend_from_slice(&value(p.value));
        if let Some(d) = default {
            out.extend_from_slice(&value(d));
        }
        prev = name;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_is_px4s() {
        assert_eq!(crc32(0, b"123456789"), 0x2DFD_2D88);
        assert_eq!(crc32(0, b"abc"), 0xCA65_98D0);
        assert_eq!(crc32(0, &[0xFF]), 0x2D02_EF8D);
        assert_eq!(crc32(0, b""), 0);
        // chained in pieces as in one go
        assert_eq!(crc32(crc32(0, b"1234"), b"56789"), 0x2DFD_2D88);
    }

    #[test]
    fn header_round_trips_and_short_payloads_decode() {
        let h = Header {
            seq: 513,
            session: 2,
            opcode: op::READ_FILE,
            size: 3,
            req_opcode: 0,
            burst_complete: 0,
            offset: 70_000,
            data: vec![1, 2, 3],
        };
        assert_eq!(Header::decode(&h.encode()), h);
        let short = Header::decode(&[1, 0, 0, 4]);
        assert_eq!((short.seq, short.opcode, short.size), (1, 4, 0));
        // a size beyond the payload is cut to what is there
        let mut p = [0u8; PAYLOAD_LEN];
        p[4] = 255;
        assert_eq!(Header::decode(&p).data.len(), DATA_LEN);
    }

    #[test]
    fn naks_carry_one_byte_or_two_with_errno() {
        let r = Header::decode(&[7, 0, 0, op::OPEN_FILE_RO]);
        let n = r.nak(Nak::FileNotFound, 0);
        assert_eq!((n.opcode, n.size, n.seq, n.req_opcode), (op::NAK, 1, 8, 4));
        let n = r.nak(Nak::FailErrno, errno::EINVAL);
        assert_eq!(n.data, vec![2, 22]);
    }

    /// A reader as QGroundControl's: skips zeros, expands prefixes.
    /// name, type, value, default
    type Entry = (String, u8, [u8; 4], Option<[u8; 4]>);

    fn unpack(b: &[u8]) -> Vec<Entry> {
        let n = u16::from_le_bytes([b[2], b[3]]) as usize;
        assert_eq!(n, u16::from_le_bytes([b[4], b[5]]) as usize);
        let mut i = 6;
        let mut prev = String::new();
        let mut out = Vec::new();
        while out.len() < n {
            while b[i] == 0 {
                i += 1;
            }
            let (t, ni) = (b[i], b[i + 1]);
            let common = (ni & 15) as usize;
            let len = (ni >> 4) as usize + 1;
            let name = format!(
                "{}{}",
                &prev[..common],
                std::str::from_utf8(&b[i + 2..i + 2 + len]).unwrap()
            );
            i += 2 + len;
            // the value and default lie inside one 239-byte read
            let vlen = if t >> 4 & 1 == 1 { 8 } else { 4 };
            assert!(
                i % DATA_LEN + vlen <= DATA_LEN,
                "{name} straddles a read at {i}"
            );
            let v: [u8; 4] = b[i..i + 4].try_into().unwrap();
            i += 4;
            let d = if t >> 4 & 1 == 1 {
                let d: [u8; 4] = b[i..i + 4].try_into().unwrap();
                i += 4;
                Some(d)
            } else {
                None
            };
            out.push((name.clone(), t & 15, v, d));
            prev = name;
        }
        assert_eq!(i, b.len());
        out
    }

    #[test]
    fn packed_params_decode_to_the_list_and_values_never_straddle_a_read() {
        let names: Vec<String> = (0..200).map(|i| format!("MPC_XY_{:03}", i)).collect();
        let list: Vec<PackedParam> = names
            .iter()
            .enumerate()
            .map(|(i, n)| PackedParam {
                name: n,
                int: i % 2 == 0,
                value: i as f64 * 1.5,
                default: Some(if i % 3 == 0 { i as f64 * 1.5 } else { 7.0 }),
            })
            .chain([
                PackedParam {
                    name: "MPC_XY_199",
                    int: false,
                    value: 0.25,
                    default: None,
                },
                PackedParam {
                    name: "SYS_AUTOSTART",
                    int: true,
                    value: 4001.0,
                    default: None,
                },
            ])
            .collect();
        for with in [false, true] {
            let b = param_pck(&list, with);
            assert_eq!(
                u16::from_le_bytes([b[0], b[1]]),
                if with { 0x671C } else { 0x671B }
            );
            let got = unpack(&b);
            assert_eq!(got.len(), list.len());
            for (g, p) in got.iter().zip(&list) {
                assert_eq!(g.0, p.name);
                let v = if p.int {
                    (p.value as i32).to_le_bytes()
                } else {
                    (p.value as f32).to_le_bytes()
                };
                assert_eq!(g.2, v, "{}", p.name);
                assert_eq!(g.1, if p.int { 3 } else { 4 });
                assert_eq!(
                    g.3.is_some(),
                    with && p.default.is_some_and(|d| d != p.value)
                );
            }
        }
    }
}
