//! A plugin's captured stdout / stderr: the last [`TAIL`] bytes are kept for error messages,
//! older output is dropped (and counted). A plugin may print as much as it likes — writing never
//! fails, so printing cannot make a guest trap — and the host's memory stays bounded.

use bytes::Bytes;
use std::collections::VecDeque;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use wasmtime_wasi::cli::{IsTerminal, StdoutStream};
use wasmtime_wasi::p2::{OutputStream, Pollable, StreamError};

/// Bytes of output kept per stream.
pub const TAIL: usize = 64 * 1024;

#[derive(Default)]
struct Buffer {
    kept: VecDeque<u8>,
    dropped: u64,
}

/// An output stream that keeps the tail of what is written to it.
#[derive(Clone, Default)]
pub struct TailPipe {
    buf: Arc<Mutex<Buffer>>,
}

impl TailPipe {
    pub fn new() -> Self {
        TailPipe::default()
    }

    fn push(&self, bytes: &[u8]) {
        let mut b = self.buf.lock().unwrap_or_else(|e| e.into_inner());
        let bytes = if bytes.len() > TAIL {
            b.dropped += (bytes.len() - TAIL) as u64;
            &bytes[bytes.len() - TAIL..]
        } else {
            bytes
        };
        let over = (b.kept.len() + bytes.len()).saturating_sub(TAIL);
        b.kept.drain(..over);
        b.dropped += over as u64;
        b.kept.extend(bytes);
    }

    /// The kept tail as text (invalid UTF-8 replaced), and how many earlier bytes were dropped.
    pub fn tail(&self) -> (String, u64) {
        let b = self.buf.lock().unwrap_or_else(|e| e.into_inner());
        let (a, c) = b.kept.as_slices();
        let mut v = Vec::with_capacity(a.len() + c.len());
        v.extend_from_slice(a);
        v.extend_from_slice(c);
        (String::from_utf8_lossy(&v).into_owned(), b.dropped)
    }

    /// Forget everything written so far.
    pub fn clear(&self) {
        let mut b = self.buf.lock().unwrap_or_else(|e| e.into_inner());
        b.kept.clear();
        b.dropped = 0;
    }
}

#[wasmtime_wasi::async_trait]
impl Pollable for TailPipe {
    async fn ready(&mut self) {}
}

#[wasmtime_wasi::async_trait]
impl OutputStream for TailPipe {
    fn write(&mut self, bytes: Bytes) -> Result<(), StreamError> {
        self.push(&bytes);
        Ok(())
    }
    fn flush(&mut self) -> Result<(), StreamError> {
        Ok(())
    }
    fn check_write(&mut self) -> Result<usize, StreamError> {
        // always room: old output makes way for new
        Ok(TAIL)
    }
}

impl tokio::io::AsyncWrite for TailPipe {
    fn poll_write(
        self: Pin<&mut Self>,
        _cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        self.push(buf);
        Poll::Ready(Ok(buf.len()))
    }
    fn poll_flush(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Poll::Ready(Ok(()))
    }
    fn poll_shutdown(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Poll::Ready(Ok(()))
    }
}

impl IsTerminal for TailPipe {
    fn is_terminal(&self) -> bool {
        false
    }
}

impl StdoutStream for TailPipe {
    fn p2_stream(&self) -> Box<dyn OutputStream> {
        Box::new(self.clone())
    }
    fn async_stream(&self) -> Box<dyn tokio::io::AsyncWrite + Send + Sync> {
        Box::new(self.clone())
    }
}

/// Text a plugin produced (error messages, names, output), made safe to print: terminal
/// control characters other than newline and tab become `�`, and anything past `max` bytes is
/// cut (at a character boundary) with a note of how much was cut.
pub fn sanitize(text: &str, max: usize) -> String {
    let mut out = String::with_capacity(text.len().min(max) + 32);
    let mut cut = 0usize;
    for (i, ch) in text.char_indices() {
        if out.len() >= max {
            cut = text.len() - i;
            break;
        }
        let bad = (ch.is_control() && ch != '\n' && ch != '\t')
            || matches!(ch, '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}');
        out.push(if bad { '\u{fffd}' } else { ch });
    }
    if cut > 0 {
        out.push_str(&format!(" … [{cut} more bytes cut]"));
    }
    out
}

/// Longest plugin-provided message the host prints.
pub const MAX_MESSAGE: usize = 2000;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_tail_and_counts_the_rest() {
        let p = TailPipe::new();
        for i in 0..10_000u32 {
            p.push(format!("line {i}\n").as_bytes());
        }
        let (t, dropped) = p.tail();
        assert!(t.len() <= TAIL);
        assert!(t.ends_with("line 9999\n"), "{}", &t[t.len() - 20..]);
        let total: usize = (0..10_000u32).map(|i| format!("line {i}\n").len()).sum();
        assert_eq!(dropped as usize + t.len(), total);
        p.push(&vec![b'x'; 3 * TAIL]);
        let (t, _) = p.tail();
        assert_eq!(t.len(), TAIL);
        assert!(t.bytes().all(|b| b == b'x'));
    }

    #[test]
    fn sanitize_strips_control_characters_and_cuts() {
        assert_eq!(sanitize("ok\n\tfine", 100), "ok\n\tfine");
        assert_eq!(sanitize("a\x1b[2Jb\x07", 100), "a\u{fffd}[2Jb\u{fffd}");
        let long = "é".repeat(5000);
        let s = sanitize(&long, 100);
        assert!(s.starts_with(&"é".repeat(50)), "{s}");
        assert!(s.contains("[9900 more bytes cut]"), "{s}");
    }
}
