//! Bad and odd inputs, one test per defect found by trying the tool as a new user:
//! nothing lost, nothing silent, one clear message each.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use super::common::{assert_clear_failure, count_video_frames, fixture, json_lines, monorange, stderr};

fn dir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The error lines of a run.
fn errors(o: &std::process::Output) -> Vec<String> {
    stderr(o)
        .lines()
        .filter(|l| l.starts_with("monorange: error:"))
        .map(str::to_string)
        .collect()
}

#[test]
fn frames_of_another_size_are_letterboxed_into_one_out_video_and_every_json_line_is_kept() {
    let d = dir();
    let (video, json) = (d.path().join("mix.mp4"), d.path().join("mix.jsonl"));
    let o = monorange(&[
        "run",
        &fixture("udacity/test1.jpg"),
        &fixture("kitti/image_2"),
        "--out",
        p(&video),
        "--json",
        p(&json),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(json_lines(&json).len(), 4);
    assert_eq!(count_video_frames(&video), 4);
}

#[test]
fn an_out_folder_that_cannot_be_written_is_reported_and_the_json_is_still_complete() {
    let d = dir();
    let ro = d.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    std::fs::write(ro.join("blocker"), b"x").unwrap();
    // A file where the output folder should be: nothing can be written under it.
    let out = ro.join("blocker");
    let json = d.path().join("all.jsonl");
    let o = monorange(&[
        "run",
        &fixture("kitti/image_2"),
        &fixture("udacity/test_video.mp4"),
        "--out",
        p(&out),
        "--json",
        p(&json),
    ]);
    assert!(!o.status.success());
    assert_eq!(json_lines(&json).len(), 3 + 38, "every frame's JSON");
    let errs = errors(&o);
    assert!(
        !errs.is_empty() && errs.iter().all(|e| e.contains("blocker")),
        "{errs:?}"
    );
    assert!(errs.len() <= 2, "once per input at most, not once per frame: {errs:?}");
    assert!(
        stderr(&o).contains("41 frame(s)"),
        "the summary still comes: {}",
        stderr(&o)
    );
}

#[test]
fn a_jpeg_cut_in_half_is_reported_not_processed_silently() {
    let d = dir();
    let bytes = std::fs::read(fixture("udacity/test1.jpg")).unwrap();
    let cut = d.path().join("cut.jpg");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let json = d.path().join("cut.jsonl");
    let o = monorange(&["run", p(&cut), &fixture("udacity/test1.jpg"), "--json", p(&json)]);
    assert_clear_failure(&o, "cut.jpg");
    assert!(errors(&o)[0].contains("truncated"), "{:?}", errors(&o));
    assert_eq!(json_lines(&json).len(), 1, "the good photo is still measured");
}

/// The still, stored rotated a quarter turn with an EXIF Orientation of 6.
fn sideways_photo(path: &Path) {
    let upright = image::open(fixture("udacity/test1.jpg")).unwrap().to_rgb8();
    let stored = image::imageops::rotate270(&upright);
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
        .encode_image(&stored)
        .unwrap();
    let mut tiff = b"Exif\0\0II*\0\x08\0\0\0\x01\0".to_vec();
    tiff.extend_from_slice(&[0x12, 0x01, 3, 0, 1, 0, 0, 0, 6, 0, 0, 0, 0, 0, 0, 0]);
    let mut out = vec![0xFF, 0xD8, 0xFF, 0xE1];
    out.extend_from_slice(&((tiff.len() + 2) as u16).to_be_bytes());
    out.extend_from_slice(&tiff);
    out.extend_from_slice(&jpeg[2..]);
    std::fs::write(path, out).unwrap();
}

#[test]
fn exif_orientation_is_applied() {
    let d = dir();
    let photo = d.path().join("sideways.jpg");
    sideways_photo(&photo);
    let o = monorange(&["run", p(&photo), "--json", "-", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((v["width"].as_u64(), v["height"].as_u64()), (Some(1280), Some(720)));
    let cars = v["objects"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| o["class"] == "car")
        .count();
    assert!(cars >= 2, "{v}");
}

#[test]
fn the_ground_estimator_without_a_mount_height_is_refused_up_front() {
    let o = monorange(&["run", &fixture("udacity/test1.jpg"), "--estimator", "ground"]);
    assert_clear_failure(&o, "mount_height_m");
}

#[test]
fn impossible_camera_files_are_refused() {
    let d = dir();
    let cam = d.path().join("cam.toml");
    let base = "fx = 721.5\nfy = 721.5\ncx = 609.6\ncy = 172.9\nwidth = 1242\nheight = 375\n";
    std::fs::write(&cam, format!("{base}pitch_deg = 95.0\n")).unwrap();
    let o = monorange(&["run", &fixture("udacity/test1.jpg"), "--camera", p(&cam)]);
    assert_clear_failure(&o, "pitch_deg");
    std::fs::write(&cam, base.replace("fx = 721.5", "fx = nan")).unwrap();
    let o = monorange(&["run", &fixture("udacity/test1.jpg"), "--camera", p(&cam)]);
    assert_clear_failure(&o, "fx");
    std::fs::write(&cam, "P0: 1 0 0 0 0 1 0 0 0 0 1 0\nP1: 1 0 0 0 0 1 0 0 0 0 1 0\n").unwrap();
    let o = monorange(&["run", &fixture("udacity/test1.jpg"), "--camera", p(&cam)]);
    assert_clear_failure(&o, "P2");
}

#[test]
fn an_image_file_name_as_out_is_refused_instead_of_becoming_a_folder() {
    let d = dir();
    let out = d.path().join("result.png");
    let o = monorange(&["run", &fixture("udacity/test1.jpg"), "--out", p(&out)]);
    assert_clear_failure(&o, "result.png");
    assert!(!out.exists());
}

#[test]
fn a_dead_model_is_said_on_stderr_and_describe_json_still_prints_the_scene() {
    let refused = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        format!("http://127.0.0.1:{}", l.local_addr().unwrap().port())
    };
    let d = dir();
    let json = d.path().join("d.jsonl");
    let o = monorange(&[
        "run",
        &fixture("udacity/test_video.mp4"),
        "--describe-every",
        "0.5",
        "--vlm",
        &refused,
        "--vlm-retries",
        "0",
        "--json",
        p(&json),
    ]);
    assert_eq!(json_lines(&json).len(), 38);
    assert!(
        stderr(&o).contains(&refused),
        "the model's failure is said: {}",
        stderr(&o)
    );
    assert!(!o.status.success(), "and the exit status says so");
    let o = monorange(&[
        "describe",
        &fixture("udacity/test1.jpg"),
        "--json",
        "--vlm",
        &refused,
        "--vlm-retries",
        "0",
    ]);
    assert_clear_failure(&o, &refused);
    let v: Value = serde_json::from_slice(&o.stdout).expect("the JSON is still printed");
    assert!(v["scene"]["objects"].as_array().unwrap().len() >= 2, "{v}");
    assert!(v["template_description"].is_string(), "{v}");
}

#[test]
fn negative_numbers_are_values_and_get_the_flags_own_message() {
    let video = fixture("udacity/test_video.mp4");
    let o = monorange(&["run", &video, "--track", "--ego-speed-kmh", "-50"]);
    assert_clear_failure(&o, "--ego-speed-kmh -50");
    let o = monorange(&["run", &video, "--conf", "-1"]);
    assert_clear_failure(&o, "--conf -1");
    assert!(!stderr(&o).contains("-- -1"), "{}", stderr(&o));
}

#[test]
fn a_non_onnx_model_gets_one_line() {
    let d = dir();
    let model = d.path().join("model.onnx");
    std::fs::write(&model, b"this is not a model").unwrap();
    for backend in ["openvino", "onnxruntime"] {
        let o = monorange(&[
            "run",
            &fixture("udacity/test1.jpg"),
            "--model",
            p(&model),
            "--backend",
            backend,
        ]);
        assert_clear_failure(&o, "model.onnx");
        assert_eq!(stderr(&o).lines().count(), 1, "{backend}: {}", stderr(&o));
    }
}

#[test]
fn messages_are_not_doubled() {
    let d = dir();
    let o = monorange(&["run", &fixture("udacity/test1.jpg"), "--json", p(d.path())]);
    let e = errors(&o).join("\n");
    assert!(!e.is_empty(), "{}", stderr(&o));
    assert_eq!(e.matches("os error").count(), 1, "{e}");
    let o = monorange(&["run", &fixture("udacity/test1.jpg"), "--out", "/proc/x.mp4"]);
    let e = errors(&o).join("\n");
    assert_eq!(e.matches("/proc/x.mp4").count(), 1, "{e}");
    let o = monorange(&[
        "run",
        &fixture("udacity/test_video.mp4"),
        "--track",
        "--ego-speed-csv",
        "/nonexist.csv",
    ]);
    assert_clear_failure(&o, "/nonexist.csv");
    assert!(!stderr(&o).contains("column :"), "{}", stderr(&o));
}

#[test]
fn bench_refuses_what_it_cannot_measure() {
    assert_clear_failure(&monorange(&["bench", "--backend", "cuda"]), "cuda");
    assert_clear_failure(
        &monorange(&["bench", "--backend", "onnxruntime", "--precision", "bf16"]),
        "bf16",
    );
    assert_clear_failure(&monorange(&["bench", "--iterations", "0"]), "iterations");
}

#[test]
fn calibrate_refuses_what_it_cannot_use() {
    let photo = fixture("udacity/test1.jpg");
    let o = monorange(&[
        "calibrate",
        "--focal-35mm",
        "29",
        "--resolution",
        "4032x3024",
        "--mount-height-m",
        "-1",
    ]);
    assert_clear_failure(&o, "--mount-height-m");
    let o = monorange(&[
        "calibrate",
        "--focal-35mm",
        "29",
        "--resolution",
        "1280x720",
        "--photo",
        &photo,
        "--distance-m",
        "10",
        "--object-width-m",
        "1.8",
    ]);
    assert_clear_failure(&o, "--photo");
    let o = monorange(&[
        "calibrate",
        "--photo",
        &photo,
        "--distance-m",
        "10",
        "--object-width-m",
        "1.8",
        "--box",
        "0,0,5000,300",
    ]);
    assert_clear_failure(&o, "5000");
}

#[test]
fn a_named_pipe_is_refused_instead_of_waited_on() {
    let d = dir();
    let fifo = d.path().join("pipe");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let o = monorange(&["run", p(&fifo)]);
    assert_clear_failure(&o, "pipe");
}

#[test]
fn a_folder_reads_webp_and_tiff_and_says_what_it_skipped() {
    let d = dir();
    let photo = image::open(fixture("udacity/test1.jpg")).unwrap();
    photo.save(d.path().join("a.webp")).unwrap();
    photo.save(d.path().join("b.tiff")).unwrap();
    std::fs::copy(fixture("udacity/test_video.mp4"), d.path().join("c.mp4")).unwrap();
    std::fs::create_dir(d.path().join("sub")).unwrap();
    let elsewhere = dir();
    let json = elsewhere.path().join("out.jsonl");
    let o = monorange(&["run", p(d.path()), "--json", p(&json)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(json_lines(&json).len(), 2);
    let err = stderr(&o);
    assert!(err.contains("c.mp4") && err.contains("sub"), "{err}");
}

#[test]
fn a_signal_finishes_the_frame_closes_the_outputs_and_ends_every_child() {
    let d = dir();
    let (video, json) = (d.path().join("cut.mp4"), d.path().join("cut.jsonl"));
    for signal in ["INT", "TERM"] {
        let child = Command::new(env!("CARGO_BIN_EXE_monorange"))
            .args([
                "run",
                &fixture("udacity/test_video.mp4"),
                "--realtime",
                "--out",
                p(&video),
            ])
            .args(["--json", p(&json)])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait for a few frames, then stop it (a real-time run lasts 1.5 s).
        while json_lines_if_any(&json) < 5 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let pid = child.id().to_string();
        assert!(Command::new("kill")
            .args([&format!("-{signal}"), &pid])
            .status()
            .unwrap()
            .success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(!o.status.success(), "{signal}: {err}");
        assert!(err.contains("stopped by"), "{signal}: {err}");
        assert!(err.contains("frame(s)"), "the summary is printed: {err}");
        let lines = json_lines(&json);
        assert!(lines.len() < 38, "{signal}: stopped early");
        assert_eq!(
            count_video_frames(&video),
            lines.len() as u64,
            "{signal}: the video is playable and complete"
        );
        // No ffmpeg of this run is left.
        let ps = Command::new("ps").args(["-eo", "args"]).output().unwrap();
        let left = String::from_utf8_lossy(&ps.stdout)
            .lines()
            .filter(|l| l.contains("ffmpeg") && l.contains(p(&video)))
            .count();
        assert_eq!(left, 0, "{signal}");
        let _ = std::fs::remove_file(&json);
    }
}

fn json_lines_if_any(path: &Path) -> usize {
    std::fs::read_to_string(path).map(|t| t.lines().count()).unwrap_or(0)
}
