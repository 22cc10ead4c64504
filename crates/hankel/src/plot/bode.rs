//! The Bode plot: magnitude in dB (top) and phase in degrees (bottom) against frequency in Hz on a
//! logarithmic axis, several responses overlaid with a legend, resonant peaks marked.

use super::layout::{
    LegendEntry, LineStyle, Obstacles, draw_legend_strip, draw_text_at, legend_height, place_near, plot_rect,
    text_height, text_width,
};
use super::{finite_range, finite_segments, plot_err};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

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

/// A confidence band about a curve: the magnitude and phase between `lo` and `hi` at each of
/// the curve's frequencies, shaded in the curve's colour.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfidenceBand {
    /// Lower edge of the magnitude band, dB.
    pub mag_db_lo: Vec<f64>,
    /// Upper edge of the magnitude band, dB.
    pub mag_db_hi: Vec<f64>,
    /// Lower edge of the phase band, degrees (unwrapped like the curve).
    pub phase_deg_lo: Vec<f64>,
    /// Upper edge of the phase band, degrees.
    pub phase_deg_hi: Vec<f64>,
}

/// How one curve of a Bode plot is drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct BodeStyle {
    /// The line.
    pub line: LineStyle,
    /// The phase is drawn only up to this frequency (Hz): beyond the band a model was fitted in,
    /// its phase carries no information and would set the axis.
    pub phase_up_to_hz: Option<f64>,
    /// Written before a peak's frequency in its label (`"P_I "`), to tell close peaks apart.
    pub peak_prefix: String,
    /// The peaks' frequencies go into the legend entry, not beside the markers (for many
    /// curves whose peaks crowd one place).
    pub peaks_in_legend: bool,
}

impl BodeStyle {
    /// The `i`-th default style ([`LineStyle::nth`], the whole phase, no prefix).
    pub fn nth(i: usize) -> BodeStyle {
        BodeStyle {
            line: LineStyle::nth(i),
            phase_up_to_hz: None,
            peak_prefix: String::new(),
            peaks_in_legend: false,
        }
    }
}

/// Requested font size of the peak labels.
const PEAK_FONT: f64 = 14.0;
/// Radius of a peak marker (px).
const MARKER_R: i32 = 4;

/// Draws the curves as an SVG document of `width × height` pixels, in the default styles.
pub fn bode_svg(title: &str, curves: &[BodeCurve], size: (u32, u32)) -> Result<String, String> {
    let styles: Vec<BodeStyle> = (0..curves.len()).map(BodeStyle::nth).collect();
    bode_svg_styled(title, curves, &styles, size)
}

/// Draws the curves, each in its style, as an SVG document of `width × height` pixels: the
/// legend in a strip above the panels, each peak marked by a circle and labelled where the
/// label crosses no curve, marker or other label (otherwise its frequency joins the curve's
/// legend entry).
pub fn bode_svg_styled(
    title: &str,
    curves: &[BodeCurve],
    styles: &[BodeStyle],
    size: (u32, u32),
) -> Result<String, String> {
    draw_bode(title, curves, styles, &vec![None; curves.len()], size)
}

/// Draws the curves in the default styles with a shaded confidence band about each curve that
/// has one (`bands[i]` belongs to `curves[i]`).
pub fn bode_svg_with_bands(
    title: &str,
    curves: &[BodeCurve],
    bands: &[Option<ConfidenceBand>],
    size: (u32, u32),
) -> Result<String, String> {
    let styles: Vec<BodeStyle> = (0..curves.len()).map(BodeStyle::nth).collect();
    draw_bode(title, curves, &styles, bands, size)
}

fn draw_bode(
    title: &str,
    curves: &[BodeCurve],
    styles: &[BodeStyle],
    bands: &[Option<ConfidenceBand>],
    size: (u32, u32),
) -> Result<String, String> {
    if styles.len() != curves.len() || bands.len() != curves.len() {
        return Err(format!("{} curves but {} styles and {} bands", curves.len(), styles.len(), bands.len()));
    }
    let figure = Figure { title, curves, styles, bands, size, axes: Axes::of(curves, styles, bands)? };
    let entries = legend_entries(curves, styles);
    // A label that fits nowhere moves into its curve's legend entry, which may make the legend
    // taller and move the panels: the figure is drawn again until every label has a place.
    let mut moved: Vec<Vec<f64>> = curves
        .iter()
        .zip(styles)
        .map(|(c, s)| if s.peaks_in_legend { c.peaks_hz.clone() } else { Vec::new() })
        .collect();
    let mut legend_entries = entries.clone();
    let mut svg = String::new();
    // Each pass moves at least one more label into the legend, so this ends.
    let total_peaks: usize = curves.iter().map(|c| c.peaks_hz.len()).sum();
    for _ in 0..=total_peaks {
        svg.clear();
        for (i, m) in moved.iter().enumerate() {
            if !m.is_empty() {
                let list: Vec<String> = m.iter().map(|f| format!("{f:.1}")).collect();
                legend_entries[i].text = format!("{}: peak {} Hz", entries[i].text, list.join(", "));
            }
        }
        let unplaced = figure.draw(&mut svg, &legend_entries, &moved)?;
        if unplaced.iter().all(Vec::is_empty) {
            break;
        }
        for (m, u) in moved.iter_mut().zip(unplaced) {
            m.extend(u);
        }
    }
    Ok(svg)
}

/// The axes' ranges of a Bode plot, and each curve's phase as drawn.
struct Axes {
    /// The frequency range (Hz).
    freq: (f64, f64),
    /// The magnitude range (dB), bands included.
    mag: (f64, f64),
    /// The phase range (degrees), bands included.
    phase: (f64, f64),
    /// Each curve's phase, `NaN` beyond its style's `phase_up_to_hz`.
    phases: Vec<Vec<f64>>,
}

impl Axes {
    fn of(
        curves: &[BodeCurve],
        styles: &[BodeStyle],
        bands: &[Option<ConfidenceBand>],
    ) -> Result<Axes, String> {
        let freqs = curves.iter().flat_map(|c| c.freq_hz.iter()).filter(|f| f.is_finite() && **f > 0.0);
        let (fmin, fmax) = freqs.fold((f64::INFINITY, 0.0f64), |(lo, hi), &f| (lo.min(f), hi.max(f)));
        if !(fmin.is_finite() && fmax > fmin) {
            return Err("a Bode plot needs at least two distinct positive frequencies".into());
        }
        let band_mags = bands.iter().flatten().flat_map(|b| b.mag_db_lo.iter().chain(&b.mag_db_hi));
        let mag = finite_range(curves.iter().flat_map(|c| c.mag_db.iter()).chain(band_mags), 0.05)
            .ok_or("the magnitude has no finite value to draw")?;
        // The phase as drawn: each curve up to its band's end.
        let phases: Vec<Vec<f64>> = curves
            .iter()
            .zip(styles)
            .map(|(c, s)| {
                c.freq_hz
                    .iter()
                    .zip(&c.phase_deg)
                    .map(|(&f, &p)| if s.phase_up_to_hz.is_some_and(|top| f > top) { f64::NAN } else { p })
                    .collect()
            })
            .collect();
        let band_phases = bands
            .iter()
            .zip(curves)
            .zip(styles)
            .filter_map(|((b, c), s)| b.as_ref().map(|b| (b, c, s)))
            .flat_map(|(b, c, s)| {
                c.freq_hz
                    .iter()
                    .zip(b.phase_deg_lo.iter().zip(&b.phase_deg_hi))
                    .filter(move |(f, _)| !s.phase_up_to_hz.is_some_and(|top| **f > top))
                    .flat_map(|(_, (lo, hi))| [*lo, *hi])
            })
            .collect::<Vec<f64>>();
        let phase = finite_range(phases.iter().flatten().chain(&band_phases), 0.05).unwrap_or((-180.0, 0.0));
        Ok(Axes { freq: (fmin, fmax), mag, phase, phases })
    }
}

/// One legend entry per curve, and a last one naming the curves whose phase stops early.
fn legend_entries(curves: &[BodeCurve], styles: &[BodeStyle]) -> Vec<LegendEntry> {
    let mut entries: Vec<LegendEntry> = curves
        .iter()
        .zip(styles)
        .map(|(c, s)| LegendEntry { style: Some(s.line), text: c.label.clone() })
        .collect();
    if styles.iter().any(|s| s.phase_up_to_hz.is_some()) {
        let cut: Vec<String> = curves
            .iter()
            .zip(styles)
            .filter_map(|(c, s)| s.phase_up_to_hz.map(|f| format!("{} above {} Hz", c.label, format_hz(f))))
            .collect();
        entries.push(LegendEntry { style: None, text: format!("phase not drawn: {}", cut.join(", ")) });
    }
    entries
}

/// What a Bode figure draws, and how.
struct Figure<'a> {
    title: &'a str,
    curves: &'a [BodeCurve],
    styles: &'a [BodeStyle],
    bands: &'a [Option<ConfidenceBand>],
    size: (u32, u32),
    axes: Axes,
}

/// The SVG backend's drawing area.
type Area<'s> = DrawingArea<SVGBackend<'s>, plotters::coord::Shift>;

impl Figure<'_> {
    /// Draws the whole figure into `svg` with this legend, the peaks of `moved` labelled only
    /// there; returns, per curve, the peaks whose label found no place.
    fn draw(
        &self,
        svg: &mut String,
        legend: &[LegendEntry],
        moved: &[Vec<f64>],
    ) -> Result<Vec<Vec<f64>>, String> {
        let width = f64::from(self.size.0);
        let legend_h = legend_height(legend, width - 20.0);
        let root = SVGBackend::with_string(svg, self.size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let header = 34.0 + legend_h;
        let (top, body) = root.split_vertically(header as u32);
        top.draw(&Text::new(
            self.title.to_string(),
            ((width / 2.0) as i32, 6),
            TextStyle::from(("sans-serif", 22).into_font()).pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(plot_err)?;
        let legend_box = draw_legend_strip(&root, legend, 10.0, 32.0, width - 20.0)?;
        let panels = body.split_evenly((2, 1));
        let (ticks, unplaced) = self.draw_magnitude(&root, &panels[0], legend_box, moved)?;
        self.draw_phase(&root, &panels[1], &ticks)?;
        root.present().map_err(plot_err)?;
        Ok(unplaced)
    }

    /// The magnitude panel: bands, curves, peak markers and the labels that find a place
    /// (crossing no curve, marker, legend or other label). Returns the frequency ticks (value,
    /// pixel column) for the phase panel and the peaks left without a label.
    #[allow(clippy::type_complexity)]
    fn draw_magnitude(
        &self,
        root: &Area<'_>,
        panel: &Area<'_>,
        legend_box: super::layout::Rect,
        moved: &[Vec<f64>],
    ) -> Result<(Vec<(f64, i32)>, Vec<Vec<f64>>), String> {
        let ((fmin, fmax), (mlo, mhi)) = (self.axes.freq, self.axes.mag);
        let (curves, styles) = (self.curves, self.styles);
        let mag = frequency_chart(panel, (fmin, fmax), (mlo, mhi), "magnitude [dB]")?;
        let ticks: Vec<(f64, i32)> =
            frequency_ticks(fmin, fmax).into_iter().map(|f| (f, mag.backend_coord(&(f, mlo)).0)).collect();
        draw_frequency_labels(root, &ticks, plot_rect(mag.plotting_area().get_pixel_range()).y1)?;
        let area = plot_rect(mag.plotting_area().get_pixel_range());
        let mut obstacles = Obstacles::default();
        obstacles.add_box(legend_box);
        let mut mag_pixels = Vec::new();
        for c in curves {
            let segs: Vec<Vec<(i32, i32)>> = finite_segments(&c.freq_hz, &c.mag_db)
                .into_iter()
                .map(|seg| seg.iter().map(|p| mag.backend_coord(p)).collect())
                .collect();
            for s in &segs {
                obstacles.add_polyline(s);
            }
            mag_pixels.push(segs);
        }
        let mut markers = Vec::new();
        for (i, c) in curves.iter().enumerate() {
            for &fp in &c.peaks_hz {
                if let Some(m) = interpolate(&c.freq_hz, &c.mag_db, fp) {
                    let px = mag.backend_coord(&(fp, m));
                    obstacles.add_marker(px, f64::from(MARKER_R));
                    markers.push((i, fp, px));
                }
            }
        }
        for (i, (c, b)) in curves.iter().zip(self.bands).enumerate() {
            if let Some(b) = b {
                for px in
                    band_polygons(&c.freq_hz, &b.mag_db_lo, &b.mag_db_hi, None, |p| mag.backend_coord(p))
                {
                    root.draw(&Polygon::new(px, styles[i].line.color.mix(0.18).filled()))
                        .map_err(plot_err)?;
                }
            }
        }
        for (i, segs) in mag_pixels.iter().enumerate() {
            for s in segs {
                styles[i].line.draw_pixels(root, s)?;
            }
        }
        for &(i, _, px) in &markers {
            root.draw(&Circle::new(px, MARKER_R, styles[i].line.color.filled())).map_err(plot_err)?;
        }
        let mut unplaced: Vec<Vec<f64>> = vec![Vec::new(); curves.len()];
        for &(i, fp, px) in &markers {
            if moved[i].contains(&fp) {
                continue;
            }
            let text = format!("{}{fp:.1} Hz", styles[i].peak_prefix);
            let (w, h) = (text_width(&text, PEAK_FONT), text_height(PEAK_FONT));
            match place_near(&obstacles, &area, (f64::from(px.0), f64::from(px.1)), w, h) {
                Some(r) => {
                    draw_text_at(root, &text, &r, PEAK_FONT, styles[i].line.color)?;
                    obstacles.add_box(r);
                }
                None => unplaced[i].push(fp),
            }
        }
        Ok((ticks, unplaced))
    }

    /// The phase panel: bands and curves, each up to its style's `phase_up_to_hz`.
    fn draw_phase(&self, root: &Area<'_>, panel: &Area<'_>, ticks: &[(f64, i32)]) -> Result<(), String> {
        let ((fmin, fmax), (plo, phi)) = (self.axes.freq, self.axes.phase);
        let (curves, styles) = (self.curves, self.styles);
        let phase = frequency_chart(panel, (fmin, fmax), (plo, phi), "phase [deg]")?;
        draw_frequency_labels(root, ticks, plot_rect(phase.plotting_area().get_pixel_range()).y1)?;
        for (i, (c, b)) in curves.iter().zip(self.bands).enumerate() {
            if let Some(b) = b {
                let top = styles[i].phase_up_to_hz;
                for px in band_polygons(&c.freq_hz, &b.phase_deg_lo, &b.phase_deg_hi, top, |p| {
                    phase.backend_coord(p)
                }) {
                    root.draw(&Polygon::new(px, styles[i].line.color.mix(0.18).filled()))
                        .map_err(plot_err)?;
                }
            }
        }
        for (i, c) in curves.iter().enumerate() {
            for seg in finite_segments(&c.freq_hz, &self.axes.phases[i]) {
                let px: Vec<(i32, i32)> = seg.iter().map(|p| phase.backend_coord(p)).collect();
                styles[i].line.draw_pixels(root, &px)?;
            }
        }
        Ok(())
    }
}

/// A panel's chart: a logarithmic frequency axis (its labels drawn apart, by
/// [`draw_frequency_labels`]) against `y` in a linear range, with its mesh.
fn frequency_chart<'a, 's>(
    panel: &'a Area<'s>,
    (fmin, fmax): (f64, f64),
    (ylo, yhi): (f64, f64),
    y_desc: &str,
) -> Result<ChartContext<'a, SVGBackend<'s>, Cartesian2d<LogCoord<f64>, RangedCoordf64>>, String> {
    let mut chart = ChartBuilder::on(panel)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d((fmin..fmax).log_scale(), ylo..yhi)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .x_desc("frequency [Hz]")
        .y_desc(y_desc)
        .x_label_formatter(&|_| String::new())
        .draw()
        .map_err(plot_err)?;
    Ok(chart)
}

/// The band between `lo` and `hi` as pixel polygons, one per run of finite values (up to `top`
/// Hz when given): the upper edge left to right, then the lower edge back.
fn band_polygons(
    freq: &[f64],
    lo: &[f64],
    hi: &[f64],
    top: Option<f64>,
    to_px: impl Fn(&(f64, f64)) -> (i32, i32),
) -> Vec<Vec<(i32, i32)>> {
    let mut out = Vec::new();
    let mut run: Vec<usize> = Vec::new();
    let ok = |k: usize| {
        lo[k].is_finite() && hi[k].is_finite() && freq[k] > 0.0 && !top.is_some_and(|t| freq[k] > t)
    };
    let mut flush = |run: &mut Vec<usize>| {
        if run.len() >= 2 {
            let mut px: Vec<(i32, i32)> = run.iter().map(|&k| to_px(&(freq[k], hi[k]))).collect();
            px.extend(run.iter().rev().map(|&k| to_px(&(freq[k], lo[k]))));
            out.push(px);
        }
        run.clear();
    };
    for k in 0..freq.len().min(lo.len()).min(hi.len()) {
        if ok(k) {
            run.push(k);
        } else {
            flush(&mut run);
        }
    }
    flush(&mut run);
    out
}

/// The labelled frequencies of an axis from `fmin` to `fmax`: 1, 2 and 5 of each decade
/// (1 only when the range spans more than two decades), and both ends unless a label is near.
fn frequency_ticks(fmin: f64, fmax: f64) -> Vec<f64> {
    let steps: &[f64] = if fmax / fmin > 300.0 { &[1.0] } else { &[1.0, 2.0, 5.0] };
    let mut ticks = Vec::new();
    let mut decade = 10f64.powf(fmin.log10().floor());
    while decade <= fmax {
        for &k in steps {
            let f = k * decade;
            if f >= fmin * (1.0 - 1e-9) && f <= fmax * (1.0 + 1e-9) {
                ticks.push(f);
            }
        }
        decade *= 10.0;
    }
    // The ends are labelled unless a label is already (nearly) there; labels that would then
    // touch are thinned when drawn.
    let near = |f: f64| ticks.iter().any(|&t| (t / f).log10().abs() < 0.02);
    let (lo, hi) = (near(fmin), near(fmax));
    if !lo {
        ticks.insert(0, fmin);
    }
    if !hi {
        ticks.push(fmax);
    }
    ticks
}

/// Writes the frequency labels centred under their ticks, `y` the bottom of the plotting area.
fn draw_frequency_labels<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    ticks: &[(f64, i32)],
    y: f64,
) -> Result<(), String> {
    let half_width = |f: f64| 0.5 * text_width(&format_hz(f), 14.0) + 4.0;
    let n = ticks.len();
    let mut kept: Vec<(f64, i32)> = Vec::new();
    for (i, &(f, x)) in ticks.iter().enumerate() {
        let is_end = i == 0 || i + 1 == n;
        let clear_of = |&(g, y): &(f64, i32)| (f64::from(x - y)).abs() > half_width(f) + half_width(g);
        let clear_of_ends = [ticks[0], ticks[n - 1]].iter().filter(|t| t.0 != f).all(clear_of);
        if is_end || (kept.iter().all(clear_of) && clear_of_ends) {
            kept.push((f, x));
        }
    }
    for &(f, x) in &kept {
        area.draw(&Text::new(
            format_hz(f),
            (x, (y + 6.0) as i32),
            TextStyle::from(("sans-serif", 14).into_font()).pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(plot_err)?;
    }
    Ok(())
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
    fn frequency_ticks_cover_the_ends() {
        assert_eq!(frequency_ticks(40.0, 400.0), vec![40.0, 50.0, 100.0, 200.0, 400.0]);
        let wide = frequency_ticks(10.0, 4900.0);
        assert_eq!(wide, vec![10.0, 100.0, 1000.0, 4900.0]);
    }

    #[test]
    fn formats_frequencies() {
        assert_eq!(format_hz(1000.0), "1k");
        assert_eq!(format_hz(20.0), "20");
        assert_eq!(format_hz(0.5), "0.5");
        assert_eq!(interpolate(&[1.0, 2.0], &[0.0, 10.0], 1.5), Some(5.0));
    }
}
