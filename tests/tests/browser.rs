//! The report and the live page in a real browser: headless Chromium (Debian's `chromium`),
//! driven over WebDriver by Debian's `chromedriver`. The report of a short run must render its
//! episode table and every figure; the live page of a run in progress must show a new episode
//! after it is written, without a reload by hand. Screenshots go to
//! `<target>/test-scratch/screenshots/` (`docs/screenshots/` holds copies for the README).
//!
//! Without Chromium or chromedriver the test says so and passes, unless
//! `PILCO_REQUIRE_CHROMIUM=1` (CI, which installs them).

use base64::Engine;
use pilco_tests::{Killed as Kill, PLUGIN_DIR, free_port, plugin, run_host, scratch_dir};
use serde_json::{Value, json};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn find(env: &str, default: &str) -> Option<PathBuf> {
    let p = std::env::var_os(env).map_or_else(|| PathBuf::from(default), PathBuf::from);
    p.is_file().then_some(p)
}

/// Chromium and chromedriver, or None (with a message) where they are missing and not required.
fn browser() -> Option<(PathBuf, PathBuf)> {
    let found = (
        find("PILCO_CHROMIUM", "/usr/bin/chromium"),
        find("PILCO_CHROMEDRIVER", "/usr/bin/chromedriver"),
    );
    if let (Some(c), Some(d)) = found {
        return Some((c, d));
    }
    assert!(
        std::env::var("PILCO_REQUIRE_CHROMIUM").map_or(true, |v| v != "1"),
        "Chromium or chromedriver is missing (apt-get install chromium chromium-driver) and PILCO_REQUIRE_CHROMIUM=1"
    );
    eprintln!(
        "skipped: Chromium or chromedriver not found (apt-get install chromium chromium-driver; or set PILCO_CHROMIUM and PILCO_CHROMEDRIVER)"
    );
    None
}

/// One WebDriver session on a chromedriver of its own.
struct Driver {
    agent: ureq::Agent,
    base: String,
    _driver: Kill,
}

impl Driver {
    fn start(chromium: &Path, chromedriver: &Path) -> Self {
        let port = free_port();
        let child = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("starting chromedriver");
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .timeout_global(Some(Duration::from_secs(60)))
            .http_status_as_error(false)
            .build()
            .into();
        let root = format!("http://127.0.0.1:{port}");
        let t0 = Instant::now();
        while agent.get(&format!("{root}/status")).call().is_err() {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "chromedriver did not answer within 20 s"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": chromium.to_str().unwrap(),
                "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1280,1600"],
            },
        }}});
        let v: Value = agent
            .post(&format!("{root}/session"))
            .send_json(&caps)
            .expect("a session")
            .body_mut()
            .read_json()
            .unwrap();
        let id = v["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session: {v}"))
            .to_string();
        Driver {
            agent,
            base: format!("{root}/session/{id}"),
            _driver: Kill(child),
        }
    }

    fn post(&self, path: &str, body: Value) -> Value {
        let v: Value = self
            .agent
            .post(&format!("{}/{path}", self.base))
            .send_json(&body)
            .unwrap()
            .body_mut()
            .read_json()
            .unwrap();
        assert!(v["value"]["error"].is_null(), "WebDriver {path}: {v}");
        v["value"].clone()
    }

    fn open(&self, url: &str) {
        self.post("url", json!({"url": url}));
    }

    /// Run `script` (a function body) in the page; its return value.
    fn js(&self, script: &str) -> Value {
        self.post("execute/sync", json!({"script": script, "args": []}))
    }

    /// Wait (at most `secs`) until `script` returns true.
    fn wait_for(&self, script: &str, secs: u64, what: &str) {
        let t0 = Instant::now();
        while self.js(script) != json!(true) {
            assert!(
                t0.elapsed() < Duration::from_secs(secs),
                "{what}: not within {secs} s"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn screenshot(&self, to: &Path) {
        let v: Value = self
            .agent
            .get(&format!("{}/screenshot", self.base))
            .call()
            .unwrap()
            .body_mut()
            .read_json()
            .unwrap();
        let png = base64::engine::general_purpose::STANDARD
            .decode(v["value"].as_str().expect("a screenshot"))
            .unwrap();
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::write(to, png).unwrap();
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.agent.delete(&self.base).call();
    }
}

const ROWS: &str = "return document.querySelectorAll('#episodes tbody tr').length;";
/// Every embedded figure decoded and drawn (a broken image has naturalWidth 0).
const FIGURES_DRAWN: &str = "const i = [...document.querySelectorAll('figure.fig img')]; \
    return i.length >= 2 && i.filter(x => x.closest('details') === null || x.closest('details').open).every(x => x.complete && x.naturalWidth > 100);";

fn json_file(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn the_report_and_the_live_page_render_in_chromium() {
    let Some((chromium, chromedriver)) = browser() else {
        return;
    };
    let base = scratch_dir("browser");
    let shots = Path::new(PLUGIN_DIR)
        .parent()
        .unwrap()
        .join("test-scratch/screenshots");
    let run = base.join("run");
    let (code, out, err) = run_host(&[
        "run",
        "--plant",
        plugin("double_integrator").to_str().unwrap(),
        "--episodes",
        "2",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let (code, out, err) = run_host(&["report", run.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    let report = run.join("report.html");
    assert!(out.contains(report.to_str().unwrap()), "{out}");

    let driver = Driver::start(&chromium, &chromedriver);
    // the report, from the file alone
    driver.open(&format!("file://{}", report.display()));
    assert_eq!(driver.js(ROWS), json!(3), "the report's episode table");
    driver.wait_for(FIGURES_DRAWN, 20, "the report's figures");
    let text = driver.js("return document.body.innerText;");
    let text = text.as_str().unwrap();
    for want in [
        "double-integrator",
        "rbf-policy",
        "saturating-cost",
        "sha256",
        "seed = ",
        "complete: 3 of 3 episodes",
    ] {
        assert!(text.contains(want), "the report lacks {want:?}");
    }
    driver.screenshot(&shots.join("report.png"));

    // the live page of a run in progress: the folder as it was before its last episode
    let live = base.join("live");
    std::fs::create_dir_all(live.join("episodes")).unwrap();
    for f in ["run.json", "config.toml"] {
        std::fs::copy(run.join(f), live.join(f)).unwrap();
    }
    for f in ["ep-000.json", "ep-001.json"] {
        std::fs::copy(run.join("episodes").join(f), live.join("episodes").join(f)).unwrap();
    }
    let _ = std::fs::create_dir_all(live.join("figures"));
    for f in ["cost.svg", "states.svg", "episode-001.svg"] {
        std::fs::copy(run.join("figures").join(f), live.join("figures").join(f)).unwrap();
    }
    let mut summary = json_file(&run.join("summary.json"));
    let full = summary.clone();
    summary["episodes"].as_array_mut().unwrap().pop();
    summary["complete"] = json!(false);
    std::fs::write(live.join("summary.json"), summary.to_string()).unwrap();
    std::fs::write(
        live.join("progress.json"),
        json!({"episode": 2, "search": "from the previous policy", "iteration": 17, "max_iterations": 150, "j": 15.25, "done": false}).to_string(),
    )
    .unwrap();

    let mut watch = Kill(
        Command::new(pilco_tests::host_bin())
            .args([
                "watch",
                live.to_str().unwrap(),
                "--port",
                "0",
                "--seconds",
                "120",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut line = String::new();
    BufReader::new(watch.0.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://127.0.0.1:"))
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    driver.open(&url);
    assert_eq!(
        driver.js(ROWS),
        json!(2),
        "the live page before the episode"
    );
    driver.wait_for(
        "const p = document.getElementById('progress'); return p !== null && p.textContent.includes('iteration 17 of 150');",
        15,
        "the search's progress on the live page",
    );
    driver.screenshot(&shots.join("live-before.png"));
    // the run writes its next episode (as the study does: the episode, then the summary)
    std::fs::copy(
        run.join("episodes/ep-002.json"),
        live.join("episodes/ep-002.json"),
    )
    .unwrap();
    std::fs::copy(
        run.join("figures/episode-002.svg"),
        live.join("figures/episode-002.svg"),
    )
    .unwrap();
    let tmp = live.join("summary.json.tmp");
    std::fs::write(&tmp, full.to_string()).unwrap();
    std::fs::rename(&tmp, live.join("summary.json")).unwrap();
    driver.wait_for(
        &format!("{} return n === 3;", ROWS.replace("return ", "const n = ")),
        15,
        "the new episode on the live page",
    );
    driver.wait_for(
        "return document.getElementById('status').textContent.startsWith('complete');",
        15,
        "the run's end on the live page",
    );
    driver.wait_for(FIGURES_DRAWN, 20, "the live page's figures");
    driver.screenshot(&shots.join("live-after.png"));
}
