//! Round trips over the full ranges for both protocols: error <= one quantum.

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
    check("tau", b.tau_nm, fb.tau_nm, quantum(r.tau_nm, bits[2]))?;
    Ok(())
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
        command_round_trip(&CyberGear, [16; 5], id, c)?;
    }

    #[test]
    fn mit_command_round_trip(c in command(&MIT_RANGES), id in 1u8..=MAX_MOTOR_ID) {
        command_round_trip(&MitCheetah, [16, 12, 12, 12, 12], id, c)?;
    }

    #[test]
    fn cybergear_feedback_round_trip(
        q in within(CYBERGEAR_RANGES.q_rad), dq in within(CYBERGEAR_RANGES.dq_rad_s),
        tau in within(CYBERGEAR_RANGES.tau_nm), temp in 0.0..200.0f64,
        fault in 0u8..64, mode in 0u8..4, id in 1u8..=MAX_MOTOR_ID,
    ) {
        let fb = MotorFeedback { q_rad: q, dq_rad_s: dq, tau_nm: tau, temperature_c: temp, fault_bits: fault, mode };
        feedback_round_trip(&CyberGear, [16; 3], id, fb)?;
        let (_, b) = CyberGear.decode_feedback(&CyberGear.encode_feedback(0x21, id, &fb)).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!((b.temperature_c - temp).abs() <= 0.05 + 1e-9);
        prop_assert_eq!((b.fault_bits, b.mode), (fault, mode));
    }

    #[test]
    fn mit_feedback_round_trip(
        q in within(MIT_RANGES.q_rad), dq in within(MIT_RANGES.dq_rad_s),
        tau in within(MIT_RANGES.tau_nm), id in 1u8..=MAX_MOTOR_ID,
    ) {
        let fb = MotorFeedback { q_rad: q, dq_rad_s: dq, tau_nm: tau, ..MotorFeedback::default() };
        feedback_round_trip(&MitCheetah, [16, 12, 12], id, fb)?;
    }

    /// Arbitrary bytes never panic either decoder, and whatever decodes is finite.
    #[test]
    fn arbitrary_frames_never_panic(id in any::<u32>(), ext in any::<bool>(), len in 0u8..=12, data in any::<[u8; 8]>()) {
        let f = CanFrame { id, extended: ext, len, data };
        for kind in [ProtocolKind::CyberGear, ProtocolKind::Mit] {
            let p = kind.protocol();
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
        for kind in [ProtocolKind::CyberGear, ProtocolKind::Mit] {
            let p = kind.protocol();
            let r = p.ranges();
            let (_, req) = p.decode_request(&p.encode_request(1, 1, &MotorRequest::Motion(c))).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let MotorRequest::Motion(b) = req else { return Err(TestCaseError::fail("not motion")) };
            prop_assert!((r.tau_nm[0]..=r.tau_nm[1]).contains(&b.tau_ff_nm));
            prop_assert!((r.kp_nm_rad[0]..=r.kp_nm_rad[1]).contains(&b.kp_nm_rad));
        }
    }
}
