//! Lane finding, every frame: the road from above, its paint, the boundaries fitted
//! and filtered, and our lane picked out of them.

use super::birdseye::BirdsEye;
use super::boundaries::find_boundaries;
use super::curve::Curve;
use super::lane::DEFAULT_LANE_WIDTH_M;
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
/// Last frame's pair of our lane counts this much more when it is picked again ...
const KEEP_OURS: f64 = 1.3;
/// ... its lines being those within this of where they were at the camera, metres.
const SAME_LINE_M: f64 = 0.3;
/// Frames over which a kept line comes to count in full when our lane is picked.
const STANDING_FRAMES: f64 = 5.0;
/// An inferred boundary's confidence, as a share of the seen one's.
const INFERRED_CONFIDENCE: f64 = 0.5;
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
    /// Our lane's width when both its boundaries were last seen, metres.
    width_m: Option<f64>,
    /// Where our lane's two boundaries were at the camera in the last frame, metres.
    ours: Option<(f64, f64)>,
}

impl LaneStage {
    /// Forgets the lines (a new source).
    pub fn reset(&mut self) {
        self.filter.reset();
        self.speed.reset();
        self.width_m = None;
        self.ours = None;
    }

    /// The road in `frame` seen by `camera`, with `objects` hiding the paint under
    /// them. Photos are read on their own; a video's frames share the filter.
    pub fn find(&mut self, frame: &Frame, camera: &Camera, objects: &[MeasuredObject]) -> RoadReading {
        let photo = frame.kind == SourceKind::Image;
        if photo {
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
        // A video's lane width, as last seen or typical; a photo shows what it shows.
        let width_m = (!photo).then(|| self.width_m.unwrap_or(DEFAULT_LANE_WIDTH_M));
        let mut expected = self.filter.predicted();
        if let Some(w) = width_m {
            expected.extend(beside(&expected, w));
        }
        let observed = find_boundaries(grid, &self.marks, &expected, &hidden);
        let lines = self.filter.step(observed);
        // Our speed is read between a video's frames only.
        let ego_speed = match frame.kind {
            SourceKind::Image => None,
            _ => self.speed.observe(frame.ts_ms / 1000.0, grid, &self.cells, lines),
        };
        let previous = if photo { None } else { self.ours };
        let reading = reading(lines, camera, grid, width_m, previous);
        if let Some(w) = reading.lane_width_m {
            self.width_m = Some(w);
        }
        let at_camera = |side| reading.boundary(side).filter(|b| !b.inferred).map(|b| b.x_at(0.0));
        self.ours = at_camera(BoundarySide::EgoLeft).zip(at_camera(BoundarySide::EgoRight));
        RoadReading { ego_speed, ..reading }
    }
}

/// Where the neighbours of the lines near the camera would be, a lane's width
/// either side: searched for paint as the filter's lines are, so that a boundary
/// seen only in short stretches between vehicles is looked for where it must be.
fn beside(expected: &[Curve], width_m: f64) -> Vec<Curve> {
    let near = |c: &Curve| c.x_at(0.0).abs() < LANE_WIDTH_RANGE_M.end;
    let taken = |x: f64| expected.iter().any(|c| (c.x_at(10.0) - x).abs() < 1.2);
    expected
        .iter()
        .filter(|c| near(c))
        .flat_map(|c| [c.beside(-width_m), c.beside(width_m)])
        .filter(|copy| !taken(copy.x_at(10.0)))
        .map(|mut copy| {
            // Less sure than the line it copies: the width is not exact.
            copy.cov[0][0] += 0.15 * 0.15;
            copy
        })
        .collect()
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
            scale_ready: true,
        }
    }
}

/// Our lane and its neighbours out of the kept lines: the pair either side of the
/// camera, a lane's width apart, with the most confidence between them (a stray
/// line between two real ones does not split our lane); failing a pair, the surest
/// line near the camera on its own.
fn reading(
    lines: &[KeptLine],
    camera: &Camera,
    grid: &BirdsEye,
    infer_width_m: Option<f64>,
    previous: Option<(f64, f64)>,
) -> RoadReading {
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
    // A line kept over many frames counts for more than one just found, and the
    // pair that was our lane a frame ago for more than another: a seam or a shadow
    // that passes for paint does not take our lane over, nor do two lines of
    // near-equal confidence trade places from frame to frame.
    let standing = |i: usize| conf(i) * (1.0 - (-f64::from(usable[i].hits) / STANDING_FRAMES).exp());
    let was_ours = |l: usize, r: usize| {
        previous.is_some_and(|(pl, pr)| (at0(l) - pl).abs() < SAME_LINE_M && (at0(r) - pr).abs() < SAME_LINE_M)
    };
    let score = |(l, r): (usize, usize)| (standing(l) + standing(r)) * if was_ours(l, r) { KEEP_OURS } else { 1.0 };
    let pair = sides(false)
        .flat_map(|l| sides(true).map(move |r| (l, r)))
        .filter(|&(l, r)| LANE_WIDTH_RANGE_M.contains(&(at0(r) - at0(l))))
        .max_by(|&a, &b| score(a).total_cmp(&score(b)));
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
    // One boundary of ours seen: the other a lane's width from it, flagged as such.
    let inferred = match (left, right, infer_width_m) {
        (Some(l), None, Some(w)) => Some((usable[l].beside(w), BoundarySide::EgoRight)),
        (None, Some(r), Some(w)) => Some((usable[r].beside(-w), BoundarySide::EgoLeft)),
        _ => None,
    };
    let ego_offset_m = match (&inferred, both) {
        (_, Some((l, r))) => Some(-(at0(l) + at0(r)) / 2.0),
        (Some((line, _)), None) => {
            let seen = left.or(right).map_or(0.0, at0);
            Some(-(seen + line.curve.x_at(0.0)) / 2.0)
        }
        (None, None) => None,
    };
    if let Some((line, side)) = inferred {
        let confidence = line.confidence * INFERRED_CONFIDENCE;
        let b = boundary(&line, side, camera, grid);
        boundaries.insert(
            usize::from(side == BoundarySide::EgoRight),
            LaneBoundary {
                inferred: true,
                predicted: false,
                confidence,
                ..b
            },
        );
    }
    RoadReading {
        boundaries,
        missing: None,
        // Across the lane, not along the axis: the lane's heading tilts the cut.
        lane_width_m: both.map(|(l, r)| (at0(r) - at0(l)) / (1.0 + usable[l].curve.coeffs[1].powi(2)).sqrt()),
        ego_offset_m,
        path: PathSource::Lanes,
        ego_speed: None,
        scale_ready: true,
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
        inferred: false,
    }
}
