//! The daemon's one-off commands (`alphabot-daemon calibrate`, `refit`): the procedure or the
//! episodes, the fit, the report on the terminal, and the file.

use crate::car::CarParams;

/// Refit the calibrated car (the file `calibration`) to the episodes of the run folder `run`,
/// the duties rebuilt with the car daemon's parameters `daemon` and control bound `u_max`;
/// print the errors per episode, write the refitted car to `out`.
pub fn refit(
    daemon: &CarParams,
    calibration: &std::path::Path,
    run: &std::path::Path,
    out: &std::path::Path,
    u_max: f64,
) -> Result<(), String> {
    use crate::{calibration::params_from_toml, refit};
    check_out(out, "refit --out")?;
    refit::check_car_run(run)?;
    let text = pilco_files::read_regular_text(calibration, crate::MAX_INPUT)
        .map_err(|e| format!("--calibration: {e}"))?;
    let cal = params_from_toml(&text, &calibration.display().to_string())?;
    let eps = refit::episodes(run, daemon, u_max)?;
    let r = refit::refit(&cal, &eps);
    println!("episode  calibrated: rms x (m)  v (m/s)   refitted: rms x (m)  v (m/s)");
    for e in &r.episodes {
        println!(
            "{:7}  {:>19.3}  {:>7.3}   {:>18.3}  {:>7.3}",
            e.episode, e.before[0], e.before[1], e.after[0], e.after[1]
        );
    }
    let body = toml::to_string(&r).map_err(|e| e.to_string())?;
    pilco_files::write_atomic(
        out,
        format!(
            "# alphabot-daemon refit of {} to {}: [car] works as --params\n{body}",
            calibration.display(),
            run.display()
        )
        .as_bytes(),
    )
    .map_err(|e| e.to_string())?;
    eprintln!(
        "refit over {} periods of {} episodes: rms {:.3} m / {:.3} m/s; written to {}",
        r.fit.periods,
        r.episodes.len(),
        r.fit.rms_x,
        r.fit.rms_v,
        out.display()
    );
    Ok(())
}

/// Check before any work that `out` can be written: its folder exists, and it is not a
/// directory, a FIFO or a device (an existing regular file is replaced).
pub fn check_out(out: &std::path::Path, flag: &str) -> Result<(), String> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    if !dir.is_dir() {
        return Err(format!(
            "{flag} {}: the folder {} does not exist",
            out.display(),
            dir.display()
        ));
    }
    if let Ok(m) = std::fs::metadata(out)
        && !m.is_file()
    {
        return Err(format!(
            "{flag} {}: exists and is not a regular file",
            out.display()
        ));
    }
    // the folder must take a new file (a temporary, removed at once)
    tempfile_probe(dir).map_err(|e| {
        format!(
            "{flag} {}: cannot write in {}: {e}",
            out.display(),
            dir.display()
        )
    })
}

fn tempfile_probe(dir: &std::path::Path) -> std::io::Result<()> {
    let p = dir.join(format!(".alphabot-daemon-probe-{}.tmp", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&p)?;
    std::fs::remove_file(&p)
}

/// Run the calibration on `backend` and write its file to `out`.
pub fn calibrate(backend: &mut dyn crate::Backend, out: &std::path::Path) -> Result<(), String> {
    use crate::{calibrate, calibrate_fit, calibration::Calibration};
    let nominal = backend.params().clone();
    let rec = calibrate::record(backend, &mut |m| eprintln!("calibrate: {m}"))?;
    let fit = calibrate_fit::fit(&nominal, &rec);
    let cal = Calibration::new(&nominal, &rec, &fit);
    let text = cal.to_toml()?;
    pilco_files::write_atomic(out, text.as_bytes()).map_err(|e| e.to_string())?;
    eprintln!(
        "calibrate: fit over {} periods, rms {:.3} m / {:.3} m/s; top speed {:.3} m/s, time constant {:.3} s, dead zone {:.3}; written to {}",
        cal.fit.periods,
        cal.fit.rms_x,
        cal.fit.rms_v,
        cal.measured.top_speed,
        cal.measured.time_constant,
        cal.car.dead_zone,
        out.display()
    );
    Ok(())
}
