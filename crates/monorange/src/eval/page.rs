//! `eval --report DIR`: the figures as a page to look at, one self-contained HTML file
//! with its plots inline as SVG (drawn with `plotters`, text left to the browser's
//! fonts): estimate against truth by class, AbsRel by distance band and class, the
//! distribution of the log error, whether the reported one-sigma spreads are
//! honest, and the figures of each recording day.

use std::collections::BTreeMap;

use plotters::prelude::*;

use super::metrics::{range_band, Metrics, Report, Scored, RANGE_BANDS};
use crate::plots::{
    escape, figures, histogram_svg, legend, page_end, page_start, plot_error, series_color as class_color, svg_plot,
    table, titled, MAX_POINTS,
};

/// The estimated objects of a report, by class (classes in name order).
fn by_class(report: &Report) -> BTreeMap<&str, Vec<&Scored>> {
    let mut out: BTreeMap<&str, Vec<&Scored>> = BTreeMap::new();
    for o in report.objects.iter().filter(|o| o.estimate_m.is_some()) {
        out.entry(o.class.as_str()).or_default().push(o);
    }
    out
}

/// Estimate against truth, log-log, one colour per class, with the line of no error.
fn scatter_svg(name: &str, report: &Report) -> Result<String, String> {
    let classes = by_class(report);
    let all: Vec<f64> = classes
        .values()
        .flatten()
        .flat_map(|o| [o.truth_m, o.estimate_m.unwrap_or(o.truth_m)])
        .filter(|v| *v > 0.0)
        .collect();
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min).max(0.5) * 0.9;
    let hi = all.iter().copied().fold(0.0, f64::max).max(lo * 2.0) * 1.1;
    svg_plot(|root| {
        let mut chart = titled(root, format!("{name}: estimate against truth"))
            .build_cartesian_2d((lo..hi).log_scale(), (lo..hi).log_scale())
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("true distance, m")
            .y_desc("estimated distance, m")
            .draw()
            .map_err(plot_error)?;
        chart
            .draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.mix(0.6)))
            .map_err(plot_error)?;
        let n: usize = classes.values().map(Vec::len).sum();
        let step = n.div_ceil(MAX_POINTS).max(1);
        for (i, (class, objects)) in classes.iter().enumerate() {
            let color = class_color(i);
            let points = objects
                .iter()
                .step_by(step)
                .map(|o| (o.truth_m, o.estimate_m.unwrap_or(o.truth_m)));
            chart
                .draw_series(points.map(|p| Circle::new(p, 2, color.mix(0.5).filled())))
                .map_err(plot_error)?
                .label(format!("{class} ({})", objects.len()))
                .legend(move |(x, y)| Circle::new((x, y), 4, color.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    })
}

/// AbsRel of each class in each band of true distance (a line per class).
fn bands_svg(name: &str, report: &Report) -> Result<String, String> {
    let classes = by_class(report);
    let bands: Vec<&str> = RANGE_BANDS.iter().map(|b| b.0).collect();
    let mut lines = Vec::new();
    let mut top: f64 = 0.1;
    for (class, objects) in &classes {
        let mut line = Vec::new();
        for (b, band) in bands.iter().enumerate() {
            let errors: Vec<f64> = objects
                .iter()
                .filter(|o| range_band(o.truth_m) == *band)
                .map(|o| (o.estimate_m.unwrap_or(o.truth_m) - o.truth_m).abs() / o.truth_m)
                .collect();
            if errors.len() >= 5 {
                let abs_rel = errors.iter().sum::<f64>() / errors.len() as f64;
                top = top.max(abs_rel);
                line.push((b as f64, abs_rel));
            }
        }
        lines.push((*class, line));
    }
    svg_plot(|root| {
        let last = (bands.len() - 1) as f64;
        let mut chart = titled(root, format!("{name}: AbsRel by true distance"))
            .build_cartesian_2d(-0.3..last + 0.3, 0.0..top * 1.15)
            .map_err(plot_error)?;
        let label = |x: &f64| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                bands.get(i as usize).map_or(String::new(), |b| format!("{b} m"))
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .x_labels(bands.len())
            .x_label_formatter(&label)
            .x_desc("true distance")
            .y_desc("AbsRel (mean |error| / truth)")
            .draw()
            .map_err(plot_error)?;
        for (i, (class, line)) in lines.iter().enumerate() {
            let color = class_color(i);
            chart
                .draw_series(LineSeries::new(line.iter().copied(), color.stroke_width(2)))
                .map_err(plot_error)?
                .label(*class)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], color.stroke_width(2)));
            chart
                .draw_series(line.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(plot_error)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
}

/// The distribution of ln(estimate / truth), bins of 0.05.
fn residuals_svg(name: &str, report: &Report) -> Result<String, String> {
    let errors: Vec<f64> = report
        .objects
        .iter()
        .filter_map(|o| Some((o.estimate_m.filter(|e| *e > 0.0)? / o.truth_m).ln()))
        .collect();
    histogram_svg(
        format!("{name}: ln(estimate / truth), every class"),
        "ln(estimate / truth) (ends: beyond)",
        &errors,
        (-1.0, 1.0),
        0.05,
    )
}

fn percent(share: f64) -> String {
    format!("{:.1} %", share * 100.0)
}

/// AbsRel / δ<1.25 (n) of a set, or a dash.
fn cell(m: Option<&Metrics>) -> String {
    m.map_or("-".into(), |m| format!("{:.3} / {:.2} ({})", m.abs_rel, m.delta1, m.n))
}

/// The recording days (calibrations) scored, a row each, an estimator a column.
fn days_table(names: &[String], reports: &[Report]) -> String {
    let mut days: Vec<&String> = reports.iter().flat_map(|r| r.by_day.keys()).collect();
    days.sort();
    days.dedup();
    let mut header = vec!["recording day (calibration)"];
    header.extend(names.iter().map(String::as_str));
    let rows: Vec<Vec<String>> = days
        .iter()
        .map(|day| {
            let mut row = vec![escape(day)];
            row.extend(reports.iter().map(|r| cell(r.by_day.get(*day))));
            row
        })
        .collect();
    table("days", &header, &rows)
}

/// The page of an evaluation: for each estimator its plots and its sigma table, the
/// table by recording day, then the text tables. `title` names what was scored.
pub fn html(title: &str, names: &[String], reports: &[Report], tables: &str) -> Result<String, String> {
    let mut page = page_start(title);
    for (name, report) in names.iter().zip(reports) {
        page.push_str(&format!("<section class=\"estimator\"><h2>{}</h2>\n", escape(name)));
        page.push_str(&figures(&[
            scatter_svg(name, report)?,
            bands_svg(name, report)?,
            residuals_svg(name, report)?,
        ]));
        page.push_str("<h3>Are the reported spreads honest?</h3>\n");
        let rows: Vec<Vec<String>> = report
            .sigma_coverage
            .iter()
            .map(|(class, c)| {
                vec![
                    escape(class),
                    c.n.to_string(),
                    percent(c.within_1_sigma),
                    percent(c.within_2_sigma),
                ]
            })
            .collect();
        page.push_str(&table(
            "sigma",
            &[
                "class",
                "objects with a sigma",
                "within 1 sigma (68 % if honest)",
                "within 2 sigma (95 %)",
            ],
            &rows,
        ));
        page.push_str("</section>\n");
    }
    page.push_str(
        "<h2>By recording day</h2>\n<p>AbsRel / δ&lt;1.25 (objects) on each calibration of the dataset. A day is \
         unseen only by a model fitted without it (<code>fit --fold K/N --group-by calibration</code>, as \
         <code>scripts/eval-kitti</code> does); the geometric estimators have seen none.</p>\n",
    );
    page.push_str(&days_table(names, reports));
    page.push_str(&page_end(tables));
    Ok(page)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;

    fn scored(class: &str, truth_m: f64, estimate_m: f64, sigma_m: f64) -> Scored {
        Scored {
            frame: None,
            day: None,
            bbox: BBox::new(0.0, 0.0, 10.0, 10.0),
            class: class.into(),
            truth_m,
            estimate_m: Some(estimate_m),
            sigma_m: Some(sigma_m),
            clean: true,
            lateral_error_m: None,
        }
    }

    #[test]
    fn the_share_within_one_and_two_sigma_is_counted_per_class() {
        // Errors of 0.5, 1.5 and 3 sigma: a third within one, two thirds within two.
        let items = [
            scored("Car", 10.0, 10.5, 1.0),
            scored("Car", 10.0, 11.5, 1.0),
            scored("Car", 10.0, 13.0, 1.0),
        ];
        let c = Report::of(items.to_vec()).sigma_coverage["Car"];
        assert_eq!(c.n, 3);
        assert!((c.within_1_sigma - 1.0 / 3.0).abs() < 1e-12 && (c.within_2_sigma - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn the_page_has_three_drawn_plots_per_estimator_and_escapes_names() {
        let items: Vec<Scored> = (1..60)
            .map(|i| scored(if i % 3 == 0 { "Van" } else { "Car" }, i as f64, i as f64 * 1.1, 1.0))
            .collect();
        let report = Report::of(items);
        let names = ["learned".to_string(), "<b>".to_string()];
        let page = html("t", &names, &[report.clone(), report], "Car 0.1").unwrap();
        assert_eq!(page.matches("<svg").count(), 6);
        assert!(page.matches("<circle").count() > 100, "points are drawn");
        assert!(page.contains("&lt;b&gt;") && !page.contains("<h2><b>"));
    }
}
