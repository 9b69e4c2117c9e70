//! The per-cycle message `sea_msgs/msg/Telemetry`: its ros2msg definition and a hand-written
//! CDR (little-endian, XCDR1 as ROS 2 uses) encoder and decoder.
//!
//! The encoder writes into a caller-owned buffer that is cleared and refilled each cycle, so
//! once it has grown to [`MAX_MESSAGE_LEN`] it never allocates again.

use sea_protocol::shm::MAX_ACTUATORS;
use sea_protocol::shm::telemetry::{ActuatorTelemetry, LoopTiming, TelemetryFrame};

/// The schema name of the per-cycle channel (ROS 2 convention `package/msg/Type`).
pub const TELEMETRY_SCHEMA_NAME: &str = "sea_msgs/msg/Telemetry";

/// The ros2msg definition of [`TELEMETRY_SCHEMA_NAME`], with its nested types after the
/// `MSG:` separators as rosbag2 writes them. Field order is the wire order.
pub const TELEMETRY_SCHEMA: &str = "\
# sead: one message per control cycle. SI units (N, m, m/s, A); times in ns, CLOCK_MONOTONIC.
uint32 version
uint32 actuator_count
uint64 sequence
uint64 timestamp_ns
uint64 daemon_epoch
sea_msgs/LoopTiming timing
# The configured actuators only (actuator_count entries), by index.
sea_msgs/ActuatorTelemetry[] actuators
================================================================================
MSG: sea_msgs/LoopTiming
uint64 cycle
uint64 period_ns
uint64 last_period_ns
uint64 wake_latency_ns
uint64 wake_latency_max_ns
uint64 compute_ns
uint64 compute_max_ns
uint64 overruns
uint32 degraded
# RT events the daemon's full event ring could not keep (the /sea/log channel misses them).
uint32 events_lost
================================================================================
MSG: sea_msgs/ActuatorTelemetry
float64 measured_force
float64 desired_force
float64 force_error
float64 command
float64 deflection
float64 motor_position
float64 motor_velocity
float64 load_position
float64 load_velocity
uint64 setpoint_age_ns
uint64 setpoint_sequence
uint64 owner_client_id
uint64 rejected_setpoints
uint64 rejected_frames
uint64 missed_frames
uint64 foreign_setpoints
uint64 dropped_commands
uint32 faults
uint32 active_faults
uint32 bring_ups
uint16 last_emcy_code
uint16 statusword
uint8 state
uint8 drive_state
uint8 mode
uint8 bring_up_phase
uint8 bus_health
";

/// The CDR encapsulation header: representation id CDR_LE, options zero.
const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Bytes of one encoded actuator record without trailing padding.
const ACTUATOR_LEN: usize = 17 * 8 + 3 * 4 + 2 + 2 + 5;
/// Bytes from the start of the message (encapsulation header included) to the first actuator
/// record, which is 8-aligned in the payload: the header, version, count, three u64, the
/// eight u64 of the timing, its two u32, the array's length and 4 bytes of padding.
const HEAD_LEN: usize = 4 + 4 + 4 + 3 * 8 + 8 * 8 + 4 + 4 + 4 + 4;

/// The longest encoded message (64 actuators), header included: 10 353 bytes.
pub const MAX_MESSAGE_LEN: usize =
    HEAD_LEN + (MAX_ACTUATORS - 1) * ACTUATOR_LEN.next_multiple_of(8) + ACTUATOR_LEN;

/// The encoded length, header included, of a frame with `actuators` actuators (at most 64).
pub const fn message_len(actuators: usize) -> usize {
    if actuators == 0 {
        // No record, so no padding before one.
        HEAD_LEN - 4
    } else {
        HEAD_LEN + (actuators - 1) * ACTUATOR_LEN.next_multiple_of(8) + ACTUATOR_LEN
    }
}

/// Appends CDR primitives, aligning each to its size from the end of the encapsulation
/// header.
struct CdrWriter<'a> {
    buf: &'a mut Vec<u8>,
}

impl CdrWriter<'_> {
    fn align(&mut self, n: usize) {
        let pad = (self.buf.len() - CDR_LE_HEADER.len()).next_multiple_of(n)
            - (self.buf.len() - CDR_LE_HEADER.len());
        self.buf.extend_from_slice(&[0u8; 8][..pad]);
    }
    fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
}

/// Encodes `frame` (its configured actuators only) as a CDR `sea_msgs/msg/Telemetry` into
/// `buf`, replacing its contents. Allocates only if `buf` has less capacity than
/// [`MAX_MESSAGE_LEN`].
pub fn encode_telemetry(frame: &TelemetryFrame, buf: &mut Vec<u8>) {
    buf.clear();
    buf.extend_from_slice(&CDR_LE_HEADER);
    let mut w = CdrWriter { buf };
    w.u32(frame.version);
    w.u32(frame.actuator_count);
    w.u64(frame.sequence);
    w.u64(frame.timestamp_ns);
    w.u64(frame.daemon_epoch);
    let t = &frame.timing;
    for v in [
        t.cycle,
        t.period_ns,
        t.last_period_ns,
        t.wake_latency_ns,
        t.wake_latency_max_ns,
        t.compute_ns,
        t.compute_max_ns,
        t.overruns,
    ] {
        w.u64(v);
    }
    w.u32(t.degraded);
    w.u32(t.events_lost);
    let active = frame.active();
    // At most 64 entries, so the length fits.
    w.u32(active.len() as u32);
    for a in active {
        for v in [
            a.measured_force,
            a.desired_force,
            a.force_error,
            a.command,
            a.deflection,
            a.motor_position,
            a.motor_velocity,
            a.load_position,
            a.load_velocity,
        ] {
            w.f64(v);
        }
        for v in [
            a.setpoint_age_ns,
            a.setpoint_sequence,
            a.owner_client_id,
            a.rejected_setpoints,
            a.rejected_frames,
            a.missed_frames,
            a.foreign_setpoints,
            a.dropped_commands,
        ] {
            w.u64(v);
        }
        for v in [a.faults, a.active_faults, a.bring_ups] {
            w.u32(v);
        }
        w.u16(a.last_emcy_code);
        w.u16(a.statusword);
        for v in [
            a.state,
            a.drive_state,
            a.mode,
            a.bring_up_phase,
            a.bus_health,
        ] {
            w.u8(v);
        }
    }
}

/// Why a message does not decode as `sea_msgs/msg/Telemetry`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// The encapsulation header is not CDR little-endian.
    NotCdrLittleEndian,
    /// The message ends before the field at this byte offset.
    Truncated {
        /// Offset of the missing field.
        offset: usize,
    },
    /// The actuator array holds more than 64 entries.
    TooManyActuators {
        /// The array length.
        len: u32,
    },
    /// Bytes are left after the last field.
    TrailingBytes {
        /// How many.
        len: usize,
    },
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NotCdrLittleEndian => write!(f, "not a CDR little-endian message"),
            Self::Truncated { offset } => write!(f, "message ends before byte {offset}"),
            Self::TooManyActuators { len } => write!(f, "{len} actuators (at most 64)"),
            Self::TrailingBytes { len } => write!(f, "{len} bytes after the last field"),
        }
    }
}

impl std::error::Error for DecodeError {}

struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl CdrReader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let start = (self.pos - CDR_LE_HEADER.len()).next_multiple_of(N) + CDR_LE_HEADER.len();
        let bytes = self
            .buf
            .get(start..start + N)
            .ok_or(DecodeError::Truncated { offset: start })?;
        self.pos = start + N;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }
    fn u8(&mut self) -> Result<u8, DecodeError> {
        self.take::<1>().map(|b| b[0])
    }
    fn u16(&mut self) -> Result<u16, DecodeError> {
        self.take().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Result<u32, DecodeError> {
        self.take().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> Result<u64, DecodeError> {
        self.take().map(u64::from_le_bytes)
    }
    fn f64(&mut self) -> Result<f64, DecodeError> {
        self.take().map(f64::from_le_bytes)
    }
}

/// Decodes a CDR `sea_msgs/msg/Telemetry` into `frame`. Entries past the encoded actuators
/// become [`ActuatorTelemetry::EMPTY`]; reserved fields are zero.
pub fn decode_telemetry(bytes: &[u8], frame: &mut TelemetryFrame) -> Result<(), DecodeError> {
    if bytes.get(..2) != Some(&CDR_LE_HEADER[..2]) || bytes.len() < CDR_LE_HEADER.len() {
        return Err(DecodeError::NotCdrLittleEndian);
    }
    let mut r = CdrReader {
        buf: bytes,
        pos: CDR_LE_HEADER.len(),
    };
    frame.version = r.u32()?;
    frame.actuator_count = r.u32()?;
    frame.sequence = r.u64()?;
    frame.timestamp_ns = r.u64()?;
    frame.daemon_epoch = r.u64()?;
    frame.timing = LoopTiming {
        cycle: r.u64()?,
        period_ns: r.u64()?,
        last_period_ns: r.u64()?,
        wake_latency_ns: r.u64()?,
        wake_latency_max_ns: r.u64()?,
        compute_ns: r.u64()?,
        compute_max_ns: r.u64()?,
        overruns: r.u64()?,
        degraded: r.u32()?,
        events_lost: r.u32()?,
    };
    let len = r.u32()?;
    if len as usize > MAX_ACTUATORS {
        return Err(DecodeError::TooManyActuators { len });
    }
    for (i, slot) in frame.actuators.iter_mut().enumerate() {
        if i >= len as usize {
            *slot = ActuatorTelemetry::EMPTY;
            continue;
        }
        *slot = ActuatorTelemetry {
            measured_force: r.f64()?,
            desired_force: r.f64()?,
            force_error: r.f64()?,
            command: r.f64()?,
            deflection: r.f64()?,
            motor_position: r.f64()?,
            motor_velocity: r.f64()?,
            load_position: r.f64()?,
            load_velocity: r.f64()?,
            setpoint_age_ns: r.u64()?,
            setpoint_sequence: r.u64()?,
            owner_client_id: r.u64()?,
            rejected_setpoints: r.u64()?,
            rejected_frames: r.u64()?,
            missed_frames: r.u64()?,
            foreign_setpoints: r.u64()?,
            dropped_commands: r.u64()?,
            faults: r.u32()?,
            active_faults: r.u32()?,
            bring_ups: r.u32()?,
            last_emcy_code: r.u16()?,
            statusword: r.u16()?,
            state: r.u8()?,
            drive_state: r.u8()?,
            mode: r.u8()?,
            bring_up_phase: r.u8()?,
            bus_health: r.u8()?,
            reserved: [0; 3],
        };
    }
    match bytes.len() - r.pos {
        0 => Ok(()),
        len => Err(DecodeError::TrailingBytes { len }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(count: u32) -> TelemetryFrame {
        let mut f = TelemetryFrame::new(count);
        f.sequence = 0x0102_0304_0506_0708;
        f.timestamp_ns = 42;
        f.daemon_epoch = 7;
        f.timing.cycle = f.sequence;
        f.timing.degraded = 3;
        f.timing.events_lost = 7;
        for (i, a) in f.actuators.iter_mut().take(count as usize).enumerate() {
            a.measured_force = i as f64 + 0.5;
            a.faults = 1 << (i % 12);
            a.statusword = 0x1237;
            a.state = 3;
            a.mode = 1;
            a.drive_state = 5;
            a.bring_up_phase = 4;
            a.bus_health = 2;
            a.active_faults = 1 << (i % 5);
            a.bring_ups = 2;
            a.foreign_setpoints = 9;
            a.setpoint_age_ns = 1000 + i as u64;
            a.setpoint_sequence = 77 + i as u64;
        }
        f
    }

    #[test]
    fn round_trip_and_lengths() {
        let mut buf = Vec::with_capacity(MAX_MESSAGE_LEN);
        let mut back = TelemetryFrame::new(0);
        for count in [0, 1, 2, 12, 64] {
            let f = sample(count);
            encode_telemetry(&f, &mut buf);
            assert_eq!(buf.len(), message_len(count as usize));
            decode_telemetry(&buf, &mut back).unwrap();
            assert_eq!(back, f, "{count} actuators");
        }
        assert_eq!(
            MAX_MESSAGE_LEN, 10353,
            "the length stated in the doc comment"
        );
        // The buffer never grew past its preallocation.
        assert_eq!(buf.capacity(), MAX_MESSAGE_LEN);
    }

    #[test]
    fn layout_matches_cdr_alignment_by_hand() {
        let f = sample(2);
        let mut buf = Vec::new();
        encode_telemetry(&f, &mut buf);
        // Header, then version at payload offset 0 and the sequence (u64) at offset 8.
        assert_eq!(&buf[..4], &[0, 1, 0, 0]);
        assert_eq!(&buf[4 + 8..4 + 16], &f.sequence.to_le_bytes());
        // degraded (u32) at 96, events_lost at 100, array length at 104, 4 bytes of padding,
        // first record at 112 (8-aligned).
        assert_eq!(&buf[4 + 96..4 + 100], &3u32.to_le_bytes());
        assert_eq!(&buf[4 + 100..4 + 104], &7u32.to_le_bytes());
        assert_eq!(&buf[4 + 104..4 + 108], &2u32.to_le_bytes());
        assert_eq!(&buf[4 + 108..4 + 112], &[0; 4]);
        assert_eq!(&buf[4 + 112..4 + 120], &0.5f64.to_le_bytes());
        // The second record starts 160 bytes later (157 bytes, padded to 8).
        assert_eq!(&buf[4 + 272..4 + 280], &1.5f64.to_le_bytes());
        // Its trailing u8s: state, drive_state, mode, bring_up_phase, bus_health, with no
        // trailing padding.
        assert_eq!(&buf[buf.len() - 5..], &[3, 5, 1, 4, 2]);
    }

    #[test]
    fn malformed_messages_are_refused() {
        let f = sample(3);
        let mut buf = Vec::new();
        encode_telemetry(&f, &mut buf);
        let mut back = TelemetryFrame::new(0);
        for cut in [0, 3, 10, buf.len() - 1] {
            assert!(
                decode_telemetry(&buf[..cut], &mut back).is_err(),
                "cut {cut}"
            );
        }
        let mut long = buf.clone();
        long.push(0);
        assert_eq!(
            decode_telemetry(&long, &mut back),
            Err(DecodeError::TrailingBytes { len: 1 })
        );
        let mut big_endian = buf.clone();
        big_endian[1] = 0;
        assert_eq!(
            decode_telemetry(&big_endian, &mut back),
            Err(DecodeError::NotCdrLittleEndian)
        );
        let mut many = buf;
        many[4 + 104..4 + 108].copy_from_slice(&65u32.to_le_bytes());
        assert_eq!(
            decode_telemetry(&many, &mut back),
            Err(DecodeError::TooManyActuators { len: 65 })
        );
    }
}
