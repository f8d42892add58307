//! Every CAN frame of a run in candump's log format (`candump -L`), both directions on each
//! bus's interface, so can-utils read it (`log2asc`, `canplayer` on the robot):
//!
//! `(1702850000.123456) can0 123#DEADBEEF` (standard ids as 3 hex digits, extended as 8).
//! The format has no direction: requests (driver -> motors, `stairdog/sim/can_tx`) and replies
//! (`stairdog/sim/can_rx`) are interleaved in publication order, as on the wire.
//!
//! Bus b is `can<b>` (the robot's interface names, FR, FL, RR, RL). A frame's time is the
//! publication time of its batch (the header's CLOCK_MONOTONIC `t_publish_ns`) moved onto the
//! wall clock by the offset between the two clocks when the log was opened.

#[cfg(test)]
use anyhow::bail;
use anyhow::{Context, Result};
use shm_types::{CanFrameBatchV1, MAX_FRAMES_PER_BUS, NUM_BUSES};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Writes the log.
pub struct CandumpWriter {
    w: BufWriter<File>,
    /// Wall clock minus CLOCK_MONOTONIC when the log was opened (ns).
    wall_offset_ns: i128,
    line: String,
    /// Frames written.
    pub frames: u64,
}

fn clock_ns(id: nix::time::ClockId) -> i128 {
    nix::time::clock_gettime(id).map_or(0, |t| {
        i128::from(t.tv_sec()) * 1_000_000_000 + i128::from(t.tv_nsec())
    })
}

impl CandumpWriter {
    /// Creates the file.
    pub fn create(path: &Path) -> Result<CandumpWriter> {
        let f = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        use nix::time::ClockId;
        let wall_offset_ns = clock_ns(ClockId::CLOCK_REALTIME) - clock_ns(ClockId::CLOCK_MONOTONIC);
        Ok(CandumpWriter {
            w: BufWriter::with_capacity(1 << 20, f),
            wall_offset_ns,
            line: String::with_capacity(64),
            frames: 0,
        })
    }

    /// Writes the frames of one batch, bus by bus (formatted by hand: the log is written at
    /// up to 24 frames per tick).
    pub fn write_batch(&mut self, b: &CanFrameBatchV1) -> std::io::Result<()> {
        let t_ns = (i128::from(b.header.t_publish_ns) + self.wall_offset_ns).max(0);
        let (s, us) = (t_ns / 1_000_000_000, (t_ns % 1_000_000_000) / 1000);
        self.line.clear();
        let _ = write!(self.line, "({s}.{us:06}) can");
        let stamp = self.line.len();
        for bus in 0..NUM_BUSES {
            let n = usize::from(b.count[bus]).min(MAX_FRAMES_PER_BUS);
            for f in &b.frames[bus][..n] {
                self.line.truncate(stamp);
                self.line.push(char::from(b'0' + bus as u8));
                self.line.push(' ');
                let digits = if f.extended == 1 { 8 } else { 3 };
                for shift in (0..digits).rev() {
                    push_hex(&mut self.line, (f.id >> (4 * shift)) as u8 & 0xF);
                }
                self.line.push('#');
                for byte in &f.data[..usize::from(f.len).min(8)] {
                    push_hex(&mut self.line, byte >> 4);
                    push_hex(&mut self.line, byte & 0xF);
                }
                self.line.push('\n');
                self.w.write_all(self.line.as_bytes())?;
                self.frames += 1;
            }
        }
        Ok(())
    }

    /// Flushes the file.
    pub fn finish(mut self) -> std::io::Result<()> {
        self.w.flush()
    }
}

/// Appends one upper-case hex digit (`nibble` < 16).
fn push_hex(line: &mut String, nibble: u8) {
    line.push(char::from(b"0123456789ABCDEF"[usize::from(nibble & 0xF)]));
}

/// One line of a candump log (read back by the round-trip test).
#[cfg(test)]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogFrame {
    pub time_us: u64,
    pub interface: String,
    pub id: u32,
    pub extended: bool,
    pub data: Vec<u8>,
}

/// Parses one `(secs.usecs) iface ID#DATA` line (classic CAN data frames only).
#[cfg(test)]
pub fn parse_line(line: &str) -> Result<LogFrame> {
    let mut parts = line.split_whitespace();
    let (Some(time), Some(interface), Some(frame), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        bail!("{line:?}: expected (time) interface frame");
    };
    let time = time
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .with_context(|| format!("{line:?}: time not in parentheses"))?;
    let (s, us) = time
        .split_once('.')
        .with_context(|| format!("{line:?}: time without microseconds"))?;
    if us.len() != 6 {
        bail!("{line:?}: microseconds must have 6 digits");
    }
    let time_us = s.parse::<u64>()? * 1_000_000 + us.parse::<u64>()?;
    let (id, data) = frame
        .split_once('#')
        .with_context(|| format!("{line:?}: no # in the frame"))?;
    let extended = match id.len() {
        3 => false,
        8 => true,
        _ => bail!("{line:?}: an id has 3 or 8 hex digits"),
    };
    let id = u32::from_str_radix(id, 16)?;
    if data.len() % 2 != 0 || data.len() > 16 {
        bail!("{line:?}: data must be 0..=8 whole bytes");
    }
    let data = (0..data.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&data[i..i + 2], 16))
        .collect::<Result<Vec<u8>, _>>()?;
    Ok(LogFrame {
        time_us,
        interface: interface.to_owned(),
        id,
        extended,
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{CanFrameRaw, Zeroed};

    #[test]
    fn frames_round_trip_through_the_log_format() {
        let dir = std::env::temp_dir().join(format!("sd-candump-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("run.log");
        let mut w = CandumpWriter::create(&path).expect("create");
        let mut b = CanFrameBatchV1::zeroed();
        b.header.t_publish_ns = 5_000_123_456;
        let frame = |id, len, extended, data| CanFrameRaw {
            id,
            len,
            extended,
            _pad: [0; 2],
            data,
        };
        b.frames[0][0] = frame(0x0300_7F01, 8, 1, [0xDE, 0xAD, 0xBE, 0xEF, 0, 1, 2, 3]);
        b.frames[3][0] = frame(0x123, 2, 0, [0xAB, 0xCD, 0, 0, 0, 0, 0, 0]);
        b.count = [1, 0, 0, 1];
        w.write_batch(&b).expect("write");
        w.finish().expect("flush");
        let text = std::fs::read_to_string(&path).expect("read");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2);
        assert!(
            lines[0].ends_with(" can0 03007F01#DEADBEEF00010203"),
            "{}",
            lines[0]
        );
        assert!(lines[1].ends_with(" can3 123#ABCD"), "{}", lines[1]);
        let f = parse_line(lines[0]).expect("parse");
        assert_eq!(
            (f.id, f.extended, f.interface.as_str()),
            (0x0300_7F01, true, "can0")
        );
        assert_eq!(f.data, b.frames[0][0].data);
        let g = parse_line(lines[1]).expect("parse");
        assert_eq!((g.id, g.extended, g.data), (0x123, false, vec![0xAB, 0xCD]));
        assert_eq!(f.time_us, g.time_us, "one batch, one time");
        assert!(
            parse_line("(1.5) can0 123#00").is_err(),
            "short microseconds"
        );
        assert!(parse_line("(1.000005) can0 1234#00").is_err(), "4-digit id");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
