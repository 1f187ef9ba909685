//! Property-driven fuzzing of the daemon's protocol handling: arbitrary lines never panic the
//! parser or the request handler, every reply is one well-formed line, and a live daemon fed
//! random bytes keeps serving.

use alphabot_daemon::{CarParams, Config, Daemon, SimBackend, SimCar, spawn_sim};
use alphabot_protocol::{MAX_LINE, Reply, Request};
use proptest::prelude::*;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::time::Duration;

fn token() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("HELLO".to_string()),
        Just("RESET".to_string()),
        Just("STEP".to_string()),
        Just("STOP".to_string()),
        Just("STATUS".to_string()),
        Just("1".to_string()),
        Just("-2.5".to_string()),
        Just("nan".to_string()),
        Just("1e308".to_string()),
        Just("18446744073709551616".to_string()),
        "[ -~]{0,12}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]

    #[test]
    fn the_parser_never_panics(line in "\\PC{0,300}") {
        let _ = Request::parse(&line);
        let _ = Reply::parse(&line);
    }

    #[test]
    fn handled_requests_give_one_bounded_line(tokens in proptest::collection::vec(token(), 0..6), hello in any::<bool>()) {
        let d = Daemon::new(Box::new(SimBackend::new(SimCar::new(CarParams::default(), 1), false)), Config::default());
        let line = tokens.join(" ");
        let mut h = hello;
        match Request::parse(&line) {
            Ok(req) => {
                let (reply, _) = d.handle(req, &mut h);
                if let Some(r) = reply {
                    let text = r.to_string();
                    prop_assert!(!text.contains('\n') && text.len() <= MAX_LINE, "{text:?}");
                    prop_assert!(Reply::parse(&text).is_ok(), "{text:?}");
                }
            }
            Err(e) => prop_assert!(!e.0.is_empty()),
        }
    }
}

#[test]
fn a_live_daemon_survives_random_bytes() {
    let addr = spawn_sim(
        "127.0.0.1:0",
        CarParams::default(),
        Config::default(),
        false,
        1,
    )
    .unwrap();
    let mut rng = pilco_gauss::rng::Rng::new(11);
    for round in 0..60 {
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        let n = (rng.next_u64() % 600) as usize;
        let bytes: Vec<u8> = (0..n)
            .map(|_| match rng.next_u64() % 5 {
                0 => b'\n',
                1 => b' ',
                _ => (rng.next_u64() % 256) as u8,
            })
            .collect();
        let _ = s.write_all(&bytes);
        let _ = s.write_all(if round % 2 == 0 {
            b"\nHELLO 1\n"
        } else {
            b"\n"
        });
        let _ = s.shutdown(std::net::Shutdown::Write);
        let mut sink = Vec::new();
        let _ = s.read_to_end(&mut sink);
        drop(s);
    }
    // still serving
    std::thread::sleep(Duration::from_millis(50));
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let mut r = BufReader::new(s.try_clone().unwrap());
    writeln!(s, "HELLO 1").unwrap();
    let mut line = String::new();
    r.read_line(&mut line).unwrap();
    assert!(line.starts_with("HELLO 1"), "{line:?}");
}
