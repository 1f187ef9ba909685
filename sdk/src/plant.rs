//! Writing a plant plugin: implement [`Plant`] and call [`crate::export_plant!`].
//!
//! The SDK's wrapper ([`PlantCell`]) does the contract's chores so a plant does not have to:
//! unknown or badly typed settings are refused before [`Plant::set`] sees them, a failed
//! `configure` leaves the previous configuration in place, `step` before `reset`, wrong-length
//! or NaN controls are errors, controls are clipped to the declared bounds, and the time since
//! `reset` is counted in steps of `dt` unless the plant reports its own clock.

pub use crate::bindings::plant_world::exports::pilco::plugin::plant::{
    LinearModel, Observation, PlantInfo, StateEntry, StateLimit, SuggestedFor, SuggestedSetting,
    Task, Variable,
};
use crate::checks;
use crate::settings;
use crate::types::{PluginError, Setting, SettingValue};

/// A plant. `Default` is the unconfigured plant with its default settings.
pub trait Plant: Default + Clone + 'static {
    /// Description under the current settings (dims, bounds, dt, settings with defaults).
    fn info(&self) -> PlantInfo;

    /// Apply one setting (its key is known and declared in `info().settings`). Return the reason
    /// on a bad value, e.g. `Err("must be > 0".into())`.
    fn set(&mut self, key: &str, value: &SettingValue) -> Result<(), String> {
        let _ = value;
        Err(format!(
            "setting {key} is declared but not handled by this plant"
        ))
    }

    /// Check the settings together after they were applied one by one.
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }

    /// Start an episode; return the initial observed state (length D).
    fn reset(&mut self, seed: u64, episode: u32) -> Result<Vec<f64>, PluginError>;

    /// Apply `control` (length U, already clipped to the bounds) for `dt` seconds; return the next
    /// observed state (length D).
    fn step(&mut self, control: &[f64]) -> Result<Vec<f64>, PluginError>;

    /// The noise-free state, if the plant knows it.
    fn truth(&self) -> Option<Vec<f64>> {
        None
    }

    /// The plant's own clock since `reset` (s); by default the SDK counts steps × dt.
    fn time(&self) -> Option<f64> {
        None
    }

    /// Whether the plant has stopped following the controls this episode (e.g. an emergency
    /// stop); once true, true until the next `reset`. Plants without such a stop keep the default.
    fn halted(&self) -> bool {
        false
    }

    /// End the episode (bridges stop the motors).
    fn stop(&mut self) -> Result<(), PluginError> {
        Ok(())
    }
}

/// The wrapper the export macro keeps per instance.
pub struct PlantCell<T: Plant> {
    plant: T,
    /// `plant.info()` under the current settings (it only changes in `configure`).
    info: PlantInfo,
    steps: Option<u64>,
}

impl<T: Plant> Default for PlantCell<T> {
    fn default() -> Self {
        let plant = T::default();
        let info = plant.info();
        PlantCell {
            plant,
            info,
            steps: None,
        }
    }
}

impl<T: Plant> PlantCell<T> {
    pub fn describe(&self) -> PlantInfo {
        self.info.clone()
    }

    pub fn configure(&mut self, s: Vec<Setting>) -> Result<PlantInfo, PluginError> {
        let mut next = self.plant.clone();
        let specs = next.info().settings;
        settings::apply(&specs, &s, |k, v| next.set(k, v))?;
        next.validate()
            .map_err(|reason| PluginError::Other(format!("inconsistent settings: {reason}")))?;
        self.plant = next;
        self.info = self.plant.info();
        self.steps = None;
        Ok(self.info.clone())
    }

    fn observation(&self, state: Vec<f64>) -> Result<Observation, PluginError> {
        let info = &self.info;
        if state.len() != info.state.len() || state.iter().any(|x| !x.is_finite()) {
            return Err(PluginError::Other(format!(
                "plant returned an invalid state {state:?} (expected {} finite entries)",
                info.state.len()
            )));
        }
        let time = self
            .plant
            .time()
            .unwrap_or(self.steps.unwrap_or(0) as f64 * info.dt);
        Ok(Observation {
            state,
            time,
            truth: self.plant.truth(),
            halted: self.plant.halted(),
        })
    }

    pub fn reset(&mut self, seed: u64, episode: u32) -> Result<Observation, PluginError> {
        self.steps = None;
        let x = self.plant.reset(seed, episode)?;
        self.steps = Some(0);
        self.observation(x)
    }

    pub fn step(&mut self, control: Vec<f64>) -> Result<Observation, PluginError> {
        let Some(k) = self.steps else {
            return Err(PluginError::BadState("step called before reset".into()));
        };
        let info = &self.info;
        checks::vector("control", &control, info.control.len())?;
        let u: Vec<f64> = control
            .iter()
            .enumerate()
            .map(|(i, x)| x.clamp(info.control_min[i], info.control_max[i]))
            .collect();
        let x = self.plant.step(&u)?;
        self.steps = Some(k + 1);
        self.observation(x)
    }

    pub fn stop(&mut self) -> Result<(), PluginError> {
        self.plant.stop()
    }
}

/// Export a [`Plant`] implementation as the component's `plant` interface.
#[macro_export]
macro_rules! export_plant {
    ($t:ty) => {
        const _: () = {
            use $crate::bindings::plant_world::exports::pilco::plugin::plant as __w;
            ::std::thread_local! {
                static __CELL: ::std::cell::RefCell<$crate::plant::PlantCell<$t>> = ::std::cell::RefCell::new(::std::default::Default::default());
            }
            struct __PilcoPlant;
            impl __w::Guest for __PilcoPlant {
                fn describe() -> __w::PlantInfo {
                    __CELL.with(|c| c.borrow().describe())
                }
                fn configure(s: ::std::vec::Vec<$crate::types::Setting>) -> ::std::result::Result<__w::PlantInfo, $crate::types::PluginError> {
                    __CELL.with(|c| c.borrow_mut().configure(s))
                }
                fn reset(seed: u64, episode: u32) -> ::std::result::Result<__w::Observation, $crate::types::PluginError> {
                    __CELL.with(|c| c.borrow_mut().reset(seed, episode))
                }
                fn step(u: ::std::vec::Vec<f64>) -> ::std::result::Result<__w::Observation, $crate::types::PluginError> {
                    __CELL.with(|c| c.borrow_mut().step(u))
                }
                fn stop() -> ::std::result::Result<(), $crate::types::PluginError> {
                    __CELL.with(|c| c.borrow_mut().stop())
                }
            }
            $crate::bindings::plant_world::__export_plant_world!(__PilcoPlant with_types_in $crate::bindings::plant_world);
        };
    };
}
