//! `pilco-host report RUN` (a self-contained `report.html` in the run or sweep folder) and
//! `pilco-host watch RUN` (the live page on loopback).

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The run folder (or sweep folder) to report on.
    pub dir: PathBuf,
}

#[derive(Args, Debug)]
pub struct WatchArgs {
    /// The run folder (or sweep folder) to watch; the run may be going on in another process.
    pub dir: PathBuf,
    /// The port on 127.0.0.1 (0: any free port; the address is printed).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Stop serving after this many seconds (default: until interrupted).
    #[arg(long, value_name = "SECONDS")]
    pub seconds: Option<u64>,
}

pub fn report(a: ReportArgs) -> Result<i32> {
    let out = crate::report::write(&a.dir)?;
    println!("report: {}", out.display());
    Ok(0)
}

pub fn watch(a: WatchArgs) -> Result<i32> {
    crate::report::live::watch(&a.dir, a.port, a.seconds)
}
