use super::*;
use crate::DriverConfig;
use crate::protocol::{CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD, MotorCommand};

fn shipped(name: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config")
        .join(name);
    std::fs::read_to_string(path).unwrap()
}

fn load(text: &str) -> Result<DriverConfig, String> {
    // The message with its causes, as a binary prints it (`{:#}` of anyhow).
    DriverConfig::from_toml_str(text, "test.toml")
        .map_err(|e| format!("{:#}", anyhow::Error::new(e)))
}

/// The shipped text without its trailing `[cybergear]` table.
fn without_cybergear(text: &str) -> &str {
    &text[..text.find("\n[cybergear]").unwrap()]
}

#[test]
fn shipped_configs_use_the_manuals_tables() {
    for name in ["sim.toml", "robot.toml"] {
        let cfg = load(&shipped(name)).unwrap();
        for row in cfg.codecs() {
            for c in row {
                assert_eq!(c, MotorCodec::CyberGear(CyberGear::TABLES), "{name}");
            }
        }
        // The explicit table and no table at all are the same wire.
        let bare = load(without_cybergear(&shipped(name))).unwrap();
        assert_eq!(bare.cybergear, None);
        assert_eq!(bare.codecs(), cfg.codecs());
    }
}

#[test]
fn a_cybergear_range_is_per_motor() {
    let text = shipped("sim.toml").replacen(
        "[\"4pi\", \"4pi\", \"4pi\"],   # FL",
        "[\"4pi\", 12.5, \"4pi\"],   # FL",
        1,
    );
    let cfg = load(&text).unwrap();
    let codecs = cfg.codecs();
    assert_eq!(
        codecs[1][1].ranges().q_rad,
        [
            -CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD,
            CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD
        ]
    );
    for (leg, row) in codecs.iter().enumerate() {
        for (m, c) in row.iter().enumerate() {
            if (leg, m) != (1, 1) {
                assert_eq!(c.ranges().q_rad[1], CYBERGEAR_Q_MAX_TABLES_RAD);
            }
        }
    }
    // The driver core sends FL hip its angle over +-12.5 and reads its replies the same way.
    let core = crate::DriverCore::new(cfg).unwrap();
    let cmd = MotorCommand {
        q_rad: 1.0,
        ..MotorCommand::default()
    };
    let f = core.codecs()[1][1].encode_request(253, 2, &MotorRequest::Motion(cmd));
    let sample = CyberGear::new(CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD);
    let (_, MotorRequest::Motion(back)) = sample.decode_request(&f).unwrap() else {
        panic!("not motion");
    };
    assert!((back.q_rad - 1.0).abs() < 4e-4);
}

#[test]
fn bad_wire_settings_are_refused_naming_the_field() {
    let text = shipped("sim.toml");
    let err = |t: &str| load(t).unwrap_err();
    for bad in ["0.0", "-12.5", "\"12.5\"", "\"pi\"", "1e9", "nan"] {
        let t = text.replacen(
            "[\"4pi\", \"4pi\", \"4pi\"],   # RR",
            &format!("[\"4pi\", \"4pi\", {bad}],   # RR"),
            1,
        );
        let e = err(&t);
        assert!(e.contains("q_max_rad"), "{bad}: {e}");
    }
    // Unknown keys, a table of the other protocol.
    let e = err(&format!("{text}unknown = 1\n"));
    assert!(e.contains("unknown"), "{e}");
    let e = err(&format!("{text}\n{BEN_KATZ_TABLE}"));
    assert!(e.contains("config field `mit`"), "{e}");
    // A joint limit outside a narrow range is refused.
    let e = err(&text.replacen(
        "[\"4pi\", \"4pi\", \"4pi\"],   # FR",
        "[\"4pi\", 2.0, \"4pi\"],   # FR",
        1,
    ));
    assert!(e.contains("safety.joint_limits_rad[0][1]"), "{e}");
}

fn mit_text(table: &str) -> String {
    let base = without_cybergear(&shipped("sim.toml"))
        .replace("protocol = \"cybergear\"", "protocol = \"mit\"");
    format!("{base}\n{table}")
}

const BEN_KATZ_TABLE: &str = "[mit]
q_max_rad = 12.5
dq_max_rad_s = 65.0
kp_max_nm_rad = 500.0
kd_max_nm_s_rad = 5.0
tau_max_nm = 18.0
reply_tau_max_nm = 40.0
reply_len = 6
";

#[test]
fn mit_firmware_settings_load_and_default_to_the_current_ben_katz_firmware() {
    let bare = load(&mit_text("")).unwrap();
    assert_eq!(bare.codecs()[0][0], MotorCodec::Mit(MitCheetah::BEN_KATZ));
    assert_eq!(bare.codecs()[0][0].ranges().reply_tau_nm, [-40.0, 40.0]);
    let explicit = load(&mit_text(BEN_KATZ_TABLE)).unwrap();
    assert_eq!(explicit.codecs(), bare.codecs());

    let cubemars = load(&mit_text(
        &BEN_KATZ_TABLE
            .replace("reply_len = 6", "reply_len = 8")
            .replace("dq_max_rad_s = 65.0", "dq_max_rad_s = 50.0"),
    ))
    .unwrap();
    let MotorCodec::Mit(c) = cubemars.codecs()[3][2] else {
        panic!("not mit");
    };
    let f = c.encode_feedback(0, 3, &MotorFeedback::default());
    assert_eq!(f.len, 8);
    assert_eq!(c.ranges().dq_rad_s, [-50.0, 50.0]);

    let err = |t: &str| load(&mit_text(t)).unwrap_err();
    let e = err(&BEN_KATZ_TABLE.replace("reply_len = 6", "reply_len = 7"));
    assert!(e.contains("mit.reply_len"), "{e}");
    let e = err(&BEN_KATZ_TABLE.replace("reply_tau_max_nm = 40.0", "reply_tau_max_nm = 0.0"));
    assert!(e.contains("mit.reply_tau_max_nm"), "{e}");
    let e = err(&BEN_KATZ_TABLE.replace("reply_len = 6", ""));
    assert!(e.contains("reply_len"), "{e}");
    let e = err(&format!("{BEN_KATZ_TABLE}firmware = \"x\"\n"));
    assert!(e.contains("firmware"), "{e}");
    // The safety limits must fit the configured command ranges: kd 5 > 4.
    let e = err(&BEN_KATZ_TABLE.replace("kd_max_nm_s_rad = 5.0", "kd_max_nm_s_rad = 4.0"));
    assert!(e.contains("safety.kd_max_nm_s_rad"), "{e}");
    // A [cybergear] table with protocol = "mit".
    let e = load(&format!(
        "{}\n[cybergear]\nq_max_rad = [[12.5, 12.5, 12.5], [12.5, 12.5, 12.5], [12.5, 12.5, 12.5], [12.5, 12.5, 12.5]]\n",
        mit_text("")
    ))
    .unwrap_err();
    assert!(e.contains("cybergear"), "{e}");
}

#[test]
fn a_reply_with_an_unknown_motor_id_never_picks_a_codec() {
    let cg = MotorCodec::CyberGear(CyberGear::TABLES);
    let f = cg.encode_feedback(253, 0, &MotorFeedback::default());
    assert_eq!(cg.reply_motor_id(&f), Err(FrameDecodeError::BadMotorId(0)));
    let mit = MotorCodec::Mit(MitCheetah::BEN_KATZ);
    let mut f = mit.encode_feedback(0, 1, &MotorFeedback::default());
    f.len = 8;
    assert!(matches!(
        mit.reply_motor_id(&f),
        Err(FrameDecodeError::WrongLength { .. })
    ));
}
