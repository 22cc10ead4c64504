//! A plain line chart: one or more curves `y(x)` with axis descriptions and a legend, optional
//! vertical markers (e.g. an optimum).

use super::layout::{
    LegendEntry, LineStyle, Obstacles, draw_legend_strip, draw_text_at, legend_height, place_beside_vertical,
    plot_rect, text_height, text_width,
};
use super::{finite_range, finite_segments, plot_err};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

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

/// Draws the curves in the default styles, with a labelled dashed vertical line at each
/// `(x, label)` marker.
pub fn xy_svg(
    axes: &Axes<'_>,
    curves: &[Curve],
    markers: &[(f64, String)],
    size: (u32, u32),
) -> Result<String, String> {
    let styles: Vec<LineStyle> = (0..curves.len()).map(LineStyle::nth).collect();
    xy_svg_styled(axes, curves, &styles, markers, size)
}

/// Requested font size of the marker labels.
const MARKER_FONT: f64 = 14.0;
const MARKER_GREY: RGBColor = RGBColor(90, 90, 90);

/// Draws the curves, each in its style, with a dashed vertical line at each `(x, label)` marker:
/// the legend in a strip above the chart (when there is more than one curve), each marker's
/// label beside its line where it crosses no curve, line or other label (otherwise in the
/// legend, with the marker's abscissa).
pub fn xy_svg_styled(
    axes: &Axes<'_>,
    curves: &[Curve],
    styles: &[LineStyle],
    markers: &[(f64, String)],
    size: (u32, u32),
) -> Result<String, String> {
    if styles.len() != curves.len() {
        return Err(format!("{} curves but {} styles", curves.len(), styles.len()));
    }
    let (x0, x1) = finite_range(curves.iter().flat_map(|c| c.x.iter()), 0.0).ok_or("nothing to draw")?;
    let (y0, y1) = finite_range(curves.iter().flat_map(|c| c.y.iter()), 0.05).ok_or("nothing to draw")?;
    let width = f64::from(size.0);
    let marker_style = LineStyle::dashed(MARKER_GREY, 1, 6, 4);
    let entries: Vec<LegendEntry> = if curves.len() > 1 {
        curves
            .iter()
            .zip(styles)
            .map(|(c, s)| LegendEntry { style: Some(*s), text: c.label.clone() })
            .collect()
    } else {
        Vec::new()
    };
    let mut moved = vec![false; markers.len()];
    let mut svg = String::new();
    // A label moved into the legend can make it taller and move the chart: draw again until every
    // label has a place (each pass moves at least one).
    for _ in 0..=markers.len() {
        svg.clear();
        let mut legend = entries.clone();
        for ((x, label), m) in markers.iter().zip(&moved) {
            if *m {
                legend.push(LegendEntry {
                    style: Some(marker_style),
                    text: format!("{label} (at {})", crate::commands::fmt_g(*x)),
                });
            }
        }
        let legend_h = legend_height(&legend, width - 30.0);
        let mut unplaced = Vec::new();
        {
            let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
            root.fill(&WHITE).map_err(plot_err)?;
            root.draw(&Text::new(
                axes.title.to_string(),
                ((width / 2.0) as i32, 8),
                TextStyle::from(("sans-serif", 22).into_font()).pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(plot_err)?;
            let legend_box = draw_legend_strip(&root, &legend, 15.0, 36.0, width - 30.0)?;
            let (_, body) = root.split_vertically((36.0 + legend_h + 4.0) as u32);
            let mut chart = ChartBuilder::on(&body)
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
            let area = plot_rect(chart.plotting_area().get_pixel_range());
            let mut obstacles = Obstacles::default();
            obstacles.add_box(legend_box);
            for (c, style) in curves.iter().zip(styles) {
                for seg in finite_segments(&c.x, &c.y) {
                    let px: Vec<(i32, i32)> = seg.iter().map(|p| chart.backend_coord(p)).collect();
                    obstacles.add_polyline(&px);
                    style.draw_pixels(&root, &px)?;
                }
            }
            let lines: Vec<[(i32, i32); 2]> = markers
                .iter()
                .map(|(x, _)| [chart.backend_coord(&(*x, y0)), chart.backend_coord(&(*x, y1))])
                .collect();
            for l in &lines {
                obstacles.add_polyline(l);
                marker_style.draw_pixels(&root, l)?;
            }
            for (i, ((_, label), l)) in markers.iter().zip(&lines).enumerate() {
                if moved[i] {
                    continue;
                }
                let (w, h) = (text_width(label, MARKER_FONT), text_height(MARKER_FONT));
                match place_beside_vertical(&obstacles, &area, f64::from(l[0].0), w, h) {
                    Some(r) => {
                        draw_text_at(&root, label, &r, MARKER_FONT, MARKER_GREY)?;
                        obstacles.add_box(r);
                    }
                    None => unplaced.push(i),
                }
            }
            root.present().map_err(plot_err)?;
        }
        if unplaced.is_empty() {
            break;
        }
        for i in unplaced {
            moved[i] = true;
        }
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
