//! The embedded font: the only font the SVG rasteriser sees, and the one text is measured with.

use std::sync::{Arc, OnceLock};

use resvg::usvg::{self, fontdb};

/// DejaVu Sans 2.37 (Bitstream Vera licence, see `fonts/LICENSE-DejaVu.txt`).
const DEJAVU_SANS: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// The family name written into the SVG. Browsers without DejaVu Sans fall back to the
/// following generic families; the PNG always uses the embedded font.
pub(crate) const FONT_FAMILY: &str = "DejaVu Sans, Verdana, Arial, sans-serif";

/// The font database holding only the embedded font, built once per process.
fn database() -> Arc<fontdb::Database> {
    static DATABASE: OnceLock<Arc<fontdb::Database>> = OnceLock::new();
    DATABASE
        .get_or_init(|| {
            let mut db = fontdb::Database::new();
            db.load_font_data(DEJAVU_SANS.to_vec());
            db.set_sans_serif_family("DejaVu Sans");
            Arc::new(db)
        })
        .clone()
}

/// SVG parsing options that resolve every font to the embedded one.
pub(crate) fn svg_options() -> usvg::Options<'static> {
    usvg::Options {
        font_family: "DejaVu Sans".to_owned(),
        fontdb: database(),
        ..usvg::Options::default()
    }
}

/// Measures the rendered widths in px of `texts`, each `(text, font size in px)`, with the
/// embedded font, by laying them out exactly as the rasteriser will.
pub(crate) fn text_widths(texts: &[(&str, f64)]) -> Vec<f64> {
    let mut doc =
        String::from("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\">");
    for (i, (text, size)) in texts.iter().enumerate() {
        doc.push_str(&format!(
            "<text id=\"m{i}\" x=\"0\" y=\"0\" font-family=\"DejaVu Sans\" font-size=\"{size}\">{}</text>",
            crate::svg::escape(text)
        ));
    }
    doc.push_str("</svg>");
    let tree = usvg::Tree::from_str(&doc, &svg_options()).ok();
    (0..texts.len())
        .map(|i| {
            let node = tree.as_ref().and_then(|t| t.node_by_id(&format!("m{i}")));
            match node {
                Some(usvg::Node::Text(text)) => f64::from(text.bounding_box().right()).max(0.0),
                // Blank text has no outline: it takes no room.
                _ => 0.0,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn longer_text_measures_wider_and_scales_with_size() {
        let w = text_widths(&[("10", 13.0), ("1000", 13.0), ("1000", 26.0), ("", 13.0)]);
        assert!(
            w[0] > 5.0,
            "two digits should be several px wide, got {}",
            w[0]
        );
        assert!(w[1] > 1.8 * w[0], "{w:?}");
        // Twice the font size, twice the width (within glyph-hinting noise).
        assert!((w[2] / w[1] - 2.0).abs() < 0.05, "{w:?}");
        assert_eq!(w[3], 0.0);
    }
}
