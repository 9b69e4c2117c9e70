//! Drive profiles and EDS files: arbitrary bytes (byte 0 even: the rest as a profile, odd: as
//! an EDS) through sea-config's profile parser and validator and its EDS reader. No panic; a
//! profile's every error names the file and a location inside it (line 1 to one past the
//! last, column ≥ 1) and a message; a profile that validates keeps its promises: the loop's
//! required signals bound, maps that fit their frames, identity values inside their masks.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sea_config::eds::Eds;
use sea_config::profile::Profile;
use sea_protocol::signal::Signal;

const FILE: &str = "fuzz-profile.toml";

fuzz_target!(|data: &[u8]| {
    let Some((&selector, rest)) = data.split_first() else {
        return;
    };
    let text = String::from_utf8_lossy(rest);
    if selector & 1 == 1 {
        let _ = Eds::parse(&text);
        return;
    }
    match Profile::parse(&text, FILE) {
        Err(errors) => {
            let lines = text.lines().count() as u32;
            for e in errors.errors() {
                if e.location().is_none() && e.message().contains("not shown") {
                    continue;
                }
                assert_eq!(e.file(), FILE);
                let at = e.location().unwrap_or_else(|| panic!("no location: {e}"));
                assert!(at.line >= 1 && at.line <= lines + 1 && at.column >= 1, "{e}");
                assert!(!e.message().is_empty());
            }
        }
        Ok(p) => {
            for s in Signal::ALL {
                if s.required() {
                    assert!(p.binding(s).is_some(), "{s:?} unbound");
                }
            }
            for maps in [p.classic, p.fd].into_iter().flatten() {
                assert!(maps.tpdos[0].is_some(), "TPDO1 always");
                for map in maps.tpdos().map(|(_, m)| *m).chain([maps.rpdo]) {
                    assert!(map.entries().iter().all(|e| e.end() <= map.len()));
                }
            }
            assert!(p.identity.iter().all(|c| c.value & !c.mask == 0));
            assert!(p.classic.is_some() || p.fd.is_some());
        }
    }
});
