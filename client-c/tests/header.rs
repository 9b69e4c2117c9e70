//! `include/sea_client.h` is what cbindgen makes of this crate now: a change to the API
//! without regenerating the header fails here. `SEA_BLESS=1` rewrites the header instead.

use std::path::Path;

#[test]
fn the_committed_header_is_the_generated_one() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header")
        .write(&mut generated);
    let generated = String::from_utf8(generated).expect("the header is UTF-8");
    let path = dir.join("include/sea_client.h");
    if std::env::var_os("SEA_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("write the header");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is not what cbindgen generates from the crate: run \
         `SEA_BLESS=1 cargo test -p sea-client-c --test header` and commit the header",
        path.display()
    );
    assert!(
        generated.contains(&format!(
            "#define SEA_MAX_ACTUATORS {}\n",
            sea_protocol::shm::MAX_ACTUATORS
        )),
        "cbindgen.toml's SEA_MAX_ACTUATORS is not sea_protocol's MAX_ACTUATORS"
    );
    // The header declares what C needs: the opaque handle, the statuses, the frame.
    for needed in [
        "typedef struct SeaClient SeaClient;",
        "SEA_DAEMON_ABSENT = 3",
        "typedef struct SeaTelemetryFrame {",
        "SeaActuatorTelemetry actuators[SEA_MAX_ACTUATORS];",
        "SeaStatus sea_connect(const char *instance",
    ] {
        assert!(generated.contains(needed), "the header lacks {needed:?}");
    }
}
