//! A camera file from what the user has: photos of an object of known size, the
//! lens's specifications, or a drive with traffic (for the mount height and pitch).

mod photos;

use std::path::PathBuf;

use crate::camera::Camera;
use crate::detect::Detector;
use crate::error::{Error, Result};
use crate::frame::CameraEstimate;
use crate::geometry::BBox;
use crate::mount::{estimate_mount, fuse_estimates, MountEstimate, CAR_BOX_HEIGHT_M, MIN_CAR_SCORE};
use crate::pipeline::{camera_choice, load_detector, DetectorPlan, Plan};
use crate::road::LaneCalibration;
use crate::settings::Settings;
use crate::source::Input;
use photos::calibrate_from_photos;
pub use photos::{
    camera_from_lens, focal_from_known_objects, Extent, FocalEstimate, KnownObject, LensSpec, MeasuredPhoto,
    ReferencePhoto, WidthHeight,
};

/// How to calibrate.
#[derive(Debug, Clone)]
pub enum CalibrationRequest {
    /// Photos of one object of known size at known distances: the focal length.
    Photos {
        /// The photos, each with its distance and, optionally, the object's box.
        photos: Vec<ReferencePhoto>,
        /// The object's real width or height, metres.
        size_m: f64,
        /// Which of the two `size_m` is.
        extent: Extent,
        /// The detector class that finds the object where no box is given.
        class: String,
    },
    /// A lens and sensor, or a 35 mm-equivalent focal length, at an image size.
    Lens {
        /// The lens.
        spec: LensSpec,
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
    },
    /// A drive with traffic: the camera's height above the road and its pitch, on
    /// the intrinsics of the settings' camera (a file, or a field of view).
    Drive {
        /// A video, or a folder of its frames.
        drive: PathBuf,
        /// The height of a typical car's detector box, metres.
        car_height_m: f64,
    },
}

impl CalibrationRequest {
    /// Photos of one object: each photo with its distance and, when given, the
    /// object's box (none at all to detect it, as the largest box of `class`); the
    /// object's real width or height, metres.
    pub fn photos(
        paths: &[PathBuf],
        distances_m: &[f64],
        boxes: &[BBox],
        (width_m, height_m): (Option<f64>, Option<f64>),
        class: &str,
    ) -> Result<Self> {
        let (size_m, extent) = match (width_m, height_m) {
            (Some(w), None) => (w, Extent::Width),
            (None, Some(h)) => (h, Extent::Height),
            _ => {
                let why = "give the reference object's real size, its width or its height in metres";
                return Err(Error::setting("calibrate.object_size_m", why));
            }
        };
        let n = paths.len();
        if distances_m.len() != n {
            let why = format!(
                "{n} photo(s) but {} distance(s): give one distance per photo",
                distances_m.len()
            );
            return Err(Error::setting("calibrate.distances_m", why));
        }
        if !boxes.is_empty() && boxes.len() != n {
            let why = format!(
                "{n} photo(s) but {} box(es): give one box per photo, or none to detect the object",
                boxes.len()
            );
            return Err(Error::setting("calibrate.boxes", why));
        }
        let photos = paths
            .iter()
            .zip(distances_m)
            .enumerate()
            .map(|(i, (path, &distance_m))| ReferencePhoto {
                path: path.clone(),
                distance_m,
                bbox: boxes.get(i).copied(),
            })
            .collect();
        Ok(CalibrationRequest::Photos {
            photos,
            size_m,
            extent,
            class: class.to_string(),
        })
    }

    /// A drive with the default car height.
    pub fn drive(drive: PathBuf) -> Self {
        CalibrationRequest::Drive {
            drive,
            car_height_m: CAR_BOX_HEIGHT_M,
        }
    }
}

/// What the calibration measured on the way to its camera.
#[derive(Debug, Clone)]
pub enum Found {
    /// The object in each photo, and the focal length they agree on.
    Photos {
        /// Each photo's box and focal length.
        photos: Vec<MeasuredPhoto>,
        /// The focal length and how far the photos disagree.
        estimate: FocalEstimate,
    },
    /// Nothing beyond the lens's own figures.
    Lens,
    /// The drive's cars and lanes, and the mount they agree on.
    Drive {
        /// The cars' mount line, when there were enough of them.
        traffic: Option<Box<MountEstimate>>,
        /// The lanes' vanishing point and width, when they were seen.
        lanes: Option<CameraEstimate>,
        /// The lane width the lanes' height is scaled by, metres.
        lane_width_m: f64,
        /// The two fused (or the one there was): what the camera file states, unrounded.
        estimate: CameraEstimate,
        /// Frames the detector ran on.
        frames_detected: u64,
        /// The detector as it ran: runtime, threshold, network input.
        detector: DetectorPlan,
    },
}

/// A calibrated camera and what it came from.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The camera, ready to be written as a camera file.
    pub camera: Camera,
    /// What was measured.
    pub found: Found,
}

impl Calibration {
    /// What was found, in lines for a person: each photo's box and focal length, the
    /// drive's cars and mount, the intrinsics, and a warning where photos disagree.
    pub fn summary(&self) -> Vec<String> {
        let mut lines = Vec::new();
        match &self.found {
            Found::Photos { photos, estimate } => {
                for m in photos {
                    let b = m.bbox;
                    lines.push(format!(
                        "{}: box [{:.0}, {:.0}, {:.0}, {:.0}], {:.1} px at {} m -> focal {:.1} px",
                        m.path.display(),
                        b.x1,
                        b.y1,
                        b.x2,
                        b.y2,
                        m.object.size_px,
                        m.object.distance_m,
                        m.object.focal_px()
                    ));
                }
                if estimate.max_deviation > 0.1 {
                    lines.push(format!(
                        "warning: the photos disagree by up to {:.0}% from the median; check the distances and boxes",
                        100.0 * estimate.max_deviation
                    ));
                }
            }
            Found::Lens => {}
            Found::Drive {
                traffic,
                lanes,
                lane_width_m,
                estimate,
                frames_detected,
                detector,
            } => {
                lines.push(format!(
                    "detector on {}, input {}",
                    detector.backend,
                    detector.network_input.as_deref().unwrap_or("as the model declares")
                ));
                match traffic {
                    Some(e) => {
                        lines.push(format!(
                            "{} car boxes in {} of {frames_detected} frames: camera {:.2} m above the road (± {:.2}), pitch {:.2} degrees down (± {:.2}), horizon at row {:.0}",
                            e.boxes_used, e.frames_used, e.mount_height_m, e.mount_height_sd_m, e.pitch_deg, e.pitch_sd_deg, e.horizon_row_px
                        ));
                        lines.push(format!(
                            "left out {} car boxes narrower than tall (vans, trucks) and {} behind a nearer car (their bottom edge hidden)",
                            e.dropped.narrow, e.dropped.hidden
                        ));
                    }
                    None => lines.push(format!(
                        "too few cars in {frames_detected} frames for the traffic's estimate"
                    )),
                }
                let sd = |v: Option<f64>| v.unwrap_or(f64::NAN);
                match lanes {
                    Some(l) => lines.push(format!(
                        "lanes: camera {:.2} m above the road (± {:.2}, from a {:.2} m lane), pitch {:.2} degrees down (± {:.2}), yaw {:.2} degrees right",
                        l.height_m,
                        sd(l.height_sigma_m),
                        lane_width_m,
                        l.pitch_deg,
                        sd(l.pitch_sigma_deg),
                        l.yaw_deg.unwrap_or(0.0)
                    )),
                    None => lines.push("lanes: no lane lines read".into()),
                }
                lines.push(format!(
                    "camera file ({}): {:.2} m above the road (± {:.2}), pitch {:.2} degrees down (± {:.2})",
                    estimate.source.as_str(),
                    estimate.height_m,
                    sd(estimate.height_sigma_m),
                    estimate.pitch_deg,
                    sd(estimate.pitch_sigma_deg)
                ));
                return lines;
            }
        }
        let c = &self.camera;
        lines.push(format!(
            "fx = {:.1} px, fy = {:.1} px, principal point ({:.1}, {:.1}), {}x{}, horizontal field of view {:.1} degrees",
            c.fx,
            c.fy,
            c.cx,
            c.cy,
            c.width,
            c.height,
            c.hfov_deg()
        ));
        lines
    }
}

/// Calibrates as `request` says, with the detector of `settings` (its model,
/// runtime, input size and precision) where objects are detected, and the camera of
/// `settings` for a drive. A given `mount_height_m` is kept on photo and lens
/// calibrations. Every argument is checked before a detector loads.
pub fn calibrate(
    settings: &Settings,
    request: &CalibrationRequest,
    mount_height_m: Option<f64>,
) -> Result<Calibration> {
    if let Some(h) = mount_height_m {
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::setting(
                "calibrate.mount_height_m",
                format!("{h}: the camera's height above the road must be positive metres"),
            ));
        }
    }
    let mut calibration = match request {
        CalibrationRequest::Photos {
            photos,
            size_m,
            extent,
            class,
        } => {
            let plan = Plan::for_detector(settings);
            let mut load = || detector(settings, &plan.detector, class);
            let c = calibrate_from_photos(photos, *size_m, *extent, class, &mut load)?;
            Calibration {
                camera: c.camera,
                found: Found::Photos {
                    photos: c.photos,
                    estimate: c.estimate,
                },
            }
        }
        CalibrationRequest::Lens { spec, width, height } => Calibration {
            camera: camera_from_lens(*spec, *width, *height)?,
            found: Found::Lens,
        },
        CalibrationRequest::Drive { drive, car_height_m } => return from_drive(settings, drive, *car_height_m),
    };
    calibration.camera.mount_height_m = mount_height_m.or(calibration.camera.mount_height_m);
    Ok(calibration)
}

/// The settings' detector, as `plan` resolved it, finding `class` alone.
fn detector(settings: &Settings, plan: &DetectorPlan, class: &str) -> Result<Box<dyn Detector>> {
    let mut d = settings.detector.clone();
    d.classes = vec![class.to_string()];
    Ok(Box::new(load_detector(&d, plan)?))
}

fn from_drive(settings: &Settings, drive: &std::path::Path, car_height_m: f64) -> Result<Calibration> {
    if !(car_height_m.is_finite() && car_height_m > 0.5 && car_height_m < 3.0) {
        return Err(Error::setting(
            "calibrate.car_height_m",
            format!("{car_height_m}: a car's box height in metres, between 0.5 and 3"),
        ));
    }
    let choice = camera_choice(&settings.camera)?;
    let mut source = Input::from_path(drive)?.open()?;
    let plan = Plan::for_detector(settings);
    let mut detector = detector(settings, &plan.detector, "car")?;
    // The lanes read the frames the cars are found in, the cars hiding the road.
    let mut lanes = LaneCalibration::new(settings.road.lane_width_prior_m);
    let mut observe = |frame: &crate::frame::Frame, detections: &[crate::frame::Detection]| -> Result<()> {
        let camera = choice.for_frame(frame.width(), frame.height())?;
        let occluders: Vec<BBox> = detections.iter().map(|d| d.bbox).collect();
        lanes.observe(frame, &camera, &occluders);
        Ok(())
    };
    let traffic = super::collect_traffic_with(detector.as_mut(), source.as_mut(), MIN_CAR_SCORE, &mut observe)?;
    if traffic.frames_read == 0 {
        return Err(Error::InvalidArgument(format!("{}: no frames", drive.display())));
    }
    let mut camera = choice.for_frame(traffic.width, traffic.height)?;
    let from_traffic = estimate_mount(&traffic.boxes, &camera, car_height_m);
    let from_lanes = lanes.estimate().copied();
    let Some(fused) = fuse_estimates(from_lanes.as_ref(), from_traffic.as_ref().ok()) else {
        let why = from_traffic.err().map_or_else(String::new, |e| e.to_string());
        return Err(Error::InvalidArgument(format!(
            "{}: cannot calibrate the camera's height and pitch: {why}; and no lane lines to read them from",
            drive.display()
        )));
    };
    fused.for_camera_file().apply(&mut camera);
    Ok(Calibration {
        camera,
        found: Found::Drive {
            traffic: from_traffic.ok().map(Box::new),
            lanes: from_lanes,
            lane_width_m: settings.road.lane_width_prior_m,
            estimate: fused,
            frames_detected: traffic.frames_detected,
            detector: plan.with_frame_size(settings, traffic.width, traffic.height).detector,
        },
    })
}
