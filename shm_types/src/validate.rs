//! Reader-side validation: a message that fails is treated as missing and counted.

use thiserror::Error;

/// Why a received message was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum MessageRejectError {
    /// A float field is NaN or infinite.
    #[error("non-finite value in `{field}`")]
    NonFinite { field: &'static str },
    /// An enum code outside its range.
    #[error("value {value} is not a valid {field}")]
    BadEnum { field: &'static str, value: u8 },
    /// A value outside its physical range.
    #[error("`{field}` out of range")]
    OutOfRange { field: &'static str },
    /// The message is older than the reader accepts.
    #[error("stale message: tick {tick}, expected at least {expected}")]
    Stale { tick: u64, expected: u64 },
    /// The message claims a tick the reader has not reached yet.
    #[error("message from the future: tick {tick}, current {current}")]
    FromTheFuture { tick: u64, current: u64 },
}

/// Structural validation of a message (finite floats, enum codes, ranges).
/// Freshness depends on the reader's tick and is checked with [`check_fresh`].
pub trait Validate {
    /// `Ok` when every field is usable.
    fn validate(&self) -> Result<(), MessageRejectError>;
}

/// Rejects NaN / infinity in a slice of floats.
pub fn finite(field: &'static str, values: &[f64]) -> Result<(), MessageRejectError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(MessageRejectError::NonFinite { field })
    }
}

/// Rejects values outside `[lo, hi]` (and non-finite ones).
pub fn in_range(
    field: &'static str,
    values: &[f64],
    lo: f64,
    hi: f64,
) -> Result<(), MessageRejectError> {
    finite(field, values)?;
    if values.iter().all(|v| (lo..=hi).contains(v)) {
        Ok(())
    } else {
        Err(MessageRejectError::OutOfRange { field })
    }
}

/// Checks that a message computed for `tick` is usable at the reader's `current` tick:
/// at most `max_age` ticks old and not from the future.
pub fn check_fresh(tick: u64, current: u64, max_age: u64) -> Result<(), MessageRejectError> {
    if tick > current {
        return Err(MessageRejectError::FromTheFuture { tick, current });
    }
    let expected = current.saturating_sub(max_age);
    if tick < expected {
        return Err(MessageRejectError::Stale { tick, expected });
    }
    Ok(())
}

/// Flattens a fixed-size nested float array for [`finite`].
pub fn flat<const N: usize, const M: usize>(a: &[[f64; M]; N]) -> &[f64] {
    a.as_flattened()
}
