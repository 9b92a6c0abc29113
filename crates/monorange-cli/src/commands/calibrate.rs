//! `monorange calibrate`: a camera TOML from photos of a known object, or from lens specs.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::Args;
use monorange::mount::CAR_BOX_HEIGHT_M;
use monorange::tasks::{calibrate, CalibrationRequest};
use monorange::tasks::{LensSpec, WidthHeight};
use monorange::{BBox, Camera, Settings};

use crate::args::{settings, ConfigArgs, DetectorArgs, Flags};

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct CalibrateArgs {
    /// Photo of the reference object (repeatable; one --distance-m per photo).
    #[arg(long = "photo", value_name = "IMAGE")]
    pub photos: Vec<PathBuf>,
    /// Distance from the camera to the object in each photo, metres (repeatable).
    #[arg(long = "distance-m", value_name = "M")]
    pub distances_m: Vec<f64>,
    /// The object's box in each photo, x1,y1,x2,y2 in pixels (repeatable); without it
    /// the object is detected (the largest box of --class).
    #[arg(long = "box", value_name = "X1,Y1,X2,Y2")]
    pub boxes: Vec<String>,
    /// Real width of the object, metres (the second seed paper's method).
    #[arg(long, value_name = "M")]
    pub object_width_m: Option<f64>,
    /// Real height of the object, metres (steadier than width for vehicles seen at an angle).
    #[arg(long, value_name = "M", conflicts_with = "object_width_m")]
    pub object_height_m: Option<f64>,
    /// Detector class of the reference object, when it is detected.
    #[arg(long, default_value = "car")]
    pub class: String,
    /// The detector that finds the object or the drive's cars.
    #[command(flatten)]
    pub detector: DetectorArgs,
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Lens focal length in millimetres (with --sensor-mm and --resolution).
    #[arg(long, value_name = "MM", requires_all = ["sensor_mm", "resolution"])]
    pub focal_mm: Option<f64>,
    /// Sensor active area, WIDTHxHEIGHT in millimetres, e.g. 5.6x4.2.
    #[arg(long, value_name = "WxH")]
    pub sensor_mm: Option<String>,
    /// 35 mm-equivalent focal length (diagonal convention, as in EXIF), with --resolution.
    #[arg(
        long = "focal-35mm",
        value_name = "MM",
        requires = "resolution",
        conflicts_with = "focal_mm"
    )]
    pub focal_35mm: Option<f64>,
    /// Image resolution, WIDTHxHEIGHT in pixels, e.g. 4032x3024.
    #[arg(long, value_name = "WxH")]
    pub resolution: Option<String>,
    /// Height of the camera above the road, metres (used by the ground-plane estimator).
    #[arg(long, value_name = "M")]
    pub mount_height_m: Option<f64>,
    /// A drive with traffic (a video, or a folder of its frames): estimate the
    /// camera's height above the road and its pitch from the cars in it.
    #[arg(long, value_name = "FILE|DIR", conflicts_with_all = ["photos", "focal_mm", "focal_35mm"])]
    pub video: Option<PathBuf>,
    /// With --video: the camera's intrinsics (a camera TOML or KITTI calibration file).
    #[arg(long, value_name = "FILE", requires = "video", conflicts_with = "hfov")]
    pub camera: Option<PathBuf>,
    /// With --video and no --camera: the horizontal field of view, degrees [default: 65.5].
    #[arg(long, value_name = "DEG", requires = "video")]
    pub hfov: Option<f64>,
    /// With --video: the height of a typical car's detector box, metres [default: 1.45,
    /// KITTI's mean car height with yolov12n's boxes 5 % shorter than the cars].
    #[arg(long, value_name = "M", requires = "video")]
    pub car_height_m: Option<f64>,
    /// Write the camera TOML here instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// A flag's `WIDTHxHEIGHT` value.
fn dims(flag: &str, text: Option<&str>) -> anyhow::Result<WidthHeight> {
    let text = text.with_context(|| format!("{flag} WIDTHxHEIGHT is needed"))?;
    text.parse().map_err(|e: String| anyhow::anyhow!("{flag} {e}"))
}

impl CalibrateArgs {
    fn apply(&self, s: &mut Settings, f: &mut Flags) -> anyhow::Result<()> {
        self.detector.apply(s, f)?;
        flag!(f.set_path, s.camera.file, "camera", &self.camera);
        flag!(f.set, s.camera.hfov_deg, "hfov", &self.hfov);
        Ok(())
    }

    /// What the flags ask for, checked before anything is read.
    fn request(&self) -> anyhow::Result<CalibrationRequest> {
        if let Some(drive) = &self.video {
            let car_height_m = self.car_height_m.unwrap_or(CAR_BOX_HEIGHT_M);
            return Ok(CalibrationRequest::Drive {
                drive: drive.clone(),
                car_height_m,
            });
        }
        let lens = self.focal_mm.is_some() || self.focal_35mm.is_some();
        anyhow::ensure!(
            !lens || self.photos.is_empty(),
            "--photo and lens specifications are two ways to calibrate: give one of them"
        );
        let spec = match (self.focal_mm, self.focal_35mm) {
            (Some(focal_mm), _) => {
                let sensor = dims("--sensor-mm", self.sensor_mm.as_deref())?;
                LensSpec::Sensor {
                    focal_mm,
                    sensor_width_mm: sensor.width,
                    sensor_height_mm: sensor.height,
                }
            }
            (None, Some(focal_mm)) => LensSpec::Equivalent35mm { focal_mm },
            (None, None) if !self.photos.is_empty() => return self.photos_request(),
            (None, None) => bail!("say how to calibrate: --photo IMAGE --distance-m M --object-width-m M, or --focal-mm with --sensor-mm and --resolution, or --focal-35mm with --resolution, or --video DRIVE for the camera's height and pitch"),
        };
        let resolution = dims("--resolution", self.resolution.as_deref())?;
        let (width, height) = resolution.pixels().map_err(|e| anyhow::anyhow!("--resolution {e}"))?;
        Ok(CalibrationRequest::Lens { spec, width, height })
    }

    fn photos_request(&self) -> anyhow::Result<CalibrationRequest> {
        let boxes: Vec<BBox> = self
            .boxes
            .iter()
            .map(|b| b.parse().map_err(|e: String| anyhow::anyhow!("--box {e}")))
            .collect::<anyhow::Result<_>>()?;
        let size = (self.object_width_m, self.object_height_m);
        let request = CalibrationRequest::photos(&self.photos, &self.distances_m, &boxes, size, &self.class);
        let mut flags = Flags::default();
        flags.name("calibrate.object_size_m", "object-width-m or --object-height-m");
        flags.name("calibrate.distances_m", "distance-m");
        flags.name("calibrate.boxes", "box");
        request.map_err(|e| flags.explain(e))
    }
}

pub fn calibrate_command(args: CalibrateArgs) -> anyhow::Result<ExitCode> {
    let (settings, mut flags) = settings(args.config.config.as_deref(), |s, f| args.apply(s, f))?;
    if args.config.printed(&settings, &[]) {
        return Ok(ExitCode::SUCCESS);
    }
    let request = args.request()?;
    flags.note("detector.classes", "class", &args.class);
    flags.set_none("calibrate.mount_height_m", "mount-height-m", &args.mount_height_m);
    flags.set_none("calibrate.car_height_m", "car-height-m", &args.car_height_m);
    let c = calibrate(&settings, &request, args.mount_height_m).map_err(|e| flags.explain(e))?;
    for line in c.summary() {
        eprintln!("monorange: {line}");
    }
    write_camera(&c.camera, args.out.as_deref())
}

fn write_camera(camera: &Camera, out: Option<&std::path::Path>) -> anyhow::Result<ExitCode> {
    let toml = format!(
        "# Written by monorange calibrate; use it with --camera.\n{}",
        camera.to_toml()
    );
    match out {
        Some(path) => {
            std::fs::write(path, toml).with_context(|| format!("cannot write {}", path.display()))?;
            eprintln!("monorange: wrote {}", path.display());
        }
        None => print!("{toml}"),
    }
    Ok(ExitCode::SUCCESS)
}
