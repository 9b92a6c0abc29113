//! The YUV frame path against the RGB one (`run.decode = "rgb24"`) on the committed
//! videos: the same boxes and distances, and an annotated video that looks the same.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use super::common::{bbox_of, fixture, iou, json_lines, monorange, stderr};

/// `run VIDEO --json` (and `--out`, when given) with video decoded to `decode`.
fn run(dir: &Path, video: &str, decode: &str, extra: &[&str]) -> Vec<Value> {
    let config = dir.join(format!("{decode}.toml"));
    std::fs::write(&config, format!("[run]\ndecode = \"{decode}\"\n")).unwrap();
    let json = dir.join(format!("{decode}.jsonl"));
    let mut args = vec![
        "run",
        video,
        "--config",
        config.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "-q",
    ];
    args.extend_from_slice(extra);
    let o = monorange(&args);
    assert!(o.status.success(), "{decode}: {}", stderr(&o));
    json_lines(&json)
}

/// How closely the YUV path's confident boxes (score >= 0.5) follow the RGB path's.
struct Agreement {
    boxes: usize,
    min_iou: f64,
    median_iou: f64,
    /// Shares of the boxes: IoU >= 0.99, every edge within a pixel, distance within
    /// 1 % and within 5 %.
    iou_99: f64,
    within_px: f64,
    within_1pc: f64,
    within_5pc: f64,
}

/// Runs `video` decoded both ways (with `extra` arguments) and matches each confident
/// RGB-path box with its best YUV-path twin of the same class.
fn agreement(dir: &Path, video: &str, extra: &[&str]) -> Agreement {
    let rgb = run(dir, video, "rgb24", extra);
    let yuv = run(dir, video, "yuv420p", extra);
    assert_eq!(rgb.len(), yuv.len(), "{video}: frames");
    let (mut ious, mut edges, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for (a, b) in rgb.iter().zip(&yuv) {
        for o in a["objects"].as_array().unwrap() {
            if o["score"].as_f64().unwrap() < 0.5 {
                continue;
            }
            let twin = b["objects"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|t| t["class"] == o["class"])
                .max_by(|x, y| iou(bbox_of(o), bbox_of(x)).total_cmp(&iou(bbox_of(o), bbox_of(y))));
            let Some(t) = twin else {
                panic!("{video} frame {}: {o} has no twin", a["frame"]);
            };
            ious.push(iou(bbox_of(o), bbox_of(t)));
            edges.push(
                (0..4)
                    .map(|k| (bbox_of(o)[k] - bbox_of(t)[k]).abs())
                    .fold(0.0, f64::max),
            );
            let d = |v: &Value| v["distance_m"].as_f64().unwrap();
            ratios.push((d(t) / d(o) - 1.0).abs());
        }
    }
    let n = ious.len();
    assert!(n >= 50, "{video}: {n} confident boxes");
    let share = |v: &[f64], ok: &dyn Fn(f64) -> bool| v.iter().filter(|&&x| ok(x)).count() as f64 / n as f64;
    ious.sort_by(f64::total_cmp);
    let a = Agreement {
        boxes: n,
        min_iou: ious[0],
        median_iou: ious[n / 2],
        iou_99: share(&ious, &|i| i >= 0.99),
        within_px: share(&edges, &|e| e <= 1.0),
        within_1pc: share(&ratios, &|r| r <= 0.01),
        within_5pc: share(&ratios, &|r| r <= 0.05),
    };
    eprintln!(
        "{video} {extra:?}: {} confident boxes; IoU min {:.3}, median {:.4}, >= 0.99 for {:.1} %; \
         edges within 1 px {:.1} %; distance within 1 % {:.1} %, within 5 % {:.1} %",
        a.boxes,
        a.min_iou,
        a.median_iou,
        100.0 * a.iou_99,
        100.0 * a.within_px,
        100.0 * a.within_1pc,
        100.0 * a.within_5pc
    );
    a
}

#[test]
fn yuv_frames_give_the_boxes_and_distances_rgb_frames_give() {
    let dir = tempfile::tempdir().unwrap();
    for video in ["udacity/test_video.mp4", "udacity/solidWhiteRight.mp4"] {
        let video = fixture(video);
        let a = agreement(dir.path(), &video, &[]);
        assert!(a.min_iou >= 0.8, "{video}: a box moved: IoU {}", a.min_iou);
        assert!(a.median_iou >= 0.99, "{video}: median IoU {}", a.median_iou);
        assert!(a.within_px >= 0.95, "{video}: {} of boxes within a pixel", a.within_px);
        assert!(
            a.within_1pc >= 0.85 && a.within_5pc >= 0.97,
            "{video}: distances {} / {}",
            a.within_1pc,
            a.within_5pc
        );
    }
}

/// In f32 the network does not round its own activations, so what is left between
/// the paths is what the pixels differ by (each path rounds to whole levels in its
/// own colour space): the 720p video meets IoU >= 0.99 for 99 % of its boxes, and
/// the 960x540 one, whose small far cars move most for a tenth of a pixel, comes
/// close.
#[test]
fn in_f32_the_yuv_path_moves_boxes_by_less_than_a_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let f32 = ["--precision", "f32"];
    let a = agreement(dir.path(), &fixture("udacity/test_video.mp4"), &f32);
    assert!(
        a.iou_99 >= 0.99 && a.within_px >= 0.99 && a.within_1pc >= 0.99,
        "720p: IoU >= 0.99 for {}, within a pixel {}, distance within 1 % {}",
        a.iou_99,
        a.within_px,
        a.within_1pc
    );
    let b = agreement(dir.path(), &fixture("udacity/solidWhiteRight.mp4"), &f32);
    assert!(
        b.median_iou >= 0.995 && b.iou_99 >= 0.85 && b.within_px >= 0.97 && b.within_5pc >= 0.99,
        "960x540: median IoU {}, IoU >= 0.99 for {}, within a pixel {}, distance within 5 % {}",
        b.median_iou,
        b.iou_99,
        b.within_px,
        b.within_5pc
    );
}

/// PSNR, dB, of `a` against `b`, both decoded to RGB (so each file's colour matrix
/// is honoured).
fn psnr(a: &Path, b: &str) -> f64 {
    let o = Command::new("ffmpeg")
        .args(["-hide_banner", "-i"])
        .arg(a)
        .args([
            "-i",
            b,
            "-lavfi",
            "[0]format=rgb24[a];[1]format=rgb24[b];[a][b]psnr",
            "-f",
            "null",
            "-",
        ])
        .output()
        .expect("ffmpeg runs");
    let text = String::from_utf8_lossy(&o.stderr);
    let average = text
        .split("average:")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok());
    average.unwrap_or_else(|| panic!("no PSNR in: {text}"))
}

#[test]
fn video_drawn_on_yuv_planes_looks_like_video_drawn_in_rgb() {
    let dir = tempfile::tempdir().unwrap();
    let video = fixture("udacity/test_video.mp4");
    let camera = fixture("udacity/test_video.camera.toml");
    let mut outputs = Vec::new();
    for decode in ["rgb24", "yuv420p"] {
        let out = dir.path().join(format!("{decode}.mp4"));
        let records = run(
            dir.path(),
            &video,
            decode,
            &["--camera", &camera, "--track", "--out", out.to_str().unwrap()],
        );
        assert!(
            records
                .iter()
                .any(|r| r["lanes"].as_array().is_some_and(|l| !l.is_empty())),
            "lanes are drawn too"
        );
        outputs.push(out);
    }
    // How far each drawing takes the frames from the source, and each from the other.
    let (rgb, yuv) = (psnr(&outputs[0], &video), psnr(&outputs[1], &video));
    let between = psnr(&outputs[1], outputs[0].to_str().unwrap());
    eprintln!(
        "PSNR against the source: RGB drawing {rgb:.2} dB, YUV drawing {yuv:.2} dB; between them {between:.2} dB"
    );
    assert!((rgb - yuv).abs() <= 1.5, "RGB {rgb:.2} dB, YUV {yuv:.2} dB");
    assert!(between >= 28.0, "the drawings differ: {between:.2} dB");
}
