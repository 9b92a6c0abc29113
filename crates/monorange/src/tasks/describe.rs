//! Describing one photo: measured by the pipeline, narrated by the template, and
//! asked of the vision-language model of the settings, with or without the distances.

use std::path::Path;

use crate::describe::prompt::{render, PLAIN_TEMPLATE};
use crate::describe::{ask, jpeg, narrate, Answer, Scene, VlmClient};
use crate::error::{Error, Result};
use crate::pipeline::{prompt_template, vlm_client, Pipeline};
use crate::settings::Settings;
use crate::source::{FrameSource, ImageFiles};

/// A photo measured and narrated, ready for the model's questions.
pub struct Photo {
    /// What was measured.
    pub scene: Scene,
    /// The template narrator's description.
    pub narration: String,
    client: Option<VlmClient>,
    template: String,
    jpeg: Vec<u8>,
}

impl Photo {
    /// Measures the photo at `image` with the settings' detector, camera and
    /// estimator; the model and prompt of the description settings are checked
    /// before the detector loads.
    pub fn measure(settings: &Settings, image: &Path) -> Result<Photo> {
        let client = vlm_client(&settings.describe)?;
        let template = prompt_template(&settings.describe)?;
        let frame = ImageFiles::new(vec![image.to_path_buf()])
            .next_frame()?
            .ok_or_else(|| Error::NotFound {
                path: image.to_path_buf(),
            })?;
        // The photo is described here, not in the pipeline's frame loop.
        let mut pipeline = Pipeline::builder(settings).without_descriptions().build()?;
        let (_, scene) = pipeline.scene(&frame)?;
        let narration = narrate(&scene);
        let jpeg = match client {
            Some(_) => jpeg(frame.image.rgb(), 85)?,
            None => Vec::new(),
        };
        Ok(Photo {
            scene,
            narration,
            client,
            template,
            jpeg,
        })
    }

    /// Whether the settings name a model to ask.
    pub fn has_model(&self) -> bool {
        self.client.is_some()
    }

    /// Asks the model about the photo, with the measured distances in the prompt or
    /// (for comparison) without; the reply streams to `on_piece` when given.
    pub fn ask(&self, with_distances: bool, on_piece: Option<&mut dyn FnMut(&str)>) -> Result<Answer> {
        let client = self
            .client
            .as_ref()
            .ok_or_else(|| Error::setting("describe.vlm", "no vision-language model to ask"))?;
        let prompt = match with_distances {
            true => render(&self.template, &self.scene),
            false => PLAIN_TEMPLATE.to_string(),
        };
        ask(client, prompt, &self.jpeg, &self.scene, on_piece)
    }
}
