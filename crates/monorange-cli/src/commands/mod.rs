pub mod bench;
pub mod calibrate;
pub mod describe;
pub mod eval;
pub mod fit;
pub mod run;
pub mod serve;
