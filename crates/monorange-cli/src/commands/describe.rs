//! `monorange describe`: a distance-aware description of one photo, from the template
//! narrator or a vision-language model, with `--compare` for the model's description
//! without and with the measured distances.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use monorange::describe::Answer;
use monorange::tasks::Photo;
use monorange::Settings;
use serde_json::json;

use crate::args::{known_inputs, note_missing_key, settings, ConfigArgs, DetectorArgs, Flags, MeasureArgs, VlmArgs};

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
    note_missing_key(&settings);
    let image = args.image.clone().context("give the photo to describe")?;
    let photo = Photo::measure(&settings, &image).map_err(|e| flags.explain(e))?;
    let (scene, narration) = (&photo.scene, &photo.narration);
    if !photo.has_model() {
        if args.json {
            let out = json!({"scene": scene, "description": narration, "source": "template"});
            println!("{}", serde_json::to_string_pretty(&out)?);
        } else {
            println!("{narration}");
        }
        return Ok(ExitCode::SUCCESS);
    }
    let stream = !args.json && (args.stream || std::io::stdout().is_terminal());
    let ask = |with_distances: bool| -> anyhow::Result<Answer> {
        let mut out = std::io::stdout();
        let mut print = |piece: &str| {
            let _ = out.write_all(piece.as_bytes());
            let _ = out.flush();
        };
        let a = photo.ask(with_distances, stream.then_some(&mut print as &mut dyn FnMut(&str)))?;
        if stream {
            println!();
        }
        if !args.json && !stream {
            println!("{}", a.reply);
        }
        if !args.json {
            print_unverified(&a);
        }
        Ok(a)
    };
    let asked = (|| -> anyhow::Result<(Option<Answer>, Answer)> {
        let plain = if args.compare {
            if !args.json {
                println!("Without the distances:");
            }
            let a = ask(false)?;
            if !args.json {
                println!("\nWith the measured distances:");
            }
            Some(a)
        } else {
            None
        };
        Ok((plain, ask(true)?))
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
    }
    Ok(ExitCode::SUCCESS)
}
