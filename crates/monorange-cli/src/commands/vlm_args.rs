//! The vision-language model flags shared by `describe` and `run`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::Args;
use monorange::describe::prompt::DEFAULT_TEMPLATE;
use monorange::describe::vlm::API_KEY_ENV;
use monorange::describe::{VlmClient, VlmConfig, WireFormat};

#[derive(Args, Debug, Clone)]
pub struct VlmArgs {
    /// Base URL of a vision-language model server: http://localhost:11434 (Ollama),
    /// http://localhost:8080 or http://localhost:8080/v1 (OpenAI-compatible). The API
    /// key, if the server needs one, is read from MONORANGE_VLM_API_KEY.
    #[arg(long, value_name = "URL")]
    pub vlm: Option<String>,
    /// Wire format: ollama or openai.
    #[arg(long, value_name = "API", default_value = "ollama")]
    pub vlm_api: String,
    /// Model name on the server.
    #[arg(long, value_name = "NAME", default_value = "llava")]
    pub vlm_model: String,
    /// Give up on one request after this many seconds.
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    pub vlm_timeout_s: f64,
    /// Extra attempts after a connection failure, timeout or server error.
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub vlm_retries: u32,
    /// Prompt template file; `{objects}` becomes the list of detected objects with
    /// their distances, `{count}` their number [default: built in, see the README].
    #[arg(long, value_name = "FILE")]
    pub prompt: Option<PathBuf>,
}

impl VlmArgs {
    pub fn client(&self) -> anyhow::Result<Option<VlmClient>> {
        let Some(url) = &self.vlm else { return Ok(None) };
        let api = WireFormat::parse(&self.vlm_api)
            .with_context(|| format!("unknown --vlm-api '{}'; available: ollama, openai", self.vlm_api))?;
        anyhow::ensure!(
            self.vlm_timeout_s.is_finite() && self.vlm_timeout_s > 0.0,
            "--vlm-timeout-s {} must be positive",
            self.vlm_timeout_s
        );
        let mut config = VlmConfig::new(url, api, &self.vlm_model);
        config.timeout = Duration::from_secs_f64(self.vlm_timeout_s);
        config.retries = self.vlm_retries;
        if config.api_key.is_none()
            && api == WireFormat::OpenAi
            && !url.contains("localhost")
            && !url.contains("127.0.0.1")
        {
            eprintln!("monorange: note: no {API_KEY_ENV} set; a hosted service will refuse the request");
        }
        Ok(Some(VlmClient::new(config)?))
    }

    pub fn template(&self) -> anyhow::Result<String> {
        match &self.prompt {
            Some(p) => {
                std::fs::read_to_string(p).with_context(|| format!("{}: cannot read the prompt template", p.display()))
            }
            None => Ok(DEFAULT_TEMPLATE.to_string()),
        }
    }
}
