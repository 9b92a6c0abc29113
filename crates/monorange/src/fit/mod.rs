//! Fitting distance models from data.

pub(crate) mod augment;
pub(crate) mod learn;
pub(crate) mod ols;
pub(crate) mod page;
pub(crate) mod regress;
pub(crate) mod report;

pub use learn::LearnParams;
pub use ols::OlsFit;
