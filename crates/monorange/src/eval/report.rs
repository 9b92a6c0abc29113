//! Evaluation results as text tables, as `monorange eval` prints them.

use std::fmt::Write;

use super::metrics::{LateralErrors, Metrics, Report, RANGE_BANDS};
use super::photos::Recall;

fn row(name: &str, m: Option<&Metrics>, coverage: &str) -> String {
    match m {
        Some(m) => format!(
            "{name:<26} {:>6} {coverage:>7} {:>6.3} {:>6.3} {:>6.3} {:>7.3} {:>7.3} {:>7.2} {:>7.3} {:>6.2}",
            m.n, m.delta1, m.delta2, m.delta3, m.abs_rel, m.sq_rel, m.rmse, m.rmse_log, m.mae
        ),
        None => format!("{name:<26} {:>6} {coverage:>7}", 0),
    }
}

const HEADER: &str =
    "estimator                       n   cover  d<1.25 d<1.56 d<1.95  AbsRel   SqRel    RMSE RMSElog    MAE";

/// How many labelled objects the detector found, per class.
pub fn recall_table(recall: &std::collections::BTreeMap<String, Recall>) -> String {
    let mut out = String::from("Detected (matched / labelled; clear = not truncated, not occluded, >= 25 px tall)\n");
    for (class, r) in recall {
        let _ = writeln!(
            out,
            "  {class:<15} all {:>3}/{:<3}  clear {:>3}/{:<3}",
            r.matched, r.labelled, r.clear_matched, r.clear_labelled
        );
    }
    out
}

/// Every estimator side by side: all objects, clean objects, by class, by range.
pub fn estimator_tables(names: &[String], reports: &[Report]) -> String {
    let mut out = String::new();
    let coverage = |r: &Report| format!("{:.0}%", 100.0 * r.estimated as f64 / r.scored.max(1) as f64);
    let _ = writeln!(out, "\nAll objects\n{HEADER}");
    for (name, r) in names.iter().zip(reports) {
        let _ = writeln!(out, "{}", row(name, r.overall.as_ref(), &coverage(r)));
    }
    let _ = writeln!(out, "\nNon-truncated, fully visible objects\n{HEADER}");
    for (name, r) in names.iter().zip(reports) {
        let _ = writeln!(out, "{}", row(name, r.clean.overall.as_ref(), ""));
    }
    if reports.iter().any(|r| r.lateral.is_some()) {
        let _ = writeln!(
            out,
            "\nSideways position error |x - true x|, metres: median / 90th percentile (n)"
        );
        let _ = write!(out, "{:<26} {:>19} {:>19}", "estimator", "all", "within 30 m");
        for (band, _, _) in RANGE_BANDS {
            let _ = write!(out, " {band:>19}");
        }
        out.push('\n');
        let cell = |l: Option<&LateralErrors>| match l {
            Some(l) => format!("{:.2}/{:.2} ({})", l.median_abs_m, l.p90_abs_m, l.n),
            None => "-".into(),
        };
        for (name, r) in names.iter().zip(reports) {
            let _ = write!(
                out,
                "{name:<26} {:>19} {:>19}",
                cell(r.lateral.as_ref()),
                cell(r.lateral_within_30m.as_ref())
            );
            for (band, _, _) in RANGE_BANDS {
                let _ = write!(out, " {:>19}", cell(r.lateral_by_range.get(band)));
            }
            out.push('\n');
        }
    }
    let classes: std::collections::BTreeSet<&String> = reports.iter().flat_map(|r| r.by_class.keys()).collect();
    let class_keys: Vec<String> = classes.iter().map(|s| s.to_string()).collect();
    let band_keys: Vec<String> = RANGE_BANDS.iter().map(|b| b.0.to_string()).collect();
    for (title, keys, by_class) in [
        ("AbsRel / d<1.25 (n) by class, all objects", class_keys, true),
        (
            "AbsRel / d<1.25 (n) by true distance in metres, all objects",
            band_keys,
            false,
        ),
    ] {
        let _ = writeln!(out, "\n{title}");
        let _ = write!(out, "{:<26}", "estimator");
        for k in &keys {
            let _ = write!(out, " {k:>19}");
        }
        out.push('\n');
        for (name, r) in names.iter().zip(reports) {
            let table = if by_class { &r.by_class } else { &r.by_range };
            let _ = write!(out, "{name:<26}");
            for k in &keys {
                let _ = match table.get(k) {
                    Some(m) => write!(out, " {:>19}", format!("{:.3}/{:.2} ({})", m.abs_rel, m.delta1, m.n)),
                    None => write!(out, " {:>19}", "-"),
                };
            }
            out.push('\n');
        }
    }
    out
}
