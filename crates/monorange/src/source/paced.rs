//! A recorded video played back like a camera: each frame is released at its own
//! timestamp on the wall clock, and the source counts as live, so a pipeline that
//! falls behind drops frames instead of slowing the playback. This is how the live
//! path is tested without a camera.

use std::time::{Duration, Instant};

use super::{Frame, FrameSource};
use crate::error::Result;

/// The time a paced source keeps: the wall clock, or one a test drives.
pub trait Clock: Send {
    /// Time since some fixed origin.
    fn now(&self) -> Duration;
    /// Waits `duration`.
    fn sleep(&mut self, duration: Duration);
}

/// The wall clock.
pub struct WallClock(Instant);

impl Default for WallClock {
    fn default() -> Self {
        WallClock(Instant::now())
    }
}

impl Clock for WallClock {
    fn now(&self) -> Duration {
        self.0.elapsed()
    }
    fn sleep(&mut self, duration: Duration) {
        std::thread::sleep(duration);
    }
}

/// A source played in real time: frames arrive at their timestamps, and frames the reader cannot keep up with are dropped.
pub struct Paced<S: FrameSource, C: Clock = WallClock> {
    inner: S,
    clock: C,
    /// Clock time of the first frame, and that frame's timestamp.
    start: Option<(Duration, f64)>,
}

impl<S: FrameSource> Paced<S> {
    /// Paced by the wall clock.
    pub fn new(inner: S) -> Self {
        Paced::with_clock(inner, WallClock::default())
    }
}

impl<S: FrameSource, C: Clock> Paced<S, C> {
    /// Paced by `clock` (a test's).
    pub fn with_clock(inner: S, clock: C) -> Self {
        Paced {
            inner,
            clock,
            start: None,
        }
    }
}

impl<S: FrameSource, C: Clock> FrameSource for Paced<S, C> {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let frame = self.inner.next_frame()?;
        if let Some(f) = &frame {
            let (t0, ts0) = *self.start.get_or_insert((self.clock.now(), f.ts_ms));
            let due = t0 + Duration::from_secs_f64(((f.ts_ms - ts0) / 1000.0).max(0.0));
            if let Some(wait) = due.checked_sub(self.clock.now()).filter(|w| !w.is_zero()) {
                self.clock.sleep(wait);
            }
        }
        Ok(frame)
    }

    fn len_hint(&self) -> Option<u64> {
        self.inner.len_hint()
    }

    fn is_live(&self) -> bool {
        true
    }

    fn recycle(&mut self, pixels: crate::picture::Pixels) {
        self.inner.recycle(pixels);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::SourceKind;

    struct Ten(u64);
    impl FrameSource for Ten {
        fn next_frame(&mut self) -> Result<Option<Frame>> {
            self.0 += 1;
            Ok((self.0 <= 10).then(|| Frame {
                image: crate::picture::RgbImage::new(2, 2).into(),
                source: "ten".into(),
                index: self.0 - 1,
                ts_ms: (self.0 - 1) as f64 * 20.0,
                kind: SourceKind::Video { fps: 50.0 },
            }))
        }
    }

    /// A clock that moves only when slept on, or when the test moves it.
    struct TestClock {
        now: Duration,
        sleeps: Vec<Duration>,
    }

    impl Clock for TestClock {
        fn now(&self) -> Duration {
            self.now
        }
        fn sleep(&mut self, d: Duration) {
            self.sleeps.push(d);
            self.now += d;
        }
    }

    #[test]
    fn frames_come_at_their_own_time_and_a_late_reader_is_not_made_to_wait() {
        let clock = TestClock {
            now: Duration::from_secs(5),
            sleeps: Vec::new(),
        };
        let mut s = Paced::with_clock(Ten(0), clock);
        let mut released = Vec::new();
        while let Some(f) = s.next_frame().unwrap() {
            released.push((s.clock.now - Duration::from_secs(5), f.ts_ms));
            if f.index == 4 {
                // The reader falls 50 ms behind: frames 5 and 6 are already due.
                s.clock.now += Duration::from_millis(50);
            }
        }
        assert_eq!(released.len(), 10);
        for (at, ts_ms) in &released {
            let due = Duration::from_secs_f64(ts_ms / 1000.0);
            assert!(*at >= due, "frame at {ts_ms} ms released at {at:?}");
        }
        // No sleep for frames 5 and 6; frame 7 (140 ms) waits until 140 ms again.
        assert_eq!(s.clock.sleeps.len(), 10 - 1 - 2);
        assert_eq!(released[7].0, Duration::from_millis(140));
        assert!(s.is_live());
    }
}
