//! Work a token holder can multiply is bounded: images of any shape run on the few
//! network inputs compiled at start, and an image's decoding is bounded by the
//! memory it takes, not by its pixels alone.

use std::path::{Path, PathBuf};
use std::process::Command;

use super::{post, spawn, Server};
use crate::common::fixture;

fn start_with_cache(cache: &Path, args: &[&str]) -> Server {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_monorange"));
    cmd.args(["serve", "--bind", "127.0.0.1:0"])
        .args(args)
        .env("MONORANGE_CACHE", cache)
        .env_remove("MONORANGE_TOKEN");
    spawn(cmd)
}

/// Every file under `dir` with its size, sorted.
fn files_under(dir: &Path) -> Vec<(PathBuf, u64)> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for entry in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let meta = entry.metadata().unwrap();
            if meta.is_dir() {
                todo.push(entry.path());
            } else {
                out.push((entry.path(), meta.len()));
            }
        }
    }
    out.sort();
    out
}

/// The road photo resized to `w`x`h`, as a JPEG.
fn photo_of(w: u32, h: u32) -> Vec<u8> {
    let photo = image::open(fixture("udacity/test1.jpg")).unwrap();
    let resized = photo.resize_exact(w, h, image::imageops::FilterType::Triangle);
    let mut out = std::io::Cursor::new(Vec::new());
    resized.to_rgb8().write_to(&mut out, image::ImageFormat::Jpeg).unwrap();
    out.into_inner()
}

#[test]
fn images_of_every_shape_run_on_the_inputs_compiled_at_start() {
    let cache = tempfile::tempdir().unwrap();
    let server = start_with_cache(cache.path(), &["--workers", "1"]);
    let at_start = files_under(cache.path());
    assert!(!at_start.is_empty(), "the rewritten model is cached at start");
    let url = format!("{}/v1/measure", server.url);
    let shapes = [
        (1280, 720),
        (640, 480),
        (480, 640),
        (1242, 375),
        (1080, 1920),
        (500, 500),
        (1600, 900),
    ];
    for round in 0..2 {
        for &(w, h) in &shapes {
            let (status, answer, _) = post(&url, &photo_of(w, h));
            assert_eq!(status, 200, "{w}x{h}, round {round}: {answer}");
            assert_eq!(
                (answer["width"].as_u64(), answer["height"].as_u64()),
                (Some(u64::from(w)), Some(u64::from(h))),
                "boxes and sizes are the image's own: {answer}"
            );
        }
    }
    // No request rewrote or compiled a model: the cache is as the start left it.
    assert_eq!(
        files_under(cache.path()),
        at_start,
        "a request added to the model cache"
    );
}

/// A 16-bit RGBA PNG of `side`x`side` pixels of one colour: a small file.
fn deep_png(side: u32) -> Vec<u8> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    let row = [0x12u8, 0x34, 0x56, 0x78, 0x9A, 0xBC, 0xFF, 0xFF].repeat(side as usize);
    let pixels = row.repeat(side as usize);
    image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        image::codecs::png::CompressionType::Default,
        image::codecs::png::FilterType::Up,
    )
    .write_image(&pixels, side, side, image::ExtendedColorType::Rgba16)
    .unwrap();
    out
}

#[test]
fn a_deep_image_within_the_pixel_bound_is_refused_by_the_memory_it_would_take() {
    let cache = tempfile::tempdir().unwrap();
    let server = start_with_cache(cache.path(), &["--workers", "1"]);
    // 6000x6000 is within the 40-megapixel bound; at 8 bytes a pixel it would take
    // 275 MiB to decode and 103 MiB more for its 8-bit copy.
    let png = deep_png(6000);
    assert!(png.len() < 8 << 20, "{} bytes", png.len());
    let before_mb = server.peak_rss_mb();
    let (status, answer, _) = post(&format!("{}/v1/measure", server.url), &png);
    assert_eq!(
        (status, answer["error"].as_str()),
        (400, Some("not_an_image")),
        "{answer}"
    );
    let detail = answer["detail"].as_str().unwrap_or_default();
    assert!(detail.contains("6000x6000") && detail.contains("MiB"), "{detail}");
    let grown_mb = server.peak_rss_mb() - before_mb;
    assert!(
        grown_mb < 100.0,
        "refused from its header, yet the peak grew {grown_mb:.0} MiB"
    );
    // The server goes on measuring.
    let (status, answer, _) = post(&format!("{}/v1/measure", server.url), &photo_of(1280, 720));
    assert_eq!(status, 200, "{answer}");
}
