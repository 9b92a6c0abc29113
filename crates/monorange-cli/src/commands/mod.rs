pub mod bench;
pub mod calibrate;
pub mod describe;
pub mod eval;
mod extra;
pub mod fit;
pub mod run;
pub mod serve;
