//! MIT mini-cheetah motor protocol (Ben Katz's motor firmware, SPEC section 4).
//!
//! Command: 11-bit id = motor id, 8 bytes packed p16 v12 kp12 kd12 t12:
//! `[p>>8, p, v>>4, (v&0xF)<<4 | kp>>8, kp, kd>>4, (kd&0xF)<<4 | t>>8, t]`.
//! Reply: 11-bit id = host id, 6 bytes `[motor id, p>>8, p, v>>4, (v&0xF)<<4 | i>>8, i]`,
//! where the firmware fills the 12-bit "current" field with `i_q * KT_OUT`, i.e. output
//! torque over the torque range; we do the same (torque from current on the motor side).
//! Special 8-byte commands: `FF FF FF FF FF FF FF FC` enter motor mode (= enable),
//! `..FD` exit motor mode (= stop; there is no fault clearing), `..FE` set zero.
//! No temperature, fault or mode on this wire: decoded as 0.0, 0 and [`MODE_NOT_REPORTED`].
//!
//! The ranges and the reply layout are per firmware ([`MitFirmware`], configured in the
//! driver's `[mit]` table): [`MIT_RANGES`] are the classic mini-cheetah command ranges; Ben
//! Katz's current firmware scales the reply torque by +-I_MAX*KT*GR (+-40 N m by default), his
//! older firmware and most libraries by the command's +-18 N m. CubeMars (AK series) firmware
//! sends 8-byte replies: the 6 bytes above, then byte 6 the driver temperature + 40 C (uint8) and
//! byte 7 an error code (0 none, 1 over-temperature, 2 over-current, 3 over-voltage,
//! 4 under-voltage, 5 encoder, 6 phase-current unbalance), mapped onto `fault_bits`.

use super::{
    CanFrame, FAULT_ENCODER_MAGNETIC, FAULT_OTHER, FAULT_OVER_CURRENT, FAULT_OVER_TEMPERATURE,
    FAULT_UNDER_VOLTAGE, FrameDecodeError, MODE_NOT_REPORTED, MotionRanges, MotorCommand,
    MotorFeedback, MotorProtocol, MotorRequest, check_motor_id, float_to_uint, uint_to_float,
};

/// Classic mini-cheetah field ranges: p [-12.5, 12.5] rad, v [-65, 65] rad/s,
/// kp [0, 500], kd [0, 5], t [-18, 18] N m.
pub const MIT_RANGES: MotionRanges = MotionRanges {
    q_rad: [-12.5, 12.5],
    dq_rad_s: [-65.0, 65.0],
    kp_nm_rad: [0.0, 500.0],
    kd_nm_s_rad: [0.0, 5.0],
    tau_nm: [-18.0, 18.0],
    reply_tau_nm: [-18.0, 18.0],
};

/// Reply torque half-range of Ben Katz's current firmware: I_MAX * KT * GR with its defaults.
pub const MIT_REPLY_TAU_MAX_BEN_KATZ_NM: f64 = 40.0;
/// Reply length of Ben Katz's firmware (and the mini-cheetah libraries).
pub const MIT_REPLY_LEN_BEN_KATZ: u8 = 6;
/// Reply length of CubeMars firmware (adds temperature and error code).
pub const MIT_REPLY_LEN_CUBEMARS: u8 = 8;
/// CubeMars's temperature byte is the temperature + 40 C.
const CUBEMARS_TEMPERATURE_OFFSET_C: f64 = 40.0;

/// What one firmware puts on the MIT wire: the field ranges and the reply length (6 or 8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MitFirmware {
    pub ranges: MotionRanges,
    pub reply_len: u8,
}

impl MitFirmware {
    /// Ben Katz's current motor firmware: classic command ranges, reply torque over +-40 N m.
    pub const BEN_KATZ: MitFirmware = MitFirmware {
        ranges: MotionRanges {
            reply_tau_nm: [
                -MIT_REPLY_TAU_MAX_BEN_KATZ_NM,
                MIT_REPLY_TAU_MAX_BEN_KATZ_NM,
            ],
            ..MIT_RANGES
        },
        reply_len: MIT_REPLY_LEN_BEN_KATZ,
    };
}

impl Default for MitFirmware {
    fn default() -> Self {
        Self::BEN_KATZ
    }
}
const SPECIAL_PREFIX: [u8; 7] = [0xFF; 7];
const SPECIAL_ENTER: u8 = 0xFC;
const SPECIAL_EXIT: u8 = 0xFD;
const SPECIAL_ZERO: u8 = 0xFE;

/// The MIT mini-cheetah codec for one firmware.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MitCheetah {
    fw: MitFirmware,
}

impl MitCheetah {
    /// Ben Katz's current firmware ([`MitFirmware::BEN_KATZ`]).
    pub const BEN_KATZ: MitCheetah = MitCheetah {
        fw: MitFirmware::BEN_KATZ,
    };

    /// The codec of `fw` (validated by the config: reply length 6 or 8, ordered ranges).
    pub const fn new(fw: MitFirmware) -> Self {
        MitCheetah { fw }
    }
}

/// CubeMars error code (byte 7 of an 8-byte reply) -> `fault_bits`.
fn cubemars_fault_bits(code: u8) -> u8 {
    match code {
        0 => 0,
        1 => FAULT_OVER_TEMPERATURE,
        2 => FAULT_OVER_CURRENT,
        4 => FAULT_UNDER_VOLTAGE,
        5 => FAULT_ENCODER_MAGNETIC,
        _ => FAULT_OTHER,
    }
}

/// `fault_bits` -> CubeMars error code (the motor side of [`cubemars_fault_bits`]; one code
/// per reply, the first set bit in the order below wins).
fn cubemars_error_code(bits: u8) -> u8 {
    if bits == 0 {
        0
    } else if bits & FAULT_OVER_TEMPERATURE != 0 {
        1
    } else if bits & FAULT_OVER_CURRENT != 0 {
        2
    } else if bits & FAULT_UNDER_VOLTAGE != 0 {
        4
    } else if bits & FAULT_ENCODER_MAGNETIC != 0 {
        5
    } else {
        // Over-voltage (3) has no bit of its own; 6 stands for every other fault.
        6
    }
}

fn enc(x: f64, r: [f64; 2], bits: u32) -> u32 {
    float_to_uint(x, r[0], r[1], bits)
}

fn dec(u: u32, r: [f64; 2], bits: u32) -> f64 {
    uint_to_float(u, r[0], r[1], bits)
}

fn special(last: u8) -> [u8; 8] {
    let mut d = [0xFF; 8];
    d[7] = last;
    d
}

fn standard(frame: &CanFrame, expected_len: u8) -> Result<(), FrameDecodeError> {
    if frame.extended {
        return Err(FrameDecodeError::WrongIdFormat { extended: true });
    }
    if frame.id > CanFrame::MAX_STANDARD_ID {
        return Err(FrameDecodeError::IdOutOfRange(frame.id));
    }
    if frame.len != expected_len {
        return Err(FrameDecodeError::WrongLength {
            expected: expected_len,
            got: frame.len,
        });
    }
    Ok(())
}

/// Packs a motion command. A saturated command could spell a special frame
/// (`FF..FC`-`FF..FE`); the torque code is then lowered by up to 3 LSB (< 0.03 N m at
/// +18 N m) so a motion frame can never be read as enter/exit/zero.
fn pack_motion(c: &MotorCommand, r: &MotionRanges) -> [u8; 8] {
    let p = enc(c.q_rad, r.q_rad, 16);
    let v = enc(c.dq_rad_s, r.dq_rad_s, 12);
    let kp = enc(c.kp_nm_rad, r.kp_nm_rad, 12);
    let kd = enc(c.kd_nm_s_rad, r.kd_nm_s_rad, 12);
    let t = enc(c.tau_ff_nm, r.tau_nm, 12);
    let mut d = [
        (p >> 8) as u8,
        (p & 0xFF) as u8,
        (v >> 4) as u8,
        (((v & 0xF) << 4) | (kp >> 8)) as u8,
        (kp & 0xFF) as u8,
        (kd >> 4) as u8,
        (((kd & 0xF) << 4) | (t >> 8)) as u8,
        (t & 0xFF) as u8,
    ];
    if d[..7] == SPECIAL_PREFIX && (SPECIAL_ENTER..=SPECIAL_ZERO).contains(&d[7]) {
        d[7] = SPECIAL_ENTER - 1;
    }
    d
}

impl MotorProtocol for MitCheetah {
    fn name(&self) -> &'static str {
        "mit"
    }

    fn ranges(&self) -> &MotionRanges {
        &self.fw.ranges
    }

    fn reply_motor_id(&self, frame: &CanFrame) -> Result<u8, FrameDecodeError> {
        standard(frame, self.fw.reply_len)?;
        check_motor_id(u32::from(frame.data[0]))
    }

    fn request_motor_id(&self, frame: &CanFrame) -> Result<u8, FrameDecodeError> {
        standard(frame, 8)?;
        check_motor_id(frame.id)
    }

    fn encode_request(&self, _host_id: u8, motor_id: u8, req: &MotorRequest) -> CanFrame {
        let data = match req {
            MotorRequest::Motion(c) => pack_motion(c, &self.fw.ranges),
            MotorRequest::Enable => special(SPECIAL_ENTER),
            MotorRequest::Stop { .. } => special(SPECIAL_EXIT),
            MotorRequest::SetZero => special(SPECIAL_ZERO),
        };
        CanFrame::new(u32::from(motor_id), false, data)
    }

    fn decode_feedback(&self, frame: &CanFrame) -> Result<(u8, MotorFeedback), FrameDecodeError> {
        let motor = self.reply_motor_id(frame)?;
        let r = &self.fw.ranges;
        let d = &frame.data;
        let long = self.fw.reply_len == MIT_REPLY_LEN_CUBEMARS;
        let p = (u32::from(d[1]) << 8) | u32::from(d[2]);
        let v = (u32::from(d[3]) << 4) | (u32::from(d[4]) >> 4);
        let i = ((u32::from(d[4]) & 0xF) << 8) | u32::from(d[5]);
        let fb = MotorFeedback {
            q_rad: dec(p, r.q_rad, 16),
            dq_rad_s: dec(v, r.dq_rad_s, 12),
            tau_nm: dec(i, r.reply_tau_nm, 12),
            temperature_c: if long {
                f64::from(d[6]) - CUBEMARS_TEMPERATURE_OFFSET_C
            } else {
                0.0
            },
            fault_bits: if long { cubemars_fault_bits(d[7]) } else { 0 },
            mode: MODE_NOT_REPORTED,
        };
        Ok((motor, fb))
    }

    fn decode_request(&self, frame: &CanFrame) -> Result<(u8, MotorRequest), FrameDecodeError> {
        let motor = self.request_motor_id(frame)?;
        let r = &self.fw.ranges;
        let d = &frame.data;
        if d[..7] == SPECIAL_PREFIX {
            match d[7] {
                SPECIAL_ENTER => return Ok((motor, MotorRequest::Enable)),
                SPECIAL_EXIT => {
                    return Ok((
                        motor,
                        MotorRequest::Stop {
                            clear_faults: false,
                        },
                    ));
                }
                SPECIAL_ZERO => return Ok((motor, MotorRequest::SetZero)),
                _ => {}
            }
        }
        let p = (u32::from(d[0]) << 8) | u32::from(d[1]);
        let v = (u32::from(d[2]) << 4) | (u32::from(d[3]) >> 4);
        let kp = ((u32::from(d[3]) & 0xF) << 8) | u32::from(d[4]);
        let kd = (u32::from(d[5]) << 4) | (u32::from(d[6]) >> 4);
        let t = ((u32::from(d[6]) & 0xF) << 8) | u32::from(d[7]);
        Ok((
            motor,
            MotorRequest::Motion(MotorCommand {
                q_rad: dec(p, r.q_rad, 16),
                dq_rad_s: dec(v, r.dq_rad_s, 12),
                kp_nm_rad: dec(kp, r.kp_nm_rad, 12),
                kd_nm_s_rad: dec(kd, r.kd_nm_s_rad, 12),
                tau_ff_nm: dec(t, r.tau_nm, 12),
            }),
        ))
    }

    fn encode_feedback(&self, host_id: u8, motor_id: u8, fb: &MotorFeedback) -> CanFrame {
        let r = &self.fw.ranges;
        let p = enc(fb.q_rad, r.q_rad, 16);
        let v = enc(fb.dq_rad_s, r.dq_rad_s, 12);
        let i = enc(fb.tau_nm, r.reply_tau_nm, 12);
        let mut data = [
            motor_id,
            (p >> 8) as u8,
            (p & 0xFF) as u8,
            (v >> 4) as u8,
            (((v & 0xF) << 4) | (i >> 8)) as u8,
            (i & 0xFF) as u8,
            0,
            0,
        ];
        if self.fw.reply_len == MIT_REPLY_LEN_CUBEMARS {
            // Below -40 C or NaN reads -40 C, above 215 C saturates.
            data[6] = float_to_uint(
                fb.temperature_c + CUBEMARS_TEMPERATURE_OFFSET_C,
                0.0,
                255.0,
                8,
            ) as u8;
            data[7] = cubemars_error_code(fb.fault_bits);
        }
        CanFrame {
            id: u32::from(host_id),
            extended: false,
            len: self.fw.reply_len,
            data,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: MitCheetah = MitCheetah::BEN_KATZ;

    #[test]
    fn golden_motion_frame() {
        // p = 2.5:   (2.5 + 12.5) * 65535 / 25 = 39321.0 -> 0x9999 (16 bit)
        // v = 13:    (13 + 65) * 4095 / 130     = 2457.0  -> 0x999  (12 bit)
        // kp = 100:  100 * 4095 / 500           = 819.0   -> 0x333
        // kd = 1:    1 * 4095 / 5               = 819.0   -> 0x333
        // t = 6:     (6 + 18) * 4095 / 36       = 2730.0  -> 0xAAA
        // bytes: 99 99 | 99 | 9<<4|3 = 93 | 33 | 33 | 3<<4|A = 3A | AA
        let cmd = MotorCommand {
            q_rad: 2.5,
            dq_rad_s: 13.0,
            kp_nm_rad: 100.0,
            kd_nm_s_rad: 1.0,
            tau_ff_nm: 6.0,
        };
        let f = P.encode_request(0, 1, &MotorRequest::Motion(cmd));
        assert_eq!((f.id, f.extended, f.len), (1, false, 8));
        assert_eq!(f.data, [0x99, 0x99, 0x99, 0x93, 0x33, 0x33, 0x3A, 0xAA]);
        let (m, MotorRequest::Motion(back)) = P.decode_request(&f).unwrap() else {
            panic!("not motion");
        };
        assert_eq!(m, 1);
        // All five codes were exact, so the decode is exact up to float rounding.
        assert!((back.q_rad - 2.5).abs() < 1e-12);
        assert!((back.dq_rad_s - 13.0).abs() < 1e-12);
        assert!((back.kp_nm_rad - 100.0).abs() < 1e-12);
        assert!((back.kd_nm_s_rad - 1.0).abs() < 1e-12);
        assert!((back.tau_ff_nm - 6.0).abs() < 1e-12);
    }

    /// Ben Katz's firmware before I_MAX*KT*GR scaling (and most libraries): reply torque +-18.
    const LEGACY: MitCheetah = MitCheetah::new(MitFirmware {
        ranges: MIT_RANGES,
        reply_len: MIT_REPLY_LEN_BEN_KATZ,
    });

    /// CubeMars AK firmware: 8-byte replies (ranges as legacy here; they vary by model).
    const CUBEMARS: MitCheetah = MitCheetah::new(MitFirmware {
        ranges: MIT_RANGES,
        reply_len: MIT_REPLY_LEN_CUBEMARS,
    });

    fn reply(q: f64, dq: f64, tau: f64) -> MotorFeedback {
        MotorFeedback {
            q_rad: q,
            dq_rad_s: dq,
            tau_nm: tau,
            ..MotorFeedback::default()
        }
    }

    #[test]
    fn golden_reply_frame() {
        // p = -2.5: 10 * 65535 / 25 = 26214 = 0x6666; v = -13: 52 * 4095 / 130 = 1638 = 0x666;
        // legacy t = -6 over +-18: 12 * 4095 / 36 = 1365 = 0x555.
        // bytes: 03 | 66 66 | 66 | 6<<4|5 = 65 | 55 ; id = host 0, 6 bytes
        let f = LEGACY.encode_feedback(0, 3, &reply(-2.5, -13.0, -6.0));
        assert_eq!((f.id, f.extended, f.len), (0, false, 6));
        assert_eq!(f.payload(), &[0x03, 0x66, 0x66, 0x66, 0x65, 0x55]);
        let (m, back) = LEGACY.decode_feedback(&f).unwrap();
        assert_eq!(m, 3);
        assert!((back.tau_nm + 6.0).abs() < 1e-12);
        assert_eq!(back.mode, MODE_NOT_REPORTED);
    }

    #[test]
    fn golden_reply_frame_of_the_current_ben_katz_firmware() {
        // Reply torque over +-I_MAX*KT*GR = +-40: t = -6 -> 34 * 4095 / 80 = 1740.375 -> 1740
        // = 0x6CC; t = 20 -> 60 * 4095 / 80 = 3071.25 -> 3071 = 0xBFF.
        let f = P.encode_feedback(0, 3, &reply(-2.5, -13.0, -6.0));
        assert_eq!(f.payload(), &[0x03, 0x66, 0x66, 0x66, 0x66, 0xCC]);
        let f = P.encode_feedback(0, 3, &reply(-2.5, -13.0, 20.0));
        assert_eq!(f.payload(), &[0x03, 0x66, 0x66, 0x66, 0x6B, 0xFF]);
        let (_, back) = P.decode_feedback(&f).unwrap();
        // 20 N m would saturate the legacy +-18 range; here it is within one quantum (0.0195).
        assert!((back.tau_nm - 20.0).abs() < crate::protocol::quantum([-40.0, 40.0], 12));
        // The same bytes read with the legacy range: the 0.45 scale error the setting prevents.
        let (_, legacy) = LEGACY.decode_feedback(&f).unwrap();
        assert!((legacy.tau_nm - 9.0).abs() < 0.01, "{}", legacy.tau_nm);
    }

    #[test]
    fn cubemars_replies_are_8_bytes_with_temperature_and_error_code() {
        // Byte 6: 35 C + 40 = 75 = 0x4B; byte 7: error code 2 (over-current).
        let fb = MotorFeedback {
            temperature_c: 35.0,
            fault_bits: FAULT_OVER_CURRENT,
            ..reply(-2.5, -13.0, -6.0)
        };
        let f = CUBEMARS.encode_feedback(0, 3, &fb);
        assert_eq!(f.len, 8);
        assert_eq!(f.data, [0x03, 0x66, 0x66, 0x66, 0x65, 0x55, 0x4B, 0x02]);
        let (m, back) = CUBEMARS.decode_feedback(&f).unwrap();
        assert_eq!(m, 3);
        assert_eq!(back.temperature_c, 35.0);
        assert_eq!(back.fault_bits, FAULT_OVER_CURRENT);
        // Every error code maps to a fault bit; 3 (over-voltage), 6 and unknown ones to OTHER.
        for (code, bits) in [
            (0, 0),
            (1, FAULT_OVER_TEMPERATURE),
            (2, FAULT_OVER_CURRENT),
            (3, FAULT_OTHER),
            (4, FAULT_UNDER_VOLTAGE),
            (5, FAULT_ENCODER_MAGNETIC),
            (6, FAULT_OTHER),
            (200, FAULT_OTHER),
        ] {
            let mut g = f;
            g.data[7] = code;
            assert_eq!(
                CUBEMARS.decode_feedback(&g).unwrap().1.fault_bits,
                bits,
                "{code}"
            );
        }
        // An 8-byte reply is refused by a 6-byte firmware's codec and the other way round.
        assert_eq!(
            P.decode_feedback(&f),
            Err(FrameDecodeError::WrongLength {
                expected: 6,
                got: 8
            })
        );
        let short = LEGACY.encode_feedback(0, 3, &fb);
        assert_eq!(
            CUBEMARS.decode_feedback(&short),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 6
            })
        );
    }

    #[test]
    fn golden_special_frames() {
        let f = P.encode_request(0, 2, &MotorRequest::Enable);
        assert_eq!(
            (f.id, f.data),
            (2, [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC])
        );
        let f = P.encode_request(0, 2, &MotorRequest::Stop { clear_faults: true });
        assert_eq!(f.data, [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD]);
        // No fault clearing on this wire.
        assert_eq!(
            P.decode_request(&f),
            Ok((
                2,
                MotorRequest::Stop {
                    clear_faults: false
                }
            ))
        );
        let f = P.encode_request(0, 2, &MotorRequest::SetZero);
        assert_eq!(f.data, [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFE]);
        assert_eq!(P.decode_request(&f), Ok((2, MotorRequest::SetZero)));
        let f = P.encode_request(0, 2, &MotorRequest::Enable);
        assert_eq!(P.decode_request(&f), Ok((2, MotorRequest::Enable)));
    }

    #[test]
    fn saturated_motion_never_spells_a_special_frame() {
        // All fields at the top of range; t = 17.97 N m -> code 4092 = 0xFFC.
        let cmd = MotorCommand {
            q_rad: 100.0,
            dq_rad_s: 100.0,
            kp_nm_rad: 1e6,
            kd_nm_s_rad: 1e6,
            tau_ff_nm: 17.97,
        };
        let f = P.encode_request(0, 1, &MotorRequest::Motion(cmd));
        assert_eq!(f.data[7], 0xFB);
        let (_, req) = P.decode_request(&f).unwrap();
        let MotorRequest::Motion(back) = req else {
            panic!("saturated motion decoded as {req:?}");
        };
        assert!((back.tau_ff_nm - 17.97).abs() < 4.0 * quantum_t());
        // Top torque too.
        let f = P.encode_request(
            0,
            1,
            &MotorRequest::Motion(MotorCommand {
                tau_ff_nm: 18.0,
                ..cmd
            }),
        );
        assert_eq!(f.data[7], 0xFF, "0xFF is not special and stays");
        assert!(matches!(
            P.decode_request(&f),
            Ok((1, MotorRequest::Motion(_)))
        ));
    }

    fn quantum_t() -> f64 {
        crate::protocol::quantum(MIT_RANGES.tau_nm, 12)
    }

    #[test]
    fn malformed_frames_rejected() {
        let good = P.encode_feedback(0, 1, &MotorFeedback::default());
        let mut f = good;
        f.len = 8;
        assert_eq!(
            P.decode_feedback(&f),
            Err(FrameDecodeError::WrongLength {
                expected: 6,
                got: 8
            })
        );
        let mut f = good;
        f.extended = true;
        assert_eq!(
            P.decode_feedback(&f),
            Err(FrameDecodeError::WrongIdFormat { extended: true })
        );
        let mut f = good;
        f.id = 0x900;
        assert_eq!(
            P.decode_feedback(&f),
            Err(FrameDecodeError::IdOutOfRange(0x900))
        );
        let mut f = good;
        f.data[0] = 0;
        assert_eq!(P.decode_feedback(&f), Err(FrameDecodeError::BadMotorId(0)));
        f.data[0] = 0xC8;
        assert_eq!(
            P.decode_feedback(&f),
            Err(FrameDecodeError::BadMotorId(200))
        );
        // A command seen on the reply path has the wrong length.
        let cmd = P.encode_request(0, 1, &MotorRequest::Enable);
        assert!(matches!(
            P.decode_feedback(&cmd),
            Err(FrameDecodeError::WrongLength { .. })
        ));
        // Motor side: command to id 0 or id 0x200, short command.
        let f = P.encode_request(0, 0, &MotorRequest::Enable);
        assert_eq!(P.decode_request(&f), Err(FrameDecodeError::BadMotorId(0)));
        let mut f = P.encode_request(0, 1, &MotorRequest::Enable);
        f.id = 0x200;
        assert_eq!(
            P.decode_request(&f),
            Err(FrameDecodeError::BadMotorId(0x200))
        );
        assert!(matches!(
            P.decode_request(&good),
            Err(FrameDecodeError::WrongLength { .. })
        ));
    }
}
