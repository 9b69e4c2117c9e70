//! The bus budget of DESIGN.md §3: how long the frames of one cycle occupy a CAN bus.
//!
//! Per cycle a bus carries one SYNC, one TPDO per node (all of which must arrive inside the
//! sync window) and one RPDO per node (all of which must be on the wire before the next
//! SYNC). Frame times are computed from the frame's length, nominal and worst case (every
//! possible stuff bit), with 11-bit identifiers:
//!
//! - classic CAN: `47 + 8n` bits plus up to `⌊(33 + 8n)/4⌋` stuff bits (34 + 8n stuffable
//!   bits from SOF to the CRC): 111 / 135 bits for an 8-byte frame, 55 / 63 for a SYNC;
//! - CAN FD (FBFF, bit-rate switch): 17 arbitration bits (SOF … BRS) and 13 trailing bits
//!   (CRC delimiter, ACK, EOF, IFS) at the nominal rate; ESI, DLC, data, stuff count, CRC
//!   (17 bits up to 16 bytes, 21 above) and its fixed stuff bits at the data rate; the dynamic
//!   stuff bits (up to `⌊(21 + 8n)/4⌋`, of which at most 4 fall in the arbitration phase)
//!   counted in the worst case. A 64-byte frame at 1/5 Mbit/s: 139.8 µs nominal, 169.6 µs
//!   worst (DESIGN.md §3).

/// Nominal and worst-case duration of something on the bus, s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BusTime {
    /// Without stuff bits beyond the fixed ones.
    pub nominal: f64,
    /// With every possible stuff bit.
    pub worst: f64,
}

impl BusTime {
    const ZERO: Self = Self {
        nominal: 0.0,
        worst: 0.0,
    };

    fn plus(self, other: Self) -> Self {
        Self {
            nominal: self.nominal + other.nominal,
            worst: self.worst + other.worst,
        }
    }
}

/// A bus's bit timing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BusTiming {
    /// Nominal (arbitration) bit rate, bit/s.
    pub bitrate: u32,
    /// CAN FD data bit rate, bit/s, when the bus is CAN FD (`None`: classic).
    pub data_bitrate: Option<u32>,
}

/// Bits of a classic frame with `len` data bytes: (nominal, worst case stuffed).
pub const fn classic_frame_bits(len: usize) -> (u32, u32) {
    let n = len as u32;
    let nominal = 47 + 8 * n;
    (nominal, nominal + (33 + 8 * n) / 4)
}

/// Duration of a classic frame of `len` bytes at `bitrate`.
pub fn classic_frame_time(len: usize, bitrate: u32) -> BusTime {
    let (nominal, worst) = classic_frame_bits(len);
    let bit = 1.0 / f64::from(bitrate);
    BusTime {
        nominal: f64::from(nominal) * bit,
        worst: f64::from(worst) * bit,
    }
}

/// Duration of a CAN FD frame of `len` bytes (a valid FD length) with bit-rate switch.
pub fn fd_frame_time(len: usize, bitrate: u32, data_bitrate: u32) -> BusTime {
    let n = len as u32;
    let arbitration = 17 + 13;
    let (crc, fixed_stuff) = if n <= 16 { (17, 6) } else { (21, 7) };
    let data = 5 + 8 * n + 4 + crc + fixed_stuff;
    let dynamic = (21 + 8 * n) / 4;
    let dynamic_nominal = dynamic.min(4);
    let dynamic_data = dynamic - dynamic_nominal;
    let nb = 1.0 / f64::from(bitrate);
    let db = 1.0 / f64::from(data_bitrate);
    BusTime {
        nominal: f64::from(arbitration) * nb + f64::from(data) * db,
        worst: f64::from(arbitration + dynamic_nominal) * nb + f64::from(data + dynamic_data) * db,
    }
}

impl BusTiming {
    /// Duration of a PDO of `len` bytes on this bus (FD frame on an FD bus).
    pub fn pdo_time(&self, len: usize) -> BusTime {
        match self.data_bitrate {
            Some(data) => fd_frame_time(len, self.bitrate, data),
            None => classic_frame_time(len, self.bitrate),
        }
    }

    /// Duration of the SYNC (a classic frame without data, on every bus).
    pub fn sync_time(&self) -> BusTime {
        classic_frame_time(0, self.bitrate)
    }
}

/// One cycle's load on one bus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleLoad {
    /// SYNC plus every TPDO: what must fit in the sync window.
    pub window: BusTime,
    /// Every frame of the cycle: what must fit in the period.
    pub cycle: BusTime,
    /// Frames per cycle.
    pub frames: usize,
}

/// The PDO payload lengths of one drive's cycle: its TPDOs (one, or up to four when one frame
/// cannot carry every signal) and its RPDO.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct DrivePdos {
    /// Each TPDO's payload length, bytes.
    pub tpdos: Vec<usize>,
    /// The RPDO's payload length, bytes.
    pub rpdo: usize,
}

impl DrivePdos {
    /// One TPDO of `tpdo` bytes and an RPDO of `rpdo` bytes.
    pub fn single(tpdo: usize, rpdo: usize) -> Self {
        Self {
            tpdos: vec![tpdo],
            rpdo,
        }
    }
}

/// The load of a cycle with the given drives' PDOs, in the cycles that also carry sead's
/// heartbeat (one classic frame of one byte, sent after the RPDOs).
pub fn cycle_load(timing: &BusTiming, drives: &[DrivePdos]) -> CycleLoad {
    let sync = timing.sync_time();
    let mut tpdos = BusTime::ZERO;
    let mut rpdos = BusTime::ZERO;
    let mut frames = 2;
    for d in drives {
        for &t in &d.tpdos {
            tpdos = tpdos.plus(timing.pdo_time(t));
        }
        rpdos = rpdos.plus(timing.pdo_time(d.rpdo));
        frames += d.tpdos.len() + 1;
    }
    let window = sync.plus(tpdos);
    let heartbeat = classic_frame_time(1, timing.bitrate);
    CycleLoad {
        window,
        cycle: window.plus(rpdos).plus(heartbeat),
        frames,
    }
}

/// Whether a load fits a period and a sync window (worst case).
pub fn fits(load: &CycleLoad, period: f64, window: f64) -> bool {
    load.window.worst <= window && load.cycle.worst <= period
}

/// Worst-case frames of 8 bytes per second a classic bus carries (DESIGN.md §3's figure).
pub fn classic_frames_per_second(bitrate: u32) -> f64 {
    1.0 / classic_frame_time(8, bitrate).worst
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform(n: usize, (tpdo, rpdo): (usize, usize)) -> Vec<DrivePdos> {
        std::iter::repeat_n(DrivePdos::single(tpdo, rpdo), n).collect()
    }

    fn us(s: f64) -> f64 {
        s * 1e6
    }

    #[test]
    fn classic_frames_match_design_figures() {
        assert_eq!(classic_frame_bits(8), (111, 135));
        assert_eq!(classic_frame_bits(0), (47, 55));
        // DESIGN.md §3: "at 1 Mbit/s a bus carries at most ~7,400 frames/s worst case".
        let fps = classic_frames_per_second(1_000_000);
        assert!((fps - 7407.4).abs() < 0.1, "{fps}");
    }

    #[test]
    fn fd_64_byte_frame_matches_design_figures() {
        let d = fd_frame_time(64, 1_000_000, 5_000_000);
        // DESIGN.md §3: ~139 µs nominal, 169 µs worst; the bit counts above give 139.8 and
        // 169.6 µs (0.1 µs = half a data bit of slack for rounding in the design note).
        assert!((us(d.nominal) - 139.8).abs() < 0.05, "{}", us(d.nominal));
        assert!((us(d.worst) - 169.6).abs() < 0.05, "{}", us(d.worst));
    }

    #[test]
    fn three_classic_actuators_fit_at_1_khz_four_do_not() {
        // DESIGN.md §3: "3 actuators at 1 kHz" on classic CAN at 1 Mbit/s, with 8-byte
        // TPDOs and the default half-period sync window.
        let timing = BusTiming {
            bitrate: 1_000_000,
            data_bitrate: None,
        };
        let three = cycle_load(&timing, &uniform(3, (8, 4)));
        let four = cycle_load(&timing, &uniform(4, (8, 4)));
        assert!(fits(&three, 1e-3, 0.5e-3));
        assert!(!fits(&four, 1e-3, 0.5e-3));
        assert_eq!(four.frames, 10, "SYNC, 4 TPDOs, 4 RPDOs, sead's heartbeat");
        // SYNC 55 + 4 × 135 = 595 bits = 595 µs.
        assert!((us(four.window.worst) - 595.0).abs() < 1e-6);
        // The heartbeat (1 byte) is in the period, after the RPDOs: with 3 actuators the
        // cycle is SYNC + 3 × (TPDO + RPDO) + heartbeat, still under 1 ms worst case.
        let without = us(three.window.worst) + 3.0 * us(classic_frame_time(4, 1_000_000).worst);
        let heartbeat = us(classic_frame_time(1, 1_000_000).worst);
        assert!((us(three.cycle.worst) - without - heartbeat).abs() < 1e-6);
        assert!(three.cycle.worst < 1e-3, "{} µs", us(three.cycle.worst));
    }
}
