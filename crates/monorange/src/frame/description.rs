//! A frame's scene description, as its record carries it.

use serde::Serialize;

/// Who wrote a description; the JSON `description_source`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DescriptionSource {
    /// The built-in narrator.
    Template,
    /// A vision-language model.
    Vlm,
}

/// A scene description attached to a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameDescription {
    /// The description.
    pub text: String,
    /// Who wrote it.
    pub source: DescriptionSource,
    /// The frame it describes (a model's reply arrives some frames later).
    pub of_frame: u64,
    /// Why the template stood in, or what the model is doing.
    pub note: Option<String>,
    /// Distances in the model's text that match no measured object.
    pub unverified_distances: Vec<String>,
}
