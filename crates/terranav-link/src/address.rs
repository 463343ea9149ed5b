//! Connection strings in the usual MAVLink form (MAVProxy, pymavlink,
//! MAVSDK): `udpin:HOST:PORT`, `udpout:HOST:PORT`, `tcpout:HOST:PORT`,
//! `tcpin:HOST:PORT`, `serial:DEVICE:BAUD`.

use std::fmt;
use std::net::{SocketAddr, ToSocketAddrs};

use terranav::{Error, Result};

/// Where the autopilot is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Address {
    /// Listen on a local UDP port; reply to whoever sent the last datagram
    /// (the autopilot or a router such as mavlink-router sends first).
    UdpIn(SocketAddr),
    /// Send to a remote UDP port from an ephemeral local one; the socket is
    /// re-created when sending fails.
    UdpOut(String),
    /// Connect to a TCP server (SITL listens on 5760); reconnects when the
    /// connection drops.
    TcpOut(String),
    /// Accept one TCP client at a time on a local port.
    TcpIn(SocketAddr),
    /// A serial port (pure-Rust termios, no libudev) at a baud rate.
    Serial {
        /// Device path, e.g. `/dev/ttyS0`.
        device: String,
        /// Baud rate, e.g. 921600.
        baud: u32,
    },
}

impl Address {
    /// Parses a connection string.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (field `mavlink`) naming the string, for
    /// an unknown scheme, a missing or non-numeric port or baud rate, or an
    /// `…in` host that is not a local IP address.
    ///
    /// # Examples
    /// ```
    /// use terranav_link::Address;
    /// let a = Address::parse("serial:/dev/ttyS0:921600").unwrap();
    /// assert_eq!(a, Address::Serial { device: "/dev/ttyS0".into(), baud: 921600 });
    /// assert!(Address::parse("udp:1.2.3.4").is_err());
    /// ```
    pub fn parse(text: &str) -> Result<Address> {
        let bad = |reason: &str| Error::invalid("mavlink", text, reason);
        let (scheme, rest) = text
            .split_once(':')
            .ok_or_else(|| bad("expected SCHEME:HOST:PORT or serial:DEVICE:BAUD"))?;
        let (head, tail) = rest
            .rsplit_once(':')
            .ok_or_else(|| bad("missing the port (or baud rate) after the last ':'"))?;
        if head.is_empty() {
            return Err(bad("missing the host (or device)"));
        }
        let number = |what: &str| -> Result<u32> {
            tail.parse::<u32>()
                .ok()
                .filter(|&n| n > 0)
                .ok_or_else(|| bad(&format!("{what} {tail:?} is not a positive integer")))
        };
        let local = |port: u32| -> Result<SocketAddr> {
            let port = u16::try_from(port).map_err(|_| bad("port above 65535"))?;
            let host = head.trim_start_matches('[').trim_end_matches(']');
            let ip: std::net::IpAddr = host
                .parse()
                .map_err(|_| bad(&format!("{host:?} is not a local IP address to listen on")))?;
            Ok(SocketAddr::new(ip, port))
        };
        let remote = |port: u32| -> Result<String> {
            u16::try_from(port).map_err(|_| bad("port above 65535"))?;
            Ok(format!("{head}:{port}"))
        };
        match scheme {
            "udpin" => Ok(Address::UdpIn(local(number("port")?)?)),
            "udpout" => Ok(Address::UdpOut(remote(number("port")?)?)),
            "tcpout" => Ok(Address::TcpOut(remote(number("port")?)?)),
            "tcpin" => Ok(Address::TcpIn(local(number("port")?)?)),
            "serial" => Ok(Address::Serial {
                device: head.to_string(),
                baud: number("baud rate")?,
            }),
            other => Err(bad(&format!(
                "unknown scheme {other:?}: expected udpin, udpout, tcpout, tcpin or serial"
            ))),
        }
    }

    /// `true` for the transports whose reads are whole datagrams (UDP): a
    /// frame cut at a datagram's end is dropped, not completed by the next.
    pub fn is_datagram(&self) -> bool {
        matches!(self, Address::UdpIn(_) | Address::UdpOut(_))
    }
}

/// Resolves `host:port` to its first socket address.
pub(crate) fn resolve(text: &str) -> std::io::Result<SocketAddr> {
    text.to_socket_addrs()?.next().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!("{text} resolves to no address"),
        )
    })
}

impl fmt::Display for Address {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Address::UdpIn(a) => write!(f, "udpin:{a}"),
            Address::UdpOut(a) => write!(f, "udpout:{a}"),
            Address::TcpOut(a) => write!(f, "tcpout:{a}"),
            Address::TcpIn(a) => write!(f, "tcpin:{a}"),
            Address::Serial { device, baud } => write!(f, "serial:{device}:{baud}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scheme_parses_and_prints_back() {
        for text in [
            "udpin:127.0.0.1:14550",
            "udpin:0.0.0.0:14540",
            "udpout:192.168.1.10:14550",
            "udpout:localhost:14550",
            "tcpout:127.0.0.1:5760",
            "tcpin:0.0.0.0:5760",
            "serial:/dev/ttyS0:921600",
            "serial:/dev/serial/by-id/usb-Hex_ProfiCNC_CubeOrange-if00:57600",
        ] {
            let a = Address::parse(text).unwrap();
            assert_eq!(a.to_string(), text);
        }
        assert!(
            Address::parse("udpin:127.0.0.1:14550")
                .unwrap()
                .is_datagram()
        );
        assert!(!Address::parse("tcpout:h:1").unwrap().is_datagram());
    }

    #[test]
    fn bad_strings_are_refused_with_the_string_named() {
        for text in [
            "",
            "udpin",
            "udpin:14550",
            "udpin:127.0.0.1:",
            "udpin:127.0.0.1:port",
            "udpin:127.0.0.1:0",
            "udpin:127.0.0.1:70000",
            "udpin:localhost:14550",
            "tcp:1.2.3.4:5760",
            "serial:/dev/ttyS0:fast",
            "serial::57600",
        ] {
            let e = Address::parse(text).unwrap_err().to_string();
            assert!(e.contains("mavlink") && e.contains(text), "{text}: {e}");
        }
    }
}
