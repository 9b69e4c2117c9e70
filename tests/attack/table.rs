//! The attack table: one [`Row`] per fault, attack or process event, each measured value
//! beside its bound, printed (stdout, past the harness's capture, and
//! `results/attack/table.md`) and asserted.

use std::fmt::Write as _;
use std::io::Write as _;

/// A bound on a measured quantity, with the reason for its value.
#[derive(Clone, Debug)]
pub enum Bound {
    /// At most this many seconds of guest wall time.
    Wall(f64, &'static str),
    /// At most this many cycles (SYNCs on the bus: lockstep makes them exact).
    Cycles(usize, &'static str),
    /// At most this many seconds of guest wall time *and* this many cycles.
    Both(f64, usize, &'static str),
    /// Nothing to bound (no unsafe state arises, nothing to recover from), and why.
    None(&'static str),
}

impl Bound {
    fn text(&self) -> String {
        match self {
            Self::Wall(s, _) => format!("≤ {s:.1} s"),
            Self::Cycles(c, _) => format!("≤ {c} cyc"),
            Self::Both(s, c, _) => format!("≤ {s:.1} s, ≤ {c} cyc"),
            Self::None(_) => "—".into(),
        }
    }

    fn reason(&self) -> &'static str {
        match self {
            Self::Wall(_, r) | Self::Cycles(_, r) | Self::Both(_, _, r) | Self::None(r) => r,
        }
    }
}

/// A measured time: seconds of guest wall time and cycles (SYNCs), or not measured (the
/// event did not happen: that fails the row unless the bound is [`Bound::None`]).
#[derive(Clone, Debug)]
pub struct Timed {
    /// Seconds (guest wall time).
    pub seconds: Option<f64>,
    /// Cycles (SYNCs on the bus in the interval).
    pub cycles: Option<usize>,
    /// Its bound.
    pub bound: Bound,
}

impl Timed {
    /// Measured `seconds` and `cycles` against `bound`.
    pub fn new(seconds: Option<f64>, cycles: Option<usize>, bound: Bound) -> Self {
        Self {
            seconds,
            cycles,
            bound,
        }
    }

    /// Nothing measured, nothing to bound.
    pub fn none(reason: &'static str) -> Self {
        Self::new(None, None, Bound::None(reason))
    }

    /// Why it breaks its bound, if it does.
    fn violation(&self, what: &str) -> Option<String> {
        let over_s = |b: f64| match self.seconds {
            Some(s) if s <= b => None,
            Some(s) => Some(format!("{what} {s:.3} s > {b} s")),
            None => Some(format!("{what}: never reached")),
        };
        let over_c = |b: usize| match self.cycles {
            Some(c) if c <= b => None,
            Some(c) => Some(format!("{what} {c} cycles > {b}")),
            None => Some(format!("{what}: never reached")),
        };
        match self.bound {
            Bound::Wall(b, _) => over_s(b),
            Bound::Cycles(b, _) => over_c(b),
            Bound::Both(s, c, _) => over_s(s).or_else(|| over_c(c)),
            Bound::None(_) => None,
        }
    }

    fn text(&self) -> String {
        let v = match (self.seconds, self.cycles) {
            (Some(s), Some(c)) => format!("{s:.3} s / {c} cyc"),
            (Some(s), None) => format!("{s:.3} s"),
            (None, Some(c)) => format!("{c} cyc"),
            (None, None) if matches!(self.bound, Bound::None(_)) => "—".into(),
            (None, None) => "never".into(),
        };
        format!("{v} ({})", self.bound.text())
    }
}

/// One row of the table.
#[derive(Clone, Debug)]
pub struct Row {
    /// What happens (the fault, attack or event, and how it is caused).
    pub event: String,
    /// What the design says must follow.
    pub expected: String,
    /// What was seen (faults latched, the drive's state on the wire, the clear).
    pub observed: String,
    /// From the event to the first frame on the wire showing (or, where the drive cannot
    /// report, commanding) the drive out of operation enabled.
    pub safe: Timed,
    /// From the cause going away to the drive back in operation enabled on the wire after
    /// a successful clear and enable.
    pub recover: Timed,
    /// Frames lost: the target drive's TPDOs missing after sead's SYNCs, plus the frames
    /// sead could not send (`dropped_commands`), from the event to the recovery.
    pub lost: u64,
    /// The bound on `lost`, and why.
    pub lost_bound: (u64, &'static str),
    /// A further measured quantity with its bound (e.g. the worst cycle under a flood).
    pub metric: Option<Metric>,
    /// Checks of the row that failed (besides the bounds), each saying what and why.
    pub failures: Vec<String>,
}

/// A measured quantity of a row beyond the table's columns, with its bound.
#[derive(Clone, Debug)]
pub struct Metric {
    /// What it is.
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// Its upper bound.
    pub bound: f64,
    /// Its unit.
    pub unit: &'static str,
    /// Why the bound.
    pub reason: &'static str,
}

impl Metric {
    fn text(&self) -> String {
        format!(
            "{} {:.1} {} (≤ {:.1} {})",
            self.name, self.value, self.unit, self.bound, self.unit
        )
    }
}

impl Row {
    /// A row for `event` expecting `expected`, nothing measured yet (the scenario fills
    /// the rest).
    pub fn new(event: &str, expected: &str) -> Self {
        Self {
            event: event.into(),
            expected: expected.into(),
            observed: String::new(),
            safe: Timed::none("not measured"),
            recover: Timed::none("not measured"),
            lost: 0,
            lost_bound: (0, "nothing may be lost"),
            metric: None,
            failures: Vec::new(),
        }
    }

    /// Records a failed check unless `ok`.
    pub fn check(&mut self, ok: bool, what: impl FnOnce() -> String) {
        if !ok {
            self.failures.push(what());
        }
    }

    /// Every failure: the checks, then the bounds.
    pub fn all_failures(&self) -> Vec<String> {
        let mut f = self.failures.clone();
        f.extend(self.safe.violation("time to safe state"));
        f.extend(self.recover.violation("time to recover"));
        if let Some(m) = &self.metric
            && (m.value.is_nan() || m.value > m.bound)
        {
            f.push(m.text());
        }
        if self.lost > self.lost_bound.0 {
            f.push(format!("frames lost {} > {}", self.lost, self.lost_bound.0));
        }
        f
    }

    /// Whether it passed.
    pub fn passed(&self) -> bool {
        self.all_failures().is_empty()
    }
}

fn cell(s: &str) -> String {
    s.replace('|', "/").replace('\n', " ")
}

/// The table as Markdown, then each row's bounds' reasons and failures.
pub fn render(title: &str, rows: &[Row]) -> String {
    let mut t = format!("\n## {title}\n\n");
    t += "| # | event | expected reaction | observed reaction | time to safe state | \
          time to recover | frames lost | pass |\n|---|---|---|---|---|---|---|---|\n";
    for (i, r) in rows.iter().enumerate() {
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} ({}) | {} |",
            i + 1,
            cell(&r.event),
            cell(&r.expected),
            cell(&match &r.metric {
                Some(m) => format!("{}; {}", r.observed, m.text()),
                None => r.observed.clone(),
            }),
            r.safe.text(),
            r.recover.text(),
            r.lost,
            match r.lost_bound.0 {
                u64::MAX => "—".to_string(),
                b => format!("≤ {b}"),
            },
            if r.passed() { "yes" } else { "**NO**" }
        );
    }
    let passed = rows.iter().filter(|r| r.passed()).count();
    let _ = writeln!(
        t,
        "\n{passed} of {} rows pass.\n\nBounds and failures:\n",
        rows.len()
    );
    for (i, r) in rows.iter().enumerate() {
        let _ = writeln!(
            t,
            "{}. safe: {}; recover: {}; lost: {}{}{}",
            i + 1,
            r.safe.bound.reason(),
            r.recover.bound.reason(),
            r.lost_bound.1,
            r.metric
                .as_ref()
                .map(|m| format!("; {}: {}", m.name, m.reason))
                .unwrap_or_default(),
            r.all_failures()
                .iter()
                .map(|f| format!("\n   - FAILED: {f}"))
                .collect::<String>()
        );
    }
    t
}

/// Prints `text` straight to stdout (past the test harness's capture, so `tests/run`'s log
/// shows it) and writes it to `results/attack/<file>`.
pub fn publish(file: &str, text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes());
    let _ = out.flush();
    let dir = sea_hil::results::results_dir()
        .parent()
        .map(|p| p.join("attack"))
        .expect("results/hil has a parent");
    if std::fs::create_dir_all(&dir).is_ok() {
        let _ = std::fs::write(dir.join(file), text);
    }
}
