//! Live hand poses over UDP: JSON lines (see [`wire`](crate::human::wire)), one or more per
//! datagram, from a tracking PC (SteamVR, libsurvive or a ROS 2 bridge).
//!
//! The socket is non-blocking: each tick drains what has arrived and returns. A datagram's
//! arrival time is the episode time of the tick that read it, so staleness is measured on the
//! cell's clock, whatever the sender's clock says. The sender's `t` is used only for speeds.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};

use crate::human::calibration::TrackingConfig;
use crate::human::guard::PoseGuard;
use crate::human::wire;
use crate::human::{HandSource, HandState, SourceError, Unknown};

/// At most this many datagrams are read in one tick, so that a flood cannot stall the
/// control loop; the rest wait for the next tick.
const MAX_DATAGRAMS_PER_TICK: usize = 64;

pub struct LiveSource {
    socket: UdpSocket,
    origin: String,
    config: TrackingConfig,
    guard: PoseGuard,
    buffer: Vec<u8>,
    notes: Vec<String>,
    /// Datagrams read, and lines that were not poses.
    pub datagrams: u64,
    pub malformed: u64,
}

impl LiveSource {
    /// Listens on `address` (for example `127.0.0.1:9870`, or `0.0.0.0:9870` for a tracking PC
    /// on the network).
    pub fn bind(address: &str, config: TrackingConfig) -> Result<Self, SourceError> {
        let origin = format!("udp://{address}");
        let socket = UdpSocket::bind(address)
            .map_err(|e| SourceError::new(&origin, None, format!("cannot listen: {e}")))?;
        socket.set_nonblocking(true).map_err(|e| {
            SourceError::new(&origin, None, format!("cannot make it non-blocking: {e}"))
        })?;
        let guard = PoseGuard::new(config.guard.clone());
        Ok(LiveSource {
            socket,
            origin,
            config,
            guard,
            buffer: vec![0; 65_536],
            notes: Vec::new(),
            datagrams: 0,
            malformed: 0,
        })
    }

    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    fn take_line(&mut self, t: f64, line: &str) {
        match wire::parse_json_line(line) {
            Ok(sample) => {
                let palm = sample.pose.map(|p| self.config.calibration.palm(&p));
                self.guard.offer(t, sample.t, palm);
            }
            Err(why) => {
                self.malformed += 1;
                self.notes.push(format!(
                    "{} datagram {}: {why}",
                    self.origin, self.datagrams
                ));
                // A line we cannot read still means the stream is not telling us where the
                // hand is now.
                let why = if why.contains("NaN") {
                    Unknown::NonFinite
                } else {
                    Unknown::Malformed(why)
                };
                self.guard.offer(t, f64::NAN, Err(why));
            }
        }
    }
}

impl HandSource for LiveSource {
    fn sample(&mut self, t: f64) -> HandState {
        for _ in 0..MAX_DATAGRAMS_PER_TICK {
            match self.socket.recv_from(&mut self.buffer) {
                Ok((n, _from)) => {
                    self.datagrams += 1;
                    let text = String::from_utf8_lossy(&self.buffer[..n]).into_owned();
                    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
                        self.take_line(t, line);
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => {
                    self.notes
                        .push(format!("{}: receive failed: {e}", self.origin));
                    break;
                }
            }
        }
        self.guard.state(t)
    }

    fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(t: f64, x: f64) -> String {
        format!(r#"{{"t":{t},"position":[{x},0,0.3],"quaternion":[0,0,0,1]}}"#)
    }

    /// Waits (briefly, in wall time) until the datagrams sent so far are readable: loopback
    /// delivery is fast but not instantaneous.
    fn settle() {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }

    #[test]
    fn loopback_poses_then_silence_then_nan_then_poses_again() {
        let mut live = LiveSource::bind("127.0.0.1:0", TrackingConfig::default()).expect("binds");
        let to = live.local_addr().expect("an address");
        let sender = UdpSocket::bind("127.0.0.1:0").expect("binds");
        assert_eq!(live.sample(0.0), HandState::Unknown(Unknown::NoData));

        sender
            .send_to(line(5.0, 0.5).as_bytes(), to)
            .expect("sends");
        settle();
        let known = live.sample(0.001);
        assert_eq!(known.pose().map(|p| p.translation.x), Some(0.5));
        // The sender stops: 100 ms later the pose is stale, one tick after that unknown.
        assert!(live.sample(0.101).is_known());
        assert!(matches!(
            live.sample(0.102),
            HandState::Unknown(Unknown::Stale { .. })
        ));

        sender
            .send_to(
                br#"{"t":5.2,"position":[NaN,0,0.3],"quaternion":[0,0,0,1]}"#,
                to,
            )
            .expect("sends");
        settle();
        assert_eq!(live.sample(0.2), HandState::Unknown(Unknown::NonFinite));
        assert_eq!(live.take_notes().len(), 1);

        // Two lines in one datagram: the newest counts.
        let both = format!("{}\n{}\n", line(5.3, 0.5), line(5.31, 0.51));
        sender.send_to(both.as_bytes(), to).expect("sends");
        settle();
        let back = live.sample(0.3);
        assert_eq!(back.pose().map(|p| p.translation.x), Some(0.51));
    }
}
