//! A 1 kHz impedance controller over several actuators: each one behaves like a spring of
//! stiffness `K` and damper `B` around its start position, computed in the daemon's RT loop
//! from the setpoint fields (no transport delay); this loop only runs in step with the cycle
//! event and refreshes the setpoints.
//!
//! `cargo run -p sea-client --example impedance -- <instance> <actuator count> [seconds]`
//! (with `sead --sim` running; SEA_IPC_ROOT must match the daemon's).

use std::time::{Duration, Instant};

use sea_client::{Client, ConnectOptions};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;

/// Stiffness, N/m.
const K: f64 = 2000.0;
/// Damping, N·s/m.
const B: f64 = 20.0;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let instance = args.first().map_or("robot1", String::as_str);
    let count: usize = args.get(1).map_or(Ok(2), |s| s.parse())?;
    let seconds: f64 = args.get(2).map_or(Ok(10.0), |s| s.parse())?;
    let mut client = Client::connect(instance, &ConnectOptions::from_env())?;
    let mask = ActuatorMask::first(count);
    client.claim(mask)?;
    client.enable(mask)?;

    // Hold every actuator around where it is now.
    let mut rest = vec![0.0; count];
    while !client.wait_cycle(Duration::from_millis(100))? {}
    if let Some(t) = client.telemetry()? {
        for (i, r) in rest.iter_mut().enumerate() {
            *r = t.actuators[i].load_position;
        }
    }
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut cycles = 0u64;
    while Instant::now() < end {
        if !client.wait_cycle(Duration::from_millis(100))? {
            continue;
        }
        client.publish(|frame| {
            for (i, &x0) in rest.iter().enumerate() {
                frame.set(i, ActuatorSetpoint::impedance(0.0, K, B, x0, 0.0));
            }
        })?;
        cycles += 1;
    }
    if let Some(t) = client.telemetry()? {
        for (i, a) in t.active().iter().enumerate().take(count) {
            println!(
                "actuator {i}: x = {:+.5} m, F = {:+.2} N (desired {:+.2} N)",
                a.load_position, a.measured_force, a.desired_force
            );
        }
    }
    println!("{cycles} cycles");
    client.disable(mask)?;
    client.release(mask)?;
    Ok(())
}
