//! Camera calibration without a checkerboard.
//!
//! - From photos of an object of known size at a known distance (the second seed
//!   paper's method): by similar triangles, focal_px = pixel size × distance / real size.
//!   Several photos give several estimates; their median is used and their spread
//!   reported, because one badly placed box should not set the focal length.
//! - From lens specifications: focal length in millimetres with the sensor size, or
//!   the 35 mm-equivalent focal length, and the image resolution.

use std::path::PathBuf;

use crate::camera::Camera;
use crate::detect::Detector;
use crate::error::{Error, Result};
use crate::geometry::BBox;
use crate::source::{FrameSource, ImageFiles};

/// Which extent of the object was measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extent {
    /// The object's width.
    Width,
    /// The object's height.
    Height,
}

/// One photo of the reference object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownObject {
    /// The object's extent in the image, pixels.
    pub size_px: f64,
    /// Its real extent, metres.
    pub size_m: f64,
    /// Its distance along the camera axis, metres.
    pub distance_m: f64,
}

impl KnownObject {
    /// The focal length this object implies, pixels.
    pub fn focal_px(&self) -> f64 {
        self.size_px * self.distance_m / self.size_m
    }
}

/// The focal length found from known objects.
#[derive(Debug, Clone, PartialEq)]
pub struct FocalEstimate {
    /// Median over the photos, pixels.
    pub focal_px: f64,
    /// Each photo's own value, pixels.
    pub per_photo_px: Vec<f64>,
    /// Largest relative deviation of a photo from the median.
    pub max_deviation: f64,
}

/// Focal length from photos of an object of known size at known distances.
pub fn focal_from_known_objects(objects: &[KnownObject]) -> Result<FocalEstimate> {
    if objects.is_empty() {
        return Err(Error::InvalidArgument("calibration needs at least one photo".into()));
    }
    for (i, o) in objects.iter().enumerate() {
        for (name, v) in [
            ("pixel size", o.size_px),
            ("real size", o.size_m),
            ("distance", o.distance_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidArgument(format!(
                    "photo {}: {name} {v} is not positive",
                    i + 1
                )));
            }
        }
    }
    let per_photo_px: Vec<f64> = objects.iter().map(KnownObject::focal_px).collect();
    let focal_px = crate::stats::median(&mut per_photo_px.clone());
    let max_deviation = per_photo_px
        .iter()
        .map(|f| (f / focal_px - 1.0).abs())
        .fold(0.0, f64::max);
    Ok(FocalEstimate {
        focal_px,
        per_photo_px,
        max_deviation,
    })
}

/// A camera with square pixels, the given focal length and the principal point at
/// the image centre.
pub fn camera_with_focal(width: u32, height: u32, focal_px: f64) -> Result<Camera> {
    if width == 0 || height == 0 {
        return Err(Error::InvalidCamera(format!("image size {width}x{height} is empty")));
    }
    if !(focal_px.is_finite() && focal_px > 0.0) {
        return Err(Error::InvalidCamera(format!(
            "focal length {focal_px} px is not positive"
        )));
    }
    Ok(Camera::centred(width, height, focal_px))
}

/// Lens and sensor as a maker states them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LensSpec {
    /// True focal length and the sensor's active area, millimetres.
    Sensor {
        /// Focal length, millimetres.
        focal_mm: f64,
        /// Sensor width, millimetres.
        sensor_width_mm: f64,
        /// Sensor height, millimetres.
        sensor_height_mm: f64,
    },
    /// 35 mm-equivalent focal length: the lens that gives the same diagonal field
    /// of view on a 36 x 24 mm frame (diagonal 43.27 mm), as in EXIF's
    /// FocalLengthIn35mmFilm.
    Equivalent35mm {
        /// The 35 mm-equivalent focal length, millimetres.
        focal_mm: f64,
    },
}

/// Diagonal of the 36 x 24 mm frame, millimetres.
const FULL_FRAME_DIAGONAL_MM: f64 = 43.266_615_305_567_87;

/// Intrinsics of a `width` x `height` image from lens specifications.
pub fn camera_from_lens(spec: LensSpec, width: u32, height: u32) -> Result<Camera> {
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(Error::InvalidCamera(format!("{name} {v} mm is not positive")))
        }
    };
    match spec {
        LensSpec::Sensor {
            focal_mm,
            sensor_width_mm,
            sensor_height_mm,
        } => {
            let f = positive("focal length", focal_mm)?;
            let (sw, sh) = (
                positive("sensor width", sensor_width_mm)?,
                positive("sensor height", sensor_height_mm)?,
            );
            let mut camera = camera_with_focal(width, height, f * width as f64 / sw)?;
            camera.fy = f * height as f64 / sh;
            Ok(camera)
        }
        LensSpec::Equivalent35mm { focal_mm } => {
            let f = positive("35 mm-equivalent focal length", focal_mm)?;
            let diagonal_px = (width as f64).hypot(height as f64);
            camera_with_focal(width, height, f * diagonal_px / FULL_FRAME_DIAGONAL_MM)
        }
    }
}

/// Two sizes written `WIDTHxHEIGHT`, such as a sensor's `5.6x4.2` millimetres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WidthHeight {
    /// Width.
    pub width: f64,
    /// Height.
    pub height: f64,
}

impl std::str::FromStr for WidthHeight {
    type Err = String;
    fn from_str(text: &str) -> std::result::Result<Self, String> {
        let (a, b) = text
            .split_once(['x', 'X'])
            .ok_or_else(|| format!("takes WIDTHxHEIGHT, got '{text}'"))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| format!("'{text}': '{s}' is not a positive number"))
        };
        Ok(WidthHeight {
            width: parse(a)?,
            height: parse(b)?,
        })
    }
}

impl WidthHeight {
    /// As whole pixels.
    pub fn pixels(self) -> std::result::Result<(u32, u32), String> {
        let whole = |v: f64| v >= 1.0 && v.fract() == 0.0 && v <= f64::from(u32::MAX);
        if whole(self.width) && whole(self.height) {
            Ok((self.width as u32, self.height as u32))
        } else {
            Err(format!("{}x{} is not whole pixels", self.width, self.height))
        }
    }
}

/// A camera from photos of a known object: what each photo measured, the focal
/// length they agree on, and the camera with it.
#[derive(Debug, Clone, PartialEq)]
pub struct PhotoCalibration {
    pub photos: Vec<MeasuredPhoto>,
    pub estimate: FocalEstimate,
    pub camera: Camera,
}

/// Calibrates from photos of an object of `size_m` (its width or height).
pub fn calibrate_from_photos(
    photos: &[ReferencePhoto],
    size_m: f64,
    extent: Extent,
    class: &str,
    load_detector: &mut dyn FnMut() -> Result<Box<dyn Detector>>,
) -> Result<PhotoCalibration> {
    let (measured, (w, h)) = measure_reference_photos(photos, size_m, extent, class, load_detector)?;
    let objects: Vec<KnownObject> = measured.iter().map(|m| m.object).collect();
    let estimate = focal_from_known_objects(&objects)?;
    let camera = camera_with_focal(w, h, estimate.focal_px)?;
    Ok(PhotoCalibration {
        photos: measured,
        estimate,
        camera,
    })
}

/// A photo of the reference object: where it is, how far the object was, and its
/// box when known (else it is detected).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePhoto {
    /// The photo.
    pub path: PathBuf,
    /// Distance from the camera to the object, metres.
    pub distance_m: f64,
    /// The object's box, pixels; detected when absent.
    pub bbox: Option<BBox>,
}

/// A reference photo with the object's box and what it says about the focal length.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredPhoto {
    /// The photo.
    pub path: PathBuf,
    /// The object's box, pixels.
    pub bbox: BBox,
    /// The object's size and distance.
    pub object: KnownObject,
}

/// The reference object in each photo: the given box, or the largest detection of
/// `class` (the detector is loaded on first need). All photos must be one size,
/// which is returned with the measurements.
pub fn measure_reference_photos(
    photos: &[ReferencePhoto],
    size_m: f64,
    extent: Extent,
    class: &str,
    load_detector: &mut dyn FnMut() -> Result<Box<dyn Detector>>,
) -> Result<(Vec<MeasuredPhoto>, (u32, u32))> {
    let mut detector: Option<Box<dyn Detector>> = None;
    let mut measured = Vec::new();
    let mut image_size: Option<(u32, u32)> = None;
    for photo in photos {
        let frame = ImageFiles::new(vec![photo.path.clone()])
            .next_frame()?
            .ok_or_else(|| Error::NotFound {
                path: photo.path.clone(),
            })?;
        let size = (frame.width(), frame.height());
        if let Some(first) = image_size.filter(|s| *s != size) {
            return Err(Error::InvalidArgument(format!(
                "{} is {}x{} but the first photo is {}x{}: calibrate one image size at a time",
                photo.path.display(),
                size.0,
                size.1,
                first.0,
                first.1
            )));
        }
        image_size = Some(size);
        let bbox = match photo.bbox {
            Some(b) if b.x1 < 0.0 || b.y1 < 0.0 || b.x2 > size.0 as f32 || b.y2 > size.1 as f32 => {
                return Err(Error::InvalidArgument(format!(
                    "{}: the box [{}, {}, {}, {}] reaches outside the {}x{} photo",
                    photo.path.display(),
                    b.x1,
                    b.y1,
                    b.x2,
                    b.y2,
                    size.0,
                    size.1
                )))
            }
            Some(b) => b,
            None => {
                if detector.is_none() {
                    detector = Some(load_detector()?);
                }
                let found = match detector.as_mut() {
                    Some(d) => d.detect(&frame)?,
                    None => Vec::new(),
                };
                found
                    .iter()
                    .filter(|d| &*d.class_name == class)
                    .max_by(|a, b| a.bbox.area_px().total_cmp(&b.bbox.area_px()))
                    .map(|d| d.bbox)
                    .ok_or_else(|| {
                        Error::InvalidArgument(format!(
                            "{}: no {class} detected; give its box (x1,y1,x2,y2)",
                            photo.path.display()
                        ))
                    })?
            }
        };
        let size_px = match extent {
            Extent::Width => bbox.width_px(),
            Extent::Height => bbox.height_px(),
        } as f64;
        measured.push(MeasuredPhoto {
            path: photo.path.clone(),
            bbox,
            object: KnownObject {
                size_px,
                size_m,
                distance_m: photo.distance_m,
            },
        });
    }
    let size = image_size.ok_or_else(|| Error::InvalidArgument("calibration needs at least one photo".into()))?;
    Ok((measured, size))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A car 1.8 m wide seen by a camera of known focal length at several distances:
    /// calibration recovers the focal length it was made with.
    #[test]
    fn known_objects_round_trip_the_focal_length() {
        let true_focal_px = 1400.0;
        let objects: Vec<KnownObject> = [5.0, 10.0, 20.0]
            .iter()
            .map(|&d| KnownObject {
                size_px: true_focal_px * 1.8 / d,
                size_m: 1.8,
                distance_m: d,
            })
            .collect();
        let est = focal_from_known_objects(&objects).unwrap();
        assert!((est.focal_px - true_focal_px).abs() < 1e-9);
        assert!(est.max_deviation < 1e-12);
    }

    #[test]
    fn one_bad_photo_does_not_set_the_focal_length() {
        let good = KnownObject {
            size_px: 140.0,
            size_m: 1.4,
            distance_m: 10.0,
        };
        let bad = KnownObject { size_px: 300.0, ..good };
        let est = focal_from_known_objects(&[good, good, bad]).unwrap();
        assert!((est.focal_px - 1000.0).abs() < 1e-9);
        assert!((est.max_deviation - 1.142857).abs() < 1e-5);
        let err = focal_from_known_objects(&[KnownObject {
            distance_m: 0.0,
            ..good
        }])
        .unwrap_err();
        assert!(err.to_string().contains("distance 0"), "{err}");
        assert!(focal_from_known_objects(&[]).is_err());
    }

    #[test]
    fn lens_specs_give_the_textbook_intrinsics() {
        // 4.25 mm lens on a 5.6 x 4.2 mm sensor at 4032 x 3024.
        let c = camera_from_lens(
            LensSpec::Sensor {
                focal_mm: 4.25,
                sensor_width_mm: 5.6,
                sensor_height_mm: 4.2,
            },
            4032,
            3024,
        )
        .unwrap();
        assert!((c.fx - 3060.0).abs() < 1e-9 && (c.fy - 3060.0).abs() < 1e-9);
        assert_eq!((c.cx, c.cy), (2016.0, 1512.0));
        // A 43.27 mm equivalent lens is "normal": focal length = image diagonal.
        let c = camera_from_lens(
            LensSpec::Equivalent35mm {
                focal_mm: FULL_FRAME_DIAGONAL_MM,
            },
            4032,
            3024,
        )
        .unwrap();
        assert!((c.fx - 5040.0).abs() < 1e-9);
        // The first paper's phone: 29 mm equivalent, 12 MP.
        let c = camera_from_lens(LensSpec::Equivalent35mm { focal_mm: 29.0 }, 4032, 3024).unwrap();
        assert!((c.fx - 3378.2).abs() < 0.1, "{}", c.fx);
        assert!(camera_from_lens(LensSpec::Equivalent35mm { focal_mm: -1.0 }, 4032, 3024).is_err());
    }
}
