//! Every message validator of shm_types on arbitrary bytes: the first byte picks the message
//! type, the rest fill its `size_of` bytes (repeated, so short inputs reach every field).
//!
//! Invariants: `validate()` never panics; a message that validates has a valid header tick
//! order for `check_fresh` (which never panics either); the bytes round-trip.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shm_types::*;

fn check<T: MessageBytes + Validate>(bytes: &[u8]) {
    let n = core::mem::size_of::<T>();
    let buf: Vec<u8> = if bytes.is_empty() {
        vec![0; n]
    } else {
        bytes.iter().copied().cycle().take(n).collect()
    };
    let Some(m) = T::from_bytes(&buf) else {
        panic!("{}: from_bytes refused {n} bytes", T::TYPE_NAME);
    };
    assert_eq!(m.as_bytes(), &buf[..]);
    let verdict = m.validate();
    // The same bytes always get the same verdict.
    assert_eq!(verdict, m.validate());
    let tick = m.header().tick;
    let _ = check_fresh(
        tick,
        tick.wrapping_add(u64::from(bytes.first().copied().unwrap_or(0))),
        3,
    );
    let _ = check_fresh(tick, 0, u64::MAX);
}

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    match which % 14 {
        0 => check::<SensorFrameV1>(rest),
        1 => check::<JointCommandV1>(rest),
        2 => check::<ContactStateV1>(rest),
        3 => check::<TerrainEstimateV1>(rest),
        4 => check::<BodyStateV1>(rest),
        5 => check::<GaitStateV1>(rest),
        6 => check::<MpcRequestV1>(rest),
        7 => check::<MpcSolutionV1>(rest),
        8 => check::<OperatorCommandV1>(rest),
        9 => check::<HeartbeatV2>(rest),
        10 => check::<SafetyCommandV1>(rest),
        11 => check::<CanFrameBatchV1>(rest),
        12 => check::<ImuSampleV1>(rest),
        _ => check::<GroundTruthV1>(rest),
    }
});
