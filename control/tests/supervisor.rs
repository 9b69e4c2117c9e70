//! Every supervisor path: each timeout after exactly N cycles, each limit, drive fault,
//! EMCY, the stale-setpoint reaction sequence, clear refused while the cause persists and
//! accepted after, enable refused, wrong-state requests, independence of actuators.
//!
//! Times are multiples of 1/1024 s so that ages and timeouts compare exactly.

use sea_control::*;

const T: f64 = 1.0 / 1024.0;
const MISSING: u32 = 3;
const HEARTBEAT_CYCLES: u32 = 64;
const SETPOINT_CYCLES: u32 = 32;
const STOP_CYCLES: u32 = 16;

fn config() -> SupervisorConfig {
    SupervisorConfig {
        period: T,
        sensor_missing_cycles: MISSING,
        heartbeat_timeout: f64::from(HEARTBEAT_CYCLES) * T,
        setpoint_timeout: f64::from(SETPOINT_CYCLES) * T,
        stale_reaction: Reaction::default(),
        limit_reaction: Reaction::default(),
        safe_stop_time: f64::from(STOP_CYCLES) * T,
        limits: Limits {
            max_force: 1000.0,
            deflection: Interval::symmetric("deflection", 0.005).unwrap(),
            motor_position: Interval::new("motor_position", -0.1, 0.2).unwrap(),
            max_saturated_cycles: None,
        },
    }
}

fn reading() -> SensorReading {
    SensorReading {
        force: 100.0,
        deflection: 0.001,
        motor_position: 0.05,
    }
}

fn healthy() -> CycleInput {
    CycleInput {
        sensor: Some(reading()),
        heartbeat_age: 0.0,
        setpoint_age: 0.0,
        drive_fault: false,
        bus_ok: true,
        emcy: None,
    }
}

fn ready(cfg: SupervisorConfig) -> Supervisor {
    let mut s = Supervisor::new(cfg).unwrap();
    assert_eq!(s.step(&healthy()).directive, Directive::Disable);
    s.begin_bring_up().unwrap();
    assert_eq!(s.step(&healthy()).state, State::BringingUp);
    s.bring_up_complete().unwrap();
    assert_eq!(s.step(&healthy()).state, State::Ready);
    s
}

fn enabled(cfg: SupervisorConfig) -> Supervisor {
    let mut s = ready(cfg);
    s.enable().unwrap();
    let out = s.step(&healthy());
    assert_eq!(out.state, State::Enabled);
    assert_eq!(out.directive, Directive::Track);
    s
}

#[test]
fn happy_path_tracks_and_asks_for_a_law_reset_once() {
    let mut s = ready(config());
    assert_eq!(s.step(&healthy()).directive, Directive::Disable);
    s.enable().unwrap();
    let first = s.step(&healthy());
    assert_eq!(first.directive, Directive::Track);
    assert!(first.reset_law);
    let second = s.step(&healthy());
    assert!(!second.reset_law);
    assert!(second.faults.latched.is_empty() && second.active.is_empty());
    s.disable().unwrap();
    assert_eq!(s.step(&healthy()).directive, Directive::Disable);
    s.enable().unwrap();
    assert!(s.step(&healthy()).reset_law);
    s.disable().unwrap();
    s.shut_down();
    assert_eq!(s.state(), State::Off);
}

#[test]
fn off_watches_nothing() {
    let mut s = Supervisor::new(config()).unwrap();
    let bad = CycleInput {
        sensor: None,
        heartbeat_age: f64::INFINITY,
        setpoint_age: f64::INFINITY,
        drive_fault: true,
        bus_ok: true,
        emcy: Some(0x2310),
    };
    for _ in 0..100 {
        let out = s.step(&bad);
        assert_eq!(out.state, State::Off);
        assert_eq!(out.directive, Directive::Disable);
        assert!(out.faults.latched.is_empty());
    }
}

#[test]
fn sensor_missing_faults_after_exactly_n_consecutive_cycles() {
    let mut s = enabled(config());
    let missing = CycleInput {
        sensor: None,
        ..healthy()
    };
    // N − 1 missing, then one present: the count restarts.
    for _ in 0..MISSING - 1 {
        assert_eq!(s.step(&missing).state, State::Enabled);
    }
    assert_eq!(s.step(&healthy()).state, State::Enabled);
    for _ in 0..MISSING - 1 {
        assert_eq!(s.step(&missing).state, State::Enabled);
    }
    let out = s.step(&missing);
    assert_eq!(out.state, State::Fault);
    assert_eq!(out.faults.first, Some(FaultKind::SensorMissing));
    // No trustworthy force: disable at once, no zero-force phase.
    assert_eq!(out.directive, Directive::Disable);
}

#[test]
fn frames_missing_during_bring_up_do_not_count_once_ready() {
    let mut s = Supervisor::new(config()).unwrap();
    s.begin_bring_up().unwrap();
    let missing = CycleInput {
        sensor: None,
        ..healthy()
    };
    for _ in 0..10 * MISSING {
        assert_eq!(s.step(&missing).state, State::BringingUp);
    }
    s.bring_up_complete().unwrap();
    for _ in 0..MISSING - 1 {
        assert_eq!(s.step(&missing).state, State::Ready);
    }
    assert_eq!(s.step(&missing).state, State::Fault);
}

#[test]
fn non_finite_sensor_values_fault_at_once() {
    for bad in [
        SensorReading {
            force: f64::NAN,
            ..reading()
        },
        SensorReading {
            deflection: f64::INFINITY,
            ..reading()
        },
        SensorReading {
            motor_position: f64::NEG_INFINITY,
            ..reading()
        },
    ] {
        let mut s = enabled(config());
        let out = s.step(&CycleInput {
            sensor: Some(bad),
            ..healthy()
        });
        assert_eq!(out.state, State::Fault);
        assert_eq!(out.faults.latched, FaultSet::of(FaultKind::SensorInvalid));
        assert_eq!(out.directive, Directive::Disable);
    }
}

#[test]
fn heartbeat_timeout_faults_on_the_first_cycle_past_the_timeout() {
    let mut s = enabled(config());
    for k in 1..=HEARTBEAT_CYCLES {
        let out = s.step(&CycleInput {
            heartbeat_age: f64::from(k) * T,
            ..healthy()
        });
        assert_eq!(out.state, State::Enabled, "cycle {k}");
    }
    let out = s.step(&CycleInput {
        heartbeat_age: f64::from(HEARTBEAT_CYCLES + 1) * T,
        ..healthy()
    });
    assert_eq!(out.state, State::Fault);
    assert_eq!(out.faults.first, Some(FaultKind::HeartbeatLost));
    assert_eq!(out.directive, Directive::Disable);
    // NaN age counts as lost.
    let mut s = enabled(config());
    assert_eq!(
        s.step(&CycleInput {
            heartbeat_age: f64::NAN,
            ..healthy()
        })
        .state,
        State::Fault
    );
}

#[test]
fn stale_setpoint_gives_zero_force_for_the_safe_stop_time_then_disables() {
    let mut s = enabled(config());
    for k in 1..=SETPOINT_CYCLES {
        let out = s.step(&CycleInput {
            setpoint_age: f64::from(k) * T,
            ..healthy()
        });
        assert_eq!(out.directive, Directive::Track, "cycle {k}");
    }
    let mut age = SETPOINT_CYCLES + 1;
    let out = s.step(&CycleInput {
        setpoint_age: f64::from(age) * T,
        ..healthy()
    });
    assert_eq!(out.state, State::Fault);
    assert_eq!(out.faults.first, Some(FaultKind::SetpointStale));
    assert_eq!(out.directive, Directive::ZeroForce);
    assert_eq!(s.safe_stop_cycles(), STOP_CYCLES);
    for _ in 1..STOP_CYCLES {
        age += 1;
        let out = s.step(&CycleInput {
            setpoint_age: f64::from(age) * T,
            ..healthy()
        });
        assert_eq!(out.directive, Directive::ZeroForce);
    }
    // Exactly STOP_CYCLES cycles of zero force, then disable — and it stays disabled even
    // if the client comes back.
    assert_eq!(s.step(&healthy()).directive, Directive::Disable);
    for _ in 0..10 {
        assert_eq!(s.step(&healthy()).directive, Directive::Disable);
    }
    s.clear().unwrap();
    assert_eq!(s.state(), State::BringingUp);
}

#[test]
fn stale_setpoint_is_ignored_when_not_enabled_and_blocks_enable() {
    let mut s = ready(config());
    let stale = CycleInput {
        setpoint_age: f64::INFINITY,
        ..healthy()
    };
    for _ in 0..100 {
        assert_eq!(s.step(&stale).state, State::Ready);
    }
    assert_eq!(
        s.enable(),
        Err(TransitionError::ConditionsPresent(FaultSet::of(
            FaultKind::SetpointStale
        )))
    );
    s.step(&healthy());
    s.enable().unwrap();
}

#[test]
fn stale_reaction_disable_skips_the_zero_force_phase() {
    let mut s = enabled(SupervisorConfig {
        stale_reaction: Reaction::Disable,
        ..config()
    });
    let out = s.step(&CycleInput {
        setpoint_age: 1.0,
        ..healthy()
    });
    assert_eq!(out.state, State::Fault);
    assert_eq!(out.directive, Directive::Disable);
}

#[test]
fn each_limit_faults_with_its_own_code_and_reacts_with_zero_force() {
    let cases = [
        (
            SensorReading {
                force: 1000.5,
                ..reading()
            },
            FaultKind::ForceLimit,
        ),
        (
            SensorReading {
                force: -1001.0,
                ..reading()
            },
            FaultKind::ForceLimit,
        ),
        (
            SensorReading {
                deflection: 0.0051,
                ..reading()
            },
            FaultKind::DeflectionLimit,
        ),
        (
            SensorReading {
                deflection: -0.006,
                ..reading()
            },
            FaultKind::DeflectionLimit,
        ),
        (
            SensorReading {
                motor_position: 0.21,
                ..reading()
            },
            FaultKind::MotorPositionLimit,
        ),
        (
            SensorReading {
                motor_position: -0.11,
                ..reading()
            },
            FaultKind::MotorPositionLimit,
        ),
    ];
    for (bad, kind) in cases {
        // At the limit itself: fine.
        let mut s = enabled(config());
        let edge = SensorReading {
            force: 1000.0,
            deflection: 0.005,
            motor_position: 0.2,
        };
        assert_eq!(
            s.step(&CycleInput {
                sensor: Some(edge),
                ..healthy()
            })
            .state,
            State::Enabled
        );
        let out = s.step(&CycleInput {
            sensor: Some(bad),
            ..healthy()
        });
        assert_eq!(out.state, State::Fault, "{kind:?}");
        assert_eq!(out.faults.latched, FaultSet::of(kind));
        assert_eq!(out.faults.first, Some(kind));
        assert_eq!(out.directive, Directive::ZeroForce);
        // Configured to disable instead:
        let mut s = enabled(SupervisorConfig {
            limit_reaction: Reaction::Disable,
            ..config()
        });
        let out = s.step(&CycleInput {
            sensor: Some(bad),
            ..healthy()
        });
        assert_eq!(out.directive, Directive::Disable, "{kind:?}");
    }
}

#[test]
fn a_limit_fault_in_ready_disables_at_once_since_the_drive_is_not_enabled() {
    let mut s = ready(config());
    let bad = SensorReading {
        force: 5000.0,
        ..reading()
    };
    let out = s.step(&CycleInput {
        sensor: Some(bad),
        ..healthy()
    });
    assert_eq!(out.state, State::Fault);
    assert_eq!(out.directive, Directive::Disable);
}

/// A supervisor that faults after `n` consecutive saturated commands.
fn with_saturation_limit(n: u32) -> SupervisorConfig {
    let mut c = config();
    c.limits.max_saturated_cycles = Some(n);
    c
}

#[test]
fn command_saturation_is_a_fault_only_after_the_configured_consecutive_cycles() {
    let mut s = enabled(with_saturation_limit(5));
    // 4 saturated cycles, one unsaturated: the count restarts.
    for _ in 0..4 {
        s.note_command(true);
        assert_eq!(s.step(&healthy()).directive, Directive::Track);
    }
    s.note_command(false);
    assert_eq!(s.step(&healthy()).directive, Directive::Track);
    for i in 1..=5 {
        s.note_command(true);
        let out = s.step(&healthy());
        if i < 5 {
            assert_eq!(out.state, State::Enabled, "saturated cycle {i}");
        } else {
            assert_eq!(
                out.state,
                State::Fault,
                "the 5th consecutive saturated cycle"
            );
            // A limit fault: zero force first (default limit reaction).
            assert_eq!(out.directive, Directive::ZeroForce);
            assert_eq!(out.faults.first, Some(FaultKind::CommandSaturated));
        }
    }
    // While it persists it cannot be cleared; once the command is off the limit it can.
    assert!(s.clear().is_err());
    s.note_command(false);
    s.step(&healthy());
    s.clear().unwrap();
}

#[test]
fn without_a_saturation_limit_saturation_is_never_a_fault() {
    let mut s = enabled(config());
    for _ in 0..10_000 {
        s.note_command(true);
        assert_eq!(s.step(&healthy()).state, State::Enabled);
    }
    assert!(matches!(
        Supervisor::new(with_saturation_limit(0)),
        Err(ConfigError::NotPositive {
            field: "max_saturated_cycles",
            ..
        })
    ));
}

#[test]
fn a_disable_fault_during_the_zero_force_phase_disables_at_once() {
    let mut s = enabled(config());
    let over = CycleInput {
        sensor: Some(SensorReading {
            force: 2000.0,
            ..reading()
        }),
        ..healthy()
    };
    assert_eq!(s.step(&over).directive, Directive::ZeroForce);
    assert_eq!(s.step(&over).directive, Directive::ZeroForce);
    let out = s.step(&CycleInput {
        drive_fault: true,
        bus_ok: true,
        ..over
    });
    assert_eq!(out.directive, Directive::Disable);
    assert_eq!(out.faults.first, Some(FaultKind::ForceLimit));
    assert!(out.faults.latched.contains(FaultKind::DriveFault));
    // Cleared drive fault does not restart the zero-force phase.
    assert_eq!(s.step(&over).directive, Directive::Disable);
}

#[test]
fn drive_fault_is_watched_from_bring_up_and_clear_waits_for_the_fault_reset() {
    let mut s = Supervisor::new(config()).unwrap();
    s.begin_bring_up().unwrap();
    let faulty = CycleInput {
        drive_fault: true,
        bus_ok: true,
        sensor: None,
        ..healthy()
    };
    let out = s.step(&faulty);
    assert_eq!(out.state, State::Fault);
    assert_eq!(out.faults.first, Some(FaultKind::DriveFault));
    assert_eq!(out.directive, Directive::Disable);
    assert_eq!(
        s.clear(),
        Err(TransitionError::CausePersists(FaultSet::of(
            FaultKind::DriveFault
        )))
    );
    assert_eq!(s.state(), State::Fault);
    // The statusword's fault bit drops after the daemon's CiA 402 fault reset.
    s.step(&CycleInput {
        drive_fault: false,
        bus_ok: true,
        ..faulty
    });
    s.clear().unwrap();
    assert_eq!(s.state(), State::BringingUp);
    assert_eq!(s.faults(), FaultRecord::default());
}

#[test]
fn emcy_is_latched_with_its_code_until_the_error_reset_emcy() {
    let mut s = enabled(config());
    let out = s.step(&CycleInput {
        emcy: Some(0x2310),
        ..healthy()
    });
    assert_eq!(out.state, State::Fault);
    assert_eq!(out.faults.first, Some(FaultKind::Emcy));
    assert_eq!(out.faults.emcy_code, Some(0x2310));
    assert_eq!(out.directive, Directive::Disable);
    // A second EMCY keeps the first code.
    s.step(&CycleInput {
        emcy: Some(0x4210),
        ..healthy()
    });
    assert_eq!(s.faults().emcy_code, Some(0x2310));
    // The condition persists without new frames...
    s.step(&healthy());
    assert_eq!(
        s.clear(),
        Err(TransitionError::CausePersists(FaultSet::of(
            FaultKind::Emcy
        )))
    );
    // ...until EMCY 0x0000 (error reset, CiA 301).
    s.step(&CycleInput {
        emcy: Some(0x0000),
        ..healthy()
    });
    s.clear().unwrap();
    assert_eq!(s.faults().emcy_code, None);
}

#[test]
fn clear_is_refused_while_any_latched_cause_persists_and_accepted_after() {
    let mut s = enabled(config());
    let both = CycleInput {
        sensor: Some(SensorReading {
            deflection: 0.01,
            ..reading()
        }),
        heartbeat_age: 1.0,
        ..healthy()
    };
    let out = s.step(&both);
    assert_eq!(out.faults.first, Some(FaultKind::HeartbeatLost)); // lowest code first
    assert_eq!(
        out.faults.latched,
        FaultSet::of(FaultKind::HeartbeatLost).union(FaultSet::of(FaultKind::DeflectionLimit))
    );
    assert!(matches!(s.clear(), Err(TransitionError::CausePersists(_))));
    // Heartbeat back, spring still bottomed: refused, naming the persisting cause.
    s.step(&CycleInput {
        heartbeat_age: 0.0,
        ..both
    });
    assert_eq!(
        s.clear(),
        Err(TransitionError::CausePersists(FaultSet::of(
            FaultKind::DeflectionLimit
        )))
    );
    // A sensor that stopped after the fault is a persisting cause too.
    for _ in 0..MISSING {
        s.step(&CycleInput {
            sensor: None,
            ..healthy()
        });
    }
    assert!(s.faults().latched.contains(FaultKind::SensorMissing));
    assert!(s.clear().is_err());
    s.step(&healthy());
    s.clear().unwrap();
    assert_eq!(s.state(), State::BringingUp);
    // Back up again.
    s.bring_up_complete().unwrap();
    s.step(&healthy());
    s.enable().unwrap();
    assert_eq!(s.step(&healthy()).directive, Directive::Track);
}

#[test]
fn requests_in_the_wrong_state_are_refused() {
    let mut s = Supervisor::new(config()).unwrap();
    assert_eq!(
        s.enable(),
        Err(TransitionError::WrongState { state: State::Off })
    );
    assert_eq!(
        s.bring_up_complete(),
        Err(TransitionError::WrongState { state: State::Off })
    );
    assert_eq!(
        s.clear(),
        Err(TransitionError::WrongState { state: State::Off })
    );
    assert_eq!(
        s.disable(),
        Err(TransitionError::WrongState { state: State::Off })
    );
    s.begin_bring_up().unwrap();
    assert_eq!(
        s.begin_bring_up(),
        Err(TransitionError::WrongState {
            state: State::BringingUp
        })
    );
    let mut s = enabled(config());
    s.step(&CycleInput {
        drive_fault: true,
        bus_ok: true,
        ..healthy()
    });
    assert_eq!(
        s.enable(),
        Err(TransitionError::WrongState {
            state: State::Fault
        })
    );
    s.shut_down();
    assert_eq!(
        s.state(),
        State::Fault,
        "shutting down does not hide a fault"
    );
    let text = std::format!(
        "{}",
        TransitionError::CausePersists(FaultSet::of(FaultKind::Emcy))
    );
    assert_eq!(text, "clear refused: causes persist (bits 0x0020)");
}

#[test]
fn configuration_is_validated() {
    assert!(matches!(
        Supervisor::new(SupervisorConfig {
            sensor_missing_cycles: 0,
            ..config()
        }),
        Err(ConfigError::NotPositive {
            field: "sensor_missing_cycles",
            ..
        })
    ));
    assert!(matches!(
        Supervisor::new(SupervisorConfig {
            heartbeat_timeout: f64::NAN,
            ..config()
        }),
        Err(ConfigError::NotFinite {
            field: "heartbeat_timeout"
        })
    ));
    assert!(matches!(
        Supervisor::new(SupervisorConfig {
            safe_stop_time: -1.0,
            ..config()
        }),
        Err(ConfigError::Negative {
            field: "safe_stop_time",
            ..
        })
    ));
    assert!(matches!(
        Supervisor::new(SupervisorConfig {
            period: 0.0,
            ..config()
        }),
        Err(ConfigError::NotPositive {
            field: "period",
            ..
        })
    ));
    assert!(matches!(
        Supervisor::new(SupervisorConfig {
            safe_stop_time: 1e300,
            ..config()
        }),
        Err(ConfigError::OutOfRange {
            field: "safe_stop_time",
            ..
        })
    ));
    let s = Supervisor::new(SupervisorConfig {
        safe_stop_time: 0.0,
        ..config()
    })
    .unwrap();
    assert_eq!(s.safe_stop_cycles(), 0);
}

#[test]
fn fault_codes_are_stable_and_round_trip() {
    for (i, kind) in FaultKind::ALL.into_iter().enumerate() {
        assert_eq!(usize::from(kind.code()), i);
        assert_eq!(FaultKind::from_code(kind.code()), Some(kind));
        assert_eq!(FaultSet::of(kind).bits(), 1 << i);
        assert_eq!(FaultSet::of(kind).first(), Some(kind));
    }
    assert_eq!(FaultKind::from_code(14), None);
    assert_eq!(FaultSet::EMPTY.first(), None);
}

#[test]
fn one_faulted_actuator_does_not_disturb_the_others() {
    let mut all: [Supervisor; 64] = core::array::from_fn(|_| enabled(config()));
    for cycle in 0..100 {
        for (i, s) in all.iter_mut().enumerate() {
            let input = if i == 17 && cycle == 10 {
                CycleInput {
                    drive_fault: true,
                    bus_ok: true,
                    ..healthy()
                }
            } else {
                healthy()
            };
            s.step(&input);
        }
    }
    for (i, s) in all.iter().enumerate() {
        let expected = if i == 17 {
            State::Fault
        } else {
            State::Enabled
        };
        assert_eq!(s.state(), expected, "actuator {i}");
    }
}

#[test]
fn finding_3_a_setpoint_stale_fault_clears_after_the_client_released() {
    let mut s = enabled(config());
    // The client stops sending: stale after the timeout, zero force, then disabled.
    let stale = CycleInput {
        setpoint_age: f64::from(SETPOINT_CYCLES + 1) * T,
        ..healthy()
    };
    let out = s.step(&stale);
    assert_eq!(out.state, State::Fault);
    assert!(out.faults.latched.contains(FaultKind::SetpointStale));
    // It released: there is no setpoint at all any more (age infinite), forever. The
    // stale condition is present, but it holds no clear back: nothing is tracked.
    let released = CycleInput {
        setpoint_age: f64::INFINITY,
        ..healthy()
    };
    let out = s.step(&released);
    assert!(out.active.contains(FaultKind::SetpointStale));
    assert!(s.waiting_for().is_empty());
    s.clear().unwrap();
    assert_eq!(s.state(), State::BringingUp);
    // Enabling again needs a fresh setpoint: refused, and the refusal names the cause.
    s.bring_up_complete().unwrap();
    s.step(&released);
    let refused = s.enable().unwrap_err();
    assert_eq!(
        refused.waiting_for(),
        FaultSet::of(FaultKind::SetpointStale)
    );
    s.step(&healthy());
    s.enable().unwrap();
}

#[test]
fn a_bus_off_disables_at_once_and_clears_when_frames_flow_again() {
    for bring_up in [false, true] {
        let mut s = if bring_up {
            let mut s = Supervisor::new(config()).unwrap();
            s.begin_bring_up().unwrap();
            s
        } else {
            enabled(config())
        };
        let off = CycleInput {
            sensor: None,
            bus_ok: false,
            ..healthy()
        };
        let out = s.step(&off);
        assert_eq!(out.state, State::Fault, "bringing up: {bring_up}");
        assert_eq!(out.faults.first, Some(FaultKind::BusError));
        assert_eq!(out.directive, Directive::Disable, "no zero-force phase");
        assert_eq!(
            s.clear(),
            Err(TransitionError::CausePersists(FaultSet::of(
                FaultKind::BusError
            )))
        );
        assert_eq!(s.waiting_for(), FaultSet::of(FaultKind::BusError));
        s.step(&healthy());
        s.clear().unwrap();
    }
}

#[test]
fn reported_events_latch_with_their_reactions_and_always_clear() {
    // A lost client: nobody commands the actuator, the stale setpoint's reaction (zero
    // force for the safe stop time, then disable).
    let mut s = enabled(config());
    s.report(FaultKind::ClientLost);
    let out = s.step(&healthy());
    assert_eq!(out.state, State::Fault);
    assert_eq!(out.directive, Directive::ZeroForce);
    assert!(s.waiting_for().is_empty());
    s.clear().unwrap();
    // A drive that restarted or a failed bring-up: disable at once.
    for kind in [FaultKind::DriveRestarted, FaultKind::BringUpFailed] {
        let mut s = enabled(config());
        s.report(kind);
        let out = s.step(&healthy());
        assert_eq!(out.faults.latched, FaultSet::of(kind));
        assert_eq!(out.directive, Directive::Disable, "{kind:?}");
        s.clear().unwrap();
    }
    // Nothing is latched while off (the daemon does not talk to the drive).
    let mut off = Supervisor::new(config()).unwrap();
    off.report(FaultKind::DriveRestarted);
    assert_eq!(off.step(&healthy()).state, State::Off);
}
