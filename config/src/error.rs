//! Errors that point into the robot file: file, line, column, field path, what is wrong.

use std::fmt;

/// A place in the robot file: 1-based line and column (columns count characters, not bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Location {
    /// Line number, starting at 1.
    pub line: u32,
    /// Column number in characters, starting at 1.
    pub column: u32,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// One thing wrong with a robot file.
///
/// Displays as `file:line:column: field.path: message`, e.g.
/// `examples/em.toml:14:15: actuator[0].em.motor_mass: must be > 0 kg (reflected motor mass
/// m_m), got -128`. The location is absent only when the file could not be read at all; the
/// field path is empty for TOML syntax errors and for whole-file problems.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    file: String,
    location: Option<Location>,
    path: String,
    message: String,
    /// Reading stopped here (a cap was reached): kept whatever [`MAX_ERRORS`] cuts.
    stopped_reading: bool,
}

/// A message with its control characters escaped (`\n` as the two characters `\\n`, an
/// escape sequence as `\\u{1b}`): a value echoed from a file can neither break the
/// one-error-per-line form nor drive the terminal that shows it.
fn escape_controls(message: &str) -> String {
    message
        .chars()
        .flat_map(|c| {
            let escaped: Vec<char> = if c.is_control() {
                c.escape_default().collect()
            } else {
                vec![c]
            };
            escaped
        })
        .collect()
}

impl ConfigError {
    /// An error about the field `path` (e.g. `actuator[0].control.kp`) of `file`, at `location`.
    ///
    /// Validators outside this crate (the daemon's bus-load budget, the model's stability
    /// check) normally use [`crate::RobotConfig::error_at`], which finds the location for them.
    pub fn new(
        file: impl Into<String>,
        location: Option<Location>,
        path: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self {
            file: file.into(),
            location,
            path: path.into(),
            message: escape_controls(&message.into()),
            stopped_reading: false,
        }
    }

    /// Marks this error as the place where reading stopped (a cap on the actuators or
    /// buses): it is shown even when [`MAX_ERRORS`] cuts the errors before it.
    pub(crate) fn stopped_reading(mut self) -> Self {
        self.stopped_reading = true;
        self
    }

    /// The file as it was named when it was read.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// Where in the file, if known.
    pub fn location(&self) -> Option<Location> {
        self.location
    }

    /// The field path, e.g. `bus[1].data_bitrate`; empty for syntax and whole-file errors.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// What is wrong and what would be valid.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(location) = self.location {
            write!(f, ":{location}")?;
        }
        if !self.path.is_empty() {
            write!(f, ": {}", self.path)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ConfigError {}

/// Every error found in one robot file, in file order (never empty).
///
/// Displays one error per line, so a user can fix them all in one go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigErrors {
    errors: Vec<ConfigError>,
}

/// Errors one [`ConfigErrors`] shows at most; one more says how many were left out.
///
/// A screenful or two: past it the same mistake is usually repeated (a wrong table header,
/// a unit off by a factor), fixing the first errors changes the rest, and a list of 30,000
/// lines helps nobody. Errors where reading stopped (too many actuators or buses) are shown
/// whatever the cut.
pub const MAX_ERRORS: usize = 100;

impl ConfigErrors {
    /// The errors collected while reading `file`; none at all where reading or validation
    /// failed would be a bug in this crate, reported as such rather than hidden.
    pub(crate) fn collected(errors: Vec<ConfigError>, file: &str) -> Self {
        Self::from_errors(errors).unwrap_or_else(|| {
            ConfigError::new(
                file,
                None,
                "",
                "rejected without a reason (a bug in sea-config: please report it)",
            )
            .into()
        })
    }

    /// Wraps errors, sorting them by position in the file (errors without one come first).
    /// Returns `None` when there are none, so an empty `ConfigErrors` cannot exist.
    ///
    /// More than [`MAX_ERRORS`] are cut to the first ones in file order (and every error
    /// where reading stopped), followed by one error saying how many more there were.
    pub fn from_errors(mut errors: Vec<ConfigError>) -> Option<Self> {
        if errors.is_empty() {
            return None;
        }
        errors.sort_by_key(|e| e.location);
        if errors.len() > MAX_ERRORS {
            let total = errors.len();
            let file = errors[0].file.clone();
            let stops = errors.iter().filter(|e| e.stopped_reading).count();
            let mut ordinary = MAX_ERRORS.saturating_sub(stops);
            errors.retain(|e| {
                if e.stopped_reading {
                    return true;
                }
                let keep = ordinary > 0;
                ordinary = ordinary.saturating_sub(1);
                keep
            });
            let more = match total - errors.len() {
                1 => "1 more error".to_owned(),
                n => format!("{n} more errors"),
            };
            errors.push(ConfigError::new(
                file,
                None,
                "",
                format!(
                    "{more} not shown ({total} in all, the first {MAX_ERRORS} above); fix \
                     these and check again"
                ),
            ));
        }
        Some(Self { errors })
    }

    /// The errors, in file order.
    pub fn errors(&self) -> &[ConfigError] {
        &self.errors
    }
}

impl From<ConfigError> for ConfigErrors {
    fn from(error: ConfigError) -> Self {
        Self {
            errors: vec![error],
        }
    }
}

impl IntoIterator for ConfigErrors {
    type Item = ConfigError;
    type IntoIter = std::vec::IntoIter<ConfigError>;
    fn into_iter(self) -> Self::IntoIter {
        self.errors.into_iter()
    }
}

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, error) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{error}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ConfigErrors {}
