//! A drawn figure and the files written from it.

use std::path::{Path, PathBuf};

use resvg::{tiny_skia, usvg};

use crate::PlotError;
use crate::font::svg_options;

/// A figure laid out and written as SVG, ready to be saved or rasterised.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rendered {
    svg: String,
    width: u32,
    height: u32,
    skipped_points: usize,
}

/// The files a `write*` call produced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    /// The paths written, SVG before PNG.
    pub files: Vec<PathBuf>,
    /// Points (and markers) left out because they could not be drawn.
    pub skipped_points: usize,
}

impl Rendered {
    pub(crate) fn new(svg: String, width: u32, height: u32, skipped_points: usize) -> Rendered {
        Rendered {
            svg,
            width,
            height,
            skipped_points,
        }
    }

    /// The SVG document.
    pub fn svg(&self) -> &str {
        &self.svg
    }

    /// The canvas size in px (the PNG's size).
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Points (and markers) left out because they could not be drawn.
    pub fn skipped_points(&self) -> usize {
        self.skipped_points
    }

    /// The figure as PNG bytes (8-bit RGBA, the canvas size in px).
    pub fn png(&self) -> Result<Vec<u8>, PlotError> {
        let tree = usvg::Tree::from_str(&self.svg, &svg_options())
            .map_err(|e| PlotError::Render(format!("SVG does not parse: {e}")))?;
        let mut pixmap = tiny_skia::Pixmap::new(self.width, self.height)
            .ok_or_else(|| PlotError::Render("cannot allocate the pixmap".to_owned()))?;
        pixmap.fill(tiny_skia::Color::WHITE);
        resvg::render(
            &tree,
            tiny_skia::Transform::identity(),
            &mut pixmap.as_mut(),
        );
        pixmap
            .encode_png()
            .map_err(|e| PlotError::Render(format!("PNG encoding: {e}")))
    }

    /// Writes the SVG to `path`.
    pub fn write_svg(&self, path: impl AsRef<Path>) -> Result<Written, PlotError> {
        let path = path.as_ref();
        write_file(path, self.svg.as_bytes())?;
        Ok(self.written(vec![path.to_owned()]))
    }

    /// Writes the PNG to `path`.
    pub fn write_png(&self, path: impl AsRef<Path>) -> Result<Written, PlotError> {
        let path = path.as_ref();
        write_file(path, &self.png()?)?;
        Ok(self.written(vec![path.to_owned()]))
    }

    /// Writes `<stem>.svg` and `<stem>.png` (the extensions are appended to `stem`, so
    /// `results/bode.v2` gives `results/bode.v2.svg`).
    pub fn write(&self, stem: impl AsRef<Path>) -> Result<Written, PlotError> {
        let svg = with_suffix(stem.as_ref(), ".svg");
        let png = with_suffix(stem.as_ref(), ".png");
        write_file(&svg, self.svg.as_bytes())?;
        write_file(&png, &self.png()?)?;
        Ok(self.written(vec![svg, png]))
    }

    fn written(&self, files: Vec<PathBuf>) -> Written {
        Written {
            files,
            skipped_points: self.skipped_points,
        }
    }
}

fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut name = stem.as_os_str().to_owned();
    name.push(suffix);
    PathBuf::from(name)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    let io = |source| PlotError::Io {
        path: path.to_owned(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    std::fs::write(path, bytes).map_err(io)
}

/// Gives a figure type `render`, `write_svg`, `write_png` and `write`, all through its
/// `figure()` description.
macro_rules! figure_outputs {
    ($figure:ty) => {
        impl $figure {
            /// Lays the figure out and writes it as SVG in memory.
            pub fn render(&self) -> Result<$crate::Rendered, $crate::PlotError> {
                self.figure().render()
            }

            /// Writes the figure as SVG to `path`.
            pub fn write_svg(
                &self,
                path: impl AsRef<std::path::Path>,
            ) -> Result<$crate::Written, $crate::PlotError> {
                self.render()?.write_svg(path)
            }

            /// Writes the figure as PNG to `path`.
            pub fn write_png(
                &self,
                path: impl AsRef<std::path::Path>,
            ) -> Result<$crate::Written, $crate::PlotError> {
                self.render()?.write_png(path)
            }

            /// Writes `<stem>.svg` and `<stem>.png` from one rendering.
            pub fn write(
                &self,
                stem: impl AsRef<std::path::Path>,
            ) -> Result<$crate::Written, $crate::PlotError> {
                self.render()?.write(stem)
            }
        }
    };
}
pub(crate) use figure_outputs;
