//! How long one `Simulator::step` takes for each plant kind, printed as numbers (the
//! emulator runs one step per SYNC period per node, so this bounds the node count a core can
//! emulate in real time). Run with `cargo bench -p sea-model --bench step`.

use sea_model::params::{
    Actuator, EmParams, EndStop, FlowSaturation, HydraulicParams, Load, Spring, ValveSecondOrder,
    VelocitySourceParams,
};
use sea_model::plant::LoadInput;
use sea_model::sim::Simulator;
use std::hint::black_box;
use std::time::Instant;

fn em(static_friction: f64) -> Actuator {
    Actuator::Em(EmParams {
        spring: Spring::Linear { stiffness: 286e3 },
        motor_mass: 128.0,
        damping: 2500.0,
        force_limit: 1350.0,
        velocity_limit: 0.25,
        coulomb_friction: 0.6 * static_friction,
        static_friction,
    })
}

fn hydraulic() -> Actuator {
    Actuator::Hydraulic(HydraulicParams {
        spring: Spring::Linear { stiffness: 280e3 },
        piston_area: 1.29e-4,
        piston_area_retract: Some(0.97e-4),
        valve_flow_gain: 1.97e-2,
        valve_time_constant: 1.42e-3,
        valve_second_order: Some(ValveSecondOrder {
            natural_frequency: 5027.0,
            damping_ratio: 0.3,
        }),
        supply_pressure: 2.07e7,
        max_flow: 1.97e-4,
        flow_saturation: FlowSaturation::Sqrt,
        current_limit: 0.01,
        static_friction: 20.0,
        coulomb_friction: 20.0,
        stroke: None,
    })
}

fn velocity_source() -> Actuator {
    Actuator::VelocitySource(
        VelocitySourceParams::new(Spring::Linear { stiffness: 286e3 }, 1.0, 1000.0, 1.0)
            .expect("valid parameters"),
    )
}

/// Runs `steps` steps with a sine command and returns nanoseconds per step.
fn time_steps(sim: &mut Simulator, amplitude: f64, steps: u32) -> f64 {
    let input = LoadInput::default();
    let start = Instant::now();
    for k in 0..steps {
        let command = amplitude * (f64::from(k) * 0.0063).sin();
        black_box(sim.step(black_box(command), &input).ok());
    }
    start.elapsed().as_secs_f64() * 1e9 / f64::from(steps)
}

fn main() {
    let period = 1e-3;
    let drop_load = Load::MassGravity {
        mass: 18.0,
        gravity: 9.81,
        end_stop: Some(EndStop {
            position: -0.002,
            restitution: 0.4,
        }),
    };
    let cases: Vec<(&str, Simulator, f64)> = vec![
        (
            "em, fixed load, rk4 x1",
            Simulator::new(em(0.0), Load::Fixed, period, 1).expect("valid"),
            500.0,
        ),
        (
            "em, fixed load, rk4 x4",
            Simulator::new(em(0.0), Load::Fixed, period, 4).expect("valid"),
            500.0,
        ),
        (
            "em + stiction, mass/gravity/end stop, rk4 x4",
            Simulator::new(em(40.0), drop_load, period, 4).expect("valid"),
            500.0,
        ),
        (
            "em, fixed load, exact linear",
            Simulator::linear(em(0.0), Load::Fixed, period).expect("valid"),
            500.0,
        ),
        (
            "hydraulic 3rd-order valve + stiction, free mass, rk4 x8",
            Simulator::new(hydraulic(), Load::FreeMass { mass: 18.0 }, period, 8).expect("valid"),
            0.005,
        ),
        (
            "velocity source, fixed load, rk4 x1",
            Simulator::new(velocity_source(), Load::Fixed, period, 1).expect("valid"),
            0.5,
        ),
    ];
    println!("sea-model Simulator::step, period 1 ms");
    for (name, mut sim, amplitude) in cases {
        time_steps(&mut sim, amplitude, 20_000); // warm-up
        let ns = time_steps(&mut sim, amplitude, 200_000);
        println!("  {name:<58} {ns:>9.1} ns/step");
    }
}
