//! Driver alerts as drivers know them from aftermarket systems: the headway to the
//! lead vehicle (shown once it is 2.5 s or less; an advisory under the
//! following-distance setting, an alert under `hmw_alert_s`), the forward collision
//! warning, and lane departure. Each alert has a level, a start and an end (events),
//! and once started holds for a minimum time, so that it does not flicker. The
//! types they are reported in are [`crate::frame`]'s.

use crate::frame::TrackId;
use crate::frame::{AlertLevel, EventKind, Headway};

/// The headway at which the figure is shown to the driver, seconds.
pub const HEADWAY_SHOWN_S: f64 = 2.5;

/// A gap opening faster than this is a vehicle pulling away (one that cut in ahead
/// and is faster than us): no headway advisory or alert, metres per second.
const OPENING_MPS: f64 = 0.5;

/// The headway of a lead `distance_m` ahead closing at `closing_mps` (negative:
/// opening), at our speed `ego_mps`.
pub fn headway(
    track_id: TrackId,
    distance_m: f64,
    closing_mps: f64,
    ego_mps: f64,
    advisory_s: f64,
    alert_s: f64,
) -> Option<Headway> {
    if ego_mps <= 1.0 || !distance_m.is_finite() {
        return None;
    }
    let headway_s = distance_m / ego_mps;
    let opening = closing_mps < -OPENING_MPS;
    let level = match headway_s {
        _ if opening => None,
        h if h < alert_s => Some(AlertLevel::Alert),
        h if h < advisory_s => Some(AlertLevel::Advisory),
        _ => None,
    };
    Some(Headway {
        track_id,
        headway_s,
        shown: headway_s <= HEADWAY_SHOWN_S,
        level,
    })
}

/// When alerts start and how long they hold.
#[derive(Debug, Clone, Copy)]
pub struct LatchTimes {
    /// A condition must hold this long before its alert starts, seconds.
    pub onset_s: f64,
    /// A started alert stays at least this long, seconds.
    pub hold_s: f64,
    /// After the hold, an alert falls or ends once its condition has been lower
    /// this long: a missed detection or two does not end it, seconds.
    pub release_s: f64,
}

/// One alert's state: it starts once its condition has held for the onset time,
/// may rise in level at once, and falls or ends only after the hold time.
#[derive(Debug, Clone, Default)]
pub struct Latch {
    /// Since when the condition has held without the alert on, seconds.
    pending_since: Option<f64>,
    /// The alert on: its level, start and the time its level last changed.
    on: Option<(AlertLevel, f64, f64)>,
    /// Since when the condition has been below the level on, seconds.
    lower_since: Option<f64>,
}

impl Latch {
    /// The alert's level at `ts_s` given the condition's level now, and the event
    /// this frame makes, if any.
    pub fn update(
        &mut self,
        ts_s: f64,
        condition: Option<AlertLevel>,
        times: LatchTimes,
    ) -> (Option<AlertLevel>, Option<(EventKind, AlertLevel)>) {
        match (self.on, condition) {
            (None, None) => {
                self.pending_since = None;
                (None, None)
            }
            (None, Some(level)) => {
                let since = *self.pending_since.get_or_insert(ts_s);
                if ts_s - since + 1e-9 >= times.onset_s {
                    self.on = Some((level, ts_s, ts_s));
                    self.pending_since = None;
                    (Some(level), Some((EventKind::Start, level)))
                } else {
                    (None, None)
                }
            }
            (Some((level, start, changed)), now) => {
                if now.is_some_and(|n| n >= level) {
                    self.lower_since = None;
                } else {
                    self.lower_since.get_or_insert(ts_s);
                }
                let released = self
                    .lower_since
                    .is_some_and(|since| ts_s - since + 1e-9 >= times.release_s);
                let may_fall = ts_s - changed + 1e-9 >= times.hold_s && released;
                match now {
                    Some(new) if new > level => {
                        self.on = Some((new, start, ts_s));
                        (Some(new), Some((EventKind::Level, new)))
                    }
                    Some(new) if new < level && may_fall => {
                        self.on = Some((new, start, ts_s));
                        self.lower_since = None;
                        (Some(new), Some((EventKind::Level, new)))
                    }
                    None if may_fall => {
                        self.on = None;
                        self.lower_since = None;
                        (None, Some((EventKind::End, level)))
                    }
                    _ => (Some(level), None),
                }
            }
        }
    }

    /// When the alert on started, seconds.
    pub fn since_s(&self) -> Option<f64> {
        self.on.map(|(_, start, _)| start)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIMES: LatchTimes = LatchTimes {
        onset_s: 0.1,
        hold_s: 1.0,
        release_s: 0.3,
    };

    #[test]
    fn headway_levels_and_a_gap_that_opens() {
        let h = |d: f64, closing: f64| headway(TrackId(1), d, closing, 20.0, 2.0, 0.6).unwrap();
        assert_eq!((h(60.0, 0.0).shown, h(60.0, 0.0).level), (false, None));
        assert_eq!((h(50.0, 0.0).shown, h(50.0, 0.0).level), (true, None));
        assert_eq!(h(30.0, 1.0).level, Some(AlertLevel::Advisory));
        assert_eq!(h(10.0, 1.0).level, Some(AlertLevel::Alert));
        assert_eq!(h(10.0, -3.0).level, None, "pulling away: no alert");
        assert!((h(10.0, 0.0).headway_s - 0.5).abs() < 1e-12);
        assert!(
            headway(TrackId(1), 10.0, 0.0, 0.5, 2.0, 0.6).is_none(),
            "standing still"
        );
    }

    #[test]
    fn an_alert_starts_after_its_onset_and_holds_its_minimum_time() {
        let mut latch = Latch::default();
        let mut events = Vec::new();
        // A 0.2 s blip of the condition, then nothing, at 25 frames a second.
        for k in 0..75 {
            let t = k as f64 * 0.04;
            let condition = (t < 0.2).then_some(AlertLevel::Alert);
            let (level, event) = latch.update(t, condition, TIMES);
            if let Some(e) = event {
                events.push((t, e));
            }
            if (0.1..1.1).contains(&t) {
                assert_eq!(level, Some(AlertLevel::Alert), "held at {t}");
            }
        }
        assert_eq!(events.len(), 2, "{events:?}");
        let (start, end) = (events[0], events[1]);
        assert_eq!(start.1, (EventKind::Start, AlertLevel::Alert));
        assert_eq!(end.1, (EventKind::End, AlertLevel::Alert));
        assert!(end.0 - start.0 >= TIMES.hold_s - 1e-9, "{events:?}");
        // A single frame never starts one.
        let mut latch = Latch::default();
        assert_eq!(latch.update(0.0, Some(AlertLevel::Alert), TIMES), (None, None));
        assert_eq!(latch.update(0.04, None, TIMES), (None, None));
    }

    #[test]
    fn a_level_rises_at_once_and_falls_only_after_the_hold() {
        let mut latch = Latch::default();
        latch.update(0.0, Some(AlertLevel::Advisory), TIMES);
        assert_eq!(
            latch.update(0.12, Some(AlertLevel::Advisory), TIMES).0,
            Some(AlertLevel::Advisory)
        );
        let (level, event) = latch.update(0.16, Some(AlertLevel::Alert), TIMES);
        assert_eq!(
            (level, event),
            (Some(AlertLevel::Alert), Some((EventKind::Level, AlertLevel::Alert)))
        );
        assert_eq!(
            latch.update(0.5, Some(AlertLevel::Advisory), TIMES).0,
            Some(AlertLevel::Alert)
        );
        assert_eq!(
            latch.update(1.2, Some(AlertLevel::Advisory), TIMES).0,
            Some(AlertLevel::Advisory)
        );
        assert_eq!(latch.since_s(), Some(0.12));
        // A frame or two without the condition (a missed detection) does not end it.
        assert_eq!(latch.update(2.4, None, TIMES).0, Some(AlertLevel::Advisory));
        assert_eq!(
            latch.update(2.44, Some(AlertLevel::Advisory), TIMES).0,
            Some(AlertLevel::Advisory)
        );
        assert_eq!(latch.update(2.5, None, TIMES).0, Some(AlertLevel::Advisory));
        assert_eq!(
            latch.update(2.8, None, TIMES),
            (None, Some((EventKind::End, AlertLevel::Advisory)))
        );
    }
}
