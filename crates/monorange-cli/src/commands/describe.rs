//! `monorange describe`: a distance-aware description of one photo, from the template
//! narrator or a vision-language model, with `--compare` for the model's description
//! without and with the measured distances.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use monorange::describe::prompt::{render, PLAIN_TEMPLATE};
use monorange::describe::{ask, jpeg, narrate, Answer};
use monorange::pipeline::{prompt_template, vlm_client};
use monorange::source::ImageFiles;
use monorange::{FrameSource, Pipeline, Settings};
use serde_json::json;

use crate::args::{known_inputs, settings, ConfigArgs, DetectorArgs, Flags, MeasureArgs, VlmArgs};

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

fn print_unverified(a: &Answer) {
    if !a.unverified_distances.is_empty() {
        println!(
            "(not measured: {} — the model stated distances no detected object has)",
            a.unverified_distances.join(", ")
        );
    }
}

pub fn describe(args: DescribeArgs) -> anyhow::Result<ExitCode> {
    let (settings, flags) = settings(args.config.config.as_deref(), |s, f| args.apply(s, f))?;
    if args.config.printed(&settings, &known_inputs(args.image.as_slice())) {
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
    let mut pipeline = Pipeline::builder(&settings)
        .without_descriptions()
        .build()
        .map_err(|e| flags.explain(e))?;
    let (_, scene) = pipeline.scene(&frame)?;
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
    let ask = |prompt: String| -> anyhow::Result<Answer> {
        let mut out = std::io::stdout();
        let mut print = |piece: &str| {
            let _ = out.write_all(piece.as_bytes());
            let _ = out.flush();
        };
        let a = ask(
            &client,
            prompt,
            &image,
            &scene,
            stream.then_some(&mut print as &mut dyn FnMut(&str)),
        )?;
        if stream {
            println!();
        }
        Ok(a)
    };
    let asked = (|| -> anyhow::Result<(Option<Answer>, Answer)> {
        let plain = if args.compare {
            if !args.json {
                println!("Without the distances:");
            }
            let a = ask(PLAIN_TEMPLATE.to_string())?;
            if !args.json {
                if !stream {
                    println!("{}", a.reply);
                }
                print_unverified(&a);
                println!("\nWith the measured distances:");
            }
            Some(a)
        } else {
            None
        };
        Ok((plain, ask(render(&template, &scene))?))
    })();
    let (plain, with) = match asked {
        Ok(answers) => answers,
        Err(e) => {
            // The measurements stand without the model: print them, then the error.
            if args.json {
                let out = json!({"scene": scene, "template_description": narration, "vlm_error": format!("{e:#}")});
                println!("{}", serde_json::to_string_pretty(&out)?);
            }
            return Err(e);
        }
    };
    if args.json {
        let mut out = json!({"scene": scene, "template_description": narration, "vlm": with});
        if let Some(p) = &plain {
            out["vlm_without_distances"] = serde_json::to_value(p)?;
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        if !stream {
            println!("{}", with.reply);
        }
        print_unverified(&with);
    }
    Ok(ExitCode::SUCCESS)
}
