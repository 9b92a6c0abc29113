//! `monorange describe`: a distance-aware description of one photo, from the template
//! narrator or a vision-language model, with `--compare` for the model's description
//! without and with the measured distances.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use monorange::describe::prompt::{render, PLAIN_TEMPLATE};
use monorange::describe::{check_distances, jpeg, narrate, Scene, StatedDistance, VlmClient};
use monorange::pipeline::{prompt_template, vlm_client};
use monorange::source::ImageFiles;
use monorange::{FrameSource, Pipeline, Settings};
use serde_json::json;

use crate::args::{settings, ConfigArgs, DetectorArgs, Flags, MeasureArgs, VlmArgs};

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct DescribeArgs {
    /// The photo to describe.
    #[arg(required_unless_present = "print_config")]
    pub image: Option<PathBuf>,
    #[command(flatten)]
    pub vlm: VlmArgs,
    /// Ask the model twice, without the distances and with them, and print both.
    #[arg(long, requires = "vlm")]
    pub compare: bool,
    /// Our own speed in km/h, for the following-distance advice.
    #[arg(long, value_name = "KMH")]
    pub ego_speed_kmh: Option<f64>,
    /// Stream the model's reply as it is written [default: when printing to a terminal].
    #[arg(long)]
    pub stream: bool,
    /// Print the scene, the prompt and the reply as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub detector: DetectorArgs,
    #[command(flatten)]
    pub measure: MeasureArgs,
    #[command(flatten)]
    pub config: ConfigArgs,
}

impl DescribeArgs {
    fn apply(&self, s: &mut Settings, f: &mut Flags) -> anyhow::Result<()> {
        self.detector.apply(s, f)?;
        self.measure.apply(s, f)?;
        self.vlm.apply(s, f)?;
        let kmh = &mut s.tracking.ego_speed_kmh;
        f.set_some(kmh, "tracking.ego_speed_kmh", "ego-speed-kmh", &self.ego_speed_kmh);
        Ok(())
    }
}

struct Asked {
    prompt: String,
    reply: String,
    stated: Vec<StatedDistance>,
}

fn ask(client: &VlmClient, prompt: String, jpeg: &[u8], scene: &Scene, stream: bool) -> anyhow::Result<Asked> {
    let reply = if stream {
        let mut out = std::io::stdout();
        let text = client.describe_streaming(&prompt, jpeg, &mut |piece| {
            let _ = out.write_all(piece.as_bytes());
            let _ = out.flush();
        })?;
        println!();
        text
    } else {
        client.describe(&prompt, jpeg)?
    };
    let stated = check_distances(&reply, scene);
    Ok(Asked { prompt, reply, stated })
}

fn report_unverified(asked: &Asked) {
    let invented: Vec<&str> = asked
        .stated
        .iter()
        .filter(|d| !d.matches_measurement)
        .map(|d| d.text.as_str())
        .collect();
    if !invented.is_empty() {
        println!(
            "(not measured: {} — the model stated distances no detected object has)",
            invented.join(", ")
        );
    }
}

pub fn describe(args: DescribeArgs) -> anyhow::Result<ExitCode> {
    let (settings, flags) = settings(args.config.config.as_deref(), |s, f| args.apply(s, f))?;
    if args.config.printed(&settings) {
        return Ok(ExitCode::SUCCESS);
    }
    VlmArgs::warn_missing_key(&settings);
    let client = vlm_client(&settings.describe).map_err(|e| flags.explain(e))?;
    let template = prompt_template(&settings.describe)?;
    let image = args.image.clone().context("give the photo to describe")?;
    let frame = ImageFiles::new(vec![image.clone()])
        .next_frame()?
        .with_context(|| format!("{}: no image", image.display()))?;
    // The photo is described here, not in the pipeline's frame loop.
    let mut measuring = settings.clone();
    measuring.describe = Default::default();
    let mut pipeline = Pipeline::from_settings(&measuring).map_err(|e| flags.explain(e))?;
    let result = pipeline.process(&frame)?;
    let camera = pipeline.camera_for(frame.width(), frame.height())?;
    let ego = settings.tracking.ego_speed_kmh.map(|k| k / 3.6);
    let scene = Scene::from_result(&result, &camera, ego, settings.tracking.lane_width_m);
    let narration = narrate(&scene);

    let Some(client) = client else {
        if args.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&json!({"scene": scene, "description": narration, "source": "template"}))?
            );
        } else {
            println!("{narration}");
        }
        return Ok(ExitCode::SUCCESS);
    };
    let image = jpeg(&frame.image, 85)?;
    let stream = !args.json && (args.stream || std::io::stdout().is_terminal());
    let plain = if args.compare {
        if !args.json {
            println!("Without the distances:");
        }
        let a = ask(&client, PLAIN_TEMPLATE.to_string(), &image, &scene, stream)?;
        if !args.json {
            if !stream {
                println!("{}", a.reply);
            }
            report_unverified(&a);
            println!("\nWith the measured distances:");
        }
        Some(a)
    } else {
        None
    };
    let with = ask(&client, render(&template, &scene), &image, &scene, stream)?;
    if args.json {
        let asked = |a: &Asked| {
            json!({
                "prompt": a.prompt,
                "reply": a.reply,
                "stated_distances": a.stated,
                "unverified_distances": a.stated.iter().filter(|d| !d.matches_measurement).map(|d| &d.text).collect::<Vec<_>>(),
            })
        };
        let mut out = json!({"scene": scene, "template_description": narration, "vlm": asked(&with)});
        if let Some(p) = &plain {
            out["vlm_without_distances"] = asked(p);
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        if !stream {
            println!("{}", with.reply);
        }
        report_unverified(&with);
    }
    Ok(ExitCode::SUCCESS)
}
