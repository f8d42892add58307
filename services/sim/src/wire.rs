//! Wire time of classical CAN frames, computed bit-exactly (CRC-15 and bit stuffing included),
//! so bus-load numbers track the real frame contents instead of a worst-case guess.

/// Fixed-capacity bit buffer: an extended 8-byte frame has at most 118 bits before stuffing.
struct Bits {
    buf: [bool; 128],
    len: usize,
}

impl Bits {
    fn new() -> Self {
        Self {
            buf: [false; 128],
            len: 0,
        }
    }

    fn push(&mut self, value: u64, n: u32) {
        for i in (0..n).rev() {
            if self.len < self.buf.len() {
                self.buf[self.len] = (value >> i) & 1 == 1;
                self.len += 1;
            }
        }
    }

    fn as_slice(&self) -> &[bool] {
        &self.buf[..self.len]
    }
}

fn crc15(bits: &[bool]) -> u64 {
    let mut crc: u16 = 0;
    for &b in bits {
        let next = b ^ ((crc >> 14) & 1 == 1);
        crc = (crc << 1) & 0x7fff;
        if next {
            crc ^= 0x4599;
        }
    }
    u64::from(crc)
}

/// Number of stuff bits the transmitter inserts (after five equal bits, one complement bit,
/// which itself starts the next run).
fn stuff_bit_count(bits: &[bool]) -> u32 {
    let mut count = 0;
    let mut run = 0;
    let mut last: Option<bool> = None;
    for &b in bits {
        if Some(b) == last {
            run += 1;
        } else {
            last = Some(b);
            run = 1;
        }
        if run == 5 {
            count += 1;
            last = Some(!b);
            run = 1;
        }
    }
    count
}

/// Bits on the wire for one data frame, including stuffing, CRC delimiter, ACK, EOF and the
/// 3-bit interframe space. `len` is clamped to 8.
pub fn frame_bits(id: u32, extended: bool, len: u8, data: &[u8; 8]) -> u32 {
    let len = usize::from(len.min(8));
    let mut bits = Bits::new();
    bits.push(0, 1); // SOF
    if extended {
        bits.push(u64::from(id >> 18) & 0x7ff, 11);
        bits.push(1, 1); // SRR
        bits.push(1, 1); // IDE
        bits.push(u64::from(id) & 0x3ffff, 18);
        bits.push(0, 1); // RTR
        bits.push(0, 2); // r1, r0
    } else {
        bits.push(u64::from(id) & 0x7ff, 11);
        bits.push(0, 1); // RTR
        bits.push(0, 1); // IDE
        bits.push(0, 1); // r0
    }
    bits.push(len as u64, 4);
    for byte in &data[..len] {
        bits.push(u64::from(*byte), 8);
    }
    let crc = crc15(bits.as_slice());
    bits.push(crc, 15);
    let stuffed = bits.len as u32 + stuff_bit_count(bits.as_slice());
    // CRC delimiter 1, ACK slot 1, ACK delimiter 1, EOF 7, interframe space 3.
    stuffed + 13
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extended_frame_bits_in_expected_band() {
        // Unstuffed extended 8-byte frame: 118 + 13 = 131 bits; stuffing adds at most 23.
        let zeros = frame_bits(0, true, 8, &[0; 8]);
        let mixed = frame_bits(
            0x0200_fd01,
            true,
            8,
            &[0x7f, 0xa3, 0x80, 0x01, 0x12, 0x34, 0x56, 0x78],
        );
        assert!(zeros > 131 && zeros <= 131 + 24, "{zeros}");
        assert!((131..=155).contains(&mixed), "{mixed}");
        // All-zero data stuffs far more than alternating bits.
        let alt = frame_bits(0x0aaa_aaaa & 0x1fff_ffff, true, 8, &[0x55; 8]);
        assert!(zeros > alt);
    }

    #[test]
    fn standard_frame_shorter_than_extended() {
        let d = [0x12, 0x34, 0x56, 0x78, 0x9a, 0xbc, 0xde, 0xf0];
        assert!(frame_bits(0x001, false, 8, &d) + 15 < frame_bits(0x001, true, 8, &d) + 5);
        // Unstuffed standard 8-byte frame: 98 + 13 = 111 bits.
        assert!(frame_bits(0x001, false, 8, &d) >= 111);
    }

    #[test]
    fn stuffing_counts_runs() {
        assert_eq!(stuff_bit_count(&[false; 5]), 1);
        // 10 equal bits: stuff after 5, stuffed bit starts a run of 1, next 4 zeros -> no second
        // run of 5 until bit 9: 0 0 0 0 0 [1] 0 0 0 0 0 -> two stuff bits.
        assert_eq!(stuff_bit_count(&[false; 10]), 2);
        assert_eq!(stuff_bit_count(&[true, false, true, false]), 0);
    }
}
