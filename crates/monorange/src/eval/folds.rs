//! Which rows a fold holds out. KITTI's object frame ids are a random permutation of
//! raw drive frames, so neighbouring ids do not share a drive and no block of ids
//! separates one drive from another: folds of frame blocks leak near-identical frames
//! between fit and score. Folds by calibration hold out whole recording days (each
//! day of KITTI has its own calibration), which is what an unseen camera looks like.

use std::collections::BTreeSet;

use super::dataset::{fold_of, Sample};
use super::labelled_images::LabelledImage;
use crate::camera::Camera;

named_enum! {
    /// What a fold keeps together.
    #[derive(Default)]
    pub enum FoldGroup("fold grouping") {
        /// Blocks of 100 frame ids (leaky on KITTI: see the module's note).
        #[default]
        FrameBlock = "frame-block",
        /// Recording days, told apart by their calibration: leave-one-day-out.
        Calibration = "calibration",
    }
}

/// Fold K of N, by what it keeps together.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fold {
    /// Which fold, from 0.
    pub k: u32,
    /// How many folds.
    pub n: u32,
    /// What a fold keeps together.
    pub group: FoldGroup,
}

impl Fold {
    /// Parses `K/N`.
    pub fn parse(text: &str, group: FoldGroup) -> Result<Fold, String> {
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| format!("'{text}' is not K/N, such as 0/5"))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<u32>()
                .map_err(|_| format!("'{text}' is not K/N, such as 0/5"))
        };
        let (k, n) = (parse(k)?, parse(n)?);
        if n < 2 || k >= n {
            return Err(format!("'{text}': need N >= 2 and 0 <= K < N"));
        }
        Ok(Fold { k, n, group })
    }
}

/// A calibration as a key: its intrinsics to a tenth of a pixel.
pub fn calibration_key(camera: &Camera) -> (i64, i64, i64) {
    let tenth = |v: f64| (v * 10.0).round() as i64;
    (tenth(camera.fx), tenth(camera.cx), tenth(camera.cy))
}

/// The fold of each item: by frame block, or by calibration (the calibrations in
/// sorted order, dealt round the folds, so N folds of N calibrations hold out one
/// each).
pub fn assign<'a>(
    items: impl Iterator<Item = (Option<&'a str>, usize, &'a Camera)> + Clone,
    group: FoldGroup,
    n: u32,
) -> Vec<u32> {
    match group {
        FoldGroup::FrameBlock => items
            .map(|(frame, line, _)| match frame {
                Some(f) => fold_of(f, n),
                None => fold_of(&line.to_string(), n),
            })
            .collect(),
        FoldGroup::Calibration => {
            let keys: Vec<(i64, i64, i64)> = items
                .clone()
                .map(|(_, _, c)| calibration_key(c))
                .collect::<BTreeSet<_>>()
                .into_iter()
                .collect();
            items
                .map(|(_, _, c)| {
                    let i = keys.binary_search(&calibration_key(c)).unwrap_or(0);
                    (i as u32) % n.max(1)
                })
                .collect()
        }
    }
}

/// What a fold needs to know of an item: its frame id (or line), and its camera.
pub trait FoldItem {
    /// The frame id when known, the item's line (or position) otherwise, and the camera.
    fn fold_key(&self) -> (Option<&str>, usize, &Camera);
}

impl FoldItem for Sample {
    fn fold_key(&self) -> (Option<&str>, usize, &Camera) {
        (self.frame.as_deref(), self.line, &self.camera)
    }
}

impl FoldItem for LabelledImage {
    fn fold_key(&self) -> (Option<&str>, usize, &Camera) {
        (Some(self.frame.as_str()), 0, &self.camera)
    }
}

/// The items in (`inside = true`) or outside the fold; all of them without one: the
/// one rule for labelled rows and labelled photos alike.
pub fn select<T: FoldItem>(items: &[T], fold: Option<Fold>, inside: bool) -> Vec<&T> {
    let Some(fold) = fold else {
        return items.iter().collect();
    };
    let folds = assign(items.iter().map(FoldItem::fold_key), fold.group, fold.n);
    items
        .iter()
        .zip(folds)
        .filter(|(_, f)| (*f == fold.k) == inside)
        .map(|(s, _)| s)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// How many distinct calibrations the samples have.
    fn calibrations(samples: &[Sample]) -> usize {
        samples
            .iter()
            .map(|s| calibration_key(&s.camera))
            .collect::<BTreeSet<_>>()
            .len()
    }
    use crate::geometry::BBox;

    fn sample(frame: &str, fx: f64) -> Sample {
        Sample {
            line: 1,
            frame: Some(frame.into()),
            dataset_class: "Car".into(),
            class: Some("car"),
            bbox: BBox::new(0.0, 0.0, 10.0, 10.0),
            distance_m: 10.0,
            x_m: None,
            truncated: None,
            occluded: None,
            camera: Camera::centred(1242, 375, fx),
        }
    }

    #[test]
    fn calibration_folds_hold_out_whole_days_and_parts_make_the_whole() {
        let samples: Vec<Sample> = (0..60)
            .map(|i| sample(&format!("{i:06}"), [721.5377, 718.856, 707.0493][i % 3]))
            .collect();
        assert_eq!(calibrations(&samples), 3);
        for k in 0..3 {
            let fold = Some(Fold {
                k,
                n: 3,
                group: FoldGroup::Calibration,
            });
            let held = select(&samples, fold, true);
            let kept = select(&samples, fold, false);
            assert_eq!(held.len() + kept.len(), 60);
            assert_eq!(held.len(), 20, "one calibration per fold");
            let day = calibration_key(&held[0].camera);
            assert!(held.iter().all(|s| calibration_key(&s.camera) == day));
            assert!(kept.iter().all(|s| calibration_key(&s.camera) != day));
        }
        assert_eq!(Fold::parse("1/3", FoldGroup::Calibration).unwrap().k, 1);
        assert!(Fold::parse("3/3", FoldGroup::Calibration).is_err());
        assert!(Fold::parse("x", FoldGroup::FrameBlock).is_err());
        assert_eq!("calibration".parse::<FoldGroup>().unwrap(), FoldGroup::Calibration);
    }
}
