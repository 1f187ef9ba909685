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
    let text = std::fs::read_to_string(calibration)
        .map_err(|e| format!("{}: {e}", calibration.display()))?;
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
    std::fs::write(
        out,
        format!(
            "# alphabot-daemon refit of {} to {}: [car] works as --params\n{body}",
            calibration.display(),
            run.display()
        ),
    )
    .map_err(|e| format!("{}: {e}", out.display()))?;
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

/// Run the calibration on `backend` and write its file to `out`.
pub fn calibrate(backend: &mut dyn crate::Backend, out: &std::path::Path) -> Result<(), String> {
    use crate::{calibrate, calibrate_fit, calibration::Calibration};
    let nominal = backend.params().clone();
    let rec = calibrate::record(backend, &mut |m| eprintln!("calibrate: {m}"))?;
    let fit = calibrate_fit::fit(&nominal, &rec);
    let cal = Calibration::new(&nominal, &rec, &fit);
    let text = cal.to_toml()?;
    std::fs::write(out, text).map_err(|e| format!("{}: {e}", out.display()))?;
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
