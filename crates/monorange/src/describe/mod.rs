//! Scene descriptions with the measured distances: the template narrator (default,
//! no model needed) and vision-language models over HTTP (the second seed paper's
//! LLaVA, through Ollama or an OpenAI-compatible server), with a check that the
//! model's distances are ones that were measured.

pub(crate) mod ask;
pub(crate) mod check;
pub(crate) mod narrator;
pub(crate) mod prompt;
pub(crate) mod scene;
pub(crate) mod vlm;
pub(crate) mod worker;

pub use ask::{ask, Answer};
pub use check::{check_distances, StatedDistance};
pub use narrator::narrate;
pub use prompt::{render, DEFAULT_TEMPLATE, PLAIN_TEMPLATE};
pub use scene::{RangeBand, Scene, SceneObject, Side};
pub use vlm::{VlmClient, VlmConfig, WireFormat, API_KEY_ENV};

use crate::error::{Error, Result};
use crate::picture::RgbImage;

/// A frame as JPEG, for the model.
pub fn jpeg(image: &RgbImage, quality: u8) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality)
        .encode_image(image)
        .map_err(|e| Error::InvalidArgument(format!("cannot encode the frame as JPEG: {e}")))?;
    Ok(out)
}
