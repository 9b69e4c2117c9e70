//! Measuring an actuator's closed-loop force response F_l/F_d through the daemon, as the
//! thesis measures it (figs. 4-12 and 5-17: load end fixed, swept sines of desired force,
//! magnitude and phase of the spring force against the command), and comparing it with
//! `sea-model`'s discrete prediction.
//!
//! The pieces, usable on their own:
//!
//! - [`Excitation`]: what is commanded per cycle — stepped sines ([`Excitation::stepped`],
//!   whole periods at each frequency, a settle time then a measured window) or a logarithmic
//!   chirp ([`Excitation::chirp`]) — and the analysis windows;
//! - the estimate, pure functions of samples ([`Sample`]: cycle index, applied F_d, measured
//!   F_l): [`fit_sinusoid`] fits `a·sin φ + b·cos φ + c` by least squares, [`response_at`]
//!   gives the response at one frequency, [`Excitation::analyse`] at every window. They do
//!   not need a [`Client`](crate::Client): the HIL suite and offline analyses of recordings
//!   (`sea record`) feed them their own samples;
//! - [`measure`]: runs an excitation with a [`Client`](crate::Client) in step with the
//!   daemon's cycle;
//! - [`predict`]: the model's discrete response for an actuator of a robot file;
//! - [`output`]: CSV and the Bode plot with the prediction overlaid.
//!
//! # Why the estimate holds up when frames are missed or setpoints are held
//!
//! The telemetry service keeps a history of 1, so a client that is late for a cycle never
//! sees that cycle's frame; a setpoint it sends late is not there when the daemon starts the
//! next cycle, and the daemon keeps applying the previous one. The estimate therefore uses
//! neither a sample clock of its own nor the values it meant to send:
//!
//! - time is the telemetry's own cycle index (`TelemetryFrame::sequence`), so each received
//!   frame sits at its true sampling instant k·T and a missed frame is a missing sample, not
//!   a shift of the ones after it (timestamps jitter by the wake latency; the loop and the
//!   model sample at cycles);
//! - F_d is the *applied* desired force from the same frame as the measured F_l, so the
//!   ratio is the response of the loop to what it was actually given;
//! - the least-squares fit is over exactly the samples received, with no assumption of even
//!   spacing: for a steady sinusoid the received samples lie on it, whichever are missing.
//!
//! A held setpoint perturbs F_d at that cycle; the loop responds to that perturbation in F_l
//! as it does to the rest, its component at the swept frequency is small and appears in both
//! fits, and the residuals and [`ResponsePoint::coherence`] show it. [`RunStats`] counts
//! missed frames and held setpoints; the tests check recovery with both.
//!
//! ```
//! use sea_client::sweep::{Excitation, Sample, Timing};
//! // A loop at 1 kHz whose output is half the input, delayed by two cycles.
//! let e = Excitation::stepped(&[5.0, 20.0], 10.0, 0.0, 1e-3, &Timing::default()).unwrap();
//! let samples: Vec<Sample> = (2..e.cycles())
//!     .filter(|k| k % 3 != 0) // a third of the frames missed
//!     .map(|k| Sample { cycle: k, desired: e.force_at(k), measured: 0.5 * e.force_at(k - 2) })
//!     .collect();
//! for (w, p) in e.windows().iter().zip(e.analyse(&samples)) {
//!     let p = p.unwrap();
//!     assert!((p.magnitude() - 0.5).abs() < 1e-6);
//!     // Two cycles of delay: −2·T·f·360°.
//!     assert!((p.phase_deg + 2e-3 * w.freq_hz * 360.0).abs() < 1e-3);
//! }
//! ```

mod excitation;
mod fit;
pub mod output;
mod predict;
mod run;

pub use excitation::{Chirp, Excitation, ExcitationError, Timing, Window, log_frequencies};
pub use fit::{
    FitError, ResponsePoint, Sample, SineFit, fit_sinusoid, response_at, response_with_phase,
    unwrap_phases,
};
pub use predict::{PredictedPoint, Prediction, predict};
pub use run::{MeasureOptions, Measurement, RunStats, SweepError, measure};
