//! What only fits one kind of plant (pilco-matlab keeps these in `scenarios/<task>/`, apart from
//! `base/`), reached only from the CLI commands that are about that plant: the study's Table 1
//! over the mass and friction of the double integrator (`table1`, `pilco-host optimum --table`)
//! and the velocity profiles of the AlphaBot study — the learned triangle, its rescaling and
//! their setpoints (`profile`, `profile_figure`, `pilco-host profile`). The learning loop, the
//! summary and the figures work for any plant and never call in here: their references come
//! from what a plant declares (`crate::linear`).

pub mod profile;
pub mod profile_figure;
pub mod table1;
