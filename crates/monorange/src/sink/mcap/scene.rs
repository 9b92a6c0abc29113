//! The Foxglove messages of one frame: what the camera saw, what was found in it, and
//! where it stands on the road. Pure functions of the frame, its result and its
//! camera, so that what a recording holds can be checked without writing one.

use foxglove::messages::{
    points_annotation, scene_entity_deletion, CameraCalibration, Color, CubePrimitive, FrameTransform,
    ImageAnnotations, LinePrimitive, Point2, Point3, PointsAnnotation, Pose, Quaternion, SceneEntity,
    SceneEntityDeletion, SceneUpdate, TextAnnotation, Timestamp, Vector3,
};

use crate::camera::Camera;
use crate::distance::ClassSizes;
use crate::footprint::Footprint;
use crate::frame::{FrameResult, MeasuredObject, RoadReading};
use crate::sink::label_text;

/// The road under the camera: x forward, y left, z up (the ROS convention the 3D
/// panels use), at road level below the camera.
pub const ROAD_FRAME: &str = "road";
/// The camera's optical frame: x right, y down, z forward.
pub const CAMERA_FRAME: &str = "camera";

/// Camera height placed in the scene when the camera file states none and none was
/// found: KITTI's rig, the default of the learned estimator too.
const UNSTATED_MOUNT_M: f64 = crate::distance::learned::DEFAULT_MOUNT_HEIGHT_M;

/// A timestamp of nanoseconds on the recording's time line.
pub fn timestamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn color(rgb: [u8; 3], a: f64) -> Color {
    Color {
        r: f64::from(rgb[0]) / 255.0,
        g: f64::from(rgb[1]) / 255.0,
        b: f64::from(rgb[2]) / 255.0,
        a,
    }
}

/// A class's colour as the drawn video has it.
fn class_rgb(class_name: &str) -> [u8; 3] {
    crate::sink::annotate::class_color(class_name).0
}

/// The pinhole model as `foxglove.CameraCalibration` (no distortion: frames are
/// measured as they come).
pub fn calibration(camera: &Camera, ts: Timestamp) -> CameraCalibration {
    let (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy);
    CameraCalibration {
        timestamp: Some(ts),
        frame_id: CAMERA_FRAME.into(),
        width: camera.width,
        height: camera.height,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
}

/// The camera's height and downward pitch for the scene: what the frame was
/// measured with (given, or found from the road), else what the camera file
/// states, else KITTI's level rig.
pub fn mount_of(camera: &Camera, result: &FrameResult) -> (f64, f64) {
    match (&result.camera_estimate, &result.camera_mount) {
        (Some(e), _) => (e.height_m, e.pitch_deg),
        (None, Some(m)) => (m.height_m, m.pitch_deg),
        (None, None) => (
            camera.mount_height_m.unwrap_or(UNSTATED_MOUNT_M),
            camera.pitch_deg.unwrap_or(0.0),
        ),
    }
}

/// Road to camera: the camera `height_m` above the road, its axis `pitch_deg` below
/// the horizon.
pub fn camera_transform(height_m: f64, pitch_deg: f64, ts: Timestamp) -> FrameTransform {
    let (s, c) = pitch_deg.to_radians().sin_cos();
    // The optical axes in road coordinates: right = -y, forward pitched down,
    // down = forward x right.
    let x = [0.0, -1.0, 0.0];
    let z = [c, 0.0, -s];
    let y = [-s, 0.0, -c];
    FrameTransform {
        timestamp: Some(ts),
        parent_frame_id: ROAD_FRAME.into(),
        child_frame_id: CAMERA_FRAME.into(),
        translation: Some(Vector3 {
            x: 0.0,
            y: 0.0,
            z: height_m,
        }),
        rotation: Some(quaternion_of_columns(x, y, z)),
    }
}

/// The rotation whose matrix has these columns (Shepperd's method, stable for any
/// rotation).
fn quaternion_of_columns(x: [f64; 3], y: [f64; 3], z: [f64; 3]) -> Quaternion {
    let m = |r: usize, c: usize| [x, y, z][c][r];
    let trace = m(0, 0) + m(1, 1) + m(2, 2);
    let (w, qx, qy, qz) = if trace > 0.0 {
        let s = (trace + 1.0).sqrt() * 2.0;
        (
            0.25 * s,
            (m(2, 1) - m(1, 2)) / s,
            (m(0, 2) - m(2, 0)) / s,
            (m(1, 0) - m(0, 1)) / s,
        )
    } else if m(0, 0) > m(1, 1) && m(0, 0) > m(2, 2) {
        let s = (1.0 + m(0, 0) - m(1, 1) - m(2, 2)).sqrt() * 2.0;
        (
            (m(2, 1) - m(1, 2)) / s,
            0.25 * s,
            (m(0, 1) + m(1, 0)) / s,
            (m(0, 2) + m(2, 0)) / s,
        )
    } else if m(1, 1) > m(2, 2) {
        let s = (1.0 + m(1, 1) - m(0, 0) - m(2, 2)).sqrt() * 2.0;
        (
            (m(0, 2) - m(2, 0)) / s,
            (m(0, 1) + m(1, 0)) / s,
            0.25 * s,
            (m(1, 2) + m(2, 1)) / s,
        )
    } else {
        let s = (1.0 + m(2, 2) - m(0, 0) - m(1, 1)).sqrt() * 2.0;
        (
            (m(1, 0) - m(0, 1)) / s,
            (m(0, 2) + m(2, 0)) / s,
            (m(1, 2) + m(2, 1)) / s,
            0.25 * s,
        )
    };
    Quaternion { x: qx, y: qy, z: qz, w }
}

/// Box outlines and labels (class, track, distance, TTC: the drawn video's text)
/// over the image, and the lane lines found.
pub fn annotations(result: &FrameResult, ts: Timestamp) -> ImageAnnotations {
    let mut a = ImageAnnotations::default();
    for o in &result.objects {
        let b = o.detection.bbox;
        let rgb = class_rgb(&o.detection.class_name);
        let corners = [(b.x1, b.y1), (b.x2, b.y1), (b.x2, b.y2), (b.x1, b.y2)];
        a.points.push(PointsAnnotation {
            timestamp: Some(ts),
            r#type: points_annotation::Type::LineLoop as i32,
            points: corners
                .iter()
                .map(|&(x, y)| Point2 {
                    x: f64::from(x),
                    y: f64::from(y),
                })
                .collect(),
            outline_color: Some(color(rgb, 1.0)),
            thickness: if o.place.lead { 4.0 } else { 2.0 },
            ..Default::default()
        });
        a.texts.push(TextAnnotation {
            timestamp: Some(ts),
            position: Some(Point2 {
                x: f64::from(b.x1),
                y: f64::from(b.y1 - 4.0).max(12.0),
            }),
            text: label_text(o),
            font_size: 14.0,
            text_color: Some(color([255, 255, 255], 1.0)),
            background_color: Some(color(rgb, 0.7)),
            ..Default::default()
        });
    }
    if let Some(road) = &result.road {
        for line in &road.boundaries {
            a.points.push(PointsAnnotation {
                timestamp: Some(ts),
                r#type: points_annotation::Type::LineStrip as i32,
                points: line
                    .polyline_px
                    .iter()
                    .map(|p| Point2 {
                        x: f64::from(p[0]),
                        y: f64::from(p[1]),
                    })
                    .collect(),
                outline_color: Some(color([255, 220, 0], if line.predicted { 0.5 } else { 0.9 })),
                thickness: 3.0,
                ..Default::default()
            });
        }
    }
    a
}

/// The scene entity id of an object: its track, else its place in the frame.
pub fn entity_id(index: usize, o: &MeasuredObject) -> String {
    match &o.track {
        Some(t) => format!("track-{}", t.id.0),
        None => format!("object-{index}"),
    }
}

/// Every measured object as a box of its class's real size standing at its ground
/// position, and the lane lines on the road; the previous frame's entities are
/// deleted first, so the scene holds this frame's alone.
pub fn scene(result: &FrameResult, sizes: &ClassSizes, ts: Timestamp) -> SceneUpdate {
    let mut update = SceneUpdate {
        deletions: vec![SceneEntityDeletion {
            timestamp: Some(ts),
            r#type: scene_entity_deletion::Type::All as i32,
            id: String::new(),
        }],
        entities: Vec::new(),
    };
    for (i, o) in result.objects.iter().enumerate() {
        let Some(position) = o.bearing.zip(o.distance.as_ref()).map(|(b, d)| b.position(d)) else {
            continue;
        };
        let class = &*o.detection.class_name;
        let footprint = Footprint::of(class).unwrap_or(Footprint {
            length_m: 0.6,
            width_m: 0.6,
        });
        let height_m = sizes.get(class).map_or(1.5, |s| s.height_m);
        // `z` is the distance to the object's middle, as the estimators measure it.
        let cube = CubePrimitive {
            pose: Some(Pose {
                position: Some(Vector3 {
                    x: position.z_m,
                    y: -position.x_m,
                    z: height_m / 2.0,
                }),
                orientation: Some(Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                }),
            }),
            size: Some(Vector3 {
                x: footprint.length_m,
                y: footprint.width_m,
                z: height_m,
            }),
            color: Some(color(class_rgb(class), if o.place.lead { 0.9 } else { 0.6 })),
        };
        update.entities.push(SceneEntity {
            timestamp: Some(ts),
            frame_id: ROAD_FRAME.into(),
            id: entity_id(i, o),
            cubes: vec![cube],
            metadata: vec![foxglove::messages::KeyValuePair {
                key: "label".into(),
                value: label_text(o),
            }],
            ..Default::default()
        });
    }
    if let Some(road) = &result.road {
        update.entities.extend(lane_entities(road, ts));
    }
    update
}

/// The lane lines on the road, sampled every metre over the range they were fitted on.
fn lane_entities(road: &RoadReading, ts: Timestamp) -> Vec<SceneEntity> {
    road.boundaries
        .iter()
        .enumerate()
        .map(|(i, line)| {
            let [near, far] = line.z_range_m;
            let steps = ((far - near).max(0.0)).ceil() as usize;
            let points = (0..=steps)
                .map(|k| {
                    let z = (near + k as f64).min(far);
                    Point3 {
                        x: z,
                        y: -line.x_at(z),
                        z: 0.0,
                    }
                })
                .collect();
            SceneEntity {
                timestamp: Some(ts),
                frame_id: ROAD_FRAME.into(),
                id: format!("lane-line-{i}"),
                lines: vec![LinePrimitive {
                    r#type: foxglove::messages::line_primitive::Type::LineStrip as i32,
                    thickness: 0.15,
                    color: Some(color([255, 220, 0], 0.9)),
                    points,
                    ..Default::default()
                }],
                ..Default::default()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: &Quaternion, v: [f64; 3]) -> [f64; 3] {
        // v' = v + 2 w (q × v) + 2 q × (q × v)
        let (x, y, z, w) = (q.x, q.y, q.z, q.w);
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let t = cross([x, y, z], v).map(|c| 2.0 * c);
        let u = cross([x, y, z], t);
        [0, 1, 2].map(|i| v[i] + w * t[i] + u[i])
    }

    #[test]
    fn the_cameras_axes_point_where_the_road_frame_says() {
        let level = camera_transform(1.4, 0.0, timestamp(0)).rotation.unwrap();
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(p, q)| (p - q).abs() < 1e-9);
        // Optical z (forward) is road x, optical x (right) road -y, optical y (down) road -z.
        assert!(close(rotate(&level, [0.0, 0.0, 1.0]), [1.0, 0.0, 0.0]));
        assert!(close(rotate(&level, [1.0, 0.0, 0.0]), [0.0, -1.0, 0.0]));
        assert!(close(rotate(&level, [0.0, 1.0, 0.0]), [0.0, 0.0, -1.0]));
        // Pitched 10 degrees down: forward dips below the horizon.
        let down = camera_transform(1.4, 10.0, timestamp(0)).rotation.unwrap();
        let f = rotate(&down, [0.0, 0.0, 1.0]);
        assert!((f[2] + 10f64.to_radians().sin()).abs() < 1e-9 && f[0] > 0.98, "{f:?}");
        let norm = (down.x.powi(2) + down.y.powi(2) + down.z.powi(2) + down.w.powi(2)).sqrt();
        assert!((norm - 1.0).abs() < 1e-12);
    }

    #[test]
    fn timestamps_split_into_seconds_and_nanoseconds() {
        let t = timestamp(12_345_678_901);
        assert_eq!((t.sec(), t.nsec()), (12, 345_678_901));
        assert_eq!(t.total_nanos(), 12_345_678_901);
    }
}
