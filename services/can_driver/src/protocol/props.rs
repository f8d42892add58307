//! Round trips over the full ranges for both protocols and every wire setting (CyberGear
//! position range +-4 pi and +-12.5; MIT Ben Katz current, legacy +-18 and CubeMars 8-byte
//! replies): error <= one quantum.

use super::*;
use proptest::prelude::*;

fn within(r: [f64; 2]) -> impl Strategy<Value = f64> {
    r[0]..=r[1]
}

fn check(name: &str, got: f64, want: f64, q: f64) -> Result<(), TestCaseError> {
    prop_assert!(
        (got - want).abs() <= q,
        "{name}: got {got}, want {want}, quantum {q}"
    );
    Ok(())
}

fn command_round_trip(
    p: &dyn MotorProtocol,
    bits: [u32; 5],
    id: u8,
    c: MotorCommand,
) -> Result<(), TestCaseError> {
    let r = p.ranges();
    let f = p.encode_request(0x21, id, &MotorRequest::Motion(c));
    prop_assert!(f.is_well_formed());
    let (m, req) = p
        .decode_request(&f)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(m, id);
    let MotorRequest::Motion(b) = req else {
        return Err(TestCaseError::fail(format!("decoded {req:?}")));
    };
    check("q", b.q_rad, c.q_rad, quantum(r.q_rad, bits[0]))?;
    check("dq", b.dq_rad_s, c.dq_rad_s, quantum(r.dq_rad_s, bits[1]))?;
    check(
        "kp",
        b.kp_nm_rad,
        c.kp_nm_rad,
        quantum(r.kp_nm_rad, bits[2]),
    )?;
    check(
        "kd",
        b.kd_nm_s_rad,
        c.kd_nm_s_rad,
        quantum(r.kd_nm_s_rad, bits[3]),
    )?;
    // MIT may lower a saturated torque by up to 3 codes to avoid the special frames.
    let slack = if p.name() == "mit" { 4.0 } else { 1.0 };
    check(
        "tau",
        b.tau_ff_nm,
        c.tau_ff_nm,
        slack * quantum(r.tau_nm, bits[4]),
    )?;
    Ok(())
}

fn feedback_round_trip(
    p: &dyn MotorProtocol,
    bits: [u32; 3],
    id: u8,
    fb: MotorFeedback,
) -> Result<(), TestCaseError> {
    let r = p.ranges();
    let f = p.encode_feedback(0x21, id, &fb);
    prop_assert!(f.is_well_formed());
    let (m, b) = p
        .decode_feedback(&f)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(m, id);
    check("q", b.q_rad, fb.q_rad, quantum(r.q_rad, bits[0]))?;
    check("dq", b.dq_rad_s, fb.dq_rad_s, quantum(r.dq_rad_s, bits[1]))?;
    check("tau", b.tau_nm, fb.tau_nm, quantum(r.reply_tau_nm, bits[2]))?;
    Ok(())
}

/// Every setting the config can give, one codec each.
fn cybergear_settings() -> [CyberGear; 2] {
    [
        CyberGear::TABLES,
        CyberGear::new(CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD),
    ]
}

fn mit_settings() -> [MitCheetah; 3] {
    let legacy = MitWireConfig {
        reply_tau_max_nm: 18.0,
        ..MitWireConfig::default()
    };
    let cubemars = MitWireConfig {
        dq_max_rad_s: 50.0,
        reply_len: MIT_REPLY_LEN_CUBEMARS,
        ..legacy.clone()
    };
    [
        MitCheetah::BEN_KATZ,
        MitCheetah::new(legacy.firmware()),
        MitCheetah::new(cubemars.firmware()),
    ]
}

fn all_codecs() -> Vec<MotorCodec> {
    let mut v: Vec<MotorCodec> = cybergear_settings()
        .into_iter()
        .map(MotorCodec::CyberGear)
        .collect();
    v.extend(mit_settings().into_iter().map(MotorCodec::Mit));
    v
}

/// A point of `r` given as fractions of each range in [0, 1].
fn at(r: [f64; 2], u: f64) -> f64 {
    r[0] + u * (r[1] - r[0])
}

fn command_at(r: &MotionRanges, u: [f64; 5]) -> MotorCommand {
    MotorCommand {
        q_rad: at(r.q_rad, u[0]),
        dq_rad_s: at(r.dq_rad_s, u[1]),
        kp_nm_rad: at(r.kp_nm_rad, u[2]),
        kd_nm_s_rad: at(r.kd_nm_s_rad, u[3]),
        tau_ff_nm: at(r.tau_nm, u[4]),
    }
}

fn command(r: &'static MotionRanges) -> impl Strategy<Value = MotorCommand> {
    (
        within(r.q_rad),
        within(r.dq_rad_s),
        within(r.kp_nm_rad),
        within(r.kd_nm_s_rad),
        within(r.tau_nm),
    )
        .prop_map(|(q, dq, kp, kd, t)| MotorCommand {
            q_rad: q,
            dq_rad_s: dq,
            kp_nm_rad: kp,
            kd_nm_s_rad: kd,
            tau_ff_nm: t,
        })
}

proptest! {
    #[test]
    fn cybergear_command_round_trip(c in command(&CYBERGEAR_RANGES), id in 1u8..=MAX_MOTOR_ID) {
        command_round_trip(&CyberGear::TABLES, [16; 5], id, c)?;
    }

    #[test]
    fn mit_command_round_trip(c in command(&MIT_RANGES), id in 1u8..=MAX_MOTOR_ID) {
        command_round_trip(&MitCheetah::BEN_KATZ, [16, 12, 12, 12, 12], id, c)?;
    }

    #[test]
    fn cybergear_feedback_round_trip(
        q in within(CYBERGEAR_RANGES.q_rad), dq in within(CYBERGEAR_RANGES.dq_rad_s),
        tau in within(CYBERGEAR_RANGES.tau_nm), temp in 0.0..200.0f64,
        fault in 0u8..64, mode in 0u8..4, id in 1u8..=MAX_MOTOR_ID,
    ) {
        let fb = MotorFeedback { q_rad: q, dq_rad_s: dq, tau_nm: tau, temperature_c: temp, fault_bits: fault, mode };
        let p = CyberGear::TABLES;
        feedback_round_trip(&p, [16; 3], id, fb)?;
        let (_, b) = p.decode_feedback(&p.encode_feedback(0x21, id, &fb)).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!((b.temperature_c - temp).abs() <= 0.05 + 1e-9);
        prop_assert_eq!((b.fault_bits, b.mode), (fault, mode));
    }

    #[test]
    fn mit_feedback_round_trip(
        q in within(MIT_RANGES.q_rad), dq in within(MIT_RANGES.dq_rad_s),
        tau in within(MIT_RANGES.tau_nm), id in 1u8..=MAX_MOTOR_ID,
    ) {
        let fb = MotorFeedback { q_rad: q, dq_rad_s: dq, tau_nm: tau, ..MotorFeedback::default() };
        feedback_round_trip(&MitCheetah::BEN_KATZ, [16, 12, 12], id, fb)?;
    }

    /// Each configurable setting round-trips commands and replies over its own full ranges.
    #[test]
    fn every_wire_setting_round_trips(
        uc in prop::array::uniform5(0.0..=1.0f64), ur in prop::array::uniform3(0.0..=1.0f64),
        temp in -40.0..200.0f64, fault in prop::sample::select(vec![0u8, FAULT_OVER_TEMPERATURE,
            FAULT_OVER_CURRENT, FAULT_UNDER_VOLTAGE, FAULT_ENCODER_MAGNETIC, FAULT_OTHER]),
        id in 1u8..=MAX_MOTOR_ID,
    ) {
        for codec in all_codecs() {
            let r = *codec.ranges();
            let cybergear = matches!(codec, MotorCodec::CyberGear(_));
            let bits = if cybergear { [16; 5] } else { [16, 12, 12, 12, 12] };
            command_round_trip(&codec, bits, id, command_at(&r, uc))?;
            let fb = MotorFeedback {
                q_rad: at(r.q_rad, ur[0]),
                dq_rad_s: at(r.dq_rad_s, ur[1]),
                tau_nm: at(r.reply_tau_nm, ur[2]),
                temperature_c: if cybergear { temp.max(0.0) } else { temp },
                fault_bits: fault,
                mode: MODE_RUN,
            };
            feedback_round_trip(&codec, [bits[0], bits[1], bits[4]], id, fb)?;
            let f = codec.encode_feedback(0x21, id, &fb);
            prop_assert_eq!(codec.reply_motor_id(&f), Ok(id));
            let (_, b) = codec.decode_feedback(&f).map_err(|e| TestCaseError::fail(e.to_string()))?;
            if let MotorCodec::Mit(m) = codec && m == mit_settings()[2] {
                // CubeMars: whole degrees of temperature and one error code per reply.
                prop_assert_eq!(f.len, MIT_REPLY_LEN_CUBEMARS);
                prop_assert!((b.temperature_c - temp).abs() <= 0.5 + 1e-9, "{} vs {temp}", b.temperature_c);
                prop_assert_eq!(b.fault_bits, fault);
            }
        }
    }

    /// Arbitrary bytes never panic either decoder, and whatever decodes is finite.
    #[test]
    fn arbitrary_frames_never_panic(id in any::<u32>(), ext in any::<bool>(), len in 0u8..=12, data in any::<[u8; 8]>()) {
        let f = CanFrame { id, extended: ext, len, data };
        for p in all_codecs() {
            if let Ok((m, fb)) = p.decode_feedback(&f) {
                prop_assert!((1..=MAX_MOTOR_ID).contains(&m));
                prop_assert!(fb.q_rad.is_finite() && fb.dq_rad_s.is_finite() && fb.tau_nm.is_finite());
            }
            if let Ok((m, MotorRequest::Motion(c))) = p.decode_request(&f) {
                prop_assert!((1..=MAX_MOTOR_ID).contains(&m));
                prop_assert!(c.q_rad.is_finite() && c.kp_nm_rad >= 0.0 && c.kd_nm_s_rad >= 0.0);
            }
        }
    }

    /// Any f64 at all (NaN, inf, huge) encodes without panicking to an in-range command.
    #[test]
    fn any_input_encodes_in_range(vals in prop::array::uniform5(prop::num::f64::ANY)) {
        let c = MotorCommand { q_rad: vals[0], dq_rad_s: vals[1], kp_nm_rad: vals[2], kd_nm_s_rad: vals[3], tau_ff_nm: vals[4] };
        for p in all_codecs() {
            let r = p.ranges();
            let (_, req) = p.decode_request(&p.encode_request(1, 1, &MotorRequest::Motion(c))).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let MotorRequest::Motion(b) = req else { return Err(TestCaseError::fail("not motion")) };
            prop_assert!((r.tau_nm[0]..=r.tau_nm[1]).contains(&b.tau_ff_nm));
            prop_assert!((r.kp_nm_rad[0]..=r.kp_nm_rad[1]).contains(&b.kp_nm_rad));
        }
    }
}
