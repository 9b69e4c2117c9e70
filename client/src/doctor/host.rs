//! Reading the host: every file `sea doctor` looks at is read through a root directory
//! (`/` on the real host; a fake tree in the tests, `sea doctor --root DIR`), and so is
//! what iproute2 says of a CAN interface: on `/` it runs `ip -details -json link show dev
//! IF`, under another root it reads `<root>/ip-details/<IF>.json` instead (a capture of
//! that command, for the tests).
//!
//! Also here: the small parsers of what those files hold (CPU lists, `/proc/self/limits`,
//! `/proc/self/status`, `/etc/passwd` and `/etc/group`, systemd unit settings and their
//! limit values).

use std::fs::Metadata;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The host as seen through a root directory.
#[derive(Debug, Clone)]
pub struct Host {
    root: PathBuf,
}

/// The directory under a fake root with the `ip -details -json link show` captures.
pub const IP_DETAILS_DIR: &str = "ip-details";

impl Host {
    /// The host under `root` (`/`: this machine).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// Whether this is the real host (root `/`), where `ip` is run.
    pub fn is_real(&self) -> bool {
        self.root == Path::new("/")
    }

    /// `abs` (an absolute path on the host) under the root.
    pub fn path(&self, abs: &str) -> PathBuf {
        self.root.join(abs.trim_start_matches('/'))
    }

    /// The contents of `abs`.
    pub fn read(&self, abs: &str) -> std::io::Result<String> {
        std::fs::read_to_string(self.path(abs))
    }

    /// The contents of `abs`, trimmed; `None` if it cannot be read.
    pub fn read_trimmed(&self, abs: &str) -> Option<String> {
        self.read(abs).ok().map(|s| s.trim().to_owned())
    }

    /// Whether `abs` exists (a broken symbolic link does not).
    pub fn exists(&self, abs: &str) -> bool {
        self.path(abs).exists()
    }

    /// The metadata of `abs` (following symbolic links).
    pub fn metadata(&self, abs: &str) -> std::io::Result<Metadata> {
        std::fs::metadata(self.path(abs))
    }

    /// The names of the entries of directory `abs` (empty if it cannot be read), sorted.
    pub fn list(&self, abs: &str) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(self.path(abs))
            .map(|entries| {
                entries
                    .filter_map(Result::ok)
                    .filter_map(|e| e.file_name().into_string().ok())
                    .collect()
            })
            .unwrap_or_default();
        names.sort();
        names
    }

    /// iproute2's JSON for interface `ifname`: `ip -details -json link show dev IFNAME` on
    /// the real host, `<root>/ip-details/<IFNAME>.json` under a fake root. The error says
    /// what failed and what to do.
    pub fn ip_link_json(&self, ifname: &str) -> Result<String, String> {
        if !self.is_real() {
            let file = self
                .root
                .join(IP_DETAILS_DIR)
                .join(format!("{ifname}.json"));
            return std::fs::read_to_string(&file)
                .map_err(|e| format!("cannot read {}: {e}", file.display()));
        }
        let out = Command::new("ip")
            .args(["-details", "-json", "link", "show", "dev", ifname])
            .output()
            .map_err(|e| {
                format!("cannot run `ip` ({e}): install iproute2 (apt install iproute2)")
            })?;
        if !out.status.success() {
            return Err(format!(
                "`ip -details -json link show dev {ifname}` failed ({}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
        String::from_utf8(out.stdout).map_err(|_| "`ip` printed something not UTF-8".into())
    }
}

/// The CPUs of a kernel CPU list (`0-3,5`, as in `/sys/devices/system/cpu/isolated`);
/// `None` if it is not one. Empty text is the empty list.
pub fn parse_cpu_list(text: &str) -> Option<Vec<u32>> {
    let mut cpus = Vec::new();
    for part in text.trim().split(',').filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (u32, u32) = (a.parse().ok()?, b.parse().ok()?);
                if b < a {
                    return None;
                }
                cpus.extend(a..=b);
            }
            None => cpus.push(part.parse().ok()?),
        }
    }
    Some(cpus)
}

/// A resource limit value: a number or unlimited.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// No limit (`unlimited`, systemd's `infinity`).
    Unlimited,
    /// This many (bytes, or a priority).
    Value(u64),
}

impl Limit {
    /// Whether it allows `need`.
    pub fn allows(self, need: u64) -> bool {
        match self {
            Self::Unlimited => true,
            Self::Value(v) => v >= need,
        }
    }
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Unlimited => f.write_str("unlimited"),
            Self::Value(v) => write!(f, "{v}"),
        }
    }
}

/// A soft and a hard limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// What is enforced.
    pub soft: Limit,
    /// What the process may raise the soft limit to.
    pub hard: Limit,
}

/// The soft and hard limits of `name` (e.g. `Max realtime priority`) in
/// `/proc/<pid>/limits` text.
pub fn proc_limit(limits: &str, name: &str) -> Option<Limits> {
    let line = limits.lines().find(|l| l.starts_with(name))?;
    let mut fields = line[name.len()..].split_whitespace();
    let value = |s: &str| match s {
        "unlimited" => Some(Limit::Unlimited),
        n => n.parse().ok().map(Limit::Value),
    };
    Some(Limits {
        soft: value(fields.next()?)?,
        hard: value(fields.next()?)?,
    })
}

/// The effective uid in `/proc/<pid>/status` text.
pub fn status_euid(status: &str) -> Option<u32> {
    let uids = status.lines().find_map(|l| l.strip_prefix("Uid:"))?;
    uids.split_whitespace().nth(1)?.parse().ok()
}

/// One account of `/etc/passwd` or group of `/etc/group`: its name and id.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Account {
    /// The name.
    pub name: String,
    /// The uid or gid.
    pub id: u32,
}

/// The entry `name` of `/etc/passwd` or `/etc/group` text (both have the name first and
/// the id third).
pub fn find_account(text: &str, name: &str) -> Option<Account> {
    text.lines().find_map(|l| {
        let mut f = l.split(':');
        (f.next()? == name).then_some(())?;
        let id = f.nth(1)?.parse().ok()?;
        Some(Account {
            name: name.to_owned(),
            id,
        })
    })
}

/// A systemd limit setting (`LimitRTPRIO=`, `LimitMEMLOCK=`): `soft:hard` or one value for
/// both; `infinity` or a number, with `K`, `M`, `G`, `T` (base 1024) when `bytes`.
pub fn parse_systemd_limit(value: &str, bytes: bool) -> Option<Limits> {
    let one = |s: &str| -> Option<Limit> {
        let s = s.trim();
        if s == "infinity" {
            return Some(Limit::Unlimited);
        }
        let (digits, scale) = match s.char_indices().last() {
            Some((i, c)) if bytes && c.is_ascii_alphabetic() => {
                let shift = match c.to_ascii_uppercase() {
                    'K' => 10,
                    'M' => 20,
                    'G' => 30,
                    'T' => 40,
                    _ => return None,
                };
                (&s[..i], 1u64 << shift)
            }
            _ => (s, 1),
        };
        digits
            .parse::<u64>()
            .ok()?
            .checked_mul(scale)
            .map(Limit::Value)
    };
    match value.split_once(':') {
        Some((soft, hard)) => Some(Limits {
            soft: one(soft)?,
            hard: one(hard)?,
        }),
        None => {
            let v = one(value)?;
            Some(Limits { soft: v, hard: v })
        }
    }
}

/// The `[Service]` settings of a systemd unit as installed: the unit file and its drop-ins
/// in the order systemd applies them (later assignments win).
#[derive(Debug, Clone, Default)]
pub struct Unit {
    /// The files read, in order (host paths).
    pub files: Vec<String>,
    /// The unit is masked: its most important file is a link to /dev/null (or empty), so
    /// systemd will not start it whatever the files below say.
    pub masked: Option<String>,
    settings: Vec<(String, String)>,
}

/// The template of an instance unit name (`sead@left.service` → `sead@.service`).
fn template_of(name: &str) -> Option<String> {
    let (prefix, rest) = name.split_once('@')?;
    let (instance, suffix) = rest.rsplit_once('.')?;
    (!instance.is_empty()).then(|| format!("{prefix}@.{suffix}"))
}

/// Where systemd looks for system units, most important first (systemd.unit(5), "Unit File
/// Load Path": the control directories of `systemctl set-property`, then the local
/// configuration, the runtime one of `systemctl edit --runtime`, and the packages').
pub const UNIT_DIRS: [&str; 6] = [
    "/etc/systemd/system.control",
    "/run/systemd/system.control",
    "/etc/systemd/system",
    "/run/systemd/system",
    "/usr/lib/systemd/system",
    "/lib/systemd/system",
];

impl Unit {
    /// Unit `name` (e.g. `sead.service`, or an instance `sead@left.service` of template
    /// `sead@.service`) on `host`: the first of [`UNIT_DIRS`] that has it (else its
    /// template), then every `*.conf` of `<dir>/<name>.d/` (and of the template's `.d/`) in
    /// those directories, by file name (one in `/etc` hiding one of the same name below
    /// it). `None` when no directory has it.
    pub fn load(host: &Host, name: &str) -> Option<Self> {
        let template = template_of(name);
        let names: Vec<&str> = std::iter::once(name).chain(template.as_deref()).collect();
        // The most important file that is there at all (a link to /dev/null is not a file,
        // and it masks the ones below it).
        let main = names.iter().find_map(|n| {
            UNIT_DIRS
                .iter()
                .map(|d| format!("{d}/{n}"))
                .find(|p| host.path(p).symlink_metadata().is_ok())
        })?;
        let resolved = std::fs::canonicalize(host.path(&main)).ok();
        if resolved.as_deref() == Some(Path::new("/dev/null"))
            || host.path(&main).metadata().is_ok_and(|m| m.len() == 0)
        {
            return Some(Self {
                files: vec![main.clone()],
                masked: Some(main),
                settings: Vec::new(),
            });
        }
        let mut dropins: Vec<(String, String)> = Vec::new();
        for n in names.iter().rev() {
            for dir in UNIT_DIRS.iter().rev() {
                let d = format!("{dir}/{n}.d");
                for file in host.list(&d).into_iter().filter(|f| f.ends_with(".conf")) {
                    dropins.retain(|(f, _)| *f != file);
                    dropins.push((file.clone(), format!("{d}/{file}")));
                }
            }
        }
        dropins.sort();
        let mut unit = Self::default();
        for path in std::iter::once(main).chain(dropins.into_iter().map(|(_, p)| p)) {
            if let Ok(text) = host.read(&path) {
                unit.add(&text);
                unit.files.push(path);
            }
        }
        Some(unit)
    }

    /// Adds the `[Service]` assignments of unit text `text`.
    pub fn add(&mut self, text: &str) {
        let mut in_service = false;
        for line in text.lines().map(str::trim) {
            if line.starts_with('[') {
                in_service = line == "[Service]";
            } else if in_service
                && !line.starts_with(['#', ';'])
                && let Some((k, v)) = line.split_once('=')
            {
                self.settings
                    .push((k.trim().to_owned(), v.trim().to_owned()));
            }
        }
    }

    /// The value of setting `key` (the last assignment), if set; an empty assignment
    /// resets the setting to its default, so it counts as not set.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.settings
            .iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
            .filter(|v| !v.is_empty())
    }

    /// The value of variable `var` in its `Environment=` settings, if set.
    pub fn environment(&self, var: &str) -> Option<String> {
        self.settings
            .iter()
            .rev()
            .filter(|(k, _)| k == "Environment")
            // An empty `Environment=` resets the list: nothing before it counts.
            .take_while(|(_, v)| !v.is_empty())
            .flat_map(|(_, v)| v.split_whitespace().rev())
            .find_map(|a| {
                a.trim_matches('"')
                    .strip_prefix(var)?
                    .strip_prefix('=')
                    .map(str::to_owned)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists() {
        assert_eq!(parse_cpu_list("0-3,5\n"), Some(vec![0, 1, 2, 3, 5]));
        assert_eq!(parse_cpu_list("\n"), Some(vec![]));
        assert_eq!(parse_cpu_list("3-1"), None);
        assert_eq!(parse_cpu_list("x"), None);
    }

    #[test]
    fn proc_limits() {
        let text = "Limit                     Soft Limit           Hard Limit           Units     \n\
                    Max locked memory         8388608              unlimited            bytes     \n\
                    Max realtime priority     0                    0                    \n";
        assert_eq!(
            proc_limit(text, "Max locked memory"),
            Some(Limits {
                soft: Limit::Value(8_388_608),
                hard: Limit::Unlimited
            })
        );
        assert_eq!(
            proc_limit(text, "Max realtime priority").map(|l| l.soft),
            Some(Limit::Value(0))
        );
        assert_eq!(proc_limit(text, "Max nice priority"), None);
    }

    #[test]
    fn systemd_limits() {
        let both = |v| Some(Limits { soft: v, hard: v });
        assert_eq!(parse_systemd_limit("95", false), both(Limit::Value(95)));
        assert_eq!(
            parse_systemd_limit("infinity", true),
            both(Limit::Unlimited)
        );
        assert_eq!(
            parse_systemd_limit("64M", true),
            both(Limit::Value(64 << 20))
        );
        assert_eq!(
            parse_systemd_limit("8M:infinity", true),
            Some(Limits {
                soft: Limit::Value(8 << 20),
                hard: Limit::Unlimited
            })
        );
        assert_eq!(parse_systemd_limit("64M", false), None);
        assert_eq!(parse_systemd_limit("lots", true), None);
    }

    #[test]
    fn accounts_and_uids() {
        let passwd = "root:x:0:0:root:/root:/bin/bash\nsead:x:998:998::/:/usr/sbin/nologin\n";
        assert_eq!(find_account(passwd, "sead").map(|a| a.id), Some(998));
        assert_eq!(find_account(passwd, "sea"), None);
        assert_eq!(
            status_euid("Name:\tsea\nUid:\t1000\t998\t998\t998\n"),
            Some(998)
        );
    }

    #[test]
    fn an_instance_unit_falls_back_to_its_template_and_its_drop_ins() {
        assert_eq!(
            template_of("sead@left.service").as_deref(),
            Some("sead@.service")
        );
        assert_eq!(template_of("sead.service"), None);
        assert_eq!(template_of("sead@.service"), None);
        let root = std::env::temp_dir().join(format!("sea-doctor-unit-{}", std::process::id()));
        let host = Host::new(&root);
        let write = |abs: &str, text: &str| {
            let p = host.path(abs);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        };
        write(
            "/usr/lib/systemd/system/sead@.service",
            "[Service]\nLimitRTPRIO=95\nUser=sead\n",
        );
        write(
            "/etc/systemd/system/sead@left.service.d/rt.conf",
            "[Service]\nLimitRTPRIO=60\n",
        );
        write(
            "/etc/systemd/system/sead@.service.d/a.conf",
            "[Service]\nUser=robot\n",
        );
        let left = Unit::load(&host, "sead@left.service").unwrap();
        assert_eq!(
            (left.get("LimitRTPRIO"), left.get("User")),
            (Some("60"), Some("robot"))
        );
        assert_eq!(left.files.len(), 3, "{:?}", left.files);
        let right = Unit::load(&host, "sead@right.service").unwrap();
        assert_eq!(right.get("LimitRTPRIO"), Some("95"));
        assert!(Unit::load(&host, "sead.service").is_none());
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn unit_settings_last_assignment_wins_and_environment_is_split() {
        let mut u = Unit::default();
        u.add("[Unit]\nLimitRTPRIO=1\n[Service]\nLimitRTPRIO=95\n# LimitRTPRIO=2\nEnvironment=A=1 SEA_IPC_ROOT=/run/sea\n");
        u.add("[Service]\nLimitRTPRIO=50\n");
        assert_eq!(u.get("LimitRTPRIO"), Some("50"));
        assert_eq!(u.environment("SEA_IPC_ROOT").as_deref(), Some("/run/sea"));
        assert_eq!(u.environment("SEA"), None);
    }
}
