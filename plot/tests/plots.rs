//! Writes Bode, frequency and time plots to files and checks what came out: the SVG is
//! well-formed XML carrying the series names and axis labels, the PNG decodes to the canvas
//! size and shows text, output is deterministic, and bad input gives typed errors.

use std::path::PathBuf;

use resvg::tiny_skia::Pixmap;
use resvg::usvg::roxmltree;
use sea_plot::{
    BodePlot, BodePoint, BodeSeries, FrequencyPlot, Marker, PlotError, Series, Style, TimePlot,
};

/// A fresh directory for one test's files.
fn out_dir(test: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("sea-plot")
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A second-order low-pass (natural frequency `f_n` Hz, damping 0.3) on a log grid.
fn second_order(f_n: f64, n: usize, lo: f64, hi: f64) -> Vec<BodePoint> {
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
        .map(|f| {
            let r = f / f_n;
            let (re, im) = (1.0 - r * r, 0.6 * r);
            let d = re * re + im * im;
            BodePoint::from_complex(f, re / d, -im / d)
        })
        .collect()
}

fn sample_bode() -> BodePlot {
    BodePlot {
        title: "Force response".into(),
        series: vec![
            BodeSeries::line("model continuous", second_order(20.0, 200, 0.5, 300.0)),
            BodeSeries::markers("measured", second_order(20.0, 9, 1.0, 200.0)),
        ],
        markers: vec![Marker::new(20.0, "ω_o")],
        ..BodePlot::default()
    }
}

fn sample_time() -> TimePlot {
    let desired: Vec<(f64, f64)> = (0..=200)
        .map(|i| i as f64 * 1e-3)
        .map(|t| (t, if t < 0.02 { 0.0 } else { 50.0 }))
        .collect();
    let measured: Vec<(f64, f64)> = desired
        .iter()
        .map(|&(t, f)| (t, f * (1.0 - (-(t * 60.0)).exp())))
        .collect();
    TimePlot {
        title: "Step response".into(),
        y_label: "Force (N)".into(),
        series: vec![
            Series::line("desired force", desired),
            Series::dashed("measured force", measured),
        ],
        markers: vec![Marker::new(0.02, "step")],
        ..TimePlot::default()
    }
}

/// All character data of the `<text>` elements, after checking the SVG is well-formed.
fn svg_texts(svg: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(svg).expect("SVG must be well-formed XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or_default().to_owned())
        .collect()
}

fn assert_png(path: &std::path::Path, width: u32, height: u32) -> Pixmap {
    let bytes = std::fs::read(path).expect("PNG written");
    let pixmap = Pixmap::decode_png(&bytes).expect("PNG decodes");
    assert_eq!((pixmap.width(), pixmap.height()), (width, height));
    pixmap
}

/// Fraction of pixels in a horizontal band that are clearly dark (text or lines).
fn dark_fraction(pixmap: &Pixmap, rows: std::ops::Range<u32>) -> f64 {
    let mut dark = 0usize;
    let mut total = 0usize;
    for y in rows {
        for x in 0..pixmap.width() {
            let p = pixmap.pixel(x, y).expect("inside the pixmap");
            total += 1;
            if u16::from(p.red()) + u16::from(p.green()) + u16::from(p.blue()) < 300 {
                dark += 1;
            }
        }
    }
    dark as f64 / total as f64
}

#[test]
fn bode_plot_writes_svg_and_png() {
    let dir = out_dir("bode");
    let plot = sample_bode();
    let written = plot.write(dir.join("bode")).expect("written");
    assert_eq!(written.files, [dir.join("bode.svg"), dir.join("bode.png")]);
    assert_eq!(written.skipped_points, 0);

    let svg = std::fs::read_to_string(&written.files[0]).expect("SVG written");
    let texts = svg_texts(&svg);
    for expected in [
        "Force response",
        "model continuous",
        "measured",
        "ω_o",
        "Frequency (Hz)",
        "Magnitude (dB)",
        "Phase (deg)",
    ] {
        assert!(
            texts.iter().any(|t| t == expected),
            "no text {expected:?} in {texts:?}"
        );
    }
    // Decade labels on the frequency axis, round angles on the phase axis.
    for tick in [
        "0.1",
        "1",
        "10",
        "100",
        "1000",
        "0",
        "\u{2212}90",
        "\u{2212}180",
    ] {
        assert!(
            texts.iter().any(|t| t == tick),
            "no tick label {tick:?} in {texts:?}"
        );
    }

    let png = assert_png(&written.files[1], plot.width, plot.height);
    // The title band holds rendered glyphs: the embedded font reached the rasteriser.
    assert!(
        dark_fraction(&png, 16..36) > 0.01,
        "no text drawn in the title band"
    );
}

#[test]
fn time_plot_writes_svg_and_png() {
    let dir = out_dir("time");
    let plot = sample_time();
    let svg_path = dir.join("step.svg");
    let png_path = dir.join("step.png");
    plot.write_svg(&svg_path).expect("SVG written");
    plot.write_png(&png_path).expect("PNG written");

    let texts = svg_texts(&std::fs::read_to_string(&svg_path).expect("SVG read"));
    for expected in [
        "Step response",
        "desired force",
        "measured force",
        "Time (s)",
        "Force (N)",
        "step",
    ] {
        assert!(
            texts.iter().any(|t| t == expected),
            "no text {expected:?} in {texts:?}"
        );
    }
    let png = assert_png(&png_path, plot.width, plot.height);
    assert!(
        dark_fraction(&png, 16..36) > 0.01,
        "no text drawn in the title band"
    );
}

#[test]
fn frequency_plot_draws_one_panel() {
    let points: Vec<(f64, f64)> = second_order(5.0, 50, 0.1, 100.0)
        .iter()
        .map(|p| (p.freq_hz, p.magnitude_db + 100.0))
        .collect();
    let plot = FrequencyPlot {
        title: "Output impedance".into(),
        y_label: "Impedance (dB re 1 N/m)".into(),
        series: vec![Series::line("model", points)],
        ..FrequencyPlot::default()
    };
    let rendered = plot.render().expect("rendered");
    let texts = svg_texts(rendered.svg());
    assert!(texts.iter().any(|t| t == "Impedance (dB re 1 N/m)"));
    assert!(!texts.iter().any(|t| t.contains("Phase")));
    let png = Pixmap::decode_png(&rendered.png().expect("PNG")).expect("decodes");
    assert_eq!((png.width(), png.height()), rendered.size());
}

#[test]
fn same_plot_gives_identical_bytes() {
    let first = sample_bode().render().expect("rendered");
    let second = sample_bode().render().expect("rendered");
    assert_eq!(first.svg(), second.svg());
    assert_eq!(first.png().expect("PNG"), second.png().expect("PNG"));
    let time = sample_time();
    assert_eq!(
        time.render().expect("rendered"),
        time.render().expect("rendered")
    );
}

#[test]
fn different_data_gives_different_drawings() {
    let mut changed = sample_bode();
    changed.series[1].points[3].magnitude_db += 6.0;
    assert_ne!(
        sample_bode().render().expect("rendered").svg(),
        changed.render().expect("rendered").svg()
    );
}

#[test]
fn undrawable_points_are_skipped_and_counted() {
    let mut plot = sample_bode();
    let points = &mut plot.series[1].points;
    points[0].magnitude_db = f64::NAN; // magnitude panel only
    points[1].phase_deg = f64::INFINITY; // phase panel only
    points[2].freq_hz = 0.0; // off a log axis: both panels
    plot.markers.push(Marker::new(-1.0, "off the axis"));
    let rendered = plot.render().expect("rendered");
    assert_eq!(rendered.skipped_points(), 1 + 1 + 2 + 1);
    assert!(
        !svg_texts(rendered.svg())
            .iter()
            .any(|t| t == "off the axis")
    );
    assert!(!rendered.svg().contains("NaN") && !rendered.svg().contains("inf"));
}

#[test]
fn markup_in_names_is_escaped() {
    let plot = TimePlot {
        series: vec![Series {
            name: "a < b & \"c\"".into(),
            style: Style::Markers,
            points: vec![(0.0, 1.0), (1.0, 2.0)],
        }],
        ..TimePlot::default()
    };
    let texts = svg_texts(plot.render().expect("rendered").svg());
    assert!(texts.iter().any(|t| t == "a < b & \"c\""), "{texts:?}");
}

#[test]
fn bad_input_gives_typed_errors() {
    let empty = BodePlot::default();
    assert!(matches!(empty.render(), Err(PlotError::NoSeries)));

    let mut no_points = sample_bode();
    no_points
        .series
        .push(BodeSeries::dashed("discrete", Vec::new()));
    match no_points.render() {
        Err(PlotError::EmptySeries { name }) => assert_eq!(name, "discrete"),
        other => panic!("expected EmptySeries, got {other:?}"),
    }

    let nothing_finite = TimePlot {
        series: vec![Series::line("nan", vec![(f64::NAN, 1.0), (0.0, f64::NAN)])],
        ..TimePlot::default()
    };
    assert!(matches!(
        nothing_finite.render(),
        Err(PlotError::NoFinitePoints)
    ));

    let tiny = BodePlot {
        width: 50,
        ..sample_bode()
    };
    assert!(matches!(
        tiny.render(),
        Err(PlotError::InvalidSize { width: 50, .. })
    ));
}

#[test]
fn unwritable_path_gives_io_error_naming_it() {
    let dir = out_dir("io");
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("not-a-dir");
    std::fs::write(&file, b"x").expect("file");
    let target = file.join("plot.svg");
    match sample_time().write_svg(&target) {
        Err(PlotError::Io { path, .. }) => assert_eq!(path, target),
        other => panic!("expected Io error, got {other:?}"),
    }
}

#[test]
fn write_appends_extensions_to_the_stem() {
    let dir = out_dir("stem");
    let written = sample_time().write(dir.join("run.v2")).expect("written");
    assert_eq!(
        written.files,
        [dir.join("run.v2.svg"), dir.join("run.v2.png")]
    );
    assert!(written.files.iter().all(|f| f.is_file()));
}
