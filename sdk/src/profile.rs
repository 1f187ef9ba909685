//! Writing a velocity-profile transform: implement [`Profile`] and call
//! [`crate::export_profile!`].

pub use crate::bindings::profile_world::exports::pilco::plugin::profile::{
    Breakpoint, ProfileInfo, ProfileLimits, VelocityProfile,
};
use crate::settings;
use crate::types::{PluginError, Setting, SettingSpec, SettingValue};

/// A validated transform request: only declared keys, with defaults for the rest.
pub struct Request<'a> {
    specs: &'a [SettingSpec],
    settings: &'a [Setting],
}

impl<'a> Request<'a> {
    /// A request of `settings` against the declared `specs` (for a transform's own tests; the
    /// export macro checks the keys first).
    pub fn new(specs: &'a [SettingSpec], settings: &'a [Setting]) -> Self {
        Request { specs, settings }
    }

    /// The value for `key` (the request's, or the declared default).
    pub fn get(&self, key: &str) -> Option<&'a SettingValue> {
        settings::get(self.specs, self.settings, key)
    }
    /// True when the request sets `key` explicitly.
    pub fn given(&self, key: &str) -> bool {
        settings::given(self.settings, key)
    }
    /// Typed access with the error naming the key.
    pub fn with<T>(
        &self,
        key: &str,
        f: impl Fn(&SettingValue) -> Result<T, String>,
    ) -> Result<T, PluginError> {
        let v = self
            .get(key)
            .ok_or_else(|| PluginError::UnknownSetting(key.to_string()))?;
        f(v).map_err(|reason| {
            PluginError::InvalidSetting(crate::types::SettingProblem {
                key: key.to_string(),
                reason,
            })
        })
    }
}

/// A profile transform. Stateless: `Default` is all it needs.
pub trait Profile: Default + 'static {
    /// Description, with the request keys it accepts.
    fn info(&self) -> ProfileInfo;
    /// Transform `input` under `limits` as `request` asks.
    fn transform(
        &self,
        input: &VelocityProfile,
        limits: &ProfileLimits,
        request: &Request<'_>,
    ) -> Result<VelocityProfile, PluginError>;
}

/// Checks the input profile (at least two points, increasing times, finite values) and the
/// limits, and the request's keys, then calls the transform.
pub fn run<T: Profile>(
    p: &T,
    input: VelocityProfile,
    limits: ProfileLimits,
    request: Vec<Setting>,
) -> Result<VelocityProfile, PluginError> {
    let info = p.info();
    for s in &request {
        if !info.settings.iter().any(|sp| sp.key == s.key) {
            return Err(PluginError::UnknownSetting(s.key.clone()));
        }
    }
    if input.points.len() < 2 {
        return Err(PluginError::Other(format!(
            "input profile needs at least two breakpoints, got {}",
            input.points.len()
        )));
    }
    for (i, b) in input.points.iter().enumerate() {
        if !b.t.is_finite() || !b.v.is_finite() {
            return Err(PluginError::NonFinite(format!(
                "input.points[{i}] = ({}, {})",
                b.t, b.v
            )));
        }
        if i > 0 && b.t <= input.points[i - 1].t {
            return Err(PluginError::Other(format!(
                "input profile times must increase: points[{}].t = {} then points[{i}].t = {}",
                i - 1,
                input.points[i - 1].t,
                b.t
            )));
        }
    }
    if !(limits.a_max.is_finite() && limits.a_max > 0.0) {
        return Err(PluginError::InvalidSetting(crate::types::SettingProblem {
            key: "limits.a-max".into(),
            reason: format!("must be a finite number > 0, got {}", limits.a_max),
        }));
    }
    if let Some(v) = limits.v_max
        && !(v.is_finite() && v > 0.0)
    {
        return Err(PluginError::InvalidSetting(crate::types::SettingProblem {
            key: "limits.v-max".into(),
            reason: format!("must be a finite number > 0, got {v}"),
        }));
    }
    let req = Request {
        specs: &info.settings,
        settings: &request,
    };
    p.transform(&input, &limits, &req)
}

/// Export a [`Profile`] implementation as the component's `profile` interface.
#[macro_export]
macro_rules! export_profile {
    ($t:ty) => {
        const _: () = {
            use $crate::bindings::profile_world::exports::pilco::plugin::profile as __w;
            struct __PilcoProfile;
            impl __w::Guest for __PilcoProfile {
                fn describe() -> __w::ProfileInfo {
                    $crate::profile::Profile::info(&<$t as ::std::default::Default>::default())
                }
                fn transform(
                    input: __w::VelocityProfile,
                    limits: __w::ProfileLimits,
                    request: ::std::vec::Vec<$crate::types::Setting>,
                ) -> ::std::result::Result<__w::VelocityProfile, $crate::types::PluginError> {
                    $crate::profile::run(&<$t as ::std::default::Default>::default(), input, limits, request)
                }
            }
            $crate::bindings::profile_world::__export_profile_world!(__PilcoProfile with_types_in $crate::bindings::profile_world);
        };
    };
}
