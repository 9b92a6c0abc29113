//! One question to a vision-language model about a scene, with its reply checked
//! against the measured distances.

use serde::Serialize;

use super::check::{check_distances, StatedDistance};
use super::scene::Scene;
use super::VlmClient;
use crate::error::Result;

/// The prompt, the reply, and the distances the reply states.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Answer {
    /// The prompt sent, with the measured objects filled in.
    pub prompt: String,
    /// The model's reply.
    pub reply: String,
    /// Every distance the reply states, checked against the measurements.
    pub stated_distances: Vec<StatedDistance>,
    /// Stated distances that no detected object has.
    pub unverified_distances: Vec<String>,
}

/// Asks `client` about the scene in `jpeg`; with `on_token`, the reply streams to it
/// as it is written.
pub fn ask(
    client: &VlmClient,
    prompt: String,
    jpeg: &[u8],
    scene: &Scene,
    on_token: Option<&mut dyn FnMut(&str)>,
) -> Result<Answer> {
    let reply = match on_token {
        Some(f) => client.describe_streaming(&prompt, jpeg, f)?,
        None => client.describe(&prompt, jpeg)?,
    };
    let stated_distances = check_distances(&reply, scene);
    let unverified_distances = stated_distances
        .iter()
        .filter(|d| !d.matches_measurement)
        .map(|d| d.text.clone())
        .collect();
    Ok(Answer {
        prompt,
        reply,
        stated_distances,
        unverified_distances,
    })
}
