//! The CAN frame decoders of every configurable wire (CyberGear +-4 pi and +-12.5; MIT Ben Katz,
//! legacy +-18 and CubeMars 8-byte replies), both directions, on arbitrary frames; and the
//! encoders on arbitrary f64 commands.
//!
//! Invariants: nothing panics; a decoded motor id is in 1..=127 and a decoded value finite and
//! inside its wire range; decode -> encode -> decode is the identity; an encoded motion command
//! always decodes as a motion command (MIT: never as a special frame).
#![no_main]

use can_driver::protocol::{
    CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD, CanFrame, CyberGear, MAX_MOTOR_ID, MitCheetah, MitWireConfig,
    MotionRanges, MotorCodec, MotorCommand, MotorProtocol, MotorRequest,
};
use libfuzzer_sys::fuzz_target;

fn codecs() -> [MotorCodec; 5] {
    let legacy = MitWireConfig {
        reply_tau_max_nm: 18.0,
        ..MitWireConfig::default()
    };
    let cubemars = MitWireConfig {
        reply_len: 8,
        ..legacy.clone()
    };
    [
        MotorCodec::CyberGear(CyberGear::TABLES),
        MotorCodec::CyberGear(CyberGear::new(CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD)),
        MotorCodec::Mit(MitCheetah::BEN_KATZ),
        MotorCodec::Mit(MitCheetah::new(legacy.firmware())),
        MotorCodec::Mit(MitCheetah::new(cubemars.firmware())),
    ]
}

fn inside(v: f64, r: [f64; 2]) -> bool {
    v.is_finite() && v >= r[0] && v <= r[1]
}

fn check_command(c: &MotorCommand, r: &MotionRanges) {
    assert!(inside(c.q_rad, r.q_rad), "{c:?}");
    assert!(inside(c.dq_rad_s, r.dq_rad_s), "{c:?}");
    assert!(inside(c.kp_nm_rad, r.kp_nm_rad), "{c:?}");
    assert!(inside(c.kd_nm_s_rad, r.kd_nm_s_rad), "{c:?}");
    assert!(inside(c.tau_ff_nm, r.tau_nm), "{c:?}");
}

fn f64_at(data: &[u8], i: usize) -> f64 {
    let mut b = [0u8; 8];
    for (k, x) in b.iter_mut().enumerate() {
        *x = data.get(i * 8 + k).copied().unwrap_or(0);
    }
    f64::from_le_bytes(b)
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 6 {
        return;
    }
    let mut payload = [0u8; 8];
    for (k, x) in payload.iter_mut().enumerate() {
        *x = data.get(6 + k).copied().unwrap_or(0);
    }
    let frame = CanFrame {
        id: u32::from_le_bytes([data[0], data[1], data[2], data[3]]),
        extended: data[4] & 1 == 1,
        len: data[5],
        data: payload,
    };
    for codec in codecs() {
        let r = *codec.ranges();
        if let Ok((id, fb)) = codec.decode_feedback(&frame) {
            assert!((1..=MAX_MOTOR_ID).contains(&id));
            assert_eq!(codec.reply_motor_id(&frame), Ok(id));
            assert!(inside(fb.q_rad, r.q_rad) && inside(fb.dq_rad_s, r.dq_rad_s));
            assert!(inside(fb.tau_nm, r.reply_tau_nm) && fb.temperature_c.is_finite());
            let again = codec.encode_feedback(0x21, id, &fb);
            assert_eq!(
                codec.decode_feedback(&again),
                Ok((id, fb)),
                "{codec:?} {frame:?}"
            );
        }
        if let Ok((id, req)) = codec.decode_request(&frame) {
            assert!((1..=MAX_MOTOR_ID).contains(&id));
            assert_eq!(codec.request_motor_id(&frame), Ok(id));
            if let MotorRequest::Motion(c) = &req {
                check_command(c, &r);
            }
            let again = codec.encode_request(0x21, id, &req);
            assert_eq!(
                codec.decode_request(&again),
                Ok((id, req)),
                "{codec:?} {frame:?}"
            );
        }
        // Arbitrary numbers (NaN, inf, huge) as a command: in range, and always a motion.
        let c = MotorCommand {
            q_rad: f64_at(data, 1),
            dq_rad_s: f64_at(data, 2),
            kp_nm_rad: f64_at(data, 3),
            kd_nm_s_rad: f64_at(data, 4),
            tau_ff_nm: f64_at(data, 5),
        };
        let f = codec.encode_request(0x21, 1, &MotorRequest::Motion(c));
        assert!(f.is_well_formed());
        match codec.decode_request(&f) {
            Ok((1, MotorRequest::Motion(b))) => check_command(&b, &r),
            other => panic!("{codec:?}: motion {c:?} decoded as {other:?}"),
        }
    }
});
