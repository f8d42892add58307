//! Every message as its bytes and back: for recordings (MCAP) and their replay. Sound because
//! every message type is `#[repr(C)]` with no hidden padding (the layout checks of `messages.rs`)
//! and valid for every bit pattern (plain numbers and arrays only).

use crate::*;

/// A message type whose value is exactly its `size_of` bytes.
pub trait MessageBytes: Sized + Copy + HasHeader {
    /// The iceoryx2 type name (`stairdog.SensorFrame.v1`), the schema name of a recording.
    const TYPE_NAME: &'static str;
    /// The value's bytes (native byte order, little-endian on every supported target).
    fn as_bytes(&self) -> &[u8];
    /// The value of exactly `size_of::<Self>()` bytes, or None for another length.
    fn from_bytes(bytes: &[u8]) -> Option<Self>;
}

macro_rules! impl_bytes {
    ($($t:ty => $name:literal),+ $(,)?) => {$(
        impl MessageBytes for $t {
            const TYPE_NAME: &'static str = $name;
            fn as_bytes(&self) -> &[u8] {
                // SAFETY: repr(C) without padding bytes (checked in messages.rs), so all
                // size_of bytes are initialised; the slice borrows self.
                unsafe {
                    core::slice::from_raw_parts(
                        (self as *const Self).cast::<u8>(),
                        core::mem::size_of::<Self>(),
                    )
                }
            }
            fn from_bytes(bytes: &[u8]) -> Option<Self> {
                if bytes.len() != core::mem::size_of::<Self>() {
                    return None;
                }
                let mut v = <$t as Zeroed>::zeroed();
                // SAFETY: every bit pattern is a valid value of this plain-number type; the
                // lengths are equal and the regions cannot overlap (v is a fresh local).
                unsafe {
                    core::ptr::copy_nonoverlapping(
                        bytes.as_ptr(),
                        (&mut v as *mut Self).cast::<u8>(),
                        bytes.len(),
                    );
                }
                Some(v)
            }
        }
    )+};
}

impl_bytes!(
    SensorFrameV1 => "stairdog.SensorFrame.v1",
    JointCommandV1 => "stairdog.JointCommand.v1",
    ContactStateV1 => "stairdog.ContactState.v1",
    TerrainEstimateV1 => "stairdog.TerrainEstimate.v1",
    BodyStateV1 => "stairdog.BodyState.v1",
    GaitStateV1 => "stairdog.GaitState.v1",
    MpcRequestV1 => "stairdog.MpcRequest.v1",
    MpcSolutionV1 => "stairdog.MpcSolution.v1",
    OperatorCommandV1 => "stairdog.OperatorCommand.v1",
    HeartbeatV2 => "stairdog.Heartbeat.v2",
    SafetyCommandV1 => "stairdog.SafetyCommand.v1",
    CanFrameBatchV1 => "stairdog.CanFrameBatch.v1",
    ImuSampleV1 => "stairdog.ImuSample.v1",
    GroundTruthV1 => "stairdog.GroundTruth.v1",
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_round_trips_through_its_bytes() {
        let mut b = BodyStateV1::zeroed();
        b.header.tick = 7;
        b.rel_height_m = 0.25;
        b.validity = 2;
        let bytes = b.as_bytes().to_vec();
        assert_eq!(bytes.len(), core::mem::size_of::<BodyStateV1>());
        let back = BodyStateV1::from_bytes(&bytes).expect("same length");
        assert_eq!(back.as_bytes(), &bytes[..]);
        assert_eq!(back.header.tick, 7);
        assert!(BodyStateV1::from_bytes(&bytes[1..]).is_none());
    }
}
