//! Bus state and error counters, and the decoder that folds SocketCAN error frames into them.

/// The controller's fault-confinement state (ISO 11898-1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum BusState {
    /// Normal operation: both error counters below 96.
    #[default]
    ErrorActive,
    /// An error counter has reached the warning level (96).
    ErrorWarning,
    /// An error counter has reached 128: the controller still transmits, but signals
    /// errors passively and waits longer between frames.
    ErrorPassive,
    /// The transmit error counter passed 255: the controller is off the bus until it is
    /// restarted.
    BusOff,
}

/// The bus state plus counters of everything the endpoint has seen since it was opened.
/// Counters saturate instead of wrapping.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct BusStatus {
    /// The current fault-confinement state.
    pub state: BusState,
    /// The transmit error counter as last reported by the controller.
    pub tx_error_counter: u8,
    /// The receive error counter as last reported by the controller.
    pub rx_error_counter: u8,
    /// Error frames received from the controller (each may report several conditions).
    pub error_frames: u64,
    /// Times the controller went bus-off.
    pub bus_off_events: u64,
    /// Times the controller was restarted after bus-off.
    pub restarts: u64,
    /// Controller-problem reports (state changes, overflows).
    pub controller_problems: u64,
    /// Protocol violations (bit, form, stuff, CRC errors).
    pub protocol_violations: u64,
    /// Bus errors reported without further detail.
    pub bus_errors: u64,
    /// Transceiver faults (CANH/CANL wiring).
    pub transceiver_problems: u64,
    /// Transmissions that were not acknowledged by any node.
    pub no_acks: u64,
    /// Arbitrations lost.
    pub lost_arbitrations: u64,
    /// Transmissions that timed out in the driver.
    pub tx_timeouts: u64,
    /// Frames lost because a receive queue was full: a controller overrun, the kernel
    /// socket's queue (SocketCAN reports these with the next frame queued after the loss),
    /// or a loopback port's queue.
    pub rx_overflows: u64,
    /// Frames received that cannot be represented as a `Frame` (remote frames, invalid
    /// lengths): skipped and counted.
    pub skipped_frames: u64,
    /// Receive calls cut off right after reading a frame that is not data (an error or a
    /// skipped frame) because their deadline had passed or they had read
    /// [`crate::MAX_READS_PER_CALL`] frames: they returned [`crate::BusError::WouldBlock`]
    /// and left what was still queued to the next call (or, if the queue fills, to the
    /// kernel, which drops and counts it in [`BusStatus::rx_overflows`]). Nonzero means a
    /// flood of error frames: the bus is faulty or someone is forging them.
    pub receive_cut_offs: u64,
}

/// Adds one to a counter, saturating.
pub(crate) fn bump(counter: &mut u64) {
    *counter = counter.saturating_add(1);
}

// Error classes in the identifier of a SocketCAN error frame (linux/can/error.h).
const ERR_TX_TIMEOUT: u32 = 0x001;
const ERR_LOSTARB: u32 = 0x002;
const ERR_CRTL: u32 = 0x004;
const ERR_PROT: u32 = 0x008;
const ERR_TRX: u32 = 0x010;
const ERR_ACK: u32 = 0x020;
const ERR_BUSOFF: u32 = 0x040;
const ERR_BUSERROR: u32 = 0x080;
const ERR_RESTARTED: u32 = 0x100;
const ERR_CNT: u32 = 0x200;

// Controller-problem bits in data[1].
const CRTL_RX_OVERFLOW: u8 = 0x01;
const CRTL_RX_WARNING: u8 = 0x04;
const CRTL_TX_WARNING: u8 = 0x08;
const CRTL_RX_PASSIVE: u8 = 0x10;
const CRTL_TX_PASSIVE: u8 = 0x20;
const CRTL_ACTIVE: u8 = 0x40;

impl BusStatus {
    /// Folds one SocketCAN error frame into the status: `classes` is its identifier's
    /// error-class bits (`can_id & CAN_ERR_MASK`), `data` its eight data bytes.
    ///
    /// A restart returns the state to error-active, a controller report sets the state it
    /// names, and a bus-off report wins over both within one frame.
    pub(crate) fn apply_error_frame(&mut self, classes: u32, data: &[u8; 8]) {
        bump(&mut self.error_frames);
        if classes & ERR_TX_TIMEOUT != 0 {
            bump(&mut self.tx_timeouts);
        }
        if classes & ERR_LOSTARB != 0 {
            bump(&mut self.lost_arbitrations);
        }
        if classes & ERR_RESTARTED != 0 {
            bump(&mut self.restarts);
            self.state = BusState::ErrorActive;
        }
        if classes & ERR_CRTL != 0 {
            bump(&mut self.controller_problems);
            let problems = data[1];
            if problems & CRTL_RX_OVERFLOW != 0 {
                bump(&mut self.rx_overflows);
            }
            if problems & (CRTL_RX_PASSIVE | CRTL_TX_PASSIVE) != 0 {
                self.state = BusState::ErrorPassive;
            } else if problems & (CRTL_RX_WARNING | CRTL_TX_WARNING) != 0 {
                self.state = BusState::ErrorWarning;
            } else if problems & CRTL_ACTIVE != 0 {
                self.state = BusState::ErrorActive;
            }
        }
        if classes & ERR_PROT != 0 {
            bump(&mut self.protocol_violations);
        }
        if classes & ERR_TRX != 0 {
            bump(&mut self.transceiver_problems);
        }
        if classes & ERR_ACK != 0 {
            bump(&mut self.no_acks);
        }
        if classes & ERR_BUSERROR != 0 {
            bump(&mut self.bus_errors);
        }
        if classes & ERR_CNT != 0 {
            self.tx_error_counter = data[6];
            self.rx_error_counter = data[7];
        }
        if classes & ERR_BUSOFF != 0 {
            bump(&mut self.bus_off_events);
            self.state = BusState::BusOff;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetric_warning_with_counters_as_the_kernel_sends_it() {
        // can_change_state(): CAN_ERR_CRTL | CAN_ERR_CNT, data[1] = RX_WARNING | TX_WARNING.
        let mut s = BusStatus::default();
        s.apply_error_frame(ERR_CRTL | ERR_CNT, &[0, 0x0C, 0, 0, 0, 0, 97, 96]);
        assert_eq!(s.state, BusState::ErrorWarning);
        assert_eq!((s.tx_error_counter, s.rx_error_counter), (97, 96));
        assert_eq!((s.error_frames, s.controller_problems), (1, 1));
    }

    #[test]
    fn passive_then_bus_off_then_restart() {
        let mut s = BusStatus::default();
        s.apply_error_frame(ERR_CRTL, &[0, CRTL_TX_PASSIVE, 0, 0, 0, 0, 0, 0]);
        assert_eq!(s.state, BusState::ErrorPassive);
        s.apply_error_frame(
            ERR_BUSOFF | ERR_CRTL,
            &[0, CRTL_TX_PASSIVE, 0, 0, 0, 0, 0, 0],
        );
        assert_eq!(s.state, BusState::BusOff, "bus-off wins within one frame");
        assert_eq!(s.bus_off_events, 1);
        s.apply_error_frame(ERR_RESTARTED, &[0; 8]);
        assert_eq!(s.state, BusState::ErrorActive);
        assert_eq!((s.restarts, s.error_frames), (1, 3));
    }

    #[test]
    fn back_to_active_report_clears_warning() {
        let mut s = BusStatus {
            state: BusState::ErrorWarning,
            ..BusStatus::default()
        };
        s.apply_error_frame(ERR_CRTL, &[0, CRTL_ACTIVE, 0, 0, 0, 0, 0, 0]);
        assert_eq!(s.state, BusState::ErrorActive);
    }

    #[test]
    fn every_class_is_counted() {
        let mut s = BusStatus::default();
        let all = ERR_TX_TIMEOUT | ERR_LOSTARB | ERR_CRTL | ERR_PROT | ERR_TRX | ERR_ACK;
        s.apply_error_frame(all | ERR_BUSERROR, &[3, CRTL_RX_OVERFLOW, 0, 0, 0, 0, 0, 0]);
        assert_eq!(s.tx_timeouts, 1);
        assert_eq!(s.lost_arbitrations, 1);
        assert_eq!(s.controller_problems, 1);
        assert_eq!(s.rx_overflows, 1);
        assert_eq!(s.protocol_violations, 1);
        assert_eq!(s.transceiver_problems, 1);
        assert_eq!(s.no_acks, 1);
        assert_eq!(s.bus_errors, 1);
        assert_eq!(
            s.state,
            BusState::ErrorActive,
            "an overflow alone changes no state"
        );
    }

    #[test]
    fn counters_saturate() {
        let mut s = BusStatus {
            error_frames: u64::MAX,
            ..BusStatus::default()
        };
        s.apply_error_frame(ERR_ACK, &[0; 8]);
        assert_eq!(s.error_frames, u64::MAX);
    }
}
