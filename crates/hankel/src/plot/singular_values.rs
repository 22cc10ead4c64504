//! The singular values of identification as a stem plot on a logarithmic axis, with the chosen
//! order marked: the first `n` stems (the kept states) in one colour, the rest in grey, and a
//! dashed line between `n` and `n + 1`, where the gap that decided the order should be.

use super::{color, plot_err};
use plotters::prelude::*;

/// Draws `values` (in decreasing order; zeros are drawn at the axis floor) as an SVG document.
pub fn singular_values_svg(
    title: &str,
    values: &[f64],
    chosen_order: Option<usize>,
    size: (u32, u32),
) -> Result<String, String> {
    if values.is_empty() {
        return Err("there are no singular values to draw".into());
    }
    let positive = values.iter().copied().filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = positive.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    if hi.is_nan() || hi <= 0.0 {
        return Err("every singular value is zero or not finite".into());
    }
    let floor = (lo / 3.0).max(hi * 1e-17);
    let top = hi * 3.0;
    let n = values.len();

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(0.5f64..(n as f64 + 0.5), (floor..top).log_scale())
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc("index i")
            .y_desc("singular value σ_i")
            .x_labels(n.min(25))
            .x_label_formatter(&|x| format!("{}", x.round() as i64))
            .y_label_formatter(&|y| format!("{y:.1e}"))
            .draw()
            .map_err(plot_err)?;
        let kept = color(0);
        let dropped = RGBColor(150, 150, 150);
        let order = chosen_order.unwrap_or(0);
        for (i, &v) in values.iter().enumerate() {
            let x = (i + 1) as f64;
            let y = if v.is_finite() && v > floor { v } else { floor };
            let col = if i < order { kept } else { dropped };
            chart
                .draw_series(std::iter::once(PathElement::new(vec![(x, floor), (x, y)], col.stroke_width(2))))
                .map_err(plot_err)?;
            chart.draw_series(std::iter::once(Circle::new((x, y), 4, col.filled()))).map_err(plot_err)?;
        }
        if let Some(order) = chosen_order {
            let x = order as f64 + 0.5;
            let red = color(1);
            chart
                .draw_series(DashedLineSeries::new(vec![(x, floor), (x, top)], 6, 4, red.stroke_width(2)))
                .map_err(plot_err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("order {order}"),
                    (x + 0.2, top / 2.0),
                    ("sans-serif", 16).into_font().color(&red),
                )))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_the_order_and_survives_zeros() {
        // SLICOT IB01AD's first singular values (dryer data).
        let sv = [69.8841, 14.9963, 3.6675, 1.9677, 0.3000, 0.2078, 0.1651, 0.0, 0.1];
        let svg = singular_values_svg("singular values", &sv, Some(4), (800, 500)).unwrap();
        assert!(svg.contains("order 4"));
        assert!(svg.contains("singular value"));
        assert!(singular_values_svg("x", &[0.0], None, (800, 500)).is_err());
        assert!(singular_values_svg("x", &[], None, (800, 500)).is_err());
    }
}
