//! What a URDF arm looks like: every link's `<visual>` elements (boxes, cylinders,
//! spheres, capsules and STL meshes, with their material colours), where each link is at a
//! joint configuration of the [`SerialChain`] taken from the same URDF, and the pure
//! halves of loading meshes (which files a mesh URI may name, and STL bytes to triangles).
//! Collision geometry is ignored. Nothing here reads files or the network: the app reads
//! the bytes (a file next to the URDF, or a fetch in the browser) and hands them in.
//!
//! # Where the links are ([`link_poses`])
//! Poses are in the chain's base frame, reached from the base link by walking the URDF's
//! link tree in both directions: a link below its parent is `parent · origin · motion(v)`,
//! a link above the base is placed by the inverse of that step. The chain's five joints
//! take v = q; every other movable joint (the SO-100's jaw, under a sixth joint) sits at
//! 0 clamped into its limits. Floating, planar and spherical joints, which the chain
//! refuses, are drawn at their origin. A link no path reaches from the base (a second
//! tree of a URDF with several roots) is left out with [`VisualWarning::Unconnected`].
//!
//! # Meshes
//! [`mesh_candidates`] turns a mesh URI into the paths or URLs to try, in order: a
//! relative name is relative to the URDF's folder; `package://pkg/rest` (and Gazebo's
//! `model://`) is tried against the URDF's folder and each of its parents (as the package
//! folder itself, and as a folder holding `pkg`), then against each given package path.
//! [`decode_stl`] reads ascii or binary STL (the `stl_io` crate), applies the URDF's
//! per-axis `scale` (a mirroring scale keeps the faces outward) and computes each face's
//! normal from its vertices, since many exporters leave the stored normals zero.
//! A mesh that cannot be had is drawn as a [`Part::Placeholder`] box with a warning that
//! says why.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::io::{Read, Seek, SeekFrom};
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::chain::{KinematicsError, SerialChain};
use super::model::UrdfArm;
use super::urdf::{ChainSpec, UrdfError, chain_from_urdf, read_robot};
use super::{Joints, N_JOINTS};

/// The colour of a visual without a material colour (light grey, as ROS viewers draw it).
pub const DEFAULT_COLOR: Rgba = Rgba([0.75, 0.75, 0.75, 1.0]);

/// Half the edge of the box drawn in place of a mesh that cannot be drawn, metres.
pub const PLACEHOLDER_HALF: f64 = 0.02;

/// A mesh whose scaled extent exceeds this (metres) is reported as probably written in
/// millimetres ([`VisualWarning::LargeMesh`]): no link of an arm is ten metres long.
pub const LARGE_MESH_M: f64 = 10.0;

/// Segments around a tessellated cylinder, sphere or capsule.
const ROUND_SEGMENTS: usize = 32;

/// An RGBA colour, each channel in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rgba(pub [f32; 4]);

/// A visual's shape, in its own frame (URDF conventions: a box centred on the origin, a
/// cylinder and a capsule along z centred on the origin).
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A box with these edge lengths (x, y, z), metres.
    Box {
        /// Edge lengths.
        size: Vector3<f64>,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Length, metres.
        length: f64,
    },
    /// A capsule along z: a cylinder of `length` with a hemisphere on each end.
    Capsule {
        /// Radius, metres.
        radius: f64,
        /// Length of the cylindrical part, metres.
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius, metres.
        radius: f64,
    },
    /// A mesh file.
    Mesh {
        /// The URI as the URDF writes it.
        uri: String,
        /// Per-axis scale (1, 1, 1 where the URDF gives none).
        scale: Vector3<f64>,
    },
}

/// One `<visual>` of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct Visual {
    /// The visual's `name`, if it has one.
    pub name: Option<String>,
    /// The visual frame in the link frame (`<origin>`).
    pub link_from_visual: Isometry3<f64>,
    /// The shape.
    pub geometry: Geometry,
    /// The colour: the visual's own material colour, else the robot-level material of the
    /// same name, else [`DEFAULT_COLOR`].
    pub color: Rgba,
    /// The material's name, if any.
    pub material: Option<String>,
}

/// A link and its visuals.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkVisuals {
    /// The link name.
    pub name: String,
    /// Its visuals, in the URDF's order.
    pub visuals: Vec<Visual>,
}

/// Why a URDF's visuals could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisualError {
    /// The URDF itself (syntax, a non-numeric value, a link a joint names but the file
    /// does not have, a link with two parents).
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The chain was not taken from this URDF: one of its joints or links is missing here
    /// or not where the chain has it.
    #[error("the chain does not match the URDF: {0}")]
    ChainMismatch(String),
    /// A visual's origin, size or colour is not a finite, meaningful number.
    #[error("link {link:?}: {what}")]
    BadValue {
        /// Link name.
        link: String,
        /// What is wrong.
        what: String,
    },
}

/// Why STL bytes are not a mesh.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StlError {
    /// Shorter than a binary STL's 84-byte header and not ascii STL.
    #[error("{len} bytes: too short for a binary STL (84-byte header) and not ascii STL")]
    TooShort {
        /// Length.
        len: usize,
    },
    /// A binary STL whose triangle count needs more bytes than the file has.
    #[error("binary STL says {triangles} triangles ({need} bytes) but has {len} bytes")]
    Truncated {
        /// The header's count.
        triangles: u32,
        /// Bytes that count needs.
        need: u64,
        /// Bytes present.
        len: usize,
    },
    /// The reader failed (ascii syntax, a non-finite number, a premature end).
    #[error("STL: {0}")]
    Read(String),
    /// A vertex is not finite (after scaling).
    #[error("triangle {0} has a vertex that is not finite")]
    NonFinite(usize),
}

/// Why a mesh URI names nothing that can be tried.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshUriError {
    /// Empty.
    #[error("empty mesh filename")]
    Empty,
    /// `package://` without a package name or a path in it.
    #[error("{0:?}: expected package://PACKAGE/PATH")]
    BadPackage(String),
}

/// Something about the visuals that does not stop the arm from being drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisualWarning {
    /// No file for a mesh was found; a placeholder box is drawn.
    #[error("link {link:?}: mesh {uri:?} not found (tried {})", .tried.join(", "))]
    MissingMesh {
        /// Link name.
        link: String,
        /// The URI.
        uri: String,
        /// What was tried.
        tried: Vec<String>,
    },
    /// A mesh URI that names nothing; a placeholder box is drawn.
    #[error("link {link:?}: mesh {uri:?}: {error}")]
    BadUri {
        /// Link name.
        link: String,
        /// The URI.
        uri: String,
        /// Why.
        error: MeshUriError,
    },
    /// A mesh file that is not STL (COLLADA, OBJ, ...); a placeholder box is drawn.
    #[error("link {link:?}: mesh {uri:?} is not STL (only .stl meshes are drawn)")]
    UnsupportedMesh {
        /// Link name.
        link: String,
        /// The URI.
        uri: String,
    },
    /// A mesh file that could not be decoded; a placeholder box is drawn.
    #[error("link {link:?}: mesh {uri:?}: {error}")]
    BadMesh {
        /// Link name.
        link: String,
        /// The URI.
        uri: String,
        /// Why.
        error: StlError,
    },
    /// A mesh so large it is probably in millimetres; drawn as it is.
    #[error(
        "link {link:?}: mesh {uri:?} is {extent_m:.1} m across: probably millimetres (scale=\"0.001 0.001 0.001\" draws it in metres)"
    )]
    LargeMesh {
        /// Link name.
        link: String,
        /// The URI.
        uri: String,
        /// Largest bounding-box edge after scaling, metres.
        extent_m: f64,
    },
    /// A visual names a material that has no colour here or at the robot level; drawn in
    /// [`DEFAULT_COLOR`].
    #[error("link {link:?}: material {material:?} has no colour")]
    UnknownMaterial {
        /// Link name.
        link: String,
        /// The material name.
        material: String,
    },
    /// A link no joint path connects to the base; not drawn.
    #[error("link {0:?} is not connected to the base link; not drawn")]
    Unconnected(String),
}

/// How a joint of the link tree moves, for placing the links.
#[derive(Debug, Clone, PartialEq)]
enum Motion {
    Fixed,
    Revolute(Vector3<f64>),
    Prismatic(Vector3<f64>),
}

/// Where a joint's value comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Value {
    /// The chain's joint `i` (q[i]).
    Chain(usize),
    /// A joint off the chain, at this value.
    Rest(f64),
}

/// The joint above a link.
#[derive(Debug, Clone, PartialEq)]
struct TreeJoint {
    origin: Isometry3<f64>,
    motion: Motion,
    value: Value,
}

impl TreeJoint {
    /// parent_from_child at the joint's value.
    fn transform(&self, q: &Joints) -> Isometry3<f64> {
        let v = match self.value {
            Value::Chain(i) => q[i],
            Value::Rest(v) => v,
        };
        match &self.motion {
            Motion::Fixed => self.origin,
            Motion::Revolute(a) => {
                self.origin * UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(*a), v)
            }
            Motion::Prismatic(a) => self.origin * Translation3::from(a * v),
        }
    }
}

/// One step of the walk from the base: `link` from the already placed `from`, through
/// the joint above `link` (down) or above `from` (up, inverted).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Step {
    link: usize,
    from: usize,
    up: bool,
}

/// Every link's visuals and how to place the links, from a URDF and its chain.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotVisuals {
    /// The links connected to the base, the base first.
    pub links: Vec<LinkVisuals>,
    /// What was found wrong but does not stop the drawing (materials, unconnected links).
    pub warnings: Vec<VisualWarning>,
    /// The joint above each link (`None` for the root).
    joints: Vec<Option<TreeJoint>>,
    steps: Vec<Step>,
}

fn iso(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

fn finite_all(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl RobotVisuals {
    /// The visuals of the URDF `text`, placed for `chain` (taken from the same text with
    /// [`super::urdf::chain_from_urdf`]).
    pub fn from_urdf(text: &str, chain: &SerialChain) -> Result<Self, VisualError> {
        let robot = read_robot(text)?;
        let mut warnings = Vec::new();
        let index: BTreeMap<&str, usize> = robot
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        let link_of = |name: &str, context: &str| -> Result<usize, VisualError> {
            index.get(name).copied().ok_or_else(|| {
                UrdfError::UnknownLink {
                    context: context.to_string(),
                    link: name.to_string(),
                }
                .into()
            })
        };
        // The joint above each link (URDF order), and the links below each.
        let mut above: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut parent: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
        for (ji, j) in robot.joints.iter().enumerate() {
            let p = link_of(&j.parent.link, &format!("joint {:?} (parent)", j.name))?;
            let c = link_of(&j.child.link, &format!("joint {:?} (child)", j.name))?;
            if let Some(first) = above[c] {
                return Err(UrdfError::Loop {
                    link: j.child.link.clone(),
                    first: robot.joints[first].name.clone(),
                    second: j.name.clone(),
                }
                .into());
            }
            above[c] = Some(ji);
            parent[c] = Some(p);
            children[p].push(c);
        }
        let base = link_of(&chain.base_link, "the chain's base")?;
        // Walk outward from the base, each link once (a cycle without a second parent, a
        // joint from a link to itself, cannot be revisited either).
        let mut seen = vec![false; robot.links.len()];
        let mut order = vec![base];
        let mut raw_steps = Vec::new();
        seen[base] = true;
        let mut queue = VecDeque::from([base]);
        while let Some(at) = queue.pop_front() {
            let next = children[at]
                .iter()
                .map(|&c| (c, false))
                .chain(parent[at].map(|p| (p, true)));
            for (l, up) in next {
                if !seen[l] {
                    seen[l] = true;
                    order.push(l);
                    raw_steps.push((l, at, up));
                    queue.push_back(l);
                }
            }
        }
        for (i, l) in robot.links.iter().enumerate() {
            if !seen[i] {
                warnings.push(VisualWarning::Unconnected(l.name.clone()));
            }
        }
        // The chain's joints by name, and a check that they lie base → tip here.
        let chain_index: BTreeMap<&str, usize> = chain
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.as_str(), i))
            .collect();
        let tip = link_of(&chain.tip_link, "the chain's tip")?;
        let mut on_path = Vec::new();
        let mut at = tip;
        let mut climbed = 0;
        while at != base {
            climbed += 1;
            let (Some(j), Some(p)) = (above[at], parent[at]) else {
                return Err(VisualError::ChainMismatch(format!(
                    "tip {:?} is not below base {:?}",
                    chain.tip_link, chain.base_link
                )));
            };
            if let Some(&i) = chain_index.get(robot.joints[j].name.as_str()) {
                on_path.push(i);
            }
            at = p;
            if climbed > robot.joints.len() {
                return Err(VisualError::ChainMismatch(format!(
                    "tip {:?} is not below base {:?}",
                    chain.tip_link, chain.base_link
                )));
            }
        }
        on_path.reverse();
        if on_path != (0..N_JOINTS).collect::<Vec<_>>() {
            return Err(VisualError::ChainMismatch(format!(
                "joints {:?} are not the movable joints from {:?} to {:?} here",
                chain.joints.iter().map(|j| &j.name).collect::<Vec<_>>(),
                chain.base_link,
                chain.tip_link
            )));
        }
        // Renumber the connected links in walk order.
        let mut new_index = vec![usize::MAX; robot.links.len()];
        for (n, &l) in order.iter().enumerate() {
            new_index[l] = n;
        }
        let steps = raw_steps
            .iter()
            .map(|&(l, from, up)| Step {
                link: new_index[l],
                from: new_index[from],
                up,
            })
            .collect();
        let materials: BTreeMap<&str, &urdf_rs::Material> = robot
            .materials
            .iter()
            .map(|m| (m.name.as_str(), m))
            .collect();
        let mut links = Vec::with_capacity(order.len());
        let mut joints = Vec::with_capacity(order.len());
        for &l in &order {
            let link = &robot.links[l];
            joints.push(match above[l] {
                Some(ji) => Some(tree_joint(&robot.joints[ji], &chain_index)?),
                None => None,
            });
            let mut visuals = Vec::with_capacity(link.visual.len());
            for v in &link.visual {
                visuals.push(visual(&link.name, v, &materials, &mut warnings)?);
            }
            links.push(LinkVisuals {
                name: link.name.clone(),
                visuals,
            });
        }
        Ok(Self {
            links,
            warnings,
            joints,
            steps,
        })
    }

    /// Number of visuals, all links together.
    pub fn visual_count(&self) -> usize {
        self.links.iter().map(|l| l.visuals.len()).sum()
    }

    /// The mesh URIs to load, each once, in the order the links name them: the STL ones
    /// whose URI names something ([`mesh_candidates`]); the others are drawn as
    /// placeholders whatever is loaded.
    pub fn mesh_uris(&self) -> Vec<&str> {
        let mut seen = BTreeSet::new();
        self.links
            .iter()
            .flat_map(|l| &l.visuals)
            .filter_map(|v| match &v.geometry {
                Geometry::Mesh { uri, .. } => Some(uri.as_str()),
                _ => None,
            })
            .filter(|u| is_stl(u) && mesh_candidates(u, "", &[]).is_ok())
            .filter(|u| seen.insert(*u))
            .collect()
    }

    /// The index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Every visual as triangles in its link's frame (tessellated primitives, decoded
    /// meshes from `files`), or a placeholder with a warning where a mesh cannot be drawn.
    /// A mesh used by several visuals with one scale is decoded once.
    pub fn parts(&self, files: &MeshFiles) -> (Vec<Part>, Vec<VisualWarning>) {
        let mut parts = Vec::new();
        let mut warnings = Vec::new();
        let mut decoded: BTreeMap<(String, [u64; 3]), Result<Arc<Triangles>, StlError>> =
            BTreeMap::new();
        for (li, link) in self.links.iter().enumerate() {
            for v in &link.visuals {
                let placeholder = |reason: String| Part::Placeholder {
                    link: li,
                    link_from_box: v.link_from_visual,
                    half: PLACEHOLDER_HALF,
                    reason,
                };
                let tris = match &v.geometry {
                    Geometry::Mesh { uri, scale } => {
                        let key = (uri.clone(), scale.map(f64::to_bits).into());
                        let (link_name, uri_s) = (link.name.clone(), uri.clone());
                        let warn = if let Err(error) = mesh_candidates(uri, "", &[]) {
                            Some(VisualWarning::BadUri {
                                link: link_name,
                                uri: uri_s,
                                error,
                            })
                        } else if !is_stl(uri) {
                            Some(VisualWarning::UnsupportedMesh {
                                link: link_name,
                                uri: uri_s,
                            })
                        } else {
                            match files.get(uri) {
                                Some(MeshFile::Bytes(_)) => None,
                                Some(MeshFile::Missing { tried }) => {
                                    Some(VisualWarning::MissingMesh {
                                        link: link_name,
                                        uri: uri_s,
                                        tried: tried.clone(),
                                    })
                                }
                                None => Some(VisualWarning::MissingMesh {
                                    link: link_name,
                                    uri: uri_s,
                                    tried: Vec::new(),
                                }),
                            }
                        };
                        if let Some(w) = warn {
                            parts.push(placeholder(w.to_string()));
                            warnings.push(w);
                            continue;
                        }
                        let Some(MeshFile::Bytes(bytes)) = files.get(uri) else {
                            continue;
                        };
                        let mesh = decoded
                            .entry(key)
                            .or_insert_with(|| decode_stl(bytes, scale).map(Arc::new))
                            .clone();
                        match mesh {
                            Ok(m) => {
                                let extent = m.extent();
                                if extent > LARGE_MESH_M {
                                    warnings.push(VisualWarning::LargeMesh {
                                        link: link.name.clone(),
                                        uri: uri.clone(),
                                        extent_m: extent,
                                    });
                                }
                                m.transformed(&v.link_from_visual)
                            }
                            Err(error) => {
                                let w = VisualWarning::BadMesh {
                                    link: link.name.clone(),
                                    uri: uri.clone(),
                                    error,
                                };
                                parts.push(placeholder(w.to_string()));
                                warnings.push(w);
                                continue;
                            }
                        }
                    }
                    g => tessellate(g).transformed(&v.link_from_visual),
                };
                parts.push(Part::Solid {
                    link: li,
                    triangles: Arc::new(tris),
                    color: v.color,
                });
            }
        }
        (parts, warnings)
    }
}

fn is_stl(uri: &str) -> bool {
    uri.rsplit('.')
        .next()
        .is_some_and(|e| e.eq_ignore_ascii_case("stl"))
}

fn tree_joint(
    j: &urdf_rs::Joint,
    chain_index: &BTreeMap<&str, usize>,
) -> Result<TreeJoint, VisualError> {
    use urdf_rs::JointType as T;
    let (xyz, rpy) = (j.origin.xyz.0, j.origin.rpy.0);
    let bad = |what: String| UrdfError::BadValue {
        joint: j.name.clone(),
        what,
    };
    if !finite_all(&xyz) || !finite_all(&rpy) {
        return Err(bad(format!("origin xyz {xyz:?} rpy {rpy:?} is not finite")).into());
    }
    let origin = iso(xyz, rpy);
    let axis = || -> Result<Vector3<f64>, VisualError> {
        let a = Vector3::from(j.axis.xyz.0);
        let n = a.norm();
        if n.is_finite() && n > 1e-9 {
            Ok(a / n)
        } else {
            Err(bad(format!("axis {:?} is zero or not finite", j.axis.xyz.0)).into())
        }
    };
    let motion = match j.joint_type {
        T::Revolute | T::Continuous => Motion::Revolute(axis()?),
        T::Prismatic => Motion::Prismatic(axis()?),
        T::Fixed | T::Floating | T::Planar | T::Spherical => Motion::Fixed,
    };
    let value = match chain_index.get(j.name.as_str()) {
        Some(&i) => Value::Chain(i),
        None => Value::Rest(match j.joint_type {
            T::Revolute | T::Prismatic => {
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                if lo.is_nan() || hi.is_nan() || lo > hi {
                    0.0
                } else {
                    0.0f64.clamp(lo, hi)
                }
            }
            _ => 0.0,
        }),
    };
    Ok(TreeJoint {
        origin,
        motion,
        value,
    })
}

fn visual(
    link: &str,
    v: &urdf_rs::Visual,
    materials: &BTreeMap<&str, &urdf_rs::Material>,
    warnings: &mut Vec<VisualWarning>,
) -> Result<Visual, VisualError> {
    let bad = |what: String| VisualError::BadValue {
        link: link.to_string(),
        what,
    };
    let (xyz, rpy) = (v.origin.xyz.0, v.origin.rpy.0);
    if !finite_all(&xyz) || !finite_all(&rpy) {
        return Err(bad(format!(
            "visual origin xyz {xyz:?} rpy {rpy:?} is not finite"
        )));
    }
    let positive = |what: &str, x: f64| -> Result<f64, VisualError> {
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err(bad(format!("visual {what} {x} is not a finite length ≥ 0")))
        }
    };
    use urdf_rs::Geometry as G;
    let geometry = match &v.geometry {
        G::Box { size } => {
            for x in size.0 {
                positive("box size", x)?;
            }
            Geometry::Box {
                size: Vector3::from(size.0),
            }
        }
        G::Cylinder { radius, length } => Geometry::Cylinder {
            radius: positive("cylinder radius", *radius)?,
            length: positive("cylinder length", *length)?,
        },
        G::Capsule { radius, length } => Geometry::Capsule {
            radius: positive("capsule radius", *radius)?,
            length: positive("capsule length", *length)?,
        },
        G::Sphere { radius } => Geometry::Sphere {
            radius: positive("sphere radius", *radius)?,
        },
        G::Mesh { filename, scale } => {
            let scale = scale.map_or(Vector3::repeat(1.0), |s| Vector3::from(s.0));
            if !finite_all(scale.as_slice()) {
                return Err(bad(format!(
                    "mesh {filename:?} scale {:?} is not finite",
                    scale.as_slice()
                )));
            }
            Geometry::Mesh {
                uri: filename.clone(),
                scale,
            }
        }
    };
    let own = v.material.as_ref();
    let color = own
        .and_then(|m| m.color.as_ref())
        .or_else(|| {
            own.and_then(|m| materials.get(m.name.as_str()))
                .and_then(|m| m.color.as_ref())
        })
        .map(|c| c.rgba.0);
    let color = match color {
        Some(c) => {
            if !finite_all(&c) {
                return Err(bad(format!("material colour {c:?} is not finite")));
            }
            Rgba(c.map(|x| x.clamp(0.0, 1.0) as f32))
        }
        None => {
            if let Some(m) = own.filter(|m| !m.name.is_empty()) {
                warnings.push(VisualWarning::UnknownMaterial {
                    link: link.to_string(),
                    material: m.name.clone(),
                });
            }
            DEFAULT_COLOR
        }
    };
    Ok(Visual {
        name: v.name.clone(),
        link_from_visual: iso(xyz, rpy),
        geometry,
        color,
        material: own.map(|m| m.name.clone()).filter(|n| !n.is_empty()),
    })
}

/// A URDF arm and its visuals from the URDF's text: the chain ([`super::urdf::chain_from_urdf`]
/// with `spec`), its limits ([`UrdfArm::new`], `source` saying where the text came from)
/// and every link's visuals.
pub fn arm_from_urdf(
    text: &str,
    spec: &ChainSpec,
    source: impl Into<String>,
) -> Result<(UrdfArm, RobotVisuals), VisualError> {
    let chain = chain_from_urdf(text, spec)?;
    let visuals = RobotVisuals::from_urdf(text, &chain)?;
    Ok((UrdfArm::new(chain, source), visuals))
}

/// Each link's pose in the chain's base frame at the chain's joints `q` (index as
/// [`RobotVisuals::links`]); see the module docs for the links off the chain.
pub fn link_poses(
    chain: &SerialChain,
    visuals: &RobotVisuals,
    q: &Joints,
) -> Result<Vec<Isometry3<f64>>, KinematicsError> {
    if let Some(i) = q.iter().position(|x| !x.is_finite()) {
        return Err(KinematicsError::NonFinite {
            index: i + 1,
            name: chain
                .joints
                .get(i)
                .map_or(String::new(), |j| j.name.clone()),
            value: q[i],
        });
    }
    let mut poses = vec![Isometry3::identity(); visuals.links.len()];
    for s in &visuals.steps {
        let t = if s.up {
            // The joint above `from` connects it to `link`, its parent.
            visuals.joints[s.from]
                .as_ref()
                .map_or(Isometry3::identity(), |j| j.transform(q).inverse())
        } else {
            visuals.joints[s.link]
                .as_ref()
                .map_or(Isometry3::identity(), |j| j.transform(q))
        };
        poses[s.link] = poses[s.from] * t;
    }
    if poses
        .iter()
        .any(|p| !finite_all(p.translation.vector.as_slice()))
    {
        return Err(KinematicsError::Overflow);
    }
    Ok(poses)
}

/// Triangles with a normal at each vertex: `positions[3k..3k+3]` is triangle k.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Triangles {
    /// Vertex positions, metres.
    pub positions: Vec<[f32; 3]>,
    /// Unit normals, one per vertex.
    pub normals: Vec<[f32; 3]>,
}

impl Triangles {
    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.positions.len() / 3
    }

    /// No triangles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// The largest edge of the bounding box (0 for no triangles).
    pub fn extent(&self) -> f64 {
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in &self.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (0..3).map(|k| f64::from(hi[k] - lo[k])).fold(0.0, f64::max)
    }

    /// The same triangles moved by `t`.
    pub fn transformed(&self, t: &Isometry3<f64>) -> Triangles {
        let m = t.rotation.to_rotation_matrix();
        let m = m.matrix().cast::<f32>();
        let d = t.translation.vector.cast::<f32>();
        let mv = |p: &[f32; 3]| m * Vector3::from(*p);
        Triangles {
            positions: self.positions.iter().map(|p| (mv(p) + d).into()).collect(),
            normals: self.normals.iter().map(|n| mv(n).into()).collect(),
        }
    }

    fn push(&mut self, p: [Vector3<f64>; 3], n: [Vector3<f64>; 3]) {
        for k in 0..3 {
            self.positions.push(p[k].cast::<f32>().into());
            self.normals.push(n[k].cast::<f32>().into());
        }
    }

    fn flat(&mut self, p: [Vector3<f64>; 3]) {
        let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
        let n = n.try_normalize(0.0).unwrap_or(Vector3::z());
        self.push(p, [n; 3]);
    }
}

/// A primitive as triangles in its own frame (a mesh gives none: see [`decode_stl`]).
pub fn tessellate(g: &Geometry) -> Triangles {
    let mut t = Triangles::default();
    let n = ROUND_SEGMENTS;
    let ring = |i: usize| {
        let a = i as f64 / n as f64 * std::f64::consts::TAU;
        Vector3::new(a.cos(), a.sin(), 0.0)
    };
    // A band of a surface of revolution about z between two (radius, z, normal) profiles.
    let band = |t: &mut Triangles,
                (r0, z0, n0): (f64, f64, [f64; 2]),
                (r1, z1, n1): (f64, f64, [f64; 2])| {
        for i in 0..n {
            let (u, w) = (ring(i), ring(i + 1));
            let at = |e: &Vector3<f64>, r: f64, z: f64| e * r + Vector3::z() * z;
            let nm = |e: &Vector3<f64>, nn: [f64; 2]| e * nn[0] + Vector3::z() * nn[1];
            let (a, b, c, d) = (
                at(&u, r0, z0),
                at(&w, r0, z0),
                at(&w, r1, z1),
                at(&u, r1, z1),
            );
            let (na, nb, nc, nd) = (nm(&u, n0), nm(&w, n0), nm(&w, n1), nm(&u, n1));
            t.push([a, b, c], [na, nb, nc]);
            t.push([a, c, d], [na, nc, nd]);
        }
    };
    let disc = |t: &mut Triangles, r: f64, z: f64, up: bool| {
        let c = Vector3::z() * z;
        for i in 0..n {
            let (a, b) = (ring(i) * r + c, ring(i + 1) * r + c);
            if up {
                t.flat([c, a, b]);
            } else {
                t.flat([c, b, a]);
            }
        }
    };
    // Quarter-circle profile of a hemisphere of radius r on z = z0, toward +z or −z.
    let cap = |t: &mut Triangles, r: f64, z0: f64, up: bool| {
        let m = n / 4;
        let s = if up { 1.0 } else { -1.0 };
        for k in 0..m {
            let prof = |k: usize| {
                let th = k as f64 / m as f64 * std::f64::consts::FRAC_PI_2;
                (
                    r * th.cos(),
                    z0 + s * r * th.sin(),
                    [th.cos(), s * th.sin()],
                )
            };
            if up {
                band(t, prof(k), prof(k + 1));
            } else {
                band(t, prof(k + 1), prof(k));
            }
        }
    };
    match g {
        Geometry::Box { size } => {
            let h = size / 2.0;
            for axis in 0..3 {
                for s in [-1.0, 1.0] {
                    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                    let corner = |a: f64, b: f64| {
                        let mut p = Vector3::zeros();
                        p[axis] = s * h[axis];
                        p[u] = a * h[u];
                        p[v] = b * h[v];
                        p
                    };
                    let (p0, p1, p2, p3) = (
                        corner(-1.0, -1.0),
                        corner(1.0, -1.0),
                        corner(1.0, 1.0),
                        corner(-1.0, 1.0),
                    );
                    let mut nrm = Vector3::zeros();
                    nrm[axis] = s;
                    let order = if s > 0.0 {
                        [[p0, p1, p2], [p0, p2, p3]]
                    } else {
                        [[p0, p2, p1], [p0, p3, p2]]
                    };
                    for tri in order {
                        t.push(tri, [nrm; 3]);
                    }
                }
            }
        }
        Geometry::Cylinder { radius, length } => {
            let h = length / 2.0;
            band(&mut t, (*radius, -h, [1.0, 0.0]), (*radius, h, [1.0, 0.0]));
            disc(&mut t, *radius, h, true);
            disc(&mut t, *radius, -h, false);
        }
        Geometry::Capsule { radius, length } => {
            let h = length / 2.0;
            band(&mut t, (*radius, -h, [1.0, 0.0]), (*radius, h, [1.0, 0.0]));
            cap(&mut t, *radius, h, true);
            cap(&mut t, *radius, -h, false);
        }
        Geometry::Sphere { radius } => {
            cap(&mut t, *radius, 0.0, true);
            cap(&mut t, *radius, 0.0, false);
        }
        Geometry::Mesh { .. } => {}
    }
    t
}

/// A URDF-folder-relative answer for each mesh URI the app asked for.
pub type MeshFiles = BTreeMap<String, MeshFile>;

/// What loading a mesh URI gave.
#[derive(Debug, Clone, PartialEq)]
pub enum MeshFile {
    /// The file's bytes.
    Bytes(Arc<Vec<u8>>),
    /// None of these candidates could be read.
    Missing {
        /// The candidates tried, in order.
        tried: Vec<String>,
    },
}

/// A visual ready to draw: triangles in its link's frame, or a box where a mesh could not
/// be drawn.
#[derive(Debug, Clone, PartialEq)]
pub enum Part {
    /// Triangles in the link frame.
    Solid {
        /// Index into [`RobotVisuals::links`].
        link: usize,
        /// The triangles, link frame.
        triangles: Arc<Triangles>,
        /// The material colour.
        color: Rgba,
    },
    /// A placeholder box (cube of half-edge `half`) at the visual's origin.
    Placeholder {
        /// Index into [`RobotVisuals::links`].
        link: usize,
        /// The box centre and axes in the link frame.
        link_from_box: Isometry3<f64>,
        /// Half the edge, metres.
        half: f64,
        /// Why (the warning's text).
        reason: String,
    },
}

impl Part {
    /// The link the part hangs on.
    pub fn link(&self) -> usize {
        match self {
            Part::Solid { link, .. } | Part::Placeholder { link, .. } => *link,
        }
    }
}

/// Lexically normalised `base/rel` ('.' and '..' folded; a `scheme://host` or `/` prefix
/// kept, never climbed above).
fn join(base: &str, rel: &str) -> String {
    let (prefix, rest) = split_prefix(base);
    let mut segs: Vec<&str> = Vec::new();
    for s in rest.split('/').chain(rel.split('/')) {
        match s {
            "" | "." => {}
            ".." => {
                if segs.last().is_some_and(|l| *l != "..") {
                    segs.pop();
                } else if prefix.is_empty() {
                    segs.push("..");
                }
            }
            s => segs.push(s),
        }
    }
    let body = segs.join("/");
    if prefix.is_empty() {
        body
    } else if prefix.ends_with('/') {
        format!("{prefix}{body}")
    } else {
        format!("{prefix}/{body}")
    }
}

/// (`scheme://host` or `/` or "", the rest) of a folder path or URL.
fn split_prefix(base: &str) -> (&str, &str) {
    if let Some(i) = base.find("://") {
        let after = &base[i + 3..];
        let host_end = after.find('/').map_or(base.len(), |j| i + 3 + j);
        (&base[..host_end], &base[host_end..])
    } else if let Some(rest) = base.strip_prefix('/') {
        ("/", rest)
    } else {
        ("", base)
    }
}

/// The folder `base` and its parents, nearest first (a prefix is never climbed above; a
/// relative folder climbs with `..` up to four levels).
fn ancestors(base: &str) -> Vec<String> {
    let mut out = vec![join(base, "")];
    for _ in 0..4 {
        let up = join(out.last().map_or("", String::as_str), "..");
        if out.contains(&up) {
            break;
        }
        out.push(up);
    }
    out
}

/// The folder of a URDF path or URL (everything before the last '/'; "" for a bare name).
/// Backslashes count as separators, for Windows paths.
pub fn urdf_folder(urdf: &str) -> String {
    let s = urdf.replace('\\', "/");
    // A query or fragment of a URL is not part of its path.
    let s = match s.find("://") {
        Some(_) => s.split(['?', '#']).next().unwrap_or("").to_string(),
        None => s,
    };
    match s.rfind('/') {
        Some(i) if split_prefix(&s).0.len() <= i => s[..i].to_string(),
        Some(_) => split_prefix(&s).0.to_string(),
        None => String::new(),
    }
}

/// The paths or URLs to try for a mesh URI, in order, for a URDF in the folder
/// `urdf_folder` ([`urdf_folder`]) and extra package paths (see the module docs).
pub fn mesh_candidates(
    uri: &str,
    urdf_folder: &str,
    package_paths: &[String],
) -> Result<Vec<String>, MeshUriError> {
    let uri = uri.trim();
    if uri.is_empty() {
        return Err(MeshUriError::Empty);
    }
    let mut out: Vec<String> = Vec::new();
    let mut add = |s: String| {
        if !out.contains(&s) {
            out.push(s);
        }
    };
    let package = uri
        .strip_prefix("package://")
        .or_else(|| uri.strip_prefix("model://"));
    if let Some(rest) = package {
        let Some((pkg, path)) = rest
            .split_once('/')
            .filter(|(p, r)| !p.is_empty() && !r.is_empty())
        else {
            return Err(MeshUriError::BadPackage(uri.to_string()));
        };
        let dirs = ancestors(urdf_folder);
        // A folder named as the package is the package: most certain first.
        for d in &dirs {
            if d.rsplit('/').next() == Some(pkg) {
                add(join(d, path));
            }
        }
        for d in &dirs {
            add(join(d, &format!("{pkg}/{path}")));
            add(join(d, path));
        }
        for p in package_paths {
            let p = p.replace('\\', "/");
            add(join(&p, &format!("{pkg}/{path}")));
            add(join(&p, path));
        }
    } else if let Some(path) = uri.strip_prefix("file://") {
        add(path.to_string());
    } else if uri.starts_with('/') || uri.contains("://") {
        add(uri.to_string());
    } else {
        add(join(urdf_folder, uri));
    }
    Ok(out)
}

/// Bytes as a reader whose first 80 bytes (a binary STL's free-form header) read as zeros:
/// `stl_io` takes a file whose first line begins "solid " for ascii, and binary files
/// with such a header exist (several CAD exporters write them).
struct HeaderMasked<'a> {
    bytes: &'a [u8],
    pos: u64,
}

impl Read for HeaderMasked<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let start = (self.pos as usize).min(self.bytes.len());
        let n = buf.len().min(self.bytes.len() - start);
        buf[..n].copy_from_slice(&self.bytes[start..start + n]);
        for (k, b) in buf[..n].iter_mut().enumerate() {
            if start + k < 80 {
                *b = 0;
            }
        }
        self.pos += n as u64;
        Ok(n)
    }
}

impl Seek for HeaderMasked<'_> {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        let len = self.bytes.len() as i128;
        let p = match to {
            SeekFrom::Start(p) => i128::from(p),
            SeekFrom::End(d) => len + i128::from(d),
            SeekFrom::Current(d) => i128::from(self.pos) + i128::from(d),
        };
        if p < 0 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "seek before the start",
            ));
        }
        self.pos = p as u64;
        Ok(self.pos)
    }
}

/// STL bytes (ascii or binary) as triangles in the mesh's frame, scaled per axis; each
/// triangle's normal from its vertices (the stored one where the triangle has no area,
/// else +z).
pub fn decode_stl(bytes: &[u8], scale: &Vector3<f64>) -> Result<Triangles, StlError> {
    let count = bytes
        .get(80..84)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]));
    let need = count.map(|n| 84 + 50 * u64::from(n));
    // A file exactly as long as its triangle count says is binary, whatever its header.
    let binary_size = need.is_some_and(|need| need == bytes.len() as u64);
    // stl_io's own test for ascii; a file that fails it is read as binary.
    let ascii = !binary_size && bytes.starts_with(b"solid ");
    if !ascii {
        match (count, need) {
            (Some(triangles), Some(need)) if need > bytes.len() as u64 => {
                return Err(StlError::Truncated {
                    triangles,
                    need,
                    len: bytes.len(),
                });
            }
            (None, _) => return Err(StlError::TooShort { len: bytes.len() }),
            _ => {}
        }
    }
    let read_err = |e: std::io::Error| StlError::Read(e.to_string());
    let mut out = Triangles::default();
    let mirror = scale.x * scale.y * scale.z < 0.0;
    let mut push = |k: usize, t: stl_io::Triangle| -> Result<(), StlError> {
        let v = t.vertices.map(|p| {
            Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])).component_mul(scale)
        });
        if !v.iter().all(|p| finite_all(p.as_slice())) {
            return Err(StlError::NonFinite(k));
        }
        let v = if mirror { [v[0], v[2], v[1]] } else { v };
        let n = (v[1] - v[0]).cross(&(v[2] - v[0]));
        let n = n.try_normalize(0.0).unwrap_or_else(|| {
            let s = Vector3::new(
                f64::from(t.normal[0]),
                f64::from(t.normal[1]),
                f64::from(t.normal[2]),
            );
            s.try_normalize(0.0)
                .filter(|s| finite_all(s.as_slice()))
                .unwrap_or(Vector3::z())
        });
        out.push(v, [n; 3]);
        Ok(())
    };
    if ascii {
        let mut cur = std::io::Cursor::new(bytes);
        let reader = stl_io::create_stl_reader(&mut cur).map_err(read_err)?;
        for (k, t) in reader.enumerate() {
            push(k, t.map_err(read_err)?)?;
        }
    } else {
        let mut cur = HeaderMasked { bytes, pos: 0 };
        let reader = stl_io::create_stl_reader(&mut cur).map_err(read_err)?;
        for (k, t) in reader.enumerate() {
            push(k, t.map_err(read_err)?)?;
        }
    }
    Ok(out)
}
