//! Drawing sequences from the input alphabet: from a seeded generator
//! (the explorer) or from raw bytes (the `explore` fuzz target), through
//! one [`Source`] so both draw the same kinds of input.

use super::{Input, Item, Sequence, UploadKind};
use crate::mavlink::geo::Home;
use crate::mavlink::ids::cmd::*;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// Where the choices come from.
pub trait Source {
    /// a number in [0, 1)
    fn unit(&mut self) -> f64;

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn pick(&mut self, n: usize) -> usize {
        ((self.unit() * n as f64) as usize).min(n.saturating_sub(1))
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// A seeded generator.
pub struct Seeded(Pcg64Mcg);

impl Seeded {
    pub fn new(seed: u64) -> Seeded {
        Seeded(Pcg64Mcg::seed_from_u64(seed))
    }
}

impl Source for Seeded {
    fn unit(&mut self) -> f64 {
        self.0.random::<f64>()
    }
}

/// Raw bytes, two per choice; zeros once they run out.
pub struct Bytes<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Bytes<'a> {
    pub fn new(data: &'a [u8]) -> Bytes<'a> {
        Bytes { data, at: 0 }
    }
    pub fn exhausted(&self) -> bool {
        self.at >= self.data.len()
    }
}

impl Source for Bytes<'_> {
    fn unit(&mut self) -> f64 {
        let b = |i: usize| self.data.get(i).copied().unwrap_or(0) as u32;
        let v = b(self.at) << 8 | b(self.at + 1);
        self.at += 2;
        v as f64 / 65536.0
    }
}

/// Limits of a drawn sequence.
#[derive(Debug, Clone, Copy)]
pub struct Shape {
    /// inputs after the prologue
    pub steps: usize,
    /// simulated time the inputs may add up to [s]
    pub max_sim_s: f64,
}

impl Default for Shape {
    fn default() -> Self {
        Shape {
            steps: 14,
            max_sim_s: 300.0,
        }
    }
}

/// The home the explorer's vehicle has (the default configuration's).
pub fn home() -> Home {
    let c = crate::config::Config::default();
    Home {
        lat_deg: c.service.home_lat_deg,
        lon_deg: c.service.home_lon_deg,
        alt_m: c.service.home_alt_m,
    }
}

fn deg_e7(home: &Home, north: f64, east: f64) -> (i32, i32) {
    let (lat, lon, _) = home.to_global([north, -east, 0.0]);
    ((lat * 1e7).round() as i32, (lon * 1e7).round() as i32)
}

const NAN: f32 = f32::NAN;

fn cmd(id: u16, params: [f32; 7]) -> Input {
    Input::Command {
        id,
        params,
        int: None,
    }
}

/// A number that is now and then not one (NaN or infinite) or extreme.
fn wild(src: &mut impl Source, lo: f64, hi: f64) -> f32 {
    match src.pick(40) {
        0 => f32::NAN,
        1 => f32::INFINITY,
        2 => -f32::INFINITY,
        3 => (hi * 1e3) as f32,
        _ => src.range(lo, hi) as f32,
    }
}

/// PX4's modes as DO_SET_MODE names them (main, sub).
const MODES: &[(f32, f32)] = &[
    (4.0, 3.0), // hold
    (4.0, 4.0), // mission
    (4.0, 5.0), // RTL
    (4.0, 6.0), // land
    (4.0, 2.0), // takeoff
    (6.0, 0.0), // offboard
    (3.0, 0.0), // position
    (2.0, 0.0), // altitude
    (1.0, 0.0), // manual
    (5.0, 0.0), // acro
    (4.0, 9.0), // unknown sub mode
];

/// Type masks clients send: position, velocity, position and velocity,
/// climb rate only, altitude only, velocity and yaw rate.
const MASKS: &[u16] = &[3576, 3527, 3520, 3551, 3579, 1479, 2552, 0];

const FRAMES: &[u8] = &[1, 1, 7, 8, 9, 12, 0, 3, 13];

/// Parameters worth writing: (name, low, high), with values drawn in range
/// and now and then outside it.
const PARAMS: &[(&str, f64, f64)] = &[
    ("GF_MAX_HOR_DIST", 15.0, 200.0),
    ("GF_MAX_VER_DIST", 8.0, 60.0),
    ("GF_ACTION", 0.0, 5.99),
    ("NAV_DLL_ACT", 0.0, 3.99),
    ("COM_DL_LOSS_T", 5.0, 30.0),
    ("COM_OF_LOSS_T", 0.5, 5.0),
    ("COM_OBL_RC_ACT", 0.0, 6.99),
    ("COM_LOW_BAT_ACT", 0.0, 3.99),
    ("BAT1_CAPACITY", 30.0, 400.0),
    ("SIM_WIND_SPD", 0.0, 8.0),
    ("SIM_WIND_DIR", 0.0, 360.0),
    ("SIM_WIND_TURB", 0.0, 1.0),
    ("MPC_XY_CRUISE", 1.0, 12.0),
    ("MPC_ACC_HOR", 1.0, 5.0),
    ("MIS_TAKEOFF_ALT", 1.0, 30.0),
    ("RTL_RETURN_ALT", 5.0, 60.0),
    ("RTL_DESCEND_ALT", 2.0, 30.0),
    ("MPC_LAND_SPEED", 0.3, 2.0),
    ("SYS_FAILURE_EN", 0.0, 1.99),
    ("FLQR_MODE", 0.0, 6.99),
    ("FLQR_LEARN", 0.0, 1.99),
    ("SIM_MOT1_EFF", 0.3, 1.0),
    ("MPC_Z_VEL_MAX_UP", 0.5, 5.0),
    ("NAV_ACC_RAD", 0.5, 10.0),
    ("CA_FAILURE_MODE", 0.0, 1.99),
    ("MC_AIRMODE", 0.0, 2.99),
];

/// Integer parameters are written as integers.
fn is_int(name: &str) -> bool {
    matches!(
        name,
        "GF_ACTION"
            | "NAV_DLL_ACT"
            | "COM_OBL_RC_ACT"
            | "COM_LOW_BAT_ACT"
            | "SYS_FAILURE_EN"
            | "FLQR_MODE"
            | "FLQR_LEARN"
            | "CA_FAILURE_MODE"
            | "MC_AIRMODE"
    )
}

fn param(src: &mut impl Source) -> Input {
    let (name, lo, hi) = PARAMS[src.pick(PARAMS.len())];
    let mut value = if src.chance(0.05) {
        src.range(-2.0 * hi.abs() - 10.0, 3.0 * hi.abs() + 10.0)
    } else {
        src.range(lo, hi)
    };
    if is_int(name) {
        value = value.floor();
    }
    Input::Param {
        name: name.to_string(),
        value,
    }
}

fn fence_params(src: &mut impl Source) -> Vec<Input> {
    let mut v = vec![Input::Param {
        name: "GF_ACTION".into(),
        value: [2.0, 3.0, 5.0, 2.0, 1.0, 4.0][src.pick(6)],
    }];
    if src.chance(0.8) {
        v.push(Input::Param {
            name: "GF_MAX_VER_DIST".into(),
            value: src.range(8.0, 40.0).round(),
        });
    }
    if src.chance(0.8) {
        v.push(Input::Param {
            name: "GF_MAX_HOR_DIST".into(),
            value: src.range(15.0, 120.0).round(),
        });
    }
    v
}

fn item(command: u16, frame: u8, params: [f32; 4], xy: (i32, i32), z: f32) -> Item {
    Item {
        command,
        frame,
        params,
        x: xy.0,
        y: xy.1,
        z,
    }
}

/// A point within `r` [m] (north and east) of home, in degE7.
fn near(src: &mut impl Source, h: &Home, r: f64) -> (i32, i32) {
    let (n, e) = (src.range(-r, r), src.range(-r, r));
    deg_e7(h, n, e)
}

fn upload(src: &mut impl Source, h: &Home) -> Input {
    match src.pick(5) {
        0 | 1 => {
            let n = 1 + src.pick(6);
            let mut items = Vec::new();
            for i in 0..n {
                let xy = near(src, h, 150.0);
                let z = src.range(3.0, 50.0) as f32;
                items.push(match src.pick(9) {
                    0..=3 => item(16, 3, [0.0, 0.0, 0.0, NAN], xy, z),
                    4 => item(18, 3, [1.0, 0.0, 10.0, 0.0], xy, z),
                    5 => item(
                        178,
                        2,
                        [1.0, src.range(0.5, 12.0) as f32, -1.0, 0.0],
                        (0, 0),
                        NAN,
                    ),
                    6 => item(
                        177,
                        2,
                        [(src.pick(i + 1)) as f32, src.pick(3) as f32, 0.0, 0.0],
                        (0, 0),
                        NAN,
                    ),
                    7 => item(21, 3, [0.0, 0.0, 0.0, NAN], xy, 0.0),
                    _ => item(20, 2, [0.0; 4], (0, 0), 0.0),
                });
            }
            Input::Upload {
                kind: UploadKind::Mission,
                items,
            }
        }
        2 | 3 => {
            let mut items = Vec::new();
            for _ in 0..1 + src.pick(3) {
                let c = near(src, h, 80.0);
                match src.pick(4) {
                    // 5004: exclusion circle, 5003: inclusion circle around home
                    0 => items.push(item(
                        5004,
                        0,
                        [src.range(5.0, 30.0) as f32, 0.0, 0.0, 0.0],
                        c,
                        0.0,
                    )),
                    1 => items.push(item(
                        5003,
                        0,
                        [src.range(30.0, 200.0) as f32, 0.0, 0.0, 0.0],
                        deg_e7(h, 0.0, 0.0),
                        0.0,
                    )),
                    kind => {
                        let cmd = if kind == 2 { 5002 } else { 5001 };
                        let (cn, ce) = if cmd == 5001 {
                            (0.0, 0.0)
                        } else {
                            (src.range(-80.0, 80.0), src.range(-80.0, 80.0))
                        };
                        let half = if cmd == 5001 {
                            src.range(25.0, 150.0)
                        } else {
                            src.range(4.0, 25.0)
                        };
                        for (dn, de) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                            let p = deg_e7(h, cn + dn * half, ce + de * half);
                            items.push(item(cmd, 0, [4.0, 0.0, 0.0, 0.0], p, 0.0));
                        }
                    }
                }
            }
            Input::Upload {
                kind: UploadKind::Fence,
                items,
            }
        }
        _ => {
            let p = near(src, h, 100.0);
            Input::Upload {
                kind: UploadKind::Rally,
                items: vec![item(5100, 3, [0.0; 4], p, 10.0)],
            }
        }
    }
}

/// One input drawn from the whole alphabet.
pub fn input(src: &mut impl Source, h: &Home) -> Input {
    let w = src.pick(100);
    match w {
        0..=5 => cmd(
            400,
            [
                1.0,
                if src.chance(0.1) { 21196.0 } else { 0.0 },
                NAN,
                NAN,
                NAN,
                NAN,
                NAN,
            ],
        ),
        6..=7 => cmd(
            400,
            [
                0.0,
                if src.chance(0.3) { 21196.0 } else { 0.0 },
                NAN,
                NAN,
                NAN,
                NAN,
                NAN,
            ],
        ),
        8..=13 => cmd(
            MAV_CMD_NAV_TAKEOFF,
            [NAN, NAN, NAN, NAN, NAN, NAN, wild(src, 1.0, 60.0)],
        ),
        14..=16 => cmd(MAV_CMD_NAV_LAND, [NAN; 7]),
        17..=19 => cmd(MAV_CMD_NAV_RETURN_TO_LAUNCH, [NAN; 7]),
        20..=27 => {
            let (m, s) = MODES[src.pick(MODES.len())];
            cmd(MAV_CMD_DO_SET_MODE, [1.0, m, s, NAN, NAN, NAN, NAN])
        }
        28..=34 => {
            let xy = deg_e7(h, src.range(-200.0, 200.0), src.range(-200.0, 200.0));
            let frame = [0u8, 3, 6][src.pick(3)];
            let rel = src.range(2.0, 70.0);
            let z = if frame == 0 { h.alt_m + rel } else { rel };
            Input::Command {
                id: MAV_CMD_DO_REPOSITION,
                params: [-1.0, 1.0, 0.0, NAN, 0.0, 0.0, z as f32],
                int: Some((xy.0, xy.1, frame)),
            }
        }
        35..=38 => {
            let xy = if src.chance(0.5) {
                (0, 0)
            } else {
                deg_e7(h, src.range(-100.0, 100.0), src.range(-100.0, 100.0))
            };
            let r = src.range(3.0, 60.0) * if src.chance(0.5) { 1.0 } else { -1.0 };
            Input::Command {
                id: MAV_CMD_DO_ORBIT,
                params: [
                    r as f32,
                    if src.chance(0.5) {
                        NAN
                    } else {
                        src.range(1.0, 12.0) as f32
                    },
                    src.pick(5) as f32,
                    if src.chance(0.5) {
                        NAN
                    } else {
                        src.range(0.5, 3.0) as f32
                    },
                    0.0,
                    0.0,
                    NAN,
                ],
                int: Some((xy.0, xy.1, 6)),
            }
        }
        39..=40 => cmd(
            MAV_CMD_DO_CHANGE_SPEED,
            [1.0, wild(src, 0.5, 15.0), -1.0, 0.0, NAN, NAN, NAN],
        ),
        41 => cmd(
            115,
            [
                src.range(0.0, 360.0) as f32,
                src.range(0.0, 90.0) as f32,
                [1.0f32, -1.0, 0.0][src.pick(3)],
                src.pick(2) as f32,
                NAN,
                NAN,
                NAN,
            ],
        ),
        42..=47 => {
            let unit = [0.0f32, 1.0, 2.0, 3.0, 4.0, 101.0, 101.0, 101.0, 7.0][src.pick(9)];
            let ty = src.pick(8) as f32;
            cmd(
                MAV_CMD_INJECT_FAILURE,
                [unit, ty, src.pick(5) as f32, NAN, NAN, NAN, NAN],
            )
        }
        48 => cmd(MAV_CMD_MISSION_START, [0.0, 0.0, NAN, NAN, NAN, NAN, NAN]),
        49 => cmd(MAV_CMD_DO_SET_HOME, [1.0, NAN, NAN, NAN, NAN, NAN, NAN]),
        50 => cmd(
            [31000u16, 2500, 183, 203, 511, 512][src.pick(6)],
            [wild(src, -10.0, 10.0); 7],
        ),
        51..=62 => {
            let mask = if src.chance(0.1) {
                (src.unit() * 65536.0) as u16
            } else {
                MASKS[src.pick(MASKS.len())]
            };
            Input::Setpoint {
                frame: FRAMES[src.pick(FRAMES.len())],
                mask,
                pos: [
                    wild(src, -150.0, 150.0),
                    wild(src, -150.0, 150.0),
                    wild(src, -60.0, 0.0),
                ],
                vel: [
                    wild(src, -8.0, 8.0),
                    wild(src, -8.0, 8.0),
                    wild(src, -6.0, 6.0),
                ],
                yaw: wild(src, -3.2, 3.2),
                yaw_rate: wild(src, -1.0, 1.0),
                hz: src.range(5.0, 50.0),
                secs: src.range(0.5, 30.0),
            }
        }
        63..=67 => Input::Sticks {
            x: src.range(-1000.0, 1000.0) as i16,
            y: src.range(-1000.0, 1000.0) as i16,
            z: src.range(0.0, 1000.0) as i16,
            r: src.range(-1000.0, 1000.0) as i16,
            hz: src.range(10.0, 50.0),
            secs: src.range(1.0, 20.0),
        },
        68..=75 => upload(src, h),
        76..=85 => param(src),
        86..=88 => Input::Silence {
            secs: src.range(2.0, 40.0),
        },
        _ => Input::Wait {
            secs: src.range(0.5, 30.0),
        },
    }
}

/// Simulated time an input takes [s].
pub fn duration(i: &Input) -> f64 {
    match i {
        Input::Setpoint { secs, .. }
        | Input::Sticks { secs, .. }
        | Input::Silence { secs }
        | Input::Wait { secs } => secs.clamp(0.0, super::MAX_STEP_S),
        _ => super::AFTER_COMMAND_S,
    }
}

/// A sequence: a prologue that often enables failure injection, sets a
/// fence and takes off (so most sequences fly), then `shape.steps` inputs
/// from the whole alphabet, within `shape.max_sim_s`.
pub fn sequence(src: &mut impl Source, seed: u64, shape: Shape) -> Sequence {
    let h = home();
    let sensors = if src.chance(0.5) { "ideal" } else { "typical" };
    let mut steps = Vec::new();
    if src.chance(0.7) {
        steps.push(Input::Param {
            name: "SYS_FAILURE_EN".into(),
            value: 1.0,
        });
    }
    if src.chance(0.5) {
        steps.extend(fence_params(src));
    }
    if src.chance(0.8) {
        steps.push(cmd(
            MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, NAN, NAN, NAN, NAN, NAN],
        ));
        steps.push(cmd(
            22,
            [NAN, NAN, NAN, NAN, NAN, NAN, src.range(2.0, 30.0) as f32],
        ));
        steps.push(Input::Wait {
            secs: src.range(3.0, 15.0),
        });
    }
    let mut total: f64 = steps.iter().map(duration).sum();
    for _ in 0..shape.steps {
        let i = input(src, &h);
        let d = duration(&i);
        if total + d > shape.max_sim_s {
            break;
        }
        total += d;
        steps.push(i);
    }
    Sequence {
        sensors: sensors.into(),
        seed,
        sabotage_fence: false,
        steps,
    }
}

/// Sequence number `i` of a run seeded `seed`.
pub fn nth(seed: u64, i: u64, shape: Shape) -> Sequence {
    let s = super::sequence_seed(seed, i);
    let mut src = Seeded::new(s);
    sequence(&mut src, s & 0xffff_ffff, shape)
}
