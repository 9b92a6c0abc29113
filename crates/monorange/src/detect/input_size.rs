//! The detector's input size: fitted to each frame (Ultralytics' `rect`), an exact
//! size, or the model's own when it cannot run at another.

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

impl InputSize {
    /// The network input (width, height) for a frame of this size.
    pub fn for_frame(&self, frame_width: u32, frame_height: u32) -> (u32, u32) {
        match *self {
            InputSize::Exact { height_px, width_px } => (width_px, height_px),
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
            InputSize::Fit { long_side_px } => ok(long_side_px),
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
            InputSize::Exact { height_px, width_px } => write!(f, "{height_px}x{width_px}"),
        }
    }
}

impl FromStr for InputSize {
    type Err = String;

    /// `640` (the long side) or `384x640` (height x width).
    fn from_str(s: &str) -> Result<Self, String> {
        let num = |t: &str| {
            t.trim()
                .parse::<u32>()
                .map_err(|_| format!("`{s}` is not a size: give the long side (640) or HEIGHTxWIDTH (384x640)"))
        };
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
    fn sizes_parse_and_print_back_and_bad_ones_are_refused() {
        for text in ["640", "1280", "384x640"] {
            assert_eq!(text.parse::<InputSize>().unwrap().to_string(), text);
        }
        assert!("375x1242".parse::<InputSize>().unwrap_err().contains("multiples of 32"));
        assert!("0".parse::<InputSize>().is_err());
        assert!("big".parse::<InputSize>().unwrap_err().contains("HEIGHTxWIDTH"));
    }
}
