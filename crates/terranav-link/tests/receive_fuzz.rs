//! The receive path on random and mutated byte streams (proptest, a fixed
//! number of cases, so bounded time): never a panic, the byte accounting
//! `bytes = garbage + frame bytes + pending` always holds, the pending
//! buffer stays below one frame, and good frames separated by noise that
//! holds no start byte are all recovered whatever the chunking.

use proptest::prelude::*;
use terranav_link::dialect::{
    ATTITUDE_DATA, DISTANCE_SENSOR_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, MavMessage,
    SYS_STATUS_DATA,
};
use terranav_link::messages::Encoder;
use terranav_link::rx::{Receiver, STX_V1, STX_V2};

/// Largest MAVLink 2 frame: header 10 + payload 255 + CRC 2 + signature 13.
const MAX_FRAME: usize = 280;

fn sample_frames(n: usize, seed: u8) -> Vec<Vec<u8>> {
    let mut enc = Encoder::new(1, 1);
    (0..n)
        .map(|i| {
            let k = (i + usize::from(seed)) % 5;
            let m = match k {
                0 => MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
                1 => MavMessage::ATTITUDE(ATTITUDE_DATA {
                    time_boot_ms: i as u32,
                    roll: 0.01 * i as f32,
                    yaw: 1.0,
                    ..ATTITUDE_DATA::default()
                }),
                2 => MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
                    current_distance: 5000,
                    ..DISTANCE_SENSOR_DATA::default()
                }),
                3 => MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    relative_alt: 50_000,
                    ..GLOBAL_POSITION_INT_DATA::default()
                }),
                _ => MavMessage::SYS_STATUS(SYS_STATUS_DATA::default()),
            };
            enc.encode(&m)
        })
        .collect()
}

fn check_accounting(rx: &Receiver) {
    let s = rx.stats();
    assert_eq!(
        s.bytes,
        s.garbage_bytes + s.frame_bytes + rx.pending() as u64,
        "{s:?}"
    );
    assert!(rx.pending() < MAX_FRAME);
}

/// Splits `bytes` at the given cut points (taken modulo the length).
fn chunks(bytes: &[u8], cuts: &[usize]) -> Vec<Vec<u8>> {
    let mut at: Vec<usize> = cuts
        .iter()
        .map(|c| c % (bytes.len() + 1))
        .chain([0, bytes.len()])
        .collect();
    at.sort_unstable();
    at.dedup();
    at.windows(2).map(|w| bytes[w[0]..w[1]].to_vec()).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_and_are_accounted(
        data in proptest::collection::vec(any::<u8>(), 0..4096),
        cuts in proptest::collection::vec(any::<usize>(), 0..16),
        datagram in any::<bool>(),
    ) {
        let mut rx = Receiver::new();
        let mut out = Vec::new();
        for c in chunks(&data, &cuts) {
            if datagram { rx.push_datagram(&c, &mut out) } else { rx.push_stream(&c, &mut out) }
            check_accounting(&rx);
        }
        let s = rx.stats();
        prop_assert_eq!(s.bytes, data.len() as u64);
        prop_assert_eq!(s.messages, out.len() as u64);
        if datagram { prop_assert_eq!(rx.pending(), 0); }
    }

    #[test]
    fn mutated_streams_never_panic_and_are_accounted(
        seed in any::<u8>(),
        n in 1usize..40,
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..32),
        deletions in proptest::collection::vec(any::<usize>(), 0..8),
        cuts in proptest::collection::vec(any::<usize>(), 0..16),
    ) {
        let mut stream: Vec<u8> = sample_frames(n, seed).concat();
        for (at, x) in &flips {
            let i = at % stream.len();
            stream[i] ^= x;
        }
        for d in &deletions {
            if !stream.is_empty() {
                let i = d % stream.len();
                stream.remove(i);
            }
        }
        let mut rx = Receiver::new();
        let mut out = Vec::new();
        for c in chunks(&stream, &cuts) {
            rx.push_stream(&c, &mut out);
            check_accounting(&rx);
        }
        let s = rx.stats();
        prop_assert!(s.messages <= n as u64 + s.unknown_messages + 1);
        // Without mutations every frame comes through.
        if flips.iter().all(|(_, x)| *x == 0) && deletions.is_empty() {
            prop_assert_eq!(out.len(), n);
            prop_assert_eq!(s.garbage_bytes, 0);
        }
    }

    #[test]
    fn good_frames_between_noise_are_all_recovered(
        seed in any::<u8>(),
        n in 1usize..20,
        noise in proptest::collection::vec(
            proptest::collection::vec(any::<u8>().prop_filter("no start byte", |b| *b != STX_V2 && *b != STX_V1), 0..64),
            20,
        ),
        cuts in proptest::collection::vec(any::<usize>(), 0..16),
    ) {
        let frames = sample_frames(n, seed);
        let mut stream = Vec::new();
        let mut noise_len = 0;
        for (f, z) in frames.iter().zip(&noise) {
            stream.extend_from_slice(z);
            noise_len += z.len();
            stream.extend_from_slice(f);
        }
        let mut rx = Receiver::new();
        let mut out = Vec::new();
        for c in chunks(&stream, &cuts) {
            rx.push_stream(&c, &mut out);
        }
        prop_assert_eq!(out.len(), n);
        prop_assert_eq!(rx.stats().garbage_bytes, noise_len as u64);
        prop_assert_eq!(rx.stats().sequence_lost, 0);
        for (i, m) in out.iter().enumerate() {
            prop_assert_eq!(usize::from(m.sequence), i);
        }
    }
}
