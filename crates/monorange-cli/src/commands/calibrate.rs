//! `monorange calibrate`: a camera TOML from photos of a known object, or from lens specs.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::Args;
use monorange::camera::DEFAULT_HFOV_DEG;
use monorange::fit::calibrate::{
    calibrate_from_photos, camera_from_lens, Extent, LensSpec, ReferencePhoto, WidthHeight,
};
use monorange::fit::mount::{collect_traffic, estimate_mount, CAR_BOX_HEIGHT_M, MIN_CAR_SCORE};
use monorange::pipeline::load_detector;
use monorange::settings::DetectorSettings;
use monorange::Input;
use monorange::{BBox, Camera, Detector};

use crate::args::Flags;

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
    /// Detector model (ONNX) for finding the object. Default: the installed yolov12n.onnx.
    #[arg(long)]
    pub model: Option<PathBuf>,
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

fn resolution(args: &CalibrateArgs) -> anyhow::Result<(u32, u32)> {
    let r = dims("--resolution", args.resolution.as_deref())?;
    r.pixels().map_err(|e| anyhow::anyhow!("--resolution {e}"))
}

pub fn calibrate(args: CalibrateArgs) -> anyhow::Result<ExitCode> {
    if let Some(h) = args.mount_height_m {
        anyhow::ensure!(
            h.is_finite() && h > 0.0,
            "--mount-height-m {h}: the camera's height above the road must be positive metres"
        );
    }
    if let Some(video) = &args.video {
        let camera = from_traffic(&args, video)?;
        return write_camera(&camera, args.out.as_deref());
    }
    let lens = args.focal_mm.is_some() || args.focal_35mm.is_some();
    anyhow::ensure!(
        !lens || args.photos.is_empty(),
        "--photo and lens specifications are two ways to calibrate: give one of them"
    );
    let mut camera = if let Some(focal_mm) = args.focal_mm {
        let sensor = dims("--sensor-mm", args.sensor_mm.as_deref())?;
        let (w, h) = resolution(&args)?;
        let spec = LensSpec::Sensor {
            focal_mm,
            sensor_width_mm: sensor.width,
            sensor_height_mm: sensor.height,
        };
        camera_from_lens(spec, w, h)?
    } else if let Some(focal_mm) = args.focal_35mm {
        let (w, h) = resolution(&args)?;
        camera_from_lens(LensSpec::Equivalent35mm { focal_mm }, w, h)?
    } else if !args.photos.is_empty() {
        from_photos(&args)?
    } else {
        bail!("say how to calibrate: --photo IMAGE --distance-m M --object-width-m M, or --focal-mm with --sensor-mm and --resolution, or --focal-35mm with --resolution, or --video DRIVE for the camera's height and pitch");
    };
    camera.mount_height_m = args.mount_height_m.or(camera.mount_height_m);
    eprintln!(
        "monorange: fx = {:.1} px, fy = {:.1} px, principal point ({:.1}, {:.1}), {}x{}, horizontal field of view {:.1} degrees",
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy,
        camera.width,
        camera.height,
        camera.hfov_deg()
    );
    write_camera(&camera, args.out.as_deref())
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

/// Height above the road and pitch from the cars of a drive, on the intrinsics of
/// a camera file or a field of view.
fn from_traffic(args: &CalibrateArgs, video: &std::path::Path) -> anyhow::Result<Camera> {
    // Every flag is checked before the drive is read: detection takes a while.
    let car_height_m = args.car_height_m.unwrap_or(CAR_BOX_HEIGHT_M);
    anyhow::ensure!(
        car_height_m.is_finite() && car_height_m > 0.5 && car_height_m < 3.0,
        "--car-height-m {car_height_m}: a car's box height in metres, between 0.5 and 3"
    );
    let hfov_deg = args.hfov.unwrap_or(DEFAULT_HFOV_DEG);
    let camera_file = match &args.camera {
        Some(path) => Some(Camera::from_file(path)?),
        None => {
            monorange::camera::check_hfov_deg(hfov_deg)?;
            None
        }
    };
    let input = Input::from_path(video)?;
    let mut source = input.open()?;
    let detector_settings = DetectorSettings {
        model: args.model.clone(),
        classes: vec!["car".into()],
        ..DetectorSettings::default()
    };
    let mut detector = load_detector(&detector_settings)?;
    let traffic = collect_traffic(&mut detector, source.as_mut(), MIN_CAR_SCORE)?;
    anyhow::ensure!(traffic.frames_read > 0, "{}: no frames", video.display());
    let mut camera = match camera_file {
        Some(c) => c.for_image_size(traffic.width, traffic.height),
        None => Camera::from_hfov(traffic.width, traffic.height, hfov_deg)?,
    };
    let e = estimate_mount(&traffic.boxes, &camera, car_height_m)
        .with_context(|| format!("{}: cannot calibrate the camera's height and pitch", video.display()))?;
    eprintln!(
        "monorange: {} car boxes in {} of {} frames: camera {:.2} m above the road (± {:.2}), pitch {:.2} degrees down (± {:.2}), horizon at row {:.0}",
        e.boxes_used,
        e.frames_used,
        traffic.frames_detected,
        e.mount_height_m,
        e.mount_height_sd_m,
        e.pitch_deg,
        e.pitch_sd_deg,
        e.horizon_row_px
    );
    camera.mount_height_m = Some((e.mount_height_m * 100.0).round() / 100.0);
    camera.pitch_deg = Some((e.pitch_deg * 100.0).round() / 100.0);
    Ok(camera)
}

fn from_photos(args: &CalibrateArgs) -> anyhow::Result<Camera> {
    let (size_m, extent) = match (args.object_width_m, args.object_height_m) {
        (Some(w), None) => (w, Extent::Width),
        (None, Some(h)) => (h, Extent::Height),
        _ => bail!("give the reference object's real size: --object-width-m M or --object-height-m M"),
    };
    anyhow::ensure!(
        args.distances_m.len() == args.photos.len(),
        "{} photo(s) but {} --distance-m value(s): give one distance per photo",
        args.photos.len(),
        args.distances_m.len()
    );
    anyhow::ensure!(
        args.boxes.is_empty() || args.boxes.len() == args.photos.len(),
        "{} photo(s) but {} --box value(s): give one box per photo, or none to detect the object",
        args.photos.len(),
        args.boxes.len()
    );
    let boxes: Vec<BBox> = args
        .boxes
        .iter()
        .map(|b| b.parse().map_err(|e: String| anyhow::anyhow!("--box {e}")))
        .collect::<anyhow::Result<_>>()?;
    let photos: Vec<ReferencePhoto> = args
        .photos
        .iter()
        .zip(&args.distances_m)
        .enumerate()
        .map(|(i, (path, &distance_m))| ReferencePhoto {
            path: path.clone(),
            distance_m,
            bbox: boxes.get(i).copied(),
        })
        .collect();
    let detector_settings = DetectorSettings {
        model: args.model.clone(),
        classes: vec![args.class.clone()],
        ..DetectorSettings::default()
    };
    let mut load = || load_detector(&detector_settings).map(|d| Box::new(d) as Box<dyn Detector>);
    let mut flags = Flags::default();
    flags.note("detector.classes", "class", &args.class);
    let c = calibrate_from_photos(&photos, size_m, extent, &args.class, &mut load).map_err(|e| flags.explain(e))?;
    for m in &c.photos {
        let b = m.bbox;
        eprintln!(
            "monorange: {}: box [{:.0}, {:.0}, {:.0}, {:.0}], {:.1} px at {} m -> focal {:.1} px",
            m.path.display(),
            b.x1,
            b.y1,
            b.x2,
            b.y2,
            m.object.size_px,
            m.object.distance_m,
            m.object.focal_px()
        );
    }
    if c.estimate.max_deviation > 0.1 {
        eprintln!(
            "monorange: warning: the photos disagree by up to {:.0}% from the median; check the distances and boxes",
            100.0 * c.estimate.max_deviation
        );
    }
    Ok(c.camera)
}
