//! Every scored object as a CSV row (`eval --objects`): the figures' raw material,
//! for error analysis and plots of one's own.

use std::io::Write;

use super::metrics::Report;

/// The columns of [`write_csv`].
pub const OBJECTS_HEADER: &str = "estimator,frame,class,x1,y1,x2,y2,clean,truth_m,estimate_m,sigma_m";

/// Writes one row per estimator and object; an estimate or spread the estimator did
/// not give is an empty field. `names` and `reports` pair up in order.
pub fn write_csv(mut out: impl Write, names: &[String], reports: &[Report]) -> std::io::Result<()> {
    writeln!(out, "{OBJECTS_HEADER}")?;
    let opt = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_default();
    for (name, report) in names.iter().zip(reports) {
        for o in &report.objects {
            let b = o.bbox;
            writeln!(
                out,
                "{},{},{},{:.2},{:.2},{:.2},{:.2},{},{:.3},{},{}",
                csv_field(name),
                csv_field(o.frame.as_deref().unwrap_or("")),
                csv_field(&o.class),
                b.x1,
                b.y1,
                b.x2,
                b.y2,
                o.clean as u8,
                o.truth_m,
                opt(o.estimate_m),
                opt(o.sigma_m),
            )?;
        }
    }
    out.flush()
}

/// A field quoted when it holds a comma, quote or line break (a model file's path may).
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::metrics::Scored;
    use crate::geometry::BBox;

    #[test]
    fn one_row_per_estimator_and_object_with_missing_fields_empty() {
        let scored = |estimate_m: Option<f64>| Scored {
            frame: Some("000003".into()),
            day: None,
            bbox: BBox::new(614.24, 181.78, 727.31, 284.77),
            class: "Car".into(),
            truth_m: 13.22,
            estimate_m,
            sigma_m: estimate_m.map(|m| m * 0.1),
            clean: true,
            lateral_error_m: None,
        };
        let reports = [Report::of(vec![scored(Some(12.5))]), Report::of(vec![scored(None)])];
        let names = ["learned".to_string(), "models/a,b.json".to_string()];
        let mut out = Vec::new();
        write_csv(&mut out, &names, &reports).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], OBJECTS_HEADER);
        assert_eq!(
            lines[1],
            "learned,000003,Car,614.24,181.78,727.31,284.77,1,13.220,12.500,1.250"
        );
        assert_eq!(
            lines[2],
            "\"models/a,b.json\",000003,Car,614.24,181.78,727.31,284.77,1,13.220,,"
        );
        assert_eq!(lines.len(), 3);
    }
}
