//! What `ip -details -json link show dev IF` (iproute2) says about a CAN interface: its kind
//! (a real controller `can`, or virtual `vcan`/`vxcan`), controller state, bit rates,
//! restart-ms and control modes.
//!
//! The bit timing and restart-ms of a CAN controller are only in rtnetlink
//! (`IFLA_CAN_BITTIMING`, `IFLA_CAN_DATA_BITTIMING`, `IFLA_CAN_RESTART_MS`), not in sysfs;
//! `sea doctor` asks iproute2, which every CAN host has, instead of speaking netlink itself.
//! The keys are those iproute2's `ip/iplink_can.c` prints: `linkinfo.info_kind`,
//! `linkinfo.info_data.{state, restart_ms, ctrlmode, bittiming.bitrate,
//! data_bittiming.bitrate}`, and for a controller with fixed bit rates
//! `info_data.{bittiming_bitrate, data_bittiming_bitrate}`.

use serde_json::Value;

/// A CAN interface as iproute2 reports it (absent keys are `None`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LinkDetails {
    /// `linkinfo.info_kind`: `can` for a controller, `vcan`/`vxcan` for a virtual one.
    pub kind: Option<String>,
    /// The controller's state (`ERROR-ACTIVE`, `ERROR-WARNING`, `ERROR-PASSIVE`, `BUS-OFF`,
    /// `STOPPED`, `SLEEPING`).
    pub state: Option<String>,
    /// The nominal bit rate, bit/s.
    pub bitrate: Option<u32>,
    /// The CAN FD data-phase bit rate, bit/s.
    pub data_bitrate: Option<u32>,
    /// The automatic restart after bus-off, ms (0: never).
    pub restart_ms: Option<u32>,
    /// The control modes switched on (`FD`, `LISTEN-ONLY`, …).
    pub ctrlmode: Vec<String>,
}

impl LinkDetails {
    /// Whether it is a virtual interface (no controller, no bit timing).
    pub fn is_virtual(&self) -> bool {
        matches!(self.kind.as_deref(), Some("vcan" | "vxcan"))
    }

    /// Whether CAN FD mode is on.
    pub fn fd(&self) -> bool {
        self.ctrlmode.iter().any(|m| m == "FD")
    }
}

/// Parses `ip -details -json link show dev IFNAME` output: the entry for `ifname` (iproute2
/// prints an array with one object per interface).
pub fn parse(json: &str, ifname: &str) -> Result<LinkDetails, String> {
    let doc: Value = serde_json::from_str(json)
        .map_err(|e| format!("iproute2's JSON for {ifname} is not JSON: {e}"))?;
    let entries = doc
        .as_array()
        .ok_or_else(|| format!("iproute2's JSON for {ifname} is not an array of interfaces"))?;
    let entry = entries
        .iter()
        .find(|e| e.get("ifname").and_then(Value::as_str) == Some(ifname))
        .ok_or_else(|| format!("iproute2's JSON has no interface named {ifname}"))?;
    let info = entry.get("linkinfo");
    let data = info.and_then(|i| i.get("info_data"));
    let number = |v: Option<&Value>| {
        v.and_then(Value::as_u64)
            .and_then(|n| u32::try_from(n).ok())
    };
    let field = |key: &str| data.and_then(|d| d.get(key));
    let rate = |timing: &str, fixed: &str| {
        number(field(timing).and_then(|t| t.get("bitrate"))).or_else(|| number(field(fixed)))
    };
    let ctrlmode = match field("ctrlmode") {
        Some(Value::Array(modes)) => modes
            .iter()
            .filter_map(Value::as_str)
            .map(str::to_owned)
            .collect(),
        _ => Vec::new(),
    };
    Ok(LinkDetails {
        kind: info
            .and_then(|i| i.get("info_kind"))
            .and_then(Value::as_str)
            .map(str::to_owned),
        state: field("state").and_then(Value::as_str).map(str::to_owned),
        bitrate: rate("bittiming", "bittiming_bitrate"),
        data_bitrate: rate("data_bittiming", "data_bittiming_bitrate"),
        restart_ms: number(field("restart_ms")),
        ctrlmode,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A real capture: `ip --details --json --pretty link show can0` of an ETAS ES582.1 CAN
    /// FD adapter at 1 Mbit/s and 8 Mbit/s, down, quoted in Vincent Mailhol's iproute2 patch
    /// "iplink_can: add the transmitter delay compensation" (linux-can / netdev, 2021).
    const ES582_FD: &str = r#"[ {
        "ifindex": 1,
        "ifname": "can0",
        "flags": [ "NOARP","ECHO" ],
        "mtu": 72,
        "qdisc": "noop",
        "operstate": "DOWN",
        "linkmode": "DEFAULT",
        "group": "default",
        "txqlen": 10,
        "link_type": "can",
        "promiscuity": 0,
        "min_mtu": 0,
        "max_mtu": 0,
        "linkinfo": {
            "info_kind": "can",
            "info_data": {
                "ctrlmode": [ "FD","TDC_AUTO" ],
                "state": "STOPPED",
                "berr_counter": {
                    "tx": 0,
                    "rx": 0
                },
                "restart_ms": 0,
                "bittiming": {
                    "bitrate": 1000000,
                    "sample_point": "0.750",
                    "tq": 12,
                    "prop_seg": 29,
                    "phase_seg1": 30,
                    "phase_seg2": 20,
                    "sjw": 1,
                    "brp": 1
                },
                "bittiming_const": {
                    "name": "ES582.1/ES584.1",
                    "tseg1": { "min": 2, "max": 256 },
                    "tseg2": { "min": 2, "max": 128 },
                    "sjw": { "min": 1, "max": 128 },
                    "brp": { "min": 1, "max": 512 },
                    "brp_inc": 1
                },
                "data_bittiming": {
                    "bitrate": 8000000,
                    "sample_point": "0.700",
                    "tq": 12,
                    "prop_seg": 3,
                    "phase_seg1": 3,
                    "phase_seg2": 3,
                    "sjw": 1,
                    "brp": 1,
                    "tdc": { "tdco": 7, "tdcf": 8 }
                },
                "data_bittiming_const": {
                    "name": "ES582.1/ES584.1",
                    "tseg1": { "min": 2, "max": 32 },
                    "tseg2": { "min": 1, "max": 16 },
                    "sjw": { "min": 1, "max": 8 },
                    "brp": { "min": 1, "max": 32 },
                    "brp_inc": 1,
                    "tdc": { "tdco": { "min": 0, "max": 127 }, "tdcf": { "min": 0, "max": 127 } }
                },
                "clock": 80000000
            }
        },
        "num_tx_queues": 1,
        "num_rx_queues": 1,
        "gso_max_size": 65536,
        "gso_max_segs": 65535
    } ]"#;

    /// A real capture: `ip -details -json link show dev vcan0` in this project's QEMU guest
    /// (Debian 12's iproute2 6.1, `tests/scripts/vcan-up`'s vcan0).
    pub(crate) const GUEST_VCAN0: &str = include_str!("testdata/ip-link-vcan0.json");

    #[test]
    fn a_real_fd_controller_gives_both_rates_restart_ms_and_fd_mode() {
        let d = parse(ES582_FD, "can0").unwrap();
        assert_eq!(d.kind.as_deref(), Some("can"));
        assert_eq!(d.state.as_deref(), Some("STOPPED"));
        assert_eq!(
            (d.bitrate, d.data_bitrate),
            (Some(1_000_000), Some(8_000_000))
        );
        assert_eq!(d.restart_ms, Some(0));
        assert!(d.fd() && !d.is_virtual());
    }

    #[test]
    fn vcan_has_no_bit_timing() {
        let d = parse(GUEST_VCAN0, "vcan0").unwrap();
        assert_eq!(d.kind.as_deref(), Some("vcan"));
        assert!(d.is_virtual());
        assert_eq!(
            (d.bitrate, d.data_bitrate, d.restart_ms),
            (None, None, None)
        );
    }

    #[test]
    fn a_fixed_rate_controller_reports_its_rate_outside_bittiming() {
        // iproute2 prints `bittiming_bitrate` (and `bitrate_const`) instead of a `bittiming`
        // object when the driver has fixed bit rates (ip/iplink_can.c).
        let json = r#"[{"ifname":"can1","linkinfo":{"info_kind":"can","info_data":{
            "restart_ms":100,"bittiming_bitrate":500000,"bitrate_const":[125000,250000,500000]}}}]"#;
        let d = parse(json, "can1").unwrap();
        assert_eq!((d.bitrate, d.restart_ms), (Some(500_000), Some(100)));
    }

    #[test]
    fn bad_json_and_another_interface_are_errors_naming_the_interface() {
        let e = parse("not json", "can0").unwrap_err();
        assert!(e.contains("can0") && e.contains("not JSON"), "{e}");
        let e = parse(ES582_FD, "can7").unwrap_err();
        assert!(e.contains("no interface named can7"), "{e}");
        let e = parse("{}", "can0").unwrap_err();
        assert!(e.contains("not an array"), "{e}");
    }
}
