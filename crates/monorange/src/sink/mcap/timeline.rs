//! One time line for a recording of several inputs, or of one input played again
//! (a looped source): each pass keeps its own timestamps (`ts_ms`), and a new pass
//! is placed after the last, so that time never goes back.

/// Gap left between one pass's last frame and the next pass's first, nanoseconds.
const GAP_NS: u64 = 1_000_000_000;

#[derive(Debug, Default)]
pub struct Timeline {
    /// The input and frame index last stamped.
    last_frame: Option<(String, u64)>,
    /// Where the current pass's zero lies on the recording's time line.
    offset_ns: u64,
    /// The latest stamp given.
    last_ns: Option<u64>,
}

impl Timeline {
    /// The stamp of frame `index` at `ts_ms` of input `source`, nanoseconds: `ts_ms`
    /// itself in the first pass, and never before the stamp before it. Another
    /// input, or a frame index that goes back (the input again), is a new pass.
    pub fn stamp(&mut self, source: &str, index: u64, ts_ms: f64) -> u64 {
        let own_ns = if ts_ms.is_finite() && ts_ms > 0.0 {
            (ts_ms * 1e6).round() as u64
        } else {
            0
        };
        let same_pass = self.last_frame.as_ref().is_none_or(|(s, i)| s == source && index > *i);
        if let (Some(last), false) = (self.last_ns, same_pass) {
            self.offset_ns = last + GAP_NS;
        }
        self.last_frame = Some((source.to_string(), index));
        let stamp = (self.offset_ns + own_ns).max(self.last_ns.unwrap_or(0));
        self.last_ns = Some(stamp);
        stamp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_pass_keeps_its_own_times_and_the_next_comes_after_it() {
        let mut t = Timeline::default();
        assert_eq!(t.stamp("a.mp4", 0, 0.0), 0);
        assert_eq!(t.stamp("a.mp4", 1, 33.333), 33_333_000);
        // A timestamp that goes back within a pass is held at the last.
        assert_eq!(t.stamp("a.mp4", 2, 20.0), 33_333_000);
        // Photos (every one at 0 ms) and a second video follow, a second apart.
        assert_eq!(t.stamp("b.png", 0, 0.0), 1_033_333_000);
        assert_eq!(t.stamp("c.mp4", 0, 0.0), 2_033_333_000);
        assert_eq!(t.stamp("c.mp4", 1, 40.0), 2_073_333_000);
        assert_eq!(t.stamp("c.mp4", 2, f64::NAN), 2_073_333_000);
        // The same video looped: its first frame again starts a new pass.
        assert_eq!(t.stamp("c.mp4", 0, 0.0), 3_073_333_000);
        assert_eq!(t.stamp("c.mp4", 1, 40.0), 3_113_333_000);
    }
}
