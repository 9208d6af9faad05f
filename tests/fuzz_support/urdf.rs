//! URDF text: the SO-100's and a small generated chain as seeds, damaged at the XML level
//! (numbers replaced by garbage, huge or non-finite tokens, joint types changed, elements
//! deleted or duplicated, links renamed, truncation, markup characters), and the check of
//! `chain_from_urdf` and of the kinematics of whatever it accepts.

use iom_viz::robot::Joints;
use iom_viz::robot::chain::KinematicsError;
use iom_viz::robot::urdf::{ChainSpec, chain_from_urdf};

use super::{Outcome, Rng, clip};

/// The SO-100 arm's URDF (Apache-2.0, assets/robots/so100).
pub const SO100: &str = include_str!("../../assets/robots/so100/so100.urdf");

/// A minimal valid chain: five continuous joints, one fixed joint, no visuals.
pub fn small_chain() -> String {
    let mut s = String::from(r#"<robot name="small">"#);
    for i in 0..7 {
        s.push_str(&format!("<link name=\"l{i}\"/>\n"));
    }
    for i in 0..6 {
        let kind = if i == 3 { "fixed" } else { "continuous" };
        s.push_str(&format!(
            "<joint name=\"j{i}\" type=\"{kind}\"><parent link=\"l{i}\"/><child link=\"l{}\"/>\
             <origin xyz=\"0.1 0.02 0.05\" rpy=\"0.3 -0.2 0.1\"/><axis xyz=\"{} 1 0\"/></joint>\n",
            i + 1,
            i % 2
        ));
    }
    s.push_str("</robot>\n");
    s
}

/// A planar arm (every axis z): its tip can never leave the plane, so κ is undefined at
/// every configuration.
pub fn planar_chain() -> String {
    let mut text = String::from(r#"<robot name="planar">"#);
    for i in 0..6 {
        text.push_str(&format!(r#"<link name="l{i}"/>"#));
    }
    for i in 0..5 {
        text.push_str(&format!(
            r#"<joint name="j{i}" type="continuous"><parent link="l{i}"/><child link="l{}"/><origin xyz="0.2 0 0"/><axis xyz="0 0 1"/></joint>"#,
            i + 1
        ));
    }
    text.push_str("</robot>");
    text
}

const NUMBER_TOKENS: [&str; 14] = [
    "NaN", "inf", "-inf", "1e999", "-1e308", "1e308", "x", "", "0x10", "1,2", "--1", "1e-320", "0",
    "3.14159",
];
const JOINT_TYPES: [&str; 8] = [
    "revolute",
    "continuous",
    "prismatic",
    "fixed",
    "planar",
    "floating",
    "spherical",
    "hinge",
];
const MARKUP: [&str; 8] = ["<", ">", "&", "\"", "'", "<!--", "]]>", "\u{0}"];

/// The byte ranges of the numbers in attribute values (runs of digits, signs, dots, e).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphabetic()) {
            let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b"+-.eE".contains(&b[j])) {
                j += 1;
            }
            spans.push((start, j));
            i = j;
        } else {
            i += 1;
        }
    }
    spans
}

/// One fuzz input: a seed with 1 to 4 damages.
pub fn urdf_text(rng: &mut Rng) -> String {
    let mut text = if rng.chance(0.5) {
        SO100.to_string()
    } else {
        small_chain()
    };
    for _ in 0..1 + rng.below(4) {
        damage(rng, &mut text);
    }
    text
}

fn boundary(t: &str, rng: &mut Rng) -> usize {
    let mut i = rng.below(t.len() + 1);
    while !t.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn damage(rng: &mut Rng, text: &mut String) {
    match rng.below(8) {
        // A number replaced by a garbage, huge or non-finite token.
        0 | 1 => {
            let spans = number_spans(text);
            if !spans.is_empty() {
                let (a, b) = *rng.pick(&spans);
                let tok: &str = rng.pick::<&str>(&NUMBER_TOKENS);
                text.replace_range(a..b, tok);
            }
        }
        // A joint type changed.
        2 => {
            let at: Vec<usize> = text.match_indices(" type=\"").map(|(i, _)| i + 7).collect();
            if !at.is_empty() {
                let i = *rng.pick(&at);
                let end = text[i..].find('"').map_or(text.len(), |e| i + e);
                let kind: &str = rng.pick::<&str>(&JOINT_TYPES);
                text.replace_range(i..end, kind);
            }
        }
        // An element deleted or duplicated (a line of the text).
        3 => {
            let lines: Vec<&str> = text.lines().collect();
            if !lines.is_empty() {
                let k = rng.below(lines.len());
                let mut out: Vec<&str> = lines.clone();
                if rng.chance(0.5) {
                    out.remove(k);
                } else {
                    out.insert(k, lines[k]);
                }
                *text = out.join("\n");
            }
        }
        // A link name changed where it is used.
        4 => {
            let at: Vec<usize> = text.match_indices("link=\"").map(|(i, _)| i + 6).collect();
            if !at.is_empty() {
                let i = *rng.pick(&at);
                text.insert_str(i, if rng.chance(0.5) { "x" } else { "l0" });
            }
        }
        // Truncated.
        5 => {
            let i = boundary(text, rng);
            text.truncate(i);
        }
        // Markup characters inserted.
        6 => {
            let i = boundary(text, rng);
            let markup: &str = rng.pick::<&str>(&MARKUP);
            text.insert_str(i, markup);
        }
        // A mimic element or deep nesting.
        _ => {
            if rng.chance(0.5) {
                if let Some(i) = text.find("</joint>") {
                    text.insert_str(i, "<mimic joint=\"j0\"/>");
                }
            } else {
                let depth = rng.below(2000);
                let i = text.rfind("</robot>").unwrap_or(text.len());
                let nest = format!("{}{}", "<a>".repeat(depth), "</a>".repeat(depth));
                text.insert_str(i, &nest);
            }
        }
    }
}

/// Run `chain_from_urdf` on one text: an accepted chain has five joints with unit axes and
/// ordered limits, and its kinematics at a few configurations are finite or a typed
/// refusal (never a NaN); a refusal has a non-empty message.
pub fn check_urdf(text: &str) -> Outcome {
    match chain_from_urdf(text, &ChainSpec::default()) {
        Ok(c) => {
            assert_eq!(c.joints.len(), 5);
            for j in &c.joints {
                assert!((j.axis.norm() - 1.0).abs() < 1e-12, "{}", clip(text));
                assert!(j.limits.0 <= j.limits.1);
                assert!(j.velocity_limit.is_none_or(|v| v.is_finite() && v > 0.0));
            }
            for q in [
                Joints::zeros(),
                Joints::from([0.3, -0.2, 0.1, 0.5, -0.4]),
                Joints::from([1e300, 0.0, 0.0, 0.0, 0.0]),
            ] {
                match c.kinematics(&q) {
                    Ok(k) => {
                        assert!(k.pose.p.iter().all(|x| x.is_finite()));
                        assert!(k.jacobian.iter().all(|x| x.is_finite()));
                        match c.kappa(&q) {
                            Ok(kappa) => assert!((kappa.norm() - 1.0).abs() < 1e-9),
                            Err(KinematicsError::Singular(_)) => {}
                            Err(e) => panic!("{e}"),
                        }
                    }
                    Err(e) => assert!(!e.to_string().is_empty()),
                }
            }
            Outcome::Accepted
        }
        Err(e) => {
            assert!(!e.to_string().trim().is_empty());
            Outcome::Rejected
        }
    }
}
