//! `fit --report DIR`: a regression as a page to look at. For each form fitted: its
//! coefficients with their standard errors, t and p values, the fit's R², F,
//! Breusch–Pagan test and VIFs, and the residual plots the heteroskedasticity
//! argument rests on: against the fitted values (with the residuals' spread by decile,
//! which widens with distance when the errors are heteroskedastic), against each
//! regressor, and their distribution. With `--form all`, the ranking first.

use plotters::prelude::*;

use super::regress::FormFit;
use super::report::p_text;
use crate::plots::{
    escape, figures, histogram_svg, legend, page_end, page_start, plot_error, series_color, svg_plot, table, titled,
    MAX_POINTS,
};

/// Bins of the residuals' spread along the x axis.
const SPREAD_BINS: usize = 10;

/// The mean and standard deviation of `ys` in equal-count bins of `xs`: (x mean,
/// y mean, y sd) per bin.
fn spread_by_bin(xs: &[f64], ys: &[f64]) -> Vec<(f64, f64, f64)> {
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let per_bin = order.len().div_ceil(SPREAD_BINS).max(2);
    order
        .chunks(per_bin)
        .filter(|c| c.len() >= 2)
        .map(|c| {
            let n = c.len() as f64;
            let x = c.iter().map(|&i| xs[i]).sum::<f64>() / n;
            let y = c.iter().map(|&i| ys[i]).sum::<f64>() / n;
            let var = c.iter().map(|&i| (ys[i] - y).powi(2)).sum::<f64>() / (n - 1.0);
            (x, y, var.sqrt())
        })
        .collect()
}

/// The value below which `share` of `values` lie.
fn quantile(values: &[f64], share: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * share).round() as usize]
}

/// Residuals against `xs`, with the zero line and the spread by decile; the rare
/// residual beyond the 0.5–99.5 % range is drawn at its edge.
fn residual_svg(caption: String, x_desc: &str, y_desc: &str, xs: &[f64], residuals: &[f64]) -> Result<String, String> {
    let (x_lo, x_hi) = (quantile(xs, 0.0), quantile(xs, 1.0));
    let pad = ((x_hi - x_lo) * 0.02).max(1e-9);
    let reach = quantile(residuals, 0.005)
        .abs()
        .max(quantile(residuals, 0.995).abs())
        .max(1e-9)
        * 1.1;
    let spread = spread_by_bin(xs, residuals);
    svg_plot(|root| {
        let mut chart = titled(root, caption)
            .build_cartesian_2d(x_lo - pad..x_hi + pad, -reach..reach)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .draw()
            .map_err(plot_error)?;
        let step = xs.len().div_ceil(MAX_POINTS).max(1);
        let points = xs
            .iter()
            .zip(residuals)
            .step_by(step)
            .map(|(&x, &r)| (x, r.clamp(-reach, reach)));
        chart
            .draw_series(points.map(|p| Circle::new(p, 2, series_color(0).mix(0.35).filled())))
            .map_err(plot_error)?;
        chart
            .draw_series(LineSeries::new([(x_lo - pad, 0.0), (x_hi + pad, 0.0)], BLACK.mix(0.6)))
            .map_err(plot_error)?;
        let band = series_color(4);
        for (sign, label) in [(1.0, true), (-1.0, false)] {
            let line = spread
                .iter()
                .map(|&(x, y, sd)| (x, (y + sign * sd).clamp(-reach, reach)));
            let drawn = chart
                .draw_series(LineSeries::new(line, band.stroke_width(2)))
                .map_err(plot_error)?;
            if label {
                drawn
                    .label("mean ± 1 sd, by decile")
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], band.stroke_width(2)));
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    })
}

/// One form's section: its tables, then its plots.
fn form_section(f: &FormFit) -> Result<String, String> {
    let form = f.form.as_str();
    let unit = if f.form.log_response() { "ln m" } else { "m" };
    let mut out = format!(
        "<section class=\"form\"><h2>{} <small>{}</small></h2>\n",
        escape(form),
        escape(f.form.equation())
    );
    let rows: Vec<Vec<String>> = f
        .fit
        .coefficients
        .iter()
        .map(|c| {
            vec![
                escape(&c.name),
                format!("{:.7}", c.estimate),
                format!("{:.7}", c.std_error),
                format!("{:.2}", c.t),
                format!("{:.4}", c.p),
            ]
        })
        .collect();
    out.push_str(&table(
        "coefficients",
        &["term", "coefficient", "std. error", "t", "P>|t|"],
        &rows,
    ));
    let fit = &f.fit;
    let mut stats = vec![
        vec!["observations".into(), fit.n.to_string()],
        vec!["R²".into(), format!("{:.4}", fit.r2)],
        vec!["adjusted R²".into(), format!("{:.4}", fit.adj_r2)],
        vec![
            format!("residual std. error ({unit})"),
            format!("{:.4}", fit.residual_se),
        ],
        vec!["F".into(), format!("{:.1} (p {})", fit.f, escape(&p_text(fit.f_p)))],
    ];
    if let Some(bp) = fit.breusch_pagan {
        stats.push(vec![
            "Breusch–Pagan LM".into(),
            format!("{:.1}, df {} (p {})", bp.lm, bp.df, escape(&p_text(bp.p))),
        ]);
    }
    for (name, vif) in &fit.vif {
        stats.push(vec![format!("VIF {}", escape(name)), format!("{vif:.1}")]);
    }
    out.push_str(&table("statistics", &["", ""], &stats));
    let residuals = f.design.residuals();
    let y_desc = format!("residual, {unit}");
    let mut plots = vec![residual_svg(
        format!("{form}: residuals against fitted values"),
        &format!("fitted value, {unit}"),
        &y_desc,
        &f.design.fitted,
        &residuals,
    )?];
    for (name, column) in f.form.regressor_names().iter().zip(&f.design.columns) {
        plots.push(residual_svg(
            format!("{form}: residuals against {name}"),
            &format!("{name} (box pixels)"),
            &y_desc,
            column,
            &residuals,
        )?);
    }
    let reach = 4.0 * fit.residual_se.max(1e-9);
    plots.push(histogram_svg(
        format!("{form}: the residuals' distribution"),
        &format!("residual, {unit} (ends: beyond 4 residual SEs)"),
        &residuals,
        (-reach, reach),
        reach / 20.0,
    )?);
    out.push_str(&figures(&plots));
    out.push_str("</section>\n");
    Ok(out)
}

/// The page of a fit: the ranking when there are several forms, then each form.
pub fn html(title: &str, fits: &[FormFit], text: &str) -> Result<String, String> {
    let mut page = page_start(title);
    if fits.len() > 1 {
        page.push_str("<h2>Forms ranked by adjusted R²</h2>\n");
        let rows: Vec<Vec<String>> = fits
            .iter()
            .map(|f| {
                vec![
                    escape(f.form.as_str()),
                    escape(f.form.equation()),
                    format!("{:.4}", f.fit.r2),
                    format!("{:.4}", f.fit.adj_r2),
                    format!("{:.4}", f.fit.residual_se),
                ]
            })
            .collect();
        page.push_str(&table(
            "ranking",
            &["form", "equation", "R²", "adj. R²", "resid. SE"],
            &rows,
        ));
        page.push_str(
            "<p>R² of the power forms is on ln distance, of the others on distance: compare within a kind.</p>\n",
        );
    }
    for f in fits {
        page.push_str(&form_section(f)?);
    }
    page.push_str(&page_end(text));
    Ok(page)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;
    use crate::distance::RegressionForm;
    use crate::eval::dataset::Sample;
    use crate::fit::regress::fit_form;
    use crate::geometry::BBox;

    /// Boxes whose distance is 1000 / h with an error that grows with distance.
    fn samples() -> Vec<Sample> {
        let camera = Camera::from_hfov(1242, 375, 81.0).unwrap();
        (0..400)
            .map(|i| {
                let h = 20.0 + (i % 200) as f64;
                let d = 1000.0 / h;
                let noise = if i % 2 == 0 { 0.05 } else { -0.05 } * d;
                let w = h * (1.2 + 0.05 * ((i * 7) % 10) as f64);
                Sample::car(i + 2, BBox::new(0.0, 0.0, w as f32, h as f32), d + noise, &camera)
            })
            .collect()
    }

    #[test]
    fn the_spread_of_heteroskedastic_residuals_widens_along_x() {
        let xs: Vec<f64> = (0..100).map(f64::from).collect();
        let ys: Vec<f64> = xs.iter().map(|x| if *x as i64 % 2 == 0 { *x } else { -*x }).collect();
        let spread = spread_by_bin(&xs, &ys);
        assert_eq!(spread.len(), 10);
        assert!(spread.windows(2).all(|w| w[1].2 > w[0].2), "{spread:?}");
    }

    #[test]
    fn a_form_has_its_tables_and_a_plot_per_regressor_and_more() {
        let data = samples();
        let refs: Vec<&Sample> = data.iter().collect();
        let classes = ["car".to_string()];
        let one = fit_form(RegressionForm::Interaction, &refs, &classes).unwrap();
        let page = html("fit <x>", std::slice::from_ref(&one), "text").unwrap();
        // Fitted values, three regressors, the histogram.
        assert_eq!(page.matches("<svg").count(), 5);
        assert!(page.contains("fit &lt;x&gt;"));
        for c in &one.fit.coefficients {
            assert!(page.contains(&format!("<td>{:.7}</td>", c.std_error)), "{}", c.name);
        }
        assert!(page.contains("Breusch–Pagan"));
        let two = fit_form(RegressionForm::HeightPower, &refs, &classes).unwrap();
        let page = html("all", &[one, two], "text").unwrap();
        assert_eq!(page.matches("<svg").count(), 5 + 3);
        assert!(page.contains("class=\"ranking\""));
    }
}
