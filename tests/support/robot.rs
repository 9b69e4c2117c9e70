//! Robot files for the scenarios, as TOML text: the header ([instance], [rt], the buses) and
//! the thesis's two prototypes as `[[actuator]]` blocks with the parts a scenario changes
//! (control, load, friction) given by the caller. The physical values are those of
//! `examples/em-prototype.toml` (table 5.1) and `examples/hydro-elastic-prototype.toml`
//! (tables 4.1–4.2, fig. 4-5); the derivations are in those files.

use std::fmt::Write;

/// One `[[bus]]`.
#[derive(Clone, Debug)]
pub struct BusDef {
    /// The bus's name in the file.
    pub name: String,
    /// Its SocketCAN interface.
    pub interface: String,
    /// CAN FD (1 Mbit/s nominal, 5 Mbit/s data) rather than classic 1 Mbit/s.
    pub fd: bool,
}

impl BusDef {
    /// A bus named `name` on `interface`.
    pub fn new(name: &str, interface: &str, fd: bool) -> Self {
        Self {
            name: name.to_owned(),
            interface: interface.to_owned(),
            fd,
        }
    }
}

/// The file's header: instance `name`, lockstep pacing at `rate_hz` with a 0.5 ms sync
/// window, and the buses.
pub fn header(instance: &str, rate_hz: f64, buses: &[BusDef]) -> String {
    let mut s = format!(
        "[instance]\nname = \"{instance}\"\n\n[rt]\nrate_hz = {rate_hz:?}\npriority = 80\n\
         pacing = \"lockstep\"\nsync_window_s = 0.0005\n"
    );
    for b in buses {
        write!(
            s,
            "\n[[bus]]\nname = \"{}\"\ninterface = \"{}\"\nfd = {}\nbitrate = 1000000\n",
            b.name, b.interface, b.fd
        )
        .expect("write to a String");
        if b.fd {
            s.push_str("data_bitrate = 5000000\n");
        }
    }
    s
}

/// Supervisor timeouts for a client in the loop: the setpoint goes stale after 0.5 s of
/// core time (lockstep: 500 cycles) rather than 50 ms, because the client on the TCG guest
/// can be descheduled for tens of cycles while the daemon runs on; the sensor timeout is
/// the default 3 cycles. The drives' own watchdogs of sead (consumer heartbeat, RPDO
/// timeout) run on sea-sim's monotonic clock while lockstep sead in the guest runs slower
/// than real time and sends its heartbeat by core time: they get 60 s here, so these
/// scenarios measure physics, not the guest's speed (the watchdogs have their own tests).
pub const TIMEOUTS: &str = "timeouts = { sensor_missing_cycles = 3, setpoint_stale_s = 0.5, \
                            master_heartbeat_s = 60.0, rpdo_s = 60.0 }\n";

/// The EM prototype (table 5.1) as `[[actuator]]` `name` on `bus`, node `node`, with the
/// `control`, `load` and `em_extra` (extra keys of `[actuator.em]`, e.g. static friction)
/// inline tables' contents, and the deflection sensor's resolution in m.
pub fn em(name: &str, bus: &str, node: u8, control: &str, load: &str, em_extra: &str) -> String {
    let extra = if em_extra.is_empty() {
        String::new()
    } else {
        format!(", {em_extra}")
    };
    format!(
        "\n[[actuator]]\nname = \"{name}\"\nbus = \"{bus}\"\nnode_id = {node}\nkind = \"em\"\n\
         spring = {{ stiffness = 286000.0 }}\n\
         em = {{ motor_mass = 128.0, damping = 2500.0, force_limit = 1350.0, velocity_limit = 0.25{extra} }}\n\
         limits = {{ force = 1350.0, deflection = 0.005, command = 1350.0 }}\n\
         control = {{ {control} }}\nload = {{ {load} }}\nsim = {{ sensor_resolution = 0.5e-6 }}\n{TIMEOUTS}"
    )
}

/// The EM prototype's PD of `examples/sim-robot.toml`: K_p = 16 (κ = 4, eq. 5.22), K_d =
/// 0.16 s (ζ_c = 1, eq. 5.23), feedforward, derivative filtered at 200 Hz.
pub const EM_PD: &str =
    "law = \"pd\", kp = 16.0, kd = 0.16, feedforward = true, derivative_filter_hz = 200.0";

/// The hydro-elastic prototype (tables 4.1–4.2) as `[[actuator]]`; `retract_area` is A2
/// (the prototype's 0.97e-4 m², or A for a symmetric piston), `hydraulic_extra` extra keys
/// of `[actuator.hydraulic]`.
pub fn hydro(
    name: &str,
    bus: &str,
    node: u8,
    control: &str,
    load: &str,
    retract_area: f64,
    hydraulic_extra: &str,
) -> String {
    let extra = if hydraulic_extra.is_empty() {
        String::new()
    } else {
        format!(", {hydraulic_extra}")
    };
    format!(
        "\n[[actuator]]\nname = \"{name}\"\nbus = \"{bus}\"\nnode_id = {node}\nkind = \"hydraulic\"\n\
         spring = {{ stiffness = 280200.0 }}\n\
         hydraulic = {{ piston_area = 1.2903e-4, piston_area_retract = {retract_area:e}, valve_flow_gain = 1.9664e-2, valve_time_constant = 1.420e-3, supply_pressure = 2.0684e7, max_flow = 1.9664e-4, current_limit = 0.010{extra} }}\n\
         limits = {{ force = 2500.0, deflection = 0.0094, command = 0.010 }}\n\
         control = {{ {control} }}\nload = {{ {load} }}\nsim = {{ sensor_resolution = 0.5e-6 }}\n{TIMEOUTS}"
    )
}

/// The hydro-elastic prototype's PI: K = 7.494e-6 A/N (κ = 2, fig. 4-5), K_i = 50 1/s
/// (fig. 4-12).
pub const HYDRO_PI: &str = "law = \"pi\", kp = 7.494e-6, ki = 50.0";

/// The buses of [`em_and_hydro`], in order: the EM prototype's classic bus, the hydro-elastic
/// prototype's CAN FD bus.
pub const EM_AND_HYDRO_BUSES: [&str; 2] = ["em-bus", "hydro-bus"];

/// The robot file of the scenarios that run both prototypes side by side at 1 kHz, load
/// fixed: `em` (node 1, [`EM_PD`]) on a classic bus on `classic`, `hydro` (node 1,
/// [`HYDRO_PI`], symmetric piston) on a CAN FD bus on `fd`.
pub fn em_and_hydro(instance: &str, classic: &str, fd: &str) -> String {
    let [em_bus, hydro_bus] = EM_AND_HYDRO_BUSES;
    let mut text = header(
        instance,
        1000.0,
        &[
            BusDef::new(em_bus, classic, false),
            BusDef::new(hydro_bus, fd, true),
        ],
    );
    text += &em("em", em_bus, 1, EM_PD, "kind = \"fixed\"", "");
    text += &hydro(
        "hydro",
        hydro_bus,
        1,
        HYDRO_PI,
        "kind = \"fixed\"",
        1.2903e-4,
        "",
    );
    text
}
