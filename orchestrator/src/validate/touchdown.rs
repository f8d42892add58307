//! Contact events of one leg, scored against ground truth: true touchdowns from the truth load,
//! estimated touchdowns from the contact flag, their one-to-one matching (latency, missed and
//! spurious touchdowns), per-tick confusion counts and false early touchdowns.
//!
//! Every function takes whole-run series and a `scored` tick range (the trot window): events are
//! found with the whole run's history (a swing that began before the window still counts, and an
//! event just inside the window may match one just outside it), but only events at ticks inside
//! `scored` are counted.

use super::{LOADED_N, MATCH_WINDOW_TICKS, MIN_SWING_TICKS, PHYSICAL_CONTACT_N};
use std::ops::Range;

/// `s` rises at `t`: low at `t - 1`, high at `t` (never at t = 0: nothing is known before it).
fn rises(s: &[bool], t: usize) -> bool {
    t > 0 && t < s.len() && s[t] && !s[t - 1]
}

/// Ticks where a flag rises.
pub fn rising_edges(s: &[bool]) -> Vec<usize> {
    (1..s.len()).filter(|&t| rises(s, t)).collect()
}

/// True touchdowns: ticks where the truth load rises (`truth_loaded`) after the foot was in the
/// air (`truth_touching` low: no contact at all) for at least [`MIN_SWING_TICKS`] ticks in a row
/// since it was last loaded. A shorter lift is an impact bounce, and a loaded foot whose load
/// only dips below [`LOADED_N`] while it still touches (a lightly loaded stance foot at 7-10 N)
/// takes no new step: counted as touchdowns, such dips turned every matching flicker of an
/// estimate into a "detected touchdown" and every other one into a "missed" one.
pub fn true_touchdowns(truth_loaded: &[bool], truth_touching: &[bool]) -> Vec<usize> {
    debug_assert_eq!(truth_loaded.len(), truth_touching.len());
    let mut out = Vec::new();
    let mut air_run = 0usize;
    let mut swung = false;
    for (t, (&loaded, &touching)) in truth_loaded.iter().zip(truth_touching).enumerate() {
        if !loaded {
            air_run = if touching { 0 } else { air_run + 1 };
            swung |= air_run >= MIN_SWING_TICKS;
            continue;
        }
        if rises(truth_loaded, t) && swung {
            out.push(t);
        }
        swung = false;
        air_run = 0;
    }
    out
}

/// One-to-one matching of true and estimated event ticks (both sorted): candidate pairs are at
/// most [`MATCH_WINDOW_TICKS`] apart and are taken nearest first (ties: the earlier true event,
/// then the earlier estimate); each event is in at most one pair. Returns (truth index, estimate
/// index) pairs.
pub fn match_events(truth: &[usize], est: &[usize]) -> Vec<(usize, usize)> {
    let mut candidates = Vec::new();
    for (i, &t) in truth.iter().enumerate() {
        let lo = est.partition_point(|&e| e + MATCH_WINDOW_TICKS < t);
        for (j, &e) in est.iter().enumerate().skip(lo) {
            if e > t + MATCH_WINDOW_TICKS {
                break;
            }
            candidates.push((e.abs_diff(t), t, e, i, j));
        }
    }
    candidates.sort_unstable();
    let (mut truth_used, mut est_used) = (vec![false; truth.len()], vec![false; est.len()]);
    let mut pairs = Vec::new();
    for (_, _, _, i, j) in candidates {
        if !truth_used[i] && !est_used[j] {
            truth_used[i] = true;
            est_used[j] = true;
            pairs.push((i, j));
        }
    }
    pairs.sort_unstable();
    pairs
}

/// Touchdown events of one leg inside the scored range.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LegTouchdowns {
    /// Signed latency (estimated minus true touchdown tick) of each matched true touchdown, in
    /// tick order; negative = the flag rose before the foot was loaded.
    pub latencies_ticks: Vec<i64>,
    /// True touchdowns (matched or not).
    pub true_touchdowns: usize,
    /// Estimated touchdowns: rising edges of the contact flag (a flag that was already high
    /// before the range began is not one).
    pub est_touchdowns: usize,
    /// Estimated touchdowns matched to a true one (which may lie just outside the range).
    pub est_matched: usize,
}

impl LegTouchdowns {
    /// True touchdowns no estimated touchdown matched.
    pub fn missed(&self) -> usize {
        self.true_touchdowns - self.latencies_ticks.len()
    }

    /// Estimated touchdowns with no true touchdown.
    pub fn spurious(&self) -> usize {
        self.est_touchdowns - self.est_matched
    }
}

/// Matches one leg's estimated touchdowns (rising edges of `est_contact`) one-to-one with its
/// true touchdowns (see [`true_touchdowns`], [`match_events`]) and counts those inside `scored`.
pub fn score_touchdowns(
    truth_loaded: &[bool],
    truth_touching: &[bool],
    est_contact: &[bool],
    scored: Range<usize>,
) -> LegTouchdowns {
    let truth = true_touchdowns(truth_loaded, truth_touching);
    let est = rising_edges(est_contact);
    let pairs = match_events(&truth, &est);
    let mut est_matched = vec![false; est.len()];
    let mut out = LegTouchdowns::default();
    let mut pair = pairs.iter().peekable();
    for (i, &t) in truth.iter().enumerate() {
        let matched = pair.next_if(|p| p.0 == i).map(|&(_, j)| j);
        if let Some(j) = matched {
            est_matched[j] = true;
        }
        if scored.contains(&t) {
            out.true_touchdowns += 1;
            if let Some(j) = matched {
                out.latencies_ticks.push(est[j] as i64 - t as i64);
            }
        }
    }
    for (j, &e) in est.iter().enumerate() {
        if scored.contains(&e) {
            out.est_touchdowns += 1;
            out.est_matched += usize::from(est_matched[j]);
        }
    }
    out
}

/// Per-tick confusion counts of contact flags against truth: (true pos, false pos, false neg).
pub fn confusion(truth_loaded: &[bool], est_contact: &[bool]) -> (u64, u64, u64) {
    let (mut tp, mut fp, mut fneg) = (0, 0, 0);
    for (&t, &e) in truth_loaded.iter().zip(est_contact) {
        match (t, e) {
            (true, true) => tp += 1,
            (false, true) => fp += 1,
            (true, false) => fneg += 1,
            (false, false) => {}
        }
    }
    (tp, fp, fneg)
}

/// False early touchdowns inside `scored`: ticks where the contact flag rises while the true
/// vertical force is at most [`PHYSICAL_CONTACT_N`] (the foot does not touch anything yet), or
/// where the early-touchdown flag rises while the foot is not loaded (force <= [`LOADED_N`]).
/// A tick that is both counts once.
pub fn false_early_events(
    fz_n: &[f64],
    est_contact: &[bool],
    early: &[bool],
    scored: Range<usize>,
) -> u64 {
    let n = fz_n.len().min(est_contact.len()).min(early.len());
    (scored.start..scored.end.min(n))
        .filter(|&t| {
            let flag_in_air = rises(est_contact, t) && fz_n[t] <= PHYSICAL_CONTACT_N;
            let loaded = fz_n[t] > LOADED_N;
            let early_unloaded = rises(early, t) && !loaded;
            flag_in_air || early_unloaded
        })
        .count() as u64
}
