//! The link: an [`OffboardMachine`] around a real MAVLink 2 connection (UDP or serial) and a
//! monotonic clock. Synchronous and single-threaded: call [`MavlinkLink::update`] often (every
//! 10 to 50 ms); each call reads what has arrived (at most [`MAX_MESSAGES_PER_UPDATE`]), runs
//! the machine and sends what it says.

use crate::address::{AddressError, LinkAddress};
use crate::config::{ConfigError, LinkConfig};
use crate::machine::OffboardMachine;
use crate::state::{AutopilotStatus, Estimate, MachineCounters, State, Transition};
use mavlink::dialects::common::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{
    Connectable, MavConnection, MavHeader, MavlinkVersion, SerialConfig, UdpConfig, UdpMode,
};
use scoutflow_msg::BodyVelocity;
use std::io;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

/// The most messages one [`MavlinkLink::update`] reads; the rest wait in the operating system's
/// (bounded) socket or serial buffer for the next call.
pub const MAX_MESSAGES_PER_UPDATE: usize = 256;

/// Why a link could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The address string is malformed.
    #[error(transparent)]
    Address(#[from] AddressError),
    /// The configuration cannot work.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A UDP host name did not resolve.
    #[error("MAVLink address {address}: cannot resolve the host: {source}")]
    Resolve {
        /// The address.
        address: LinkAddress,
        /// The resolver's error.
        source: io::Error,
    },
    /// The UDP socket could not be bound or connected (port in use, address not local).
    #[error("MAVLink address {address}: cannot open the UDP socket: {source}")]
    Udp {
        /// The address.
        address: LinkAddress,
        /// The socket error.
        source: io::Error,
    },
    /// The serial device could not be opened (missing, busy, no permission: the `dialout` group).
    #[error("MAVLink address {address}: cannot open the serial device: {source}")]
    Serial {
        /// The address.
        address: LinkAddress,
        /// The device error.
        source: io::Error,
    },
}

/// Why an open link stopped working.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The serial device closed (unplugged) or failed.
    #[error("MAVLink link {address} failed: {source}")]
    Io {
        /// The address.
        address: LinkAddress,
        /// The error.
        source: io::Error,
    },
}

/// Counters of the link's traffic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStats {
    /// Messages decoded.
    pub received: u64,
    /// Frames with a valid checksum that did not decode (bad enum values and the like); frames
    /// with a bad checksum or an unknown id are skipped by the decoder without a count.
    pub bad_frames: u64,
    /// Read errors that were not fatal (an empty datagram, a refused UDP peer).
    pub read_errors: u64,
    /// Messages sent.
    pub sent: u64,
    /// Messages not sent because a `udpin` link has heard no peer yet.
    pub unsent_no_peer: u64,
    /// Send errors.
    pub send_errors: u64,
    /// Updates that stopped reading at [`MAX_MESSAGES_PER_UPDATE`].
    pub read_limit_hits: u64,
}

/// A MAVLink 2 link to one PX4 autopilot.
pub struct MavlinkLink {
    conn: mavlink::Connection<MavMessage>,
    address: LinkAddress,
    local_addr: Option<SocketAddr>,
    header: MavHeader,
    machine: OffboardMachine,
    clock: Instant,
    stats: LinkStats,
}

impl MavlinkLink {
    /// Opens `address` (`udpin:HOST:PORT`, `udpout:HOST:PORT`, `serial:DEVICE:BAUD`).
    pub fn open(address: &str, config: LinkConfig) -> Result<Self, OpenError> {
        Self::open_address(address.parse()?, config)
    }

    /// Opens a parsed address.
    pub fn open_address(address: LinkAddress, config: LinkConfig) -> Result<Self, OpenError> {
        config.check()?;
        let (conn, local_addr) = connect(&address)?;
        let mut conn = conn;
        conn.set_protocol_version(MavlinkVersion::V2);
        conn.set_allow_recv_any_version(true);
        tracing::info!(%address, ?local_addr, "MAVLink link open");
        Ok(Self {
            conn,
            address,
            local_addr,
            header: MavHeader {
                system_id: u32::from(config.system_id),
                component_id: config.component_id,
                sequence: 0,
            },
            machine: OffboardMachine::new(config),
            clock: Instant::now(),
            stats: LinkStats::default(),
        })
    }

    /// The address it was opened with.
    pub fn address(&self) -> &LinkAddress {
        &self.address
    }

    /// The local socket address of a UDP link (the port a `udpin:HOST:0` link got).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.local_addr
    }

    /// Seconds since the link opened (its clock).
    pub fn time_s(&self) -> f64 {
        self.clock.elapsed().as_secs_f64()
    }

    /// The planner's setpoint, now (body frame: x forward, y left, yaw rate counter-clockwise).
    /// Call it when a planner setpoint arrives, not on every tick: its age drives the failsafe.
    pub fn set_setpoint(&mut self, vel_in_body: BodyVelocity) {
        let t = self.time_s();
        self.machine.set_setpoint(t, vel_in_body);
    }

    /// Ask to fly: take over an airborne, armed vehicle in an allowed mode, or take off first
    /// where the configuration allows it ([`OffboardMachine::engage`]).
    pub fn engage(&mut self) {
        self.machine.engage();
    }

    /// Ask for the autopilot's hold mode now.
    pub fn request_hold(&mut self) {
        let t = self.time_s();
        self.machine.request_hold(t);
    }

    /// Reads what arrived, advances the protocol, sends what is due.
    pub fn update(&mut self) -> Result<(), LinkError> {
        let now = self.time_s();
        let serial = matches!(self.address, LinkAddress::Serial { .. });
        let mut read = 0;
        loop {
            if read == MAX_MESSAGES_PER_UPDATE {
                self.stats.read_limit_hits += 1;
                break;
            }
            match self.conn.try_recv() {
                Ok((header, msg)) => {
                    read += 1;
                    self.stats.received += 1;
                    self.machine.on_message(now, &header, &msg);
                }
                Err(MessageReadError::Parse(e)) => {
                    read += 1;
                    self.stats.bad_frames += 1;
                    tracing::debug!(error = %e, "MAVLink frame dropped");
                }
                Err(MessageReadError::Io(e)) => match e.kind() {
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => break,
                    _ if serial => {
                        return Err(LinkError::Io {
                            address: self.address.clone(),
                            source: e,
                        });
                    }
                    kind => {
                        self.stats.read_errors += 1;
                        tracing::debug!(?kind, "MAVLink read error");
                        if kind != io::ErrorKind::UnexpectedEof {
                            break;
                        }
                    }
                },
            }
        }
        for msg in self.machine.poll(now) {
            match self.conn.send(&self.header, &msg) {
                Ok(0) => self.stats.unsent_no_peer += 1,
                Ok(_) => self.stats.sent += 1,
                Err(e) => {
                    self.stats.send_errors += 1;
                    tracing::debug!(error = %e, "MAVLink send failed");
                }
            }
        }
        Ok(())
    }

    /// Updates every `period` for `duration`.
    pub fn spin(&mut self, duration: Duration, period: Duration) -> Result<(), LinkError> {
        let end = Instant::now() + duration;
        loop {
            self.update()?;
            let now = Instant::now();
            if now >= end {
                return Ok(());
            }
            std::thread::sleep(period.min(end - now));
        }
    }

    /// Updates every 10 ms until `done` holds (true) or `timeout` passes (false).
    pub fn wait_for(
        &mut self,
        timeout: Duration,
        mut done: impl FnMut(&Self) -> bool,
    ) -> Result<bool, LinkError> {
        let end = Instant::now() + timeout;
        loop {
            self.update()?;
            if done(self) {
                return Ok(true);
            }
            if Instant::now() >= end {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Whether the autopilot, once heard, has gone quiet for `failsafe.link_timeout_s`.
    pub fn link_quiet(&self) -> bool {
        self.machine.link_quiet(self.time_s())
    }

    /// The protocol state.
    pub fn state(&self) -> State {
        self.machine.state()
    }

    /// The autopilot, once heard.
    pub fn autopilot(&self) -> Option<&AutopilotStatus> {
        self.machine.autopilot()
    }

    /// The latest pose and velocity in Scoutflow's frames.
    pub fn estimate(&self) -> Option<&Estimate> {
        self.machine.estimate()
    }

    /// The state transitions since the last call.
    pub fn take_transitions(&mut self) -> Vec<Transition> {
        self.machine.take_transitions()
    }

    /// Traffic counters.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The protocol machine's counters.
    pub fn counters(&self) -> MachineCounters {
        self.machine.counters()
    }

    /// The protocol machine.
    pub fn machine(&self) -> &OffboardMachine {
        &self.machine
    }
}

/// The connection for an address, and its local socket address for UDP.
fn connect(
    address: &LinkAddress,
) -> Result<(mavlink::Connection<MavMessage>, Option<SocketAddr>), OpenError> {
    let udp = |source| OpenError::Udp {
        address: address.clone(),
        source,
    };
    match address {
        LinkAddress::UdpIn { .. } | LinkAddress::UdpOut { .. } => {
            let target = address.socket_target().unwrap_or_default();
            let remote = target
                .to_socket_addrs()
                .and_then(|mut a| {
                    a.next()
                        .ok_or_else(|| io::Error::other("the host has no address"))
                })
                .map_err(|source| OpenError::Resolve {
                    address: address.clone(),
                    source,
                })?;
            let (socket, mode) = if let LinkAddress::UdpIn { .. } = address {
                (UdpSocket::bind(remote).map_err(udp)?, UdpMode::Udpin)
            } else {
                let any: SocketAddr = if remote.is_ipv4() {
                    ([0, 0, 0, 0], 0).into()
                } else {
                    ([0u16; 8], 0).into()
                };
                let s = UdpSocket::bind(any).map_err(udp)?;
                s.connect(remote).map_err(udp)?;
                (s, UdpMode::Udpout)
            };
            let local = socket.local_addr().map_err(udp)?;
            let conn = UdpConfig::from_socket(socket, mode)
                .and_then(|c| c.connect::<MavMessage>())
                .map_err(udp)?;
            Ok((conn, Some(local)))
        }
        LinkAddress::Serial { device, baud } => {
            let conn = SerialConfig::new(device.clone(), *baud)
                .connect::<MavMessage>()
                .map_err(|source| OpenError::Serial {
                    address: address.clone(),
                    source,
                })?;
            Ok((conn, None))
        }
    }
}
