//! The rewrite of the static default model for other input sizes, checked against the
//! model itself on ONNX Runtime (needs `scripts/setup`).
use super::resize;
use super::{Backend, OrtBackend, Tensor};

fn model_bytes() -> Vec<u8> {
    let path = crate::assets::default_model().expect("scripts/setup installs the default model");
    std::fs::read(path).expect("the default model reads")
}

fn run(model: &[u8], dir: &std::path::Path, name: &str, input: &[f32]) -> Tensor {
    let path = dir.join(name);
    std::fs::write(&path, model).unwrap();
    let mut backend = OrtBackend::load_default(&path).expect("the model loads");
    let mut out = Tensor::default();
    backend.infer(input, &mut out).expect("inference runs");
    out
}

/// A deterministic input with structure at every scale.
fn pattern(h: usize, w: usize) -> Vec<f32> {
    (0..3 * h * w)
        .map(|i| {
            let (c, y, x) = (i / (h * w), (i / w) % h, i % w);
            ((x * 7 + y * 13 + c * 31) % 97) as f32 / 96.0
        })
        .collect()
}

#[test]
fn the_rewrite_at_the_models_own_size_gives_identical_outputs() {
    let original = model_bytes();
    let rewritten = resize::resize(&original, 640, 640).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let input = pattern(640, 640);
    let a = run(&original, dir.path(), "a.onnx", &input);
    let b = run(&rewritten, dir.path(), "b.onnx", &input);
    assert_eq!(a.shape, vec![1, 84, 8400]);
    assert_eq!(a.shape, b.shape);
    let max_diff = a
        .data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert_eq!(max_diff, 0.0, "outputs differ by up to {max_diff}");
}

#[test]
fn the_rewrite_runs_at_a_rectangular_size() {
    let rewritten = resize::resize(&model_bytes(), 384, 640).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = run(&rewritten, dir.path(), "r.onnx", &pattern(384, 640));
    assert_eq!(out.shape, vec![1, 84, 48 * 80 + 24 * 40 + 12 * 20]);
}
