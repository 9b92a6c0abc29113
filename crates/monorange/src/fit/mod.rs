//! Fitting distance models from data, and calibrating cameras.

pub(crate) mod augment;
pub(crate) mod calibrate;
pub(crate) mod learn;
pub(crate) mod mount;
pub(crate) mod ols;
pub(crate) mod page;
pub(crate) mod regress;
pub(crate) mod report;

pub use calibrate::{
    camera_from_lens, focal_from_known_objects, Extent, FocalEstimate, KnownObject, LensSpec, MeasuredPhoto,
    ReferencePhoto, WidthHeight,
};
pub use learn::LearnParams;
pub use ols::OlsFit;
