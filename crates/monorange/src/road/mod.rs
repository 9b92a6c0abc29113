//! The road in metres: where objects stand on it, the lane markings, which lane
//! each object is in and the vehicle we follow.

mod birdseye;
mod boundaries;
mod calibration;
mod curve;
mod lane;
mod lane_filter;
mod lanes;
pub(crate) mod marking;
mod position;
mod speed;
#[cfg(test)]
pub(crate) mod synthetic;
mod vanishing;

pub use calibration::{LaneCalibration, LANE_WIDTH_PRIOR_M};
pub use lane::{assign, lane_of, DEFAULT_LANE_WIDTH_M};
pub use lanes::LaneStage;
pub use position::bearing;
#[cfg(test)]
mod scenario_tests;
