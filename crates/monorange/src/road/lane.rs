//! Which lane each object is in, and the lead vehicle: from the lane boundaries at
//! the object's distance where they were found, from a straight corridor around
//! the camera's axis where they were not.

use crate::frame::{BoundarySide, GroundPosition, MeasuredObject, PathSource, RoadReading};

/// A typical lane, metres: what "in our path" means when nothing else is said.
pub const DEFAULT_LANE_WIDTH_M: f64 = 3.5;
/// Lanes are counted this far out either side; beyond, an object is off the road
/// or the count is a guess.
const MAX_LANES_ASIDE: i32 = 3;
/// The boundaries are followed this far past the farthest paint they were fitted
/// to, metres; beyond, an object's lane is not known.
const EXTRAPOLATE_M: f64 = 20.0;

/// The classes a lead can be: what we follow on the road.
fn is_vehicle(class_name: &str) -> bool {
    matches!(
        class_name,
        "car" | "truck" | "bus" | "motorcycle" | "bicycle" | "cyclist" | "motorcyclist"
    )
}

/// The lane of a point of the road: 0 ours, negative to the left, positive to the
/// right; `None` off the road or where it is not known. `road` without lanes, or
/// absent, means the straight corridor `corridor_width_m` wide.
pub fn lane_of(road: Option<&RoadReading>, corridor_width_m: f64, x_m: f64, z_m: f64) -> Option<i32> {
    let lanes = road.filter(|r| r.path == PathSource::Lanes);
    let Some(road) = lanes else {
        let lane = (x_m / corridor_width_m).round() as i32;
        return (lane.abs() <= MAX_LANES_ASIDE).then_some(lane);
    };
    let left = road.boundary(BoundarySide::EgoLeft);
    let right = road.boundary(BoundarySide::EgoRight);
    let reach = road.boundaries.iter().map(|b| b.z_range_m[1]).fold(0.0, f64::max) + EXTRAPOLATE_M;
    if z_m > reach {
        return None;
    }
    let width = road.lane_width_m.unwrap_or(corridor_width_m);
    let l = left
        .map(|b| b.x_at(z_m))
        .or_else(|| right.map(|b| b.x_at(z_m) - width))?;
    let r = right.map(|b| b.x_at(z_m)).unwrap_or(l + width);
    let lane = if x_m < l {
        let outer = road.boundary(BoundarySide::NextLeft).map(|b| b.x_at(z_m));
        match outer {
            Some(o) if x_m >= o => -1,
            Some(o) => -1 - ((o - x_m) / width).ceil() as i32,
            None => -((l - x_m) / width).ceil() as i32,
        }
    } else if x_m > r {
        let outer = road.boundary(BoundarySide::NextRight).map(|b| b.x_at(z_m));
        match outer {
            Some(o) if x_m <= o => 1,
            Some(o) => 1 + ((x_m - o) / width).ceil() as i32,
            None => ((x_m - r) / width).ceil() as i32,
        }
    } else {
        0
    };
    (lane.abs() <= MAX_LANES_ASIDE).then_some(lane)
}

/// Gives each object its lane and marks the lead: the nearest vehicle in our lane.
/// Tracked objects also say so in their track (`in_path`).
pub fn assign(road: Option<&RoadReading>, corridor_width_m: f64, objects: &mut [MeasuredObject]) {
    let mut lead: Option<(usize, f64)> = None;
    for (i, o) in objects.iter_mut().enumerate() {
        let position: Option<GroundPosition> = o.bearing.zip(o.distance.as_ref()).map(|(b, d)| b.position(d));
        o.place.lane = position.and_then(|p| lane_of(road, corridor_width_m, p.x_m, p.z_m));
        o.place.lead = false;
        if let Some(t) = o.track.as_mut() {
            t.in_path = o.place.lane == Some(0);
        }
        if let Some(p) = position.filter(|_| o.place.lane == Some(0) && is_vehicle(&o.detection.class_name)) {
            if lead.is_none_or(|(_, z)| p.z_m < z) {
                lead = Some((i, p.z_m));
            }
        }
    }
    if let Some((i, _)) = lead {
        objects[i].place.lead = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{LaneBoundary, LineKind};

    fn line(side: BoundarySide, c0: f64, c2: f64) -> LaneBoundary {
        LaneBoundary {
            side,
            coeffs: [c0, 0.0, c2],
            z_range_m: [5.0, 40.0],
            polyline_px: Vec::new(),
            kind: LineKind::Solid,
            confidence: 1.0,
            predicted: false,
            inferred: false,
        }
    }

    #[test]
    fn lanes_count_outwards_from_ours_and_follow_the_curve() {
        // A right-hand bend of 150 m radius: x bends by z² / 300.
        let c2 = 1.0 / 300.0;
        let road = RoadReading {
            boundaries: vec![
                line(BoundarySide::EgoLeft, -1.8, c2),
                line(BoundarySide::EgoRight, 1.8, c2),
                line(BoundarySide::NextLeft, -5.4, c2),
            ],
            missing: None,
            lane_width_m: Some(3.6),
            ego_offset_m: Some(0.0),
            path: PathSource::Lanes,
            ego_speed: None,
            scale_ready: true,
        };
        let bend = |z: f64| z * z / 300.0;
        let at = |x: f64, z: f64| lane_of(Some(&road), 3.5, x + bend(z), z);
        assert_eq!(at(0.0, 30.0), Some(0));
        assert_eq!(at(-3.6, 30.0), Some(-1));
        assert_eq!(at(-7.2, 30.0), Some(-2));
        assert_eq!(at(3.6, 30.0), Some(1));
        assert_eq!(at(7.2, 30.0), Some(2));
        assert_eq!(at(30.0, 30.0), None, "off the road");
        assert_eq!(at(0.0, 70.0), None, "past the paint");
        // The corridor, straight: the car 3 m right of the axis at 30 m (in our lane on
        // the bend) is not in it.
        assert_eq!(lane_of(None, 3.5, bend(30.0), 30.0), Some(1));
        assert_eq!(lane_of(None, 3.5, 0.3, 30.0), Some(0));
    }
}
