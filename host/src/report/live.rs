//! The live page (`pilco-host watch RUN`, `pilco-host run --watch`): a loopback-only HTTP
//! server (tiny_http) that serves the run folder's page, regenerated on each request, and
//! `/state`, a small JSON of where the run is. The page's script polls `/state` once a second,
//! shows the search's progress, and swaps in the new page when an episode was written or the
//! run ended. Everything is read from the folder, so the run may be another process, or one
//! resumed later.

use super::run::RunFiles;
use anyhow::{Context, Result, anyhow};
use std::net::{Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The live page's script: poll `/state`, update the progress line, and reload the page's body
/// when the number of episodes or the run's completion changed.
pub const SCRIPT: &str = r#"
(function () {
  let shown = null;
  async function poll() {
    try {
      const r = await fetch('/state', {cache: 'no-store'});
      const s = await r.json();
      const key = s.episodes + ':' + s.complete;
      if (shown === null) shown = document.body.dataset.shown || key;
      const p = document.getElementById('progress');
      if (p) p.textContent = s.status + (s.complete ? ' (the run has ended)' : '');
      if (key !== shown) {
        const t = await (await fetch('/', {cache: 'no-store'})).text();
        const doc = new DOMParser().parseFromString(t, 'text/html');
        document.body.innerHTML = doc.body.innerHTML;
        document.body.dataset.shown = key;
        shown = key;
        const q = document.getElementById('progress');
        if (q) q.textContent = s.status;
      }
    } catch (e) {
      const p = document.getElementById('progress');
      if (p) p.textContent = 'the watch server is not answering (' + e + ')';
    }
  }
  poll();
  setInterval(poll, 1000);
})();
"#;

/// Where the run is, as `/state` serves it.
pub fn state(dir: &Path) -> Result<serde_json::Value> {
    if let Some(results) = super::run::read_json(&dir.join("results.json"))? {
        // a sweep folder: its results are written once the sweep is done
        let runs = results["runs"].as_array().map_or(0, |r| r.len());
        return Ok(serde_json::json!({
            "episodes": runs,
            "planned": runs,
            "complete": true,
            "status": format!("sweep of {runs} runs"),
            "progress": null,
        }));
    }
    let files = RunFiles::read(dir)?;
    Ok(serde_json::json!({
        "episodes": files.episodes().len(),
        "planned": files.planned(),
        "complete": files.complete(),
        "status": files.status(),
        "progress": files.progress,
    }))
}

/// A running watch server: its address, stopped when dropped.
pub struct Server {
    pub addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Server {
    /// Serve `dir` on 127.0.0.1:`port` (0: a free port) from a thread of its own.
    pub fn start(dir: &Path, port: u16) -> Result<Self> {
        let server = tiny_http::Server::http((Ipv4Addr::LOCALHOST, port))
            .map_err(|e| anyhow!("cannot listen on 127.0.0.1:{port}: {e}"))?;
        let addr = server
            .server_addr()
            .to_ip()
            .context("the watch server has no IP address")?;
        let stop = Arc::new(AtomicBool::new(false));
        let (dir, flag) = (dir.to_path_buf(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("watch".into())
            .spawn(move || serve(&server, &dir, &flag))
            .context("starting the watch server's thread")?;
        Ok(Server {
            addr,
            stop,
            thread: Some(thread),
        })
    }

    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Answer requests until `stop` is set (checked every 200 ms).
fn serve(server: &tiny_http::Server, dir: &PathBuf, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) {
        let req = match server.recv_timeout(Duration::from_millis(200)) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(_) => break,
        };
        let (code, kind, body) = respond(dir, req.method(), req.url());
        let header = |k: &str, v: &str| {
            tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes()).expect("a valid header")
        };
        let resp = tiny_http::Response::from_data(body)
            .with_status_code(code)
            .with_header(header("Content-Type", kind))
            .with_header(header("Cache-Control", "no-store"))
            .with_header(header("X-Content-Type-Options", "nosniff"));
        // a client that went away is not the server's problem
        let _ = req.respond(resp);
    }
}

/// (status, content type, body) for one request.
fn respond(dir: &Path, method: &tiny_http::Method, url: &str) -> (u16, &'static str, Vec<u8>) {
    const HTML: &str = "text/html; charset=utf-8";
    const JSON: &str = "application/json";
    if *method != tiny_http::Method::Get {
        return (405, "text/plain", b"only GET\n".to_vec());
    }
    let path = url.split('?').next().unwrap_or("");
    let failed = |e: anyhow::Error| {
        let text = format!("{e:#}");
        (500, "text/plain; charset=utf-8", text.into_bytes())
    };
    match path {
        "/" | "/index.html" => match super::page(dir, true) {
            Ok(p) => (200, HTML, p.into_bytes()),
            Err(e) => failed(e),
        },
        "/state" => match state(dir) {
            Ok(s) => (200, JSON, s.to_string().into_bytes()),
            Err(e) => failed(e),
        },
        _ => (404, "text/plain", b"not found\n".to_vec()),
    }
}

/// `pilco-host watch`: serve `dir` until interrupted, or for `seconds` when given.
pub fn watch(dir: &Path, port: u16, seconds: Option<u64>) -> Result<i32> {
    if !dir.is_dir() {
        anyhow::bail!("{} is not a folder", dir.display());
    }
    // fail now, not in the browser, when the folder is not a run or a sweep
    super::page(dir, true)?;
    let server = Server::start(dir, port)?;
    println!(
        "watching {} at {} (Ctrl-C to stop)",
        dir.display(),
        server.url()
    );
    let until = seconds.map(|s| Instant::now() + Duration::from_secs(s));
    loop {
        std::thread::sleep(Duration::from_millis(200));
        if until.is_some_and(|t| Instant::now() >= t) {
            return Ok(0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_folder() -> tempfile::TempDir {
        let d = tempfile::tempdir().unwrap();
        let run = serde_json::json!({
            "plant": {"name": "<b>plant</b>", "version": "1", "sha256": "ab", "path": "p.wasm"},
            "config": {"seed": 3, "random-episodes": 1, "learning-episodes": 2},
        });
        std::fs::write(d.path().join("run.json"), run.to_string()).unwrap();
        d
    }

    #[test]
    fn the_server_answers_get_of_the_page_and_the_state_only() {
        let d = run_folder();
        let get = tiny_http::Method::Get;
        let (code, kind, body) = respond(d.path(), &get, "/");
        assert_eq!((code, kind), (200, "text/html; charset=utf-8"));
        let page = String::from_utf8(body).unwrap();
        assert!(
            page.contains("&lt;b&gt;plant&lt;/b&gt;"),
            "the plant's name is escaped"
        );
        assert!(page.contains("id=\"progress\"") && page.contains("setInterval(poll"));
        let (code, _, body) = respond(d.path(), &get, "/state?x=1");
        assert_eq!(code, 200);
        let s: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(
            (s["episodes"].as_u64(), s["planned"].as_u64()),
            (Some(0), Some(3))
        );
        assert_eq!(s["complete"], false);
        assert_eq!(respond(d.path(), &get, "/run.json").0, 404);
        assert_eq!(respond(d.path(), &get, "/../../etc/passwd").0, 404);
        assert_eq!(respond(d.path(), &tiny_http::Method::Post, "/").0, 405);
        // a progress file shows in the status; a half-written one is ignored
        std::fs::write(
            d.path().join("progress.json"),
            r#"{"episode": 1, "search": "from the previous policy", "iteration": 4, "max_iterations": 150, "j": 12.5}"#,
        )
        .unwrap();
        let s = state(d.path()).unwrap();
        assert!(
            s["status"]
                .as_str()
                .unwrap()
                .contains("iteration 4 of 150, J = 12.5000"),
            "{s}"
        );
        std::fs::write(d.path().join("progress.json"), "{\"episode\": 1, \"sea").unwrap();
        assert!(state(d.path()).unwrap()["progress"].is_null());
    }

    #[test]
    fn a_folder_that_is_no_run_is_an_error_naming_it() {
        let d = tempfile::tempdir().unwrap();
        let (code, _, body) = respond(d.path(), &tiny_http::Method::Get, "/");
        assert_eq!(code, 500);
        assert!(
            String::from_utf8(body)
                .unwrap()
                .contains("is not a run folder")
        );
    }

    #[test]
    fn the_server_listens_on_loopback_and_stops_when_dropped() {
        let d = run_folder();
        let server = Server::start(d.path(), 0).unwrap();
        assert!(server.addr.ip().is_loopback());
        let addr = server.addr;
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        use std::io::{Read, Write};
        s.write_all(b"GET /state HTTP/1.0\r\n\r\n").unwrap();
        let mut reply = String::new();
        s.read_to_string(&mut reply).unwrap();
        assert!(
            reply.starts_with("HTTP/1.0 200") || reply.starts_with("HTTP/1.1 200"),
            "{reply}"
        );
        drop(server);
        // tiny_http closes its listener from its own accept thread, which
        // Drop wakes but does not join: allow it a bounded moment to go.
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while std::net::TcpStream::connect(addr).is_ok() {
            assert!(
                std::time::Instant::now() < deadline,
                "still listening 10 s after the drop"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}
