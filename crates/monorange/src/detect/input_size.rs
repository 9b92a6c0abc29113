//! The detector's input size: fitted to each frame (Ultralytics' `rect`), one of a
//! few fixed shapes (a server's images come in every shape, and each new size
//! compiles a model), an exact size, or the model's own when it cannot run at another.

use std::fmt;
use std::str::FromStr;

/// The coarsest stride of YOLO heads: input sides are multiples of it.
pub const STRIDE_PX: u32 = 32;

/// What the user asks for (`--imgsz`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputSize {
    /// The long side in pixels; the short side is the smallest stride multiple that
    /// holds the frame at that scale (384x640 for 16:9, 224x640 for KITTI's 1242x375).
    Fit {
        /// The long side, pixels.
        long_side_px: u32,
    },
    /// The one of [`InputSize::shapes`] that holds the frame largest (the smaller
    /// when two hold it as large), the frame letterboxed into it: any mix of frame
    /// shapes runs on those few inputs (`fixed:640`).
    Fixed {
        /// The long side, pixels.
        long_side_px: u32,
    },
    /// Exactly this height and width, the frame letterboxed into it.
    Exact {
        /// Height, pixels.
        height_px: u32,
        /// Width, pixels.
        width_px: u32,
    },
}

impl Default for InputSize {
    fn default() -> Self {
        InputSize::Fit { long_side_px: 640 }
    }
}

/// The short sides of the fixed shapes, as a share of the long side: a wide road
/// camera's (KITTI's 1242x375 at 640 is 224), 16:9 (384) and square (4:3 photos
/// fit it best). Portrait frames go to the square one: at the same scale as a
/// portrait input would give them, for the memory of one compiled model less.
const FIXED_SHORT_SIDES: [f32; 3] = [0.35, 0.6, 1.0];

/// The fixed shapes of long side `long_side_px`, (width, height).
fn fixed_shapes(long_side_px: u32) -> [(u32, u32); 3] {
    FIXED_SHORT_SIDES.map(|share| (long_side_px, stride_multiple(share * long_side_px as f32)))
}

fn stride_multiple(v: f32) -> u32 {
    (v.round().max(1.0) as u32).div_ceil(STRIDE_PX) * STRIDE_PX
}

impl InputSize {
    /// The inputs this size can give, (width, height): the fixed shapes, or the one
    /// exact size; empty for a fitted size, which follows each frame.
    pub fn shapes(&self) -> Vec<(u32, u32)> {
        match *self {
            InputSize::Fit { .. } => Vec::new(),
            InputSize::Exact { height_px, width_px } => vec![(width_px, height_px)],
            InputSize::Fixed { long_side_px } => fixed_shapes(long_side_px).to_vec(),
        }
    }

    /// The network input (width, height) for a frame of this size.
    pub fn for_frame(&self, frame_width: u32, frame_height: u32) -> (u32, u32) {
        match *self {
            InputSize::Exact { height_px, width_px } => (width_px, height_px),
            InputSize::Fixed { long_side_px } => {
                let (fw, fh) = (frame_width.max(1) as f32, frame_height.max(1) as f32);
                let scale = |&(w, h): &(u32, u32)| (w as f32 / fw).min(h as f32 / fh);
                let mut best = (0, 0);
                let mut best_scale = 0.0;
                // Frame by frame, so without allocating.
                for shape in fixed_shapes(long_side_px) {
                    let s = scale(&shape);
                    // Ties within a pixel's worth go to the smaller input.
                    let larger = s > best_scale * 1.001;
                    let as_large_and_smaller = s >= best_scale / 1.001 && shape.0 * shape.1 < best.0 * best.1;
                    if larger || as_large_and_smaller {
                        (best, best_scale) = (shape, s.max(best_scale));
                    }
                }
                best
            }
            InputSize::Fit { long_side_px } => {
                let long = frame_width.max(frame_height).max(1) as f32;
                let scale = long_side_px as f32 / long;
                let side = |v: u32| {
                    let scaled = (v as f32 * scale).round().max(1.0) as u32;
                    scaled.div_ceil(STRIDE_PX) * STRIDE_PX
                };
                (side(frame_width), side(frame_height))
            }
        }
    }

    fn check(self) -> Result<Self, String> {
        let ok = |v: u32| v >= STRIDE_PX && v.is_multiple_of(STRIDE_PX) && v <= 4096;
        let fine = match self {
            InputSize::Fit { long_side_px } | InputSize::Fixed { long_side_px } => ok(long_side_px),
            InputSize::Exact { height_px, width_px } => ok(height_px) && ok(width_px),
        };
        if fine {
            Ok(self)
        } else {
            Err(format!(
                "{self} is not a size of multiples of {STRIDE_PX} from {STRIDE_PX} to 4096 pixels"
            ))
        }
    }
}

impl fmt::Display for InputSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InputSize::Fit { long_side_px } => write!(f, "{long_side_px}"),
            InputSize::Fixed { long_side_px } => write!(f, "fixed:{long_side_px}"),
            InputSize::Exact { height_px, width_px } => write!(f, "{height_px}x{width_px}"),
        }
    }
}

impl FromStr for InputSize {
    type Err = String;

    /// `640` (the long side), `fixed:640` (the fixed shapes of that long side) or
    /// `384x640` (height x width).
    fn from_str(s: &str) -> Result<Self, String> {
        let num = |t: &str| {
            t.trim().parse::<u32>().map_err(|_| {
                format!("`{s}` is not a size: give the long side (640), fixed:640 or HEIGHTxWIDTH (384x640)")
            })
        };
        if let Some(long) = s.trim().strip_prefix("fixed:") {
            return InputSize::Fixed {
                long_side_px: num(long)?,
            }
            .check();
        }
        let size = match s.split_once(['x', 'X']) {
            Some((h, w)) => InputSize::Exact {
                height_px: num(h)?,
                width_px: num(w)?,
            },
            None => InputSize::Fit { long_side_px: num(s)? },
        };
        size.check()
    }
}

impl serde::Serialize for InputSize {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

impl<'de> serde::Deserialize<'de> for InputSize {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(serde::Deserialize)]
        #[serde(untagged)]
        enum Form {
            Long(u32),
            Text(String),
        }
        match Form::deserialize(d)? {
            Form::Long(n) => n.to_string().parse(),
            Form::Text(t) => t.parse(),
        }
        .map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fitted_sizes_follow_the_frame_like_ultralytics_rect() {
        let fit = |n: u32| InputSize::Fit { long_side_px: n };
        assert_eq!(fit(640).for_frame(1280, 720), (640, 384));
        assert_eq!(fit(640).for_frame(1242, 375), (640, 224));
        assert_eq!(fit(1280).for_frame(1242, 375), (1280, 416));
        assert_eq!(fit(640).for_frame(480, 640), (480, 640));
        assert_eq!(fit(640).for_frame(640, 640), (640, 640));
        let exact = InputSize::Exact {
            height_px: 384,
            width_px: 640,
        };
        assert_eq!(exact.for_frame(1242, 375), (640, 384));
    }

    #[test]
    fn fixed_sizes_take_every_frame_shape_to_three_inputs() {
        let fixed = InputSize::Fixed { long_side_px: 640 };
        assert_eq!(fixed.shapes(), [(640, 224), (640, 384), (640, 640)]);
        // Each frame gets the input that holds it largest: a fitted frame its own.
        assert_eq!(fixed.for_frame(1280, 720), (640, 384));
        assert_eq!(fixed.for_frame(1242, 375), (640, 224));
        // Portrait frames are as large in the square input as in a portrait one.
        assert_eq!(fixed.for_frame(1080, 1920), (640, 640));
        // 4:3 either way, 1:1 and odd shapes go to the square one or a wider one.
        assert_eq!(fixed.for_frame(640, 480), (640, 640));
        assert_eq!(fixed.for_frame(480, 640), (640, 640));
        assert_eq!(fixed.for_frame(500, 500), (640, 640));
        assert_eq!(fixed.for_frame(4000, 100), (640, 224));
        assert_eq!(fixed.for_frame(100, 4000), (640, 640));
        // Whatever the frames, no more than those three inputs.
        let mut seen = std::collections::BTreeSet::new();
        for w in (16..3000).step_by(37) {
            for h in (16..3000).step_by(41) {
                seen.insert(fixed.for_frame(w, h));
            }
        }
        assert!(seen.iter().all(|s| fixed.shapes().contains(s)), "{seen:?}");
    }

    #[test]
    fn sizes_parse_and_print_back_and_bad_ones_are_refused() {
        for text in ["640", "1280", "384x640", "fixed:640", "fixed:1280"] {
            assert_eq!(text.parse::<InputSize>().unwrap().to_string(), text);
        }
        assert!("375x1242".parse::<InputSize>().unwrap_err().contains("multiples of 32"));
        assert!("0".parse::<InputSize>().is_err());
        assert!("fixed:600"
            .parse::<InputSize>()
            .unwrap_err()
            .contains("multiples of 32"));
        assert!("big".parse::<InputSize>().unwrap_err().contains("HEIGHTxWIDTH"));
    }
}
