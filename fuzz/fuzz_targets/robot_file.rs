//! The robot file: arbitrary bytes through sea-config's parser and validator (as UTF-8 when
//! they are, else lossily converted, as a user's editor might), then, for a file that
//! validates, through the conversion to sea-model's parameters and the stability checks of
//! `sead --check` (continuous, and sampled at the file's rate). No panic, and every error
//! names the file and a location inside it (line 1 to one past the last, column ≥ 1), a
//! message, and displays as `file:line:column: …`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sea_config::{ConfigError, RobotConfig, to_model};

const FILE: &str = "fuzz.toml";

fn check_error(e: &ConfigError, source: &str) {
    assert_eq!(e.file(), FILE);
    let Some(at) = e.location() else {
        panic!("an error without a location: {e}");
    };
    let lines = source.lines().count() as u32;
    assert!(
        at.line >= 1 && at.line <= lines + 1 && at.column >= 1,
        "location {at} outside a file of {lines} lines: {e}"
    );
    assert!(!e.message().is_empty(), "an error without a message: {e}");
    assert!(e.to_string().starts_with(&format!("{FILE}:{at}")), "{e}");
}

fuzz_target!(|data: &[u8]| {
    let source = String::from_utf8_lossy(data);
    match RobotConfig::parse(&source, FILE) {
        Err(errors) => {
            assert!(!errors.errors().is_empty());
            for e in errors.errors() {
                check_error(e, &source);
            }
        }
        Ok(config) => {
            assert!(!config.actuators().is_empty());
            match to_model::models(&config) {
                Err(errors) => {
                    for e in errors.errors() {
                        check_error(e, &source);
                    }
                }
                Ok(models) => {
                    for m in &models {
                        if let Err(e) = m.check_sampled(&config, config.rt().period_s) {
                            check_error(&e, &source);
                        }
                    }
                }
            }
        }
    }
});
