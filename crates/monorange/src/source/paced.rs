//! A recorded video played back like a camera: each frame is released at its own
//! timestamp on the wall clock, and the source counts as live, so a pipeline that
//! falls behind drops frames instead of slowing the playback. This is how the live
//! path is tested without a camera.

use std::time::{Duration, Instant};

use super::{Frame, FrameSource, RgbImage};
use crate::error::Result;

pub struct Paced<S: FrameSource> {
    inner: S,
    /// Wall-clock time of the first frame, and that frame's timestamp.
    start: Option<(Instant, f64)>,
}

impl<S: FrameSource> Paced<S> {
    pub fn new(inner: S) -> Self {
        Paced { inner, start: None }
    }
}

impl<S: FrameSource> FrameSource for Paced<S> {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let frame = self.inner.next_frame()?;
        if let Some(f) = &frame {
            let (t0, ts0) = *self.start.get_or_insert((Instant::now(), f.ts_ms));
            let due = t0 + Duration::from_secs_f64(((f.ts_ms - ts0) / 1000.0).max(0.0));
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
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

    fn recycle(&mut self, image: RgbImage) {
        self.inner.recycle(image);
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
                image: RgbImage::new(2, 2),
                source: "ten".into(),
                index: self.0 - 1,
                ts_ms: (self.0 - 1) as f64 * 20.0,
                kind: SourceKind::Video { fps: 50.0 },
            }))
        }
    }

    #[test]
    fn frames_come_at_their_own_time() {
        let started = Instant::now();
        let mut s = Paced::new(Ten(0));
        let mut n = 0;
        while s.next_frame().unwrap().is_some() {
            n += 1;
        }
        let took = started.elapsed();
        assert_eq!(n, 10);
        // Nine intervals of 20 ms.
        assert!(took >= Duration::from_millis(180), "{took:?}");
        assert!(s.is_live());
    }
}
