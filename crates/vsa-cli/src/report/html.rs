//! The HTML page of a report: one self-contained file, the PNGs embedded as base64 data URIs,
//! the summary tables and the warnings, every text escaped.
//!
//! The layout is fixed so that where each plot lands on the page is known (and checked in a
//! headless browser's screenshot by the tests): the page has no margin, a header box (title,
//! file, warnings) of [`header_height_px`], which is as tall as its lines (every line of the
//! header has a fixed height and does not wrap: a long warning is broken into lines of at most
//! [`WARNING_LINE_CHARS`] characters here; past [`HEADER_WARNING_ROWS`] lines of warnings the
//! header scrolls), then each PNG at its own size, one under the other, from the left edge; the tables
//! follow.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::{PixelRect, PlotFile, Report, ReportError};

/// The header's padding above and below its lines (px).
const HEADER_PAD_PX: i32 = 12;
/// The title's line (px) and the gap under it.
const TITLE_LINE_PX: i32 = 24;
const TITLE_GAP_PX: i32 = 6;
/// A line of the meta text and of the warnings (px).
const LINE_PX: i32 = 18;
/// The gap above the warnings' box, and its padding (px; its border is 1 px).
const WARNINGS_GAP_PX: i32 = 8;
const WARNINGS_PAD_PX: i32 = 6;
/// Lines of warnings shown without scrolling the header.
pub const HEADER_WARNING_ROWS: usize = 8;
/// The longest line of a warning (characters): about 900 px at 13 px, within the plots' width.
pub const WARNING_LINE_CHARS: usize = 110;

/// `text` broken at spaces into lines of at most `width` characters (a longer word gets a
/// line of its own).
pub fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    lines.push(line);
    lines
}

/// The header box's height (px) with `warning_lines` lines of warnings: its lines, paddings
/// and bottom border, so that the first plot starts right under its last line.
pub fn header_height_px(warning_lines: usize) -> i32 {
    let mut h = HEADER_PAD_PX + TITLE_LINE_PX + TITLE_GAP_PX + LINE_PX + HEADER_PAD_PX + 1;
    if warning_lines > 0 {
        let rows = 1 + warning_lines.min(HEADER_WARNING_ROWS) as i32;
        h += WARNINGS_GAP_PX + 2 * (1 + WARNINGS_PAD_PX) + rows * LINE_PX;
    }
    h
}

/// Where a PNG's plotting areas land on the page (CSS px from its top left), from
/// [`write_html`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HtmlLayout {
    /// The header's height (px): where the first plot starts.
    pub header_height_px: i32,
    /// The page's width needed to show the plots (px).
    pub width_px: u32,
    /// Where the tables start (px): the height the plots need.
    pub plots_end_px: i32,
    /// Every plotting area of every PNG, in page coordinates, in order.
    pub plot_areas_px: Vec<PixelRect>,
}

/// `s` escaped for HTML text and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Standard base64 (RFC 4648 §4, with `=` padding).
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        let sextet = |shift: u32| char::from(ABC[((n >> shift) & 63) as usize]);
        out.push(sextet(18));
        out.push(sextet(12));
        out.push(if chunk.len() > 1 { sextet(6) } else { '=' });
        out.push(if chunk.len() > 2 { sextet(0) } else { '=' });
    }
    out
}

/// Writes the page of `report` with the PNGs `pngs` (from [`write_pngs`](super::write_pngs))
/// to `path`; returns where the plots are on it.
pub fn write_html(
    report: &Report,
    pngs: &[PlotFile],
    path: &Path,
) -> Result<HtmlLayout, ReportError> {
    let title = format!(
        "vsa report: {} ({})",
        report.experiment,
        report.path.display()
    );
    let warnings: Vec<Vec<String>> = report
        .warnings
        .iter()
        .map(|w| wrap(w, WARNING_LINE_CHARS))
        .collect();
    let header_px = header_height_px(warnings.iter().map(Vec::len).sum());
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n\
         <style>\n\
         html, body {{ margin: 0; padding: 0; background: #fff; color: #111; font-family: sans-serif; }}\n\
         #header {{ box-sizing: border-box; height: {header_px}px; overflow: auto; padding: {HEADER_PAD_PX}px 16px; border-bottom: 1px solid #ccc; white-space: nowrap; }}\n\
         h1 {{ font-size: 20px; line-height: {TITLE_LINE_PX}px; height: {TITLE_LINE_PX}px; margin: 0 0 {TITLE_GAP_PX}px 0; }}\n\
         .meta {{ font-size: 13px; line-height: {LINE_PX}px; height: {LINE_PX}px; color: #444; margin: 0; }}\n\
         .warnings {{ background: #fff4d6; border: 1px solid #e0a800; padding: {WARNINGS_PAD_PX}px 10px; margin: {WARNINGS_GAP_PX}px 0 0 0; font-size: 13px; line-height: {LINE_PX}px; width: fit-content; }}\n\
         .warnings strong {{ display: block; height: {LINE_PX}px; }}\n\
         .warnings ul {{ margin: 0; padding: 0 0 0 20px; }}\n\
         .warnings li {{ margin: 0; }}\n\
         img.plot {{ display: block; margin: 0; padding: 0; border: 0; }}\n\
         #tables {{ padding: 12px 16px; }}\n\
         table {{ border-collapse: collapse; margin: 8px 0 18px 0; font-size: 13px; }}\n\
         caption {{ text-align: left; font-weight: bold; padding: 4px 0; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 3px 8px; text-align: right; }}\n\
         th:first-child, td:first-child {{ text-align: left; }}\n\
         th {{ background: #eee; }}\n\
         </style>\n</head>\n<body>\n<div id=\"header\">\n<h1>{}</h1>\n",
        escape(&title),
        escape(&title)
    );
    let _ = writeln!(
        h,
        "<p class=\"meta\">{} messages read{}{}</p>",
        report.message_count,
        report
            .vsa_version
            .as_deref()
            .map(|v| format!("; written by vsa {}", escape(v)))
            .unwrap_or_default(),
        if report.truncated {
            "; <strong>the log was cut short</strong>"
        } else {
            ""
        }
    );
    if !report.warnings.is_empty() {
        h.push_str("<div class=\"warnings\"><strong>Warnings</strong><ul>\n");
        for w in &warnings {
            let lines: Vec<String> = w.iter().map(|l| escape(l)).collect();
            let _ = writeln!(
                h,
                "<li style=\"height: {}px\">{}</li>",
                LINE_PX * lines.len() as i32,
                lines.join("<br>")
            );
        }
        h.push_str("</ul></div>\n");
    }
    h.push_str("</div>\n<div id=\"plots\">\n");
    let mut layout = HtmlLayout {
        width_px: 0,
        header_height_px: header_px,
        plots_end_px: header_px,
        plot_areas_px: Vec::new(),
    };
    for (png, fig) in pngs.iter().zip(&report.figures) {
        let bytes = std::fs::read(&png.path).map_err(|source| ReportError::Write {
            path: png.path.clone(),
            source,
        })?;
        let _ = writeln!(
            h,
            "<img class=\"plot\" width=\"{}\" height=\"{}\" alt=\"{}\" src=\"data:image/png;base64,{}\">",
            png.width_px,
            png.height_px,
            escape(&fig.title),
            base64(&bytes)
        );
        let top = layout.plots_end_px;
        layout
            .plot_areas_px
            .extend(png.plot_areas_px.iter().map(|r| PixelRect {
                y0: r.y0 + top,
                y1: r.y1 + top,
                ..*r
            }));
        layout.plots_end_px += png.height_px as i32;
        layout.width_px = layout.width_px.max(png.width_px);
    }
    h.push_str("</div>\n<div id=\"tables\">\n");
    for t in &report.tables {
        let _ = write!(h, "<table>\n<caption>{}</caption>\n<tr>", escape(&t.title));
        for c in &t.columns {
            let _ = write!(h, "<th>{}</th>", escape(c));
        }
        h.push_str("</tr>\n");
        for r in &t.rows {
            h.push_str("<tr>");
            for c in r {
                let _ = write!(h, "<td>{}</td>", escape(c));
            }
            h.push_str("</tr>\n");
        }
        h.push_str("</table>\n");
    }
    h.push_str("</div>\n</body>\n</html>\n");
    std::fs::write(path, h).map_err(|source| ReportError::Write {
        path: path.to_owned(),
        source,
    })?;
    Ok(layout)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_test_vectors() {
        for (input, want) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(input.as_bytes()), want, "{input:?}");
        }
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn the_header_is_as_tall_as_its_lines() {
        // Padding, title, meta line, padding, border: no blank band under the last line.
        assert_eq!(header_height_px(0), 12 + 24 + 6 + 18 + 12 + 1);
        // Each warning adds a line, under the box's title line.
        assert_eq!(header_height_px(1) + 18, header_height_px(2));
        assert_eq!(header_height_px(1), header_height_px(0) + 8 + 14 + 2 * 18);
        assert_eq!(
            header_height_px(HEADER_WARNING_ROWS + 5),
            header_height_px(HEADER_WARNING_ROWS)
        );
    }

    #[test]
    fn long_warnings_are_broken_into_lines() {
        assert_eq!(wrap("a bb ccc", 4), ["a bb", "ccc"]);
        assert_eq!(wrap("short", 10), ["short"]);
        assert_eq!(wrap("a verylongword b", 4), ["a", "verylongword", "b"]);
        let w = "word ".repeat(100);
        let lines = wrap(w.trim(), WARNING_LINE_CHARS);
        assert!(
            lines
                .iter()
                .all(|l| l.chars().count() <= WARNING_LINE_CHARS)
        );
        assert_eq!(lines.join(" "), w.trim());
    }

    #[test]
    fn escape_covers_markup_and_quotes() {
        assert_eq!(
            escape(r#"<b a="1">x & 'y'</b>"#),
            "&lt;b a=&quot;1&quot;&gt;x &amp; &#39;y&#39;&lt;/b&gt;"
        );
    }
}
