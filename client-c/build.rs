//! Gives the shared library its soname (libseaclient.so.0, the C API's major version), so a
//! program linked against it keeps working across compatible releases and a package can ship
//! libseaclient.so.0 with the usual symlinks (client-c/install does).

fn main() {
    println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libseaclient.so.0");
}
