//! The default model with its head cut (`backend::head`), decoded here for its
//! candidates only, checked against the export's own decoding on ONNX Runtime at
//! the fitted 720p input (needs `scripts/setup`).
use super::decode::{decode, decode_heads, Candidate};
use super::layout::OutputLayout;
use super::letterbox::Letterboxer;
use crate::backend::{head, resize, Backend, OrtBackend, Tensor};
use crate::picture::Picture;

fn run(model: &[u8], path: &std::path::Path, input: &[f32]) -> Tensor {
    std::fs::write(path, model).unwrap();
    let mut backend = OrtBackend::load_default(path).expect("the model loads");
    let mut out = Tensor::default();
    backend.infer_at(input, (384, 640), &mut out).expect("inference runs");
    out
}

#[test]
fn the_cut_head_decodes_to_the_candidates_of_the_full_model() {
    let original = std::fs::read(crate::assets::default_model().expect("scripts/setup installs the default model"))
        .expect("the default model reads");
    let full = resize::resize(&original, 384, 640).unwrap();
    let cut = head::cut(&full).unwrap();
    assert!(cut.len() < full.len());
    let photo = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/udacity/test1.jpg");
    let frame = Picture::from(image::open(photo).unwrap().to_rgb8());
    let mut letterbox = Letterboxer::new(640, 384);
    letterbox.apply(&frame).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let a = run(&full, &dir.path().join("full.onnx"), &letterbox.tensor);
    let b = run(&cut, &dir.path().join("cut.onnx"), &letterbox.tensor);
    assert_eq!(a.shape, [1, 84, 5040]);
    assert_eq!(b.shape, [1, 144, 5040]);
    let all = |_: usize| true;
    let expected: Vec<Candidate> = decode(
        OutputLayout::ChannelsFirst { num_classes: 80 },
        &a.data,
        &a.shape,
        0.1,
        &all,
    )
    .unwrap();
    let got = decode_heads(&b.data, &b.shape, 80, (384, 640), 0.1, &all).unwrap();
    assert!(expected.len() >= 20, "{} candidates", expected.len());
    assert_eq!(got.len(), expected.len());
    for (g, e) in got.iter().zip(&expected) {
        assert_eq!(g.class_id, e.class_id);
        assert!((g.score - e.score).abs() < 1e-4, "{g:?} against {e:?}");
        let worst = [
            g.bbox.x1 - e.bbox.x1,
            g.bbox.y1 - e.bbox.y1,
            g.bbox.x2 - e.bbox.x2,
            g.bbox.y2 - e.bbox.y2,
        ]
        .map(f32::abs)
        .into_iter()
        .fold(0.0, f32::max);
        assert!(worst < 0.01, "{g:?} against {e:?}: {worst} px apart");
    }
}
