//! URDF visuals (`robot::visual`): the SO-100's 13 visuals with their meshes and material
//! colours; link poses against the chain's own joint frames and against transforms written
//! out from the URDF's numbers; mesh URIs to candidate paths; STL decoding against the
//! files' own headers and an ascii copy written here; missing and broken meshes as
//! placeholders with typed warnings; damaged STL bytes refused without a panic.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use iom_viz::robot::Joints;
use iom_viz::robot::chain::SerialChain;
use iom_viz::robot::urdf::{ChainSpec, UrdfError, chain_from_urdf};
use iom_viz::robot::visual::{
    DEFAULT_COLOR, Geometry, MeshFile, MeshFiles, MeshUriError, Part, RobotVisuals, StlError,
    Triangles, VisualError, VisualWarning, arm_from_urdf, decode_stl, link_poses, mesh_candidates,
    tessellate, urdf_folder,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

const SO100_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/robots/so100");
const SO100: &str = include_str!("../assets/robots/so100/so100.urdf");

fn so100() -> (SerialChain, RobotVisuals) {
    let chain = chain_from_urdf(SO100, &ChainSpec::default()).expect("the SO-100 loads");
    let v = RobotVisuals::from_urdf(SO100, &chain).expect("its visuals load");
    (chain, v)
}

/// Every mesh of the SO-100 read from disk through `mesh_candidates`.
fn so100_files(v: &RobotVisuals) -> MeshFiles {
    let mut files = BTreeMap::new();
    for uri in v.mesh_uris() {
        let tried = mesh_candidates(uri, SO100_DIR, &[]).unwrap();
        let file = tried
            .iter()
            .find_map(|p| std::fs::read(p).ok())
            .map_or(MeshFile::Missing { tried }, |b| {
                MeshFile::Bytes(Arc::new(b))
            });
        files.insert(uri.to_string(), file);
    }
    files
}

fn close(a: &Isometry3<f64>, b: &Isometry3<f64>, tol: f64) -> bool {
    (a.translation.vector - b.translation.vector).norm() < tol
        && (a.rotation.to_rotation_matrix().matrix() - b.rotation.to_rotation_matrix().matrix())
            .norm()
            < tol
}

fn rpy_iso(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    // URDF rpy: Rz(yaw)·Ry(pitch)·Rx(roll), composed here from three axis rotations.
    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rpy[2])
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), rpy[1])
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), rpy[0]);
    Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), r)
}

#[test]
fn so100_has_13_visuals_with_its_materials() {
    let (_, v) = so100();
    assert_eq!(v.visual_count(), 13);
    assert_eq!(v.links.len(), 7);
    assert!(v.warnings.is_empty(), "{:?}", v.warnings);
    assert_eq!(v.mesh_uris().len(), 13);
    let printed = [1.0, 0.82, 0.12, 1.0];
    let motor = [0.1, 0.1, 0.1, 1.0];
    for l in &v.links {
        for (k, vis) in l.visuals.iter().enumerate() {
            let Geometry::Mesh { uri, scale } = &vis.geometry else {
                panic!("{}: every SO-100 visual is a mesh", l.name)
            };
            assert_eq!(*scale, Vector3::repeat(1.0));
            // Each link's first visual is printed plastic, its second a servo.
            let (want, name) = if uri.contains("Motor") {
                (motor, "sts3215")
            } else {
                (printed, "3d_printed")
            };
            assert_eq!(vis.color.0, want.map(|x: f64| x as f32), "{} {uri}", l.name);
            assert_eq!(vis.material.as_deref(), Some(name));
            assert_eq!(k == 1, uri.contains("Motor"));
        }
    }
}

#[test]
fn so100_meshes_resolve_and_decode_to_their_header_counts() {
    let (_, v) = so100();
    let files = so100_files(&v);
    let mut total = 0;
    for (uri, f) in &files {
        let MeshFile::Bytes(bytes) = f else {
            panic!("{uri} not found: {f:?}")
        };
        let header = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
        assert_eq!(bytes.len(), 84 + 50 * header, "{uri} is plain binary STL");
        let t = decode_stl(bytes, &Vector3::repeat(1.0)).unwrap();
        assert_eq!(t.len(), header, "{uri}");
        assert_eq!(t.normals.len(), t.positions.len());
        for n in &t.normals {
            let len = Vector3::from(*n).norm();
            assert!((len - 1.0).abs() < 1e-5, "{uri}: normal {n:?}");
        }
        // The SO-100's meshes are in metres: every part is a few centimetres.
        assert!(
            t.extent() > 0.01 && t.extent() < 0.2,
            "{uri}: {}",
            t.extent()
        );
        total += header;
    }
    let (parts, warnings) = v.parts(&files);
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(parts.len(), 13);
    let drawn: usize = parts
        .iter()
        .map(|p| match p {
            Part::Solid { triangles, .. } => triangles.len(),
            Part::Placeholder { .. } => panic!("no placeholder expected"),
        })
        .sum();
    assert_eq!(drawn, total);
    assert!((55_000..70_000).contains(&total), "{total}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The chain's links sit where the chain's joint frames say (each movable joint's
    /// frame is its child link's frame), the tip at the forward kinematics; the jaw keeps
    /// its place on the gripper, at its joint's 0.
    #[test]
    fn so100_link_poses_follow_the_chain(u in prop::array::uniform5(0.0f64..1.0)) {
        let (chain, v) = so100();
        let q = Joints::from_fn(|i, _| {
            let (lo, hi) = chain.joints[i].limits;
            lo + (hi - lo) * u[i]
        });
        let poses = link_poses(&chain, &v, &q).unwrap();
        let frames = chain.joint_frames(&q).unwrap();
        prop_assert!(close(&poses[v.link_index("base").unwrap()], &Isometry3::identity(), 1e-15));
        for (i, child) in ["shoulder", "upper_arm", "lower_arm", "wrist", "gripper"].iter().enumerate() {
            let f = &frames[i].world_from_joint;
            let want = Isometry3::from_parts(f.p.into(), f.r);
            prop_assert!(close(&poses[v.link_index(child).unwrap()], &want, 1e-12), "{child}");
        }
        let fk = chain.fk(&q).unwrap();
        let tip = Isometry3::from_parts(fk.p.into(), fk.r);
        prop_assert!(close(&poses[v.link_index("gripper").unwrap()], &tip, 1e-12));
        // The jaw: the `gripper` joint's origin (from the URDF's numbers), at 0 (inside
        // its limits [-0.2, 2]).
        let jaw_on_gripper = rpy_iso([-0.0202, -0.0244, 0.0], [0.0, 3.14158, 0.0]);
        let g = poses[v.link_index("gripper").unwrap()];
        let jaw = poses[v.link_index("jaw").unwrap()];
        prop_assert!(close(&(g.inverse() * jaw), &jaw_on_gripper, 1e-12));
    }
}

#[test]
fn non_finite_joints_are_refused() {
    let (chain, v) = so100();
    let mut q = Joints::zeros();
    q[2] = f64::NAN;
    assert!(link_poses(&chain, &v, &q).is_err());
}

/// A chain with a link above its base (the chain starts at `l1`; `l0` is the root), an
/// off-chain joint at its limit, and primitive visuals with inline, named and unknown
/// materials.
fn branched() -> String {
    let mut s = String::from(
        r#"<robot name="branched">
        <material name="red"><color rgba="1 0 0 1"/></material>
        <link name="l0"><visual><origin xyz="0 0 0.1"/><geometry><box size="0.1 0.2 0.3"/></geometry>
            <material name="red"/></visual></link>
        <link name="l1"><visual><geometry><cylinder radius="0.05" length="0.2"/></geometry>
            <material name="blue"><color rgba="0 0 1 0.5"/></material></visual></link>
        <link name="side"><visual><geometry><sphere radius="0.03"/></geometry>
            <material name="nowhere"/></visual></link>
        <joint name="above" type="revolute"><parent link="l0"/><child link="l1"/>
            <origin xyz="0.1 0 0.2" rpy="0.3 0.2 0.1"/><axis xyz="0 0 1"/>
            <limit lower="0.5" upper="1.5" effort="1" velocity="1"/></joint>
        <joint name="off" type="revolute"><parent link="l2"/><child link="side"/>
            <origin xyz="0 0.1 0"/><axis xyz="1 0 0"/>
            <limit lower="0.4" upper="1.0" effort="1" velocity="1"/></joint>
    "#,
    );
    for i in 2..7 {
        s.push_str(&format!("<link name=\"l{i}\"/>\n"));
    }
    for i in 1..6 {
        s.push_str(&format!(
            "<joint name=\"j{i}\" type=\"continuous\"><parent link=\"l{i}\"/><child link=\"l{}\"/>\
             <origin xyz=\"0.1 0.02 0.05\" rpy=\"0.3 -0.2 0.1\"/><axis xyz=\"{} 1 0\"/></joint>\n",
            i + 1,
            i % 2
        ));
    }
    s.push_str("</robot>");
    s
}

#[test]
fn links_above_the_base_and_off_the_chain_are_placed() {
    let text = branched();
    let spec = ChainSpec {
        base: Some("l1".into()),
        tip: Some("l6".into()),
    };
    let chain = chain_from_urdf(&text, &spec).unwrap();
    let v = RobotVisuals::from_urdf(&text, &chain).unwrap();
    let q = Joints::from([0.3, -0.7, 1.1, 0.2, -2.0]);
    let poses = link_poses(&chain, &v, &q).unwrap();
    // l0 is above the base: the joint `above` at its rest value (0 clamped into
    // [0.5, 1.5] = 0.5) takes l0 to l1, so l0 = that transform's inverse.
    let above = rpy_iso([0.1, 0.0, 0.2], [0.3, 0.2, 0.1])
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5);
    let l0 = poses[v.link_index("l0").unwrap()];
    assert!(close(&(l0 * above), &Isometry3::identity(), 1e-12));
    // `side` hangs on l2 (joint 1's child) at 0 clamped into [0.4, 1.0] = 0.4.
    let side_on_l2 = Isometry3::translation(0.0, 0.1, 0.0)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.4);
    let l2 = poses[v.link_index("l2").unwrap()];
    let side = poses[v.link_index("side").unwrap()];
    assert!(close(&(l2.inverse() * side), &side_on_l2, 1e-12));
    // Materials: the robot-level red by name, blue inline, "nowhere" unknown → grey with
    // a warning.
    let vis = |l: &str| &v.links[v.link_index(l).unwrap()].visuals[0];
    assert_eq!(vis("l0").color.0, [1.0, 0.0, 0.0, 1.0]);
    assert_eq!(vis("l1").color.0, [0.0, 0.0, 1.0, 0.5]);
    assert_eq!(vis("side").color, DEFAULT_COLOR);
    assert_eq!(
        v.warnings,
        [VisualWarning::UnknownMaterial {
            link: "side".into(),
            material: "nowhere".into()
        }]
    );
    assert_eq!(
        vis("l0").link_from_visual,
        Isometry3::translation(0.0, 0.0, 0.1)
    );
    // Primitives need no files.
    let (parts, warnings) = v.parts(&MeshFiles::new());
    assert!(warnings.is_empty());
    assert_eq!(parts.len(), 3);
}

/// Surface area of triangles.
fn area(t: &Triangles) -> f64 {
    t.positions
        .chunks(3)
        .map(|p| {
            let [a, b, c] = [p[0], p[1], p[2]].map(|x| Vector3::from(x).cast::<f64>());
            0.5 * (b - a).cross(&(c - a)).norm()
        })
        .sum()
}

/// Every face's stored normal points the way its winding does, and away from `centre`.
fn outward(t: &Triangles, centre: Vector3<f64>) -> bool {
    t.positions
        .chunks(3)
        .zip(t.normals.chunks(3))
        .all(|(p, n)| {
            let [a, b, c] = [p[0], p[1], p[2]].map(|x| Vector3::from(x).cast::<f64>());
            let w = (b - a).cross(&(c - a));
            let mid = (a + b + c) / 3.0;
            n.iter().all(|n| {
                let n = Vector3::from(*n).cast::<f64>();
                n.dot(&w) > 0.0 && n.dot(&(mid - centre)) > 0.0
            })
        })
}

#[test]
fn primitives_have_their_surfaces() {
    let b = tessellate(&Geometry::Box {
        size: Vector3::new(0.1, 0.2, 0.3),
    });
    assert_eq!(b.len(), 12);
    assert!((area(&b) - 2.0 * (0.02 + 0.06 + 0.03)).abs() < 1e-7);
    assert!(outward(&b, Vector3::zeros()));
    // A 32-gon prism and sphere: their areas are within the polygon's error of the round
    // shapes' (cos(π/32) ≈ 0.995).
    let (r, l) = (0.05, 0.2);
    let c = tessellate(&Geometry::Cylinder {
        radius: r,
        length: l,
    });
    let exact = 2.0 * std::f64::consts::PI * r * (r + l);
    assert!(
        (area(&c) / exact - 1.0).abs() < 0.01,
        "{}",
        area(&c) / exact
    );
    assert!(outward(&c, Vector3::zeros()));
    let s = tessellate(&Geometry::Sphere { radius: r });
    for p in &s.positions {
        assert!((Vector3::from(*p).cast::<f64>().norm() - r).abs() < 1e-7);
    }
    let exact = 4.0 * std::f64::consts::PI * r * r;
    assert!(
        (area(&s) / exact - 1.0).abs() < 0.02,
        "{}",
        area(&s) / exact
    );
    let cap = tessellate(&Geometry::Capsule {
        radius: r,
        length: l,
    });
    let exact = 4.0 * std::f64::consts::PI * r * r + 2.0 * std::f64::consts::PI * r * l;
    assert!((area(&cap) / exact - 1.0).abs() < 0.02);
}

/// Binary STL of `t`'s triangles with the given 80-byte header start (normals zero, as
/// many exporters write them).
fn binary_stl(t: &Triangles, header: &[u8]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b[..header.len()].copy_from_slice(header);
    b.extend_from_slice(&(t.len() as u32).to_le_bytes());
    for p in t.positions.chunks(3) {
        b.extend_from_slice(&[0u8; 12]);
        for v in p {
            for x in v {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

fn ascii_stl(t: &Triangles) -> String {
    let mut s = String::from("solid test\n");
    for p in t.positions.chunks(3) {
        s.push_str("  facet normal 0 0 0\n    outer loop\n");
        for v in p {
            s.push_str(&format!("      vertex {:e} {:e} {:e}\n", v[0], v[1], v[2]));
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    s.push_str("endsolid test\n");
    s
}

#[test]
fn ascii_binary_and_solid_headed_binary_agree() {
    let b = tessellate(&Geometry::Box {
        size: Vector3::new(0.1, 0.2, 0.3),
    });
    let one = Vector3::repeat(1.0);
    let from_bin = decode_stl(&binary_stl(&b, b""), &one).unwrap();
    let from_ascii = decode_stl(ascii_stl(&b).as_bytes(), &one).unwrap();
    // A binary file whose header starts like an ascii one.
    let from_solid = decode_stl(&binary_stl(&b, b"solid exported by CAD"), &one).unwrap();
    assert_eq!(from_bin.positions, b.positions);
    assert_eq!(from_ascii.positions, b.positions);
    assert_eq!(from_solid.positions, b.positions);
    assert!(outward(&from_bin, Vector3::zeros()));
    // Scaling: millimetres to metres, and a mirror keeps the faces outward.
    let mm = decode_stl(&binary_stl(&b, b""), &Vector3::repeat(0.001)).unwrap();
    assert!((mm.extent() - 0.0003).abs() < 1e-9);
    let mirrored = decode_stl(&binary_stl(&b, b""), &Vector3::new(-1.0, 1.0, 1.0)).unwrap();
    assert!(outward(&mirrored, Vector3::zeros()));
    assert!((area(&mirrored) - area(&b)).abs() < 1e-7);
}

#[test]
fn damaged_stl_is_an_error_not_a_panic() {
    let one = Vector3::repeat(1.0);
    let real = std::fs::read(format!("{SO100_DIR}/assets/Moving_Jaw.stl")).unwrap();
    let n = real.len();
    // Every cut of the header, and cuts through the triangles.
    for len in (0..200).chain([n / 2, n - 51, n - 50, n - 1]) {
        let r = decode_stl(&real[..len], &one);
        match r {
            Err(StlError::TooShort { .. }) => assert!(len < 84),
            Err(StlError::Truncated { triangles, .. }) => {
                assert!(len >= 84);
                assert_eq!(triangles, 3542);
            }
            other => panic!("cut at {len}: {other:?}"),
        }
    }
    assert!(decode_stl(b"", &one).is_err());
    // Ascii: every cut before the last line fails.
    let b = tessellate(&Geometry::Box {
        size: Vector3::new(0.1, 0.2, 0.3),
    });
    let text = ascii_stl(&b);
    let end = text.rfind("endsolid").unwrap();
    for len in 0..end {
        assert!(
            decode_stl(&text.as_bytes()[..len], &one).is_err(),
            "ascii cut at {len}"
        );
    }
    // Non-numeric and non-finite vertices.
    let bad = text.replacen("vertex 5e-2", "vertex x", 1);
    assert!(matches!(
        decode_stl(bad.as_bytes(), &one),
        Err(StlError::Read(_))
    ));
    let mut inf = binary_stl(&b, b"");
    inf[84 + 12..84 + 16].copy_from_slice(&f32::INFINITY.to_le_bytes());
    assert_eq!(decode_stl(&inf, &one), Err(StlError::NonFinite(0)));
    assert_eq!(
        decode_stl(&binary_stl(&b, b""), &Vector3::new(1e300, 1.0, 1.0)).map(|_| ()),
        Ok(()),
        "f32 vertices scaled by 1e300 are still finite in f64"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Random byte damage (overwrites, then a cut) never panics; what decodes is finite.
    #[test]
    fn random_damage_never_panics(
        edits in prop::collection::vec((0usize..1000, any::<u8>()), 0..8),
        cut in 0usize..1200,
        ascii in any::<bool>(),
    ) {
        let b = tessellate(&Geometry::Sphere { radius: 0.05 });
        let mut bytes = if ascii {
            ascii_stl(&Triangles { positions: b.positions[..30].to_vec(), normals: b.normals[..30].to_vec() }).into_bytes()
        } else {
            binary_stl(&b, b"")
        };
        for (at, v) in edits {
            if let Some(x) = bytes.get_mut(at) {
                *x = v;
            }
        }
        bytes.truncate(cut.max(1) * bytes.len() / 1200);
        if let Ok(t) = decode_stl(&bytes, &Vector3::repeat(1.0)) {
            prop_assert!(t.positions.iter().chain(&t.normals).flatten().all(|x| x.is_finite()));
        }
    }
}

#[test]
fn missing_and_broken_meshes_become_placeholders_with_warnings() {
    let (_, v) = so100();
    let mut files = so100_files(&v);
    files.insert(
        "assets/Base.stl".into(),
        MeshFile::Missing {
            tried: vec!["/nowhere/assets/Base.stl".into()],
        },
    );
    files.insert(
        "assets/Moving_Jaw.stl".into(),
        MeshFile::Bytes(Arc::new(b"solid broken\nfacet normal 0 0".to_vec())),
    );
    files.remove("assets/Upper_Arm.stl");
    let (parts, warnings) = v.parts(&files);
    assert_eq!(parts.len(), 13);
    let placeholders: Vec<_> = parts
        .iter()
        .filter_map(|p| match p {
            Part::Placeholder { link, reason, .. } => Some((v.links[*link].name.as_str(), reason)),
            Part::Solid { .. } => None,
        })
        .collect();
    assert_eq!(placeholders.len(), 3, "{placeholders:?}");
    assert_eq!(warnings.len(), 3);
    assert!(
        matches!(&warnings[0], VisualWarning::MissingMesh { link, uri, tried }
        if link == "base" && uri == "assets/Base.stl" && tried == &["/nowhere/assets/Base.stl"])
    );
    assert!(
        matches!(&warnings[1], VisualWarning::MissingMesh { link, tried, .. }
        if link == "upper_arm" && tried.is_empty())
    );
    assert!(
        matches!(&warnings[2], VisualWarning::BadMesh { link, error: StlError::Read(_), .. }
        if link == "jaw")
    );
    // Each placeholder's reason is its warning's text, naming the mesh.
    assert!(
        placeholders[0].1.contains("assets/Base.stl") && placeholders[0].1.contains("not found")
    );
}

#[test]
fn non_stl_and_unusable_uris_are_placeholders() {
    let text = SO100
        .replace("assets/Base.stl", "package://so100/meshes/base.dae")
        .replace("assets/Base_Motor.stl", "package://so100");
    let (_, v) = arm_from_urdf(&text, &ChainSpec::default(), "x.urdf").unwrap();
    assert_eq!(v.mesh_uris().len(), 11, "neither is fetched");
    let (_, warnings) = v.parts(&MeshFiles::new());
    assert!(
        matches!(&warnings[0], VisualWarning::UnsupportedMesh { uri, .. } if uri.ends_with(".dae"))
    );
    assert!(matches!(
        &warnings[1],
        VisualWarning::BadUri {
            error: MeshUriError::BadPackage(_),
            ..
        }
    ));
}

#[test]
fn mesh_uris_resolve_to_candidates() {
    let c = |uri: &str, dir: &str, pk: &[&str]| {
        mesh_candidates(
            uri,
            dir,
            &pk.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )
    };
    assert_eq!(
        c("assets/a.stl", "/r/so100", &[]).unwrap(),
        ["/r/so100/assets/a.stl"]
    );
    assert_eq!(
        c("../m/a.stl", "/r/pkg/urdf", &[]).unwrap(),
        ["/r/pkg/m/a.stl"]
    );
    assert_eq!(c("a.stl", "", &[]).unwrap(), ["a.stl"]);
    assert_eq!(c("/abs/a.stl", "/r", &[]).unwrap(), ["/abs/a.stl"]);
    assert_eq!(c("file:///abs/a.stl", "/r", &[]).unwrap(), ["/abs/a.stl"]);
    // A URL folder: relative to it, never above its host.
    assert_eq!(
        c("../../../m/a.stl", "http://h:8/robots/x", &[]).unwrap(),
        ["http://h:8/m/a.stl"]
    );
    // package://: the folder named as the package first, then each folder up as the
    // package or as its parent, then the package paths.
    let got = c(
        "package://pkg/meshes/a.stl",
        "/ws/src/pkg/urdf",
        &["/opt/share"],
    )
    .unwrap();
    assert_eq!(got[0], "/ws/src/pkg/meshes/a.stl");
    assert!(got.contains(&"/ws/src/pkg/urdf/meshes/a.stl".to_string()));
    assert!(got.contains(&"/ws/src/pkg/meshes/a.stl".to_string()));
    assert_eq!(
        got[got.len() - 2..],
        ["/opt/share/pkg/meshes/a.stl", "/opt/share/meshes/a.stl"]
    );
    let got = c("package://pkg/a.stl", "robots", &[]).unwrap();
    assert!(got.contains(&"robots/a.stl".to_string()) && got.contains(&"../pkg/a.stl".to_string()));
    assert_eq!(c("", "/r", &[]), Err(MeshUriError::Empty));
    assert!(matches!(
        c("package://pkg", "/r", &[]),
        Err(MeshUriError::BadPackage(_))
    ));
    assert!(matches!(
        c("package:///a.stl", "/r", &[]),
        Err(MeshUriError::BadPackage(_))
    ));
    // The URDF's folder of a path, a Windows path and a URL with a query.
    assert_eq!(urdf_folder("/r/so100/so100.urdf"), "/r/so100");
    assert_eq!(urdf_folder("so100.urdf"), "");
    assert_eq!(urdf_folder(r"C:\r\so.urdf"), "C:/r");
    assert_eq!(urdf_folder("http://h/r/so.urdf?x=a/b"), "http://h/r");
    assert_eq!(urdf_folder("http://h/so.urdf"), "http://h");
    assert_eq!(urdf_folder("/so.urdf"), "/");
    assert_eq!(
        c("a.stl", &urdf_folder("/so.urdf"), &[]).unwrap(),
        ["/a.stl"]
    );
}

#[test]
fn bad_urdfs_are_clear_errors() {
    let spec = ChainSpec::default();
    let err = |t: &str| arm_from_urdf(t, &spec, "t").unwrap_err().to_string();
    let unknown = SO100.replace("<child link=\"jaw\"/>", "<child link=\"claw\"/>");
    assert!(err(&unknown).contains("\"claw\""), "{}", err(&unknown));
    // Six movable joints to the jaw: the jaw is then the tip named.
    let six = arm_from_urdf(
        SO100,
        &ChainSpec {
            base: None,
            tip: Some("jaw".into()),
        },
        "t",
    )
    .unwrap_err();
    assert!(
        matches!(six, VisualError::Urdf(UrdfError::NotFive { ref joints, .. }) if joints.len() == 6)
    );
    let looped = SO100.replacen(
        "<child link=\"jaw\"/>",
        "<child link=\"jaw\"/></joint><joint name=\"back\" type=\"fixed\"><parent link=\"jaw\"/><child link=\"shoulder\"/>",
        1,
    );
    assert!(err(&looped).contains("closed loops"), "{}", err(&looped));
    let nan_origin = SO100.replacen(
        "<origin xyz=\"0 -0.0452 0.0165\"",
        "<origin xyz=\"0 -0.0452 zero\"",
        1,
    );
    assert!(
        err(&nan_origin).starts_with("not a readable URDF"),
        "{}",
        err(&nan_origin)
    );
    let visual_origin = SO100.replacen(
        "<visual>\n      <geometry>\n        <mesh filename=\"assets/Base.stl\"/>",
        "<visual>\n      <origin xyz=\"0 0 inf\"/><geometry>\n        <mesh filename=\"assets/Base.stl\"/>",
        1,
    );
    assert!(matches!(
        arm_from_urdf(&visual_origin, &spec, "t"),
        Err(VisualError::BadValue { .. })
    ));
    // A chain from another URDF does not match.
    let other = chain_from_urdf(
        &branched(),
        &ChainSpec {
            base: Some("l1".into()),
            tip: None,
        },
    )
    .unwrap();
    assert!(matches!(
        RobotVisuals::from_urdf(SO100, &other),
        Err(VisualError::Urdf(UrdfError::UnknownLink { .. }) | VisualError::ChainMismatch(_))
    ));
    let so = chain_from_urdf(SO100, &spec).unwrap();
    let mut renamed = so.clone();
    renamed.joints[2].name = "elbow".into();
    assert!(matches!(
        RobotVisuals::from_urdf(SO100, &renamed),
        Err(VisualError::ChainMismatch(_))
    ));
    // The arm itself: the same as the chain's loader gives, from where it was read.
    let (arm, _) = arm_from_urdf(
        SO100,
        &spec,
        Path::new(SO100_DIR)
            .join("so100.urdf")
            .display()
            .to_string(),
    )
    .unwrap();
    assert_eq!(arm.chain, so);
    assert!(arm.source.ends_with("so100.urdf"));
}
