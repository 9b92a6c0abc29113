//! Synthetic approach scenes with known truth: a car's box grows as its distance
//! shrinks at a known speed, with box noise and missed frames, through the real
//! pinhole estimator, tracker, range filter and warning rules.

use std::sync::Arc;

use super::*;
use crate::camera::Camera;
use crate::distance::{DistanceEstimator, PinholeEstimator, SizeCue};
use crate::frame::Detection;
use crate::frame::MeasuredObject;
use crate::frame::{AlertEvent, AlertKind, AlertLevel, EventKind, Headway};
use crate::geometry::BBox;
use crate::stats::Rng;

const FPS: f64 = 25.0;
const CAR_HEIGHT_M: f64 = 1.50;
const CAR_WIDTH_M: f64 = 1.80;

/// One frame as the pipeline runs it: tracks, lanes (the corridor here), warnings.
fn track_frame(stage: &mut TrackingStage, t_s: f64, result: &mut FrameResult) {
    stage.apply(t_s, result);
    crate::road::assign(None, crate::road::DEFAULT_LANE_WIDTH_M, &mut result.objects);
    stage.warn(t_s, result);
}

fn measured(c: &Camera, detection: Detection, distance: Option<crate::frame::Distance>) -> MeasuredObject {
    MeasuredObject {
        bearing: Some(crate::road::bearing(c, &detection)),
        detection,
        distance,
        track: None,
        place: Default::default(),
    }
}

fn camera() -> Camera {
    let mut c = Camera::from_hfov(1280, 720, 65.5).unwrap_or_else(|_| unreachable!());
    c.mount_height_m = Some(1.4);
    c
}

/// The box of a car `distance_m` ahead and `lateral_m` to the side, its edges
/// moved by `noise_px` (one sigma).
fn car_box(c: &Camera, distance_m: f64, lateral_m: f64, noise_px: f64, rng: &mut Rng) -> BBox {
    let h = c.fy * CAR_HEIGHT_M / distance_m;
    let w = c.fx * CAR_WIDTH_M / distance_m;
    let bottom = c.cy + c.fy * 1.4 / distance_m;
    let cx = c.cx + c.fx * lateral_m / distance_m;
    let mut n = || noise_px * rng.normal();
    BBox::new(
        (cx - w / 2.0 + n()) as f32,
        (bottom - h + n()) as f32,
        (cx + w / 2.0 + n()) as f32,
        (bottom + n()) as f32,
    )
}

struct Step {
    t_s: f64,
    truth_m: f64,
    raw_m: Option<f64>,
    object: Option<MeasuredObject>,
    warnings: Vec<Warning>,
    headway: Option<Headway>,
    events: Vec<AlertEvent>,
}

/// Runs a car from `start_m` at `closing_mps` for `seconds`, missing `miss` of the frames.
fn approach(start_m: f64, closing_mps: f64, seconds: f64, noise_px: f64, miss: f64, seed: u64) -> Vec<Step> {
    approach_at(
        EgoSpeed::Unknown,
        f64::INFINITY,
        start_m,
        closing_mps,
        seconds,
        noise_px,
        miss,
        seed,
    )
}

/// The same at our speed `ego`, the car gone after `gone_s`.
#[allow(clippy::too_many_arguments)]
fn approach_at(
    ego: EgoSpeed,
    gone_s: f64,
    start_m: f64,
    closing_mps: f64,
    seconds: f64,
    noise_px: f64,
    miss: f64,
    seed: u64,
) -> Vec<Step> {
    let c = camera();
    let estimator = PinholeEstimator::new(SizeCue::Height, Default::default());
    let mut stage = TrackingStage::new(
        Box::new(ByteTracker::new(TrackerConfig::default())),
        WarningConfig::default(),
        ego,
    );
    let mut rng = Rng::new(seed);
    let mut out = Vec::new();
    for k in 0..(seconds * FPS) as usize {
        let t = k as f64 / FPS;
        let truth = start_m - closing_mps * t;
        let mut result = FrameResult::default();
        if rng.uniform() >= miss && t < gone_s {
            let detection = Detection {
                bbox: car_box(&c, truth, 0.2, noise_px, &mut rng),
                score: 0.9,
                class_id: 2,
                class_name: Arc::from("car"),
            };
            let distance = estimator.estimate(&detection, &c);
            result.objects.push(measured(&c, detection, distance));
        }
        let raw = result
            .objects
            .first()
            .and_then(|o| o.distance.as_ref().map(|d| d.meters));
        track_frame(&mut stage, t, &mut result);
        out.push(Step {
            t_s: t,
            truth_m: truth,
            raw_m: raw,
            object: result.objects.pop(),
            warnings: result.warnings,
            headway: result.headway,
            events: result.alert_events,
        });
    }
    out
}

fn rms(errors: &[f64]) -> f64 {
    (errors.iter().map(|e| e * e).sum::<f64>() / errors.len().max(1) as f64).sqrt()
}

#[test]
fn filtered_distance_beats_the_per_frame_estimate_and_closing_speed_and_ttc_settle_within_15_percent() {
    for seed in 1..=8 {
        approach_settles(seed);
    }
}

fn approach_settles(seed: u64) {
    // 45 m to 13 m at 8 m/s (about 29 km/h), 1.5 px box noise, 15 % of frames missed.
    // From 45 m (a 33 px box) the estimates settle within two and a half seconds.
    let steps = approach(45.0, 8.0, 4.0, 1.5, 0.15, seed);
    let settled: Vec<&Step> = steps.iter().filter(|s| s.t_s >= 2.5 && s.object.is_some()).collect();
    assert!(settled.len() > 25);
    // The size prior (1.53 m against a true 1.50 m) biases both by 2 %; compare spreads.
    let rel = |m: f64, s: &Step| m / s.truth_m - 1.0;
    let raw: Vec<f64> = settled.iter().filter_map(|s| s.raw_m.map(|m| rel(m, s))).collect();
    let filtered: Vec<f64> = settled
        .iter()
        .filter_map(|s| s.object.as_ref()?.distance.as_ref().map(|d| rel(d.meters, s)))
        .collect();
    let centred = |v: &[f64]| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|x| x - mean).collect::<Vec<_>>()
    };
    let (raw_rms, filtered_rms) = (rms(&centred(&raw)), rms(&centred(&filtered)));
    assert!(
        filtered_rms < 0.6 * raw_rms,
        "seed {seed}: filtered {filtered_rms:.4} vs per-frame {raw_rms:.4}"
    );

    let ids: std::collections::BTreeSet<u64> = steps
        .iter()
        .filter_map(|s| s.object.as_ref()?.track.as_ref().map(|t| t.id.0))
        .collect();
    assert_eq!(ids.len(), 1, "one car, one id through the missed frames: {ids:?}");

    for s in &settled {
        let track = s.object.as_ref().and_then(|o| o.track.as_ref()).expect("tracked");
        let speed = track.closing_speed_mps.expect("closing speed");
        assert!(
            (speed / 8.0 - 1.0).abs() < 0.15,
            "seed {seed}, t {:.2}: closing {speed:.2} m/s",
            s.t_s
        );
        let ttc = track.ttc_s.expect("closing, so a TTC");
        let true_ttc = s.truth_m / 8.0;
        assert!(
            (ttc / true_ttc - 1.0).abs() < 0.15,
            "seed {seed}, t {:.2}: TTC {ttc:.2} s vs {true_ttc:.2} s",
            s.t_s
        );
        assert!(track.in_path);
    }
}

#[test]
fn forward_collision_warning_fires_within_half_a_second_of_the_threshold() {
    for seed in 1..=8 {
        fcw_in_time(seed);
    }
}

fn fcw_in_time(seed: u64) {
    // 40 m at 10 m/s: TTC falls through 2.5 s at 25 m, 1.5 s in.
    let steps = approach(40.0, 10.0, 3.0, 1.0, 0.1, seed);
    let first = steps
        .iter()
        .find(|s| s.warnings.iter().any(|w| w.kind == WarningKind::ForwardCollision))
        .expect("a warning fires");
    assert!(
        (first.t_s - 1.5).abs() <= 0.5,
        "seed {seed}: first warning at {:.2} s",
        first.t_s
    );
    assert!(
        steps.iter().filter(|s| s.t_s < 1.0).all(|s| s.warnings.is_empty()),
        "no warning while TTC is well above the threshold"
    );
}

#[test]
fn ttc_exists_only_while_the_gap_closes() {
    for (speed, seed) in [(-6.0, 1), (0.0, 2), (-1.5, 3), (0.0, 4), (0.0, 5), (-3.0, 6)] {
        let steps = approach(20.0, speed, 3.0, 1.0, 0.0, seed);
        for s in steps.iter().filter(|s| s.t_s > 1.0) {
            let t = s.object.as_ref().and_then(|o| o.track.as_ref()).expect("tracked");
            assert!(t.ttc_s.is_none(), "speed {speed}: TTC {:?} at {:.2} s", t.ttc_s, s.t_s);
        }
        assert!(steps.iter().all(|s| s.warnings.is_empty()));
    }
}

#[test]
fn following_distance_warning_uses_the_ego_speed() {
    let c = camera();
    let mut stage = TrackingStage::new(
        Box::new(ByteTracker::new(TrackerConfig::default())),
        WarningConfig::default(),
        EgoSpeed::Constant { mps: 25.0 },
    );
    let estimator = PinholeEstimator::new(SizeCue::Height, Default::default());
    let mut rng = Rng::new(4);
    let mut last = Vec::new();
    // A car steady 30 m ahead at 90 km/h: 1.2 s headway, under the two-second rule.
    for k in 0..50 {
        let detection = Detection {
            bbox: car_box(&c, 30.0, 0.0, 0.5, &mut rng),
            score: 0.9,
            class_id: 2,
            class_name: Arc::from("car"),
        };
        let distance = estimator.estimate(&detection, &c);
        let mut result = FrameResult {
            objects: vec![measured(&c, detection, distance)],
            ..Default::default()
        };
        track_frame(&mut stage, k as f64 / FPS, &mut result);
        last = result.warnings;
    }
    let w = last
        .iter()
        .find(|w| w.kind == WarningKind::FollowingDistance)
        .expect("headway warning");
    assert!((w.headway_s.unwrap_or_default() - 1.2).abs() < 0.1, "{w:?}");
    assert!(!last.iter().any(|w| w.kind == WarningKind::ForwardCollision));
}

#[test]
fn a_car_beside_us_is_not_in_our_path() {
    let c = camera();
    let mut rng = Rng::new(0);
    let lane = |lateral_m: f64, rng: &mut Rng| {
        let mut objects = vec![measured(
            &c,
            Detection::car(car_box(&c, 20.0, lateral_m, 0.0, rng)),
            Some(crate::frame::Distance {
                meters: 20.0,
                sigma_m: None,
                method: crate::frame::DistanceMethod::PinholeHeight,
            }),
        )];
        crate::road::assign(None, crate::road::DEFAULT_LANE_WIDTH_M, &mut objects);
        (objects[0].place.lane, objects[0].place.lead)
    };
    assert_eq!(lane(0.5, &mut rng), (Some(0), true));
    assert_eq!(lane(3.5, &mut rng), (Some(1), false));
}

/// The headway events of a run: (time, event, level).
fn headway_events(steps: &[Step]) -> Vec<(f64, EventKind, AlertLevel)> {
    steps
        .iter()
        .flat_map(|s| s.events.iter().map(move |e| (s.t_s, e)))
        .filter(|(_, e)| e.kind == AlertKind::Headway)
        .map(|(t, e)| (t, e.event, e.level))
        .collect()
}

#[test]
fn headway_goes_through_its_levels_on_an_approach() {
    for seed in 1..=6 {
        // 72 km/h behind a car closing at 4 m/s from 50 m: the headway falls through
        // 2.5 s (shown) at 0 s, 2 s (advisory) at 2.5 s and 0.6 s (alert) at 9.5 s.
        let steps = approach_at(
            EgoSpeed::Constant { mps: 20.0 },
            f64::INFINITY,
            50.0,
            4.0,
            10.4,
            1.0,
            0.1,
            seed,
        );
        let events = headway_events(&steps);
        let start = events.first().expect("an advisory");
        assert_eq!(
            (start.1, start.2),
            (EventKind::Start, AlertLevel::Advisory),
            "seed {seed}: {events:?}"
        );
        assert!(
            (2.2..3.2).contains(&start.0),
            "seed {seed}: advisory at {:.2} s",
            start.0
        );
        let alert = events.iter().find(|e| e.2 == AlertLevel::Alert).expect("an alert");
        eprintln!(
            "seed {seed}: advisory at {:.2} s (due 2.5), alert at {:.2} s (due 9.5)",
            start.0, alert.0
        );
        assert_eq!(alert.1, EventKind::Level, "seed {seed}: {events:?}");
        assert!((9.2..10.2).contains(&alert.0), "seed {seed}: alert at {:.2} s", alert.0);
        // Shown from 2.5 s down, its figure near the truth once settled.
        for s in steps.iter().filter(|s| s.t_s > 3.0 && s.object.is_some()) {
            let h = s.headway.expect("a headway");
            assert!(
                h.shown && (h.headway_s / (s.truth_m / 20.0) - 1.0).abs() < 0.1,
                "{h:?} at {:.2}",
                s.t_s
            );
        }
    }
}

#[test]
fn a_car_that_cuts_in_close_and_pulls_away_raises_no_alert() {
    for seed in 1..=6 {
        // It appears 9 m ahead (0.45 s at 72 km/h) and is 4 m/s faster than us.
        let steps = approach_at(
            EgoSpeed::Constant { mps: 20.0 },
            f64::INFINITY,
            9.0,
            -4.0,
            4.0,
            1.0,
            0.0,
            seed,
        );
        let events = headway_events(&steps);
        assert!(
            events.iter().all(|e| e.2 != AlertLevel::Alert),
            "seed {seed}: {events:?}"
        );
        assert!(steps.iter().all(|s| s.warnings.is_empty()), "seed {seed}");
    }
}

#[test]
fn a_headway_alert_holds_its_minimum_time_and_then_ends() {
    // Closing from 14 m to 10 m (0.7 to 0.5 s) in a second, then the car is gone
    // (it turned off): the alert holds a second from its last rise, then ends.
    let steps = approach_at(EgoSpeed::Constant { mps: 20.0 }, 1.0, 14.0, 4.0, 3.0, 0.5, 0.0, 3);
    let events = headway_events(&steps);
    let alert = events
        .iter()
        .find(|e| e.2 == AlertLevel::Alert && e.1 != EventKind::End)
        .expect("an alert");
    let end = events.iter().find(|e| e.1 == EventKind::End).expect("it ends");
    assert!(alert.0 < 1.0, "{events:?}");
    assert!(end.0 - alert.0 >= 1.0 - 1e-9 && end.0 < 2.5, "{events:?}");
}
