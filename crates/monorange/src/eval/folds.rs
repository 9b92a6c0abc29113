//! Which rows a fold holds out. KITTI's object frame ids are a random permutation of
//! raw drive frames, so neighbouring ids do not share a drive and no block of ids
//! separates one drive from another: folds of frame blocks leak near-identical frames
//! between fit and score. Folds by calibration hold out whole recording days (each
//! day of KITTI has its own calibration), which is what an unseen camera looks like.
//! Folds by drive hold out whole drives of the days the model knows: KITTI's labels
//! come from tracklets, so one object keeps its exact size in every frame of its
//! drive, and frames that share an object (of one day, class and size) are one drive.

use std::collections::{BTreeMap, BTreeSet};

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
        /// Drives, told apart by the objects their frames share: drive-disjoint folds
        /// within the days the model knows.
        Drive = "drive",
    }
}

/// A size seen in more frames than this is not one tracked object but several that
/// share it (a labelling default), and would join unrelated drives.
const MAX_FRAMES_PER_OBJECT: usize = 60;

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

/// A recording day's name: its calibration, as [`calibration_key`] tells days apart.
pub fn day_label(camera: &Camera) -> String {
    format!("fx {:.1} cx {:.1} cy {:.1}", camera.fx, camera.cx, camera.cy)
}

/// The fold of each item: by frame block; by calibration (the calibrations in
/// sorted order, dealt round the folds, so N folds of N calibrations hold out one
/// each); or by drive (see [`drives`]).
pub fn assign<T: FoldItem>(items: &[T], group: FoldGroup, n: u32) -> Vec<u32> {
    let n = n.max(1);
    match group {
        FoldGroup::FrameBlock => items
            .iter()
            .map(|item| match item.fold_key() {
                (Some(f), _, _) => fold_of(f, n),
                (None, line, _) => fold_of(&line.to_string(), n),
            })
            .collect(),
        FoldGroup::Calibration => {
            let keys: Vec<(i64, i64, i64)> = items
                .iter()
                .map(|item| calibration_key(item.fold_key().2))
                .collect::<BTreeSet<_>>()
                .into_iter()
                .collect();
            items
                .iter()
                .map(|item| {
                    let i = keys.binary_search(&calibration_key(item.fold_key().2)).unwrap_or(0);
                    (i as u32) % n
                })
                .collect()
        }
        FoldGroup::Drive => {
            let drive = drives(items);
            // Largest drives first, each to the fold with the fewest items so far.
            let mut sizes: BTreeMap<usize, usize> = BTreeMap::new();
            for d in &drive {
                *sizes.entry(*d).or_default() += 1;
            }
            let mut order: Vec<(usize, usize)> = sizes.into_iter().collect();
            order.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            let mut load = vec![0usize; n as usize];
            let mut fold_of_drive: BTreeMap<usize, u32> = BTreeMap::new();
            for (d, size) in order {
                let (f, _) = load.iter().enumerate().min_by_key(|(_, l)| **l).unwrap_or((0, &0));
                load[f] += size;
                fold_of_drive.insert(d, f as u32);
            }
            drive
                .iter()
                .map(|d| fold_of_drive.get(d).copied().unwrap_or(0))
                .collect()
        }
    }
}

/// Which drive each item belongs to, numbered from 0: its frame joined with every
/// frame that shares one of its objects (the same calibration, class and size, a size
/// seen in at most [`MAX_FRAMES_PER_OBJECT`] frames). Items without a frame id are
/// each a drive of their own.
pub fn drives<T: FoldItem>(items: &[T]) -> Vec<usize> {
    let frame_key = |i: usize| -> String {
        let (frame, line, camera) = items[i].fold_key();
        let (fx, cx, cy) = calibration_key(camera);
        match frame {
            Some(f) => format!("{fx}/{cx}/{cy}/{f}"),
            None => format!("line {line}"),
        }
    };
    let frames: Vec<String> = (0..items.len()).map(frame_key).collect();
    let mut index: BTreeMap<&str, usize> = BTreeMap::new();
    for f in &frames {
        let next = index.len();
        index.entry(f.as_str()).or_insert(next);
    }
    let mut parent: Vec<usize> = (0..index.len()).collect();
    fn root(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    // The frames each object (calibration, class, size) is seen in.
    let mut seen_in: BTreeMap<(String, String, [u32; 3]), BTreeSet<usize>> = BTreeMap::new();
    for (i, item) in items.iter().enumerate() {
        let (frame, _, camera) = item.fold_key();
        if frame.is_none() {
            continue;
        }
        let (fx, cx, cy) = calibration_key(camera);
        for (class, size) in item.objects() {
            seen_in
                .entry((format!("{fx}/{cx}/{cy}"), class.to_string(), size))
                .or_default()
                .insert(index[frames[i].as_str()]);
        }
    }
    for fs in seen_in.values().filter(|fs| fs.len() <= MAX_FRAMES_PER_OBJECT) {
        let mut it = fs.iter();
        let Some(&first) = it.next() else { continue };
        for &f in it {
            let (a, b) = (root(&mut parent, first), root(&mut parent, f));
            parent[a] = b;
        }
    }
    frames.iter().map(|f| root(&mut parent, index[f.as_str()])).collect()
}

/// What a fold needs to know of an item: its frame id (or line), its camera, and the
/// labelled objects it shows.
pub trait FoldItem {
    /// The frame id when known, the item's line (or position) otherwise, and the camera.
    fn fold_key(&self) -> (Option<&str>, usize, &Camera);
    /// Each labelled object's class and size in centimetres, where known.
    fn objects(&self) -> Vec<(&str, [u32; 3])>;
}

impl FoldItem for Sample {
    fn fold_key(&self) -> (Option<&str>, usize, &Camera) {
        (self.frame.as_deref(), self.line, &self.camera)
    }
    fn objects(&self) -> Vec<(&str, [u32; 3])> {
        self.size_cm
            .map(|s| (self.dataset_class.as_str(), s))
            .into_iter()
            .collect()
    }
}

impl FoldItem for LabelledImage {
    fn fold_key(&self) -> (Option<&str>, usize, &Camera) {
        (Some(self.frame.as_str()), 0, &self.camera)
    }
    fn objects(&self) -> Vec<(&str, [u32; 3])> {
        self.labels.iter().flat_map(FoldItem::objects).collect()
    }
}

/// The items in (`inside = true`) or outside the fold; all of them without one: the
/// one rule for labelled rows and labelled photos alike.
pub fn select<T: FoldItem>(items: &[T], fold: Option<Fold>, inside: bool) -> Vec<&T> {
    let Some(fold) = fold else {
        return items.iter().collect();
    };
    let folds = assign(items, fold.group, fold.n);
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
            size_cm: None,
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

    #[test]
    fn drive_folds_keep_the_frames_of_one_tracked_object_together() {
        // Three drives of one day, their frames shuffled as KITTI's ids are: each
        // drive's car has its own exact size; a labelling default (1.50 x 1.60 x 4.00)
        // appears in every frame and must not join them.
        let mut samples = Vec::new();
        for f in 0..90usize {
            let drive = (f * 7) % 3;
            let mut s = sample(&format!("{f:06}"), 721.5377);
            s.size_cm = Some([150 + drive as u32, 170, 420]);
            samples.push(s);
            let mut default = sample(&format!("{f:06}"), 721.5377);
            default.size_cm = Some([150, 160, 400]);
            samples.push(default);
        }
        let drive_of = |s: &Sample| (s.frame.as_deref().unwrap().parse::<usize>().unwrap() * 7) % 3;
        for k in 0..3 {
            let fold = Some(Fold {
                k,
                n: 3,
                group: FoldGroup::Drive,
            });
            let held = select(&samples, fold, true);
            let kept = select(&samples, fold, false);
            assert_eq!(held.len() + kept.len(), samples.len());
            let held_drives: BTreeSet<usize> = held.iter().map(|s| drive_of(s)).collect();
            assert_eq!(held_drives.len(), 1, "fold {k} holds one drive: {held_drives:?}");
            assert!(
                kept.iter().all(|s| !held_drives.contains(&drive_of(s))),
                "fold {k} leaks"
            );
        }
        // A frame-block fold of the same rows mixes every drive into every fold.
        let block = select(
            &samples,
            Some(Fold {
                k: 0,
                n: 3,
                group: FoldGroup::FrameBlock,
            }),
            true,
        );
        assert!(block.iter().map(|s| drive_of(s)).collect::<BTreeSet<_>>().len() > 1 || block.is_empty());
        assert_eq!("drive".parse::<FoldGroup>().unwrap(), FoldGroup::Drive);
    }
}
