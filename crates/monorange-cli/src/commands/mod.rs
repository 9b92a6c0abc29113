pub mod bench;
pub mod calibrate;
pub mod describe;
pub mod eval;
pub mod fit;
pub mod run;

use std::path::Path;

use anyhow::Context;
use monorange::eval::dataset::{fold_of, Dataset, Sample};
use monorange::Camera;

/// Reads a labelled CSV, printing what was skipped.
pub fn load_dataset(path: &Path, camera: Option<&Path>) -> anyhow::Result<Dataset> {
    let camera = camera.map(Camera::from_file).transpose()?;
    let hint = if camera.is_none() {
        "cannot use this dataset (--camera FILE gives intrinsics to rows without them)"
    } else {
        "cannot use this dataset"
    };
    let dataset = Dataset::from_csv(path, camera.as_ref()).context(hint)?;
    if let Some(note) = dataset.skipped_summary() {
        eprintln!("monorange: {note}");
    }
    Ok(dataset)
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
