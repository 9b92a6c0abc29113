//! Vision-language models over HTTP, in the two wire formats local servers speak:
//!
//! - **Ollama** `POST {base}/api/chat` with the image base64 in `messages[].images`;
//!   streaming replies are JSON lines with `message.content` pieces.
//! - **OpenAI-compatible** `POST {base}/v1/chat/completions` (llama.cpp server, vLLM,
//!   LM Studio, hosted services) with the image as an `image_url` data URI; streaming
//!   replies are server-sent events `data: {...}` with `choices[0].delta.content`,
//!   ending in `data: [DONE]`. A base URL that already ends in `/v1` is used as is.
//!
//! HTTP for local servers, HTTPS (rustls with the ring provider and the Mozilla root
//! certificates) for hosted ones; the API key comes from an environment variable,
//! never a flag. Connection failures, timeouts and 5xx answers are retried a bounded
//! number of times; other failures are reported at once.

use std::io::{BufRead, BufReader};
use std::time::Duration;

use base64::Engine as _;
use serde_json::{json, Value};

use crate::error::{Error, Result};

/// The environment variable holding the API key, sent as `Authorization: Bearer`.
pub const API_KEY_ENV: &str = "MONORANGE_VLM_API_KEY";

/// How long one request may take, seconds.
pub const DEFAULT_TIMEOUT_S: f64 = 60.0;

/// Extra attempts after a connection failure, timeout or 5xx answer.
pub const DEFAULT_RETRIES: u32 = 2;

/// The model asked for when none is named: LLaVA, the second seed paper's.
pub const DEFAULT_MODEL: &str = "llava";

named_enum! {
    /// How a vision-language model server is spoken to.
    #[derive(Default)]
    pub enum WireFormat("wire format") {
        /// Ollama's `/api/chat`.
        #[default]
        Ollama = "ollama",
        /// `/v1/chat/completions` (llama.cpp server, vLLM, LM Studio, hosted services).
        OpenAi = "openai",
    }
}

/// Where and how to reach a vision-language model.
#[derive(Debug, Clone)]
pub struct VlmConfig {
    /// Server base URL, such as `http://localhost:11434`.
    pub base_url: String,
    /// The wire format.
    pub api: WireFormat,
    /// The model's name on the server.
    pub model: String,
    /// Whole-request limit, including the model's thinking time.
    pub timeout: Duration,
    /// Extra attempts after a connection failure, timeout or 5xx answer.
    pub retries: u32,
    /// Sent as `Authorization: Bearer`, when set (never logged).
    pub api_key: Option<String>,
}

impl VlmConfig {
    /// A configuration with the default timeout and retries, and the API key from the environment.
    pub fn new(base_url: &str, api: WireFormat, model: &str) -> Self {
        VlmConfig {
            base_url: base_url.trim_end_matches('/').to_string(),
            api,
            model: model.to_string(),
            timeout: Duration::from_secs_f64(DEFAULT_TIMEOUT_S),
            retries: DEFAULT_RETRIES,
            api_key: std::env::var(API_KEY_ENV).ok().filter(|k| !k.is_empty()),
        }
    }

    /// The endpoint of the chat call.
    pub fn endpoint(&self) -> String {
        match self.api {
            WireFormat::Ollama => format!("{}/api/chat", self.base_url),
            WireFormat::OpenAi if self.base_url.ends_with("/v1") => format!("{}/chat/completions", self.base_url),
            WireFormat::OpenAi => format!("{}/v1/chat/completions", self.base_url),
        }
    }

    /// The request body for a prompt and a JPEG image.
    pub fn request_body(&self, prompt: &str, jpeg: &[u8], stream: bool) -> Value {
        let b64 = base64::engine::general_purpose::STANDARD.encode(jpeg);
        match self.api {
            WireFormat::Ollama => json!({
                "model": self.model,
                "stream": stream,
                "messages": [{"role": "user", "content": prompt, "images": [b64]}],
            }),
            WireFormat::OpenAi => json!({
                "model": self.model,
                "stream": stream,
                "messages": [{"role": "user", "content": [
                    {"type": "text", "text": prompt},
                    {"type": "image_url", "image_url": {"url": format!("data:image/jpeg;base64,{b64}")}},
                ]}],
            }),
        }
    }
}

/// Pulls the text out of one JSON reply (non-streaming) or one streamed chunk.
pub fn reply_text(api: WireFormat, v: &Value, streamed: bool) -> Option<String> {
    let s = match (api, streamed) {
        (WireFormat::Ollama, _) => v.pointer("/message/content"),
        (WireFormat::OpenAi, false) => v.pointer("/choices/0/message/content"),
        (WireFormat::OpenAi, true) => v.pointer("/choices/0/delta/content"),
    };
    s.and_then(Value::as_str).map(str::to_string)
}

/// A client for one server and model.
pub struct VlmClient {
    config: VlmConfig,
    agent: ureq::Agent,
}

/// Whether another attempt may help.
fn transient(e: &ureq::Error) -> bool {
    matches!(
        e,
        ureq::Error::Timeout(_) | ureq::Error::ConnectionFailed | ureq::Error::Io(_) | ureq::Error::HostNotFound
    )
}

impl VlmClient {
    /// A client for this configuration; a URL it cannot use is an error now.
    pub fn new(config: VlmConfig) -> Result<Self> {
        if !(config.base_url.starts_with("http://") || config.base_url.starts_with("https://")) {
            return Err(Error::InvalidArgument(format!(
                "{}: give the server's base URL, such as http://localhost:11434",
                config.base_url
            )));
        }
        // TLS needs a process-wide crypto provider; a second install is a harmless no-op.
        // ring rather than aws-lc-rs (rustls' default, which also offers post-quantum key
        // exchange) because aws-lc-rs needs a CMake build of a C library.
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .timeout_global(Some(config.timeout))
            .http_status_as_error(false)
            .build()
            .into();
        Ok(VlmClient { config, agent })
    }

    /// The configuration.
    pub fn config(&self) -> &VlmConfig {
        &self.config
    }

    fn fail(&self, reason: String) -> Error {
        Error::Vlm {
            url: self.config.endpoint(),
            reason,
        }
    }

    /// Sends the prompt and image and returns the model's text.
    pub fn describe(&self, prompt: &str, jpeg: &[u8]) -> Result<String> {
        self.run(prompt, jpeg, false, &mut |_| {})
    }

    /// The same, streamed: each piece of the reply goes to `on_token` as it arrives.
    pub fn describe_streaming(&self, prompt: &str, jpeg: &[u8], on_token: &mut dyn FnMut(&str)) -> Result<String> {
        self.run(prompt, jpeg, true, on_token)
    }

    fn run(&self, prompt: &str, jpeg: &[u8], stream: bool, on_token: &mut dyn FnMut(&str)) -> Result<String> {
        let body = self.config.request_body(prompt, jpeg, stream);
        let mut attempt = 0;
        let mut earlier: Vec<String> = Vec::new();
        loop {
            match self.attempt(&body, stream, on_token) {
                Ok(text) => return Ok(text),
                Err((e, retry)) if retry && attempt < self.config.retries => {
                    attempt += 1;
                    earlier.push(e.to_string());
                    std::thread::sleep(Duration::from_millis(200 * u64::from(attempt)));
                }
                // The last failure, and how the earlier tries failed when that differs.
                Err((e, _)) => {
                    let last = e.to_string();
                    earlier.retain(|r| *r != last);
                    return Err(match earlier.first() {
                        Some(first) if attempt > 0 => self.fail(format!(
                            "{} (after {attempt} retr{}; first: {first})",
                            strip_url(&last, &self.config.endpoint()),
                            if attempt == 1 { "y" } else { "ies" }
                        )),
                        _ => e,
                    });
                }
            }
        }
    }

    /// One request; the error says whether a retry may help.
    fn attempt(
        &self,
        body: &Value,
        stream: bool,
        on_token: &mut dyn FnMut(&str),
    ) -> std::result::Result<String, (Error, bool)> {
        let mut request = self
            .agent
            .post(&self.config.endpoint())
            .header("Content-Type", "application/json");
        if let Some(key) = &self.config.api_key {
            request = request.header("Authorization", &format!("Bearer {key}"));
        }
        let mut response = request.send_json(body).map_err(|e| {
            let retry = transient(&e);
            (self.fail(e.to_string()), retry)
        })?;
        let status = response.status().as_u16();
        if status >= 400 {
            let text = response.body_mut().read_to_string().unwrap_or_default();
            let detail: String = text.chars().take(300).collect();
            return Err((self.fail(format!("HTTP {status}: {detail}")), status >= 500));
        }
        match stream {
            false => {
                let text = response
                    .body_mut()
                    .read_to_string()
                    .map_err(|e| (self.fail(format!("reading the reply: {e}")), transient(&e)))?;
                let v: Value = serde_json::from_str(&text).map_err(|e| {
                    (
                        self.fail(format!(
                            "the reply is not JSON ({e}): {}",
                            text.chars().take(200).collect::<String>()
                        )),
                        false,
                    )
                })?;
                reply_text(self.config.api, &v, false).ok_or_else(|| {
                    (
                        self.fail(format!(
                            "no text in the reply: {}",
                            text.chars().take(200).collect::<String>()
                        )),
                        false,
                    )
                })
            }
            true => self.read_stream(response.body_mut().as_reader(), on_token),
        }
    }

    fn read_stream(
        &self,
        reader: impl std::io::Read,
        on_token: &mut dyn FnMut(&str),
    ) -> std::result::Result<String, (Error, bool)> {
        let mut text = String::new();
        for line in BufReader::new(reader).lines() {
            let line = line.map_err(|e| (self.fail(format!("the stream broke off: {e}")), false))?;
            let line = line.trim();
            let payload = match self.config.api {
                WireFormat::Ollama => line,
                WireFormat::OpenAi => match line.strip_prefix("data:") {
                    Some(p) => p.trim(),
                    None => continue,
                },
            };
            if payload.is_empty() {
                continue;
            }
            if payload == "[DONE]" {
                break;
            }
            let v: Value = serde_json::from_str(payload).map_err(|e| {
                (
                    self.fail(format!("a streamed chunk is not JSON ({e}): {payload}")),
                    false,
                )
            })?;
            if let Some(piece) = reply_text(self.config.api, &v, true) {
                on_token(&piece);
                text.push_str(&piece);
            }
            if v.get("done").and_then(Value::as_bool) == Some(true) {
                break;
            }
        }
        Ok(text)
    }
}

/// A failure's text without the "model at URL: " it already carries.
fn strip_url(text: &str, url: &str) -> String {
    let prefix = format!("vision-language model at {url}: ");
    text.strip_prefix(&prefix).unwrap_or(text).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn client(api: WireFormat) -> VlmClient {
        VlmClient::new(VlmConfig::new("http://127.0.0.1:9", api, "llava")).unwrap()
    }

    proptest::proptest! {
        #[test]
        fn fuzz_model_replies_never_panic(text in crate::fuzz::text_like(&[
            r#"{"message": {"role": "assistant", "content": "Two cars, 15.1 m and 18.9 m away."}, "done": true}"#,
            r#"{"choices": [{"message": {"role": "assistant", "content": "A car 12 metres ahead."}}]}"#,
            "{\"message\": {\"content\": \"Two \"}, \"done\": false}\n{\"message\": {\"content\": \"cars\"}, \"done\": true}\n",
            "data: {\"choices\": [{\"delta\": {\"content\": \"A car\"}}]}\n\ndata: [DONE]\n\n",
        ])) {
            for api in [WireFormat::Ollama, WireFormat::OpenAi] {
                if let Ok(v) = serde_json::from_str::<Value>(&text) {
                    let _ = reply_text(api, &v, false);
                    let _ = reply_text(api, &v, true);
                }
                let mut pieces = 0usize;
                match client(api).read_stream(text.as_bytes(), &mut |_| pieces += 1) {
                    Ok(reply) => proptest::prop_assert!(pieces <= text.len() + 1 && reply.len() <= text.len()),
                    Err((e, _)) => proptest::prop_assert!(e.to_string().contains("127.0.0.1:9"), "{}", e),
                }
            }
        }
    }

    #[test]
    fn endpoints_and_bodies_follow_each_wire_format() {
        let o = VlmConfig::new("http://localhost:11434/", WireFormat::Ollama, "llava");
        assert_eq!(o.endpoint(), "http://localhost:11434/api/chat");
        let body = o.request_body("hi", b"\xff\xd8jpeg", false);
        assert_eq!(body["messages"][0]["images"][0], "/9hqcGVn");
        let a = VlmConfig::new("http://localhost:8080", WireFormat::OpenAi, "llava");
        let b = VlmConfig::new("http://localhost:8080/v1", WireFormat::OpenAi, "llava");
        assert_eq!(a.endpoint(), "http://localhost:8080/v1/chat/completions");
        assert_eq!(a.endpoint(), b.endpoint());
        let body = a.request_body("hi", b"\xff\xd8jpeg", true);
        assert_eq!(
            body["messages"][0]["content"][1]["image_url"]["url"],
            "data:image/jpeg;base64,/9hqcGVn"
        );
        assert_eq!(body["stream"], true);
    }
}
