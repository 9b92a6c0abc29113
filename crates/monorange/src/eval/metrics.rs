//! The standard monocular-distance metrics, and reports grouped by class and range.

use crate::geometry::BBox;
use crate::stats::median;
use std::collections::BTreeMap;

use serde::Serialize;

/// Metrics over pairs of (true, estimated) distances.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    pub n: usize,
    /// Share with max(est/true, true/est) < 1.25.
    pub delta1: f64,
    /// ... < 1.25².
    pub delta2: f64,
    /// ... < 1.25³.
    pub delta3: f64,
    /// Mean |est − true| / true.
    pub abs_rel: f64,
    /// Median |est − true| / true: the typical error, which a few wild ones do not move.
    pub median_rel: f64,
    /// Mean (est − true)² / true.
    pub sq_rel: f64,
    /// Root mean squared error, metres.
    pub rmse: f64,
    /// Root mean squared error of ln distances.
    pub rmse_log: f64,
    /// Mean absolute error, metres.
    pub mae: f64,
}

impl Metrics {
    /// `None` for an empty set.
    pub fn of(pairs: &[(f64, f64)]) -> Option<Metrics> {
        if pairs.is_empty() {
            return None;
        }
        let n = pairs.len() as f64;
        let mut m = Metrics {
            n: pairs.len(),
            delta1: 0.0,
            delta2: 0.0,
            delta3: 0.0,
            abs_rel: 0.0,
            median_rel: 0.0,
            sq_rel: 0.0,
            rmse: 0.0,
            rmse_log: 0.0,
            mae: 0.0,
        };
        for &(t, e) in pairs {
            let ratio = (e / t).max(t / e);
            m.delta1 += (ratio < 1.25) as u8 as f64;
            m.delta2 += (ratio < 1.25f64.powi(2)) as u8 as f64;
            m.delta3 += (ratio < 1.25f64.powi(3)) as u8 as f64;
            m.abs_rel += (e - t).abs() / t;
            m.sq_rel += (e - t).powi(2) / t;
            m.rmse += (e - t).powi(2);
            m.rmse_log += (e.ln() - t.ln()).powi(2);
            m.mae += (e - t).abs();
        }
        m.delta1 /= n;
        m.delta2 /= n;
        m.delta3 /= n;
        m.abs_rel /= n;
        m.sq_rel /= n;
        m.rmse = (m.rmse / n).sqrt();
        m.rmse_log = (m.rmse_log / n).sqrt();
        m.mae /= n;
        m.median_rel = median(&mut pairs.iter().map(|&(t, e)| (e - t).abs() / t).collect::<Vec<_>>());
        Some(m)
    }
}

/// Distance bands of the reports, by true distance.
pub const RANGE_BANDS: [(&str, f64, f64); 4] = [
    ("0-10", 0.0, 10.0),
    ("10-20", 10.0, 20.0),
    ("20-40", 20.0, 40.0),
    ("40+", 40.0, f64::INFINITY),
];

pub fn range_band(distance_m: f64) -> &'static str {
    RANGE_BANDS
        .iter()
        .find(|(_, lo, hi)| distance_m >= *lo && distance_m < *hi)
        .map_or("40+", |(name, _, _)| name)
}

/// One scored object: its class, its truth, the estimate (if any), whether it is clean.
#[derive(Debug, Clone)]
pub struct Scored {
    /// The frame id, when the dataset has one.
    pub frame: Option<String>,
    /// The recording day, told by its calibration (see [`super::folds::day_label`]).
    pub day: Option<String>,
    /// The box scored, pixels (the label's, or the matched detection's on photos).
    pub bbox: BBox,
    /// The dataset's class.
    pub class: String,
    /// True distance, metres.
    pub truth_m: f64,
    /// The estimate, metres, when the estimator gave one.
    pub estimate_m: Option<f64>,
    /// The estimate's one-sigma spread, metres, when the estimator gave one.
    pub sigma_m: Option<f64>,
    /// Not truncated and fully visible.
    pub clean: bool,
    /// |estimated − true| position right of the axis, metres, where both are known.
    pub lateral_error_m: Option<f64>,
}

/// How far sideways the estimated positions are from the true ones.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LateralErrors {
    /// Objects with both positions.
    pub n: usize,
    /// Median |Δx|, metres.
    pub median_abs_m: f64,
    /// 90th percentile of |Δx|, metres.
    pub p90_abs_m: f64,
}

impl LateralErrors {
    /// Of these absolute errors; `None` when there are none.
    pub fn of(mut errors: Vec<f64>) -> Option<LateralErrors> {
        if errors.is_empty() {
            return None;
        }
        errors.sort_by(f64::total_cmp);
        let p90 = errors[((errors.len() as f64 * 0.9).ceil() as usize).clamp(1, errors.len()) - 1];
        Some(LateralErrors {
            n: errors.len(),
            median_abs_m: median(&mut errors),
            p90_abs_m: p90,
        })
    }
}

/// Metrics overall, per class and per band, over the objects an estimator answered.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Breakdown {
    pub overall: Option<Metrics>,
    pub by_class: BTreeMap<String, Metrics>,
    pub by_range: BTreeMap<String, Metrics>,
}

impl Breakdown {
    pub fn of<'a>(items: impl Iterator<Item = &'a Scored> + Clone) -> Breakdown {
        let pairs = |filter: &dyn Fn(&Scored) -> bool| -> Vec<(f64, f64)> {
            items
                .clone()
                .filter(|s| filter(s))
                .filter_map(|s| s.estimate_m.map(|e| (s.truth_m, e)))
                .collect()
        };
        let classes: std::collections::BTreeSet<String> = items.clone().map(|s| s.class.clone()).collect();
        Breakdown {
            overall: Metrics::of(&pairs(&|_| true)),
            by_class: classes
                .into_iter()
                .filter_map(|c| Metrics::of(&pairs(&|s| s.class == c)).map(|m| (c, m)))
                .collect(),
            by_range: RANGE_BANDS
                .iter()
                .filter_map(|(band, _, _)| {
                    Metrics::of(&pairs(&|s| range_band(s.truth_m) == *band)).map(|m| (band.to_string(), m))
                })
                .collect(),
        }
    }
}

/// The full report of one estimator.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Over every row.
    pub overall: Option<Metrics>,
    /// By class.
    pub by_class: BTreeMap<String, Metrics>,
    /// By band of true distance.
    pub by_range: BTreeMap<String, Metrics>,
    /// The same over non-truncated, fully visible objects.
    pub clean: Breakdown,
    /// Objects scored, and how many of them got an estimate.
    pub scored: usize,
    /// Rows the estimator gave a distance for.
    pub estimated: usize,
    /// Sideways errors of the positions, over every row with a true `x`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lateral: Option<LateralErrors>,
    /// The same by band of true distance.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub lateral_by_range: BTreeMap<String, LateralErrors>,
    /// The same within 30 m: the traffic whose lane matters.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lateral_within_30m: Option<LateralErrors>,
    /// The same by recording day (each calibration of the dataset): a day is held
    /// out only for a model fitted without it (`fit --fold K/N --group-by calibration`).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub by_day: BTreeMap<String, Metrics>,
    /// Whether the reported one-sigma spreads hold, by class.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub sigma_coverage: BTreeMap<String, SigmaCoverage>,
    /// Every object scored, for `eval --objects` (not part of the JSON figures).
    #[serde(skip)]
    pub objects: Vec<Scored>,
}

/// The share of objects whose truth lies within one and two of their reported
/// sigmas: about 68 % and 95 % when the spreads are honest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SigmaCoverage {
    /// Objects with an estimate and a sigma.
    pub n: usize,
    pub within_1_sigma: f64,
    pub within_2_sigma: f64,
}

impl SigmaCoverage {
    fn of<'a>(items: impl Iterator<Item = &'a Scored>) -> Option<SigmaCoverage> {
        let with: Vec<(f64, f64)> = items
            .filter_map(|o| Some(((o.estimate_m? - o.truth_m).abs(), o.sigma_m.filter(|s| *s > 0.0)?)))
            .collect();
        if with.is_empty() {
            return None;
        }
        let n = with.len() as f64;
        let within = |k: f64| with.iter().filter(|(e, s)| *e <= k * s).count() as f64 / n;
        Some(SigmaCoverage {
            n: with.len(),
            within_1_sigma: within(1.0),
            within_2_sigma: within(2.0),
        })
    }
}

/// How near the traffic is whose lane a driver needs to know, metres.
pub const LANE_RANGE_M: f64 = 30.0;

impl Report {
    /// The report of these scored rows, which it keeps.
    pub fn of(items: Vec<Scored>) -> Report {
        let all = Breakdown::of(items.iter());
        Report {
            overall: all.overall,
            by_class: all.by_class,
            by_range: all.by_range,
            clean: Breakdown::of(items.iter().filter(|s| s.clean)),
            scored: items.len(),
            estimated: items.iter().filter(|s| s.estimate_m.is_some()).count(),
            lateral: LateralErrors::of(items.iter().filter_map(|s| s.lateral_error_m).collect()),
            lateral_by_range: RANGE_BANDS
                .iter()
                .filter_map(|(band, _, _)| {
                    let errors = items
                        .iter()
                        .filter(|s| range_band(s.truth_m) == *band)
                        .filter_map(|s| s.lateral_error_m)
                        .collect();
                    LateralErrors::of(errors).map(|l| (band.to_string(), l))
                })
                .collect(),
            lateral_within_30m: LateralErrors::of(
                items
                    .iter()
                    .filter(|s| s.truth_m <= LANE_RANGE_M)
                    .filter_map(|s| s.lateral_error_m)
                    .collect(),
            ),
            by_day: grouped(&items, |s| s.day.clone())
                .into_iter()
                .filter_map(|(day, group)| {
                    let pairs: Vec<(f64, f64)> = group
                        .iter()
                        .filter_map(|s| s.estimate_m.map(|e| (s.truth_m, e)))
                        .collect();
                    Metrics::of(&pairs).map(|m| (day, m))
                })
                .collect(),
            sigma_coverage: grouped(&items, |s| Some(s.class.clone()))
                .into_iter()
                .filter_map(|(class, group)| SigmaCoverage::of(group.into_iter()).map(|c| (class, c)))
                .collect(),
            objects: items,
        }
    }
}

/// The items by a key, those without one left out.
fn grouped(items: &[Scored], key: impl Fn(&Scored) -> Option<String>) -> BTreeMap<String, Vec<&Scored>> {
    let mut out: BTreeMap<String, Vec<&Scored>> = BTreeMap::new();
    for s in items {
        if let Some(k) = key(s) {
            out.entry(k).or_default().push(s);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lateral_errors_have_their_median_and_90th_percentile() {
        let errors: Vec<f64> = (1..=10).map(f64::from).collect();
        let l = LateralErrors::of(errors).unwrap();
        assert_eq!((l.n, l.median_abs_m, l.p90_abs_m), (10, 5.5, 9.0));
        assert!(LateralErrors::of(Vec::new()).is_none());
    }

    #[test]
    fn perfect_estimates_score_perfectly() {
        let m = Metrics::of(&[(10.0, 10.0), (20.0, 20.0)]).unwrap();
        assert_eq!((m.delta1, m.abs_rel, m.rmse, m.mae), (1.0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn known_values() {
        // truth 10, estimate 12 and truth 20, estimate 30.
        let m = Metrics::of(&[(10.0, 12.0), (20.0, 30.0)]).unwrap();
        assert!((m.abs_rel - (0.2 + 0.5) / 2.0).abs() < 1e-12);
        assert!((m.median_rel - (0.2 + 0.5) / 2.0).abs() < 1e-12);
        assert!((m.sq_rel - (4.0 / 10.0 + 100.0 / 20.0) / 2.0).abs() < 1e-12);
        assert!((m.rmse - ((4.0 + 100.0) / 2.0f64).sqrt()).abs() < 1e-12);
        assert!((m.mae - 6.0).abs() < 1e-12);
        // One wild estimate moves the mean, not the median.
        let wild = Metrics::of(&[(10.0, 11.0), (10.0, 30.0), (10.0, 15.0)]).unwrap();
        assert!((wild.median_rel - 0.5).abs() < 1e-12 && wild.abs_rel > 0.8);
        assert_eq!(m.delta1, 0.5); // 1.2 < 1.25, 1.5 is not
        assert_eq!(m.delta2, 1.0); // 1.5 < 1.5625
        let rl = (((1.2f64).ln().powi(2) + (1.5f64).ln().powi(2)) / 2.0).sqrt();
        assert!((m.rmse_log - rl).abs() < 1e-12);
        assert!(Metrics::of(&[]).is_none());
    }

    #[test]
    fn bands_and_breakdown() {
        assert_eq!(range_band(9.99), "0-10");
        assert_eq!(range_band(10.0), "10-20");
        assert_eq!(range_band(55.0), "40+");
        let items = vec![
            Scored {
                frame: None,
                day: None,
                bbox: BBox::new(0.0, 0.0, 10.0, 10.0),
                sigma_m: None,
                class: "Car".into(),
                truth_m: 5.0,
                estimate_m: Some(5.0),
                clean: true,
                lateral_error_m: None,
            },
            Scored {
                frame: None,
                day: None,
                bbox: BBox::new(0.0, 0.0, 10.0, 10.0),
                sigma_m: None,
                class: "Car".into(),
                truth_m: 25.0,
                estimate_m: Some(30.0),
                clean: false,
                lateral_error_m: None,
            },
            Scored {
                frame: None,
                day: None,
                bbox: BBox::new(0.0, 0.0, 10.0, 10.0),
                sigma_m: None,
                class: "Van".into(),
                truth_m: 15.0,
                estimate_m: None,
                clean: true,
                lateral_error_m: None,
            },
        ];
        let r = Report::of(items);
        assert_eq!((r.scored, r.estimated), (3, 2));
        assert_eq!(r.by_class["Car"].n, 2);
        assert!(!r.by_class.contains_key("Van"));
        assert_eq!(r.clean.overall.unwrap().n, 1);
        assert_eq!(r.by_range["20-40"].n, 1);
    }
}
