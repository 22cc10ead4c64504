//! A plain line chart: one or more curves `y(x)` with axis descriptions and a legend, optional
//! vertical markers (e.g. an optimum).

use super::{color, draw_legend, finite_range, finite_segments, plot_err};
use plotters::prelude::*;

/// One curve.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend entry.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (non-finite values leave gaps).
    pub y: Vec<f64>,
}

/// Axis descriptions and title of an [`xy_svg`] chart.
#[derive(Clone, Debug)]
pub struct Axes<'a> {
    /// Chart title.
    pub title: &'a str,
    /// X-axis description with unit.
    pub x_desc: &'a str,
    /// Y-axis description with unit.
    pub y_desc: &'a str,
}

/// Draws the curves, with a labelled dashed vertical line at each `(x, label)` marker.
pub fn xy_svg(
    axes: &Axes<'_>,
    curves: &[Curve],
    markers: &[(f64, String)],
    size: (u32, u32),
) -> Result<String, String> {
    let (x0, x1) = finite_range(curves.iter().flat_map(|c| c.x.iter()), 0.0).ok_or("nothing to draw")?;
    let (y0, y1) = finite_range(curves.iter().flat_map(|c| c.y.iter()), 0.05).ok_or("nothing to draw")?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(axes.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc(axes.x_desc)
            .y_desc(axes.y_desc)
            .draw()
            .map_err(plot_err)?;
        for (i, c) in curves.iter().enumerate() {
            let col = color(i);
            let mut first = true;
            for seg in finite_segments(&c.x, &c.y) {
                let s = chart.draw_series(LineSeries::new(seg, col.stroke_width(2))).map_err(plot_err)?;
                if first {
                    s.label(c.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                    });
                    first = false;
                }
            }
        }
        // Labels are staggered downwards so that neighbouring markers stay readable.
        for (i, (x, label)) in markers.iter().enumerate() {
            let grey = RGBColor(90, 90, 90);
            chart
                .draw_series(DashedLineSeries::new(vec![(*x, y0), (*x, y1)], 6, 4, grey.stroke_width(1)))
                .map_err(plot_err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (*x, y1 - (0.03 + 0.05 * i as f64) * (y1 - y0)),
                    ("sans-serif", 14).into_font().color(&grey),
                )))
                .map_err(plot_err)?;
        }
        if curves.len() > 1 {
            draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_curves_and_markers() {
        let x: Vec<f64> = (0..50).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|v| v * v).collect();
        let axes = Axes { title: "t", x_desc: "L3 [mm]", y_desc: "f [Hz]" };
        let c = [Curve { label: "a".into(), x: x.clone(), y: y.clone() }, Curve { label: "b".into(), x, y }];
        let svg = xy_svg(&axes, &c, &[(10.0, "optimum".into())], (700, 500)).unwrap();
        assert!(svg.contains("L3 [mm]") && svg.contains("optimum") && svg.contains(">\nb\n"));
    }
}
