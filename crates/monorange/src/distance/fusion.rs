//! Combining distance cues by their uncertainty. Each cue is a log-distance with a
//! one-sigma spread; independent cues combine by inverse-variance weighting in log
//! space, so the sharper cue wins where it is sharp (the road contact of a near
//! car, whose box height may be cut off) and the other where that one is blunt (the
//! same contact 40 m away, where a pixel is metres).

use super::ground::{contact_sd_m, road_contact, ContactNoise, FUSED_CUE_NOISE};
use crate::camera::Camera;
use crate::footprint::Footprint;
use crate::geometry::BBox;

/// One estimate of `ln(distance in metres)`, with its one-sigma spread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cue {
    /// ln(distance in metres).
    pub ln_m: f64,
    /// Its one-sigma spread.
    pub ln_sd: f64,
}

impl Cue {
    /// The distance, metres.
    pub fn meters(&self) -> f64 {
        self.ln_m.exp()
    }
}

/// The inverse-variance combination of independent cues; `None` when no cue has a
/// finite, positive spread.
pub fn fuse(cues: &[Cue]) -> Option<Cue> {
    let (mut sum_w, mut sum_wx) = (0.0, 0.0);
    for c in cues {
        if c.ln_sd.is_finite() && c.ln_sd > 0.0 && c.ln_m.is_finite() {
            let w = 1.0 / (c.ln_sd * c.ln_sd);
            sum_w += w;
            sum_wx += w * c.ln_m;
        }
    }
    (sum_w > 0.0).then(|| Cue {
        ln_m: sum_wx / sum_w,
        ln_sd: sum_w.sqrt().recip(),
    })
}

/// Relative uncertainty of a mount height stated without its own spread.
const MOUNT_SD_REL: f64 = 0.05;

/// The least relative uncertainty of a measured mount height: resampling a long
/// drive gives a spread of a centimetre, but the line's bias on a day's cars is a
/// few per cent on KITTI's training days.
const MIN_MEASURED_MOUNT_SD_REL: f64 = 0.05;

/// The least spread of a measured pitch, degrees: resampling gives hundredths of a
/// degree, but a day's horizon from its cars is off by more. Held out by recording
/// day (self-calibrated), a lower floor bought vans with cars and a higher one gave
/// up the vans' gain.
const MIN_MEASURED_PITCH_SD_DEG: f64 = 0.5;

/// How much the road's angle to the camera moves about a measured pitch: slopes and
/// braking, as for the ground estimator.
const ROAD_PITCH_SD_RAD: f64 = 0.009;

/// The contact's noise and the mount height's relative spread for a camera: its
/// own measured spreads where it has them (`calibrate --video`, `--self-calibrate`),
/// else the defaults for a stated or guessed rig.
fn camera_noise(camera: &Camera, mount_m: f64) -> (ContactNoise, f64) {
    let pitch_sd_rad = camera.pitch_sd_deg.map_or(FUSED_CUE_NOISE.pitch_sd_rad, |sd| {
        ROAD_PITCH_SD_RAD.hypot(sd.max(MIN_MEASURED_PITCH_SD_DEG).to_radians())
    });
    let mount_rel = camera
        .mount_height_sd_m
        .map_or(MOUNT_SD_REL, |sd| (sd / mount_m).max(MIN_MEASURED_MOUNT_SD_REL));
    (
        ContactNoise {
            pitch_sd_rad,
            ..FUSED_CUE_NOISE
        },
        mount_rel,
    )
}

/// Half the object's typical extent along the line of sight, metres, with its spread.
/// Traffic is mostly seen from behind or ahead, a quarter turned on average. (Reading
/// the yaw from the box's aspect scored no better held out by day, and would make the
/// estimate depend on the box's height through the contact too: a taller box could
/// then come out farther.)
fn depth_offset_m(class_name: &str) -> Option<(f64, f64)> {
    let Footprint {
        length_m: length,
        width_m: width,
    } = Footprint::of(class_name)?;
    const SIDE_ON: f64 = 0.25;
    let along_sight = length * (1.0 - SIDE_ON * SIDE_ON).sqrt() + width * SIDE_ON;
    // A third of the offset either way: the yaw is not known.
    Some((along_sight / 2.0, along_sight / 6.0))
}

/// The ground-contact cue: the camera's height and pitch and the box's bottom row
/// fix the distance to the object's nearest road contact, to which half its depth
/// extent is added. `None` without a mount height, for a box cut at the bottom (its
/// bottom edge is not on the road) and near or above the horizon.
pub fn ground_cue(bbox: &BBox, class_name: &str, camera: &Camera) -> Option<Cue> {
    let contact = road_contact(bbox, camera)?;
    let mount_m = camera.mount_height_m?;
    let (offset_m, offset_sd_m) = depth_offset_m(class_name)?;
    let meters = contact.z_m + offset_m;
    let (noise, mount_sd_rel) = camera_noise(camera, mount_m);
    let contact_sd = contact_sd_m(&contact, mount_m, camera.fy, noise);
    let sd_m = contact_sd.hypot(offset_sd_m).hypot(contact.z_m * mount_sd_rel);
    Some(Cue {
        ln_m: meters.ln(),
        ln_sd: sd_m / meters,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_measured_rig_counts_for_what_it_was_measured_to() {
        let mut camera = Camera::from_hfov(1280, 720, 60.0).unwrap();
        camera.mount_height_m = Some(1.4);
        camera.pitch_deg = Some(0.5);
        let bbox = BBox::new(600.0, 380.0, 700.0, 450.0);
        let stated = ground_cue(&bbox, "car", &camera).unwrap();
        // calibrate --video's spreads of a long drive: the floors apply.
        camera.mount_height_sd_m = Some(0.01);
        camera.pitch_sd_deg = Some(0.05);
        let measured = ground_cue(&bbox, "car", &camera).unwrap();
        // A short drive's: worse known than a stated rig.
        camera.mount_height_sd_m = Some(0.2);
        camera.pitch_sd_deg = Some(1.5);
        let rough = ground_cue(&bbox, "car", &camera).unwrap();
        assert_eq!(stated.ln_m, measured.ln_m);
        assert!(
            measured.ln_sd < stated.ln_sd && stated.ln_sd < rough.ln_sd,
            "{measured:?} {stated:?} {rough:?}"
        );
        // The floors: a spread of zero is no sharper than the floors' own.
        camera.mount_height_sd_m = Some(0.0);
        camera.pitch_sd_deg = Some(0.0);
        assert_eq!(ground_cue(&bbox, "car", &camera).unwrap(), measured);
    }

    #[test]
    fn the_sharper_cue_weighs_more_and_the_spread_shrinks() {
        let sharp = Cue {
            ln_m: 10f64.ln(),
            ln_sd: 0.05,
        };
        let blunt = Cue {
            ln_m: 20f64.ln(),
            ln_sd: 0.20,
        };
        let f = fuse(&[sharp, blunt]).unwrap();
        // Weights 400 and 25: ln d = (400 ln 10 + 25 ln 20) / 425.
        let want = (400.0 * 10f64.ln() + 25.0 * 20f64.ln()) / 425.0;
        assert!((f.ln_m - want).abs() < 1e-12);
        assert!(f.ln_sd < 0.05 && (f.ln_sd - 425f64.sqrt().recip()).abs() < 1e-12);
        assert_eq!(fuse(&[sharp]).unwrap(), sharp);
        assert!(fuse(&[]).is_none());
        assert!(fuse(&[Cue {
            ln_m: 1.0,
            ln_sd: f64::NAN
        }])
        .is_none());
    }

    fn kitti() -> Camera {
        let mut cam = Camera::from_kitti_calib_str(
            "P2: 721.5377 0 609.5593 44.85728 0 721.5377 172.854 0.2163791 0 0 1 0.002745884\n",
        )
        .unwrap();
        cam.mount_height_m = Some(1.65);
        cam.pitch_deg = Some(0.0);
        cam
    }

    #[test]
    fn ground_cue_reaches_the_centre_of_a_car_seen_from_behind() {
        // KITTI frame 000003's car, seen from behind: bottom edge at row 284.77, true
        // depth 13.22 m; the contact alone gives 10.64 m.
        let b = BBox::new(614.24, 181.78, 727.31, 284.77);
        let cue = ground_cue(&b, "car", &kitti()).unwrap();
        assert!((cue.meters() - 13.22).abs() / 13.22 < 0.05, "{cue:?}");
        assert!(cue.ln_sd > 0.03 && cue.ln_sd < 0.2, "{cue:?}");
        // Farther away the contact is blunter.
        let far = BBox::new(600.0, 175.0, 640.0, 200.0);
        assert!(ground_cue(&far, "car", &kitti()).unwrap().ln_sd > cue.ln_sd);
    }

    #[test]
    fn no_ground_cue_without_a_height_a_road_contact_or_below_the_horizon() {
        let b = BBox::new(614.24, 181.78, 727.31, 284.77);
        let mut no_mount = kitti();
        no_mount.mount_height_m = None;
        assert!(ground_cue(&b, "car", &no_mount).is_none());
        let cut = BBox::new(500.0, 200.0, 900.0, 374.0);
        assert!(ground_cue(&cut, "car", &kitti()).is_none());
        let above = BBox::new(600.0, 150.0, 640.0, 172.0);
        assert!(ground_cue(&above, "car", &kitti()).is_none());
        assert!(ground_cue(&b, "dog", &kitti()).is_none());
    }
}
