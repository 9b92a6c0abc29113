//! The camera's mount a frame was measured with, and where it came from.

use serde::Serialize;

/// The camera's mount as self-calibration estimated it from the traffic so far;
/// the JSON `camera_mount`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CameraMount {
    /// Camera height above the road, metres.
    pub height_m: f64,
    /// One standard deviation of the height, metres.
    pub height_sd_m: f64,
    /// Downward pitch, degrees.
    pub pitch_deg: f64,
    /// One standard deviation of the pitch, degrees.
    pub pitch_sd_deg: f64,
    /// Car boxes the estimate came from.
    pub boxes: usize,
}

named_enum! {
    /// Where the camera's mount a frame was measured with came from; the JSON
    /// `camera_estimate.source`.
    pub enum EstimateSource("camera_estimate.source") {
        /// The camera file.
        Given = "given",
        /// The lane lines: their vanishing point and our lane's width.
        Lanes = "lanes",
        /// The traffic: the cars' boxes (`--self-calibrate`).
        Traffic = "traffic",
        /// The lanes and the traffic, each weighed by its uncertainty.
        Fused = "fused",
    }
}

/// The camera's mount a frame was measured with, and how well it is known; the
/// JSON `camera_estimate`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CameraEstimate {
    /// Camera height above the road, metres.
    pub height_m: f64,
    /// One standard deviation of the height, metres, where it is known.
    pub height_sigma_m: Option<f64>,
    /// Downward pitch, degrees.
    pub pitch_deg: f64,
    /// One standard deviation of the pitch, degrees, where it is known.
    pub pitch_sigma_deg: Option<f64>,
    /// The camera's axis turned right of the road's direction, degrees, where the
    /// lanes told it.
    pub yaw_deg: Option<f64>,
    /// The horizon's tilt, degrees, where it was read (not yet estimated: `null`).
    pub roll_deg: Option<f64>,
    /// Given, or from what the road showed.
    pub source: EstimateSource,
    /// Whether the scale is known well enough for what needs it (lane departure,
    /// our speed from the dashes): given, or an estimated height within
    /// [`SCALE_READY_SHARE`] and a pitch within [`SCALE_READY_PITCH_DEG`].
    pub scale_ready: bool,
}

/// The largest share of its height an estimated height's sigma may be for the
/// features that need the scale.
pub const SCALE_READY_SHARE: f64 = 0.12;
/// The largest pitch sigma for them, degrees.
pub const SCALE_READY_PITCH_DEG: f64 = 0.5;

impl CameraEstimate {
    /// An estimate from what the road showed, with `scale_ready` decided from its spreads.
    pub fn estimated(
        source: EstimateSource,
        (height_m, height_sigma_m): (f64, f64),
        (pitch_deg, pitch_sigma_deg): (f64, f64),
        yaw_deg: Option<f64>,
    ) -> CameraEstimate {
        CameraEstimate {
            height_m,
            height_sigma_m: Some(height_sigma_m),
            pitch_deg,
            pitch_sigma_deg: Some(pitch_sigma_deg),
            yaw_deg,
            roll_deg: None,
            source,
            scale_ready: height_sigma_m <= SCALE_READY_SHARE * height_m && pitch_sigma_deg <= SCALE_READY_PITCH_DEG,
        }
    }

    /// What a camera file gives, when it gives the height.
    pub fn given(camera: &crate::camera::Camera) -> Option<CameraEstimate> {
        Some(CameraEstimate {
            height_m: camera.mount_height_m?,
            height_sigma_m: camera.mount_height_sd_m,
            pitch_deg: camera.pitch_deg.unwrap_or(0.0),
            pitch_sigma_deg: camera.pitch_sd_deg,
            yaw_deg: None,
            roll_deg: None,
            source: EstimateSource::Given,
            scale_ready: true,
        })
    }

    /// The estimate as a camera file states it: centimetres and hundredths of a
    /// degree (finer than its own spread), the spreads in thousandths.
    pub fn for_camera_file(&self) -> CameraEstimate {
        let round = |v: f64, per: f64| (v * per).round() / per;
        CameraEstimate {
            height_m: round(self.height_m, 100.0),
            pitch_deg: round(self.pitch_deg, 100.0),
            height_sigma_m: self.height_sigma_m.map(|v| round(v, 1000.0)),
            pitch_sigma_deg: self.pitch_sigma_deg.map(|v| round(v, 1000.0)),
            ..*self
        }
    }

    /// Gives `camera` this height and pitch, with their spreads.
    pub fn apply(&self, camera: &mut crate::camera::Camera) {
        camera.mount_height_m = Some(self.height_m);
        camera.pitch_deg = Some(self.pitch_deg);
        camera.mount_height_sd_m = self.height_sigma_m;
        camera.pitch_sd_deg = self.pitch_sigma_deg;
    }
}
