//! Box -> distance datasets from CSV: the KITTI object-label layout, or a minimal
//! `class,x1,y1,x2,y2,distance_m` layout with the camera given separately.
//!
//! Malformed files (a missing column, a cell that is not a number) are refused with
//! the file, line and column. Rows that are well-formed but unusable (a zero or
//! negative box size or distance, a class we do not know) are skipped, counted, and
//! listed with their line and column.

use std::path::{Path, PathBuf};

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::geometry::BBox;

/// How a dataset's own class names map to detector classes. KITTI's `Tram` and
/// `Misc` have no detector class: they are kept for reporting but not scored.
pub fn detector_class(dataset_class: &str) -> Option<Option<&'static str>> {
    Some(match dataset_class {
        "Car" | "Van" | "car" => Some("car"),
        "Truck" | "truck" => Some("truck"),
        "Pedestrian" | "Person_sitting" | "person" => Some("person"),
        // A KITTI Cyclist box holds rider and machine: a merged rider's box.
        "Cyclist" | "cyclist" => Some("cyclist"),
        "bicycle" => Some("bicycle"),
        "bus" => Some("bus"),
        "motorcycle" => Some("motorcycle"),
        "motorcyclist" => Some("motorcyclist"),
        "Tram" | "Misc" => None,
        _ => return None,
    })
}

/// One labelled object.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// 1-based line in the source file.
    pub line: usize,
    /// The frame id, when the dataset has one.
    pub frame: Option<String>,
    /// The dataset's own class name, such as `Car` or `Van`.
    pub dataset_class: String,
    /// Detector class it maps to; `None` for classes that are reported but not scored.
    pub class: Option<&'static str>,
    /// The labelled box, pixels.
    pub bbox: BBox,
    /// True depth along the camera axis, metres.
    pub distance_m: f64,
    /// True position right of the camera's axis, metres (KITTI's `x`), when known.
    pub x_m: Option<f64>,
    /// KITTI truncation, 0 (whole) to 1.
    pub truncated: Option<f64>,
    /// KITTI occlusion: 0 visible, 1 partly, 2 largely, 3 unknown.
    pub occluded: Option<u8>,
    /// The object's labelled height, width and length, centimetres, when known: one
    /// tracked object keeps them through its drive.
    pub size_cm: Option<[u32; 3]>,
    /// The camera the box was seen by.
    pub camera: Camera,
}

/// Metres as whole centimetres, for telling one labelled object's size from another's.
pub fn size_cm(h_m: f64, w_m: f64, l_m: f64) -> Option<[u32; 3]> {
    let cm = |m: f64| (m.is_finite() && m > 0.0).then(|| (m * 100.0).round() as u32);
    Some([cm(h_m)?, cm(w_m)?, cm(l_m)?])
}

impl Sample {
    /// A clean car row of `bbox` at `distance_m` seen by `camera`, for tests.
    #[cfg(test)]
    pub(crate) fn car(
        line: usize,
        bbox: crate::geometry::BBox,
        distance_m: f64,
        camera: &crate::camera::Camera,
    ) -> Sample {
        Sample {
            line,
            frame: None,
            dataset_class: "Car".into(),
            class: Some("car"),
            bbox,
            distance_m,
            x_m: None,
            truncated: None,
            occluded: None,
            size_cm: None,
            camera: camera.clone(),
        }
    }

    /// Not truncated and fully visible (rows without the flags count as clean).
    pub fn is_clean(&self) -> bool {
        self.truncated.is_none_or(|t| t <= 0.0) && self.occluded.is_none_or(|o| o == 0)
    }
}

/// A row that was read but not used.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    pub line: usize,
    pub column: String,
    pub reason: String,
}

/// A labelled CSV: its usable rows and what was left out.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The file.
    pub path: PathBuf,
    /// The usable rows.
    pub samples: Vec<Sample>,
    /// The rows left out, with why.
    pub skipped: Vec<Skipped>,
}

impl Dataset {
    /// Reads a CSV. `camera` supplies intrinsics for files without `fx,fy,cx,cy`
    /// columns (and is ignored for files that have them).
    pub fn from_csv(path: &Path, camera: Option<&Camera>) -> Result<Dataset> {
        let file = std::fs::File::open(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Error::NotFound {
                path: path.to_path_buf(),
            },
            _ => Error::io(path, e),
        })?;
        Self::from_reader(path, file, camera)
    }

    /// Reads CSV text from `reader`; `path` names it in errors.
    pub fn from_reader(path: &Path, reader: impl std::io::Read, camera: Option<&Camera>) -> Result<Dataset> {
        let bad = |line: usize, column: &str, reason: String| Error::Dataset {
            path: path.to_path_buf(),
            line,
            column: column.to_string(),
            reason,
        };
        let mut csv = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(reader);
        let headers = csv
            .headers()
            .map_err(|e| bad(1, "", format!("cannot read the header: {e}")))?
            .clone();
        let col = |name: &str| headers.iter().position(|h| h == name);
        let required = |name: &str| col(name).ok_or_else(|| bad(1, name, format!("missing column '{name}'")));

        let class_col = required("class")?;
        let box_cols = [required("x1")?, required("y1")?, required("x2")?, required("y2")?];
        let (distance_col, distance_name) = match (col("z_m"), col("distance_m")) {
            (Some(c), _) => (c, "z_m"),
            (None, Some(c)) => (c, "distance_m"),
            (None, None) => {
                return Err(bad(
                    1,
                    "distance_m",
                    "missing column 'distance_m' (or KITTI's 'z_m')".into(),
                ))
            }
        };
        let intrinsics = ["fx", "fy", "cx", "cy", "image_width", "image_height"].map(col);
        let has_intrinsics = intrinsics[..4].iter().all(Option::is_some);
        if !has_intrinsics && camera.is_none() {
            return Err(bad(
                1,
                "fx",
                "no intrinsics columns (fx, fy, cx, cy); give a camera file for the whole file".into(),
            ));
        }
        let (frame_col, trunc_col, occ_col) = (col("frame"), col("truncated"), col("occluded"));
        let x_col = col("x_m");
        let size_cols = col("height_m").zip(col("width_m")).zip(col("length_m"));

        let mut samples = Vec::new();
        let mut skipped = Vec::new();
        for (i, record) in csv.records().enumerate() {
            let line = i + 2;
            let record = record.map_err(|e| bad(line, "", format!("unreadable row: {e}")))?;
            let cell = |c: usize| record.get(c).unwrap_or("");
            let number = |c: usize| -> Result<f64> {
                let name = headers.get(c).unwrap_or("?");
                cell(c)
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(line, name, format!("'{}' is not a number", cell(c))))
            };
            let dataset_class = cell(class_col).to_string();
            let Some(class) = detector_class(&dataset_class) else {
                skipped.push(Skipped {
                    line,
                    column: "class".into(),
                    reason: format!("unknown class '{dataset_class}'"),
                });
                continue;
            };
            let [x1, y1, x2, y2] = [0, 1, 2, 3].map(|k| number(box_cols[k]));
            let bbox = BBox::new(x1? as f32, y1? as f32, x2? as f32, y2? as f32);
            let distance_m = number(distance_col)?;
            if bbox.width_px() <= 0.0 || bbox.height_px() <= 0.0 {
                let column = if bbox.width_px() <= 0.0 { "x2" } else { "y2" };
                skipped.push(Skipped {
                    line,
                    column: column.into(),
                    reason: "box has zero or negative size".into(),
                });
                continue;
            }
            if distance_m <= 0.0 {
                skipped.push(Skipped {
                    line,
                    column: distance_name.into(),
                    reason: format!("distance {distance_m} m is not positive"),
                });
                continue;
            }
            let camera = if has_intrinsics {
                let v = |k: usize| intrinsics[k].map(number).transpose();
                let (fx, fy, cx, cy) = (
                    v(0)?.unwrap_or(0.0),
                    v(1)?.unwrap_or(0.0),
                    v(2)?.unwrap_or(0.0),
                    v(3)?.unwrap_or(0.0),
                );
                let width = v(4)?.unwrap_or(2.0 * cx).round() as u32;
                let height = v(5)?.unwrap_or(2.0 * cy).round() as u32;
                if fx <= 0.0 || fy <= 0.0 {
                    return Err(bad(line, "fx", format!("focal length {fx} x {fy} is not positive")));
                }
                Camera {
                    fx,
                    fy,
                    cx,
                    cy,
                    width,
                    height,
                    mount_height_m: camera.and_then(|c| c.mount_height_m).or(Some(KITTI_MOUNT_HEIGHT_M)),
                    pitch_deg: camera.and_then(|c| c.pitch_deg).or(Some(0.0)),
                    mount_height_sd_m: camera.and_then(|c| c.mount_height_sd_m),
                    pitch_sd_deg: camera.and_then(|c| c.pitch_sd_deg),
                }
            } else {
                camera.cloned().ok_or_else(|| bad(line, "fx", "no camera".into()))?
            };
            samples.push(Sample {
                line,
                frame: frame_col.map(|c| cell(c).to_string()),
                dataset_class,
                class,
                bbox,
                distance_m,
                x_m: x_col.map(number).transpose()?,
                truncated: trunc_col.map(number).transpose()?,
                occluded: occ_col.map(number).transpose()?.map(|o| o as u8),
                size_cm: match size_cols {
                    Some(((h, w), l)) => size_cm(number(h)?, number(w)?, number(l)?),
                    None => None,
                },
                camera,
            });
        }
        Ok(Dataset {
            path: path.to_path_buf(),
            samples,
            skipped,
        })
    }

    /// A one-line account of skipped rows, naming the first few.
    pub fn skipped_summary(&self) -> Option<String> {
        if self.skipped.is_empty() {
            return None;
        }
        let first: Vec<String> = self
            .skipped
            .iter()
            .take(5)
            .map(|s| format!("line {} column {}: {}", s.line, s.column, s.reason))
            .collect();
        let more = if self.skipped.len() > 5 { ", ..." } else { "" };
        Some(format!(
            "{}: skipped {} row(s): {}{more}",
            self.path.display(),
            self.skipped.len(),
            first.join("; ")
        ))
    }
}

/// KITTI's camera is about 1.65 m above the road.
pub const KITTI_MOUNT_HEIGHT_M: f64 = 1.65;

/// Deterministic cross-validation fold of a frame. KITTI object frames with nearby
/// ids often come from the same drive, so frames are grouped in blocks of 100 ids
/// and whole blocks are assigned to folds, keeping near-duplicate scenes together.
pub fn fold_of(frame: &str, folds: u32) -> u32 {
    let block = frame
        .parse::<u64>()
        .map(|id| (id / 100).to_string())
        .unwrap_or_else(|_| frame.to_string());
    // FNV-1a: stable across platforms and releases, unlike std's hasher.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in block.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    (h % folds.max(1) as u64) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        #[test]
        fn fuzz_label_csvs_never_panic_and_errors_name_the_file(text in crate::fuzz::text_like(&[
            "frame,class,truncated,occluded,alpha,x1,y1,x2,y2,height_m,width_m,length_m,x_m,y_m,z_m,rot_y,fx,fy,cx,cy,image_width,image_height\n000010,Car,0.00,0,-1.56,614.24,181.78,727.31,284.77,1.57,1.73,4.15,1.00,1.75,13.22,-1.62,721.5377,721.5377,609.5593,172.854,1242,375\n",
            "class,x1,y1,x2,y2,distance_m\ncar,10,10,50,40,12.5\nperson,100,50,120,110,20\n",
        ])) {
            let camera = Camera::from_hfov(1280, 720, 60.0).ok();
            match Dataset::from_reader(Path::new("fuzz-labels.csv"), text.as_bytes(), camera.as_ref()) {
                Ok(d) => proptest::prop_assert!(d.samples.iter().all(|s| s.distance_m.is_finite())),
                Err(e) => proptest::prop_assert!(e.to_string().contains("fuzz-labels.csv"), "{}", e),
            }
        }
    }

    const KITTI_HEAD: &str = "frame,class,truncated,occluded,alpha,x1,y1,x2,y2,height_m,width_m,length_m,x_m,y_m,z_m,rot_y,fx,fy,cx,cy,image_width,image_height\n";

    fn read(text: &str, camera: Option<&Camera>) -> Result<Dataset> {
        Dataset::from_reader(Path::new("t.csv"), text.as_bytes(), camera)
    }

    #[test]
    fn reads_kitti_rows_with_their_intrinsics() {
        let text = format!("{KITTI_HEAD}000003,Car,0.00,0,1.55,614.24,181.78,727.31,284.77,1.57,1.73,4.15,1.00,1.75,13.22,1.62,721.5377,721.5377,609.5593,172.854,1242,375\n000009,Tram,0.00,0,1.55,614.24,181.78,727.31,284.77,1.57,1.73,4.15,1.00,1.75,13.22,1.62,707.0493,707.0493,604.0814,180.5066,1238,374\n");
        let d = read(&text, None).unwrap();
        assert_eq!(d.samples.len(), 2);
        assert_eq!(d.samples[0].class, Some("car"));
        assert_eq!(d.samples[0].distance_m, 13.22);
        assert_eq!(d.samples[1].class, None);
        assert_eq!(d.samples[1].camera.fx, 707.0493);
        assert_eq!(d.samples[1].camera.width, 1238);
        assert!(d.samples[0].is_clean());
    }

    #[test]
    fn minimal_rows_take_the_given_camera() {
        let cam = Camera::from_hfov(1280, 720, 60.0).unwrap();
        let d = read("class,x1,y1,x2,y2,distance_m\ncar,10,10,50,40,12.5\n", Some(&cam)).unwrap();
        assert_eq!(d.samples[0].camera, cam);
        let err = read("class,x1,y1,x2,y2,distance_m\ncar,10,10,50,40,12.5\n", None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("camera file"), "{err}");
    }

    #[test]
    fn malformed_files_name_file_line_and_column() {
        let cam = Camera::from_hfov(1280, 720, 60.0).unwrap();
        let err = read("class,x1,y1,x2,distance_m\ncar,1,2,3,4\n", Some(&cam))
            .unwrap_err()
            .to_string();
        assert!(err.contains("t.csv") && err.contains("y2"), "{err}");
        let err = read(
            "class,x1,y1,x2,y2,distance_m\ncar,1,2,3,4,5\ncar,1,2,abc,4,5\n",
            Some(&cam),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("line 3") && err.contains("column x2") && err.contains("'abc'"),
            "{err}"
        );
    }

    #[test]
    fn unusable_rows_are_skipped_and_counted() {
        let cam = Camera::from_hfov(1280, 720, 60.0).unwrap();
        let text = "class,x1,y1,x2,y2,distance_m\ncar,1,2,3,4,5\ncar,10,2,3,4,5\ncar,1,2,3,4,-1\nunicorn,1,2,3,4,5\n";
        let d = read(text, Some(&cam)).unwrap();
        assert_eq!(d.samples.len(), 1);
        let lines: Vec<(usize, &str)> = d.skipped.iter().map(|s| (s.line, s.column.as_str())).collect();
        assert_eq!(lines, [(3, "x2"), (4, "distance_m"), (5, "class")]);
        let summary = d.skipped_summary().unwrap();
        assert!(
            summary.contains("skipped 3 row(s)") && summary.contains("unicorn"),
            "{summary}"
        );
    }

    #[test]
    fn folds_are_stable_and_group_blocks() {
        assert_eq!(fold_of("000012", 5), fold_of("000099", 5));
        let spread: std::collections::HashSet<u32> = (0..50).map(|b| fold_of(&format!("{:06}", b * 100), 5)).collect();
        assert_eq!(spread.len(), 5);
    }
}
