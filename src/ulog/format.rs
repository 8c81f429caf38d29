//! The ULog file format as PX4 documents it (`dev_log/ulog_file_format`):
//! the 16-byte header, then messages of a 3-byte header (u16 size, u8
//! type) and a payload: 'B' flag bits first, 'I' information, 'F'
//! formats, 'P' parameters (the definitions), then 'A' subscriptions, 'D'
//! data, 'L' logged strings and 'S' syncs (the data). Everything is little
//! endian and packed; a format lists its fields largest first, as PX4's
//! generator orders them, with explicit `_padding` to a multiple of 8 that
//! the data messages leave out.

use std::io::{self, Write};

/// "ULog" 01 12 35, then the version byte.
pub const MAGIC: [u8; 7] = [0x55, 0x4C, 0x6F, 0x67, 0x01, 0x12, 0x35];
/// The sync message's payload.
pub const SYNC: [u8; 8] = [0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12];

/// A topic's definition: its name and `(type, field)` pairs in file order
/// (`uint64_t timestamp` first; a last `_padding0` is not in the data).
#[derive(Debug, Clone, Copy)]
pub struct Topic {
    pub name: &'static str,
    pub fields: &'static [(&'static str, &'static str)],
}

/// Bytes of one basic type (arrays `type[N]` count N of them); None for
/// a name that is not one of ULog's basic types.
pub fn type_size(t: &str) -> Option<usize> {
    let (base, n) = match t.find('[') {
        Some(i) => (&t[..i], t[i + 1..t.len() - 1].parse::<usize>().ok()?),
        None => (t, 1),
    };
    let s = match base {
        "int8_t" | "uint8_t" | "bool" | "char" => 1,
        "int16_t" | "uint16_t" => 2,
        "int32_t" | "uint32_t" | "float" => 4,
        "int64_t" | "uint64_t" | "double" => 8,
        _ => return None,
    };
    Some(s * n)
}

impl Topic {
    /// The 'F' text: `name:type field;...;`.
    pub fn format(&self) -> String {
        let mut s = format!("{}:", self.name);
        for (t, f) in self.fields {
            s.push_str(t);
            s.push(' ');
            s.push_str(f);
            s.push(';');
        }
        s
    }

    /// Bytes of a data message's payload after the msg id: every field
    /// but a trailing padding.
    pub fn data_size(&self) -> usize {
        self.fields
            .iter()
            .filter(|(_, f)| !f.starts_with("_padding"))
            .map(|(t, _)| type_size(t).unwrap_or(0))
            .sum()
    }
}

/// A data record being built, field by field in the topic's order.
#[derive(Debug, Default, Clone)]
pub struct Rec(pub Vec<u8>);

impl Rec {
    pub fn new(timestamp_us: u64) -> Rec {
        let mut r = Rec(Vec::with_capacity(128));
        r.0.extend_from_slice(&timestamp_us.to_le_bytes());
        r
    }
    pub fn u64(mut self, v: u64) -> Rec {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn f64(mut self, v: f64) -> Rec {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn f32(mut self, v: f64) -> Rec {
        self.0.extend_from_slice(&(v as f32).to_le_bytes());
        self
    }
    pub fn f32s(mut self, v: &[f64]) -> Rec {
        for x in v {
            self = self.f32(*x);
        }
        self
    }
    pub fn u32(mut self, v: u32) -> Rec {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn i32(mut self, v: i32) -> Rec {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn u8(mut self, v: u8) -> Rec {
        self.0.push(v);
        self
    }
    pub fn bool(self, v: bool) -> Rec {
        self.u8(v as u8)
    }
}

/// Writes ULog messages to `w`.
pub struct Writer<W: Write> {
    w: W,
    pub bytes: u64,
}

impl<W: Write> Writer<W> {
    /// The header (version 1, `start_us`) and the flag bits (compat bit 0:
    /// the log has default parameters 'Q'; nothing appended).
    pub fn new(mut w: W, start_us: u64, with_defaults: bool) -> io::Result<Writer<W>> {
        w.write_all(&MAGIC)?;
        w.write_all(&[1])?;
        w.write_all(&start_us.to_le_bytes())?;
        let mut s = Writer { w, bytes: 16 };
        let mut flags = [0u8; 40];
        flags[0] = u8::from(with_defaults);
        s.msg(b'B', &flags)?;
        Ok(s)
    }

    fn msg(&mut self, kind: u8, payload: &[u8]) -> io::Result<()> {
        let n = payload.len().min(u16::MAX as usize);
        self.w.write_all(&(n as u16).to_le_bytes())?;
        self.w.write_all(&[kind])?;
        self.w.write_all(&payload[..n])?;
        self.bytes += 3 + n as u64;
        Ok(())
    }

    fn keyed(&mut self, kind: u8, key: &str, value: &[u8]) -> io::Result<()> {
        let key = &key.as_bytes()[..key.len().min(255)];
        let mut p = Vec::with_capacity(1 + key.len() + value.len());
        p.push(key.len() as u8);
        p.extend_from_slice(key);
        p.extend_from_slice(value);
        self.msg(kind, &p)
    }

    /// 'I' with a string value (`char[N] key`).
    pub fn info_str(&mut self, key: &str, value: &str) -> io::Result<()> {
        self.keyed(
            b'I',
            &format!("char[{}] {key}", value.len()),
            value.as_bytes(),
        )
    }
    /// 'I' with a `uint32_t` value.
    pub fn info_u32(&mut self, key: &str, value: u32) -> io::Result<()> {
        self.keyed(b'I', &format!("uint32_t {key}"), &value.to_le_bytes())
    }
    /// 'I' with an `int32_t` value.
    pub fn info_i32(&mut self, key: &str, value: i32) -> io::Result<()> {
        self.keyed(b'I', &format!("int32_t {key}"), &value.to_le_bytes())
    }
    /// 'F'.
    pub fn format(&mut self, t: &Topic) -> io::Result<()> {
        self.msg(b'F', t.format().as_bytes())
    }
    /// 'P': an integer (`int32_t`) or float parameter.
    pub fn param(&mut self, name: &str, int: bool, value: f64) -> io::Result<()> {
        if int {
            let v = value.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
            self.keyed(b'P', &format!("int32_t {name}"), &v.to_le_bytes())
        } else {
            self.keyed(
                b'P',
                &format!("float {name}"),
                &(value as f32).to_le_bytes(),
            )
        }
    }
    /// 'Q': a parameter's default (`types` bit 0: the system default,
    /// bit 1: the airframe's), as 'P' lays out the value.
    pub fn param_default(
        &mut self,
        types: u8,
        name: &str,
        int: bool,
        value: f64,
    ) -> io::Result<()> {
        let (key, v) = if int {
            let v = value.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
            (format!("int32_t {name}"), v.to_le_bytes())
        } else {
            (format!("float {name}"), (value as f32).to_le_bytes())
        };
        let key = &key.as_bytes()[..key.len().min(255)];
        let mut p = vec![types, key.len() as u8];
        p.extend_from_slice(key);
        p.extend_from_slice(&v);
        self.msg(b'Q', &p)
    }
    /// 'M': a piece of a multi-part string information (`continued`: it
    /// goes on the last one with the same key).
    pub fn info_multi(&mut self, key: &str, continued: bool, value: &str) -> io::Result<()> {
        let key = format!("char[{}] {key}", value.len());
        let key = &key.as_bytes()[..key.len().min(255)];
        let mut p = vec![u8::from(continued), key.len() as u8];
        p.extend_from_slice(key);
        p.extend_from_slice(value.as_bytes());
        self.msg(b'M', &p)
    }
    /// 'A': topic instance `multi_id` logged as `msg_id`.
    pub fn subscribe(&mut self, msg_id: u16, multi_id: u8, name: &str) -> io::Result<()> {
        let mut p = vec![multi_id];
        p.extend_from_slice(&msg_id.to_le_bytes());
        p.extend_from_slice(name.as_bytes());
        self.msg(b'A', &p)
    }
    /// 'D': one record of `msg_id` (its bytes as the format lays them out).
    pub fn data(&mut self, msg_id: u16, rec: &Rec) -> io::Result<()> {
        let mut p = Vec::with_capacity(2 + rec.0.len());
        p.extend_from_slice(&msg_id.to_le_bytes());
        p.extend_from_slice(&rec.0);
        self.msg(b'D', &p)
    }
    /// 'L': a logged string (level 0 emergency .. 7 debug, sent as the
    /// ASCII digit as PX4 does); empty texts are not written.
    pub fn log(&mut self, level: u8, timestamp_us: u64, text: &str) -> io::Result<()> {
        if text.is_empty() {
            return Ok(());
        }
        let mut p = vec![b'0' + level.min(7)];
        p.extend_from_slice(&timestamp_us.to_le_bytes());
        p.extend_from_slice(text.as_bytes());
        self.msg(b'L', &p)
    }
    /// 'S'.
    pub fn sync(&mut self) -> io::Result<()> {
        self.msg(b'S', &SYNC)
    }
    pub fn flush(&mut self) -> io::Result<()> {
        self.w.flush()
    }
    pub fn get_ref(&self) -> &W {
        &self.w
    }
}
