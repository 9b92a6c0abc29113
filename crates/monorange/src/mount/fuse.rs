//! The traffic's estimate and the lanes' as one: each quantity weighed by the
//! inverse of its variance, so the better-known one leads and both count.

use super::MountEstimate;
use crate::frame::{CameraEstimate, EstimateSource};

impl MountEstimate {
    /// The estimate as a frame carries it.
    pub fn camera_estimate(&self) -> CameraEstimate {
        CameraEstimate::estimated(
            EstimateSource::Traffic,
            (self.mount_height_m, self.mount_height_sd_m),
            (self.pitch_deg, self.pitch_sd_deg),
            None,
        )
    }
}

/// The lanes' estimate and the traffic's, fused where both are there.
pub fn fuse_estimates(lanes: Option<&CameraEstimate>, traffic: Option<&MountEstimate>) -> Option<CameraEstimate> {
    let traffic = traffic.map(MountEstimate::camera_estimate);
    match (lanes, traffic) {
        (None, t) => t,
        (Some(l), None) => Some(*l),
        (Some(l), Some(t)) => {
            let both = |a: (f64, Option<f64>), b: (f64, Option<f64>)| {
                let (sa, sb) = (a.1.unwrap_or(f64::INFINITY), b.1.unwrap_or(f64::INFINITY));
                let (wa, wb) = (1.0 / (sa * sa).max(1e-12), 1.0 / (sb * sb).max(1e-12));
                ((wa * a.0 + wb * b.0) / (wa + wb), (1.0 / (wa + wb)).sqrt())
            };
            Some(CameraEstimate::estimated(
                EstimateSource::Fused,
                both((l.height_m, l.height_sigma_m), (t.height_m, t.height_sigma_m)),
                both((l.pitch_deg, l.pitch_sigma_deg), (t.pitch_deg, t.pitch_sigma_deg)),
                l.yaw_deg,
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mount::Dropped;

    #[test]
    fn the_better_known_estimate_leads_and_the_fused_spread_is_smaller_than_either() {
        let lanes = CameraEstimate::estimated(EstimateSource::Lanes, (1.30, 0.12), (1.0, 0.1), Some(2.0));
        let traffic = MountEstimate {
            mount_height_m: 1.40,
            mount_height_sd_m: 0.04,
            pitch_deg: 2.0,
            pitch_sd_deg: 0.3,
            horizon_row_px: 0.0,
            boxes_used: 100,
            frames_used: 50,
            dropped: Dropped::default(),
        };
        let f = fuse_estimates(Some(&lanes), Some(&traffic)).unwrap();
        assert_eq!(f.source, EstimateSource::Fused);
        assert!(f.height_m > 1.38 && f.height_m < 1.40, "{f:?}");
        assert!(
            f.height_sigma_m.unwrap() < 0.04 && f.pitch_sigma_deg.unwrap() < 0.1,
            "{f:?}"
        );
        assert!((f.pitch_deg - 1.1).abs() < 0.01, "{f:?}");
        assert_eq!(f.yaw_deg, Some(2.0));
        assert_eq!(fuse_estimates(Some(&lanes), None), Some(lanes));
        assert_eq!(
            fuse_estimates(None, Some(&traffic)).unwrap().source,
            EstimateSource::Traffic
        );
        assert_eq!(fuse_estimates(None, None), None);
    }
}
