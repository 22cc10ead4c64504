//! Measured against simulated signals: one panel per channel sharing the time axis.

use super::layout::{LegendEntry, LineStyle, draw_legend_strip, legend_height};
use super::{color, decimate, finite_range, plot_err};
use plotters::prelude::*;

/// One panel: a y-axis label (with unit) and its curves `(legend, values)`.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Y-axis description, e.g. `y1 [V]`.
    pub y_desc: String,
    /// Curves drawn in this panel, each `(legend label, samples)` on the common time axis.
    pub curves: Vec<(String, Vec<f64>)>,
}

/// Largest number of points drawn per curve (long records are thinned, keeping extremes).
const MAX_POINTS: usize = 4000;

/// Draws the panels over the time axis `t` (seconds) as an SVG document.
pub fn time_series_svg(title: &str, t: &[f64], panels: &[Panel], width: u32) -> Result<String, String> {
    if panels.is_empty() || t.len() < 2 {
        return Err("a time-series plot needs at least one panel and two samples".into());
    }
    let (t0, t1) = (t[0], t[t.len() - 1]);
    if t1.is_nan() || t0.is_nan() || t1 <= t0 {
        return Err("the time axis must increase".into());
    }
    let height = 120 + 260 * panels.len() as u32;
    let mut svg = String::new();
    {
        let canvas = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        canvas.fill(&WHITE).map_err(plot_err)?;
        let root = canvas.titled(title, ("sans-serif", 22)).map_err(plot_err)?;
        let areas = root.split_evenly((panels.len(), 1));
        for (panel, full) in panels.iter().zip(&areas) {
            // The legend in a strip above the panel's data, not over them.
            let entries: Vec<LegendEntry> = panel
                .curves
                .iter()
                .enumerate()
                .map(|(i, (label, _))| LegendEntry { style: Some(line_style(i)), text: label.clone() })
                .collect();
            let (fx, fy) = full.get_base_pixel();
            let strip_w = f64::from(full.dim_in_pixel().0) - 95.0;
            let legend_h = legend_height(&entries, strip_w);
            draw_legend_strip(&canvas, &entries, f64::from(fx) + 85.0, f64::from(fy) + 4.0, strip_w)?;
            let (_, area) = full.split_vertically((legend_h + 6.0) as u32);
            let area = &area;
            let (lo, hi) =
                finite_range(panel.curves.iter().flat_map(|(_, v)| v.iter()), 0.05).unwrap_or((-1.0, 1.0));
            let mut chart = ChartBuilder::on(area)
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(75)
                .build_cartesian_2d(t0..t1, lo..hi)
                .map_err(plot_err)?;
            chart
                .configure_mesh()
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .x_desc("time [s]")
                .y_desc(panel.y_desc.as_str())
                .draw()
                .map_err(plot_err)?;
            for (i, (label, values)) in panel.curves.iter().enumerate() {
                let (xs, ys) = decimate(t, values, MAX_POINTS);
                let _ = label;
                let s = line_style(i);
                let style = ShapeStyle::from(&s.color).stroke_width(s.width);
                let points: Vec<(f64, f64)> = xs.into_iter().zip(ys).filter(|(_, y)| y.is_finite()).collect();
                chart.draw_series(LineSeries::new(points, style)).map_err(plot_err)?;
            }
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// The first curve of a panel (the measurement) is drawn wider than the others.
fn line_style(i: usize) -> LineStyle {
    LineStyle::solid(color(i), if i == 0 { 2 } else { 1 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_measured_and_simulated() {
        let t: Vec<f64> = (0..20_000).map(|i| i as f64 * 1e-4).collect();
        let y: Vec<f64> = t.iter().map(|x| (100.0 * x).sin()).collect();
        let yhat: Vec<f64> = y.iter().map(|v| 0.9 * v).collect();
        let panel = Panel {
            y_desc: "y [m]".into(),
            curves: vec![("measured".into(), y), ("simulated".into(), yhat)],
        };
        let svg = time_series_svg("validation", &t, &[panel], 900).unwrap();
        for needle in ["time [s]", "y [m]", ">\nmeasured\n", ">\nsimulated\n"] {
            assert!(svg.contains(needle), "missing {needle}");
        }
        // Thinned: far fewer than 2 × 20 000 points are written.
        assert!(svg.len() < 400_000, "{}", svg.len());
    }
}
