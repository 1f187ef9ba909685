//! The pins the `gpio` backend drives, behind a small trait: digital outputs, PWM duty, rising
//! edges counted and timed on the encoder inputs, and the ultrasonic echo's edges. On the Pi
//! `rppal` implements it (`rppal_pins.rs`, feature `gpio`); in tests and with
//! `--backend gpio-sim` a simulated pin layer (`sim_pins.rs`) produces the encoder edges and echo
//! pulses from the car model in real time, so the backend's code runs unchanged either way.
//!
//! AlphaBot pin map (BCM numbering), from Waveshare's AlphaBot demo code (`AlphaBot.py`:
//! `in1=12, in2=13, ena=6, in3=20, in4=21, enb=26`; `Ultrasonic_Ranging.py`: `TRIG = 22,
//! ECHO = 27`) and AlphaBot encoder scripts (`cntl = 7, cntr = 8`, the LM393 photo-interrupter
//! speed sensors):
//!
//! | signal | BCM | use |
//! |---|---|---|
//! | IN1, IN2 | 12, 13 | left motor direction (L298P): IN1 high = forward, IN2 high = back |
//! | ENA | 6 | left motor enable / PWM |
//! | IN3, IN4 | 20, 21 | right motor direction |
//! | ENB | 26 | right motor enable / PWM |
//! | TRIG, ECHO | 22, 27 | HC-SR04 ultrasonic ranger (facing the wall) |
//! | CNTL, CNTR | 7, 8 | left / right wheel encoders |
//!
//! L298 truth table per motor: one direction input high = drive that way at the enable's duty;
//! both low = coast (the motor is off whatever the enable does); both high with the enable on =
//! the motor shorted (fast stop, the emergency stop's brake).

use std::time::Duration;

pub const IN1: u8 = 12;
pub const IN2: u8 = 13;
pub const ENA: u8 = 6;
pub const IN3: u8 = 20;
pub const IN4: u8 = 21;
pub const ENB: u8 = 26;
pub const TRIG: u8 = 22;
pub const ECHO: u8 = 27;
pub const CNTL: u8 = 7;
pub const CNTR: u8 = 8;

/// Direction inputs (left forward, left back, right forward, right back), enables (left,
/// right), encoders (left, right).
pub const DIR: [u8; 4] = [IN1, IN2, IN3, IN4];
pub const EN: [u8; 2] = [ENA, ENB];
pub const ENCODERS: [u8; 2] = [CNTL, CNTR];
/// Every output pin, set low (motors off) when the layer opens.
pub const OUTPUTS: [u8; 7] = [IN1, IN2, IN3, IN4, ENA, ENB, TRIG];

/// PWM frequency of the motor enables (Hz).
pub const PWM_HZ: f64 = 500.0;
/// Speed of sound (m/s) for the echo's round trip.
pub const SOUND: f64 = 343.0;

/// Rising edges seen on a counting input since the layer opened.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Edges {
    pub count: u64,
    /// Time of the last one on the layer's clock (None: none yet).
    pub last: Option<Duration>,
}

/// A pin that cannot be set (the error names it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("GPIO {pin}: {message}")]
pub struct PinError {
    pub pin: u8,
    pub message: String,
}

/// What the backend needs of the hardware. Times are on the layer's own clock ([`Pins::now`]),
/// which its edge times use too.
pub trait Pins: Send {
    /// Which layer this is (`rppal`, `sim`), for messages.
    fn name(&self) -> &'static str;
    /// Set a digital output (one of [`OUTPUTS`]).
    fn write(&mut self, pin: u8, high: bool) -> Result<(), PinError>;
    /// PWM on an output: `hz` and duty cycle in [0, 1].
    fn pwm(&mut self, pin: u8, hz: f64, duty: f64) -> Result<(), PinError>;
    /// The layer's clock.
    fn now(&mut self) -> Duration;
    /// Rising edges so far on an encoder input (one of [`ENCODERS`]).
    fn edges(&mut self, pin: u8) -> Edges;
    /// On the echo input: the first rising edge after `after`, and the first falling edge after
    /// that rising edge (None: not yet).
    fn pulse(&mut self, pin: u8, after: Duration) -> (Option<Duration>, Option<Duration>);
    /// Wait (the simulated layer's physics runs in real time, so this is a real sleep too).
    fn sleep(&mut self, d: Duration) {
        std::thread::sleep(d);
    }
}

/// The first rising edge after `after` and the first falling edge after it, from a log of
/// `(time, rising)` in time order: the echo timing both layers share.
pub fn pulse_in(log: &[(Duration, bool)], after: Duration) -> (Option<Duration>, Option<Duration>) {
    let rise = log.iter().find(|(t, up)| *up && *t > after).map(|e| e.0);
    let fall = rise.and_then(|r| log.iter().find(|(t, up)| !*up && *t > r).map(|e| e.0));
    (rise, fall)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pulse_is_the_first_rise_after_the_trigger_and_the_fall_after_it() {
        let ms = Duration::from_millis;
        let log = [(ms(1), true), (ms(2), false), (ms(5), true), (ms(9), false)];
        assert_eq!(pulse_in(&log, ms(3)), (Some(ms(5)), Some(ms(9))));
        assert_eq!(pulse_in(&log, ms(0)), (Some(ms(1)), Some(ms(2))));
        assert_eq!(pulse_in(&log, ms(9)), (None, None));
        assert_eq!(pulse_in(&log[..3], ms(3)), (Some(ms(5)), None));
    }
}
