//! The robot file: arbitrary bytes through sea-config's parser and validator (as UTF-8 when
//! they are, else lossily converted, as a user's editor might), then, for a file that
//! validates, through the conversion to sea-model's parameters and the stability checks of
//! `sead --check` (continuous, and sampled at the file's rate). No panic, and every error
//! names the file and a location inside it (line 1 to one past the last, column ≥ 1), a
//! message, and displays as `file:line:column: …` — but the line that ends a list cut at
//! `MAX_ERRORS`, saying how many more there were.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sea_config::{ConfigError, MAX_ERRORS, RobotConfig, to_model};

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
            let errors = errors.errors();
            assert!(!errors.is_empty());
            // Beyond MAX_ERRORS the list is cut and ends with one line saying how many more
            // there were: the only entry that is about no place in the file.
            let (last, located) = errors.split_last().expect("not empty");
            for e in located {
                check_error(e, &source);
            }
            if last.location().is_none() && located.len() >= MAX_ERRORS {
                assert!(
                    last.path().is_empty() && last.message().contains("not shown"),
                    "{last}"
                );
            } else {
                check_error(last, &source);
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
