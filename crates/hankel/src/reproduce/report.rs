//! The self-contained HTML report: headings, paragraphs, tables, command listings and inline SVG
//! figures, with a small stylesheet and nothing loaded from the network.
//!
//! Text is escaped (`&`, `<`, `>`, `"`); only the SVG documents drawn by this program are
//! inserted verbatim.

use super::figures::Figure;
use std::fmt::Write as _;

/// A table with a caption and a header row.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Shown above the table.
    pub caption: String,
    /// Column headings.
    pub header: Vec<String>,
    /// Cells, row by row.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// A table from string-like parts.
    pub fn new(caption: &str, header: &[&str], rows: Vec<Vec<String>>) -> Table {
        Table { caption: caption.into(), header: header.iter().map(|s| s.to_string()).collect(), rows }
    }
}

/// One block of the report, in reading order.
#[derive(Clone, Debug, PartialEq)]
pub enum Block {
    /// A section heading (`<h2>`).
    Heading(String),
    /// A paragraph of plain text.
    Paragraph(String),
    /// A table.
    Table(Table),
    /// Shell commands, one per line, shown verbatim.
    Commands(Vec<String>),
    /// The figure with this file name, inlined.
    Figure(String),
}

/// Escapes text for HTML element content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// The SVG document without an XML prolog, as it is written to its file and inlined.
pub fn inline_svg(svg: &str) -> &str {
    let s = svg.trim_start();
    match (s.starts_with("<?xml"), s.find("?>")) {
        (true, Some(end)) => s[end + 2..].trim(),
        _ => s.trim(),
    }
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{font-size:1.6em}h2{margin-top:2em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:1em 0;font-size:.92em}caption{text-align:left;font-weight:bold;padding:.3em 0}\
th,td{border:1px solid #bbb;padding:.25em .6em;text-align:left;vertical-align:top}th{background:#f0f0f0}\
pre{background:#f6f6f6;padding:.8em;overflow-x:auto;font-size:.85em}\
figure{margin:1.5em 0}figure svg{max-width:100%;height:auto}figcaption{font-size:.9em;color:#444}";

/// Renders the page. A block naming a figure that is not in `figures` is an error (the page must
/// show every figure it refers to).
pub fn render(title: &str, blocks: &[Block], figures: &[Figure]) -> Result<String, String> {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        escape(title),
        escape(title)
    );
    let mut figure_number = 0;
    for block in blocks {
        match block {
            Block::Heading(t) => {
                let _ = writeln!(h, "<h2>{}</h2>", escape(t));
            }
            Block::Paragraph(t) => {
                let _ = writeln!(h, "<p>{}</p>", escape(t));
            }
            Block::Commands(lines) => {
                let body: Vec<String> = lines.iter().map(|l| escape(l)).collect();
                let _ = writeln!(h, "<pre>{}</pre>", body.join("\n"));
            }
            Block::Table(t) => {
                let _ = writeln!(h, "<table>\n<caption>{}</caption>", escape(&t.caption));
                h.push_str("<tr>");
                for c in &t.header {
                    let _ = write!(h, "<th>{}</th>", escape(c));
                }
                h.push_str("</tr>\n");
                for row in &t.rows {
                    h.push_str("<tr>");
                    for c in row {
                        let _ = write!(h, "<td>{}</td>", escape(c));
                    }
                    h.push_str("</tr>\n");
                }
                h.push_str("</table>\n");
            }
            Block::Figure(file) => {
                let f = figures
                    .iter()
                    .find(|f| &f.file == file)
                    .ok_or_else(|| format!("the report refers to figure {file}, which was not drawn"))?;
                figure_number += 1;
                let _ = write!(
                    h,
                    "<figure id=\"{}\">\n{}\n<figcaption><b>Figure {figure_number}. {}</b> ({}) {}</figcaption>\n</figure>\n",
                    escape(&f.file),
                    inline_svg(&f.svg),
                    escape(&f.title),
                    escape(&f.file),
                    escape(&f.caption)
                );
            }
        }
    }
    h.push_str("</body>\n</html>\n");
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figure(file: &str) -> Figure {
        Figure {
            file: file.into(),
            title: format!("title of {file}"),
            caption: "a < b & c".into(),
            svg: format!(
                "<?xml version=\"1.0\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\"><text>{file}</text></svg>\n"
            ),
        }
    }

    #[test]
    fn every_figure_is_inlined_and_text_is_escaped() {
        let figs = vec![figure("a.svg"), figure("b.svg")];
        let blocks = vec![
            Block::Heading("Results <1>".into()),
            Block::Paragraph("P_T & P_I".into()),
            Block::Table(Table::new("T", &["x", "y"], vec![vec!["1".into(), "<2>".into()]])),
            Block::Commands(vec!["hankel simulate --out a.csv".into()]),
            Block::Figure("a.svg".into()),
            Block::Figure("b.svg".into()),
        ];
        let html = render("Report", &blocks, &figs).unwrap();
        for f in &figs {
            assert!(html.contains(inline_svg(&f.svg)), "{} not inlined", f.file);
            assert!(html.contains(&format!("<figure id=\"{}\">", f.file)));
        }
        assert!(!html.contains("<?xml"));
        assert!(html.contains("Results &lt;1&gt;") && html.contains("P_T &amp; P_I"));
        assert!(html.contains("<td>&lt;2&gt;</td>") && html.contains("a &lt; b &amp; c"));
        assert!(html.contains("Figure 2. title of b.svg"));
        // Self-contained: no scripts, stylesheets or images fetched from anywhere.
        for needle in ["<script", "<link", "<img", "src=", "@import"] {
            assert!(!html.contains(needle), "{needle}");
        }
        let missing = render("R", &[Block::Figure("c.svg".into())], &figs).unwrap_err();
        assert!(missing.contains("c.svg"));
    }

    #[test]
    fn svg_prolog_is_stripped_only_when_present() {
        assert_eq!(inline_svg("<svg/>\n"), "<svg/>");
        assert_eq!(inline_svg("<?xml version=\"1.0\"?><svg/>"), "<svg/>");
        assert_eq!(escape("\"q\""), "&quot;q&quot;");
    }
}
