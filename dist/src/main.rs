//! `sea-dist OUT_DIR`: writes the man pages and shell completions of sead's three command
//! lines, made from their parsers' own clap definitions, for the Debian package
//! (`packaging/build-deb`; `daemon/Cargo.toml`'s `[package.metadata.deb]` takes them from
//! there):
//!
//! ```text
//! OUT_DIR/man/sead.1  sea.1  sea-<subcommand>.1 (every subcommand of sea)  sea-sim.1
//! OUT_DIR/completions/bash/{sead,sea,sea-sim}
//! OUT_DIR/completions/zsh/{_sead,_sea,_sea-sim}
//! OUT_DIR/completions/fish/{sead,sea,sea-sim}.fish
//! ```
//!
//! `sea`'s subcommands come from `sea_client::cli::Cli::command()`, so a new one gets its page
//! and its completions without a change here. Exit status 0, 1 if a file cannot be written
//! (saying which), 2 for bad arguments.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Command, CommandFactory};
use clap_complete::Shell;

/// The three command lines: sead's, sea's (with its subcommands) and sea-sim's.
fn commands() -> [Command; 3] {
    [
        sead::cli::Cli::command(),
        sea_client::cli::Cli::command(),
        sea_sim::process::Args::command(),
    ]
}

/// A completion script's file name from its command's name.
type FileName = fn(&str) -> String;

/// The shells completed, each with the directory name under `completions/` and the file name
/// its completion loader looks for (bash-completion: the command's name; zsh: `_` and the
/// name; fish: the name and `.fish`).
const SHELLS: [(Shell, &str, FileName); 3] = [
    (Shell::Bash, "bash", |name| name.to_owned()),
    (Shell::Zsh, "zsh", |name| format!("_{name}")),
    (Shell::Fish, "fish", |name| format!("{name}.fish")),
];

/// An error naming the file or directory it is about.
fn at(path: &Path) -> impl FnOnce(std::io::Error) -> String + '_ {
    move |e| format!("sea-dist: cannot write {}: {e}", path.display())
}

/// Writes every man page and completion script under `out`; returns the files written.
fn generate(out: &Path) -> Result<Vec<PathBuf>, String> {
    let man = out.join("man");
    // A stale page of a subcommand that is gone must not be packaged.
    if man.exists() {
        fs::remove_dir_all(&man).map_err(at(&man))?;
    }
    fs::create_dir_all(&man).map_err(at(&man))?;
    let mut written = Vec::new();
    for cmd in commands() {
        // One page for the command and one per (visible) subcommand, named sea-status.1 etc.
        clap_mangen::generate_to(cmd.clone(), &man).map_err(at(&man))?;
        for (shell, dir, file_name) in SHELLS {
            let dir = out.join("completions").join(dir);
            fs::create_dir_all(&dir).map_err(at(&dir))?;
            let name = cmd.get_name().to_owned();
            let path = dir.join(file_name(&name));
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut cmd.clone(), &name, &mut script);
            fs::write(&path, script).map_err(at(&path))?;
            written.push(path);
        }
    }
    for entry in fs::read_dir(&man).map_err(at(&man))? {
        written.push(entry.map_err(at(&man))?.path());
    }
    written.sort();
    Ok(written)
}

fn main() -> ExitCode {
    let mut args = std::env::args_os().skip(1);
    let (Some(out), None) = (args.next(), args.next()) else {
        eprintln!(
            "usage: sea-dist OUT_DIR\n(writes OUT_DIR/man/*.1 and OUT_DIR/completions/{{bash,zsh,fish}}/*)"
        );
        return ExitCode::from(2);
    };
    match generate(Path::new(&out)) {
        Ok(files) => {
            for f in files {
                println!("{}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh scratch directory of this test process.
    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("sea-dist-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn every_sea_subcommand_gets_a_page_and_every_cli_its_completions() {
        let out = scratch("all");
        let files = generate(&out).unwrap();
        let man = |name: &str| fs::read_to_string(out.join("man").join(name));
        for name in ["sead.1", "sea.1", "sea-sim.1"] {
            let page = man(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(page.starts_with(".ie \\n(.g .ds Aq"), "{name}: {page}");
        }
        // From the parser: sead's flags, sea-sim's value names.
        let sead = man("sead.1").unwrap();
        for flag in [
            "check",
            "sim",
            "require\\-rt",
            "lockstep",
            "record",
            "config",
        ] {
            assert!(
                sead.contains(&format!("\\-\\-{flag}")),
                "sead.1 lacks --{flag}"
            );
        }
        assert!(man("sea-sim.1").unwrap().contains("ifname"));
        let subcommands: Vec<String> = sea_client::cli::Cli::command()
            .get_subcommands()
            .filter(|s| !s.is_hide_set())
            .map(|s| s.get_name().to_owned())
            .collect();
        assert!(subcommands.len() >= 10, "{subcommands:?}");
        for sub in &subcommands {
            let page = man(&format!("sea-{sub}.1")).unwrap_or_else(|e| panic!("sea-{sub}.1: {e}"));
            assert!(
                page.contains(&format!("sea\\-{sub}")),
                "sea-{sub}.1: {page}"
            );
        }
        for (_, dir, file_name) in SHELLS {
            for name in ["sead", "sea", "sea-sim"] {
                let path = out.join("completions").join(dir).join(file_name(name));
                assert!(files.contains(&path), "{} not listed", path.display());
                let script = fs::read_to_string(&path).unwrap();
                // Every one of them has a --config option (fish writes it `-l config`).
                assert!(script.contains("config"), "{}", path.display());
            }
        }
        assert!(
            fs::read_to_string(out.join("completions/bash/sea"))
                .unwrap()
                .contains("status")
        );
        let _ = fs::remove_dir_all(&out);
    }

    #[test]
    fn a_stale_page_is_removed_and_an_unwritable_directory_is_named() {
        let out = scratch("stale");
        fs::create_dir_all(out.join("man")).unwrap();
        fs::write(out.join("man/sea-gone.1"), "old").unwrap();
        generate(&out).unwrap();
        assert!(!out.join("man/sea-gone.1").exists());
        let _ = fs::remove_dir_all(&out);
        // A file where the output directory should be.
        let file = scratch("file");
        fs::write(&file, "").unwrap();
        let e = generate(&file).unwrap_err();
        assert!(
            e.starts_with(&format!("sea-dist: cannot write {}", file.display())),
            "{e}"
        );
        let _ = fs::remove_file(&file);
    }
}
