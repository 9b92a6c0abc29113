//! The learned estimator: gradient-boosted trees (trained with the `forust-ml` crate,
//! an XGBoost-style booster in pure Rust, and stored in the compact form of `trees`) that correct the box-height triangle-similarity
//! distance from box features that carry over between cameras.
//!
//! Why trees, and why this crate: the inputs are a dozen tabular features with sharp
//! regimes (a box cut off by the frame edge, a car seen side-on), which boosted trees
//! model well from 15k rows with no tuning of network shapes; `forust-ml` builds on
//! stable Rust with no C library, trains in seconds on two cores, and serialises to
//! JSON, so a fitted model is an ordinary file.
//!
//! The trees predict `ln(true distance / pinhole distance)`: the answer stays anchored
//! to the geometry, and features outside the training data can only nudge it.

use serde::{Deserialize, Serialize};

use super::fusion::{fuse, ground_cue, Cue};
use super::trees::{Forest, TreeEnsemble};
use super::{ClassSizes, Distance, DistanceEstimator};
use crate::camera::Camera;
use crate::frame::{Detection, DistanceMethod};
use crate::geometry::{BBox, BorderContact};

/// How many features a box has.
pub const N_FEATURES: usize = 14;

/// One box's features, in the column order of [`FEATURE_NAMES`].
pub type FeatureRow = [f64; N_FEATURES];

/// Feature names, in column order.
pub const FEATURE_NAMES: [&str; N_FEATURES] = [
    "ln_pinhole_m",
    "height_over_fy",
    "width_over_fx",
    "bottom_over_fy_per_mount",
    "top_over_fy",
    "center_x_over_fx",
    "left_over_fx",
    "right_over_fx",
    "touches_left",
    "touches_top",
    "touches_right",
    "touches_bottom",
    "class_code",
    "aspect_w_over_h",
];

/// Features that encode the rig more than the distance: where a box's edges sit
/// above or below the principal point depends on the camera's pitch and height, so
/// trees that learn them learn one recording day's camera. Models are trained
/// without them (`monorange fit --form learned --with-rig-position` trains the old
/// way). Held out by whole recording days (`--group-by calibration`), trees with
/// them did worse than the plain pinhole estimate on a camera they had not seen.
pub const RIG_SPECIFIC_FEATURES: &[&str] = &["bottom_over_fy_per_mount", "top_over_fy"];

/// Features that move when a box is scaled about the middle of its bottom edge, as
/// an object coming nearer is, other than its height: models are trained without
/// them for boxes clear of the frame's edges, so that the size constraint (a larger pinhole estimate never nearer, a taller
/// box never farther) makes a box scaled up about its bottom never farther, while the
/// aspect stays free. A free aspect lets the trees tell a van (tall for its width)
/// from a car; constraining it as well, which made any taller box of the same width
/// never farther, cost accuracy on unseen drives.
pub const SCALE_VARIANT_FEATURES: &[&str] = &["width_over_fx", "left_over_fx", "right_over_fx"];

/// Whether a row's box touches an edge of the frame (its `touches_*` flags).
pub fn touches_a_border(row: &FeatureRow) -> bool {
    row[8..12].iter().any(|&touches| touches > 0.5)
}

/// Which features a model reads as missing (the trees' missing branch): the one rule
/// for training rows and for the boxes it later estimates.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FeatureMask {
    /// Columns left out of every row.
    always: Vec<usize>,
    /// Columns left out too for boxes clear of the frame's edges.
    when_whole: Vec<usize>,
}

impl FeatureMask {
    /// The mask of feature names (names it does not know are ignored).
    pub fn new(always: &[String], when_whole: &[String]) -> FeatureMask {
        let columns = |names: &[String]| -> Vec<usize> {
            names
                .iter()
                .filter_map(|name| FEATURE_NAMES.iter().position(|f| f == name))
                .collect()
        };
        FeatureMask {
            always: columns(always),
            when_whole: columns(when_whole),
        }
    }

    /// Sets a row's left-out features to missing.
    pub fn apply(&self, row: &mut FeatureRow) {
        let whole = !touches_a_border(row);
        for &i in &self.always {
            row[i] = f64::NAN;
        }
        if whole {
            for &i in &self.when_whole {
                row[i] = f64::NAN;
            }
        }
    }
}

/// Mount height assumed for cameras that do not state theirs (KITTI's).
pub const DEFAULT_MOUNT_HEIGHT_M: f64 = 1.65;

/// Class codes for the trees. Buses share trucks' code and motorcycles bicycles':
/// the training data has no buses or motorcycles of their own.
pub fn class_code(class_name: &str) -> Option<f64> {
    Some(match class_name {
        "car" => 0.0,
        "truck" | "bus" => 1.0,
        "person" => 2.0,
        // A KITTI Cyclist box is rider and machine: the merged riders' box.
        "bicycle" | "motorcycle" | "cyclist" | "motorcyclist" => 3.0,
        _ => return None,
    })
}

/// Reference heights for the `ln_pinhole_m` anchor. The cyclist figure is KITTI's
/// box height of bicycle and rider together (1.72 m), because KITTI's Cyclist boxes
/// hold both.
pub fn anchor_sizes() -> ClassSizes {
    use super::ObjectSize;
    ClassSizes::default()
        .with_size("bicycle", ObjectSize::new(1.72, 0.57, 0.10, 0.14))
        .with_size("motorcycle", ObjectSize::new(1.72, 0.80, 0.15, 0.10))
        .with_size("cyclist", ObjectSize::new(1.72, 0.57, 0.10, 0.14))
        .with_size("motorcyclist", ObjectSize::new(1.72, 0.80, 0.15, 0.10))
}

/// The features of one box seen by one camera; `None` for an unknown class or an
/// empty box.
pub fn features(bbox: &BBox, class_name: &str, camera: &Camera, anchors: &ClassSizes) -> Option<FeatureRow> {
    let code = class_code(class_name)?;
    let size = anchors.get(class_name)?;
    let (h, w) = (bbox.height_px() as f64, bbox.width_px() as f64);
    if h < 1.0 || w < 1.0 {
        return None;
    }
    let mount = camera.mount_height_m.unwrap_or(DEFAULT_MOUNT_HEIGHT_M);
    let contact = BorderContact::detected(bbox, camera.width, camera.height);
    let flag = |b: bool| b as u8 as f64;
    // The box's corners and centre as rays: what one camera's pixels say in any other's.
    let top_left = camera.normalized(f64::from(bbox.x1), f64::from(bbox.y1));
    let bottom_right = camera.normalized(f64::from(bbox.x2), f64::from(bbox.y2));
    let centre_x = camera.normalized(f64::from(bbox.center_x()), camera.cy).x;
    Some([
        (size.height_m * camera.fy / h).ln(),
        h / camera.fy,
        w / camera.fx,
        bottom_right.y * DEFAULT_MOUNT_HEIGHT_M / mount,
        top_left.y,
        centre_x,
        top_left.x,
        bottom_right.x,
        flag(contact.left),
        flag(contact.top),
        flag(contact.right),
        flag(contact.bottom),
        code,
        w / h,
    ])
}

/// A trained booster with what it needs to make its features.
#[derive(Serialize, Deserialize)]
pub struct LearnedModel {
    /// The model's name in reports.
    pub name: String,
    /// The features it was trained on, in order.
    pub feature_names: Vec<String>,
    /// Spread of ln(true / estimated) on held-out data, per class: the relative
    /// one-sigma uncertainty of an estimate.
    pub log_sigma_by_class: std::collections::BTreeMap<String, f64>,
    /// What the model was trained on, for the record.
    pub trained_on: String,
    /// Features the model was trained without and predicts without (missing);
    /// models from before this field use every feature.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub left_out: Vec<String>,
    /// Features also read as missing for a box clear of the frame's edges; for a box
    /// the frame cuts they are kept (its scaling is not an object coming nearer, and
    /// where its sides lie says how much of it is out of view).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub left_out_when_whole: Vec<String>,
    /// The spread of ln(true / estimated) per class by slice (whole or cut boxes, by
    /// estimated distance), on recording days the probe model did not see: what the
    /// ground cue is weighed against. Models from before this field have none.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub log_sigma_by_slice: std::collections::BTreeMap<String, SliceSigmas>,
    /// Whether estimates combine the trees with the ground-contact cue where the
    /// camera's mount height is known (`monorange fit --without-ground-cue` turns it off).
    #[serde(default = "yes", skip_serializing_if = "is_yes")]
    pub ground_cue: bool,
    /// The boosted trees.
    pub trees: TreeEnsemble,
}

fn yes() -> bool {
    true
}

fn is_yes(b: &bool) -> bool {
    *b
}

/// Upper edges of the estimated-distance bands of [`SliceSigmas`], metres.
pub const SIGMA_BAND_EDGES_M: [f64; 3] = [10.0, 20.0, 40.0];

/// The band of [`SIGMA_BAND_EDGES_M`] a distance falls in.
pub fn sigma_band(meters: f64) -> usize {
    SIGMA_BAND_EDGES_M.iter().take_while(|&&edge| meters >= edge).count()
}

/// One class's spreads by band, for boxes clear of the frame's edges and boxes cut
/// by one; 0 where too few held-out boxes could tell.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SliceSigmas {
    pub whole: [f64; 4],
    pub cut: [f64; 4],
}

impl LearnedModel {
    /// The relative uncertainty of a box of a class, cut by the frame's edge or not, at
    /// an estimated distance: its slice's spread where the model has one, else the
    /// class's.
    pub fn log_sigma_at(&self, class_name: &str, cut: bool, meters: f64) -> Option<f64> {
        let slice = self.log_sigma_by_slice.get(class_name).map(|s| {
            let band = sigma_band(meters);
            if cut {
                s.cut[band]
            } else {
                s.whole[band]
            }
        });
        match slice {
            Some(sd) if sd > 0.0 => Some(sd),
            _ => self.log_sigma(class_name),
        }
    }

    /// The relative uncertainty of a class. Classes the training data did not have
    /// take the spread of the class that shares their code (buses trucks',
    /// motorcycles bicycles'), else the largest spread: never none.
    pub fn log_sigma(&self, class_name: &str) -> Option<f64> {
        let by = &self.log_sigma_by_class;
        by.get(class_name).copied().or_else(|| {
            let code = class_code(class_name)?;
            let twin = ["car", "truck", "person", "bicycle"]
                .into_iter()
                .find(|c| class_code(c) == Some(code))
                .and_then(|c| by.get(c).copied());
            twin.or_else(|| by.values().copied().reduce(f64::max))
        })
    }
}

impl std::fmt::Debug for LearnedModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LearnedModel")
            .field("name", &self.name)
            .field("trained_on", &self.trained_on)
            .finish()
    }
}

/// Wraps a model for use in the frame loop. When the camera's mount height is known
/// (stated, or from `monorange calibrate --video`), the trees' estimate is combined
/// with the ground-contact cue by their uncertainties (see `fusion`).
pub struct LearnedEstimator {
    model: LearnedModel,
    forest: Forest,
    /// The model's left-out features, found once rather than per box.
    mask: FeatureMask,
    anchors: ClassSizes,
    /// For the classes the trees were not trained on (traffic lights, stop signs):
    /// similar triangles on their real sizes.
    fallback: super::PinholeEstimator,
}

impl LearnedEstimator {
    /// The estimator of a trained model; an error when its trees are not trees.
    pub fn new(model: LearnedModel) -> Result<Self, String> {
        let forest = model.trees.forest(N_FEATURES)?;
        let mask = FeatureMask::new(&model.left_out, &model.left_out_when_whole);
        Ok(LearnedEstimator {
            model,
            forest,
            mask,
            anchors: anchor_sizes(),
            fallback: super::PinholeEstimator::new(super::SizeCue::Auto, ClassSizes::default()),
        })
    }

    /// The trees alone, never combined with the ground cue.
    pub fn trees_only(mut self) -> Self {
        self.model.ground_cue = false;
        self
    }

    /// The trained model.
    pub fn model(&self) -> &LearnedModel {
        &self.model
    }

    /// The trees' distance for one row of features (the features the model was
    /// trained without are read as missing).
    pub fn predict(&self, row: &FeatureRow) -> f64 {
        let mut masked = *row;
        self.mask.apply(&mut masked);
        (row[0] + self.forest.predict(&masked)).exp()
    }
}

impl DistanceEstimator for LearnedEstimator {
    fn name(&self) -> &str {
        &self.model.name
    }

    fn estimate(&self, det: &Detection, camera: &Camera) -> Option<Distance> {
        if class_code(&det.class_name).is_none() {
            return self.fallback.estimate(det, camera);
        }
        let row = features(&det.bbox, &det.class_name, camera, &self.anchors)?;
        let meters = self.predict(&row);
        if !(meters.is_finite() && meters > 0.0) {
            return None;
        }
        let cut = touches_a_border(&row);
        let ground = self
            .model
            .ground_cue
            .then(|| ground_cue(&det.bbox, &det.class_name, camera))
            .flatten();
        // The trees' spread is looked up at the contact's distance where there is one,
        // which does not move with the box's height: so the weights do not either,
        // and a taller box with the same contact still never comes out farther.
        let trees_sd = self
            .model
            .log_sigma_at(&det.class_name, cut, ground.map_or(meters, |g| g.meters()));
        let Some(sd) = trees_sd else {
            return Some(Distance {
                meters,
                sigma_m: None,
                method: DistanceMethod::Learned,
            });
        };
        let trees = Cue {
            ln_m: meters.ln(),
            ln_sd: sd,
        };
        let cue = match ground {
            Some(ground) => fuse(&[trees, ground]).unwrap_or(trees),
            None => trees,
        };
        Some(Distance {
            meters: cue.meters(),
            sigma_m: Some(cue.meters() * cue.ln_sd),
            method: DistanceMethod::Learned,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_without_training_rows_still_get_an_uncertainty() {
        let e = crate::distance::embedded_learned().unwrap();
        let camera = Camera::from_hfov(1280, 720, 65.5).unwrap();
        for class in ["bus", "motorcycle", "car", "truck", "person", "bicycle"] {
            let det = Detection {
                bbox: BBox::new(500.0, 300.0, 700.0, 500.0),
                score: 0.9,
                class_id: 0,
                class_name: std::sync::Arc::from(class),
            };
            let d = e.estimate(&det, &camera).unwrap();
            assert!(d.sigma_m.is_some_and(|s| s > 0.0), "{class}: {d:?}");
        }
    }

    #[test]
    fn features_are_normalised_by_the_intrinsics() {
        let cam = Camera::from_hfov(1242, 375, 81.0).unwrap();
        let b = BBox::new(600.0, 180.0, 700.0, 280.0);
        let f = features(&b, "car", &cam, &anchor_sizes()).unwrap();
        // The same box in a camera with twice the resolution: the same features.
        let cam2 = cam.for_image_size(2484, 750);
        let b2 = BBox::new(1200.0, 360.0, 1400.0, 560.0);
        let f2 = features(&b2, "car", &cam2, &anchor_sizes()).unwrap();
        for (a, b) in f.iter().zip(f2.iter()) {
            assert!((a - b).abs() < 1e-9, "{f:?} vs {f2:?}");
        }
        assert!(features(&b, "dog", &cam, &anchor_sizes()).is_none());
    }

    proptest::proptest! {
        // With the road contact combined in, as without it: a box scaled up about
        // the middle of its bottom edge (an object coming nearer, its road contact
        // kept) never comes out farther.
        #[test]
        fn a_box_scaled_up_about_its_bottom_is_never_farther(
            centre in 60.0f32..1180.0,
            width in 8.0f32..200.0,
            bottom in 180.0f32..340.0,
            height in 8.0f32..150.0,
            grow in 1.0f32..1.6,
            class in proptest::sample::select(vec!["car", "truck", "person", "bicycle"]),
            mount in proptest::option::of(1.0f64..2.5),
        ) {
            let mut cam = Camera::from_hfov(1242, 375, 81.0).unwrap();
            cam.mount_height_m = mount;
            cam.pitch_deg = mount.map(|_| 0.5);
            let e = crate::distance::embedded_learned().unwrap();
            let at = |scale: f32| {
                let (w, h) = (width * scale, (height * scale).min(bottom - 1.0));
                let det = Detection {
                    bbox: BBox::new((centre - w / 2.0).max(0.0), bottom - h, (centre + w / 2.0).min(1242.0), bottom),
                    score: 0.9,
                    class_id: 0,
                    class_name: std::sync::Arc::from(class),
                };
                e.estimate(&det, &cam).map(|d| d.meters)
            };
            // Boxes the frame cuts (within 30 px of an edge here, 7.5 px counts) keep
            // their width and sides as features and are not claimed: a cut box's scaling
            // is not an object coming nearer.
            let inside = centre - width * grow / 2.0 > 30.0 && centre + width * grow / 2.0 < 1212.0 && height * grow < bottom - 30.0;
            if let (true, Some(small), Some(large)) = (inside, at(1.0), at(grow)) {
                proptest::prop_assert!(large <= small * (1.0 + 1e-9), "{large} m > {small} m");
            }
        }
    }

    #[test]
    fn mount_height_scales_the_ground_feature() {
        let mut cam = Camera::from_hfov(1242, 375, 81.0).unwrap();
        let b = BBox::new(600.0, 180.0, 700.0, 280.0);
        cam.mount_height_m = Some(1.65);
        let at_kitti = features(&b, "car", &cam, &anchor_sizes()).unwrap()[3];
        cam.mount_height_m = Some(3.3);
        let high = features(&b, "car", &cam, &anchor_sizes()).unwrap()[3];
        assert!((at_kitti - 2.0 * high).abs() < 1e-12);
    }
}
