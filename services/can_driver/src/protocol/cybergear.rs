//! Xiaomi CyberGear micro-motor private CAN protocol (SPEC section 4).
//!
//! 29-bit extended id: bits 28-24 communication type, bits 23-8 data area, bits 7-0 target.
//! All payloads are 8 bytes, multi-byte fields big-endian (high byte first).
//!
//! | type | direction | id data area (23-8)                         | target (7-0) | payload |
//! |------|-----------|---------------------------------------------|--------------|---------|
//! | 1 motion   | host->motor | tau_ff uint16 over [-12, 12] N m      | motor id | q, dq, kp, kd uint16 |
//! | 2 feedback | motor->host | 23-22 mode, 21-16 faults, 15-8 motor id | host id | q, dq, tau uint16, temp x10 |
//! | 3 enable   | host->motor | 15-8 host id                          | motor id | zeros |
//! | 4 stop     | host->motor | 15-8 host id                          | motor id | byte 0 = 1 clears faults |
//! | 6 set zero | host->motor | 15-8 host id                          | motor id | byte 0 = 1 |
//!
//! Fault field (manual, type 2): bit 16 under-voltage, 17 over-current, 18 over-temperature,
//! 19 magnetic-encoder fault, 20 HALL-encoder fault, 21 not calibrated; here they are bits 0-5
//! of `fault_bits`. Mode field (bits 23-22): 0 reset, 1 calibration, 2 run ("motor" mode).

use super::{
    CanFrame, FrameDecodeError, MotionRanges, MotorFeedback, MotorProtocol, MotorRequest,
    check_motor_id, float_to_uint, uint_to_float,
};

/// Half-range of the position field in the manual's protocol tables (+-4 pi rad).
pub const CYBERGEAR_Q_MAX_TABLES_RAD: f64 = 4.0 * std::f64::consts::PI;
/// Half-range of the position field in the manual's sample code and most libraries.
pub const CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD: f64 = 12.5;

/// Field ranges of the CyberGear wire (manual protocol tables; the position range is per motor,
/// see [`CyberGear::new`]).
pub const CYBERGEAR_RANGES: MotionRanges = MotionRanges {
    q_rad: [-CYBERGEAR_Q_MAX_TABLES_RAD, CYBERGEAR_Q_MAX_TABLES_RAD],
    dq_rad_s: [-30.0, 30.0],
    kp_nm_rad: [0.0, 500.0],
    kd_nm_s_rad: [0.0, 5.0],
    tau_nm: [-12.0, 12.0],
    reply_tau_nm: [-12.0, 12.0],
};

/// `fault_bits` bit 0 (id bit 16).
pub const FAULT_UNDER_VOLTAGE: u8 = 1 << 0;
/// `fault_bits` bit 1 (id bit 17).
pub const FAULT_OVER_CURRENT: u8 = 1 << 1;
/// `fault_bits` bit 2 (id bit 18).
pub const FAULT_OVER_TEMPERATURE: u8 = 1 << 2;
/// `fault_bits` bit 3 (id bit 19).
pub const FAULT_ENCODER_MAGNETIC: u8 = 1 << 3;
/// `fault_bits` bit 4 (id bit 20).
pub const FAULT_ENCODER_HALL: u8 = 1 << 4;
/// `fault_bits` bit 5 (id bit 21).
pub const FAULT_UNCALIBRATED: u8 = 1 << 5;

/// Mode 0: reset (not enabled, no torque).
pub const MODE_RESET: u8 = 0;
/// Mode 1: calibration.
pub const MODE_CALIBRATION: u8 = 1;
/// Mode 2: run (enabled, following commands).
pub const MODE_RUN: u8 = 2;

const TYPE_MOTION: u8 = 1;
const TYPE_FEEDBACK: u8 = 2;
const TYPE_ENABLE: u8 = 3;
const TYPE_STOP: u8 = 4;
const TYPE_SET_ZERO: u8 = 6;

const BITS: u32 = 16;

/// The CyberGear codec of one motor (its position range is the only setting).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CyberGear {
    ranges: MotionRanges,
}

impl CyberGear {
    /// The manual's protocol tables: position over +-4 pi.
    pub const TABLES: CyberGear = CyberGear {
        ranges: CYBERGEAR_RANGES,
    };

    /// A motor whose position field spans `[-q_max_rad, q_max_rad]` (validated by the config).
    pub const fn new(q_max_rad: f64) -> Self {
        let mut ranges = CYBERGEAR_RANGES;
        ranges.q_rad = [-q_max_rad, q_max_rad];
        CyberGear { ranges }
    }
}

impl Default for CyberGear {
    fn default() -> Self {
        Self::TABLES
    }
}

fn make_id(kind: u8, data_area: u16, target: u8) -> u32 {
    (u32::from(kind & 0x1F) << 24) | (u32::from(data_area) << 8) | u32::from(target)
}

fn put_u16(data: &mut [u8; 8], at: usize, v: u32) {
    // v < 2^16 by construction of float_to_uint(.., 16).
    data[at] = ((v >> 8) & 0xFF) as u8;
    data[at + 1] = (v & 0xFF) as u8;
}

fn get_u16(data: &[u8; 8], at: usize) -> u32 {
    (u32::from(data[at]) << 8) | u32::from(data[at + 1])
}

fn enc(x: f64, r: [f64; 2]) -> u32 {
    float_to_uint(x, r[0], r[1], BITS)
}

fn dec(u: u32, r: [f64; 2]) -> f64 {
    uint_to_float(u, r[0], r[1], BITS)
}

/// Splits and checks the common envelope: extended id, 29 bits, 8-byte payload.
fn envelope(frame: &CanFrame) -> Result<(u8, u16, u8), FrameDecodeError> {
    if !frame.extended {
        return Err(FrameDecodeError::WrongIdFormat { extended: false });
    }
    if frame.id > CanFrame::MAX_EXTENDED_ID {
        return Err(FrameDecodeError::IdOutOfRange(frame.id));
    }
    if frame.len != 8 {
        return Err(FrameDecodeError::WrongLength {
            expected: 8,
            got: frame.len,
        });
    }
    let kind = ((frame.id >> 24) & 0x1F) as u8;
    let area = ((frame.id >> 8) & 0xFFFF) as u16;
    let low = (frame.id & 0xFF) as u8;
    Ok((kind, area, low))
}

impl MotorProtocol for CyberGear {
    fn name(&self) -> &'static str {
        "cybergear"
    }

    fn ranges(&self) -> &MotionRanges {
        &self.ranges
    }

    fn reply_motor_id(&self, frame: &CanFrame) -> Result<u8, FrameDecodeError> {
        let (kind, area, _host) = envelope(frame)?;
        if kind != TYPE_FEEDBACK {
            return Err(FrameDecodeError::UnknownType(kind));
        }
        check_motor_id(u32::from(area & 0xFF))
    }

    fn request_motor_id(&self, frame: &CanFrame) -> Result<u8, FrameDecodeError> {
        let (_kind, _area, target) = envelope(frame)?;
        check_motor_id(u32::from(target))
    }

    fn encode_request(&self, host_id: u8, motor_id: u8, req: &MotorRequest) -> CanFrame {
        let r = &self.ranges;
        let host_area = u16::from(host_id);
        let mut data = [0u8; 8];
        let id = match req {
            MotorRequest::Motion(c) => {
                put_u16(&mut data, 0, enc(c.q_rad, r.q_rad));
                put_u16(&mut data, 2, enc(c.dq_rad_s, r.dq_rad_s));
                put_u16(&mut data, 4, enc(c.kp_nm_rad, r.kp_nm_rad));
                put_u16(&mut data, 6, enc(c.kd_nm_s_rad, r.kd_nm_s_rad));
                let tau = enc(c.tau_ff_nm, r.tau_nm) as u16;
                make_id(TYPE_MOTION, tau, motor_id)
            }
            MotorRequest::Enable => make_id(TYPE_ENABLE, host_area, motor_id),
            MotorRequest::Stop { clear_faults } => {
                data[0] = u8::from(*clear_faults);
                make_id(TYPE_STOP, host_area, motor_id)
            }
            MotorRequest::SetZero => {
                data[0] = 1;
                make_id(TYPE_SET_ZERO, host_area, motor_id)
            }
        };
        CanFrame::new(id, true, data)
    }

    fn decode_feedback(&self, frame: &CanFrame) -> Result<(u8, MotorFeedback), FrameDecodeError> {
        let (kind, area, _host) = envelope(frame)?;
        if kind != TYPE_FEEDBACK {
            return Err(FrameDecodeError::UnknownType(kind));
        }
        let motor = check_motor_id(u32::from(area & 0xFF))?;
        let r = &self.ranges;
        let d = &frame.data;
        let fb = MotorFeedback {
            q_rad: dec(get_u16(d, 0), r.q_rad),
            dq_rad_s: dec(get_u16(d, 2), r.dq_rad_s),
            tau_nm: dec(get_u16(d, 4), r.reply_tau_nm),
            temperature_c: f64::from(get_u16(d, 6)) / 10.0,
            fault_bits: ((area >> 8) & 0x3F) as u8,
            mode: ((area >> 14) & 0x3) as u8,
        };
        Ok((motor, fb))
    }

    fn decode_request(&self, frame: &CanFrame) -> Result<(u8, MotorRequest), FrameDecodeError> {
        let (kind, area, target) = envelope(frame)?;
        let req = match kind {
            TYPE_MOTION => {
                let r = &self.ranges;
                let d = &frame.data;
                MotorRequest::Motion(super::MotorCommand {
                    q_rad: dec(get_u16(d, 0), r.q_rad),
                    dq_rad_s: dec(get_u16(d, 2), r.dq_rad_s),
                    kp_nm_rad: dec(get_u16(d, 4), r.kp_nm_rad),
                    kd_nm_s_rad: dec(get_u16(d, 6), r.kd_nm_s_rad),
                    tau_ff_nm: dec(u32::from(area), r.tau_nm),
                })
            }
            TYPE_ENABLE => MotorRequest::Enable,
            TYPE_STOP => MotorRequest::Stop {
                clear_faults: frame.data[0] == 1,
            },
            TYPE_SET_ZERO if frame.data[0] == 1 => MotorRequest::SetZero,
            TYPE_SET_ZERO => return Err(FrameDecodeError::BadPayload(TYPE_SET_ZERO)),
            other => return Err(FrameDecodeError::UnknownType(other)),
        };
        let motor = check_motor_id(u32::from(target))?;
        Ok((motor, req))
    }

    fn encode_feedback(&self, host_id: u8, motor_id: u8, fb: &MotorFeedback) -> CanFrame {
        let r = &self.ranges;
        let mut data = [0u8; 8];
        put_u16(&mut data, 0, enc(fb.q_rad, r.q_rad));
        put_u16(&mut data, 2, enc(fb.dq_rad_s, r.dq_rad_s));
        put_u16(&mut data, 4, enc(fb.tau_nm, r.reply_tau_nm));
        // Temperature x 10 as uint16: below 0 C or NaN reads 0, above 6553.5 C saturates.
        put_u16(
            &mut data,
            6,
            float_to_uint(fb.temperature_c, 0.0, 6553.5, BITS),
        );
        let area = (u16::from(fb.mode & 0x3) << 14)
            | (u16::from(fb.fault_bits & 0x3F) << 8)
            | u16::from(motor_id);
        CanFrame::new(make_id(TYPE_FEEDBACK, area, host_id), true, data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::MotorCommand;

    const P: CyberGear = CyberGear::TABLES;

    #[test]
    fn golden_motion_frame() {
        // q = pi:     (pi + 4pi) * 65535 / 8pi = 5/8 * 65535 = 40959.375 -> 40959 = 0x9FFF
        // dq = 2:     (2 + 30) * 65535 / 60    = 34952.0               -> 0x8888
        // kp = 100:   100 * 65535 / 500        = 13107.0               -> 0x3333
        // kd = 2:     2 * 65535 / 5            = 26214.0               -> 0x6666
        // tau = 3:    (3 + 12) * 65535 / 24    = 40959.375 -> 40959    = 0x9FFF in id bits 23-8
        // id = 1 << 24 | 0x9FFF << 8 | motor 1 = 0x019F_FF01
        let cmd = MotorCommand {
            q_rad: std::f64::consts::PI,
            dq_rad_s: 2.0,
            kp_nm_rad: 100.0,
            kd_nm_s_rad: 2.0,
            tau_ff_nm: 3.0,
        };
        let f = P.encode_request(0xFD, 1, &MotorRequest::Motion(cmd));
        assert!(f.extended);
        assert_eq!(f.id, 0x019F_FF01);
        assert_eq!(f.len, 8);
        assert_eq!(f.data, [0x9F, 0xFF, 0x88, 0x88, 0x33, 0x33, 0x66, 0x66]);
    }

    #[test]
    fn golden_feedback_frame() {
        // q = -pi:    3pi * 65535 / 8pi  = 24575.625 -> 24576 = 0x6000
        // dq = -3:    27 * 65535 / 60    = 29490.75  -> 29491 = 0x7333
        // tau = -1.5: 10.5 * 65535 / 24  = 28671.5625 -> 28672 = 0x7000
        // temp 35.2 C -> 352 = 0x0160
        // id = 2 << 24 | mode 2 << 22 | over-temp (id bit 18) | motor 2 << 8 | host 0xFD
        //    = 0x0200_0000 | 0x0080_0000 | 0x0004_0000 | 0x0200 | 0xFD = 0x0284_02FD
        let fb = MotorFeedback {
            q_rad: -std::f64::consts::PI,
            dq_rad_s: -3.0,
            tau_nm: -1.5,
            temperature_c: 35.2,
            fault_bits: FAULT_OVER_TEMPERATURE,
            mode: MODE_RUN,
        };
        let f = P.encode_feedback(0xFD, 2, &fb);
        assert_eq!(f.id, 0x0284_02FD);
        assert_eq!(f.data, [0x60, 0x00, 0x73, 0x33, 0x70, 0x00, 0x01, 0x60]);
        let (m, back) = P.decode_feedback(&f).unwrap();
        assert_eq!(m, 2);
        assert_eq!(back.fault_bits, FAULT_OVER_TEMPERATURE);
        assert_eq!(back.mode, MODE_RUN);
        assert!((back.temperature_c - 35.2).abs() < 1e-12);
        // decoded -pi: 24576 * 8pi / 65535 - 4pi; error below one quantum (8pi/65535 = 3.8e-4)
        assert!((back.q_rad + std::f64::consts::PI).abs() < 3.9e-4);
    }

    #[test]
    fn golden_motion_frame_with_the_sample_code_range() {
        // q = pi over +-12.5: (pi + 12.5) * 65535 / 25 = 41002.87 -> 41003 = 0xA02B.
        let p = CyberGear::new(super::CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD);
        let cmd = MotorCommand {
            q_rad: std::f64::consts::PI,
            ..MotorCommand::default()
        };
        let f = p.encode_request(0xFD, 1, &MotorRequest::Motion(cmd));
        assert_eq!(&f.data[..2], &[0xA0, 0x2B]);
        let (_, MotorRequest::Motion(back)) = p.decode_request(&f).unwrap() else {
            panic!("not motion");
        };
        assert!(
            (back.q_rad - std::f64::consts::PI).abs() < crate::protocol::quantum([-12.5, 12.5], 16)
        );
        // The same bytes read with the tables' range: the 0.5 % scale error of a wrong setting.
        let (_, MotorRequest::Motion(wrong)) = P.decode_request(&f).unwrap() else {
            panic!("not motion");
        };
        let scale = wrong.q_rad / back.q_rad;
        assert!(
            (scale - 4.0 * std::f64::consts::PI / 12.5).abs() < 1e-3,
            "{scale}"
        );
        // Feedback too, and the reply's motor id is read without the range.
        let fb = MotorFeedback {
            q_rad: -2.0,
            ..MotorFeedback::default()
        };
        let f = p.encode_feedback(0xFD, 7, &fb);
        assert_eq!(p.reply_motor_id(&f), Ok(7));
        assert_eq!(P.reply_motor_id(&f), Ok(7));
        let (_, back) = p.decode_feedback(&f).unwrap();
        assert!((back.q_rad + 2.0).abs() < 4e-4);
    }

    #[test]
    fn golden_control_frames() {
        // enable: 3 << 24 | host 0xFD << 8 | motor 1
        let f = P.encode_request(0xFD, 1, &MotorRequest::Enable);
        assert_eq!((f.id, f.data), (0x0300_FD01, [0; 8]));
        let f = P.encode_request(0xFD, 3, &MotorRequest::Stop { clear_faults: true });
        assert_eq!((f.id, f.data), (0x0400_FD03, [1, 0, 0, 0, 0, 0, 0, 0]));
        let f = P.encode_request(
            0xFD,
            3,
            &MotorRequest::Stop {
                clear_faults: false,
            },
        );
        assert_eq!((f.id, f.data), (0x0400_FD03, [0; 8]));
        let f = P.encode_request(0x00, 2, &MotorRequest::SetZero);
        assert_eq!((f.id, f.data), (0x0600_0002, [1, 0, 0, 0, 0, 0, 0, 0]));
        for req in [
            MotorRequest::Enable,
            MotorRequest::Stop { clear_faults: true },
            MotorRequest::Stop {
                clear_faults: false,
            },
            MotorRequest::SetZero,
        ] {
            let f = P.encode_request(0xFD, 5, &req);
            assert_eq!(P.decode_request(&f), Ok((5, req)));
        }
    }

    #[test]
    fn malformed_frames_rejected() {
        let good = P.encode_feedback(0xFD, 1, &MotorFeedback::default());
        assert!(P.decode_feedback(&good).is_ok());

        let mut f = good;
        f.len = 6;
        assert_eq!(
            P.decode_feedback(&f),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 6
            })
        );
        let mut f = good;
        f.extended = false;
        assert_eq!(
            P.decode_feedback(&f),
            Err(FrameDecodeError::WrongIdFormat { extended: false })
        );
        let mut f = good;
        f.id |= 0x2000_0000;
        assert!(matches!(
            P.decode_feedback(&f),
            Err(FrameDecodeError::IdOutOfRange(_))
        ));
        // A motion frame on the feedback path is an unexpected type.
        let cmd = P.encode_request(0xFD, 1, &MotorRequest::Enable);
        assert_eq!(
            P.decode_feedback(&cmd),
            Err(FrameDecodeError::UnknownType(3))
        );
        // Motor id 0 and 200 in bits 15-8.
        let f0 = P.encode_feedback(0xFD, 0, &MotorFeedback::default());
        assert_eq!(P.decode_feedback(&f0), Err(FrameDecodeError::BadMotorId(0)));
        let f200 = P.encode_feedback(0xFD, 200, &MotorFeedback::default());
        assert_eq!(
            P.decode_feedback(&f200),
            Err(FrameDecodeError::BadMotorId(200))
        );
        // Motor side: unknown type 7, set-zero without the 1 byte, target 0.
        let mut f = CanFrame::new(make_id(7, 0xFD, 1), true, [0; 8]);
        assert_eq!(P.decode_request(&f), Err(FrameDecodeError::UnknownType(7)));
        f.id = make_id(TYPE_SET_ZERO, 0xFD, 1);
        assert_eq!(
            P.decode_request(&f),
            Err(FrameDecodeError::BadPayload(TYPE_SET_ZERO))
        );
        let f = P.encode_request(0xFD, 0, &MotorRequest::Enable);
        assert_eq!(P.decode_request(&f), Err(FrameDecodeError::BadMotorId(0)));
        // A feedback frame is not a request.
        assert_eq!(
            P.decode_request(&good),
            Err(FrameDecodeError::UnknownType(2))
        );
    }

    #[test]
    fn non_finite_and_out_of_range_encode_saturates() {
        let cmd = MotorCommand {
            q_rad: f64::NAN,
            dq_rad_s: f64::INFINITY,
            kp_nm_rad: -5.0,
            kd_nm_s_rad: 1e12,
            tau_ff_nm: f64::NEG_INFINITY,
        };
        let f = P.encode_request(0xFD, 1, &MotorRequest::Motion(cmd));
        let (_, MotorRequest::Motion(back)) = P.decode_request(&f).unwrap() else {
            panic!("not a motion frame");
        };
        assert!(back.q_rad.abs() < 4e-4, "NaN q -> ~0, got {}", back.q_rad);
        assert_eq!(back.dq_rad_s, 30.0);
        assert_eq!(back.kp_nm_rad, 0.0);
        assert_eq!(back.kd_nm_s_rad, 5.0);
        assert_eq!(back.tau_ff_nm, -12.0);
    }

    #[test]
    fn feedback_masks_oversized_fields() {
        let fb = MotorFeedback {
            fault_bits: 0xFF,
            mode: 0xFF,
            temperature_c: -10.0,
            ..MotorFeedback::default()
        };
        let (_, back) = P.decode_feedback(&P.encode_feedback(1, 9, &fb)).unwrap();
        assert_eq!(back.fault_bits, 0x3F);
        assert_eq!(back.mode, 3);
        assert_eq!(back.temperature_c, 0.0);
    }
}
