//! The loop's contract, under both schedules, with a detector that needs no model.

use std::sync::{Arc, Condvar, Mutex};

use super::*;
use crate::frame::{SourceKind, Warning, WarningKind};
use crate::geometry::BBox;
use crate::picture::RgbImage;
use crate::sink::Sink;

/// Frames whose first pixel's red value is the frame index (mod 256); item 3 is
/// damaged when `damaged` (a recorded source's is). A live source also counts the
/// frames it produced.
struct Numbered {
    next: u64,
    count: u64,
    live: bool,
    damaged: bool,
    produced: Arc<Gate>,
}

impl FrameSource for Numbered {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.next >= self.count {
            self.produced.open();
            return Ok(None);
        }
        let i = self.next;
        self.next += 1;
        if i == 3 && self.damaged {
            return Err(Error::InvalidArgument("damaged item 3".into()));
        }
        let mut image = RgbImage::new(64, 48);
        image.get_pixel_mut(0, 0).0[0] = (i % 256) as u8;
        Ok(Some(Frame {
            image: image.into(),
            source: "numbered".into(),
            index: i,
            ts_ms: i as f64 * 40.0,
            kind: SourceKind::Video { fps: 25.0 },
        }))
    }
    fn is_live(&self) -> bool {
        self.live
    }
}

/// A latch: closed until opened, then open for good.
#[derive(Default)]
struct Gate {
    open: Mutex<bool>,
    changed: Condvar,
}

impl Gate {
    fn open(&self) {
        if let Ok(mut o) = self.open.lock() {
            *o = true;
            self.changed.notify_all();
        }
    }
    fn wait(&self) {
        let Ok(mut o) = self.open.lock() else { return };
        while !*o {
            match self.changed.wait(o) {
                Ok(g) => o = g,
                Err(_) => return,
            }
        }
    }
}

/// One car per frame. With a gate, the first inference waits until the gate opens:
/// a detector that is, deterministically, slower than its source.
struct FakeDetector {
    gate: Option<Arc<Gate>>,
}

impl Detector for FakeDetector {
    fn preprocessor(&self) -> Letterboxer {
        Letterboxer::new(32, 32)
    }
    fn detect_prepared(&mut self, _input: &[f32], _t: &LetterboxTransform) -> Result<Vec<Detection>> {
        if let Some(gate) = self.gate.take() {
            gate.wait();
        }
        Ok(vec![car(0.9)])
    }
}

fn car(score: f32) -> Detection {
    Detection {
        bbox: BBox::new(10.0, 10.0, 30.0, 25.0),
        score,
        class_id: 2,
        class_name: Arc::from("car"),
    }
}

/// Keeps `depth` inputs in flight, as a runtime with several requests does. Its
/// input is the frame itself, so each box's score is the first pixel of the frame
/// it was computed from: the sink can tell a box married to the wrong frame.
struct InFlightDetector {
    depth: usize,
    queue: std::collections::VecDeque<f32>,
}

impl Detector for InFlightDetector {
    fn preprocessor(&self) -> Letterboxer {
        Letterboxer::new(64, 48)
    }
    fn detect_prepared(&mut self, input: &[f32], _t: &LetterboxTransform) -> Result<Vec<Detection>> {
        Ok(vec![car(input[0])])
    }
    fn max_in_flight(&self) -> usize {
        self.depth
    }
    fn submit(&mut self, input: &[f32], _t: &LetterboxTransform) -> Result<Option<Vec<Detection>>> {
        self.queue.push_back(input[0]);
        if self.queue.len() < self.depth {
            return Ok(None);
        }
        self.drain_one()
    }
    fn drain_one(&mut self) -> Result<Option<Vec<Detection>>> {
        Ok(self.queue.pop_front().map(|score| vec![car(score)]))
    }
}

/// Records the frame indices it is given; fails at `fail_at`; counts `finish` calls.
struct Recorder {
    seen: Arc<Mutex<Vec<u64>>>,
    finished: Arc<Mutex<u32>>,
    fail_at: Option<u64>,
}

impl Sink for Recorder {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
        assert_eq!(result.objects.len(), 1);
        assert_eq!(frame.image.rgb_at(0, 0)[0] as u64, frame.index % 256);
        let score = result.objects[0].detection.score;
        if score != 0.9 {
            assert_eq!(
                (score * 255.0).round() as u64,
                frame.index % 256,
                "a box of another frame"
            );
        }
        if Some(frame.index) == self.fail_at {
            return Err(Error::InvalidArgument("disk full".into()));
        }
        self.seen
            .lock()
            .map_err(|_| Error::InvalidArgument("poisoned".into()))?
            .push(frame.index);
        Ok(())
    }
    fn finish(&mut self) -> Result<()> {
        *self
            .finished
            .lock()
            .map_err(|_| Error::InvalidArgument("poisoned".into()))? += 1;
        Ok(())
    }
}

struct Harness {
    pipeline: Pipeline,
    seen: Arc<Mutex<Vec<u64>>>,
    finished: Arc<Mutex<u32>>,
}

fn harness(schedule: Schedule, gate: Option<Arc<Gate>>, fail_at: Option<u64>) -> Harness {
    harness_with(schedule, Box::new(FakeDetector { gate }), fail_at)
}

fn harness_with(schedule: Schedule, detector: Box<dyn Detector>, fail_at: Option<u64>) -> Harness {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let finished = Arc::new(Mutex::new(0));
    let mut settings = Settings::default();
    settings.run.schedule = schedule;
    settings.distance.estimator = "pinhole-height".parse().unwrap();
    let pipeline = Pipeline::builder(&settings)
        .with_detector(detector)
        .with_sink(Box::new(Recorder {
            seen: seen.clone(),
            finished: finished.clone(),
            fail_at,
        }))
        .build()
        .unwrap();
    Harness {
        pipeline,
        seen,
        finished,
    }
}

fn numbered(count: u64, live: bool) -> (Box<dyn FrameSource + Send>, Arc<Gate>) {
    let produced = Arc::new(Gate::default());
    let source = Numbered {
        next: 0,
        count,
        live,
        damaged: !live,
        produced: produced.clone(),
    };
    (Box::new(source), produced)
}

const BOTH: [Schedule; 2] = [Schedule::Sequential, Schedule::Threaded];

#[test]
fn every_frame_comes_out_once_in_order_and_damaged_items_are_reported() {
    for schedule in BOTH {
        let mut h = harness(schedule, None, None);
        let mut events = Vec::new();
        let (a, _) = numbered(300, false);
        let (b, _) = numbered(5, false);
        let missing = Err(Error::NotFound {
            path: "gone.mp4".into(),
        });
        let stats = h
            .pipeline
            .run_sources([Ok(a), missing, Ok(b)], &mut |ev| match ev {
                Event::Frame { frame, .. } => events.push(frame.index as i64),
                Event::SourceError(_) => events.push(-1),
                Event::SourceStarted { .. } => events.push(-2),
                Event::SourceFinished { .. } => events.push(-3),
                Event::OutputError(_) | Event::ModelError(_) => events.push(-4),
            })
            .unwrap();
        let mut expected: Vec<u64> = (0..300).filter(|&i| i != 3).collect();
        expected.extend([0, 1, 2, 4]);
        assert_eq!(*h.seen.lock().unwrap(), expected, "{schedule}");
        assert_eq!((stats.frames, stats.source_errors, stats.dropped_frames), (303, 3, 0));
        assert_eq!(&events[..6], &[-2, 0, 1, 2, -1, 4], "{schedule}");
        assert_eq!(events.iter().filter(|&&e| e == -3).count(), 2);
        assert_eq!(stats.stages.inference.summary().count, 303);
        assert_eq!(*h.finished.lock().unwrap(), 1, "the sinks are finished once, by run");
    }
}

#[test]
fn with_several_inferences_in_flight_every_box_stays_with_its_frame() {
    for (schedule, depth) in [
        (Schedule::Threaded, 2),
        (Schedule::Threaded, 3),
        (Schedule::Sequential, 2),
    ] {
        let detector = InFlightDetector {
            depth,
            queue: Default::default(),
        };
        let mut h = harness_with(schedule, Box::new(detector), None);
        let (a, _) = numbered(40, false);
        let (b, _) = numbered(2, false);
        let stats = h.pipeline.run_sources([Ok(a), Ok(b)], &mut |_| {}).unwrap();
        let mut expected: Vec<u64> = (0..40).filter(|&i| i != 3).collect();
        expected.extend([0, 1]);
        assert_eq!(*h.seen.lock().unwrap(), expected, "{schedule} with {depth} in flight");
        assert_eq!(stats.frames, 41);
    }
}

#[test]
fn a_live_source_drops_frames_instead_of_falling_behind() {
    // The first inference waits until the source has produced all 200 frames, so
    // whatever the machine's speed, only the frames that fit in the queues between
    // the stages get through; the rest are dropped and counted.
    let gate = Arc::new(Gate::default());
    let mut h = harness(Schedule::Threaded, Some(gate.clone()), None);
    let (source, produced) = numbered(200, true);
    let opener = std::thread::spawn(move || {
        produced.wait();
        gate.open();
    });
    let stats = h.pipeline.run_sources([Ok(source)], &mut |_| {}).unwrap();
    opener.join().unwrap();
    let seen = h.seen.lock().unwrap();
    assert_eq!(stats.frames + stats.dropped_frames, 200);
    // Queue depth 2 between each pair of stages, and one frame inside each stage.
    assert!(stats.frames <= 2 * 2 + 3, "{stats:?}");
    assert!(stats.dropped_frames >= 193, "{stats:?}");
    assert!(seen.windows(2).all(|w| w[0] < w[1]), "still in order");
}

#[test]
fn a_live_source_drops_frames_but_never_its_errors() {
    // As above, with item 3 an error (a lost stream, say): it is reported, however
    // busy the stages are when it comes.
    let gate = Arc::new(Gate::default());
    let mut h = harness(Schedule::Threaded, Some(gate.clone()), None);
    let produced = Arc::new(Gate::default());
    let source = Numbered {
        next: 0,
        count: 200,
        live: true,
        damaged: true,
        produced: produced.clone(),
    };
    let opener = std::thread::spawn(move || {
        produced.wait();
        gate.open();
    });
    let mut reported = 0;
    let stats = h
        .pipeline
        .run_sources([Ok(Box::new(source) as Box<dyn FrameSource + Send>)], &mut |e| {
            if let Event::SourceError(_) = e {
                reported += 1;
            }
        })
        .unwrap();
    opener.join().unwrap();
    assert_eq!((reported, stats.source_errors), (1, 1), "{stats:?}");
    assert_eq!(stats.frames + stats.dropped_frames, 199, "{stats:?}");
}

/// A stream lost once: frames 0..`count` paced 5 ms apart, item 3 the loss.
struct Flaky {
    next: u64,
    count: u64,
    live: bool,
}

impl FrameSource for Flaky {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        std::thread::sleep(std::time::Duration::from_millis(5));
        let i = self.next;
        self.next += 1;
        match i {
            3 => Err(Error::InvalidArgument("the stream stopped".into())),
            i if i >= self.count => Ok(None),
            i => {
                let mut image = RgbImage::new(64, 48);
                image.get_pixel_mut(0, 0).0[0] = (i % 256) as u8;
                Ok(Some(Frame {
                    image: image.into(),
                    source: "flaky".into(),
                    index: i,
                    ts_ms: i as f64 * 40.0,
                    kind: SourceKind::Video { fps: 25.0 },
                }))
            }
        }
    }
    fn is_live(&self) -> bool {
        self.live
    }
}

#[test]
fn a_live_sources_loss_is_a_warning_on_its_first_frame_back_and_a_recordings_is_not() {
    for schedule in BOTH {
        for live in [true, false] {
            let mut h = harness(schedule, None, None);
            let source = Flaky {
                next: 0,
                count: 12,
                live,
            };
            let mut frames: Vec<(u64, Vec<Warning>)> = Vec::new();
            h.pipeline
                .run_sources([Ok(Box::new(source) as Box<dyn FrameSource + Send>)], &mut |e| {
                    if let Event::Frame { frame, result } = e {
                        frames.push((frame.index, result.warnings.clone()));
                    }
                })
                .unwrap();
            let warned: Vec<&(u64, Vec<Warning>)> = frames.iter().filter(|(_, w)| !w.is_empty()).collect();
            if !live {
                assert!(warned.is_empty(), "{schedule}: {warned:?}");
                continue;
            }
            // A live source may drop a frame when a stage is busy: the warning is on
            // the first frame that came through after the loss.
            let first_back = frames
                .iter()
                .map(|(i, _)| *i)
                .find(|&i| i > 3)
                .expect("frames after the loss");
            assert_eq!(warned.len(), 1, "{schedule}: {warned:?}");
            let (index, warnings) = warned[0];
            assert_eq!(*index, first_back, "{schedule}");
            let w = &warnings[0];
            assert_eq!(w.kind, WarningKind::StreamInterrupted);
            assert!(w.message.contains("the stream stopped") && w.lost_s.is_some(), "{w:?}");
            assert_eq!((w.track_id, w.distance_m), (None, None));
        }
    }
}

#[test]
fn a_failing_output_is_reported_once_closed_and_the_run_goes_on() {
    for schedule in BOTH {
        let mut h = harness(schedule, None, Some(50));
        let (source, _) = numbered(200, false);
        let mut reported = Vec::new();
        let stats = h
            .pipeline
            .run_sources([Ok(source)], &mut |e| {
                if let Event::OutputError(e) = e {
                    reported.push(e.to_string());
                }
            })
            .unwrap();
        assert_eq!(reported.len(), 1, "{schedule}: {reported:?}");
        assert!(
            reported[0].contains("numbered") && reported[0].contains("disk full"),
            "{reported:?}"
        );
        assert_eq!((stats.frames, stats.output_errors), (199, 1), "{schedule}");
        assert_eq!(h.seen.lock().unwrap().last(), Some(&49));
        assert_eq!(*h.finished.lock().unwrap(), 1);
    }
}

#[test]
fn max_frames_limits_each_input() {
    for schedule in BOTH {
        let mut h = harness(schedule, None, None);
        h.pipeline.settings.run.max_frames = 7;
        let (a, _) = numbered(100, false);
        let (b, _) = numbered(100, false);
        let stats = h.pipeline.run_sources([Ok(a), Ok(b)], &mut |_| {}).unwrap();
        // Item 3 of each is damaged: it counts towards the limit.
        assert_eq!((stats.frames, stats.source_errors), (12, 2), "{schedule}");
    }
}

#[test]
fn process_gives_what_run_writes() {
    let mut h = harness(Schedule::Threaded, None, None);
    let (mut source, _) = numbered(1, false);
    let frame = source.next_frame().unwrap().unwrap();
    let direct = h.pipeline.process(&frame).unwrap();
    let mut via_run = None;
    let (source, _) = numbered(1, false);
    h.pipeline
        .run_sources([Ok(source)], &mut |e| {
            if let Event::Frame { result, .. } = e {
                via_run = Some(result.clone());
            }
        })
        .unwrap();
    assert_eq!(Some(direct), via_run);
}

/// One car a frame, at 8 to 60 m in turn, as a camera 1.4 m up and level sees it on
/// 1280x720 frames with a 60-degree field of view.
struct Traffic {
    next: usize,
}

impl Detector for Traffic {
    fn preprocessor(&self) -> Letterboxer {
        Letterboxer::new(32, 32)
    }
    fn detect_prepared(&mut self, _input: &[f32], _t: &LetterboxTransform) -> Result<Vec<Detection>> {
        let camera = Camera::from_hfov(1280, 720, 60.0)?;
        let z = 8.0 + (self.next as f64 * 7.3) % 52.0;
        self.next += 1;
        let bottom = camera.cy + camera.fy * 1.4 / z;
        let h = camera.fy * crate::mount::CAR_BOX_HEIGHT_M / z;
        let x = camera.cx - h / 2.0;
        let mut det = car(0.9);
        det.bbox = BBox::new(x as f32, (bottom - h) as f32, (x + 1.1 * h) as f32, bottom as f32);
        Ok(vec![det])
    }
}

#[test]
fn self_calibration_reaches_the_results_and_starts_afresh_for_another_camera() {
    let mut settings = Settings::default();
    settings.camera.hfov_deg = 60.0;
    settings.camera.self_calibrate = true;
    let mut pipeline = Pipeline::builder(&settings)
        .with_detector(Box::new(Traffic { next: 0 }))
        .build()
        .unwrap();
    let frame = |i: u64| Frame {
        image: RgbImage::new(1280, 720).into(),
        source: "traffic".into(),
        index: i,
        ts_ms: i as f64 * 200.0,
        kind: SourceKind::Video { fps: 5.0 },
    };
    let mounts: Vec<Option<crate::frame::CameraMount>> = (0..40)
        .map(|i| pipeline.process(&frame(i)).unwrap().camera_mount)
        .collect();
    assert!(mounts[..29].iter().all(Option::is_none), "{mounts:?}");
    let found = mounts[39].expect("no mount after 40 cars");
    assert!((found.height_m - 1.4).abs() < 0.05, "{found:?}");
    // A request with its own camera: what was found does not carry over to it.
    pipeline.set_camera(CameraChoice::FieldOfView { hfov_deg: 60.0 });
    assert_eq!(pipeline.process(&frame(40)).unwrap().camera_mount, None);
}

/// The cars of a synthetic road, as a detector would box them.
struct RoadCars {
    road: crate::road::synthetic::Road,
}

impl Detector for RoadCars {
    fn preprocessor(&self) -> Letterboxer {
        Letterboxer::new(32, 32)
    }
    fn detect_prepared(&mut self, _input: &[f32], _t: &LetterboxTransform) -> Result<Vec<Detection>> {
        Ok(self
            .road
            .car_boxes()
            .into_iter()
            .map(|(b, _, _)| Detection::car(b))
            .collect())
    }
}

#[test]
fn on_a_bend_the_whole_pipeline_follows_the_car_in_our_lane_and_draws_it() {
    use crate::road::synthetic::{Car, Road};
    let mut road = Road::straight();
    road.radius_m = Some(150.0);
    // Ours 30 m ahead on the bend, 3 m right of the axis; the left lane's at 22 m,
    // 2 m left of it: inside a straight corridor.
    road.cars = vec![
        Car {
            offset_m: 0.0,
            z_m: 30.0,
        },
        Car {
            offset_m: -3.6,
            z_m: 22.0,
        },
    ];
    let mut settings = Settings::default();
    settings.tracking.enabled = true;
    let mut pipeline = Pipeline::builder(&settings)
        .with_detector(Box::new(RoadCars { road: road.clone() }))
        .build()
        .unwrap();
    pipeline.set_camera(CameraChoice::Calibrated(road.camera.clone()));
    let mut last = None;
    for i in 0..10u64 {
        road.travelled_m = i as f64;
        let frame = Frame {
            image: road.render().into(),
            source: "bend".into(),
            index: i,
            ts_ms: i as f64 * 40.0,
            kind: SourceKind::Video { fps: 25.0 },
        };
        let result = pipeline.process(&frame).unwrap();
        let road_seen = result.road.as_ref().unwrap();
        assert_eq!(road_seen.path, crate::frame::PathSource::Lanes, "frame {i}");
        // Boxes are in the order the road lists its cars: ours first.
        let lead: Vec<bool> = result.objects.iter().map(|o| o.place.lead).collect();
        assert_eq!(lead, [true, false], "frame {i}");
        assert_eq!(
            result.objects[0].track.as_ref().map(|t| t.in_path),
            Some(true),
            "frame {i}"
        );
        last = Some((frame, result));
    }
    let (frame, result) = last.unwrap();
    let mut drawn = frame.image.rgb().clone();
    crate::sink::draw_frame(&mut drawn, &result);
    // The lead's tag under its box is drawn in the lead's colour, and our lane is
    // tinted green between its lines 12 m ahead.
    let b = result.objects[0].detection.bbox;
    let tag = drawn.get_pixel(((b.x1 + b.x2) / 2.0) as u32 - 20, b.y2 as u32 + 8).0;
    assert_eq!(tag, [255, 0, 0], "{tag:?}");
    let [u, v] = road.camera.road_pixel(road.x_at(0.0, 12.0), 12.0).unwrap();
    let lane = drawn.get_pixel(u as u32, v as u32).0;
    assert!(lane[1] > lane[0] + 30, "{lane:?}");
    // Kept for a look (the README's picture of the bend comes from here).
    let _ = drawn.save(std::env::temp_dir().join("monorange-lead-on-a-bend.png"));
}
