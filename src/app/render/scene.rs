//! The CPU half of the 3D renderer: a view builds a [`Scene3d`] every frame (thick lines,
//! markers, translucent surfaces, labels) and hands it to [`super::show`].

use bytemuck::{Pod, Zeroable};
use eframe::egui::Color32;
use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::geometry::so3::{self, Axis};

/// Vertex of a line quad (6 per segment).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct LineVertex {
    a: [f32; 3],
    b: [f32; 3],
    color: [u8; 4],
    params: [f32; 4],
}

/// Vertex of a surface triangle.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct TriVertex {
    pos: [f32; 3],
    normal: [f32; 3],
    color: [u8; 4],
}

/// A text label anchored at a 3D point.
#[derive(Debug, Clone)]
pub struct Label3d {
    /// Anchor.
    pub pos: [f32; 3],
    /// Text.
    pub text: String,
    /// Colour.
    pub color: Color32,
    /// Screen offset of the text's bottom-left corner from the anchor, points.
    pub offset: [f32; 2],
}

/// Marker styles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MarkerStyle {
    /// A filled disc.
    Disc,
    /// A ring.
    Ring,
}

/// A scene built on the CPU each frame.
#[derive(Debug, Clone, Default)]
pub struct Scene3d {
    pub(super) lines: Vec<LineVertex>,
    pub(super) tris: Vec<TriVertex>,
    /// Labels drawn with egui's painter on top of the 3D image.
    pub labels: Vec<Label3d>,
    overlay: bool,
}

fn v3(p: &Vector3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

fn rgba(c: Color32) -> [u8; 4] {
    c.to_srgba_unmultiplied()
}

impl Scene3d {
    /// An empty scene.
    pub fn new() -> Self {
        Self::default()
    }

    /// Turn every colour of the scene (lines, surfaces, labels) by `f`: the light theme
    /// draws the dark palette's scene through [`super::palette::for_light`].
    pub fn map_colors(&mut self, f: impl Fn(Color32) -> Color32) {
        let g = |c: [u8; 4]| rgba(f(Color32::from_rgba_unmultiplied(c[0], c[1], c[2], c[3])));
        for v in &mut self.lines {
            v.color = g(v.color);
        }
        for v in &mut self.tris {
            v.color = g(v.color);
        }
        for l in &mut self.labels {
            l.color = f(l.color);
        }
    }

    /// Draw the following lines as an overlay: pulled slightly toward the camera so they
    /// win the depth test against lines at the same place (a part of a curve drawn over
    /// the whole curve).
    pub fn set_overlay(&mut self, on: bool) {
        self.overlay = on;
    }

    fn quad(&mut self, a: [f32; 3], b: [f32; 3], color: Color32, width_px: f32, style: f32) {
        let c = rgba(color);
        let style = style + if self.overlay { 2.0 } else { 0.0 };
        let mk = |end: f32, side: f32| LineVertex {
            a,
            b,
            color: c,
            params: [end, side, width_px, style],
        };
        self.lines.extend_from_slice(&[
            mk(0.0, -1.0),
            mk(1.0, -1.0),
            mk(1.0, 1.0),
            mk(0.0, -1.0),
            mk(1.0, 1.0),
            mk(0.0, 1.0),
        ]);
    }

    /// A segment of `width_px` screen pixels.
    pub fn segment(&mut self, a: &Vector3<f64>, b: &Vector3<f64>, color: Color32, width_px: f32) {
        self.quad(v3(a), v3(b), color, width_px, 0.0);
    }

    /// A polyline.
    pub fn polyline(&mut self, pts: &[Vector3<f64>], color: Color32, width_px: f32) {
        for w in pts.windows(2) {
            self.segment(&w[0], &w[1], color, width_px);
        }
    }

    /// A dashed polyline; dash and gap lengths in world units.
    pub fn dashed(&mut self, pts: &[Vector3<f64>], color: Color32, width_px: f32, dash: f64) {
        let mut s = 0.0;
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let len = (b - a).norm();
            let mut t = 0.0;
            while t < len {
                let phase = (s + t) % (2.0 * dash);
                let step = if phase < dash {
                    dash - phase
                } else {
                    2.0 * dash - phase
                };
                let t1 = (t + step).min(len);
                if phase < dash && len > 0.0 {
                    self.segment(
                        &(a + (b - a) * (t / len)),
                        &(a + (b - a) * (t1 / len)),
                        color,
                        width_px,
                    );
                }
                t = t1 + 1e-12;
            }
            s += len;
        }
    }

    /// A screen-space marker of `radius_px`.
    pub fn marker(&mut self, p: &Vector3<f64>, color: Color32, radius_px: f32, style: MarkerStyle) {
        let q = v3(p);
        let st = match style {
            MarkerStyle::Disc => 0.0,
            MarkerStyle::Ring => 1.0,
        };
        self.quad(q, q, color, 2.0 * radius_px, st);
    }

    /// An arrow from `a` to `b` with a cone head of `head` world units.
    pub fn arrow(
        &mut self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        color: Color32,
        width_px: f32,
        head: f64,
    ) {
        let d = b - a;
        let len = d.norm();
        if len == 0.0 {
            return;
        }
        let dir = d / len;
        let base = b - dir * head.min(len);
        self.segment(a, &base, color, width_px);
        self.cone(&base, b, head * 0.35, color);
    }

    /// A solid cone from the disc at `base` (radius `r`) to `tip`.
    pub fn cone(&mut self, base: &Vector3<f64>, tip: &Vector3<f64>, r: f64, color: Color32) {
        let axis = Axis::new_normalize(tip - base);
        let (e1, e2) = so3::perpendicular_basis(&axis);
        let n = 16;
        let c = rgba(color);
        for i in 0..n {
            let a0 = i as f64 / n as f64 * std::f64::consts::TAU;
            let a1 = (i + 1) as f64 / n as f64 * std::f64::consts::TAU;
            let p0 = base + r * (e1 * a0.cos() + e2 * a0.sin());
            let p1 = base + r * (e1 * a1.cos() + e2 * a1.sin());
            let nrm = (p0 - base).normalize();
            for p in [p0, p1, *tip] {
                self.tris.push(TriVertex {
                    pos: v3(&p),
                    normal: v3(&nrm),
                    color: c,
                });
            }
        }
    }

    /// A triangle with a flat normal.
    pub fn triangle(&mut self, p: [Vector3<f64>; 3], color: Color32) {
        let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
        let n = if n.norm() > 0.0 { n.normalize() } else { n };
        let c = rgba(color);
        for q in p {
            self.tris.push(TriVertex {
                pos: v3(&q),
                normal: v3(&n),
                color: c,
            });
        }
    }

    /// Triangles given in a local frame (`positions[3k..3k+3]` is triangle k, a unit
    /// normal per vertex, both f32), placed by `world_from_local`, in one colour. The
    /// transform is applied in f32: a mesh of tens of thousands of triangles is moved
    /// every frame, and the vertex buffer is f32 anyway.
    pub fn mesh(
        &mut self,
        world_from_local: &Isometry3<f64>,
        positions: &[[f32; 3]],
        normals: &[[f32; 3]],
        color: Color32,
    ) {
        let r = world_from_local.rotation.to_rotation_matrix();
        let r: Matrix3<f32> = r.matrix().cast();
        let t: Vector3<f32> = world_from_local.translation.vector.cast();
        let c = rgba(color);
        self.tris.reserve(positions.len());
        self.tris
            .extend(positions.iter().zip(normals).map(|(p, n)| TriVertex {
                pos: (r * Vector3::from(*p) + t).into(),
                normal: (r * Vector3::from(*n)).into(),
                color: c,
            }));
    }

    /// The segments drawn at least `min_width_px` wide, as (end, end, width in pixels);
    /// a marker is a segment with equal ends. Labels keep off them where they can.
    pub(super) fn wide_strokes(
        &self,
        min_width_px: f32,
    ) -> impl Iterator<Item = ([f32; 3], [f32; 3], f32)> + '_ {
        self.lines
            .chunks_exact(6)
            .filter(move |q| q[0].params[2] >= min_width_px)
            .map(|q| (q[0].a, q[0].b, q[0].params[2]))
    }

    /// Number of triangle vertices so far (3 per triangle).
    pub fn triangle_vertices(&self) -> usize {
        self.tris.len()
    }

    /// A sphere patch of radius `r` about the origin, keeping the cells whose centre
    /// satisfies `keep`; smooth normals.
    pub fn sphere(&mut self, r: f64, color: Color32, keep: impl Fn(&Vector3<f64>) -> bool) {
        let (nu, nv) = (48, 24);
        let c = rgba(color);
        let pt = |i: usize, j: usize| {
            let phi = i as f64 / nu as f64 * std::f64::consts::TAU;
            let th = j as f64 / nv as f64 * std::f64::consts::PI;
            Vector3::new(th.sin() * phi.cos(), th.sin() * phi.sin(), th.cos())
        };
        for i in 0..nu {
            for j in 0..nv {
                let (a, b, cc, d) = (pt(i, j), pt(i + 1, j), pt(i + 1, j + 1), pt(i, j + 1));
                let centre = (a + b + cc + d) / 4.0;
                if !keep(&centre) {
                    continue;
                }
                for q in [a, b, cc, a, cc, d] {
                    self.tris.push(TriVertex {
                        pos: v3(&(q * r)),
                        normal: v3(&q),
                        color: c,
                    });
                }
            }
        }
    }

    /// A circle of radius `r` about `centre` in the plane spanned by `e1`, `e2`.
    pub fn circle(
        &mut self,
        centre: &Vector3<f64>,
        e1: &Vector3<f64>,
        e2: &Vector3<f64>,
        r: f64,
        color: Color32,
        width_px: f32,
    ) {
        let pts: Vec<Vector3<f64>> = (0..=96)
            .map(|i| {
                let a = i as f64 / 96.0 * std::f64::consts::TAU;
                centre + r * (e1 * a.cos() + e2 * a.sin())
            })
            .collect();
        self.polyline(&pts, color, width_px);
    }

    /// A text label at a 3D point.
    pub fn label(&mut self, p: &Vector3<f64>, text: impl Into<String>, color: Color32) {
        self.label_at(p, text, color, [7.0, -7.0]);
    }

    /// A text label with its bottom-left corner at `offset` points from the anchor.
    pub fn label_at(
        &mut self,
        p: &Vector3<f64>,
        text: impl Into<String>,
        color: Color32,
        offset: [f32; 2],
    ) {
        self.labels.push(Label3d {
            pos: v3(p),
            text: text.into(),
            color,
            offset,
        });
    }
}
