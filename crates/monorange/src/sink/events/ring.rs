//! The last seconds of encoded frames, kept so that a clip can begin before its alert:
//! from the last key frame at or before the pre-roll's start.

use std::collections::VecDeque;

use super::Moment;
use crate::ffmpeg::AccessUnit;

/// Encoded frames with what the sidecar keeps of each, oldest first.
pub(super) struct Ring {
    frames: VecDeque<(Moment, AccessUnit)>,
    /// The most it holds, whatever the key frames do.
    max_frames: usize,
}

impl Ring {
    /// A ring that holds at most `max_frames`.
    pub(super) fn new(max_frames: usize) -> Self {
        Ring {
            frames: VecDeque::new(),
            max_frames: max_frames.max(1),
        }
    }

    /// Adds a frame, then drops what no clip can start with any more: everything
    /// before the last key frame at or before `keep_from_ms`.
    pub(super) fn push(&mut self, moment: Moment, unit: AccessUnit, keep_from_ms: f64) {
        self.frames.push_back((moment, unit));
        let last_key_before = self
            .frames
            .iter()
            .rposition(|(m, u)| u.key && m.ts_ms <= keep_from_ms)
            .unwrap_or(0);
        self.frames.drain(..last_key_before);
        while self.frames.len() > self.max_frames {
            self.frames.pop_front();
        }
    }

    /// The frames held, from the first key frame (a stream starts there).
    pub(super) fn startable(&self) -> impl Iterator<Item = &(Moment, AccessUnit)> {
        self.frames.iter().skip_while(|(_, u)| !u.key)
    }

    /// The newest frame.
    pub(super) fn last(&self) -> Option<&(Moment, AccessUnit)> {
        self.frames.back()
    }

    #[cfg(test)]
    fn times(&self) -> Vec<f64> {
        self.frames.iter().map(|(m, _)| m.ts_ms).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moment(ts_ms: f64) -> Moment {
        Moment {
            ts_ms,
            ..Moment::default()
        }
    }

    fn unit(key: bool) -> AccessUnit {
        AccessUnit { data: vec![0], key }
    }

    #[test]
    fn it_keeps_the_pre_roll_from_a_key_frame() {
        // A key frame every 4 frames of 100 ms; 500 ms of pre-roll.
        let mut ring = Ring::new(100);
        for i in 0..20 {
            let ts = f64::from(i) * 100.0;
            ring.push(moment(ts), unit(i % 4 == 0), ts - 500.0);
        }
        // At 1900 ms the pre-roll starts at 1400: the key frame at or before is 1200.
        assert_eq!(
            ring.times(),
            [1200.0, 1300.0, 1400.0, 1500.0, 1600.0, 1700.0, 1800.0, 1900.0]
        );
        assert_eq!(ring.startable().next().unwrap().0.ts_ms, 1200.0);
        assert_eq!(ring.last().unwrap().0.ts_ms, 1900.0);
    }

    #[test]
    fn without_key_frames_it_stays_bounded_and_offers_nothing_to_start_with() {
        let mut ring = Ring::new(10);
        for i in 0..50 {
            ring.push(moment(f64::from(i)), unit(i == 0), f64::from(i) - 5.0);
        }
        assert_eq!(ring.times().len(), 10);
        assert!(ring.startable().next().is_none());
    }
}
