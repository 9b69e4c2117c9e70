//! iceoryx2 service names `sea/<instance>/<service>`, written into a caller's buffer (no
//! allocation).

use super::{NameError, validate_name};

/// The services of one daemon instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Service {
    /// `setpoints`: publish-subscribe, [`SetpointFrame`](super::setpoint::SetpointFrame).
    Setpoints,
    /// `telemetry`: publish-subscribe (history 1),
    /// [`TelemetryFrame`](super::telemetry::TelemetryFrame).
    Telemetry,
    /// `cycle`: event, notified after telemetry is published.
    Cycle,
    /// `control`: request-response, [`ControlRequest`](super::control::ControlRequest) →
    /// [`ControlResponse`](super::control::ControlResponse).
    Control,
}

impl Service {
    /// All services.
    pub const ALL: [Self; 4] = [Self::Setpoints, Self::Telemetry, Self::Cycle, Self::Control];

    /// The last path component.
    pub const fn suffix(self) -> &'static str {
        match self {
            Self::Setpoints => "setpoints",
            Self::Telemetry => "telemetry",
            Self::Cycle => "cycle",
            Self::Control => "control",
        }
    }
}

/// The first path component of every service.
pub const SERVICE_PREFIX: &str = "sea";
/// Longest service name: `sea/` + 32-byte instance + `/telemetry`.
pub const MAX_SERVICE_NAME_LEN: usize = 4 + super::NAME_LEN + 10;

/// Why a service name could not be written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ServiceNameError {
    /// The instance name is not 1–32 bytes of `[A-Za-z0-9_.-]`.
    InvalidInstance(NameError),
    /// The buffer is shorter than the name.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
    },
}

/// Writes `sea/<instance>/<service>` into `buf` and returns it as a `&str`.
pub fn service_name<'a>(
    instance: &str,
    service: Service,
    buf: &'a mut [u8],
) -> Result<&'a str, ServiceNameError> {
    validate_name(instance).map_err(ServiceNameError::InvalidInstance)?;
    let parts = [SERVICE_PREFIX, "/", instance, "/", service.suffix()];
    let needed: usize = parts.iter().map(|p| p.len()).sum();
    let Some(out) = buf.get_mut(..needed) else {
        return Err(ServiceNameError::BufferTooSmall { needed });
    };
    let mut bytes = parts.iter().flat_map(|p| p.bytes());
    for slot in out.iter_mut() {
        *slot = bytes.next().unwrap_or(0);
    }
    // Only ASCII was written.
    core::str::from_utf8(out)
        .map_err(|_| ServiceNameError::InvalidInstance(NameError::InvalidByte { position: 0 }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_for_every_service() {
        let mut buf = [0u8; MAX_SERVICE_NAME_LEN];
        assert_eq!(
            service_name("robot1", Service::Setpoints, &mut buf),
            Ok("sea/robot1/setpoints")
        );
        assert_eq!(
            service_name("robot1", Service::Telemetry, &mut buf),
            Ok("sea/robot1/telemetry")
        );
        assert_eq!(
            service_name("robot1", Service::Cycle, &mut buf),
            Ok("sea/robot1/cycle")
        );
        assert_eq!(
            service_name("robot1", Service::Control, &mut buf),
            Ok("sea/robot1/control")
        );
        let long = "x".repeat(32);
        for s in Service::ALL {
            assert!(service_name(&long, s, &mut buf).is_ok(), "{s:?}");
        }
    }

    #[test]
    fn bad_instance_or_small_buffer() {
        let mut buf = [0u8; MAX_SERVICE_NAME_LEN];
        assert_eq!(
            service_name("a/b", Service::Cycle, &mut buf),
            Err(ServiceNameError::InvalidInstance(NameError::InvalidByte {
                position: 1
            }))
        );
        assert_eq!(
            service_name("", Service::Cycle, &mut buf),
            Err(ServiceNameError::InvalidInstance(NameError::Empty))
        );
        let mut small = [0u8; 10];
        assert_eq!(
            service_name("robot1", Service::Cycle, &mut small),
            Err(ServiceNameError::BufferTooSmall { needed: 16 })
        );
    }
}
