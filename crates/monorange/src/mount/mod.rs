//! Camera height and horizon from the traffic a camera sees. On a flat road a car of
//! height `H` at distance `Z` has a box `b = f H / Z` pixels tall whose bottom edge
//! sits `f h / Z` below the horizon, `h` being the camera's height. So over many cars
//!
//! ```text
//! bottom row = horizon row + (h / H) * box height
//! ```
//!
//! a straight line whose intercept is the horizon (hence the pitch) and whose slope
//! times a typical car height is the camera height. Real boxes stray from it (cars
//! of other heights, occluded bottoms, slopes), so the line is fitted robustly
//! (Theil–Sen, then least squares without the outliers) and its uncertainty taken by resampling
//! whole stretches of the drive: the boxes of one car in consecutive frames are not
//! independent evidence.
//!
//! Two things the line does not take, because real boxes say so:
//! - boxes that are not a car's contact with the road: narrower than tall (vans and
//!   trucks called `car`), or behind a nearer car in the same frame (`screen`);
//! - a correction for the roof a camera above the car sees. Boxes of real cars fit
//!   the line as if no roof were seen (the rear window slopes down to a trunk below
//!   the roof, and the bottom edge is the tyres' contact, behind the bumper): on
//!   KITTI's labelled cars such a correction put the camera too high on every
//!   recording day.

mod cars;
mod fuse;
mod line;
mod online;

pub use cars::{
    car_boxes, screen, usable, CarBox, Dropped, FrameSampler, MIN_BOX_HEIGHT_PX, MIN_CAR_ASPECT, MIN_CAR_SCORE,
    SAMPLES_PER_S,
};
pub use fuse::fuse_estimates;
pub use online::{SelfCalibration, MAX_BOXES};

use crate::camera::{Camera, MAX_PITCH_DEG};
use crate::error::{Error, Result};
use crate::stats::{sd, Rng};
use line::robust_line;

/// The height of a typical car's detector box, metres: KITTI cars are 1.53 m tall on
/// average, and yolov12n's boxes of them a median 5 % shorter than the labels (see
/// `fit::augment`).
pub const CAR_BOX_HEIGHT_M: f64 = 1.53 * 0.95;

/// Fewer usable boxes than this are refused: the line would be a guess.
pub const MIN_BOXES: usize = 30;

/// The box heights must spread by at least this ratio (90th / 10th percentile):
/// cars all at one distance fix a point, not a line.
const MIN_HEIGHT_SPREAD: f64 = 1.5;

/// Resamples for the uncertainty.
const BOOTSTRAP_ROUNDS: usize = 100;

/// What the traffic says about the camera's mounting.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MountEstimate {
    /// Camera height above the road, metres.
    pub mount_height_m: f64,
    /// One standard deviation, from resampling stretches of the drive.
    pub mount_height_sd_m: f64,
    /// Downward tilt of the optical axis, degrees (the camera file's convention).
    pub pitch_deg: f64,
    /// One standard deviation of the pitch, degrees.
    pub pitch_sd_deg: f64,
    /// Image row of the horizon, pixels.
    pub horizon_row_px: f64,
    /// Car boxes the line was fitted to.
    pub boxes_used: usize,
    /// Frames they came from.
    pub frames_used: usize,
    /// Boxes left out before the fit, and why (see [`screen`]).
    pub dropped: Dropped,
}

impl MountEstimate {
    /// Gives `camera` this mount height and pitch.
    pub fn apply(&self, camera: &mut Camera) {
        camera.mount_height_m = Some(self.mount_height_m);
        camera.pitch_deg = Some(self.pitch_deg);
        camera.mount_height_sd_m = Some(self.mount_height_sd_m);
        camera.pitch_sd_deg = Some(self.pitch_sd_deg);
    }

    /// The estimate as a frame carries it.
    pub fn reading(&self) -> crate::frame::CameraMount {
        crate::frame::CameraMount {
            height_m: self.mount_height_m,
            height_sd_m: self.mount_height_sd_m,
            pitch_deg: self.pitch_deg,
            pitch_sd_deg: self.pitch_sd_deg,
            boxes: self.boxes_used,
        }
    }
}

/// Estimates the camera's height and pitch from car boxes seen by `camera` (whose
/// `fy` and `cy` turn the horizon row into a pitch), cars being `car_height_m` tall.
pub fn estimate_mount(boxes: &[CarBox], camera: &Camera, car_height_m: f64) -> Result<MountEstimate> {
    estimate_mount_resampled(boxes, camera, car_height_m, BOOTSTRAP_ROUNDS)
}

/// [`estimate_mount`] with `rounds` resamples for the uncertainty (fewer are faster
/// and rougher).
pub fn estimate_mount_resampled(
    boxes: &[CarBox],
    camera: &Camera,
    car_height_m: f64,
    rounds: usize,
) -> Result<MountEstimate> {
    let (boxes, dropped) = screen(boxes);
    let boxes = &boxes[..];
    let frames = {
        let mut f: Vec<u64> = boxes.iter().map(|b| b.frame).collect();
        f.sort_unstable();
        f.dedup();
        f
    };
    if boxes.len() < MIN_BOXES {
        return Err(Error::TooLittleData(format!(
            "{} usable car boxes in {} frames; the camera's height and horizon need at least {MIN_BOXES} \
             (cars not cut by the frame's edges, at least {MIN_BOX_HEIGHT_PX} px tall, as wide as tall, not \
             behind a nearer car; {} narrower and {} hidden were left out): give a longer drive with traffic",
            boxes.len(),
            frames.len(),
            dropped.narrow,
            dropped.hidden
        )));
    }
    // Box height on bottom row: the bottom row depends on the distance alone, the
    // height on the car's size too, which would bias the slope the other way round.
    let points: Vec<(f64, f64)> = boxes
        .iter()
        .map(|b| (f64::from(b.bbox.y2), f64::from(b.bbox.height_px())))
        .collect();
    let spread = {
        let mut h: Vec<f64> = points.iter().map(|p| p.1).collect();
        h.sort_by(f64::total_cmp);
        h[h.len() * 9 / 10] / h[h.len() / 10]
    };
    if spread < MIN_HEIGHT_SPREAD {
        return Err(Error::TooLittleData(format!(
            "the {} car boxes are all of about one size (heights spread {spread:.2}x, at least \
             {MIN_HEIGHT_SPREAD}x needed): cars near and far are needed to tell height from horizon",
            boxes.len()
        )));
    }
    // height = (H / h) * (bottom - horizon): slope H / h, zero at the horizon.
    let to_mount = |(slope, intercept): (f64, f64)| {
        let horizon = -intercept / slope;
        let pitch_deg = -camera.normalized(camera.cx, horizon).y.atan().to_degrees();
        (car_height_m / slope, pitch_deg, horizon)
    };
    let fit = |points: &[(f64, f64)]| to_mount(robust_line(points));
    let (mount_height_m, pitch_deg, horizon_row_px) = fit(&points);
    if !(0.2..=6.0).contains(&mount_height_m) || pitch_deg.abs() > MAX_PITCH_DEG {
        return Err(Error::TooLittleData(format!(
            "the car boxes do not fit a camera above a flat road (they give a height of {mount_height_m:.2} m \
             and a pitch of {pitch_deg:.1} degrees)"
        )));
    }
    // Resample stretches of the drive: about 40 blocks of consecutive frames.
    let span = frames.last().copied().unwrap_or(0) - frames.first().copied().unwrap_or(0) + 1;
    let block_len = (span / 40).max(1);
    let mut blocks: std::collections::BTreeMap<u64, Vec<(f64, f64)>> = Default::default();
    for (b, p) in boxes.iter().zip(&points) {
        blocks.entry(b.frame / block_len).or_default().push(*p);
    }
    let blocks: Vec<Vec<(f64, f64)>> = blocks.into_values().collect();
    let mut rng = Rng::new(0x006d_6f75_6e74);
    let (mut heights, mut pitches) = (Vec::new(), Vec::new());
    for _ in 0..rounds.max(2) {
        let mut sample = Vec::with_capacity(points.len());
        for _ in 0..blocks.len() {
            let i = ((rng.uniform() * blocks.len() as f64) as usize).min(blocks.len() - 1);
            sample.extend_from_slice(&blocks[i]);
        }
        let (h, p, _) = fit(&sample);
        heights.push(h);
        pitches.push(p);
    }
    Ok(MountEstimate {
        mount_height_m,
        mount_height_sd_m: sd(&heights),
        pitch_deg,
        pitch_sd_deg: sd(&pitches),
        horizon_row_px,
        boxes_used: boxes.len(),
        frames_used: frames.len(),
        dropped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;

    /// A camera `h` metres above a flat road, pitched down by `pitch_deg`, sees cars
    /// of KITTI's sizes at 6–60 m; each box is the projection of the car's 3D box,
    /// its edges moved by `noise_px` pixels (one standard deviation).
    fn synthetic(camera: &Camera, h: f64, pitch_deg: f64, cars: usize, noise_px: f64) -> Vec<CarBox> {
        let mut rng = Rng::new(7);
        let (sin, cos) = pitch_deg.to_radians().sin_cos();
        let mut out = Vec::new();
        for i in 0..cars {
            let height = 1.53 + HEIGHT_SD * rng.normal();
            let width = 1.62 + 0.11 * rng.normal();
            let length = 3.9 + 0.4 * rng.normal();
            let z = 6.0 + 54.0 * rng.uniform();
            let x = -8.0 + 16.0 * rng.uniform();
            let (mut u_min, mut u_max, mut v_min, mut v_max) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for (dx, dy, dz) in corners(width, height, length) {
                // Road frame: y down from the camera, the road at y = h.
                let (px, py, pz) = (x + dx, h - dy, z + dz);
                // Pitch down: rotate about the x axis.
                let (cy_, cz) = (py * cos - pz * sin, py * sin + pz * cos);
                let [u, v] = camera.project([px, cy_, cz]).unwrap();
                u_min = u_min.min(u);
                u_max = u_max.max(u);
                v_min = v_min.min(v);
                v_max = v_max.max(v);
            }
            let jitter = |rng: &mut Rng| (noise_px * rng.normal()) as f32;
            let bbox = BBox::new(
                u_min as f32 + jitter(&mut rng),
                v_min as f32 + jitter(&mut rng),
                u_max as f32 + jitter(&mut rng),
                v_max as f32 + jitter(&mut rng),
            );
            if usable(&bbox, camera.width, camera.height) {
                out.push(CarBox { frame: i as u64, bbox });
            }
        }
        out
    }

    /// The points of a car seen from behind that bound its box: its rear face at the
    /// given z, from the road to its full height, and the bottom of its sides. The
    /// roof reaching back is left out, as real cars' boxes show it (see the module's
    /// note).
    fn corners(width: f64, height: f64, length: f64) -> Vec<(f64, f64, f64)> {
        let mut c = Vec::new();
        for sx in [-0.5, 0.5] {
            c.extend([
                (sx * width, 0.0, 0.0),
                (sx * width, height, 0.0),
                (sx * width, 0.0, length),
            ]);
        }
        c
    }

    const HEIGHT_SD: f64 = 0.14;

    fn dashcam() -> Camera {
        Camera::centred(1280, 720, 1000.0)
    }

    #[test]
    fn a_synthetic_drive_gives_back_the_height_and_pitch_it_was_made_with() {
        let camera = dashcam();
        for (h, pitch) in [(1.30, 1.5), (1.65, 0.0), (2.2, -1.0)] {
            let boxes = synthetic(&camera, h, pitch, 600, 1.0);
            assert!(boxes.len() > 300, "{}", boxes.len());
            // Rendered at the real car height, so it is the height the line divides by.
            let e = estimate_mount(&boxes, &camera, 1.53).unwrap();
            assert!((e.mount_height_m - h).abs() / h < 0.05, "{h} m: {e:?}");
            assert!((e.pitch_deg - pitch).abs() < 0.3, "{pitch} deg: {e:?}");
            assert!(e.mount_height_sd_m > 0.0 && e.mount_height_sd_m < 0.1, "{e:?}");
            assert!(e.pitch_sd_deg > 0.0 && e.pitch_sd_deg < 0.3, "{e:?}");
        }
    }

    #[test]
    fn wild_boxes_do_not_move_the_line() {
        let camera = dashcam();
        let mut boxes = synthetic(&camera, 1.5, 1.0, 500, 1.0);
        // Every tenth car's bottom hidden behind another car: its box ends 30 % higher.
        for b in boxes.iter_mut().step_by(10) {
            b.bbox.y2 -= 0.3 * b.bbox.height_px();
        }
        let e = estimate_mount(&boxes, &camera, 1.53).unwrap();
        assert!((e.mount_height_m - 1.5).abs() / 1.5 < 0.05, "{e:?}");
        assert!((e.pitch_deg - 1.0).abs() < 0.3, "{e:?}");
    }

    #[test]
    fn too_few_cars_or_cars_all_of_one_size_are_refused() {
        let camera = dashcam();
        let few = synthetic(&camera, 1.5, 1.0, 40, 1.0);
        let err = estimate_mount(&few[..20], &camera, 1.53).unwrap_err().to_string();
        // Cars a little narrower than tall are left out as vans, and said to be.
        let (kept, dropped) = screen(&few[..20]);
        assert!(dropped.narrow > 0, "{dropped:?}");
        assert!(
            err.contains(&format!("{} usable car boxes", kept.len()))
                && err.contains("at least 30")
                && err.contains(&format!("{} narrower and 0 hidden were left out", dropped.narrow)),
            "{err}"
        );
        let same: Vec<CarBox> = (0..50)
            .map(|i| CarBox {
                frame: i,
                bbox: BBox::new(600.0, 400.0 + (i % 3) as f32, 660.0, 440.0 + (i % 3) as f32),
            })
            .collect();
        let err = estimate_mount(&same, &camera, 1.53).unwrap_err().to_string();
        assert!(err.contains("one size"), "{err}");
    }

    /// KITTI's labelled cars (the fixture's sample of the training labels), one
    /// recording day at a time: the rig's camera is 1.65 m above the road and level.
    #[test]
    fn kitti_label_boxes_give_back_the_rigs_height_and_level_pitch() {
        let csv = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/kitti/objects-sample.csv");
        let data = crate::eval::dataset::Dataset::from_csv(&csv, None).unwrap();
        let mut days: std::collections::BTreeMap<String, (Camera, Vec<CarBox>)> = Default::default();
        for s in data.samples.iter().filter(|s| s.dataset_class == "Car" && s.is_clean()) {
            let day = format!("{:.2}", s.camera.fx);
            let frame: u64 = s.frame.as_deref().and_then(|f| f.parse().ok()).unwrap_or(0);
            if usable(&s.bbox, s.camera.width, s.camera.height) {
                let entry = days.entry(day).or_insert_with(|| (s.camera.clone(), Vec::new()));
                entry.1.push(CarBox { frame, bbox: s.bbox });
            }
        }
        let mut checked = 0;
        for (day, (camera, boxes)) in &days {
            if boxes.len() < MIN_BOXES {
                continue;
            }
            // Label boxes are the whole car: its real mean height.
            let e = estimate_mount(boxes, camera, 1.53).unwrap();
            assert!((e.mount_height_m - 1.65).abs() < 0.15, "day fx {day}: {e:?}");
            assert!(e.pitch_deg.abs() < 1.0, "day fx {day}: {e:?}");
            checked += 1;
        }
        assert!(
            checked >= 1,
            "{:?}",
            days.iter().map(|(d, (_, b))| (d, b.len())).collect::<Vec<_>>()
        );
    }

    /// What a COCO detector calls `car` on KITTI's three training days: its labelled
    /// cars, vans and trucks, occluded ones included (every row of the two smaller
    /// days, a fifteenth of the largest's frames). With the vans and hidden cars
    /// left in and a roof correction, the line put the camera 6-19 % too high; now
    /// 0.0 / +7.4 / +2.8 % (the day at +7.4 % has the lowest cars, 1.48 m on average
    /// against the 1.53 m the line divides by).
    #[test]
    fn what_a_detector_calls_car_gives_back_each_training_days_height() {
        let csv = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/kitti/mount-days.csv");
        let data = crate::eval::dataset::Dataset::from_csv(&csv, None).unwrap();
        let mut days: std::collections::BTreeMap<String, (Camera, Vec<CarBox>)> = Default::default();
        for s in &data.samples {
            let frame: u64 = s.frame.as_deref().and_then(|f| f.parse().ok()).unwrap_or(0);
            if usable(&s.bbox, s.camera.width, s.camera.height) {
                let day = format!("{:.2}", s.camera.fx);
                let entry = days.entry(day).or_insert_with(|| (s.camera.clone(), Vec::new()));
                entry.1.push(CarBox { frame, bbox: s.bbox });
            }
        }
        assert_eq!(days.len(), 3, "{:?}", days.keys().collect::<Vec<_>>());
        for (day, (camera, boxes)) in &days {
            let e = estimate_mount(boxes, camera, 1.53).unwrap();
            assert!((e.mount_height_m / 1.65 - 1.0).abs() < 0.08, "day fx {day}: {e:?}");
            assert!(e.dropped.narrow > 0 && e.dropped.hidden > 0, "day fx {day}: {e:?}");
            assert_eq!(e.boxes_used + e.dropped.narrow + e.dropped.hidden, boxes.len());
        }
    }

    #[test]
    fn boxes_cut_by_the_frame_or_tiny_are_not_used() {
        assert!(usable(&BBox::new(100.0, 300.0, 200.0, 380.0), 1280, 720));
        assert!(!usable(&BBox::new(100.0, 300.0, 200.0, 719.5), 1280, 720));
        assert!(!usable(&BBox::new(0.0, 300.0, 200.0, 380.0), 1280, 720));
        assert!(!usable(&BBox::new(100.0, 300.0, 110.0, 308.0), 1280, 720));
    }
}
