//! Link addresses: `udpin:HOST:PORT`, `udpout:HOST:PORT`, `serial:DEVICE:BAUD`.
//!
//! The forms are those of the `mavlink` crate, MAVProxy and MAVSDK (which also writes
//! `udpin://HOST:PORT`; the `//` is accepted). `udpin` listens on a local address and answers
//! whoever last sent to it (PX4 SITL sends its offboard link to port 14540); `udpout` sends to a
//! remote address; `serial` opens a serial device (a flight controller's USB port or telemetry
//! radio) at a baud rate.

use core::fmt;
use core::str::FromStr;

/// A parsed link address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkAddress {
    /// Listen on `host:port` for UDP datagrams; reply to the last sender.
    UdpIn {
        /// Local host or IP to bind (`0.0.0.0` for every interface).
        host: String,
        /// Local port (0 picks a free one).
        port: u16,
    },
    /// Send UDP datagrams to `host:port` (and read the replies).
    UdpOut {
        /// Remote host name or IP.
        host: String,
        /// Remote port.
        port: u16,
    },
    /// A serial device at a baud rate.
    Serial {
        /// Device path, e.g. `/dev/ttyACM0`.
        device: String,
        /// Baud rate, e.g. 57600 or 921600.
        baud: u32,
    },
}

/// Why an address string is not a link address.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AddressError {
    /// The string has no `SCHEME:` prefix.
    #[error(
        "MAVLink address `{0}` has no scheme: write udpin:HOST:PORT, udpout:HOST:PORT or serial:DEVICE:BAUD"
    )]
    NoScheme(String),
    /// The scheme is not one of ours.
    #[error("MAVLink address `{address}`: unknown scheme `{scheme}` (use udpin, udpout or serial)")]
    UnknownScheme {
        /// The whole address.
        address: String,
        /// The scheme given.
        scheme: String,
    },
    /// A UDP address lacks `:PORT`, or a serial address lacks `:BAUD`.
    #[error("MAVLink address `{address}`: expected {expected}")]
    Incomplete {
        /// The whole address.
        address: String,
        /// The form expected.
        expected: &'static str,
    },
    /// The host (UDP) or device (serial) is empty.
    #[error("MAVLink address `{0}`: the host or device is empty")]
    EmptyHost(String),
    /// The port is not a number from 0 to 65535 (1 to 65535 for `udpout`).
    #[error("MAVLink address `{address}`: port `{port}` is not a number from {min} to 65535")]
    BadPort {
        /// The whole address.
        address: String,
        /// The port given.
        port: String,
        /// The least port allowed.
        min: u16,
    },
    /// The baud rate is not a positive number.
    #[error("MAVLink address `{address}`: baud rate `{baud}` is not a positive whole number")]
    BadBaud {
        /// The whole address.
        address: String,
        /// The baud rate given.
        baud: String,
    },
}

impl FromStr for LinkAddress {
    type Err = AddressError;

    fn from_str(address: &str) -> Result<Self, AddressError> {
        let owned = || address.to_string();
        let (scheme, rest) = address
            .trim()
            .split_once(':')
            .ok_or_else(|| AddressError::NoScheme(owned()))?;
        let rest = rest.strip_prefix("//").unwrap_or(rest);
        match scheme {
            "udpin" | "udpout" => {
                let expected = if scheme == "udpin" {
                    "udpin:HOST:PORT, e.g. udpin:0.0.0.0:14540"
                } else {
                    "udpout:HOST:PORT, e.g. udpout:192.168.1.10:14550"
                };
                let (host, port) = rest.rsplit_once(':').ok_or(AddressError::Incomplete {
                    address: owned(),
                    expected,
                })?;
                let host = host.trim_start_matches('[').trim_end_matches(']');
                if host.is_empty() {
                    return Err(AddressError::EmptyHost(owned()));
                }
                let min = if scheme == "udpout" { 1 } else { 0 };
                let port_num = port
                    .parse::<u16>()
                    .ok()
                    .filter(|p| *p >= min)
                    .ok_or_else(|| AddressError::BadPort {
                        address: owned(),
                        port: port.to_string(),
                        min,
                    })?;
                let host = host.to_string();
                Ok(if scheme == "udpin" {
                    Self::UdpIn {
                        host,
                        port: port_num,
                    }
                } else {
                    Self::UdpOut {
                        host,
                        port: port_num,
                    }
                })
            }
            "serial" => {
                let (device, baud) = rest.rsplit_once(':').ok_or(AddressError::Incomplete {
                    address: owned(),
                    expected: "serial:DEVICE:BAUD, e.g. serial:/dev/ttyACM0:57600",
                })?;
                if device.is_empty() {
                    return Err(AddressError::EmptyHost(owned()));
                }
                let baud_num = baud.parse::<u32>().ok().filter(|b| *b > 0).ok_or_else(|| {
                    AddressError::BadBaud {
                        address: owned(),
                        baud: baud.to_string(),
                    }
                })?;
                Ok(Self::Serial {
                    device: device.to_string(),
                    baud: baud_num,
                })
            }
            other => Err(AddressError::UnknownScheme {
                address: owned(),
                scheme: other.to_string(),
            }),
        }
    }
}

impl LinkAddress {
    /// `host:port` for the socket calls (IPv6 hosts in brackets); `None` for serial.
    pub fn socket_target(&self) -> Option<String> {
        match self {
            Self::UdpIn { host, port } | Self::UdpOut { host, port } => {
                Some(if host.contains(':') {
                    format!("[{host}]:{port}")
                } else {
                    format!("{host}:{port}")
                })
            }
            Self::Serial { .. } => None,
        }
    }
}

impl fmt::Display for LinkAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UdpIn { .. } => write!(f, "udpin:{}", self.socket_target().unwrap_or_default()),
            Self::UdpOut { .. } => write!(f, "udpout:{}", self.socket_target().unwrap_or_default()),
            Self::Serial { device, baud } => write!(f, "serial:{device}:{baud}"),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    fn parse(s: &str) -> Result<LinkAddress, AddressError> {
        s.parse()
    }

    #[test]
    fn the_three_forms_parse() {
        assert_eq!(
            parse("udpin:0.0.0.0:14540").unwrap(),
            LinkAddress::UdpIn {
                host: "0.0.0.0".into(),
                port: 14540
            }
        );
        assert_eq!(
            parse("udpout:px4.local:14580").unwrap(),
            LinkAddress::UdpOut {
                host: "px4.local".into(),
                port: 14580
            }
        );
        assert_eq!(
            parse("serial:/dev/ttyACM0:57600").unwrap(),
            LinkAddress::Serial {
                device: "/dev/ttyACM0".into(),
                baud: 57600
            }
        );
        // MAVSDK's spelling and IPv6.
        assert_eq!(
            parse("udpin://[::]:14540").unwrap(),
            LinkAddress::UdpIn {
                host: "::".into(),
                port: 14540
            }
        );
        assert_eq!(
            parse("udpin://[::]:14540").unwrap().to_string(),
            "udpin:[::]:14540"
        );
        assert_eq!(
            parse("serial:/dev/ttyUSB0:921600").unwrap().to_string(),
            "serial:/dev/ttyUSB0:921600"
        );
    }

    #[test]
    fn bad_addresses_say_what_is_wrong() {
        let cases: &[(&str, &str)] = &[
            ("", "has no scheme"),
            ("localhost", "has no scheme"),
            ("tcp:1.2.3.4:5", "unknown scheme `tcp`"),
            ("udpin:14540", "expected udpin:HOST:PORT"),
            ("udpin::14540", "host or device is empty"),
            ("udpout:1.2.3.4:0", "port `0` is not a number from 1"),
            ("udpin:0.0.0.0:70000", "port `70000`"),
            ("udpin:0.0.0.0:x", "port `x`"),
            ("serial:/dev/ttyACM0", "expected serial:DEVICE:BAUD"),
            ("serial:/dev/ttyACM0:fast", "baud rate `fast`"),
            ("serial:/dev/ttyACM0:0", "baud rate `0`"),
            ("serial::57600", "host or device is empty"),
        ];
        for (s, want) in cases {
            let e = parse(s).unwrap_err().to_string();
            assert!(e.contains(want), "{s:?}: {e}");
        }
    }

    #[test]
    fn udpin_may_ask_for_any_free_port() {
        assert!(matches!(
            parse("udpin:127.0.0.1:0").unwrap(),
            LinkAddress::UdpIn { port: 0, .. }
        ));
    }
}
