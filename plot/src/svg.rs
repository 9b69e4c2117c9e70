//! A minimal SVG writer: elements appended to a string with fixed number formatting, so the
//! same drawing always gives the same bytes.

use std::fmt::Write as _;

/// Escapes text for use in XML character data and attribute values.
pub(crate) fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // Control characters other than tab and newline are not allowed in XML 1.0.
            c if c.is_control() && c != '\t' && c != '\n' => {}
            c => out.push(c),
        }
    }
    out
}

/// Formats a coordinate in px with two decimals, without trailing zeros.
pub(crate) fn num(v: f64) -> String {
    let text = format!("{v:.2}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".to_owned()
    } else {
        text.to_owned()
    }
}

/// How a text is anchored at its position.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Anchor {
    Start,
    Middle,
    End,
}

impl Anchor {
    fn as_str(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

/// An SVG document being written.
pub(crate) struct Document {
    body: String,
    width: u32,
    height: u32,
    next_clip: usize,
}

impl Document {
    /// A white canvas of `width` × `height` px.
    pub(crate) fn new(width: u32, height: u32) -> Document {
        let mut doc = Document {
            body: String::new(),
            width,
            height,
            next_clip: 0,
        };
        doc.rect(
            0.0,
            0.0,
            f64::from(width),
            f64::from(height),
            "fill=\"#ffffff\"",
        );
        doc
    }

    /// A rectangle with extra attributes (`fill`, `stroke`, …) written verbatim.
    pub(crate) fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, attrs: &str) {
        let _ = writeln!(
            self.body,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" {attrs}/>",
            num(x),
            num(y),
            num(w),
            num(h)
        );
    }

    /// A straight line.
    pub(crate) fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, attrs: &str) {
        let _ = writeln!(
            self.body,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" {attrs}/>",
            num(x1),
            num(y1),
            num(x2),
            num(y2)
        );
    }

    /// A path with data `d`.
    pub(crate) fn path(&mut self, d: &str, attrs: &str) {
        let _ = writeln!(self.body, "<path d=\"{d}\" {attrs}/>");
    }

    /// Text at (`x`, `y`) (`y` is the baseline), optionally rotated by −90° about that point.
    pub(crate) fn text(
        &mut self,
        x: f64,
        y: f64,
        size: f64,
        anchor: Anchor,
        vertical: bool,
        text: &str,
    ) {
        let rotate = if vertical {
            format!(" transform=\"rotate(-90 {} {})\"", num(x), num(y))
        } else {
            String::new()
        };
        let _ = writeln!(
            self.body,
            "<text x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"{}\"{rotate}>{}</text>",
            num(x),
            num(y),
            num(size),
            anchor.as_str(),
            escape(text)
        );
    }

    /// Opens a group whose content is clipped to the given rectangle; close it with
    /// [`Document::end_group`].
    pub(crate) fn begin_clip(&mut self, x: f64, y: f64, w: f64, h: f64) {
        let id = format!("clip{}", self.next_clip);
        self.next_clip += 1;
        let _ = writeln!(
            self.body,
            "<clipPath id=\"{id}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>",
            num(x),
            num(y),
            num(w),
            num(h)
        );
        let _ = writeln!(self.body, "<g clip-path=\"url(#{id})\">");
    }

    /// Closes the innermost open group.
    pub(crate) fn end_group(&mut self) {
        self.body.push_str("</g>\n");
    }

    /// The finished document.
    pub(crate) fn finish(self, title: &str) -> String {
        let mut out = String::with_capacity(self.body.len() + 400);
        out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let _ = writeln!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"{}\" fill=\"#222222\">",
            crate::font::FONT_FAMILY,
            w = self.width,
            h = self.height,
        );
        if !title.is_empty() {
            let _ = writeln!(out, "<title>{}</title>", escape(title));
        }
        out.push_str(&self.body);
        out.push_str("</svg>\n");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short_and_stable() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(1.25), "1.25");
        assert_eq!(num(1.2), "1.2");
        assert_eq!(num(-0.001), "0");
        assert_eq!(num(-3.456), "-3.46");
    }

    #[test]
    fn markup_is_escaped() {
        assert_eq!(escape("a<b & \"c\"\u{7}"), "a&lt;b &amp; &quot;c&quot;");
    }
}
