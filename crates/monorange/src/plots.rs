//! The report pages' common parts (`eval --report`, `fit --report`): plots drawn
//! by `plotters` as inline SVG (text left to the browser's fonts), in one look, and
//! the self-contained HTML page around them.

use std::fmt::Write as _;

use plotters::prelude::*;

/// The most points one scatter plot draws: a page of a whole dataset stays light
/// (every nth point, the same ones each time).
pub const MAX_POINTS: usize = 4000;

// Two side by side in the page's width.
const PLOT_PX: (u32, u32) = (680, 450);

/// Series colours (colour-blind safe), in a fixed order so every plot reads alike.
pub fn series_color(i: usize) -> RGBColor {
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

pub fn plot_error(e: impl std::fmt::Display) -> String {
    format!("a plot: {e}")
}

pub type Root<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// One plot as SVG: `draw` on a white area.
pub fn svg_plot(draw: impl FnOnce(&Root<'_>) -> Result<(), String>) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, PLOT_PX).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        draw(&root)?;
        root.present().map_err(plot_error)?;
    }
    Ok(svg)
}

/// The chart of every plot: its caption, margins and room for the axes' labels.
pub fn titled<'a, 'b>(root: &'a Root<'b>, caption: String) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
    let mut builder = ChartBuilder::on(root);
    builder
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60);
    builder
}

/// The series' legend, framed, at `position`.
pub fn legend<'a, CT: plotters::coord::CoordTranslate>(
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

/// The share of `values` in each bin of `bin` from `lo` to `hi`, those beyond in
/// the end bins.
fn bin_shares(values: &[f64], (lo, hi): (f64, f64), bin: f64) -> Vec<f64> {
    let n_bins = (((hi - lo) / bin).round() as usize).max(1);
    let mut counts = vec![0usize; n_bins];
    for v in values.iter().filter(|v| v.is_finite()) {
        let i = ((v - lo) / bin).floor().clamp(0.0, (n_bins - 1) as f64) as usize;
        counts[i] += 1;
    }
    counts.iter().map(|&c| c as f64 / values.len().max(1) as f64).collect()
}

/// A histogram of `values` (see [`bin_shares`]).
pub fn histogram_svg(
    caption: String,
    x_desc: &str,
    values: &[f64],
    (lo, hi): (f64, f64),
    bin: f64,
) -> Result<String, String> {
    let shares = bin_shares(values, (lo, hi), bin);
    let top = shares.iter().copied().fold(0.01, f64::max);
    svg_plot(|root| {
        let mut chart = titled(root, caption)
            .build_cartesian_2d(lo..hi, 0.0..top * 1.1)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc("share")
            .draw()
            .map_err(plot_error)?;
        chart
            .draw_series(shares.iter().enumerate().map(|(i, &share)| {
                let x0 = lo + i as f64 * bin;
                Rectangle::new([(x0, 0.0), (x0 + bin * 0.92, share)], series_color(0).mix(0.8).filled())
            }))
            .map_err(plot_error)?;
        Ok(())
    })
}

pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// A page's head and title.
pub fn page_start(title: &str) -> String {
    format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title>\n\
         <style>body{{font-family:sans-serif;margin:24px;max-width:1500px}} .plots{{display:flex;flex-wrap:wrap;gap:12px}} figure{{margin:0}}\
         table{{border-collapse:collapse;margin:8px 0}} td,th{{border:1px solid #ccc;padding:4px 8px;text-align:right}}\
         pre{{background:#f6f6f6;padding:12px;overflow:auto}}</style></head><body>\n<h1>{t}</h1>\n",
        t = escape(title)
    )
}

/// Plots side by side.
pub fn figures(svgs: &[String]) -> String {
    let mut out = String::from("<div class=\"plots\">\n");
    for svg in svgs {
        let _ = writeln!(out, "<figure class=\"plot\">{svg}</figure>");
    }
    out.push_str("</div>\n");
    out
}

/// The page's end: the command's text output, as it printed it.
pub fn page_end(text: &str) -> String {
    format!("<h2>As printed</h2>\n<pre>{}</pre>\n</body></html>\n", escape(text))
}

/// A table of `rows` under `header`, its cells already HTML.
pub fn table(class: &str, header: &[&str], rows: &[Vec<String>]) -> String {
    let mut out = format!("<table class=\"{class}\"><tr>");
    for h in header {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr>\n");
    for row in rows {
        out.push_str("<tr>");
        for cell in row {
            let _ = write!(out, "<td>{cell}</td>");
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_histogram_puts_values_beyond_its_ends_in_the_end_bins() {
        let shares = bin_shares(&[-5.0, -0.95, 0.0, 0.01, 5.0], (-1.0, 1.0), 0.5);
        assert_eq!(shares, [0.4, 0.0, 0.4, 0.2]);
        let svg = histogram_svg("h".into(), "x", &[0.0], (-1.0, 1.0), 0.5).unwrap();
        assert_eq!(svg.matches("<rect").count(), 5, "the background and four bars");
    }

    #[test]
    fn tables_escape_their_header() {
        let t = table("t", &["<a>"], &[vec!["1".into()]]);
        assert!(t.contains("&lt;a&gt;") && t.contains("<td>1</td>"));
    }
}
