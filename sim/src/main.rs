//! `sea-sim`: the emulated drives of one bus of a robot file on a SocketCAN interface, as a
//! process of its own, the way hardware would be.

fn main() {
    eprintln!("sea-sim: not yet");
}
