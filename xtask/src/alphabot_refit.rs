//! `cargo xtask alphabot --refit`: run the car's learning and, after each car episode, refit
//! the car model to the car's episodes so far (`alphabot-daemon refit`), printing how far the
//! calibrated and the refitted simulation are from the newest; at the end the whole table.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// Run `car` (the car's `pilco-host run`), refitting after each episode in `<out>/car`.
pub fn car_with_refit(
    car: &mut Command,
    bin: &Path,
    params: Option<&Path>,
    cal: &Path,
    out: &Path,
) -> Result<(), String> {
    // after each car episode: the car model refitted to the episodes so far, and how far
    // the calibrated and the refitted simulation are from the newest one
    let refit = |quiet: bool| -> Result<String, String> {
        let mut cmd = Command::new(bin.join("alphabot-daemon"));
        if let Some(p) = params {
            cmd.arg("--params").arg(p);
        }
        cmd.arg("refit")
            .arg("--calibration")
            .arg(cal)
            .arg("--run")
            .arg(out.join("car"))
            .arg("--out")
            .arg(out.join("refit.toml"));
        let r = cmd.output().map_err(|e| format!("{cmd:?}: {e}"))?;
        if !quiet {
            eprint!("{}", String::from_utf8_lossy(&r.stderr));
        }
        if !r.status.success() {
            return Err(String::from_utf8_lossy(&r.stderr).into_owned());
        }
        Ok(String::from_utf8_lossy(&r.stdout).into_owned())
    };
    eprintln!("xtask: running {car:?}");
    let mut child = car.spawn().map_err(|e| format!("{car:?}: {e}"))?;
    let episodes = out.join("car").join("episodes");
    let mut seen = 0;
    let status = loop {
        let done = child.try_wait().map_err(|e| e.to_string())?;
        let n = std::fs::read_dir(&episodes).map_or(0, |d| d.count());
        if n > seen {
            // an episode being written is retried at the next look
            if let Ok(table) = refit(true) {
                seen = n;
                if let Some(last) = table.lines().last() {
                    eprintln!("xtask: refit, rms x (m) v (m/s) calibrated | refitted: {last}");
                }
            }
        }
        if let Some(s) = done {
            break s;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    if !status.success() {
        return Err(format!("{car:?} failed ({status})"));
    }
    print!("{}", refit(false)?);
    Ok(())
}
