//! Every figure the report embeds is legible: no two text boxes overlap, no text box overlaps a
//! marker or crosses a plotted curve, and no legend box has a plotted point or curve in it.
//!
//! The SVG is the one plotters writes: `<text>` with `x`, `y`, `dy` (0.76em top, 0.5ex centre,
//! −0.5ex bottom), `text-anchor` and `font-size` in px; curves as `<polyline points=...>`;
//! markers as `<circle>`; legend frames as `<rect fill="none" stroke=...>`. A text box is
//! estimated from the font size and the character count (0.6 em a character, 1 em high).
//! `SVG_CHECK_DIR=folder` checks the SVG files of another folder too (e.g. older figures).
use crate::common::*;

#[derive(Clone, Copy, Debug)]
struct Box2 {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl Box2 {
    fn overlaps(&self, o: &Box2) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    fn contains(&self, p: (f64, f64)) -> bool {
        p.0 > self.x0 && p.0 < self.x1 && p.1 > self.y0 && p.1 < self.y1
    }
    fn hits_segment(&self, p: (f64, f64), q: (f64, f64)) -> bool {
        // Sampled: a segment is checked at every half pixel of its length.
        let n = ((q.0 - p.0).hypot(q.1 - p.1) * 2.0).ceil().max(1.0) as usize;
        (0..=n).any(|i| {
            let t = i as f64 / n as f64;
            self.contains((p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1)))
        })
    }
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(tag[start..end].to_string())
}

fn num(tag: &str, name: &str) -> Option<f64> {
    attr(tag, name)?.parse().ok()
}

#[derive(Default)]
struct Parsed {
    texts: Vec<(String, Box2)>,
    curves: Vec<Vec<(f64, f64)>>,
    markers: Vec<Box2>,
    legends: Vec<Box2>,
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&amp;", "&")
}

fn parse(svg: &str) -> Parsed {
    let mut p = Parsed::default();
    let mut rest = svg;
    while let Some(i) = rest.find('<') {
        rest = &rest[i..];
        let end = rest.find('>').map_or(rest.len(), |e| e + 1);
        let tag = &rest[..end];
        if tag.starts_with("<text") {
            let close = rest.find("</text>").unwrap_or(rest.len());
            let content = unescape(rest[end..close].trim());
            rest = &rest[close..];
            if attr(tag, "transform").is_some() || content.is_empty() {
                continue; // rotated axis descriptions lie outside the plots
            }
            let size = num(tag, "font-size").unwrap_or(12.0);
            let (x, y) = (num(tag, "x").unwrap_or(0.0), num(tag, "y").unwrap_or(0.0));
            let w = 0.6 * size * content.chars().count() as f64;
            let x0 = match attr(tag, "text-anchor").as_deref() {
                Some("middle") => x - w / 2.0,
                Some("end") => x - w,
                _ => x,
            };
            let y0 = match attr(tag, "dy").as_deref() {
                Some("0.76em") => y,
                Some("0.5ex") => y - size / 2.0,
                _ => y - size,
            };
            // Shrunk by half a pixel: boxes that only touch do not overlap.
            p.texts
                .push((content, Box2 { x0: x0 + 0.5, y0: y0 + 0.5, x1: x0 + w - 0.5, y1: y0 + size - 0.5 }));
            continue;
        }
        if tag.starts_with("<polyline") {
            let stroke = attr(tag, "stroke").unwrap_or_default();
            let width = num(tag, "stroke-width").unwrap_or(1.0);
            let faint = num(tag, "opacity").is_some_and(|o| o < 0.5);
            // Axes and ticks are black and one pixel wide; curves are coloured or wider.
            if !(faint || (stroke == "#000000" && width <= 1.0)) {
                let pts: Vec<(f64, f64)> = attr(tag, "points")
                    .unwrap_or_default()
                    .split_whitespace()
                    .filter_map(|xy| {
                        let (a, b) = xy.split_once(',')?;
                        Some((a.parse().ok()?, b.parse().ok()?))
                    })
                    .collect();
                p.curves.push(pts);
            }
        } else if tag.starts_with("<circle") {
            let (cx, cy, r) =
                (num(tag, "cx").unwrap_or(0.0), num(tag, "cy").unwrap_or(0.0), num(tag, "r").unwrap_or(0.0));
            p.markers.push(Box2 { x0: cx - r, y0: cy - r, x1: cx + r, y1: cy + r });
        } else if tag.starts_with("<rect") && attr(tag, "fill").as_deref() == Some("none") {
            let (x, y) = (num(tag, "x").unwrap_or(0.0), num(tag, "y").unwrap_or(0.0));
            let (w, h) = (num(tag, "width").unwrap_or(0.0), num(tag, "height").unwrap_or(0.0));
            p.legends.push(Box2 { x0: x, y0: y, x1: x + w, y1: y + h });
        }
        rest = &rest[end.min(rest.len())..];
        if end == 0 {
            break;
        }
    }
    p
}

/// Every legibility problem of one SVG document, in words.
fn problems(svg: &str) -> Vec<String> {
    let p = parse(svg);
    let mut out = Vec::new();
    for (i, (a, ba)) in p.texts.iter().enumerate() {
        for (b, bb) in &p.texts[i + 1..] {
            if ba.overlaps(bb) {
                out.push(format!("text \"{a}\" overlaps text \"{b}\""));
            }
        }
        if p.markers.iter().any(|m| m.overlaps(ba)) {
            out.push(format!("text \"{a}\" overlaps a marker"));
        }
        // A legend's own line samples sit inside its frame, beside its text.
        if p.curves.iter().any(|c| c.windows(2).any(|w| ba.hits_segment(w[0], w[1]))) {
            out.push(format!("a curve crosses text \"{a}\""));
        }
    }
    for l in &p.legends {
        let inside = |q: (f64, f64)| l.contains(q);
        for c in &p.curves {
            let all_inside = c.iter().all(|&q| inside(q));
            if !all_inside && c.windows(2).any(|w| l.hits_segment(w[0], w[1])) {
                out.push("a plotted curve runs through a legend".into());
                break;
            }
        }
        if p.markers.iter().any(|m| l.overlaps(m)) {
            out.push("a marker lies in a legend".into());
        }
    }
    out.dedup();
    out
}

#[test]
fn the_checker_finds_an_overlap_a_crossing_and_a_covered_point() {
    let text = |x: u32, y: u32, s: &str| {
        format!(
            "<text x=\"{x}\" y=\"{y}\" dy=\"0.76em\" text-anchor=\"start\" font-size=\"11\">\n{s}\n</text>\n"
        )
    };
    let clean = format!("<svg>{}{}</svg>", text(10, 10, "129.0 Hz"), text(10, 40, "132.7 Hz"));
    assert!(problems(&clean).is_empty(), "{:?}", problems(&clean));
    let two = format!("<svg>{}{}</svg>", text(10, 10, "129.0 Hz"), text(30, 14, "132.7 Hz"));
    assert_eq!(problems(&two).len(), 1, "{:?}", problems(&two));
    let crossed = format!(
        "<svg>{}<polyline fill=\"none\" stroke=\"#0072B2\" stroke-width=\"2\" points=\"0,15 100,15 \"/></svg>",
        text(10, 10, "129.0 Hz")
    );
    assert!(problems(&crossed)[0].contains("curve crosses"), "{:?}", problems(&crossed));
    let marker = format!("<svg>{}<circle cx=\"20\" cy=\"14\" r=\"4\"/></svg>", text(10, 10, "129.0 Hz"));
    assert!(problems(&marker)[0].contains("marker"), "{:?}", problems(&marker));
    let legend = "<svg><rect x=\"0\" y=\"0\" width=\"50\" height=\"50\" fill=\"none\" stroke=\"#000000\"/>\
        <polyline stroke=\"#D55E00\" stroke-width=\"2\" points=\"-10,20 80,20 \"/></svg>";
    assert_eq!(problems(legend), vec!["a plotted curve runs through a legend".to_string()]);
}

#[test]
fn every_figure_of_the_report_is_legible() {
    let s = Scratch::new("reproduce-figures");
    let out = run(s.path(), &["reproduce", "--quick", "--out-dir", "out"]);
    assert!(out.status.success(), "reproduce failed:\n{}", stderr(&out));
    let html = std::fs::read_to_string(s.file("out").join("report.html")).unwrap();
    let mut dirs = vec![s.file("out")];
    if let Some(d) = std::env::var_os("SVG_CHECK_DIR") {
        dirs.push(d.into());
    }
    let mut failures = Vec::new();
    let mut checked = 0;
    for dir in dirs {
        for e in std::fs::read_dir(&dir).unwrap() {
            let path = e.unwrap().path();
            if path.extension().is_none_or(|x| x != "svg") {
                continue;
            }
            let svg = std::fs::read_to_string(&path).unwrap();
            if dir == s.file("out") {
                assert!(html.contains(svg.trim()), "{} is not in the report", path.display());
            }
            checked += 1;
            for p in problems(&svg) {
                failures.push(format!("{}: {p}", path.display()));
            }
        }
    }
    assert!(checked >= 14, "only {checked} figures");
    assert!(failures.is_empty(), "{} problems:\n{}", failures.len(), failures.join("\n"));
}
