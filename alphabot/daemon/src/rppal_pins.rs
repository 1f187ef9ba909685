//! The pin layer on the Raspberry Pi (feature `gpio`): rppal's GPIO, with the kernel's edge
//! timestamps for the encoders and the echo (a thread that is scheduled late does not stretch
//! a measured echo). The kernel stamps edges on its own clock; the layer maps them onto its
//! clock ([`Pins::now`], an `Instant`) by the smallest gap seen between an edge's stamp and
//! its callback's arrival, so edge ages and echo widths never depend on which clock the
//! kernel uses.

use crate::pins::{ECHO, ENCODERS, Edges, OUTPUTS, PinError, Pins, pulse_in};
use rppal::gpio::{Event, Gpio, InputPin, OutputPin, Trigger};
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The layer's clock and the offset from the kernel's edge stamps onto it.
struct Clock {
    base: Instant,
    /// Smallest (arrival − stamp) seen, ns; `i64::MAX` before the first edge.
    offset: AtomicI64,
}

impl Clock {
    /// An edge arrived: refine the offset, return the stamp on the layer's clock (ns).
    fn arrived(&self, e: &Event) -> u64 {
        let arrival = self.base.elapsed().as_nanos() as i64;
        let raw = e.timestamp.as_nanos() as i64;
        self.offset.fetch_min(arrival - raw, Ordering::Relaxed);
        (raw + self.offset.load(Ordering::Relaxed)).max(1) as u64
    }
}

struct Counter {
    count: AtomicU64,
    /// Last edge on the layer's clock (ns; 0: none).
    last: AtomicU64,
}

pub struct RppalPins {
    clock: Arc<Clock>,
    outputs: Vec<(u8, OutputPin)>,
    counters: [Arc<Counter>; 2],
    echo_log: Arc<Mutex<Vec<(Duration, bool)>>>,
    // kept open: dropping an input ends its interrupts
    _inputs: Vec<InputPin>,
}

fn gpio_err(pin: u8, e: impl std::fmt::Display) -> PinError {
    PinError {
        pin,
        message: e.to_string(),
    }
}

impl RppalPins {
    /// Open the AlphaBot's pins: outputs low, encoders with pull-ups counting rising edges, the
    /// echo timing both edges.
    pub fn open() -> Result<Self, String> {
        let g = Gpio::new().map_err(|e| format!("cannot open the GPIO: {e}"))?;
        let clock = Arc::new(Clock {
            base: Instant::now(),
            offset: AtomicI64::new(i64::MAX),
        });
        let mut outputs = Vec::new();
        for n in OUTPUTS {
            let pin = g.get(n).map_err(|e| gpio_err(n, e).to_string())?;
            outputs.push((n, pin.into_output_low()));
        }
        let counters = [0, 1].map(|_| {
            Arc::new(Counter {
                count: AtomicU64::new(0),
                last: AtomicU64::new(0),
            })
        });
        let mut inputs = Vec::new();
        for (i, n) in ENCODERS.into_iter().enumerate() {
            let mut pin = g
                .get(n)
                .map_err(|e| gpio_err(n, e).to_string())?
                .into_input_pullup();
            let (c, clk) = (counters[i].clone(), clock.clone());
            pin.set_async_interrupt(Trigger::RisingEdge, None, move |e| {
                c.last.store(clk.arrived(&e), Ordering::Relaxed);
                c.count.fetch_add(1, Ordering::Relaxed);
            })
            .map_err(|e| format!("encoder interrupt on GPIO {n}: {e}"))?;
            inputs.push(pin);
        }
        let echo_log = Arc::new(Mutex::new(Vec::new()));
        let mut echo = g
            .get(ECHO)
            .map_err(|e| gpio_err(ECHO, e).to_string())?
            .into_input();
        let (log, clk) = (echo_log.clone(), clock.clone());
        echo.set_async_interrupt(Trigger::Both, None, move |e| {
            let t = Duration::from_nanos(clk.arrived(&e));
            let mut l = log.lock().unwrap_or_else(|p| p.into_inner());
            if l.len() >= 64 {
                l.drain(..32);
            }
            l.push((t, e.trigger == Trigger::RisingEdge));
        })
        .map_err(|e| format!("echo interrupt on GPIO {ECHO}: {e}"))?;
        inputs.push(echo);
        Ok(RppalPins {
            clock,
            outputs,
            counters,
            echo_log,
            _inputs: inputs,
        })
    }

    fn output(&mut self, pin: u8) -> Result<&mut OutputPin, PinError> {
        self.outputs
            .iter_mut()
            .find(|(n, _)| *n == pin)
            .map(|(_, p)| p)
            .ok_or_else(|| gpio_err(pin, "not an output of the AlphaBot pin map"))
    }
}

impl Pins for RppalPins {
    fn name(&self) -> &'static str {
        "rppal"
    }
    fn write(&mut self, pin: u8, high: bool) -> Result<(), PinError> {
        let p = self.output(pin)?;
        if high {
            p.set_high()
        } else {
            p.set_low()
        }
        Ok(())
    }
    fn pwm(&mut self, pin: u8, hz: f64, duty: f64) -> Result<(), PinError> {
        self.output(pin)?
            .set_pwm_frequency(hz, duty.clamp(0.0, 1.0))
            .map_err(|e| gpio_err(pin, e))
    }
    fn now(&mut self) -> Duration {
        self.clock.base.elapsed()
    }
    fn edges(&mut self, pin: u8) -> Edges {
        match ENCODERS.iter().position(|&e| e == pin) {
            Some(i) => {
                let c = &self.counters[i];
                let last = c.last.load(Ordering::Relaxed);
                Edges {
                    count: c.count.load(Ordering::Relaxed),
                    last: (last > 0).then(|| Duration::from_nanos(last)),
                }
            }
            None => Edges::default(),
        }
    }
    fn pulse(&mut self, pin: u8, after: Duration) -> (Option<Duration>, Option<Duration>) {
        if pin != ECHO {
            return (None, None);
        }
        let l = self.echo_log.lock().unwrap_or_else(|p| p.into_inner());
        pulse_in(&l, after)
    }
}
