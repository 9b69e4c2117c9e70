//! `sea design` as a user runs it: the built binary on the example robot files and on bad
//! ones, checked against the thesis's numbers, its own JSON, and the plot files it writes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use sea_client::design::text::num;
use sea_model::design::{Targets, impedance_with_designed_gains};
use sea_model::params::{Actuator, EmParams, Spring};
use serde_json::Value;

fn example(name: &str) -> PathBuf {
    [env!("CARGO_MANIFEST_DIR"), "..", "examples", name]
        .iter()
        .collect()
}

/// A fresh scratch directory for one test (removed first if a previous run left it).
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sea-design-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sea(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sea"))
        .args(args)
        .output()
        .expect("the sea binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

/// Runs `sea design` and requires success.
fn design(args: &[&str]) -> String {
    let mut all = vec!["design"];
    all.extend_from_slice(args);
    let o = sea(&all);
    assert!(
        o.status.success(),
        "sea {all:?} failed ({:?}):\n{}",
        o.status,
        stderr(&o)
    );
    stdout(&o)
}

fn json(args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.push("--json");
    let text = design(&all);
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON ({e}):\n{text}"))
}

fn f(v: &Value, path: &str) -> f64 {
    let mut at = v;
    for key in path.split('.') {
        at = match key.parse::<usize>() {
            Ok(i) => &at[i],
            Err(_) => &at[key],
        };
    }
    at.as_f64()
        .unwrap_or_else(|| panic!("{path} is not a number: {at}"))
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// The three figures in `dir`, each as a valid SVG and PNG.
fn assert_plots(dir: &Path) {
    for stem in ["force_response", "output_impedance", "large_force_envelope"] {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg")))
            .unwrap_or_else(|e| panic!("{stem}.svg in {}: {e}", dir.display()));
        assert!(
            svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
            "{stem}.svg"
        );
        // A drawn curve is a path or polyline with many points; an empty frame is < 10 kB.
        assert!(svg.len() > 10_000, "{stem}.svg is only {} bytes", svg.len());
        assert!(!svg.contains("NaN"), "{stem}.svg contains NaN");
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png signature");
        // A 960 px wide figure with text and curves compresses to tens of kB; a blank canvas
        // to a few hundred bytes.
        assert!(png.len() > 20_000, "{stem}.png is only {} bytes", png.len());
    }
}

#[test]
fn em_prototype_report_has_the_table_5_1_numbers_and_plots() {
    let out = scratch("em");
    let text = design(&[
        example("em-prototype.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    // ω_o = √(k_s/m_m) = √(286000/128) = 47.27 rad/s = 7.523 Hz (table 5.1: 7.5 Hz), printed to
    // four figures.
    assert!(text.contains("ω_o  47.27 rad/s = 7.523 Hz"), "{text}");
    // ω_c is the design target, 30 Hz (table 5.1), exactly: K_p = (ω_c/ω_o)² (eq. 5.22).
    assert!(text.contains("ω_c  188.5 rad/s = 30 Hz"), "{text}");
    // K_p = 15.9 and K_d = 0.160 s (the example's header, eqs. 5.22–5.23).
    assert!(text.contains("K_p  = 15.9"), "{text}");
    assert!(text.contains("K_d  = 0.16 s"), "{text}");
    assert!(
        text.contains("designed for ω_c/2π = 30 Hz, ζ_c = 1"),
        "{text}"
    );
    // m_eq = m_m/K_p = 128/15.90 (eq. 5.25).
    assert!(text.contains("m_eq = 8.049 kg"), "{text}");
    for section in [
        "Parameters (SI)",
        "Dimensionless groups",
        "Closed loop",
        "Output impedance",
        "Stiction residual",
        "Stability",
        "Large-force envelope",
        "Spring:",
        "Loop rate needed",
    ] {
        assert!(text.contains(section), "missing {section}:\n{text}");
    }
    assert!(!text.contains("NaN") && !text.contains("inf "), "{text}");
    assert_plots(&out.join("em"));
}

#[test]
fn hydro_elastic_prototype_report_has_the_chapter_4_numbers_and_plots() {
    let out = scratch("hydro");
    let text = design(&[
        example("hydro-elastic-prototype.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    // ω_o = k_s K_sat/A² (eq. 4.13) = 160 rad/s with table 4.2's values.
    assert!(text.contains("ω_o  160 rad/s = 25.47 Hz"), "{text}");
    // Fig. 4-5's groups V = 4.4 and κ = 2: the file derives τ_v and K from them, written to 4
    // figures, so they print as 4.401 and 2.
    assert!(text.contains("V      = 4.401"), "{text}");
    assert!(text.contains("κ      = 2 "), "{text}");
    assert!(text.contains("Routh (V > I"), "{text}");
    assert!(!text.contains("NaN"), "{text}");
    assert_plots(&out.join("hydro"));
    let v = json(&[
        example("hydro-elastic-prototype.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = &v["actuators"][0];
    // m_eq = A/(K K_i K_v) (eq. 4.21) from the file's values, to rounding.
    let meq = 1.2903e-4 / (7.494e-6 * 50.0 * 1.9664e-2);
    assert!(rel(f(r, "equivalent_mass_kg"), meq) < 1e-9);
    // The thesis quotes m_eq = 20 kg (§4.4.3, fig. 4-17); with table 4.2's ω_o = 160 rad/s and
    // fig. 4-12's K_i = 50 it is k_s/(κ ω_o K_i) = 17.5 kg: the thesis rounds κ and quotes ω_o
    // as 150, 152 and 160 rad/s, so 15 %.
    assert!(rel(f(r, "equivalent_mass_kg"), 20.0) < 0.15);
    assert!(text.contains(&format!("m_eq = {} kg", num(meq))), "{text}");
    assert_eq!(r["stability"]["routh"]["verdict"], "stable");
}

#[test]
fn json_agrees_with_the_text() {
    let out = scratch("json");
    let file = example("em-prototype.toml");
    let args = [file.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let text = design(&args);
    let v = json(&args);
    assert_eq!(v["actuators"].as_array().unwrap().len(), 1);
    let r = &v["actuators"][0];
    assert_eq!(r["actuator"], "em");
    assert_eq!(r["kind"], "em");
    assert_eq!(r["gains"]["source"], "designed");
    // Every number the text prints at four figures is the JSON's, rounded the same way.
    for path in [
        "frequencies.omega_o.rad_per_s",
        "frequencies.omega_o.hz",
        "frequencies.omega_c.rad_per_s",
        "gains.values.0.value",
        "gains.values.1.value",
        "continuous.bandwidth_3db.hz",
        "discrete.bandwidth_3db.hz",
        "equivalent_mass_kg",
        "envelope.max_force_n",
        "spring.lower_n_per_m",
        "impedance.0.thesis_n_per_m",
        "impedance.3.discrete_n_per_m",
    ] {
        let x = num(f(r, path));
        assert!(
            text.contains(&x),
            "{path} = {x} is not in the text:\n{text}"
        );
    }
    // SI: the EM prototype's ω_o in rad/s and Hz (table 5.1), to the rounding of 4 figures.
    assert!((f(r, "frequencies.omega_o.rad_per_s") - 47.27).abs() < 0.005);
    assert!((f(r, "frequencies.omega_o.hz") - 7.523).abs() < 0.0005);
    // No loop rate the file allows (≤ 10 kHz) keeps the EM design's −3 dB bandwidth within 5 %
    // of the continuous one (it is on a flat shoulder of the response); the text and the JSON
    // give the same reason.
    let reason = r["required_loop_rate"]["reason"].as_str().unwrap();
    assert!(reason.contains("no loop rate up to 10000 Hz"), "{reason}");
    assert!(text.contains(&format!("none: {reason}")), "{text}");
    // The impedance frequencies are the file's.
    let freqs: Vec<f64> = r["impedance"]
        .as_array()
        .unwrap()
        .iter()
        .map(|z| z["frequency_hz"].as_f64().unwrap())
        .collect();
    assert_eq!(freqs, [1.0, 7.5, 30.0, 100.0]);
    // The plots listed are the ones written.
    let plots = r["plots"].as_array().unwrap();
    assert_eq!(plots.len(), 6);
    for p in plots {
        assert!(Path::new(p.as_str().unwrap()).is_file(), "{p}");
    }
}

#[test]
fn at_the_loop_rate_the_report_asks_for_the_sampled_loop_is_the_continuous_one() {
    let dir = scratch("rate");
    let file = example("hydro-elastic-prototype.toml");
    let out = dir.join("out");
    let v = json(&[file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let r = &v["actuators"][0];
    assert_eq!(r["discrete"]["stability"], "stable");
    // At 1 kHz the hold and the one-period delay cost the prototype's PI loop more than 10° of
    // phase margin, so the report asks for a faster loop (within the file's 10 kHz limit), and
    // says the file's is too slow.
    let rate = f(r, "required_loop_rate.rate_hz");
    assert!(rate > 1000.0 && rate <= 10_000.0, "{rate}");
    assert_eq!(r["required_loop_rate"]["file_rate_meets"], false);
    // Run again at that rate: the sampled loop then meets the requirement the report states
    // (the −3 dB bandwidth within 5 % of the continuous one, at most 10° of phase margin
    // lost), and the report says so.
    let source = std::fs::read_to_string(&file)
        .unwrap()
        .replace("rate_hz = 1000.0", &format!("rate_hz = {}", rate.ceil()))
        // The SYNC window must fit in the shorter cycle.
        .replace("sync_window_s = 0.0005", "sync_window_s = 0.00005");
    let path = dir.join("hydro-fast.toml");
    std::fs::write(&path, source).unwrap();
    let v = json(&[path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let r = &v["actuators"][0];
    let (c, d) = (
        f(r, "continuous.bandwidth_3db.hz"),
        f(r, "discrete.bandwidth_3db.hz"),
    );
    assert!(rel(d, c) <= 0.05, "continuous {c} Hz, discrete {d} Hz");
    let loss =
        f(r, "continuous.margins.phase_margin_deg") - f(r, "discrete.margins.phase_margin_deg");
    assert!(loss <= 10.0, "phase margin lost: {loss}°");
    assert_eq!(r["required_loop_rate"]["file_rate_meets"], true);
}

#[test]
fn freq_and_actuator_select_what_is_reported() {
    let out = scratch("select");
    let v = json(&[
        example("sim-robot.toml").to_str().unwrap(),
        "--actuator",
        "hydro",
        "--freq",
        "2",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    let a = v["actuators"].as_array().unwrap();
    assert_eq!(a.len(), 1);
    assert_eq!(a[0]["actuator"], "hydro");
    let freqs: Vec<f64> = a[0]["impedance"]
        .as_array()
        .unwrap()
        .iter()
        .map(|z| z["frequency_hz"].as_f64().unwrap())
        .collect();
    assert_eq!(freqs, [2.0, 20.0]);
    // The free-mass load of this file gives ω_l = √(k_s/m_l).
    assert!(a[0]["frequencies"]["omega_l"]["hz"].as_f64().unwrap() > 0.0);
    assert!(out.join("hydro").join("force_response.png").is_file());
    assert!(
        !out.join("em").exists(),
        "only the named actuator is designed"
    );
    // Without --actuator every actuator is designed.
    let all = json(&[
        example("sim-robot.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(all["actuators"].as_array().unwrap().len(), 2);
    // An unknown name lists the ones there are.
    let o = sea(&[
        "design",
        example("sim-robot.toml").to_str().unwrap(),
        "--actuator",
        "ankle",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("no actuator named \"ankle\"; the file has: em, hydro"),
        "{e}"
    );
}

#[test]
fn the_minimal_example_is_designed_too() {
    let out = scratch("minimal");
    let v = json(&[
        example("minimal.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = &v["actuators"][0];
    assert_eq!(r["kind"], "velocity_source");
    // The file's comment: K = 2.513e-3 gives ω_c = k_s K K_m = 2π·20 Hz (eq. 3.13); the gain
    // is written to 4 figures, so 0.05 %.
    assert!(rel(f(r, "frequencies.omega_c.hz"), 20.0) < 5e-4);
    // The first-order loop: the −3 dB bandwidth is ω_c itself (no filters in the file).
    assert!(
        rel(
            f(r, "continuous.bandwidth_3db.hz"),
            f(r, "frequencies.omega_c.hz")
        ) < 1e-6
    );
    // b_eq = 1/(K K_m) (eq. 3.25).
    assert!(rel(f(r, "equivalent_damping_n_s_per_m"), 1.0 / 2.513e-3) < 1e-9);
    assert_plots(&out.join("joint"));
}

/// Writes `source` with the line starting (after indentation) with `prefix` replaced by
/// `line`, returns the file and the 1-based line number edited.
fn bad_file(dir: &Path, example_name: &str, prefix: &str, line: &str) -> (PathBuf, usize) {
    let source = std::fs::read_to_string(example(example_name)).unwrap();
    let mut at = None;
    let edited: Vec<String> = source
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if l.trim_start().starts_with(prefix) {
                assert!(at.is_none(), "{prefix:?} starts more than one line");
                at = Some(i + 1);
                format!("{}{line}", &l[..l.len() - l.trim_start().len()])
            } else {
                l.to_owned()
            }
        })
        .collect();
    let path = dir.join(example_name);
    std::fs::write(&path, edited.join("\n") + "\n").unwrap();
    (
        path,
        at.unwrap_or_else(|| panic!("no line starts with {prefix:?}")),
    )
}

/// Runs `sea design` on a bad file and returns its stderr, requiring failure, no report and
/// no NaN anywhere.
fn refused(path: &Path, out: &Path) -> String {
    let o = sea(&[
        "design",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(o.stdout.is_empty(), "a report was printed:\n{}", stdout(&o));
    let e = stderr(&o);
    assert!(!e.contains("NaN"), "{e}");
    e
}

#[test]
fn negative_mass_is_refused_at_its_line() {
    let dir = scratch("bad-mass");
    let (path, line) = bad_file(
        &dir,
        "em-prototype.toml",
        "motor_mass = ",
        "motor_mass = -128.0",
    );
    let e = refused(&path, &dir.join("out"));
    let at = format!("{}:{line}:", path.display());
    assert!(e.contains(&at), "no {at} in: {e}");
    assert!(e.contains("actuator[0].em.motor_mass"), "{e}");
    // It says what would be valid.
    assert!(e.contains("> 0"), "{e}");
    assert!(!dir.join("out").exists(), "no plots for a bad file");
}

#[test]
fn zero_stiffness_is_refused_at_its_line() {
    let dir = scratch("bad-ks");
    let (path, line) = bad_file(
        &dir,
        "hydro-elastic-prototype.toml",
        "stiffness = ",
        "stiffness = 0.0",
    );
    let e = refused(&path, &dir.join("out"));
    assert!(e.contains(&format!("{}:{line}:", path.display())), "{e}");
    assert!(e.contains("actuator[0].spring.stiffness"), "{e}");
    assert!(e.contains("> 0"), "{e}");
}

#[test]
fn unstable_gains_are_refused_at_the_gain() {
    let dir = scratch("bad-routh");
    // K_i = 800 1/s > 1/τ_v = 704 1/s: Routh's condition (eq. 4.19) fails.
    let (path, line) = bad_file(&dir, "hydro-elastic-prototype.toml", "ki = ", "ki = 800.0");
    let e = refused(&path, &dir.join("out"));
    assert!(e.contains(&format!("{}:{line}:", path.display())), "{e}");
    assert!(e.contains("actuator[0].control.ki"), "{e}");
    assert!(
        e.contains("unstable") && e.contains("must lie below"),
        "{e}"
    );
}

#[test]
fn gains_unstable_only_when_sampled_are_refused_with_a_rate_that_works() {
    let dir = scratch("bad-sampled");
    let source = std::fs::read_to_string(example("em-prototype.toml")).unwrap();
    // Gains of the design written out, sampled at 200 Hz without the derivative filter: the
    // continuous loop is stable, the sampled one (one period of delay) is not.
    let source = source
        .replace(
            "design = { bandwidth_hz = 30.0, damping_ratio = 1.0 }",
            "kp = 16.0\n  kd = 0.16",
        )
        .replace("rate_hz = 1000.0", "rate_hz = 200.0")
        .replace("derivative_filter_hz = 200.0", "derivative_filter_hz = 0.0");
    let path = dir.join("em-200hz.toml");
    std::fs::write(&path, &source).unwrap();
    let line = source
        .lines()
        .position(|l| l.contains("kd = 0.16"))
        .unwrap()
        + 1;
    let e = refused(&path, &dir.join("out"));
    assert!(e.contains(&format!("{}:{line}:", path.display())), "{e}");
    assert!(e.contains("actuator[0].control.kd"), "{e}");
    assert!(e.contains("unstable when sampled"), "{e}");
    assert!(e.contains("raise rt.rate_hz to at least"), "{e}");
}

#[test]
fn an_unreadable_file_and_a_bad_freq_are_errors() {
    let dir = scratch("bad-args");
    let o = sea(&["design", "/nonexistent/robot.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/nonexistent/robot.toml: cannot read it"));
    let o = sea(&[
        "design",
        example("em-prototype.toml").to_str().unwrap(),
        "--freq",
        "-5",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--freq[0]: -5 is not a frequency"),
        "{}",
        stderr(&o)
    );
    // Usage errors are clap's, exit code 2.
    let o = sea(&["design"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn spring_selection_gives_a_range_or_says_why_there_is_none() {
    let dir = scratch("spring");
    // The limit is checked at 1 Hz, where |Z| of the prototype is ≈ 1 kN/m (mostly b_m through
    // the spring, eq. 5.8) and grows with k_s when the gains are re-designed for the same
    // ω_c, ζ_c.
    let with_limit = |z: f64| {
        bad_file(
            &dir,
            "em-prototype.toml",
            "large_force_bandwidth_hz = ",
            &format!(
                "large_force_bandwidth_hz = 7.5\nmax_impedance = {{ frequency_hz = 1.0, \
                 newtons_per_metre = {z} }}"
            ),
        )
        .0
    };
    let path = with_limit(3000.0);
    let v = json(&[
        path.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    let s = &v["actuators"][0]["spring"];
    assert_eq!(s["status"], "admissible");
    let (lo, hi, rec) = (
        f(s, "lower_n_per_m"),
        f(s, "upper_n_per_m"),
        f(s, "recommended_n_per_m"),
    );
    // Lower bound k_s ≥ ω_o² m_m with ω_o = 2π·7.5 Hz (eq. 5.9), to rounding.
    assert!(rel(lo, (std::f64::consts::TAU * 7.5).powi(2) * 128.0) < 1e-9);
    // The upper bound is where |Z(1 Hz)|, gains re-designed for ω_c = 2π·30 Hz and ζ_c = 1
    // (eqs. 5.22–5.23), reaches the limit: evaluated here by the library, 1e-6 for the
    // fixed-point iteration's convergence.
    let em = Actuator::Em(EmParams {
        spring: Spring::Linear { stiffness: 286e3 },
        motor_mass: 128.0,
        damping: 2500.0,
        force_limit: 1350.0,
        velocity_limit: 0.25,
        coulomb_friction: 0.0,
        static_friction: 0.0,
    });
    let targets = Targets::from_hz(30.0, 1.0);
    let z_hi = impedance_with_designed_gains(&em, hi, &targets, std::f64::consts::TAU).unwrap();
    assert!(
        rel(z_hi, 3000.0) < 1e-6,
        "|Z| at the upper bound {hi} N/m: {z_hi}"
    );
    assert_eq!(s["upper_bound"], "impedance");
    // The recommendation is the geometric mean of the bounds, and meets the limit.
    assert!(rel(rec, (lo * hi).sqrt()) < 1e-9);
    assert!(f(s, "impedance_at_recommended_n_per_m") <= 3000.0);
    assert_eq!(s["current_admissible"], true);

    // 100 N/m at 1 Hz, a tenth of what the prototype has, needs a spring far below the
    // 284 kN/m that ω_o needs: none exists.
    let path = with_limit(100.0);
    let text = design(&[
        path.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    assert!(
        text.contains("no admissible spring: no spring meets both"),
        "{text}"
    );
    assert!(text.contains("relax one requirement"), "{text}");
}
