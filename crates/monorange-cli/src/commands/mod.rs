pub mod bench;
pub mod calibrate;
pub mod describe;
pub mod eval;
pub mod fit;
pub mod run;
pub mod serve;

use std::path::Path;

use anyhow::Context;
use monorange::eval::dataset::Dataset;
use monorange::eval::folds::{Fold, FoldGroup};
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

/// `--fold K/N` and `--group-by`, shared by `fit` and `eval`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct FoldArgs {
    /// Fold K of N, e.g. 0/5: `fit` leaves it out, `eval` scores only it.
    #[arg(long, value_name = "K/N")]
    pub fold: Option<String>,
    /// What a fold keeps together: frame-block (blocks of 100 frame ids; leaky on
    /// KITTI, whose ids are shuffled drive frames) or calibration (whole recording
    /// days: leave-one-day-out, the honest figure for an unseen camera).
    #[arg(long, value_name = "GROUP")]
    pub group_by: Option<String>,
}

impl FoldArgs {
    pub fn fold(&self) -> anyhow::Result<Option<Fold>> {
        let group: FoldGroup = match &self.group_by {
            Some(g) => g.parse().map_err(|e: String| anyhow::anyhow!("--group-by {e}"))?,
            None => FoldGroup::default(),
        };
        self.fold
            .as_deref()
            .map(|f| Fold::parse(f, group).map_err(|e| anyhow::anyhow!("--fold {e}")))
            .transpose()
    }
}
