//! The Bode plot: magnitude in dB (top) and phase in degrees (bottom) against frequency in Hz on a
//! logarithmic axis, several responses overlaid with a legend, resonant peaks marked.

use super::{color, draw_legend, finite_range, finite_segments, plot_err};
use plotters::prelude::*;

/// One frequency response to draw.
#[derive(Clone, Debug)]
pub struct BodeCurve {
    /// Legend entry (model label, with the channel for MIMO models).
    pub label: String,
    /// Frequencies in Hz, increasing, positive.
    pub freq_hz: Vec<f64>,
    /// Magnitude in dB.
    pub mag_db: Vec<f64>,
    /// Phase in degrees (unwrapped).
    pub phase_deg: Vec<f64>,
    /// Frequencies (Hz) of resonant peaks to mark on the magnitude panel.
    pub peaks_hz: Vec<f64>,
}

/// Draws the curves as an SVG document of `width × height` pixels.
pub fn bode_svg(title: &str, curves: &[BodeCurve], size: (u32, u32)) -> Result<String, String> {
    let freqs = curves.iter().flat_map(|c| c.freq_hz.iter()).filter(|f| f.is_finite() && **f > 0.0);
    let (fmin, fmax) = freqs.fold((f64::INFINITY, 0.0f64), |(lo, hi), &f| (lo.min(f), hi.max(f)));
    if !(fmin.is_finite() && fmax > fmin) {
        return Err("a Bode plot needs at least two distinct positive frequencies".into());
    }
    let (mlo, mhi) = finite_range(curves.iter().flat_map(|c| c.mag_db.iter()), 0.05)
        .ok_or("the magnitude has no finite value to draw")?;
    let (plo, phi) =
        finite_range(curves.iter().flat_map(|c| c.phase_deg.iter()), 0.05).unwrap_or((-180.0, 0.0));

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(plot_err)?;
        let panels = root.split_evenly((2, 1));

        let mut mag = ChartBuilder::on(&panels[0])
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d((fmin..fmax).log_scale(), mlo..mhi)
            .map_err(plot_err)?;
        mag.configure_mesh()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc("frequency [Hz]")
            .y_desc("magnitude [dB]")
            .x_label_formatter(&|f| format_hz(*f))
            .draw()
            .map_err(plot_err)?;
        for (i, c) in curves.iter().enumerate() {
            let style = ShapeStyle::from(&color(i)).stroke_width(2);
            let mut first = true;
            for seg in finite_segments(&c.freq_hz, &c.mag_db) {
                let series = mag.draw_series(LineSeries::new(seg, style)).map_err(plot_err)?;
                if first {
                    let legend_color = color(i);
                    series.label(c.label.clone()).legend(move |(x, y)| {
                        PathElement::new(
                            vec![(x, y), (x + 20, y)],
                            ShapeStyle::from(&legend_color).stroke_width(2),
                        )
                    });
                    first = false;
                }
            }
            // Resonant peaks: a circle at the peak, its frequency beside it.
            for &fp in &c.peaks_hz {
                if let Some(m) = interpolate(&c.freq_hz, &c.mag_db, fp) {
                    let col = color(i);
                    mag.draw_series(std::iter::once(Circle::new((fp, m), 4, col.filled())))
                        .map_err(plot_err)?;
                    mag.draw_series(std::iter::once(Text::new(
                        format!("{fp:.1} Hz"),
                        (fp, m),
                        ("sans-serif", 13).into_font().color(&col),
                    )))
                    .map_err(plot_err)?;
                }
            }
        }
        draw_legend(&mut mag, SeriesLabelPosition::LowerLeft)?;

        let mut phase = ChartBuilder::on(&panels[1])
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d((fmin..fmax).log_scale(), plo..phi)
            .map_err(plot_err)?;
        phase
            .configure_mesh()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc("frequency [Hz]")
            .y_desc("phase [deg]")
            .x_label_formatter(&|f| format_hz(*f))
            .draw()
            .map_err(plot_err)?;
        for (i, c) in curves.iter().enumerate() {
            let style = ShapeStyle::from(&color(i)).stroke_width(2);
            for seg in finite_segments(&c.freq_hz, &c.phase_deg) {
                phase.draw_series(LineSeries::new(seg, style)).map_err(plot_err)?;
            }
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

fn format_hz(f: f64) -> String {
    if f >= 1000.0 { format!("{}k", trim(f / 1000.0)) } else { trim(f) }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Linear interpolation of `y(x)` at `x0` on an increasing grid.
fn interpolate(x: &[f64], y: &[f64], x0: f64) -> Option<f64> {
    let i = x.iter().position(|&v| v >= x0)?;
    if i == 0 {
        return y.first().copied().filter(|v| v.is_finite());
    }
    let t = (x0 - x[i - 1]) / (x[i] - x[i - 1]);
    let v = y[i - 1] + t * (y[i] - y[i - 1]);
    v.is_finite().then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_two_curves_with_a_legend_and_axis_labels() {
        let f: Vec<f64> = (0..100).map(|i| 10f64.powf(1.0 + 2.0 * i as f64 / 99.0)).collect();
        let mag: Vec<f64> = f.iter().map(|x| -20.0 * (x / 100.0f64).log10().abs()).collect();
        let ph: Vec<f64> = f.iter().map(|x| -90.0 * x / 1000.0).collect();
        let curves = [
            BodeCurve {
                label: "P_I".into(),
                freq_hz: f.clone(),
                mag_db: mag.clone(),
                phase_deg: ph.clone(),
                peaks_hz: vec![100.0],
            },
            BodeCurve { label: "P_T".into(), freq_hz: f, mag_db: mag, phase_deg: ph, peaks_hz: vec![] },
        ];
        let svg = bode_svg("Bode", &curves, (800, 600)).unwrap();
        assert!(svg.starts_with("<svg"));
        for needle in
            ["magnitude [dB]", "phase [deg]", "frequency [Hz]", ">\nP_I\n", ">\nP_T\n", "100.0 Hz", "<text"]
        {
            assert!(svg.contains(needle), "missing {needle}");
        }
        assert!(bode_svg("x", &[], (800, 600)).is_err());
    }

    #[test]
    fn formats_frequencies() {
        assert_eq!(format_hz(1000.0), "1k");
        assert_eq!(format_hz(20.0), "20");
        assert_eq!(format_hz(0.5), "0.5");
        assert_eq!(interpolate(&[1.0, 2.0], &[0.0, 10.0], 1.5), Some(5.0));
    }
}
