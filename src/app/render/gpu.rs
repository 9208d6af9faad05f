//! The GPU half of the 3D renderer, on top of egui-wgpu paint callbacks.
//!
//! [`show`] paints a [`Scene3d`] into a rect: the callback's `prepare` renders the scene
//! into an offscreen colour + depth target of the rect's pixel size (depth-tested, lines
//! as screen-space quads with an analytic anti-aliased edge, see `shader.wgsl`), and
//! `paint` blits that target into egui's render pass. Labels are egui text projected from
//! 3D and placed by [`super::label_layout`]. Rendering offscreen keeps the renderer
//! independent of egui's own pass settings (no depth buffer or MSAA needed there), on
//! native Vulkan, lavapipe and WebGL2 alike.
//!
//! Every view keeps its own target, keyed by an id, so several views can share a frame.

use std::collections::HashMap;
use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
use eframe::egui::{self, Color32};
use eframe::egui_wgpu::{self, wgpu};
use nalgebra::Matrix4;

use super::camera::{self, OrbitCamera};
use super::label_layout::{self, LabelBox, Placement};
use super::scene::{LineVertex, Scene3d, TriVertex};

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Uniforms {
    clip_from_world: [[f32; 4]; 4],
    viewport: [f32; 4],
}

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

struct Target {
    size: [u32; 2],
    color: wgpu::TextureView,
    depth: wgpu::TextureView,
    blit_group: wgpu::BindGroup,
    uniform: wgpu::Buffer,
    uniform_group: wgpu::BindGroup,
    lines: Option<(wgpu::Buffer, u64)>,
    tris: Option<(wgpu::Buffer, u64)>,
    counts: (u32, u32),
}

/// GPU state shared by all views (pipelines), plus one target per view.
pub struct Resources {
    line_core_pipeline: wgpu::RenderPipeline,
    line_pipeline: wgpu::RenderPipeline,
    tri_pipeline: wgpu::RenderPipeline,
    blit_pipeline: wgpu::RenderPipeline,
    uniform_layout: wgpu::BindGroupLayout,
    blit_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    targets: HashMap<u64, Target>,
}

/// Install the renderer into egui-wgpu's callback resources. Call once with the render
/// state eframe (or a test harness) created.
pub fn install(rs: &egui_wgpu::RenderState) {
    let device = &rs.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("iom render3d"),
        source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
    });
    let uniform_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("iom uniforms"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("iom blit"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    multisampled: false,
                    sample_type: wgpu::TextureSampleType::Float { filterable: true },
                    view_dimension: wgpu::TextureViewDimension::D2,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
        ],
    });
    let scene_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("iom scene"),
        bind_group_layouts: &[Some(&uniform_layout)],
        immediate_size: 0,
    });
    let blit_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("iom blit"),
        bind_group_layouts: &[Some(&blit_layout)],
        immediate_size: 0,
    });
    let alpha_blend = Some(wgpu::BlendState::ALPHA_BLENDING);
    let scene_pipeline = |label: &str,
                          vs: &str,
                          fs: &str,
                          buffers: &[wgpu::VertexBufferLayout<'_>],
                          depth_write: bool| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(&scene_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some(vs),
                buffers,
                compilation_options: Default::default(),
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(depth_write),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(fs),
                targets: &[Some(wgpu::ColorTargetState {
                    format: COLOR_FORMAT,
                    blend: alpha_blend,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
                compilation_options: Default::default(),
            }),
            multiview_mask: None,
            cache: None,
        })
    };
    let line_attrs =
        wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4, 3 => Float32x4];
    let tri_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4];
    let line_layout = [wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<LineVertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &line_attrs,
    }];
    let line_core_pipeline = scene_pipeline(
        "iom line cores",
        "vs_line",
        "fs_line_core",
        &line_layout,
        true,
    );
    let line_pipeline = scene_pipeline("iom lines", "vs_line", "fs_line", &line_layout, false);
    let tri_pipeline = scene_pipeline(
        "iom surfaces",
        "vs_tri",
        "fs_tri",
        &[wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<TriVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &tri_attrs,
        }],
        false,
    );
    let blit_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("iom blit"),
        layout: Some(&blit_pl),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_blit"),
            buffers: &[],
            compilation_options: Default::default(),
        },
        primitive: Default::default(),
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some(if rs.target_format.is_srgb() {
                "fs_blit_srgb"
            } else {
                "fs_blit"
            }),
            targets: &[Some(wgpu::ColorTargetState {
                format: rs.target_format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
            compilation_options: Default::default(),
        }),
        multiview_mask: None,
        cache: None,
    });
    let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("iom blit"),
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        ..Default::default()
    });
    rs.renderer.write().callback_resources.insert(Resources {
        line_core_pipeline,
        line_pipeline,
        tri_pipeline,
        blit_pipeline,
        uniform_layout,
        blit_layout,
        sampler,
        targets: HashMap::new(),
    });
}

impl Resources {
    fn ensure_target(&mut self, device: &wgpu::Device, id: u64, size: [u32; 2]) {
        let stale = self.targets.get(&id).is_none_or(|t| t.size != size);
        if stale {
            let tex = |format, usage, label| {
                device.create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d {
                        width: size[0],
                        height: size[1],
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
            };
            let color = tex(
                COLOR_FORMAT,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
                "iom color",
            )
            .create_view(&Default::default());
            let depth = tex(
                DEPTH_FORMAT,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
                "iom depth",
            )
            .create_view(&Default::default());
            let blit_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("iom blit"),
                layout: &self.blit_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&color),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::Sampler(&self.sampler),
                    },
                ],
            });
            let uniform = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("iom uniforms"),
                size: std::mem::size_of::<Uniforms>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let uniform_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("iom uniforms"),
                layout: &self.uniform_layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                }],
            });
            let old = self.targets.remove(&id);
            self.targets.insert(
                id,
                Target {
                    size,
                    color,
                    depth,
                    blit_group,
                    uniform,
                    uniform_group,
                    lines: old.as_ref().and_then(|o| o.lines.clone()),
                    tris: old.as_ref().and_then(|o| o.tris.clone()),
                    counts: (0, 0),
                },
            );
        }
    }
}

fn upload(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    slot: &mut Option<(wgpu::Buffer, u64)>,
    bytes: &[u8],
) {
    if bytes.is_empty() {
        return;
    }
    let need = bytes.len() as u64;
    if slot.as_ref().is_none_or(|(_, cap)| *cap < need) {
        let cap = need.next_power_of_two().max(4096);
        *slot = Some((
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("iom vertices"),
                size: cap,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            cap,
        ));
    }
    if let Some((buf, _)) = slot {
        queue.write_buffer(buf, 0, bytes);
    }
}

struct SceneCallback {
    id: u64,
    size: [u32; 2],
    uniforms: Uniforms,
    lines: Arc<Vec<LineVertex>>,
    tris: Arc<Vec<TriVertex>>,
    clear: wgpu::Color,
}

impl egui_wgpu::CallbackTrait for SceneCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(res) = resources.get_mut::<Resources>() else {
            return Vec::new();
        };
        res.ensure_target(device, self.id, self.size);
        let Some(t) = res.targets.get_mut(&self.id) else {
            return Vec::new();
        };
        queue.write_buffer(&t.uniform, 0, bytemuck::bytes_of(&self.uniforms));
        upload(
            device,
            queue,
            &mut t.lines,
            bytemuck::cast_slice(&self.lines),
        );
        upload(device, queue, &mut t.tris, bytemuck::cast_slice(&self.tris));
        t.counts = (self.lines.len() as u32, self.tris.len() as u32);
        let t = &res.targets[&self.id];
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("iom scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &t.color,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(self.clear),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &t.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &t.uniform_group, &[]);
        if let (Some((buf, _)), n) = (&t.lines, t.counts.0)
            && n > 0
        {
            pass.set_vertex_buffer(0, buf.slice(..));
            pass.set_pipeline(&res.line_core_pipeline);
            pass.draw(0..n, 0..1);
            pass.set_pipeline(&res.line_pipeline);
            pass.draw(0..n, 0..1);
        }
        if let (Some((buf, _)), n) = (&t.tris, t.counts.1)
            && n > 0
        {
            pass.set_pipeline(&res.tri_pipeline);
            pass.set_vertex_buffer(0, buf.slice(..));
            pass.draw(0..n, 0..1);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(res) = resources.get::<Resources>() else {
            return;
        };
        let Some(t) = res.targets.get(&self.id) else {
            return;
        };
        pass.set_pipeline(&res.blit_pipeline);
        pass.set_bind_group(0, &t.blit_group, &[]);
        pass.draw(0..3, 0..1);
    }
}

fn to_cols(m: &Matrix4<f32>) -> [[f32; 4]; 4] {
    let mut out = [[0.0; 4]; 4];
    for (c, col) in out.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    out
}

/// Space between a label's text and the edge of its background, points.
const LABEL_PAD: f32 = 2.0;
/// Strokes at least this wide (pixels) are what labels keep off, besides the markers of
/// their anchors.
const OBSTACLE_MIN_WIDTH: f32 = 3.0;
/// The most stroke samples a view hands the label layout (it costs labels × samples).
const MAX_STROKE_SAMPLES: usize = 1500;
/// Screen distance between stroke samples along a segment, points.
const STROKE_SAMPLE_STEP: f32 = 10.0;
/// Size of the square around an anchor that other labels keep off, points.
const ANCHOR_MARK: f32 = 10.0;

/// One label a view drew this frame: its text, what it asked for and where it went.
#[derive(Debug, Clone, PartialEq)]
pub struct ShownLabel {
    /// The text.
    pub text: String,
    /// The anchor on screen, the label's size and its requested offset.
    pub request: LabelBox,
    /// Where [`label_layout::layout`] put it.
    pub placement: Placement,
}

/// The labels one view drew in its last frame, for tests and tooling: read them with
/// [`shown_labels`]. Labels whose anchor was behind the camera are left out.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewLabels {
    /// The view's 3D area.
    pub view: egui::Rect,
    /// The labels in the scene's order.
    pub labels: Vec<ShownLabel>,
    /// True when the layout had to stack the labels (no room near their anchors).
    pub stacked: bool,
}

fn labels_key(id: egui::Id) -> egui::Id {
    id.with("iom_labels")
}

/// The labels the view painted with `id` (the id given to [`show`]) drew last frame.
pub fn shown_labels(ctx: &egui::Context, id: egui::Id) -> Option<Arc<ViewLabels>> {
    ctx.data(|d| d.get_temp(labels_key(id)))
}

/// What labels keep off: the markers of every label's anchor, and samples along the
/// wide strokes (curves, links, markers) as the camera sees them.
fn label_obstacles(
    strokes: &[([f32; 3], [f32; 3], f32)],
    boxes: &[LabelBox],
    m: &Matrix4<f32>,
    rect: egui::Rect,
) -> Vec<egui::Rect> {
    let mut out: Vec<egui::Rect> = boxes
        .iter()
        .map(|b| egui::Rect::from_center_size(b.anchor, egui::Vec2::splat(ANCHOR_MARK)))
        .collect();
    let near = rect.expand(20.0);
    for &(a, b, width) in strokes {
        let (Some(pa), Some(pb)) = (camera::project(m, rect, a), camera::project(m, rect, b))
        else {
            continue;
        };
        let n = ((pb - pa).length() / STROKE_SAMPLE_STEP)
            .ceil()
            .clamp(0.0, 64.0) as usize;
        for k in 0..=n {
            if out.len() >= MAX_STROKE_SAMPLES {
                return out;
            }
            let p = pa + (pb - pa) * (k as f32 / n.max(1) as f32);
            if near.contains(p) {
                out.push(egui::Rect::from_center_size(
                    p,
                    egui::Vec2::splat(width.max(4.0)),
                ));
            }
        }
    }
    out
}

/// Paint `scene` into `rect` as seen by `cam`, then its labels, placed by
/// [`label_layout::layout`] (inside `rect`, never overlapping; a leader line where a label
/// moved away from its anchor; see [`shown_labels`]). `id` keys the view's GPU target.
/// Returns the clip-from-world matrix used (for gizmos and picking).
pub fn show(
    ui: &mut egui::Ui,
    rect: egui::Rect,
    id: egui::Id,
    cam: &OrbitCamera,
    mut scene: Scene3d,
    background: Color32,
) -> Matrix4<f32> {
    // Scenes are built against the dark palette; the light theme turns all of it, the
    // background with it, so every layer keeps its contrast.
    let background = if ui.visuals().dark_mode {
        background
    } else {
        scene.map_colors(super::palette::for_light);
        super::palette::for_light(background)
    };
    let ppp = ui.ctx().pixels_per_point();
    let w = (rect.width() * ppp).round().max(1.0) as u32;
    let h = (rect.height() * ppp).round().max(1.0) as u32;
    let m = cam.clip_from_world(rect.width() / rect.height().max(1.0));
    let [r, g, b, _] = background.to_array();
    let stroke_samples: Vec<_> = scene.wide_strokes(OBSTACLE_MIN_WIDTH).collect();
    let cb = SceneCallback {
        id: id.value(),
        size: [w, h],
        uniforms: Uniforms {
            clip_from_world: to_cols(&m),
            viewport: [w as f32, h as f32, 0.0, 0.0],
        },
        lines: Arc::new(scene.lines),
        tris: Arc::new(scene.tris),
        clear: wgpu::Color {
            r: r as f64 / 255.0,
            g: g as f64 / 255.0,
            b: b as f64 / 255.0,
            a: 1.0,
        },
    };
    let painter = ui.painter_at(rect);
    painter.add(egui_wgpu::Callback::new_paint_callback(rect, cb));
    let font = egui::FontId::proportional(13.0);
    let mut projected = Vec::with_capacity(scene.labels.len());
    let mut boxes = Vec::with_capacity(scene.labels.len());
    for l in &scene.labels {
        let Some(anchor) = camera::project(&m, rect, l.pos) else {
            continue;
        };
        let galley = painter.layout_no_wrap(l.text.clone(), font.clone(), l.color);
        // The text's bottom-left corner sits at the requested offset, inside a
        // LABEL_PAD-wide background.
        boxes.push(LabelBox {
            anchor,
            size: galley.size() + egui::Vec2::splat(2.0 * LABEL_PAD),
            offset: egui::vec2(l.offset[0] - LABEL_PAD, l.offset[1] + LABEL_PAD),
        });
        projected.push((l, galley));
    }
    let obstacles = label_obstacles(&stroke_samples, &boxes, &m, rect);
    let layout = label_layout::layout(&boxes, &obstacles, rect, &label_layout::Params::default());
    for ((l, _), p) in projected.iter().zip(&layout.placements) {
        if let Some([a, b]) = p.leader() {
            painter.line_segment([a, b], egui::Stroke::new(1.0, l.color.gamma_multiply(0.7)));
        }
    }
    for ((l, galley), p) in projected.iter().zip(&layout.placements) {
        let Some(r) = p.rect() else { continue };
        painter.rect_filled(r, 3.0, background.gamma_multiply(0.75));
        painter.galley(
            r.min + egui::Vec2::splat(LABEL_PAD),
            galley.clone(),
            l.color,
        );
    }
    let shown = ViewLabels {
        view: rect,
        labels: projected
            .iter()
            .map(|(l, _)| l.text.clone())
            .zip(boxes)
            .zip(layout.placements.iter().copied())
            .map(|((text, request), placement)| ShownLabel {
                text,
                request,
                placement,
            })
            .collect(),
        stacked: layout.stacked,
    };
    ui.ctx()
        .data_mut(|d| d.insert_temp(labels_key(id), Arc::new(shown)));
    m
}
