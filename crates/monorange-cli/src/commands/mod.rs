pub mod bench;
pub mod calibrate;
pub mod describe;
pub mod detector;
pub mod eval;
pub mod fit;
pub mod precision;
pub mod run;
pub mod runtime_args;
pub mod vlm_args;

use std::path::Path;

use anyhow::Context;
use monorange::eval::dataset::{fold_of, Dataset, Sample};
use monorange::Camera;

/// Reads a labelled CSV, printing what was skipped.
pub fn load_dataset(path: &Path, camera: Option<&Path>) -> anyhow::Result<Dataset> {
    let camera = camera.map(Camera::from_file).transpose()?;
    let dataset = Dataset::from_csv(path, camera.as_ref()).with_context(|| "cannot use this dataset".to_string())?;
    if let Some(note) = dataset.skipped_summary() {
        eprintln!("monorange: {note}");
    }
    Ok(dataset)
}

/// Parses `K/N`: fold K of N.
pub fn parse_fold(text: &str) -> anyhow::Result<(u32, u32)> {
    let (k, n) = text.split_once('/').context("--fold takes K/N, such as 0/5")?;
    let (k, n): (u32, u32) = (k.trim().parse()?, n.trim().parse()?);
    anyhow::ensure!(n >= 2 && k < n, "--fold {text}: need N >= 2 and 0 <= K < N");
    Ok((k, n))
}

/// The samples in (`inside = true`) or outside fold K of N; all of them without a fold.
pub fn select_fold(samples: &[Sample], fold: Option<(u32, u32)>, inside: bool) -> Vec<&Sample> {
    samples
        .iter()
        .filter(|s| match (fold, &s.frame) {
            (None, _) => true,
            (Some((k, n)), Some(frame)) => (fold_of(frame, n) == k) == inside,
            (Some((k, n)), None) => (fold_of(&s.line.to_string(), n) == k) == inside,
        })
        .collect()
}
