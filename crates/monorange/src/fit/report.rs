//! Fits as a statistics package prints them: the coefficient table with its
//! diagnostics, and the forms ranked by adjusted R².

use std::fmt::Write;

use super::ols::OlsFit;
use super::regress::{fit_form, FormFit};
use crate::distance::RegressionForm;
use crate::eval::dataset::Sample;

fn stars(p: f64) -> &'static str {
    match p {
        p if p < 0.001 => "***",
        p if p < 0.01 => "**",
        p if p < 0.05 => "*",
        _ => "",
    }
}

/// A p value as text; below what a double can resolve, say so.
pub(super) fn p_text(p: f64) -> String {
    if p < 1e-16 {
        "< 1e-16".to_string()
    } else {
        format!("= {p:.3e}")
    }
}

/// The coefficient table of one fit, with R², F, Breusch–Pagan and VIF.
pub fn fit_table(form: RegressionForm, fit: &OlsFit) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "Form: {}    ({} observations)", form.equation(), fit.n);
    let _ = writeln!(
        out,
        "{:<14} {:>14} {:>12} {:>9} {:>9}",
        "term", "coefficient", "std. error", "t", "P>|t|"
    );
    for c in &fit.coefficients {
        let _ = writeln!(
            out,
            "{:<14} {:>14.7} {:>12.7} {:>9.2} {:>9.4} {}",
            c.name,
            c.estimate,
            c.std_error,
            c.t,
            c.p,
            stars(c.p)
        );
    }
    let _ = writeln!(
        out,
        "R² = {:.4}   adjusted R² = {:.4}   residual std. error = {:.4}   F = {:.1} (p {})",
        fit.r2,
        fit.adj_r2,
        fit.residual_se,
        fit.f,
        p_text(fit.f_p)
    );
    if let Some(bp) = fit.breusch_pagan {
        let verdict = if bp.p < 0.05 {
            "heteroskedastic: standard errors are optimistic"
        } else {
            "no evidence of heteroskedasticity"
        };
        let _ = writeln!(
            out,
            "Breusch–Pagan: LM = {:.1}, df = {}, p {} ({verdict})",
            bp.lm,
            bp.df,
            p_text(bp.p)
        );
    }
    if !fit.vif.is_empty() {
        let vifs: Vec<String> = fit.vif.iter().map(|(n, v)| format!("{n} {v:.1}")).collect();
        let _ = writeln!(out, "VIF: {} (above 10: strong multicollinearity)", vifs.join(", "));
    }
    out
}

/// Every regression form that can be fitted, best adjusted R² first.
pub fn rank_forms(samples: &[&Sample], classes: &[String]) -> Vec<FormFit> {
    let mut fits: Vec<FormFit> = RegressionForm::ALL
        .iter()
        .filter_map(|form| fit_form(*form, samples, classes))
        .collect();
    fits.sort_by(|a, b| b.fit.adj_r2.total_cmp(&a.fit.adj_r2));
    fits
}

/// The ranking as a table.
pub fn ranking_table(fits: &[FormFit], classes: &[String]) -> String {
    let mut out = String::new();
    let n = fits.first().map_or(0, |f| f.fit.n);
    let _ = writeln!(out, "Forms ranked by adjusted R² ({n} rows of {})", classes.join(","));
    let _ = writeln!(
        out,
        "{:<14} {:<32} {:>8} {:>8} {:>10} {:>9}",
        "form", "equation", "R²", "adj. R²", "resid. SE", "BP p"
    );
    for FormFit { form, fit: f, .. } in fits {
        let bp = f.breusch_pagan.map(|b| format!("{:.1e}", b.p)).unwrap_or_default();
        let _ = writeln!(
            out,
            "{:<14} {:<32} {:>8.4} {:>8.4} {:>10.4} {:>9}",
            form.as_str(),
            form.equation(),
            f.r2,
            f.adj_r2,
            f.residual_se,
            bp
        );
    }
    out.push_str("(R² of the power forms is on ln distance, of the others on distance: compare within a kind.)\n");
    out
}
