//! Lane finding, every frame: the road from above, its paint, the boundaries fitted
//! and filtered, and our lane picked out of them.

use super::birdseye::BirdsEye;
use super::boundaries::find_boundaries;
use super::lane_filter::{KeptLine, LaneFilter};
use super::marking::{find_marks, hidden, Marks};
use super::speed::DashSpeed;
use crate::camera::Camera;
use crate::frame::{BoundarySide, Frame, LaneBoundary, MeasuredObject, PathSource, RoadReading, SourceKind};
use crate::geometry::BBox;

/// Lanes narrower or wider than this are two lines that do not bound one lane, metres.
const LANE_WIDTH_RANGE_M: std::ops::Range<f64> = 2.4..5.2;
/// A kept line below this confidence is not reported ...
const MIN_CONFIDENCE: f64 = 0.15;
/// ... nor one seen in one frame only (a photo's, a new one's) below this: a kerb
/// or a seam can pass for paint once, seldom frame after frame.
const MIN_FIRST_CONFIDENCE: f64 = 0.35;
/// The drawn line's points are this far apart on the road, metres.
const POLYLINE_STEP_M: f64 = 2.0;

/// The lane finder of one source: the grid of its camera, the buffers a frame
/// reuses, and the filter that keeps lines from frame to frame.
#[derive(Debug, Default)]
pub struct LaneStage {
    /// The grid and the camera it was built for (or why there is none).
    grid: Option<(Camera, Result<BirdsEye, String>)>,
    cells: Vec<Option<u8>>,
    marks: Marks,
    filter: LaneFilter,
    speed: DashSpeed,
}

impl LaneStage {
    /// Forgets the lines (a new source).
    pub fn reset(&mut self) {
        self.filter.reset();
        self.speed.reset();
    }

    /// The road in `frame` seen by `camera`, with `objects` hiding the paint under
    /// them. Photos are read on their own; a video's frames share the filter.
    pub fn find(&mut self, frame: &Frame, camera: &Camera, objects: &[MeasuredObject]) -> RoadReading {
        if frame.kind == SourceKind::Image {
            self.filter.reset();
        }
        if self.grid.as_ref().is_none_or(|(c, _)| c != camera) {
            self.grid = Some((camera.clone(), BirdsEye::new(camera)));
        }
        let grid = match self.grid.as_ref().map(|(_, g)| g) {
            Some(Ok(g)) => g,
            Some(Err(why)) => return RoadReading::corridor(format!("no lanes: {why}")),
            None => return RoadReading::corridor("no lanes: no grid".into()),
        };
        let occluders: Vec<BBox> = objects.iter().map(|o| o.detection.bbox).collect();
        grid.sample(&frame.image, &mut self.cells);
        find_marks(grid, &self.cells, &occluders, &mut self.marks);
        let hidden = |r: usize, x: f64| hidden(grid, r, x, &occluders);
        let observed = find_boundaries(grid, &self.marks, &self.filter.predicted(), &hidden);
        let lines = self.filter.step(observed);
        // Our speed is read between a video's frames only.
        let ego_speed = match frame.kind {
            SourceKind::Image => None,
            _ => self.speed.observe(frame.ts_ms / 1000.0, grid, &self.cells, lines),
        };
        RoadReading {
            ego_speed,
            ..reading(lines, camera, grid)
        }
    }
}

impl RoadReading {
    /// No lanes, for `why`: the corridor stands in.
    pub fn corridor(why: String) -> RoadReading {
        RoadReading {
            boundaries: Vec::new(),
            missing: Some(why),
            lane_width_m: None,
            ego_offset_m: None,
            path: PathSource::Corridor,
            ego_speed: None,
        }
    }
}

/// Our lane and its neighbours out of the kept lines: the pair either side of the
/// camera, a lane's width apart, with the most confidence between them (a stray
/// line between two real ones does not split our lane); failing a pair, the surest
/// line near the camera on its own.
fn reading(lines: &[KeptLine], camera: &Camera, grid: &BirdsEye) -> RoadReading {
    let usable: Vec<&KeptLine> = lines
        .iter()
        .filter(|l| {
            l.confidence
                >= if l.hits > 1 {
                    MIN_CONFIDENCE
                } else {
                    MIN_FIRST_CONFIDENCE
                }
        })
        .collect();
    let at0 = |i: usize| usable[i].curve.x_at(0.0);
    let conf = |i: usize| usable[i].confidence;
    let sides = |right: bool| {
        (0..usable.len()).filter(move |&i| (at0(i) >= 0.0) == right && at0(i).abs() < LANE_WIDTH_RANGE_M.end)
    };
    let pair = sides(false)
        .flat_map(|l| sides(true).map(move |r| (l, r)))
        .filter(|&(l, r)| LANE_WIDTH_RANGE_M.contains(&(at0(r) - at0(l))))
        .max_by(|a, b| (conf(a.0) + conf(a.1)).total_cmp(&(conf(b.0) + conf(b.1))));
    let (left, right) = match pair {
        Some((l, r)) => (Some(l), Some(r)),
        None => {
            let near = (0..usable.len())
                .filter(|&i| at0(i).abs() < LANE_WIDTH_RANGE_M.start * 1.5)
                .max_by(|&a, &b| conf(a).total_cmp(&conf(b)));
            match near {
                None => return RoadReading::corridor("no lanes: no lane boundary found near the camera".into()),
                Some(i) if at0(i) < 0.0 => (Some(i), None),
                Some(i) => (None, Some(i)),
            }
        }
    };
    // The next boundary out: a lane's width beyond, the surest if several.
    let neighbour = |from: usize, outwards: f64| -> Option<usize> {
        (0..usable.len())
            .filter(|&i| LANE_WIDTH_RANGE_M.contains(&((at0(i) - at0(from)) * outwards)))
            .max_by(|&a, &b| conf(a).total_cmp(&conf(b)))
    };
    let mut boundaries = Vec::new();
    let mut add = |i: Option<usize>, side| {
        if let Some(i) = i {
            boundaries.push(boundary(usable[i], side, camera, grid));
        }
    };
    add(left, BoundarySide::EgoLeft);
    add(right, BoundarySide::EgoRight);
    add(left.and_then(|l| neighbour(l, -1.0)), BoundarySide::NextLeft);
    add(right.and_then(|r| neighbour(r, 1.0)), BoundarySide::NextRight);
    let both = left.zip(right);
    RoadReading {
        boundaries,
        missing: None,
        // Across the lane, not along the axis: the lane's heading tilts the cut.
        lane_width_m: both.map(|(l, r)| (at0(r) - at0(l)) / (1.0 + usable[l].curve.coeffs[1].powi(2)).sqrt()),
        ego_offset_m: both.map(|(l, r)| -(at0(l) + at0(r)) / 2.0),
        path: PathSource::Lanes,
        ego_speed: None,
    }
}

fn boundary(line: &KeptLine, side: BoundarySide, camera: &Camera, grid: &BirdsEye) -> LaneBoundary {
    let far = line.z_range_m[1];
    let steps = ((far - grid.z0_m) / POLYLINE_STEP_M).ceil().max(1.0) as usize;
    let polyline_px = (0..=steps)
        .map(|k| (grid.z0_m + k as f64 * POLYLINE_STEP_M).min(far))
        .filter_map(|z| camera.road_pixel(line.curve.x_at(z), z))
        .map(|[u, v]| [u as f32, v as f32])
        .collect();
    LaneBoundary {
        side,
        coeffs: line.curve.coeffs,
        z_range_m: line.z_range_m,
        polyline_px,
        kind: line.kind(),
        confidence: line.confidence,
        predicted: line.missed > 0,
    }
}
