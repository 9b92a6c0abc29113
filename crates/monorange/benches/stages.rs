//! Criterion benchmarks of the CPU stages around inference: letterbox pre-processing,
//! output decoding with NMS, and the distance estimators. Inference itself is
//! measured by `monorange bench` on the real runtimes.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use monorange::detect::decode;
use monorange::detect::nms;
use monorange::detect::Letterboxer;
use monorange::detect::OutputLayout;
use monorange::distance::{embedded_learned, GroundPlaneEstimator, PinholeEstimator, SizeCue};
use monorange::distance::{fuse, ground_cue, Cue};
use monorange::{BBox, Camera, Detection, DistanceEstimator};

/// A 720p frame with some structure (a gradient), not a flat colour.
fn frame_720p() -> image::RgbImage {
    image::RgbImage::from_fn(1280, 720, |x, y| {
        image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8])
    })
}

/// A YOLOv8-style `[1, 84, 8400]` output with 300 scattered candidates above 0.25,
/// clustered in 60 objects of 5 overlapping boxes each (what NMS sees in a busy scene).
fn busy_output() -> Vec<f32> {
    let (rows, cols) = (84usize, 8400usize);
    let mut data = vec![0.01f32; rows * cols];
    for k in 0..300 {
        let col = k * 27 % cols;
        let object = k / 5;
        let (cx, cy) = (40.0 + (object % 10) as f32 * 60.0, 200.0 + (object / 10) as f32 * 40.0);
        let jitter = (k % 5) as f32;
        data[col] = cx + jitter;
        data[cols + col] = cy - jitter;
        data[2 * cols + col] = 40.0 + jitter;
        data[3 * cols + col] = 30.0;
        data[(4 + 2) * cols + col] = 0.5 + 0.08 * jitter;
    }
    data
}

fn detections(n: usize) -> Vec<Detection> {
    (0..n)
        .map(|i| {
            let x = (i % 10) as f32 * 120.0;
            let y = 380.0 + (i / 10) as f32 * 20.0;
            Detection {
                bbox: BBox::new(x, y, x + 60.0 + i as f32, y + 40.0 + (i % 7) as f32),
                score: 0.8,
                class_id: 2,
                class_name: Arc::from(if i % 5 == 0 { "person" } else { "car" }),
            }
        })
        .collect()
}

/// Twelve measured cars and our lane, as a busy highway frame is drawn.
fn drawn_result() -> monorange::frame::FrameResult {
    use monorange::frame::{
        BoundarySide, Distance, DistanceMethod, LaneBoundary, LineKind, MeasuredObject, PathSource, RoadReading,
    };
    let line = |side, u0: f32| LaneBoundary {
        side,
        coeffs: [0.0; 3],
        z_range_m: [5.0, 40.0],
        polyline_px: vec![[u0, 719.0], [620.0 + (u0 - 640.0) / 10.0, 430.0]],
        kind: LineKind::Dashed,
        confidence: 1.0,
        predicted: false,
        inferred: false,
    };
    monorange::frame::FrameResult {
        objects: detections(12)
            .into_iter()
            .enumerate()
            .map(|(i, detection)| MeasuredObject {
                detection,
                distance: Some(Distance {
                    meters: 10.0 + i as f64,
                    sigma_m: None,
                    method: DistanceMethod::Learned,
                }),
                track: None,
                bearing: None,
                place: Default::default(),
            })
            .collect(),
        road: Some(RoadReading {
            boundaries: vec![line(BoundarySide::EgoLeft, 300.0), line(BoundarySide::EgoRight, 1000.0)],
            missing: None,
            lane_width_m: Some(3.6),
            ego_offset_m: Some(0.0),
            path: PathSource::Lanes,
            ego_speed: None,
            scale_ready: true,
        }),
        ..Default::default()
    }
}

fn stages(c: &mut Criterion) {
    let rgb = frame_720p();
    let yuv = monorange::picture::Yuv420Image::from_rgb(&rgb);
    let frame = monorange::picture::Picture::from(rgb.clone());
    let mut letterboxer = Letterboxer::new(640, 640);
    c.bench_function("letterbox 1280x720 -> 640x640", |b| {
        b.iter(|| letterboxer.apply(black_box(&frame)).unwrap())
    });
    let mut letterboxer = Letterboxer::new(640, 384);
    c.bench_function("letterbox 1280x720 RGB -> 384x640", |b| {
        b.iter(|| letterboxer.apply(black_box(&frame)).unwrap())
    });
    let planes = monorange::picture::Picture::from(yuv.clone());
    c.bench_function("letterbox 1280x720 YUV 4:2:0 -> 384x640", |b| {
        b.iter(|| letterboxer.apply(black_box(&planes)).unwrap())
    });
    c.bench_function("YUV 4:2:0 -> RGB, 1280x720", |b| b.iter(|| black_box(&yuv).to_rgb()));
    let mut bytes = Vec::new();
    c.bench_function("RGB -> YUV 4:2:0, 1280x720", |b| {
        b.iter(|| monorange::picture::rgb_to_yuv420p(black_box(rgb.as_raw()), 1280, 720, &mut bytes))
    });
    let result = drawn_result();
    let mut canvas = rgb.clone();
    c.bench_function("draw 12 labelled boxes and a lane, RGB 1280x720", |b| {
        b.iter(|| monorange::sink::draw_frame(&mut canvas, black_box(&result)))
    });
    let mut canvas = yuv.clone();
    c.bench_function("draw 12 labelled boxes and a lane, YUV 1280x720", |b| {
        b.iter(|| monorange::sink::draw_frame(&mut canvas, black_box(&result)))
    });

    let output = busy_output();
    let shape = [1usize, 84, 8400];
    c.bench_function("decode [1,84,8400] + NMS, 300 candidates", |b| {
        b.iter(|| {
            let candidates = decode(
                OutputLayout::ChannelsFirst { num_classes: 80 },
                black_box(&output),
                &shape,
                0.25,
                &|_| true,
            )
            .unwrap_or_default();
            nms(candidates, 0.45, 300)
        })
    });

    let mut camera = Camera::from_hfov(1280, 720, 65.5).unwrap();
    camera.mount_height_m = Some(1.5);
    let dets = detections(50);
    let estimators: Vec<(&str, Box<dyn DistanceEstimator>)> = vec![
        (
            "pinhole",
            Box::new(PinholeEstimator::new(SizeCue::Auto, Default::default())),
        ),
        ("ground", Box::new(GroundPlaneEstimator)),
        ("learned (trees + ground cue)", Box::new(embedded_learned().unwrap())),
        ("learned-trees", Box::new(embedded_learned().unwrap().trees_only())),
    ];
    for (name, e) in &estimators {
        c.bench_function(&format!("distance {name}, 50 objects"), |b| {
            b.iter(|| dets.iter().filter_map(|d| e.estimate(black_box(d), &camera)).count())
        });
    }
    // The trees alone at the size the per-box budget (< 1 µs a box) was set for: 300
    // complete trees of depth 8 with random splits over the features the shipped model
    // uses, walked for 50 boxes.
    let deep = deep_forest_estimator(300, 8);
    c.bench_function("distance learned-trees, 300 trees of depth 8, 50 objects", |b| {
        b.iter(|| dets.iter().filter_map(|d| deep.estimate(black_box(d), &camera)).count())
    });
    // The cue combination alone: each box's ground cue and its inverse-variance
    // combination with a second cue.
    c.bench_function("ground cue + fuse, 50 objects", |b| {
        b.iter(|| {
            dets.iter()
                .filter_map(|d| {
                    let ground = ground_cue(black_box(&d.bbox), &d.class_name, &camera)?;
                    let trees = Cue {
                        ln_m: ground.ln_m + 0.1,
                        ln_sd: 0.15,
                    };
                    fuse(&[trees, ground])
                })
                .count()
        })
    });
}

/// A learned estimator with `trees` random complete trees of `depth` (the shipped
/// model's features and sigmas; only the trees differ).
fn deep_forest_estimator(trees: usize, depth: u32) -> monorange::distance::LearnedEstimator {
    use monorange::distance::{CompactTree, LearnedEstimator, TreeEnsemble, LEAF};
    let shipped = embedded_learned().unwrap();
    let mut model: monorange::distance::LearnedModel =
        serde_json::from_value(serde_json::to_value(shipped.model()).unwrap()).unwrap();
    model.ground_cue = false;
    let mut state = 11u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as u32
    };
    // Features 0-2 and 5-13: the rig-specific 3 and 4 are left out of the shipped model.
    let usable: Vec<u16> = (0..14u16).filter(|f| *f != 3 && *f != 4).collect();
    let splits = (1usize << depth) - 1;
    model.trees = TreeEnsemble {
        base_score: 0.0,
        trees: (0..trees)
            .map(|_| {
                let n = 2 * splits + 1;
                let mut t = CompactTree {
                    feature: vec![LEAF; n],
                    threshold: vec![0.0; n],
                    left: vec![0; n],
                    right: vec![0; n],
                    missing: vec![0; n],
                    value: vec![0.0; n],
                };
                for i in 0..n {
                    if i < splits {
                        let f = usable[next() as usize % usable.len()];
                        t.feature[i] = f;
                        // Thresholds around the features' ranges: ln metres, ratios, flags.
                        t.threshold[i] = match f {
                            0 => 1.0 + (next() % 300) as f64 / 100.0,
                            8..=11 => 0.5,
                            12 => 0.5 + (next() % 3) as f64,
                            _ => (next() % 200) as f64 / 100.0 - 1.0,
                        };
                        t.left[i] = (2 * i + 1) as u32;
                        t.right[i] = (2 * i + 2) as u32;
                        t.missing[i] = t.left[i];
                    } else {
                        t.value[i] = ((next() % 100) as f32 - 50.0) / 5000.0;
                    }
                }
                t
            })
            .collect(),
    };
    LearnedEstimator::new(model).unwrap()
}

/// One online refit of camera height and pitch from a full buffer of car boxes
/// (`run --self-calibrate`), on the frame loop's thread.
fn self_calibration(c: &mut Criterion) {
    use monorange::mount::{estimate_mount_resampled, CarBox, CAR_BOX_HEIGHT_M};
    let camera = Camera::from_hfov(1280, 720, 60.0).unwrap();
    let boxes: Vec<CarBox> = (0..monorange::mount::MAX_BOXES)
        .map(|i| {
            let z = 8.0 + (i as f64 * 7.3) % 52.0;
            let bottom = camera.cy + camera.fy * 1.4 / z;
            let h = camera.fy * CAR_BOX_HEIGHT_M / z * (1.0 + ((i % 11) as f64 - 5.0) * 0.01);
            let x = 300.0 + (i % 7) as f64 * 80.0;
            CarBox {
                frame: i as u64 * 6,
                bbox: BBox::new(x as f32, (bottom - h) as f32, (x + h * 1.1) as f32, bottom as f32),
            }
        })
        .collect();
    c.bench_function("self-calibration refit, 2000 car boxes, 20 resamples", |b| {
        b.iter(|| estimate_mount_resampled(black_box(&boxes), &camera, CAR_BOX_HEIGHT_M, 20).unwrap())
    });
}

/// The tracker and range filters with 50 objects moving a little every frame.
fn tracking(c: &mut Criterion) {
    use monorange::frame::{FrameResult, MeasuredObject};
    use monorange::track::{ByteTracker, EgoSpeed, TrackerConfig, TrackingStage, WarningConfig};
    let mut camera = Camera::from_hfov(1280, 720, 65.5).unwrap();
    camera.mount_height_m = Some(1.5);
    let estimator = PinholeEstimator::new(SizeCue::Auto, Default::default());
    let frame_objects = |k: usize| -> Vec<MeasuredObject> {
        detections(50)
            .into_iter()
            .map(|mut d| {
                let shift = k as f32 * 0.5;
                d.bbox = BBox::new(d.bbox.x1 + shift, d.bbox.y1, d.bbox.x2 + shift, d.bbox.y2 + 0.1 * shift);
                MeasuredObject {
                    distance: estimator.estimate(&d, &camera),
                    bearing: Some(monorange::road::bearing(&camera, &d)),
                    detection: d,
                    track: None,
                    place: Default::default(),
                }
            })
            .collect()
    };
    // A second of history first, so every track has a full range filter.
    let mut stage = TrackingStage::new(
        Box::new(ByteTracker::new(TrackerConfig::default())),
        WarningConfig::default(),
        EgoSpeed::Constant { mps: 20.0 },
    );
    for k in 0..25 {
        let mut r = FrameResult {
            objects: frame_objects(k),
            ..Default::default()
        };
        stage.apply(k as f64 / 25.0, &mut r);
    }
    let mut k = 25;
    c.bench_function("tracking, 50 objects per frame", |b| {
        b.iter_batched(
            || {
                k += 1;
                (
                    k,
                    FrameResult {
                        objects: frame_objects(k % 200),
                        ..Default::default()
                    },
                )
            },
            |(k, mut r)| {
                let t = k as f64 / 25.0;
                stage.apply(t, black_box(&mut r));
                monorange::road::assign(None, monorange::road::DEFAULT_LANE_WIDTH_M, &mut r.objects);
                stage.warn(t, &mut r);
            },
            criterion::BatchSize::SmallInput,
        )
    });
}

/// Lane finding on a real 1280x720 road photo (a yellow line on our left, a dashed
/// white one on our right), frame after frame as in a video: the filter's lines
/// guide each search.
fn lanes(c: &mut Criterion) {
    use monorange::frame::{Frame, SourceKind};
    use monorange::road::LaneStage;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/udacity/test1.jpg");
    let image = image::open(path).unwrap().to_rgb8();
    let mut camera = Camera::from_hfov(image.width(), image.height(), 65.5).unwrap();
    camera.mount_height_m = Some(1.2);
    let frame = Frame {
        image: image.into(),
        source: "test1.jpg".into(),
        index: 0,
        ts_ms: 0.0,
        kind: SourceKind::Video { fps: 25.0 },
    };
    let mut stage = LaneStage::default();
    let found = stage.find(&frame, &camera, &[]);
    eprintln!(
        "lanes on test1.jpg: {} boundaries, width {:?} m",
        found.boundaries.len(),
        found.lane_width_m
    );
    c.bench_function("lanes, 1280x720 road photo, one core", |b| {
        b.iter(|| stage.find(black_box(&frame), &camera, &[]))
    });
    // The same photo as a video decodes it: the grid reads the planes.
    let planes = monorange::picture::Yuv420Image::from_rgb(frame.image.rgb());
    let yuv_frame = Frame {
        image: planes.into(),
        ..frame
    };
    let mut stage = LaneStage::default();
    c.bench_function("lanes, 1280x720 road photo as YUV 4:2:0, one core", |b| {
        b.iter(|| stage.find(black_box(&yuv_frame), &camera, &[]))
    });
}

/// The camera's estimate from the lanes: one frame's view of a real 1280x720 road
/// photo as a video decodes it, read through the intrinsics alone (the first
/// frames' case, which read the most rows; later ones read at most ten a second).
fn camera_from_lanes(c: &mut Criterion) {
    use monorange::frame::{Frame, SourceKind};
    use monorange::road::LaneCalibration;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/udacity/test1.jpg");
    let image = image::open(path).unwrap().to_rgb8();
    let camera = Camera::from_hfov(image.width(), image.height(), 65.5).unwrap();
    let frame = Frame {
        image: monorange::picture::Yuv420Image::from_rgb(&image).into(),
        source: "test1.jpg".into(),
        index: 0,
        ts_ms: 0.0,
        kind: SourceKind::Video { fps: 25.0 },
    };
    c.bench_function("camera from the lanes, one 1280x720 YUV frame, one core", |b| {
        b.iter_batched(
            LaneCalibration::default,
            |mut cal| cal.observe(black_box(&frame), &camera, &[]),
            criterion::BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, stages, tracking, self_calibration, lanes, camera_from_lanes);
criterion_main!(benches);
