//! What `monorange run INPUT --track --describe-every 2 --json OUT` does, from Rust.
use monorange::{Input, Pipeline, Settings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, json] = args.as_slice() else {
        return Err("usage: track_and_describe INPUT OUT.jsonl".into());
    };
    let mut settings = Settings::default();
    settings.tracking.enabled = true;
    settings.describe.every_s = Some(2.0);
    settings.output.json = Some(json.into());
    let mut pipeline = Pipeline::from_settings(&settings)?;
    let stats = pipeline.run(&[Input::from_path(input.as_ref())?], &mut |_| {})?;
    eprintln!(
        "{} frames, {} objects, {} with a distance",
        stats.frames, stats.objects, stats.objects_with_distance
    );
    Ok(())
}
