//! The receive path: bytes from a link → checked MAVLink frames → messages,
//! with a counter for everything that is not a good message.
//!
//! Framing follows the MAVLink serialization spec: a start byte (0xFD for
//! MAVLink 2, 0xFE for MAVLink 1), the header, the payload (MAVLink 2
//! truncates trailing zero bytes; they are restored before decoding), the
//! CRC-16/MCRF4XX of everything after the start byte plus the message's
//! CRC_EXTRA seed, and for signed MAVLink 2 frames a 13-byte signature
//! (counted, not verified). A start byte whose frame fails its CRC costs one
//! byte: the scan resumes right after it, so a good frame hidden behind a
//! false start is still found.
//!
//! Counters obey `bytes = garbage_bytes + frame_bytes + pending` at every
//! moment (`pending` = bytes buffered for a frame not yet complete), which
//! the property tests check on random and mutated streams.

use std::collections::HashMap;

use mavlink::dialects::common::MavMessage;
use mavlink::{MavlinkVersion, Message};
use serde::Serialize;

/// Start byte of a MAVLink 2 frame.
pub const STX_V2: u8 = 0xFD;
/// Start byte of a MAVLink 1 frame.
pub const STX_V1: u8 = 0xFE;
/// Header length of a MAVLink 2 frame, start byte included.
const HEADER_V2: usize = 10;
/// Header length of a MAVLink 1 frame, start byte included.
const HEADER_V1: usize = 6;
/// Signature length of a signed MAVLink 2 frame.
const SIGNATURE: usize = 13;
/// Incompatibility flag: the frame is signed.
const IFLAG_SIGNED: u8 = 0x01;

/// What the receive path counted. Every byte ends up in exactly one of
/// `garbage_bytes`, `frame_bytes` or the pending buffer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RxStats {
    /// Bytes fed in.
    pub bytes: u64,
    /// Bytes outside any accepted frame: noise between frames, false start
    /// bytes, frames cut off at a datagram's end.
    pub garbage_bytes: u64,
    /// Bytes of accepted frames (good, undecodable or of unknown id).
    pub frame_bytes: u64,
    /// Frames with a good CRC decoded into a message.
    pub messages: u64,
    /// Start bytes whose frame failed its CRC.
    pub crc_errors: u64,
    /// Frames of a message id this dialect does not know (CRC unchecked:
    /// its CRC_EXTRA is unknown); skipped whole.
    pub unknown_messages: u64,
    /// Frames with a good CRC whose payload does not decode (an invalid
    /// enum value).
    pub decode_errors: u64,
    /// Frames cut off by the end of a datagram.
    pub truncated: u64,
    /// MAVLink 2 frames with unsupported incompatibility flags.
    pub bad_flags: u64,
    /// Signed MAVLink 2 frames (accepted; the signature is not checked).
    pub signed: u64,
    /// MAVLink 1 frames decoded.
    pub v1_messages: u64,
    /// Sequence numbers skipped by a sender (sum of the gaps).
    pub sequence_lost: u64,
    /// Frames that repeated the sender's previous sequence number.
    pub sequence_repeated: u64,
}

/// A decoded message with its header.
#[derive(Clone, Debug, PartialEq)]
pub struct Received {
    /// Sender system id.
    pub system_id: u8,
    /// Sender component id.
    pub component_id: u8,
    /// Sender's sequence number.
    pub sequence: u8,
    /// Protocol version of the frame.
    pub version: MavlinkVersion,
    /// The message.
    pub message: MavMessage,
}

/// The receive-path state: a buffer for a frame in progress, the counters
/// and the last sequence number of each sender.
#[derive(Debug, Default)]
pub struct Receiver {
    buf: Vec<u8>,
    stats: RxStats,
    last_sequence: HashMap<(u8, u8), u8>,
}

/// Result of looking at the bytes from a start byte on.
enum Scan {
    /// Not enough bytes yet.
    Incomplete,
    /// Not a frame: skip the start byte.
    Reject { crc: bool, flags: bool },
    /// A frame of `len` bytes.
    Frame { len: usize, outcome: Outcome },
}

enum Outcome {
    Message(Box<Received>),
    Unknown,
    Undecodable,
}

impl Receiver {
    /// A receiver with empty counters.
    pub fn new() -> Self {
        Self::default()
    }

    /// The counters so far.
    pub fn stats(&self) -> &RxStats {
        &self.stats
    }

    /// Bytes buffered for a frame not yet complete.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Feeds bytes of a stream (TCP, serial): a frame may continue in the
    /// next call. Decoded messages are appended to `out`.
    pub fn push_stream(&mut self, bytes: &[u8], out: &mut Vec<Received>) {
        self.stats.bytes += bytes.len() as u64;
        self.buf.extend_from_slice(bytes);
        self.drain(out, false);
    }

    /// Feeds one datagram (UDP): a frame cut off at its end is counted as
    /// truncated and dropped.
    pub fn push_datagram(&mut self, bytes: &[u8], out: &mut Vec<Received>) {
        self.stats.bytes += bytes.len() as u64;
        self.buf.extend_from_slice(bytes);
        self.drain(out, true);
    }

    fn drain(&mut self, out: &mut Vec<Received>, end_of_datagram: bool) {
        let mut i = 0;
        while i < self.buf.len() {
            let Some(start) = self.buf[i..]
                .iter()
                .position(|&b| b == STX_V2 || b == STX_V1)
            else {
                self.stats.garbage_bytes += (self.buf.len() - i) as u64;
                i = self.buf.len();
                break;
            };
            self.stats.garbage_bytes += start as u64;
            i += start;
            match scan(&self.buf[i..]) {
                Scan::Incomplete => break,
                Scan::Reject { crc, flags } => {
                    self.stats.crc_errors += u64::from(crc);
                    self.stats.bad_flags += u64::from(flags);
                    self.stats.garbage_bytes += 1;
                    i += 1;
                }
                Scan::Frame { len, outcome } => {
                    self.stats.frame_bytes += len as u64;
                    if self.buf[i] == STX_V2 && self.buf[i + 2] & IFLAG_SIGNED != 0 {
                        self.stats.signed += 1;
                    }
                    i += len;
                    match outcome {
                        Outcome::Unknown => self.stats.unknown_messages += 1,
                        Outcome::Undecodable => self.stats.decode_errors += 1,
                        Outcome::Message(m) => {
                            self.stats.messages += 1;
                            if m.version == MavlinkVersion::V1 {
                                self.stats.v1_messages += 1;
                            }
                            self.track_sequence(&m);
                            out.push(*m);
                        }
                    }
                }
            }
        }
        self.buf.drain(..i);
        if end_of_datagram && !self.buf.is_empty() {
            self.stats.truncated += 1;
            self.stats.garbage_bytes += self.buf.len() as u64;
            self.buf.clear();
        }
    }

    fn track_sequence(&mut self, m: &Received) {
        let key = (m.system_id, m.component_id);
        if let Some(last) = self.last_sequence.insert(key, m.sequence) {
            let gap = m.sequence.wrapping_sub(last);
            if gap == 0 {
                self.stats.sequence_repeated += 1;
            } else {
                self.stats.sequence_lost += u64::from(gap - 1);
            }
        }
    }
}

/// Looks at a frame candidate starting with a start byte.
fn scan(b: &[u8]) -> Scan {
    let v2 = b[0] == STX_V2;
    let header = if v2 { HEADER_V2 } else { HEADER_V1 };
    if b.len() < header {
        return Scan::Incomplete;
    }
    let payload_len = usize::from(b[1]);
    let (flags, seq, sys, comp, id) = if v2 {
        (
            b[2],
            b[4],
            b[5],
            b[6],
            u32::from_le_bytes([b[7], b[8], b[9], 0]),
        )
    } else {
        (0, b[2], b[3], b[4], u32::from(b[5]))
    };
    if flags & !IFLAG_SIGNED != 0 {
        return Scan::Reject {
            crc: false,
            flags: true,
        };
    }
    let signature = if flags & IFLAG_SIGNED != 0 {
        SIGNATURE
    } else {
        0
    };
    let len = header + payload_len + 2 + signature;
    if b.len() < len {
        return Scan::Incomplete;
    }
    if MavMessage::default_message_from_id(id).is_none() {
        return Scan::Frame {
            len,
            outcome: Outcome::Unknown,
        };
    }
    let crc_at = header + payload_len;
    let crc = u16::from_le_bytes([b[crc_at], b[crc_at + 1]]);
    if mavlink::calculate_crc(&b[1..crc_at], MavMessage::extra_crc(id)) != crc {
        return Scan::Reject {
            crc: true,
            flags: false,
        };
    }
    let version = if v2 {
        MavlinkVersion::V2
    } else {
        MavlinkVersion::V1
    };
    let outcome = match MavMessage::parse(version, id, &b[header..crc_at]) {
        Ok(message) => Outcome::Message(Box::new(Received {
            system_id: sys,
            component_id: comp,
            sequence: seq,
            version,
            message,
        })),
        Err(_) => Outcome::Undecodable,
    };
    Scan::Frame { len, outcome }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::Encoder;
    use mavlink::dialects::common::{HEARTBEAT_DATA, MavMessage};

    fn heartbeat_frame(enc: &mut Encoder) -> Vec<u8> {
        enc.encode(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()))
    }

    #[test]
    fn a_good_frame_split_anywhere_in_a_stream_decodes_once() {
        let mut enc = Encoder::new(1, 1);
        let frame = heartbeat_frame(&mut enc);
        for cut in 0..=frame.len() {
            let mut rx = Receiver::new();
            let mut out = Vec::new();
            rx.push_stream(&frame[..cut], &mut out);
            rx.push_stream(&frame[cut..], &mut out);
            assert_eq!(out.len(), 1, "cut at {cut}");
            assert_eq!(rx.stats().frame_bytes, frame.len() as u64);
            assert_eq!(rx.stats().garbage_bytes, 0);
        }
    }

    #[test]
    fn a_flipped_bit_is_a_crc_error_and_the_next_frame_still_decodes() {
        let mut enc = Encoder::new(1, 1);
        let mut bad = heartbeat_frame(&mut enc);
        bad[12] ^= 0x10;
        let good = heartbeat_frame(&mut enc);
        let mut rx = Receiver::new();
        let mut out = Vec::new();
        rx.push_stream(&[bad.clone(), good.clone()].concat(), &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].sequence, 1);
        let s = rx.stats();
        assert_eq!(s.crc_errors, 1);
        assert_eq!(s.garbage_bytes, bad.len() as u64);
        assert_eq!(s.frame_bytes, good.len() as u64);
    }

    #[test]
    fn a_frame_cut_by_the_datagram_end_is_counted_truncated() {
        let mut enc = Encoder::new(1, 1);
        let frame = heartbeat_frame(&mut enc);
        let mut rx = Receiver::new();
        let mut out = Vec::new();
        rx.push_datagram(&frame[..frame.len() - 3], &mut out);
        rx.push_datagram(&frame[frame.len() - 3..], &mut out);
        assert!(out.is_empty());
        assert_eq!(rx.stats().truncated, 1);
        assert_eq!(rx.stats().garbage_bytes, frame.len() as u64);
        assert_eq!(rx.pending(), 0);
    }

    #[test]
    fn unknown_ids_are_skipped_whole_and_sequence_gaps_counted() {
        let mut enc = Encoder::new(7, 9);
        // A MAVLink 2 frame of id 0xABCDEF (no such message): 3-byte payload.
        let unknown = [
            STX_V2, 3, 0, 0, 0, 7, 9, 0xEF, 0xCD, 0xAB, 1, 2, 3, 0x55, 0xAA,
        ];
        let a = heartbeat_frame(&mut enc); // seq 0
        let _skipped = heartbeat_frame(&mut enc); // seq 1, never delivered
        let _skipped2 = heartbeat_frame(&mut enc); // seq 2
        let b = heartbeat_frame(&mut enc); // seq 3
        let mut rx = Receiver::new();
        let mut out = Vec::new();
        rx.push_stream(&[&a[..], &unknown, &b, &b].concat(), &mut out);
        assert_eq!(out.len(), 3);
        let s = rx.stats();
        assert_eq!(s.unknown_messages, 1);
        assert_eq!(s.sequence_lost, 2);
        assert_eq!(s.sequence_repeated, 1);
        assert_eq!(s.bytes, s.garbage_bytes + s.frame_bytes);
    }

    #[test]
    fn mavlink1_frames_decode() {
        let mut bytes = Vec::new();
        let header = mavlink::MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 5,
        };
        mavlink::write_v1_msg(
            &mut bytes,
            header,
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
        )
        .unwrap();
        let mut rx = Receiver::new();
        let mut out = Vec::new();
        rx.push_datagram(&bytes, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].version, MavlinkVersion::V1);
        assert_eq!(rx.stats().v1_messages, 1);
    }
}
