//! The fast decoder of master poses in our recordings
//! (`messages::pose_stamped_compact`) against serde_json, the decoder it stands in for:
//! every message our writer writes decodes to the same message bit for bit, and on any
//! other bytes (mutated, cut short, re-spaced, foreign) the fast path either declines or
//! agrees with serde; it never accepts what serde refuses.
#![cfg(feature = "mcap-native")]

use iom_viz::formats::mcap_native::messages::{
    HeaderMsg, PoseMsg, PoseStampedMsg, QuatMsg, TimeMsg, Vec3Msg, pose_stamped_compact,
};
use proptest::prelude::*;

/// f64 from every corner: any bit pattern that is finite (subnormals, -0, extremes), and
/// the plain values of real poses.
fn any_finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<u64>()
            .prop_map(f64::from_bits)
            .prop_filter("finite", |x| x.is_finite()),
        -2.0f64..2.0,
        Just(0.0),
        Just(-0.0),
        Just(1.0),
        Just(f64::MIN_POSITIVE),
        Just(f64::MAX),
        Just(5e-324),
    ]
}

fn msg() -> impl Strategy<Value = PoseStampedMsg> {
    (
        any::<i64>(),
        any::<u32>(),
        // Printable ASCII without the two characters serde escapes (`"`, `\`): the frame ids
        // our writer is given.
        r#"[ !#-\[\]-~]{0,12}"#,
        proptest::array::uniform7(any_finite()),
    )
        .prop_map(|(sec, nanosec, frame_id, v)| PoseStampedMsg {
            header: HeaderMsg {
                stamp: TimeMsg { sec, nanosec },
                frame_id,
            },
            pose: PoseMsg {
                position: Vec3Msg {
                    x: v[0],
                    y: v[1],
                    z: v[2],
                },
                orientation: QuatMsg {
                    x: v[3],
                    y: v[4],
                    z: v[5],
                    w: v[6],
                },
            },
        })
}

fn bits(m: &PoseStampedMsg) -> (i64, u32, String, [u64; 7]) {
    let (p, q) = (m.pose.position, m.pose.orientation);
    (
        m.header.stamp.sec,
        m.header.stamp.nanosec,
        m.header.frame_id.clone(),
        [p.x, p.y, p.z, q.x, q.y, q.z, q.w].map(f64::to_bits),
    )
}

/// Where the fast path answers, serde gives the same message; where serde refuses, the
/// fast path has declined.
fn agree(data: &[u8]) -> Result<(), TestCaseError> {
    let serde: Result<PoseStampedMsg, _> = serde_json::from_slice(data);
    if let Some(fast) = pose_stamped_compact(data) {
        match serde {
            Ok(s) => prop_assert_eq!(bits(&fast), bits(&s)),
            Err(e) => {
                return Err(TestCaseError::fail(format!(
                    "fast path accepted what serde refuses ({e}): {}",
                    String::from_utf8_lossy(data)
                )));
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// What our writer writes, the fast path reads, exactly.
    #[test]
    fn written_messages_decode_exactly(m in msg()) {
        let data = serde_json::to_vec(&m).unwrap();
        let fast = pose_stamped_compact(&data);
        prop_assert!(fast.is_some(), "declined our own layout: {}", String::from_utf8_lossy(&data));
        prop_assert_eq!(bits(&fast.unwrap()), bits(&m));
        agree(&data)?;
    }

    /// One to three bytes replaced by characters that matter to JSON and numbers.
    #[test]
    fn mutated_messages_agree_with_serde(
        m in msg(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), prop::sample::select(
            b"0123456789-+.eE\"\\,:{}[] \nnulx\x7f\xc3".to_vec())), 1..4),
    ) {
        let mut data = serde_json::to_vec(&m).unwrap();
        for (at, byte) in edits {
            let i = at.index(data.len());
            data[i] = byte;
        }
        agree(&data)?;
    }

    /// A byte inserted or removed, or the message cut short.
    #[test]
    fn shifted_and_cut_messages_agree_with_serde(
        m in msg(),
        at in any::<prop::sample::Index>(),
        byte in prop::sample::select(b"0-.e\" 9}".to_vec()),
        how in 0..3u8,
    ) {
        let mut data = serde_json::to_vec(&m).unwrap();
        let i = at.index(data.len());
        match how {
            0 => data.insert(i, byte),
            1 => { data.remove(i); }
            _ => data.truncate(i),
        }
        agree(&data)?;
    }
}

/// Number forms that JSON allows and forbids, in every numeric field.
#[test]
fn number_forms_agree_with_serde() {
    let template = r#"{"header":{"stamp":{"sec":S,"nanosec":N},"frame_id":"world"},"pose":{"position":{"x":X,"y":0.5,"z":-1},"orientation":{"x":0,"y":0,"z":0,"w":1}}}"#;
    let forms = [
        "0",
        "-0",
        "1",
        "-1",
        "01",
        "-01",
        "1.",
        ".5",
        "1.5",
        "-1.5e3",
        "1e",
        "1e+",
        "1E-7",
        "1e400",
        "-1e400",
        "1e-400",
        "+1",
        "9223372036854775807",
        "9223372036854775808",
        "-9223372036854775808",
        "-9223372036854775809",
        "4294967295",
        "4294967296",
        "0.0",
        "1.0e0",
        "Infinity",
        "NaN",
        "0x10",
        "1_0",
        "",
        " 1",
        "1 ",
    ];
    let mut accepted = 0;
    for field in ["S", "N", "X"] {
        for f in forms {
            let text = template
                .replace(field, f)
                .replace('S', "12")
                .replace('N', "34")
                .replace('X', "0.25");
            agree(text.as_bytes()).unwrap();
            accepted += usize::from(pose_stamped_compact(text.as_bytes()).is_some());
        }
    }
    // The plain forms are taken by the fast path (else it would not be fast).
    assert!(
        accepted >= 20,
        "only {accepted} forms taken by the fast path"
    );
    // Whitespace, another field order, an escape: declined, and serde still reads them.
    for text in [
        r#"{ "header":{"stamp":{"sec":1,"nanosec":2},"frame_id":"w"},"pose":{"position":{"x":1,"y":2,"z":3},"orientation":{"x":0,"y":0,"z":0,"w":1}}}"#,
        r#"{"pose":{"position":{"x":1,"y":2,"z":3},"orientation":{"x":0,"y":0,"z":0,"w":1}},"header":{"stamp":{"sec":1,"nanosec":2},"frame_id":"w"}}"#,
        r#"{"header":{"stamp":{"sec":1,"nanosec":2},"frame_id":"w\u00e9"},"pose":{"position":{"x":1,"y":2,"z":3},"orientation":{"x":0,"y":0,"z":0,"w":1}}}"#,
    ] {
        assert!(pose_stamped_compact(text.as_bytes()).is_none(), "{text}");
        assert!(
            serde_json::from_str::<PoseStampedMsg>(text).is_ok(),
            "{text}"
        );
    }
}
