//! Fuzz-style properties: whatever the input, the parser returns (never panics), and every
//! error it returns names the file and a place inside it.

use proptest::prelude::*;
use sea_config::RobotConfig;

const EXAMPLE: &str = include_str!("../../examples/sim-robot.toml");

/// Checks what any result must satisfy for `source`.
fn check(source: &str) -> Result<(), TestCaseError> {
    let lines = u32::try_from(source.split('\n').count()).unwrap_or(u32::MAX);
    if let Err(errors) = RobotConfig::parse(source, "fuzz.toml") {
        prop_assert!(!errors.errors().is_empty());
        for error in errors.errors() {
            prop_assert!(error.to_string().starts_with("fuzz.toml"));
            prop_assert!(!error.message().is_empty());
            if let Some(at) = error.location() {
                prop_assert!(
                    at.line >= 1 && at.line <= lines,
                    "line {} of {lines}",
                    at.line
                );
                prop_assert!(at.column >= 1);
            }
        }
        // Display is one error per line.
        prop_assert_eq!(errors.to_string().lines().count(), errors.errors().len());
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn arbitrary_strings_never_panic(source in any::<String>()) {
        check(&source)?;
    }

    #[test]
    fn toml_like_strings_never_panic(source in r#"(\[\[?[a-z_.]{0,12}\]?\]?\n|[a-z_]{1,12} = (-?[0-9.e]{1,8}|"[a-z]{0,6}"|true|\[[0-9., \[\]]{0,16}\]|\{[a-z =0-9,]{0,16}\})\n){0,24}"#) {
        check(&source)?;
    }

    #[test]
    fn edited_examples_never_panic(cut in 0..EXAMPLE.len(), len in 0usize..40, insert in "[ -~\n]{0,12}") {
        // Replace a slice of a valid file (at character boundaries) with random text.
        let mut start = cut;
        while !EXAMPLE.is_char_boundary(start) { start -= 1; }
        let mut end = (start + len).min(EXAMPLE.len());
        while !EXAMPLE.is_char_boundary(end) { end -= 1; }
        let source = format!("{}{}{}", &EXAMPLE[..start], insert, &EXAMPLE[end..]);
        check(&source)?;
    }
}
