//! A [`SerialChain`] from a URDF (parsed by the `urdf-rs` crate; the chain and its
//! kinematics are ours, on nalgebra).
//!
//! The chain runs from a base link (default: the root, the one link no joint has as its
//! child) to a tip link, the controlled frame (default: the deepest link with exactly five
//! movable joints between it and the base; several at the same depth are an error that
//! lists them). Revolute, continuous and prismatic joints move; fixed joints are folded
//! into the transforms around them; planar, floating and spherical joints, mimic joints and
//! links with two parents (closed loops) are refused with an error naming them. Joints may
//! appear in any order in the file. URDF's `rpy` is the fixed-axis roll–pitch–yaw
//! rotation Rz(yaw)·Ry(pitch)·Rx(roll).

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::N_JOINTS;
use super::chain::{ChainJoint, JointKind, SerialChain};

/// Why a URDF could not be made into a five-joint chain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfError {
    /// Not a URDF (XML syntax, a non-numeric value, a missing attribute).
    #[error("not a readable URDF: {0}")]
    Parse(String),
    /// A joint or the caller names a link the URDF does not have.
    #[error("{context} names link {link:?}, which the URDF does not have")]
    UnknownLink {
        /// Where it was named.
        context: String,
        /// The name.
        link: String,
    },
    /// A link is the child of two joints: a closed loop, which a serial chain cannot be.
    #[error(
        "link {link:?} is the child of two joints ({first:?} and {second:?}): closed loops are not supported"
    )]
    Loop {
        /// The link.
        link: String,
        /// One joint.
        first: String,
        /// The other.
        second: String,
    },
    /// No link, or more than one, is nobody's child.
    #[error("the URDF needs exactly one root link (a link that is no joint's child); found {0:?}")]
    Roots(Vec<String>),
    /// The tip is not below the base.
    #[error("link {tip:?} is not below link {base:?}")]
    NotBelow {
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
    },
    /// The chain from base to tip does not have exactly five movable joints.
    #[error("the chain from {base:?} to {tip:?} has {} movable joints ({}); IOM needs exactly 5", .joints.len(), .joints.join(", "))]
    NotFive {
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
        /// The movable joints found, base to tip.
        joints: Vec<String>,
    },
    /// No link has five movable joints above it.
    #[error("no link of the URDF has exactly 5 movable joints between it and {base:?}")]
    NoTip {
        /// Base link.
        base: String,
    },
    /// Several links qualify as the default tip.
    #[error("the tip is ambiguous: {} each have 5 movable joints above them; choose one with --tip", .0.join(", "))]
    AmbiguousTip(Vec<String>),
    /// A joint type that is not one of revolute, continuous, prismatic or fixed.
    #[error(
        "joint {joint:?} is {kind}: only revolute, continuous, prismatic and fixed joints are supported"
    )]
    UnsupportedJoint {
        /// Joint name.
        joint: String,
        /// Its type.
        kind: &'static str,
    },
    /// A mimic joint in the chain (its motion is not independent).
    #[error("joint {joint:?} mimics {mimics:?}: mimic joints are not supported in the chain")]
    Mimic {
        /// Joint name.
        joint: String,
        /// The joint it follows.
        mimics: String,
    },
    /// A zero or non-finite axis, origin or limit.
    #[error("joint {joint:?}: {what}")]
    BadValue {
        /// Joint name.
        joint: String,
        /// What is wrong.
        what: String,
    },
}

/// Which chain of the URDF to take; `None` picks the default (see the module docs).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ChainSpec {
    /// Base link.
    pub base: Option<String>,
    /// Tip link.
    pub tip: Option<String>,
}

/// Deepest element nesting accepted. A URDF nests about five deep; the XML parser under
/// `urdf-rs` recurses per level, so a document nested thousands deep would overflow the
/// stack instead of being refused.
pub const MAX_XML_DEPTH: usize = 64;

/// Parse a URDF (its text) and take its five-joint chain.
pub fn chain_from_urdf(text: &str, spec: &ChainSpec) -> Result<SerialChain, UrdfError> {
    chain_from_robot(&read_robot(text)?, spec)
}

/// Parse a URDF with the nesting guard ([`MAX_XML_DEPTH`]); shared with
/// [`crate::robot::visual`], which reads the same text for the links' visuals.
pub(crate) fn read_robot(text: &str) -> Result<urdf_rs::Robot, UrdfError> {
    let depth = xml_depth(text);
    if depth > MAX_XML_DEPTH {
        return Err(UrdfError::Parse(format!(
            "elements nested {depth} deep (more than {MAX_XML_DEPTH}): not a URDF"
        )));
    }
    urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse(e.to_string()))
}

/// The deepest element nesting of an XML text, by a scan of its tags (comments, CDATA,
/// processing instructions and declarations skipped). Only a guard: malformed markup is
/// the parser's to report, and a `>` inside an attribute value can only make it count
/// less deep than the parser sees, never more.
fn xml_depth(text: &str) -> usize {
    let b = text.as_bytes();
    let (mut depth, mut max) = (0usize, 0usize);
    let mut i = 0;
    let skip_to = |from: usize, end: &[u8]| -> usize {
        b[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(b.len(), |p| from + p + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = skip_to(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i + 2, b">");
        } else {
            // The tag ends at the first `>` (quotes are not tracked: a stray quote must not
            // hide the rest of the text from the guard); `/>` closes it at once.
            let j = b[i..]
                .iter()
                .position(|&c| c == b'>')
                .map_or(b.len(), |p| i + p);
            if j < b.len() && b[j - 1] != b'/' {
                depth += 1;
                max = max.max(depth);
            }
            i = j + 1;
        }
    }
    max
}

fn joint_kind(j: &urdf_rs::Joint) -> Result<Option<JointKind>, UrdfError> {
    use urdf_rs::JointType as T;
    let unsupported = |kind| UrdfError::UnsupportedJoint {
        joint: j.name.clone(),
        kind,
    };
    Ok(match j.joint_type {
        T::Revolute => Some(JointKind::Revolute),
        T::Continuous => Some(JointKind::Continuous),
        T::Prismatic => Some(JointKind::Prismatic),
        T::Fixed => None,
        T::Floating => return Err(unsupported("floating")),
        T::Planar => return Err(unsupported("planar")),
        T::Spherical => return Err(unsupported("spherical")),
    })
}

/// The joint's `<origin>` as an isometry.
fn origin(j: &urdf_rs::Joint) -> Result<Isometry3<f64>, UrdfError> {
    let (xyz, rpy) = (j.origin.xyz.0, j.origin.rpy.0);
    if xyz.iter().chain(&rpy).any(|v| !v.is_finite()) {
        return Err(UrdfError::BadValue {
            joint: j.name.clone(),
            what: format!("origin xyz {xyz:?} rpy {rpy:?} is not finite"),
        });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    ))
}

fn chain_from_robot(robot: &urdf_rs::Robot, spec: &ChainSpec) -> Result<SerialChain, UrdfError> {
    let links: BTreeSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    // child link → its joint; a second parent is a loop.
    let mut parent_joint: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
    for j in &robot.joints {
        for (context, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(link.as_str()) {
                return Err(UrdfError::UnknownLink {
                    context: format!("joint {:?} ({context})", j.name),
                    link: link.clone(),
                });
            }
        }
        if let Some(first) = parent_joint.insert(&j.child.link, j) {
            return Err(UrdfError::Loop {
                link: j.child.link.clone(),
                first: first.name.clone(),
                second: j.name.clone(),
            });
        }
    }
    let roots: Vec<&str> = links
        .iter()
        .copied()
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    let base = match &spec.base {
        Some(b) if links.contains(b.as_str()) => b.as_str(),
        Some(b) => {
            return Err(UrdfError::UnknownLink {
                context: "the base".into(),
                link: b.clone(),
            });
        }
        None if roots.len() == 1 => roots[0],
        None => {
            return Err(UrdfError::Roots(
                roots.iter().map(|s| s.to_string()).collect(),
            ));
        }
    };
    // The joints from `link` up to `base`, tip first; `None` if `base` is not above it.
    // (Walking up terminates: every link has one parent joint, and a cycle would give
    // some link two parents or leave no root, both refused above or by the step bound.)
    let path_up = |link: &str| -> Option<Vec<&urdf_rs::Joint>> {
        let mut path = Vec::new();
        let mut at = link;
        while at != base {
            let j = parent_joint.get(at)?;
            path.push(*j);
            at = &j.parent.link;
            if path.len() > robot.joints.len() {
                return None;
            }
        }
        Some(path)
    };
    let movable = |path: &[&urdf_rs::Joint]| -> Result<usize, UrdfError> {
        let mut n = 0;
        for j in path {
            n += usize::from(joint_kind(j)?.is_some());
        }
        Ok(n)
    };
    let tip = match &spec.tip {
        Some(t) if links.contains(t.as_str()) => t.as_str(),
        Some(t) => {
            return Err(UrdfError::UnknownLink {
                context: "the tip".into(),
                link: t.clone(),
            });
        }
        None => {
            let mut best: Vec<(&str, usize)> = Vec::new();
            for &l in &links {
                let Some(path) = path_up(l) else { continue };
                // A joint that is not supported only matters if it is in the chain.
                if movable(&path).ok() == Some(N_JOINTS) {
                    best.push((l, path.len()));
                }
            }
            let Some(depth) = best.iter().map(|b| b.1).max() else {
                return Err(UrdfError::NoTip {
                    base: base.to_string(),
                });
            };
            let deepest: Vec<&str> = best.iter().filter(|b| b.1 == depth).map(|b| b.0).collect();
            if deepest.len() > 1 {
                return Err(UrdfError::AmbiguousTip(
                    deepest.iter().map(|s| s.to_string()).collect(),
                ));
            }
            deepest[0]
        }
    };
    let mut path = path_up(tip).ok_or_else(|| UrdfError::NotBelow {
        base: base.to_string(),
        tip: tip.to_string(),
    })?;
    path.reverse();
    let mut names = Vec::new();
    for j in &path {
        if joint_kind(j)?.is_some() {
            names.push(j.name.clone());
        }
    }
    if names.len() != N_JOINTS {
        return Err(UrdfError::NotFive {
            base: base.to_string(),
            tip: tip.to_string(),
            joints: names,
        });
    }
    // Fold each run of fixed joints into the next movable joint's origin (or the tip).
    let mut pending = Isometry3::identity();
    let mut joints = Vec::with_capacity(N_JOINTS);
    for j in path {
        let o = origin(j)?;
        let Some(kind) = joint_kind(j)? else {
            pending *= o;
            continue;
        };
        if let Some(m) = &j.mimic {
            return Err(UrdfError::Mimic {
                joint: j.name.clone(),
                mimics: m.joint.clone(),
            });
        }
        let a = Vector3::from(j.axis.xyz.0);
        let norm = a.norm();
        if !(norm.is_finite() && norm > 1e-9) {
            return Err(UrdfError::BadValue {
                joint: j.name.clone(),
                what: format!("axis {:?} is zero or not finite", j.axis.xyz.0),
            });
        }
        let limits = match kind {
            JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
            _ => {
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                // URDF 1.2 writes an omitted limit as infinite; NaN or lo > hi is wrong.
                if lo.is_nan() || hi.is_nan() || lo > hi {
                    return Err(UrdfError::BadValue {
                        joint: j.name.clone(),
                        what: format!("limits [{lo}, {hi}] are not an interval"),
                    });
                }
                (lo, hi)
            }
        };
        let v = j.limit.velocity;
        joints.push(ChainJoint {
            name: j.name.clone(),
            kind,
            parent_from_joint: pending * o,
            axis: a / norm,
            limits,
            velocity_limit: (v.is_finite() && v > 0.0).then_some(v),
        });
        pending = Isometry3::identity();
    }
    // Five by the count above, so the conversion gives the chain; the error only keeps
    // a miscount from panicking.
    let joints: [ChainJoint; N_JOINTS] =
        joints
            .try_into()
            .map_err(|j: Vec<ChainJoint>| UrdfError::NotFive {
                base: base.to_string(),
                tip: tip.to_string(),
                joints: j.into_iter().map(|j| j.name).collect(),
            })?;
    Ok(SerialChain::new(
        robot.name.clone(),
        base,
        tip,
        joints,
        pending,
    ))
}
