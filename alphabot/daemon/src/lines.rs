//! Reading the client's lines against a deadline. Only a complete line counts: bytes that
//! trickle in without a newline never move the deadline, so a client cannot hold a connection
//! (or the car) by sending one byte at a time.

use alphabot_protocol::MAX_LINE;
use std::io::{ErrorKind, Read};
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// Why no line came.
#[derive(Debug, PartialEq)]
pub(crate) enum NoLine {
    /// The client closed its side (a partial last line is dropped).
    Closed,
    /// The deadline passed before a complete line arrived.
    Timeout,
    /// More than [`MAX_LINE`] bytes without a newline.
    TooLong,
    /// The socket failed.
    Io,
}

/// The lines of one connection, read through a small buffer (pipelined lines are kept).
pub(crate) struct Lines {
    stream: TcpStream,
    buf: Vec<u8>,
}

impl Lines {
    pub(crate) fn new(stream: TcpStream) -> Self {
        Lines {
            stream,
            buf: Vec::with_capacity(2 * MAX_LINE),
        }
    }

    /// The next complete line (without its `\n` or `\r\n`) that arrives before `deadline`.
    pub(crate) fn next(&mut self, deadline: Instant) -> Result<Vec<u8>, NoLine> {
        loop {
            if let Some(pos) = self.buf.iter().position(|b| *b == b'\n') {
                let mut line: Vec<u8> = self.buf.drain(..=pos).collect();
                line.pop();
                if line.len() > MAX_LINE {
                    return Err(NoLine::TooLong);
                }
                if line.last() == Some(&b'\r') {
                    line.pop();
                }
                return Ok(line);
            }
            if self.buf.len() > MAX_LINE {
                return Err(NoLine::TooLong);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(NoLine::Timeout);
            }
            let wait = (deadline - now).max(Duration::from_millis(1));
            if self.stream.set_read_timeout(Some(wait)).is_err() {
                return Err(NoLine::Io);
            }
            // never more than one line's worth past what is buffered
            let mut chunk = [0u8; MAX_LINE + 1];
            let room = MAX_LINE + 1 - self.buf.len();
            match self.stream.read(&mut chunk[..room]) {
                Ok(0) => return Err(NoLine::Closed),
                Ok(n) => self.buf.extend_from_slice(&chunk[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) => {}
                Err(_) => return Err(NoLine::Io),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::net::TcpListener;

    fn pair() -> (TcpStream, Lines) {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let c = TcpStream::connect(l.local_addr().unwrap()).unwrap();
        let (s, _) = l.accept().unwrap();
        (c, Lines::new(s))
    }

    #[test]
    fn pipelined_lines_come_one_at_a_time() {
        let (mut c, mut lines) = pair();
        c.write_all(b"A 1\r\nB\n\nC").unwrap();
        let far = Instant::now() + Duration::from_secs(2);
        assert_eq!(lines.next(far).unwrap(), b"A 1");
        assert_eq!(lines.next(far).unwrap(), b"B");
        assert_eq!(lines.next(far).unwrap(), b"");
        drop(c);
        assert_eq!(lines.next(far), Err(NoLine::Closed));
    }

    #[test]
    fn trickled_bytes_do_not_move_the_deadline() {
        let (mut c, mut lines) = pair();
        let t = std::thread::spawn(move || {
            for _ in 0..20 {
                if c.write_all(b"x").is_err() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(30));
            }
        });
        let t0 = Instant::now();
        let r = lines.next(t0 + Duration::from_millis(200));
        assert_eq!(r, Err(NoLine::Timeout));
        assert!(
            t0.elapsed() < Duration::from_millis(400),
            "{:?}",
            t0.elapsed()
        );
        t.join().unwrap();
    }

    #[test]
    fn a_line_longer_than_the_limit_is_refused() {
        let (mut c, mut lines) = pair();
        let far = Instant::now() + Duration::from_secs(2);
        c.write_all(&vec![b'a'; MAX_LINE]).unwrap();
        c.write_all(b"\n").unwrap();
        assert_eq!(lines.next(far).unwrap().len(), MAX_LINE);
        c.write_all(&vec![b'a'; MAX_LINE + 1]).unwrap();
        assert_eq!(lines.next(far), Err(NoLine::TooLong));
    }
}
