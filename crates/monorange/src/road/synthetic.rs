//! Roads with known truth, drawn for a known camera: lanes straight or on a circle,
//! seen from a camera off the lane's centre or turned across it (a lane change),
//! with solid and dashed white and yellow paint, noise, shadows and cars.

use crate::camera::Camera;
use crate::frame::LineKind;
use crate::geometry::BBox;
use crate::picture::RgbImage;

/// A painted line: its offset from our lane's centre across the road (metres,
/// right positive), how it is painted, and whether it is yellow.
#[derive(Debug, Clone, Copy)]
pub struct Paint {
    pub offset_m: f64,
    pub kind: LineKind,
    pub yellow: bool,
}

/// A car on the road: its offset from our lane's centre and how far ahead.
#[derive(Debug, Clone, Copy)]
pub struct Car {
    pub offset_m: f64,
    pub z_m: f64,
}

/// One view of a road.
#[derive(Debug, Clone)]
pub struct Road {
    pub camera: Camera,
    /// Radius of the bend, metres: positive to the right, `None` straight.
    pub radius_m: Option<f64>,
    /// How far the camera is right of our lane's centre, metres.
    pub ego_offset_m: f64,
    /// The camera's axis turned to the right of the lane's direction, radians (the
    /// lines then run to the left ahead).
    pub heading_rad: f64,
    pub lines: Vec<Paint>,
    /// How far along the road the dashes have moved, metres.
    pub travelled_m: f64,
    /// Stretches of road ahead in shadow, metres.
    pub shadows: Vec<(f64, f64)>,
    pub cars: Vec<Car>,
    /// Grey levels of noise either way.
    pub noise: u8,
    pub seed: u64,
}

/// Dashes: 3 m of paint every 12 m (US highways).
const DASH_M: f64 = 3.0;
const DASH_PERIOD_M: f64 = 12.0;
const LINE_HALF_WIDTH_M: f64 = 0.075;

impl Road {
    /// A 1280x720 camera of 65.5 degrees, 1.3 m up, pitched 1 degree down, over a
    /// straight road of 3.6 m lanes: dashed white on our left, solid white on our
    /// right, the next lanes' outer boundaries solid.
    pub fn straight() -> Road {
        let mut camera = Camera::from_hfov(1280, 720, 65.5).unwrap();
        camera.mount_height_m = Some(1.3);
        camera.pitch_deg = Some(1.0);
        let line = |offset_m, kind| Paint {
            offset_m,
            kind,
            yellow: false,
        };
        Road {
            camera,
            radius_m: None,
            ego_offset_m: 0.0,
            heading_rad: 0.0,
            lines: vec![
                line(-5.4, LineKind::Solid),
                line(-1.8, LineKind::Dashed),
                line(1.8, LineKind::Solid),
                line(5.4, LineKind::Dashed),
            ],
            travelled_m: 0.0,
            shadows: Vec::new(),
            cars: Vec::new(),
            noise: 10,
            seed: 1,
        }
    }

    /// Where a line `offset_m` from our lane's centre is at `z_m` ahead: metres right
    /// of the camera (the truth a finder is measured against).
    pub fn x_at(&self, offset_m: f64, z_m: f64) -> f64 {
        match self.radius_m {
            // A circle about the bend's centre, `r` right of our lane's centre: the
            // line `offset_m` from that centre has radius `r - offset_m`.
            Some(r) => {
                let centre_x = r - self.ego_offset_m;
                let root = ((r - offset_m).powi(2) - z_m * z_m).max(0.0).sqrt();
                centre_x - r.signum() * root - z_m * self.heading_rad.tan()
            }
            None => (offset_m - self.ego_offset_m) / self.heading_rad.cos() - z_m * self.heading_rad.tan(),
        }
    }

    /// The cars' boxes as a detector would give them, with their true place `(x, z)`.
    pub fn car_boxes(&self) -> Vec<(BBox, f64, f64)> {
        let c = &self.camera;
        self.cars
            .iter()
            .filter_map(|car| {
                let x = self.x_at(car.offset_m, car.z_m);
                let [u1, v] = c.road_pixel(x - 0.9, car.z_m)?;
                let [u2, _] = c.road_pixel(x + 0.9, car.z_m)?;
                let top = v - 1.5 * c.fy / car.z_m;
                Some((BBox::new(u1 as f32, top as f32, u2 as f32, v as f32), x, car.z_m))
            })
            .collect()
    }

    /// The picture.
    pub fn render(&self) -> RgbImage {
        let c = &self.camera;
        let boxes = self.car_boxes();
        let mut state = self
            .seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut noise = move |amp: u8| -> i16 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            if amp == 0 {
                return 0;
            }
            ((state >> 33) % (2 * u64::from(amp) + 1)) as i16 - i16::from(amp)
        };
        RgbImage::from_fn(c.width, c.height, |u, v| {
            let (uf, vf) = (f64::from(u) + 0.5, f64::from(v) + 0.5);
            let n = noise(self.noise);
            if boxes
                .iter()
                .any(|(b, _, _)| super::marking::inside(b, uf as f32, vf as f32))
            {
                // A dark car with a lighter roof line.
                let g = (55 + n).clamp(0, 255) as u8;
                return image::Rgb([g, g, g]);
            }
            let Some(p) = c.ground_point(uf, vf, 0.002) else {
                let g = (170 + n).clamp(0, 255) as u8;
                return image::Rgb([g, g, g + 20]);
            };
            let mut rgb = [100.0f64, 100.0, 102.0];
            for line in &self.lines {
                if (p.x_m - self.x_at(line.offset_m, p.z_m)).abs() > LINE_HALF_WIDTH_M {
                    continue;
                }
                let along = p.z_m + self.travelled_m;
                if line.kind == LineKind::Dashed && along.rem_euclid(DASH_PERIOD_M) >= DASH_M {
                    continue;
                }
                rgb = if line.yellow {
                    [215.0, 185.0, 60.0]
                } else {
                    [215.0, 215.0, 215.0]
                };
            }
            if self.shadows.iter().any(|(a, b)| p.z_m >= *a && p.z_m <= *b) {
                rgb = rgb.map(|x| x * 0.45);
            }
            image::Rgb(rgb.map(|x| (x as i16 + n).clamp(0, 255) as u8))
        })
    }
}
