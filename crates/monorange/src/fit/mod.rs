//! Fitting distance models from data, and calibrating cameras.

pub mod augment;
pub mod calibrate;
pub mod learn;
pub mod mount;
pub mod ols;
pub mod regress;
pub mod report;
