//! The road in metres: where objects stand on it and which lane they are in.

mod lane;
mod position;

pub use lane::{in_lane, DEFAULT_LANE_WIDTH_M};
pub use position::bearing;
