//! Labelled photos in the KITTI object layout, for end-to-end evaluation:
//! `image_2/<frame>.png`, `label_2/<frame>.txt`, `calib/<frame>.txt`.
//!
//! A label line is `type truncated occluded alpha x1 y1 x2 y2 h w l x y z rot_y`;
//! the true distance is `z`, the depth of the object's 3D box along the camera axis.
//! `DontCare` regions are ignored; classes without a detector class (Tram, Misc)
//! are kept for reporting, like in the CSV datasets.

use std::path::{Path, PathBuf};

use super::dataset::{detector_class, Sample};
use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::geometry::BBox;

/// One photo with its labelled objects.
#[derive(Debug, Clone)]
pub struct LabelledImage {
    /// The frame id (the file stem).
    pub frame: String,
    /// The image file.
    pub image: PathBuf,
    /// Intrinsics from the calibration file, for the calibrated (uncropped) image
    /// size; call [`LabelledImage::camera_for`] with the decoded image's size.
    pub camera: Camera,
    /// The labelled objects.
    pub labels: Vec<Sample>,
}

impl LabelledImage {
    /// The camera for the decoded image. KITTI frames differ by a few pixels in size
    /// and some are crops from the top-left corner: either way the pixels are the
    /// calibrated ones, so only the image size changes, never the focal length.
    pub fn camera_for(&self, width: u32, height: u32) -> Camera {
        Camera {
            width,
            height,
            ..self.camera.clone()
        }
    }
}

/// Reads every frame of a KITTI-layout folder, in frame order.
pub fn read_dir(root: &Path) -> Result<Vec<LabelledImage>> {
    let images_dir = root.join("image_2");
    let entries = std::fs::read_dir(&images_dir).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => Error::InvalidArgument(format!(
            "{} is not a KITTI-layout folder: it has no image_2/ (expected image_2/, label_2/, calib/)",
            root.display()
        )),
        _ => Error::io(&images_dir, e),
    })?;
    let mut images: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e, "png" | "jpg" | "jpeg"))
        })
        .collect();
    images.sort();
    if images.is_empty() {
        return Err(Error::EmptyDirectory { path: images_dir });
    }
    images
        .into_iter()
        .map(|image| {
            let frame = image
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or_default()
                .to_string();
            let camera = Camera::from_file(&root.join("calib").join(format!("{frame}.txt")))?;
            let label_path = root.join("label_2").join(format!("{frame}.txt"));
            let text = std::fs::read_to_string(&label_path).map_err(|e| match e.kind() {
                std::io::ErrorKind::NotFound => Error::NotFound {
                    path: label_path.clone(),
                },
                _ => Error::io(&label_path, e),
            })?;
            let labels = parse_labels(&label_path, &text, &frame, &camera)?;
            Ok(LabelledImage {
                frame,
                image,
                camera,
                labels,
            })
        })
        .collect()
}

/// Parses a KITTI label file into samples; a malformed line is an error naming the
/// file, line and field.
pub fn parse_labels(path: &Path, text: &str, frame: &str, camera: &Camera) -> Result<Vec<Sample>> {
    const FIELDS: [&str; 15] = [
        "type",
        "truncated",
        "occluded",
        "alpha",
        "x1",
        "y1",
        "x2",
        "y2",
        "h",
        "w",
        "l",
        "x",
        "y",
        "z",
        "rot_y",
    ];
    let mut samples = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.is_empty() || fields[0] == "DontCare" {
            continue;
        }
        let bad = |column: &str, reason: String| Error::Dataset {
            path: path.to_path_buf(),
            line: i + 1,
            column: column.to_string(),
            reason,
        };
        if fields.len() < FIELDS.len() {
            return Err(bad(
                FIELDS[fields.len()],
                format!("{} fields, expected 15", fields.len()),
            ));
        }
        let num = |k: usize| -> Result<f64> {
            fields[k]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(FIELDS[k], format!("'{}' is not a number", fields[k])))
        };
        let Some(class) = detector_class(fields[0]) else {
            continue;
        };
        let bbox = BBox::new(num(4)? as f32, num(5)? as f32, num(6)? as f32, num(7)? as f32);
        let distance_m = num(13)?;
        if bbox.width_px() <= 0.0 || bbox.height_px() <= 0.0 || distance_m <= 0.0 {
            continue;
        }
        samples.push(Sample {
            line: i + 1,
            frame: Some(frame.to_string()),
            dataset_class: fields[0].to_string(),
            class,
            bbox,
            distance_m,
            x_m: Some(num(11)?),
            truncated: Some(num(1)?),
            occluded: Some(num(2)? as u8),
            size_cm: super::dataset::size_cm(num(8)?, num(9)?, num(10)?),
            camera: camera.clone(),
        });
    }
    Ok(samples)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera::from_hfov(1242, 375, 80.0).unwrap()
    }

    #[test]
    fn parses_kitti_label_lines() {
        let text = "Car 0.00 0 -1.56 564.62 174.59 616.43 224.74 1.61 1.66 3.20 -0.69 1.69 25.01 -1.59\n\
                    DontCare -1 -1 -10 503.89 169.71 590.61 190.13 -1 -1 -1 -1000 -1000 -1000 -10\n\
                    Tram 0.00 2 1.0 1.0 2.0 30.0 40.0 3.0 2.5 15.0 1.0 1.7 40.0 0.1\n";
        let s = parse_labels(Path::new("l.txt"), text, "000010", &cam()).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].class, s[0].distance_m, s[0].line), (Some("car"), 25.01, 1));
        assert!(s[0].is_clean());
        assert_eq!((s[1].class, s[1].occluded, s[1].line), (None, Some(2), 3));
    }

    #[test]
    fn malformed_lines_name_the_field() {
        let err = parse_labels(Path::new("l.txt"), "Car 0 0 0 1 2 3\n", "1", &cam())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("l.txt") && err.contains("line 1") && err.contains("y2"),
            "{err}"
        );
        let text = "Car 0.00 0 -1.56 564.62 174.59 616.43 224.74 1.61 1.66 3.20 -0.69 1.69 far -1.59\n";
        let err = parse_labels(Path::new("l.txt"), text, "1", &cam())
            .unwrap_err()
            .to_string();
        assert!(err.contains("column z") && err.contains("'far'"), "{err}");
    }

    #[test]
    fn crops_keep_the_focal_length() {
        let image = LabelledImage {
            frame: "1".into(),
            image: PathBuf::from("x.png"),
            camera: cam(),
            labels: vec![],
        };
        let c = image.camera_for(1224, 370);
        assert_eq!((c.fx, c.cx, c.width), (cam().fx, cam().cx, 1224));
    }
}
