//! The figures of the report, drawn with the shared plotters helpers of [`crate::plot`]: each is
//! an SVG document (a string) with a file name, a title and a caption saying how it was made.

use crate::error::{CliError, CliResult};
use crate::plot::bode::{BodeCurve, BodeStyle, bode_svg, bode_svg_styled};
use crate::plot::layout::LineStyle;
use crate::plot::xy::{Axes, Curve, xy_svg_styled};
use lti::StateSpace;

/// One figure of the report.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// File name in the output folder (`fig05_p_i.svg`).
    pub file: String,
    /// Short title (also the heading in the report).
    pub title: String,
    /// What is shown and how it was computed.
    pub caption: String,
    /// The SVG document.
    pub svg: String,
}

impl Figure {
    /// A figure from its parts; a drawing error becomes a job error naming the file.
    pub fn new(file: &str, title: &str, caption: String, svg: Result<String, String>) -> CliResult<Figure> {
        let svg = svg.map_err(|e| CliError::job(format!("figure {file}: {e}")))?;
        Ok(Figure { file: file.into(), title: title.into(), caption, svg })
    }
}

/// Size of the Bode figures (px).
pub const BODE_SIZE: (u32, u32) = (900, 680);
/// Size of the line charts (px).
pub const XY_SIZE: (u32, u32) = (900, 520);

/// The Bode curve of a SISO model on `freqs` (Hz), normalised to 0 dB at DC when `normalise`;
/// `peaks_hz` are marked.
pub fn bode_curve(
    label: &str,
    sys: &StateSpace,
    freqs: &[f64],
    normalise: bool,
    peaks_hz: Vec<f64>,
) -> CliResult<BodeCurve> {
    let fr =
        sys.freq_response(freqs).map_err(|e| CliError::job(format!("frequency response of {label}: {e}")))?;
    let fr = if normalise {
        fr.normalized_to_dc(sys).map_err(|e| CliError::job(format!("DC normalisation of {label}: {e}")))?
    } else {
        fr
    };
    Ok(BodeCurve {
        label: label.into(),
        freq_hz: freqs.to_vec(),
        mag_db: fr.magnitude_db(0, 0),
        phase_deg: fr.phase_deg(0, 0),
        peaks_hz,
    })
}

/// A Bode figure of several curves.
pub fn bode_figure(file: &str, title: &str, caption: String, curves: &[BodeCurve]) -> CliResult<Figure> {
    Figure::new(file, title, caption, bode_svg(title, curves, BODE_SIZE))
}

/// A Bode figure of several curves, each in its style.
pub fn bode_figure_styled(
    file: &str,
    title: &str,
    caption: String,
    curves: &[BodeCurve],
    styles: &[BodeStyle],
) -> CliResult<Figure> {
    Figure::new(file, title, caption, bode_svg_styled(title, curves, styles, BODE_SIZE))
}

/// A line chart; `styles` `None` draws the curves in the default styles.
pub fn xy_figure(
    file: &str,
    title: &str,
    axes: (&str, &str),
    caption: String,
    curves: &[Curve],
    styles: Option<&[LineStyle]>,
    markers: &[(f64, String)],
) -> CliResult<Figure> {
    let ax = Axes { title, x_desc: axes.0, y_desc: axes.1 };
    let default: Vec<LineStyle> = (0..curves.len()).map(LineStyle::nth).collect();
    Figure::new(
        file,
        title,
        caption,
        xy_svg_styled(&ax, curves, styles.unwrap_or(&default), markers, XY_SIZE),
    )
}

/// A reference line (a constant of the model, drawn across the chart): black, dashed.
pub fn reference_style() -> LineStyle {
    LineStyle::dashed(plotters::style::RGBColor(0, 0, 0), 2, 9, 5)
}

/// A curve from `(x, y)` pairs.
pub fn curve(label: &str, points: impl IntoIterator<Item = (f64, f64)>) -> Curve {
    let (x, y) = points.into_iter().unzip();
    Curve { label: label.into(), x, y }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lti::mat;

    #[test]
    fn a_normalised_bode_curve_starts_at_0_db() {
        let sys = StateSpace::continuous(
            mat(&[&[0.0, 1.0], &[-1e6, -200.0]]),
            mat(&[&[0.0], &[3.0]]),
            mat(&[&[1.0, 0.0]]),
            mat(&[&[0.0]]),
        )
        .unwrap();
        let freqs = lti::freq::log_space(0.01, 1000.0, 50);
        let c = bode_curve("G", &sys, &freqs, true, vec![]).unwrap();
        assert!(c.mag_db[0].abs() < 1e-6, "{}", c.mag_db[0]);
        let f = bode_figure("g.svg", "G", "caption".into(), &[c]).unwrap();
        assert!(f.svg.contains("<svg") && f.svg.contains("</svg>"));
        let bad = Figure::new("x.svg", "x", String::new(), Err("nothing".into())).unwrap_err();
        assert!(bad.message.contains("x.svg"));
    }
}
