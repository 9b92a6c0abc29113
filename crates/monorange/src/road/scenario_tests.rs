//! The lane finder on synthetic roads with known truth: straight, on bends of 300 m
//! and 150 m, through a lane change, with noise, shadows and a car over a line.

use super::lanes::LaneStage;
use super::synthetic::{Car, Road};
use crate::frame::{BoundarySide, Detection, Frame, LineKind, MeasuredObject, RoadReading, SourceKind};

/// Frames at 25 per second and 25 m/s: the dashes move a metre a frame.
const FPS: f64 = 25.0;
const SPEED_MPS: f64 = 25.0;

fn frame(road: &Road, index: u64) -> Frame {
    Frame {
        image: road.render().into(),
        source: "synthetic".into(),
        index,
        ts_ms: index as f64 * 1000.0 / FPS,
        kind: SourceKind::Video { fps: FPS },
    }
}

fn objects(road: &Road) -> Vec<MeasuredObject> {
    road.car_boxes()
        .into_iter()
        .map(|(bbox, _, z)| MeasuredObject {
            detection: Detection::car(bbox),
            distance: Some(crate::frame::Distance {
                meters: z,
                sigma_m: Some(0.05 * z),
                method: crate::frame::DistanceMethod::Learned,
            }),
            track: None,
            bearing: Some(super::bearing(&road.camera, &Detection::car(bbox))),
            place: Default::default(),
        })
        .collect()
}

/// The truth's ego boundaries: the lines nearest the camera on either side.
fn truth_ego(road: &Road) -> (f64, f64) {
    let at0: Vec<f64> = road.lines.iter().map(|l| l.offset_m).collect();
    let left = at0
        .iter()
        .copied()
        .filter(|o| road.x_at(*o, 0.0) < 0.0)
        .fold(f64::MIN, f64::max);
    let right = at0
        .iter()
        .copied()
        .filter(|o| road.x_at(*o, 0.0) >= 0.0)
        .fold(f64::MAX, f64::min);
    (left, right)
}

/// The worst error of our lane's two boundaries between 10 and 30 m, metres, or
/// `None` when either is missing.
fn ego_error_m(road: &Road, reading: &RoadReading) -> Option<f64> {
    let (l, r) = truth_ego(road);
    let found_l = reading.boundary(BoundarySide::EgoLeft)?;
    let found_r = reading.boundary(BoundarySide::EgoRight)?;
    let worst = (10..=30)
        .map(|z| z as f64)
        .map(|z| {
            (found_l.x_at(z) - road.x_at(l, z))
                .abs()
                .max((found_r.x_at(z) - road.x_at(r, z)).abs())
        })
        .fold(0.0, f64::max);
    Some(worst)
}

struct Drive {
    found: usize,
    frames: usize,
    worst_m: f64,
    last: Option<RoadReading>,
}

/// Drives `frames` frames along `road`, `step` changing it each frame.
fn drive(mut road: Road, frames: usize, step: &dyn Fn(&mut Road, usize)) -> Drive {
    let mut stage = LaneStage::default();
    let mut d = Drive {
        found: 0,
        frames,
        worst_m: 0.0,
        last: None,
    };
    for k in 0..frames {
        step(&mut road, k);
        road.travelled_m = k as f64 * SPEED_MPS / FPS;
        road.seed = k as u64 + 7;
        let reading = stage.find(&frame(&road, k as u64), &road.camera, &objects(&road));
        if let Some(e) = ego_error_m(&road, &reading) {
            d.found += 1;
            d.worst_m = d.worst_m.max(e);
        }
        d.last = Some(reading);
    }
    d
}

fn assert_held(name: &str, d: &Drive) {
    let share = d.found as f64 / d.frames as f64;
    eprintln!(
        "{name}: our lane in {}/{} frames, worst boundary error {:.3} m at 10-30 m",
        d.found, d.frames, d.worst_m
    );
    assert!(
        share >= 0.95,
        "{name}: our lane found in {}/{} frames",
        d.found,
        d.frames
    );
    assert!(
        d.worst_m <= 0.15,
        "{name}: worst boundary error {:.3} m at 10-30 m",
        d.worst_m
    );
}

#[test]
fn a_straight_road_gives_our_lane_its_width_and_its_lines_their_paint() {
    let d = drive(Road::straight(), 12, &|_, _| {});
    assert_held("straight", &d);
    let last = d.last.unwrap();
    assert!(
        (last.lane_width_m.unwrap() - 3.6).abs() < 0.1,
        "{:?}",
        last.lane_width_m
    );
    assert!(last.ego_offset_m.unwrap().abs() < 0.1);
    assert_eq!(last.boundary(BoundarySide::EgoLeft).unwrap().kind, LineKind::Dashed);
    assert_eq!(last.boundary(BoundarySide::EgoRight).unwrap().kind, LineKind::Solid);
    assert!(last.boundary(BoundarySide::NextLeft).is_some() && last.boundary(BoundarySide::NextRight).is_some());
}

#[test]
fn bends_of_300_and_150_metres_either_way_are_followed() {
    for radius_m in [300.0, -300.0, 150.0, -150.0] {
        let mut road = Road::straight();
        road.radius_m = Some(radius_m);
        road.ego_offset_m = 0.3;
        assert_held(&format!("bend {radius_m}"), &drive(road, 10, &|_, _| {}));
    }
}

#[test]
fn shadows_noise_yellow_paint_and_a_car_over_a_line_do_not_lose_it() {
    let mut road = Road::straight();
    road.radius_m = Some(300.0);
    road.noise = 25;
    road.lines[1].yellow = true;
    road.shadows = vec![(12.0, 15.0), (22.0, 26.0)];
    // A car straddling our right-hand line 18 m ahead.
    road.cars = vec![Car {
        offset_m: 1.8,
        z_m: 18.0,
    }];
    let d = drive(road, 10, &|_, _| {});
    assert_held("shadows and a car", &d);
    let last = d.last.unwrap();
    assert_eq!(
        last.boundary(BoundarySide::EgoRight).unwrap().kind,
        LineKind::Solid,
        "the car hides, it does not break"
    );
}

#[test]
fn through_a_lane_change_our_lane_becomes_the_next_one() {
    let mut road = Road::straight();
    // Moving right at 2.25 m/s: 5 degrees across the lanes, a lane in 1.6 s.
    road.heading_rad = (2.25f64 / SPEED_MPS).atan();
    let d = drive(road, 45, &|r, k| r.ego_offset_m = k as f64 * 2.25 / FPS);
    assert_held("lane change", &d);
    let last = d.last.unwrap();
    // 3.96 m to the right: past the old lane's right line, now 0.36 m right of the
    // new lane's centre.
    assert!(
        (last.ego_offset_m.unwrap() - 0.36).abs() < 0.15,
        "{:?}",
        last.ego_offset_m
    );
}

#[test]
fn on_a_bend_the_lead_is_the_car_in_our_lane_where_the_corridor_picks_the_one_beside_it() {
    let mut road = Road::straight();
    road.radius_m = Some(150.0);
    // Ours 35 m ahead, 4 m right of the axis on the bend; the left lane's car at 25 m
    // sits 1.5 m left of the axis: inside a straight 3.5 m corridor.
    road.cars = vec![
        Car {
            offset_m: 0.0,
            z_m: 35.0,
        },
        Car {
            offset_m: -3.6,
            z_m: 25.0,
        },
    ];
    let mut stage = LaneStage::default();
    for k in 0..8 {
        road.travelled_m = k as f64;
        road.seed = k;
        let mut objects = objects(&road);
        let reading = stage.find(&frame(&road, k), &road.camera, &objects);
        assert_eq!(reading.path, crate::frame::PathSource::Lanes, "frame {k}");
        super::assign(Some(&reading), 3.5, &mut objects);
        let lanes: Vec<Option<i32>> = objects.iter().map(|o| o.place.lane).collect();
        assert_eq!(lanes, [Some(0), Some(-1)], "frame {k}");
        assert!(objects[0].place.lead && !objects[1].place.lead, "frame {k}");
        // The corridor gets it wrong: the car beside us would be the lead.
        super::assign(None, 3.5, &mut objects);
        assert!(
            !objects[0].place.lead && objects[1].place.lead,
            "frame {k}: the corridor"
        );
    }
}

#[test]
fn a_drift_towards_the_right_line_is_a_lane_departure_when_the_side_reaches_it() {
    use crate::frame::DepartureSide;
    use crate::track::departure::DepartureWatch;
    // Drifting right at 0.5 m/s from the lane's centre at 90 km/h: the car's side
    // (0.9 m from the camera) comes within 0.2 m of the line (1.8 m) at 0.7 m, 1.4 s in.
    let mut road = Road::straight();
    road.heading_rad = (0.5f64 / SPEED_MPS).atan();
    let mut stage = LaneStage::default();
    let mut watch = DepartureWatch::default();
    let mut called = None;
    for k in 0..50 {
        road.ego_offset_m = k as f64 * 0.5 / FPS;
        road.travelled_m = k as f64 * SPEED_MPS / FPS;
        road.seed = k as u64 + 7;
        let reading = stage.find(&frame(&road, k as u64), &road.camera, &objects(&road));
        if let Some(side) = watch.update(k as f64 / FPS, Some(&reading), Some(SPEED_MPS)) {
            called.get_or_insert((road.ego_offset_m, side));
        }
    }
    let (offset, side) = called.expect("a departure");
    assert_eq!(side, DepartureSide::Right);
    assert!(
        (0.55..0.85).contains(&offset),
        "called at {offset:.2} m right of the centre"
    );
}

#[test]
fn our_speed_from_the_dashes_is_within_ten_percent_on_synthetic_roads() {
    // 54, 90 and 126 km/h, straight and on a 300 m bend, with noise: two seconds each.
    for (speed_mps, radius_m) in [(15.0, None), (25.0, None), (35.0, None), (25.0, Some(300.0))] {
        let mut road = Road::straight();
        road.radius_m = radius_m;
        let mut stage = LaneStage::default();
        let mut last = None;
        for k in 0..50 {
            road.travelled_m = k as f64 * speed_mps / FPS;
            road.seed = k as u64 + 7;
            let reading = stage.find(&frame(&road, k as u64), &road.camera, &objects(&road));
            last = reading.ego_speed.or(last);
        }
        let got = last.expect("a speed from the dashes");
        eprintln!(
            "{speed_mps} m/s on {radius_m:?}: {:.2} ± {:.2} m/s",
            got.mps, got.sigma_mps
        );
        assert!((got.mps / speed_mps - 1.0).abs() < 0.1, "{speed_mps} m/s: {got:?}");
        assert!(got.sigma_mps < 0.1 * speed_mps, "{got:?}");
    }
}

/// The share of a line's stretch of the grid (4 to 50 m) that the road's cars hide.
fn hidden_share(road: &Road, offset_m: f64) -> f64 {
    let boxes = road.car_boxes();
    let zs: Vec<f64> = (0..=184).map(|k| 4.0 + k as f64 * 0.25).collect();
    let hidden = zs
        .iter()
        .filter(|&&z| {
            let x = road.x_at(offset_m, z);
            road.camera.road_pixel(x, z).is_some_and(|[u, v]| {
                boxes
                    .iter()
                    .any(|(b, _, _)| super::marking::inside(b, u as f32, v as f32))
            })
        })
        .count();
    hidden as f64 / zs.len() as f64
}

#[test]
fn between_cars_hiding_half_of_each_line_our_lane_holds_and_a_line_hidden_whole_is_never_paint() {
    // Dense traffic on both our lines: cars moving with us at 9 and 28 m on the left,
    // parked cars 20 m apart sliding past on the right.
    let mut road = Road::straight();
    road.noise = 15;
    let traffic = |r: &mut Road, k: usize| {
        let parked = (k as f64 * SPEED_MPS / FPS) % 20.0;
        r.cars = vec![
            Car {
                offset_m: -1.8,
                z_m: 9.0,
            },
            Car {
                offset_m: -1.8,
                z_m: 28.0,
            },
            Car {
                offset_m: 1.8,
                z_m: 8.0 + 20.0 - parked,
            },
            Car {
                offset_m: 1.8,
                z_m: 28.0 + 20.0 - parked,
            },
        ];
    };
    let mut share = [0.0, 0.0];
    for k in 0..50 {
        traffic(&mut road, k);
        share[0] += hidden_share(&road, -1.8) / 50.0;
        share[1] += hidden_share(&road, 1.8) / 50.0;
    }
    eprintln!("hidden: left {:.2}, right {:.2}", share[0], share[1]);
    assert!(share.iter().all(|s| *s >= 0.45), "the cars hide {share:?} of the lines");
    let d = drive(road.clone(), 50, &traffic);
    let found_share = d.found as f64 / d.frames as f64;
    eprintln!(
        "between cars: our lane in {}/{} frames, worst boundary error {:.3} m at 10-30 m",
        d.found, d.frames, d.worst_m
    );
    assert!(found_share >= 0.9, "our lane in {}/{} frames", d.found, d.frames);
    assert!(d.worst_m <= 0.15, "worst boundary error {:.3} m", d.worst_m);

    // Then a queue over our right line, nose to tail from 6 m on: it is hidden whole,
    // and is never reported as paint seen; once the filter lets it go, it is inferred.
    let mut stage = LaneStage::default();
    let mut road = Road::straight();
    let queue = [6.0, 10.0, 16.0, 26.0, 42.0].map(|z_m| Car { offset_m: 1.8, z_m });
    let mut last = None;
    for k in 0..40u64 {
        road.travelled_m = k as f64;
        road.seed = k + 11;
        road.cars = if k >= 10 { queue.to_vec() } else { Vec::new() };
        let reading = stage.find(&frame(&road, k), &road.camera, &objects(&road));
        let right = reading.boundary(BoundarySide::EgoRight);
        if k >= 11 {
            assert!(
                hidden_share(&road, 1.8) > 0.95,
                "frame {k}: the queue leaves the line in view"
            );
            let right = right.unwrap_or_else(|| panic!("frame {k}: no right boundary"));
            assert!(
                right.predicted || right.inferred,
                "frame {k}: a hidden line reported as seen"
            );
            assert!((right.x_at(20.0) - 1.8).abs() < 0.15, "frame {k}: {:?}", right.coeffs);
        }
        last = Some(reading);
    }
    let last = last.unwrap();
    let right = last.boundary(BoundarySide::EgoRight).unwrap();
    assert!(right.inferred && !right.predicted, "{right:?}");
    assert!(!last.boundary(BoundarySide::EgoLeft).unwrap().inferred);
    assert!(right.confidence < last.boundary(BoundarySide::EgoLeft).unwrap().confidence);
}
