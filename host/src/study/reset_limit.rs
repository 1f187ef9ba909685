//! The time limit of a plant's `reset`: the user's setting wins; a plant's declaration is a
//! request, granted with a margin up to a documented maximum.

use super::config::StudyConfig;
use crate::bindings::plant::PlantInfo;
use std::time::Duration;

/// Margin the host adds to the `reset` time a plant declares.
pub const RESET_MARGIN: Duration = Duration::from_secs(2);

/// The longest `reset` a plant's declaration can obtain (a car driving back to its start takes
/// seconds to a minute); only the user's `[sandbox.plant] reset-timeout-ms` may give more.
pub const RESET_REQUEST_MAX: Duration = Duration::from_secs(300);

/// The time limit of the plant's `reset`. The user's `[sandbox.plant] reset-timeout-ms`, when
/// given, wins — above or below what the plant declares (a shorter one is noted on stderr).
/// Otherwise the plant's declared `reset-limit-ms` is a request: plus a margin, at least the
/// per-call limit, at most [`RESET_REQUEST_MAX`]; 0 asks for nothing beyond the per-call limit.
pub(super) fn reset_limit(
    cfg: &StudyConfig,
    info: &PlantInfo,
) -> (Option<Duration>, Option<String>) {
    let sb = &cfg.sandbox.plant;
    reset_limit_for(
        sb.reset_timeout_ms,
        sb.timeout_ms,
        info.reset_limit_ms,
        &info.name,
    )
}

/// [`reset_limit`] on plain numbers: the user's `reset-timeout-ms` (0: not given), the per-call
/// `timeout-ms`, the plant's declared `reset-limit-ms` and its name (for the note).
pub(crate) fn reset_limit_for(
    user_ms: u64,
    per_call_ms: u64,
    declared_ms: u32,
    plant: &str,
) -> (Option<Duration>, Option<String>) {
    let declared = Duration::from_millis(declared_ms as u64);
    if user_ms > 0 {
        let note = (declared_ms > 0 && user_ms < declared_ms as u64).then(|| {
            format!(
                "note: [sandbox.plant] reset-timeout-ms = {user_ms} is below what plant `{plant}` declares a reset may take (reset-limit-ms = {declared_ms}); a longer reset is cut off at {user_ms} ms"
            )
        });
        return (Some(Duration::from_millis(user_ms)), note);
    }
    if declared_ms == 0 {
        return (None, None);
    }
    let wanted = declared + RESET_MARGIN;
    let note = (wanted > RESET_REQUEST_MAX).then(|| {
        format!(
            "note: plant `{plant}` declares reset-limit-ms = {declared_ms}; a plant may ask for at most {} s, so `reset` is cut off at {} s (set [sandbox.plant] reset-timeout-ms to give it more or less)",
            RESET_REQUEST_MAX.as_secs(),
            RESET_REQUEST_MAX.as_secs()
        )
    });
    let per_call = Duration::from_millis(per_call_ms);
    (Some(wanted.min(RESET_REQUEST_MAX).max(per_call)), note)
}

#[cfg(test)]
mod reset_limit_tests {
    use super::*;

    #[test]
    fn the_users_limit_wins_in_both_directions() {
        let (l, note) = reset_limit_for(3000, 10_000, u32::MAX, "p");
        assert_eq!(l, Some(Duration::from_millis(3000)));
        assert!(note.unwrap().contains("reset-limit-ms = 4294967295"));
        let (l, note) = reset_limit_for(900_000, 10_000, 1000, "p");
        assert_eq!(l, Some(Duration::from_millis(900_000)));
        assert!(note.is_none());
        let (l, note) = reset_limit_for(500, 10_000, 0, "p");
        assert_eq!(l, Some(Duration::from_millis(500)));
        assert!(note.is_none());
    }

    #[test]
    fn a_plants_request_is_granted_with_a_margin_and_capped() {
        assert_eq!(reset_limit_for(0, 10_000, 0, "p"), (None, None));
        // 1.7 s + 2 s margin, above a 0.5 s per-call limit
        let (l, note) = reset_limit_for(0, 500, 1700, "p");
        assert_eq!(l, Some(Duration::from_millis(3700)));
        assert!(note.is_none());
        // never below the per-call limit
        assert_eq!(
            reset_limit_for(0, 10_000, 100, "p").0,
            Some(Duration::from_secs(10))
        );
        // a greedy plant gets the cap and a note saying so
        let (l, note) = reset_limit_for(0, 10_000, u32::MAX, "greedy");
        assert_eq!(l, Some(RESET_REQUEST_MAX));
        let note = note.unwrap();
        assert!(
            note.contains("`greedy`") && note.contains("at most 300 s"),
            "{note}"
        );
        // the cap is not a floor on a larger per-call limit
        assert_eq!(
            reset_limit_for(0, 600_000, u32::MAX, "p").0,
            Some(Duration::from_secs(600))
        );
    }
}
