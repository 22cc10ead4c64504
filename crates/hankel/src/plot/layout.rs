//! Where text goes: labels placed in pixel space so that they cross no curve, marker or other
//! label, and legends drawn as a strip outside the data.
//!
//! The SVG backend cannot measure text (no font is loaded), so a text box is estimated from the
//! font size and the number of characters: [`CHAR_WIDTH_EM`] of the font size a character, one
//! font size high. Plotters writes a requested font size `s` as `s / 1.24` px ([`svg_font_px`]).
//! A label is tried at a list of positions around its anchor, nearest first; the first whose box
//! (with a small margin) is free is taken, and a label that fits nowhere is left to the caller,
//! which moves it into the legend.

use super::plot_err;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// Estimated advance of one character, in units of the font size (sans-serif digits are
/// 0.55–0.64 em, lower case about 0.5).
pub const CHAR_WIDTH_EM: f64 = 0.62;

/// Space kept between a label and anything else (px).
pub const CLEARANCE: f64 = 3.0;

/// The font size (px) plotters' SVG backend writes for a requested size.
pub fn svg_font_px(requested: f64) -> f64 {
    requested / 1.24
}

/// The estimated width (px) of `text` at a requested font size.
pub fn text_width(text: &str, requested: f64) -> f64 {
    text.chars().count() as f64 * CHAR_WIDTH_EM * svg_font_px(requested)
}

/// The estimated height (px) of a line of text at a requested font size.
pub fn text_height(requested: f64) -> f64 {
    svg_font_px(requested)
}

/// An axis-aligned box in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Left.
    pub x0: f64,
    /// Top.
    pub y0: f64,
    /// Right.
    pub x1: f64,
    /// Bottom.
    pub y1: f64,
}

impl Rect {
    /// The box of `w × h` with its top left corner at `(x, y)`.
    pub fn at(x: f64, y: f64, w: f64, h: f64) -> Rect {
        Rect { x0: x, y0: y, x1: x + w, y1: y + h }
    }

    /// Grown by `d` on every side.
    pub fn inflate(&self, d: f64) -> Rect {
        Rect { x0: self.x0 - d, y0: self.y0 - d, x1: self.x1 + d, y1: self.y1 + d }
    }

    /// Whether the two boxes share interior points.
    pub fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    /// Whether `o` lies inside this box.
    pub fn contains(&self, o: &Rect) -> bool {
        o.x0 >= self.x0 && o.x1 <= self.x1 && o.y0 >= self.y0 && o.y1 <= self.y1
    }

    /// Whether the point is inside.
    pub fn contains_point(&self, p: (f64, f64)) -> bool {
        p.0 >= self.x0 && p.0 <= self.x1 && p.1 >= self.y0 && p.1 <= self.y1
    }

    /// Whether the segment `p`–`q` meets the box (Liang–Barsky clipping).
    pub fn hits_segment(&self, p: (f64, f64), q: (f64, f64)) -> bool {
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (den, num) in
            [(-dx, p.0 - self.x0), (dx, self.x1 - p.0), (-dy, p.1 - self.y0), (dy, self.y1 - p.1)]
        {
            if den == 0.0 {
                if num < 0.0 {
                    return false;
                }
            } else {
                let t = num / den;
                if den < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }
}

/// Everything a label must not touch.
#[derive(Clone, Debug, Default)]
pub struct Obstacles {
    segments: Vec<((f64, f64), (f64, f64))>,
    boxes: Vec<Rect>,
}

impl Obstacles {
    /// A drawn polyline (pixels).
    pub fn add_polyline(&mut self, points: &[(i32, i32)]) {
        let p: Vec<(f64, f64)> = points.iter().map(|&(x, y)| (f64::from(x), f64::from(y))).collect();
        match p.len() {
            0 => {}
            1 => self.segments.push((p[0], p[0])),
            _ => self.segments.extend(p.windows(2).map(|w| (w[0], w[1]))),
        }
    }

    /// A marker (circle) of radius `r` at `c`.
    pub fn add_marker(&mut self, c: (i32, i32), r: f64) {
        let (x, y) = (f64::from(c.0), f64::from(c.1));
        self.boxes.push(Rect { x0: x - r, y0: y - r, x1: x + r, y1: y + r });
    }

    /// A box already taken (a label, a legend).
    pub fn add_box(&mut self, r: Rect) {
        self.boxes.push(r);
    }

    /// Whether `r`, grown by [`CLEARANCE`], touches nothing.
    pub fn is_free(&self, r: &Rect) -> bool {
        let g = r.inflate(CLEARANCE);
        !self.boxes.iter().any(|b| b.overlaps(&g))
            && !self.segments.iter().any(|(p, q)| g.hits_segment(*p, *q))
    }
}

/// The first free position for a `w × h` label near `anchor` inside `area`: above, beside and
/// below it at growing distances. `None` when there is none within reach.
pub fn place_near(obstacles: &Obstacles, area: &Rect, anchor: (f64, f64), w: f64, h: f64) -> Option<Rect> {
    let (ax, ay) = anchor;
    for d in [6.0, 12.0, 20.0, 30.0, 42.0] {
        let candidates = [
            (ax - w / 2.0, ay - d - h),           // above
            (ax + d * 0.7, ay - d * 0.7 - h),     // above right
            (ax - d * 0.7 - w, ay - d * 0.7 - h), // above left
            (ax + d, ay - h / 2.0),               // right
            (ax - d - w, ay - h / 2.0),           // left
            (ax - w / 2.0, ay + d),               // below
            (ax + d * 0.7, ay + d * 0.7),         // below right
            (ax - d * 0.7 - w, ay + d * 0.7),     // below left
        ];
        for (x, y) in candidates {
            let r = Rect::at(x, y, w, h);
            if area.contains(&r) && obstacles.is_free(&r) {
                return Some(r);
            }
        }
    }
    None
}

/// The first free position for a `w × h` label beside the vertical line at `x` (pixels), tried
/// right then left of it at several heights of `area`.
pub fn place_beside_vertical(obstacles: &Obstacles, area: &Rect, x: f64, w: f64, h: f64) -> Option<Rect> {
    for frac in [0.03, 0.15, 0.3, 0.5, 0.7, 0.85, 0.95] {
        let y = area.y0 + frac * (area.y1 - area.y0) - h / 2.0;
        for left in [x + 5.0, x - 5.0 - w] {
            let r = Rect::at(left, y, w, h);
            if area.contains(&r) && obstacles.is_free(&r) {
                return Some(r);
            }
        }
    }
    None
}

/// How a line is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineStyle {
    /// Colour.
    pub color: RGBColor,
    /// Stroke width (px).
    pub width: u32,
    /// Dash and gap lengths (px); `None` is solid.
    pub dash: Option<(u32, u32)>,
}

impl LineStyle {
    /// A solid line.
    pub fn solid(color: RGBColor, width: u32) -> LineStyle {
        LineStyle { color, width, dash: None }
    }

    /// A dashed line.
    pub fn dashed(color: RGBColor, width: u32, dash: u32, gap: u32) -> LineStyle {
        LineStyle { color, width, dash: Some((dash, gap)) }
    }

    /// The `i`-th default style: the `i`-th colour of [`super::PALETTE`], solid; past the
    /// palette's end the colours repeat dashed, so no two curves of a figure look the same.
    pub fn nth(i: usize) -> LineStyle {
        let n = super::PALETTE.len();
        let color = super::color(i);
        if i < n { LineStyle::solid(color, 2) } else { LineStyle::dashed(color, 2, 8, 4) }
    }

    /// Draws the polyline of pixel points on `area` (whose origin is the backend's).
    pub fn draw_pixels<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        points: &[(i32, i32)],
    ) -> Result<(), String> {
        let style = ShapeStyle::from(&self.color).stroke_width(self.width);
        match self.dash {
            None => area.draw(&PathElement::new(points.to_vec(), style)).map_err(plot_err),
            Some((dash, gap)) => {
                area.draw(&DashedPathElement::new(points.to_vec(), dash, gap, style)).map_err(plot_err)
            }
        }
    }
}

/// One legend entry: a line sample (or none) and its text.
#[derive(Clone, Debug)]
pub struct LegendEntry {
    /// The line's style; `None` for a text-only entry.
    pub style: Option<LineStyle>,
    /// The text.
    pub text: String,
}

/// Requested font size of legend text.
pub const LEGEND_FONT: f64 = 14.0;
const LEGEND_ROW: f64 = 19.0;
const LEGEND_SAMPLE: f64 = 26.0;
const LEGEND_PAD: f64 = 6.0;

fn entry_width(e: &LegendEntry) -> f64 {
    LEGEND_SAMPLE + 6.0 + text_width(&e.text, LEGEND_FONT) + 18.0
}

/// The rows of a legend of `width` px: entries laid left to right, wrapping.
fn legend_rows(entries: &[LegendEntry], width: f64) -> Vec<Vec<usize>> {
    let mut rows: Vec<Vec<usize>> = Vec::new();
    let mut used = f64::INFINITY;
    for (i, e) in entries.iter().enumerate() {
        let w = entry_width(e);
        if used + w > width - 2.0 * LEGEND_PAD {
            rows.push(Vec::new());
            used = 0.0;
        }
        rows.last_mut().expect("a row").push(i);
        used += w;
    }
    rows
}

/// The height (px) of the legend strip for `entries` in `width` px (0 when empty).
pub fn legend_height(entries: &[LegendEntry], width: f64) -> f64 {
    if entries.is_empty() {
        return 0.0;
    }
    legend_rows(entries, width).len() as f64 * LEGEND_ROW + 2.0 * LEGEND_PAD
}

/// Draws the legend strip with its top left corner at `(x, y)`, `width` wide, framed; returns
/// its box.
pub fn draw_legend_strip<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
    x: f64,
    y: f64,
    width: f64,
) -> Result<Rect, String> {
    let h = legend_height(entries, width);
    let frame = Rect::at(x, y, width, h);
    if entries.is_empty() {
        return Ok(frame);
    }
    area.draw(&Rectangle::new(
        [(x as i32, y as i32), ((x + width) as i32, (y + h) as i32)],
        ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(1),
    ))
    .map_err(plot_err)?;
    let font = ("sans-serif", LEGEND_FONT).into_font();
    for (r, row) in legend_rows(entries, width).iter().enumerate() {
        let mut cx = x + LEGEND_PAD;
        let cy = y + LEGEND_PAD + r as f64 * LEGEND_ROW + LEGEND_ROW / 2.0;
        for &i in row {
            let e = &entries[i];
            if let Some(s) = e.style {
                let yy = cy.round() as i32;
                s.draw_pixels(area, &[(cx as i32, yy), ((cx + LEGEND_SAMPLE) as i32, yy)])?;
            }
            let th = text_height(LEGEND_FONT);
            area.draw(&Text::new(
                e.text.clone(),
                ((cx + LEGEND_SAMPLE + 6.0) as i32, (cy - th / 2.0).round() as i32),
                font.clone().color(&BLACK),
            ))
            .map_err(plot_err)?;
            cx += entry_width(e);
        }
    }
    Ok(frame)
}

/// A chart's plotting area in backend pixels.
pub fn plot_rect(range: (std::ops::Range<i32>, std::ops::Range<i32>)) -> Rect {
    let (xr, yr) = range;
    Rect { x0: f64::from(xr.start), y0: f64::from(yr.start), x1: f64::from(xr.end), y1: f64::from(yr.end) }
}

/// Draws `text` with its box's top left corner at `r`'s.
pub fn draw_text_at<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    r: &Rect,
    size: f64,
    color: RGBColor,
) -> Result<(), String> {
    area.draw(&Text::new(
        text.to_string(),
        (r.x0.round() as i32, r.y0.round() as i32),
        ("sans-serif", size).into_font().color(&color),
    ))
    .map_err(plot_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_and_segments() {
        let r = Rect::at(10.0, 10.0, 10.0, 10.0);
        assert!(r.hits_segment((0.0, 15.0), (30.0, 15.0)));
        assert!(!r.hits_segment((0.0, 25.0), (30.0, 25.0)));
        assert!(r.hits_segment((12.0, 12.0), (13.0, 13.0)));
        assert!(!r.hits_segment((0.0, 0.0), (5.0, 30.0)));
        let mut o = Obstacles::default();
        o.add_polyline(&[(0, 15), (100, 15)]);
        assert!(!o.is_free(&r));
        assert!(o.is_free(&Rect::at(10.0, 20.0, 10.0, 10.0)));
        // A label near a point on the line goes above or below it, never across it.
        let area = Rect::at(0.0, 0.0, 200.0, 200.0);
        let placed = place_near(&o, &area, (50.0, 15.0), 30.0, 10.0).unwrap();
        assert!(o.is_free(&placed));
    }

    #[test]
    fn legends_wrap() {
        let e: Vec<LegendEntry> = (0..9)
            .map(|i| LegendEntry { style: Some(LineStyle::nth(i)), text: format!("P_I seed {i}") })
            .collect();
        assert!(legend_height(&e, 300.0) > legend_height(&e, 900.0));
        assert_eq!(legend_height(&[], 300.0), 0.0);
        assert_ne!(LineStyle::nth(0), LineStyle::nth(8));
    }
}
