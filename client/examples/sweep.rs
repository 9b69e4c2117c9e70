//! A stepped-sine force sweep on one actuator: for each frequency, a sine of amplitude `A`
//! newtons for a few periods, in step with the cycle event; prints the measured force's
//! amplitude ratio and phase at each frequency (a single-bin DFT over whole periods).
//!
//! `cargo run -p sea-client --example sweep -- <instance> <actuator> [amplitude N]`

use std::f64::consts::TAU;
use std::time::Duration;

use sea_client::{Client, ConnectOptions};
use sea_protocol::shm::ActuatorMask;
use sea_protocol::shm::setpoint::ActuatorSetpoint;

const FREQUENCIES_HZ: [f64; 8] = [1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 50.0, 80.0];
const PERIODS: f64 = 5.0;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let instance = args.first().map_or("robot1", String::as_str);
    let actuator: usize = args.get(1).map_or(Ok(0), |s| s.parse())?;
    let amplitude: f64 = args.get(2).map_or(Ok(10.0), |s| s.parse())?;
    let mut client = Client::connect(instance, &ConnectOptions::from_env())?;
    let mask = ActuatorMask::single(actuator).ok_or("actuator index above 63")?;
    client.claim(mask)?;
    client.enable(mask)?;
    let dt = client.info().period_ns as f64 * 1e-9;
    println!("f [Hz]  |F/Fd|   phase [deg]");
    for f in FREQUENCIES_HZ {
        let n = (PERIODS / (f * dt)).round() as u64;
        let (mut re, mut im) = (0.0, 0.0);
        let mut k = 0u64;
        while k < n {
            if !client.wait_cycle(Duration::from_millis(100))? {
                continue;
            }
            let t = k as f64 * dt;
            if let Some(tel) = client.telemetry()? {
                let measured = tel.actuators[actuator].measured_force;
                re += measured * (TAU * f * t).cos();
                im -= measured * (TAU * f * t).sin();
            }
            client.publish(|frame| {
                frame.set(
                    actuator,
                    ActuatorSetpoint::force(amplitude * (TAU * f * t).sin()),
                );
            })?;
            k += 1;
        }
        // The commanded sine's own DFT bin is A·n/2 at −90°.
        let gain = 2.0 * (re * re + im * im).sqrt() / (n as f64 * amplitude);
        let phase = im.atan2(re).to_degrees() + 90.0;
        println!("{f:6.1}  {gain:7.3}  {phase:8.1}");
    }
    client.publish(|frame| {
        frame.set(actuator, ActuatorSetpoint::force(0.0));
    })?;
    client.disable(mask)?;
    client.release(mask)?;
    Ok(())
}
