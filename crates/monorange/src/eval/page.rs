//! `eval --report DIR`: the figures as a page to look at, one self-contained HTML file
//! with its plots inline as SVG (drawn with `plotters`, text left to the browser's
//! fonts): estimate against truth by class, AbsRel by distance band and class, the
//! distribution of the log error, and whether the reported one-sigma spreads are
//! honest.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use plotters::prelude::*;

use super::metrics::{range_band, Report, Scored, RANGE_BANDS};

/// The most points one scatter plot draws: a page of a whole dataset stays light
/// (every nth object, the same ones each time).
const MAX_POINTS: usize = 4000;

const PLOT_PX: (u32, u32) = (720, 480);

/// Class colours, in a fixed order so every plot reads alike.
fn class_color(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 6] = [
        RGBColor(0, 114, 178),
        RGBColor(230, 159, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(213, 94, 0),
        RGBColor(86, 180, 233),
    ];
    COLORS[i % COLORS.len()]
}

/// The estimated objects of a report, by class (classes in name order).
fn by_class(report: &Report) -> BTreeMap<&str, Vec<&Scored>> {
    let mut out: BTreeMap<&str, Vec<&Scored>> = BTreeMap::new();
    for o in report.objects.iter().filter(|o| o.estimate_m.is_some()) {
        out.entry(o.class.as_str()).or_default().push(o);
    }
    out
}

fn plot_error(e: impl std::fmt::Display) -> String {
    format!("a plot: {e}")
}

type Root<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// One plot as SVG: `draw` on a white area of `PLOT_PX`.
fn svg_plot(draw: impl FnOnce(&Root<'_>) -> Result<(), String>) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, PLOT_PX).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        draw(&root)?;
        root.present().map_err(plot_error)?;
    }
    Ok(svg)
}

/// The chart of every plot here: its caption, margins and room for the axes' labels.
fn titled<'a, 'b>(root: &'a Root<'b>, caption: String) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
    let mut builder = ChartBuilder::on(root);
    builder
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50);
    builder
}

/// The series' legend, framed, at `position`.
fn legend<'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(plot_error)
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
    const BIN: f64 = 0.05;
    const EDGE: f64 = 1.0;
    let n_bins = (2.0 * EDGE / BIN).round() as usize;
    let mut counts = vec![0usize; n_bins];
    let mut n = 0usize;
    for o in &report.objects {
        let Some(e) = o.estimate_m.filter(|e| *e > 0.0) else {
            continue;
        };
        let r = (e / o.truth_m).ln().clamp(-EDGE, EDGE - 1e-9);
        counts[((r + EDGE) / BIN) as usize] += 1;
        n += 1;
    }
    let share = |c: usize| c as f64 / n.max(1) as f64;
    let top = counts.iter().map(|&c| share(c)).fold(0.01, f64::max);
    svg_plot(|root| {
        let mut chart = titled(root, format!("{name}: ln(estimate / truth), every class"))
            .build_cartesian_2d(-EDGE..EDGE, 0.0..top * 1.1)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("ln(estimate / truth) (ends: beyond)")
            .y_desc("share of objects")
            .draw()
            .map_err(plot_error)?;
        chart
            .draw_series(counts.iter().enumerate().map(|(i, &c)| {
                let x0 = -EDGE + i as f64 * BIN;
                Rectangle::new(
                    [(x0, 0.0), (x0 + BIN * 0.92, share(c))],
                    class_color(0).mix(0.8).filled(),
                )
            }))
            .map_err(plot_error)?;
        Ok(())
    })
}

/// Shares of objects whose truth lies within one and two of the reported sigmas, by
/// class: about 68 % and 95 % when the spreads are honest.
pub fn sigma_coverage(report: &Report) -> BTreeMap<String, (usize, f64, f64)> {
    let mut out = BTreeMap::new();
    for (class, objects) in by_class(report) {
        let with: Vec<(f64, f64)> = objects
            .iter()
            .filter_map(|o| Some(((o.estimate_m? - o.truth_m).abs(), o.sigma_m.filter(|s| *s > 0.0)?)))
            .collect();
        if with.is_empty() {
            continue;
        }
        let n = with.len() as f64;
        let within = |k: f64| with.iter().filter(|(e, s)| *e <= k * s).count() as f64 / n;
        out.insert(class.to_string(), (with.len(), within(1.0), within(2.0)));
    }
    out
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The page of an evaluation: for each estimator its plots and its sigma table, then
/// the text tables. `title` names what was scored.
pub fn html(title: &str, names: &[String], reports: &[Report], tables: &str) -> Result<String, String> {
    let mut page = String::new();
    let _ = write!(
        page,
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title>\n\
         <style>body{{font-family:sans-serif;margin:24px;max-width:1500px}} .plots{{display:flex;flex-wrap:wrap;gap:12px}}\
         table{{border-collapse:collapse}} td,th{{border:1px solid #ccc;padding:4px 8px;text-align:right}}\
         pre{{background:#f6f6f6;padding:12px;overflow:auto}}</style></head><body>\n<h1>{t}</h1>\n",
        t = escape(title)
    );
    for (name, report) in names.iter().zip(reports) {
        let _ = write!(
            page,
            "<section class=\"estimator\"><h2>{}</h2>\n<div class=\"plots\">\n",
            escape(name)
        );
        for svg in [
            scatter_svg(name, report)?,
            bands_svg(name, report)?,
            residuals_svg(name, report)?,
        ] {
            page.push_str("<figure class=\"plot\">");
            page.push_str(&svg);
            page.push_str("</figure>\n");
        }
        page.push_str("</div>\n<h3>Are the reported spreads honest?</h3>\n<table class=\"sigma\"><tr><th>class</th><th>objects with a sigma</th><th>within 1 sigma (68 % if honest)</th><th>within 2 sigma (95 %)</th></tr>\n");
        for (class, (n, one, two)) in sigma_coverage(report) {
            let _ = writeln!(
                page,
                "<tr><td>{}</td><td>{n}</td><td>{:.1} %</td><td>{:.1} %</td></tr>",
                escape(&class),
                one * 100.0,
                two * 100.0
            );
        }
        page.push_str("</table></section>\n");
    }
    let _ = write!(
        page,
        "<h2>The figures</h2>\n<pre>{}</pre>\n</body></html>\n",
        escape(tables)
    );
    Ok(page)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;

    fn scored(class: &str, truth_m: f64, estimate_m: f64, sigma_m: f64) -> Scored {
        Scored {
            frame: None,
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
        let c = sigma_coverage(&Report::of(items.to_vec()));
        let (n, one, two) = c["Car"];
        assert_eq!(n, 3);
        assert!((one - 1.0 / 3.0).abs() < 1e-12 && (two - 2.0 / 3.0).abs() < 1e-12);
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
