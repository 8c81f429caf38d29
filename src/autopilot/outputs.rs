//! The output channels as PX4 v1.16's SITL has them (`pwm_out_sim`, the
//! `PWM_MAIN` group, 16 channels): each channel's function is its
//! `PWM_MAIN_FUNCn` (`lib/mixer_module/output_functions.yaml`: 101-112
//! motors, 301-306 "Peripheral via Actuator Set", 1 constant min, 2
//! constant max, 0 disabled). Values are PX4's hard-coded SITL pulse
//! widths: 900 us disarmed, 1000-2000 us in use. The SIH airframe's four
//! rotors are on channels 1-4, so a rotor is driven by whatever function
//! its channel has (PX4's `10040_sihsim_quadx` maps motors 1-4 there).
//!
//! MAV_CMD_DO_SET_ACTUATOR (187) latches values for the six actuator-set
//! functions (`FunctionActuatorSet.hpp`): NaN leaves one unchanged, a value
//! is held until the functions change; they output only while armed.

/// Channels in PX4 SITL's PWM_MAIN group.
pub const CHANNELS: usize = 16;
/// Pulse widths of pwm_out_sim [us]: disarmed, and the range in use.
pub const DISARMED_US: f32 = 900.0;
pub const MIN_US: f32 = 1000.0;
pub const MAX_US: f32 = 2000.0;
/// The first motor and actuator-set function numbers.
pub const MOTOR1: u16 = 101;
pub const ACTUATOR_SET1: u16 = 301;
/// How many actuator-set functions PX4 has.
pub const ACTUATOR_SETS: usize = 6;

/// What the channels do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outputs {
    /// PWM_MAIN_FUNC1..16 in force
    func: [u16; CHANNELS],
    /// written while armed: in force from the next disarm (PX4 re-maps
    /// its outputs only while disarmed)
    pending: Option<[u16; CHANNELS]>,
    /// the actuator-set values [-1, 1] (NaN: never set)
    pub actuator_set: [f64; ACTUATOR_SETS],
    /// the motor commands [0, 1] of the last tick, and whether armed
    motors: [f64; 4],
    armed: bool,
}

impl Default for Outputs {
    fn default() -> Self {
        let mut func = [0; CHANNELS];
        for (i, f) in func.iter_mut().take(4).enumerate() {
            *f = MOTOR1 + i as u16;
        }
        Outputs {
            func,
            pending: None,
            actuator_set: [f64::NAN; ACTUATOR_SETS],
            motors: [0.0; 4],
            armed: false,
        }
    }
}

impl Outputs {
    /// PWM_MAIN_FUNCn as written (the pending value while armed).
    pub fn function(&self, ch: usize) -> u16 {
        self.pending.unwrap_or(self.func)[ch]
    }

    /// The function in force on channel `ch`.
    pub fn function_in_force(&self, ch: usize) -> u16 {
        self.func[ch]
    }

    /// Sets channel `ch`'s function: at once when disarmed (the actuator
    /// set values are forgotten, as PX4 re-creates its functions), else at
    /// the next disarm.
    pub fn set_function(&mut self, ch: usize, f: u16, armed: bool) {
        let mut next = self.pending.unwrap_or(self.func);
        next[ch] = f;
        if armed {
            self.pending = Some(next);
        } else {
            self.pending = None;
            if next != self.func {
                self.func = next;
                self.actuator_set = [f64::NAN; ACTUATOR_SETS];
            }
        }
    }

    /// Disarmed: a function change written in flight takes effect.
    pub fn disarmed(&mut self) {
        if let Some(next) = self.pending.take() {
            if next != self.func {
                self.func = next;
                self.actuator_set = [f64::NAN; ACTUATOR_SETS];
            }
        }
    }

    /// DO_SET_ACTUATOR's param1-6: each finite value is latched.
    pub fn set_actuators(&mut self, values: [f64; ACTUATOR_SETS]) {
        for (a, v) in self.actuator_set.iter_mut().zip(values) {
            if v.is_finite() {
                *a = v;
            }
        }
    }

    /// The value of function `f` this tick in [-1, 1] for a servo-like
    /// output or [0, 1] for a motor (None: no output, the disarmed value).
    fn value(&self, f: u16) -> Option<f64> {
        if !self.armed {
            return None;
        }
        match f {
            1 => Some(-1.0),
            2 => Some(1.0),
            MOTOR1..=104 => Some(self.motors[(f - MOTOR1) as usize]),
            ACTUATOR_SET1..=306 => {
                let v = self.actuator_set[(f - ACTUATOR_SET1) as usize];
                v.is_finite().then(|| v.clamp(-1.0, 1.0))
            }
            _ => None,
        }
    }

    /// The rotors' commands [0, 1]: rotor i is on channel i; records the
    /// motor commands `motors` and the arming state for the channels.
    pub fn route(&mut self, motors: [f64; 4], armed: bool) -> [f64; 4] {
        self.motors = motors;
        self.armed = armed;
        // a constant or actuator-set value on a rotor's channel: the ESC
        // reads its pulse width as a throttle (below 1000 us: stopped)
        std::array::from_fn(|i| self.value(self.func[i]).map_or(0.0, |v| v.clamp(0.0, 1.0)))
    }

    /// Each channel's pulse width [us], as ACTUATOR_OUTPUT_STATUS and
    /// SERVO_OUTPUT_RAW report them.
    pub fn pulse_widths(&self) -> [f32; CHANNELS] {
        std::array::from_fn(|ch| {
            let f = self.func[ch];
            match self.value(f) {
                None => DISARMED_US,
                Some(v) if (MOTOR1..=112).contains(&f) => MIN_US + (MAX_US - MIN_US) * v as f32,
                Some(v) => 1500.0 + 500.0 * v as f32,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motors_drive_their_channels_and_disarmed_channels_read_900() {
        let mut o = Outputs::default();
        assert_eq!(o.route([0.5; 4], false), [0.0; 4]);
        assert_eq!(o.pulse_widths(), [DISARMED_US; CHANNELS]);
        assert_eq!(o.route([0.5, 0.25, 0.0, 1.0], true), [0.5, 0.25, 0.0, 1.0]);
        let us = o.pulse_widths();
        assert_eq!(&us[..4], &[1500.0, 1250.0, 1000.0, 2000.0]);
        assert!(us[4..].iter().all(|u| *u == DISARMED_US));
    }

    #[test]
    fn actuator_set_latches_holds_and_outputs_only_when_armed() {
        let mut o = Outputs::default();
        o.set_function(4, 301, false);
        o.set_function(5, 303, false);
        o.set_actuators([0.5, f64::NAN, -2.0, 0.0, 0.0, 0.0]);
        o.route([0.0; 4], false);
        assert_eq!(o.pulse_widths()[4], DISARMED_US);
        o.route([0.0; 4], true);
        let us = o.pulse_widths();
        assert_eq!((us[4], us[5]), (1750.0, 1000.0));
        // NaN keeps the latched value
        o.set_actuators([f64::NAN; 6]);
        assert_eq!(o.pulse_widths()[4], 1750.0);
        // a function written in flight waits for the disarm
        o.set_function(4, 0, true);
        assert_eq!(o.function(4), 0);
        assert_eq!(o.function_in_force(4), 301);
        o.disarmed();
        assert_eq!(o.function_in_force(4), 0);
        assert!(o.actuator_set.iter().all(|v| v.is_nan()));
    }

    #[test]
    fn a_rotor_without_its_motor_function_stops() {
        let mut o = Outputs::default();
        // motors 1 and 2 swapped on their channels: rotor 1 gets motor 2
        o.set_function(0, 102, false);
        o.set_function(1, 101, false);
        assert_eq!(o.route([0.1, 0.2, 0.3, 0.4], true), [0.2, 0.1, 0.3, 0.4]);
        o.set_function(0, 0, false);
        assert_eq!(o.route([0.1, 0.2, 0.3, 0.4], true)[0], 0.0);
        // constant max spins it fully, constant min stops it
        o.set_function(0, 2, false);
        o.set_function(1, 1, false);
        assert_eq!(&o.route([0.1, 0.2, 0.3, 0.4], true)[..2], &[1.0, 0.0]);
    }
}
