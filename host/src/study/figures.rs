//! Figures of a run (placeholder until the plots are drawn).
use super::Study;

pub fn write_all(_study: &Study) -> anyhow::Result<()> {
    Ok(())
}
