// iom-viz 3D renderer: thick anti-aliased lines and markers as screen-space quads,
// translucent shaded surfaces, and a blit of the offscreen target into egui's pass.

struct Uniforms {
    clip_from_world: mat4x4<f32>,
    // xy: viewport size in pixels; zw: unused
    viewport: vec4<f32>,
};
@group(0) @binding(0) var<uniform> u: Uniforms;

struct LineIn {
    @location(0) a: vec3<f32>,
    @location(1) b: vec3<f32>,
    @location(2) color: vec4<f32>,
    // x: which end (0 = a, 1 = b), y: side (-1 / +1), z: width in px,
    // w: style bits (1: ring, 2: overlay, drawn a little toward the camera so that it wins
    // against a line at the same place, e.g. a highlighted part of a curve)
    @location(3) params: vec4<f32>,
};

struct LineOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) color: vec4<f32>,
    // (px along the segment from a, px across) times clip w, and clip w: dividing in the
    // fragment shader undoes perspective interpolation (GLSL ES 3.0 / WebGL2 has no
    // `noperspective`), giving coordinates linear in screen space.
    @location(1) local_w: vec3<f32>,
    // x: segment length px, y: half width px, z: style
    @location(2) @interpolate(flat) info: vec4<f32>,
};

@vertex
fn vs_line(v: LineIn) -> LineOut {
    var ca = u.clip_from_world * vec4<f32>(v.a, 1.0);
    var cb = u.clip_from_world * vec4<f32>(v.b, 1.0);
    ca.w = max(ca.w, 1e-4);
    cb.w = max(cb.w, 1e-4);
    let half = u.viewport.xy * 0.5;
    let sa = ca.xy / ca.w * half;
    let sb = cb.xy / cb.w * half;
    let d = sb - sa;
    let len = length(d);
    var dir = vec2<f32>(1.0, 0.0);
    if (len > 1e-4) {
        dir = d / len;
    }
    let nrm = vec2<f32>(-dir.y, dir.x);
    let hw = v.params.z * 0.5;
    let ext = hw + 1.0;
    let at_b = v.params.x > 0.5;
    var c = ca;
    var along = -ext;
    var ext_dir = -ext;
    if (at_b) {
        c = cb;
        along = len + ext;
        ext_dir = ext;
    }
    let across = v.params.y * ext;
    let offs = dir * ext_dir + nrm * across;
    let style = u32(v.params.w + 0.5);
    var z = c.z;
    if ((style & 2u) != 0u) {
        z = z - 0.002 * c.w;
    }
    var out: LineOut;
    out.pos = vec4<f32>(c.xy + offs / half * c.w, z, c.w);
    out.color = v.color;
    out.local_w = vec3<f32>(along * c.w, across * c.w, c.w);
    out.info = vec4<f32>(len, hw, f32(style & 1u), 0.0);
    return out;
}

fn line_coverage(i: LineOut) -> f32 {
    let len = i.info.x;
    let hw = i.info.y;
    let local = i.local_w.xy / i.local_w.z;
    let t = clamp(local.x, 0.0, len);
    let dist = length(vec2<f32>(local.x - t, local.y));
    var cov = clamp(hw + 0.5 - dist, 0.0, 1.0);
    if (i.info.z > 0.5) {
        // ring: keep an annulus 2.5 px wide
        cov = cov * clamp(dist - (hw - 2.5) + 0.5, 0.0, 1.0);
    }
    return cov;
}

// Pass 1: the opaque core of lines and markers, with depth writes. Keeping the
// anti-aliased fringe out of the depth buffer stops it from occluding the next segment
// of the same polyline (beads on receding curves).
@fragment
fn fs_line_core(i: LineOut) -> @location(0) vec4<f32> {
    if (line_coverage(i) < 0.5) {
        discard;
    }
    return i.color;
}

// Pass 2: the same quads blended with their analytic coverage, depth-tested against the
// cores but not writing depth.
@fragment
fn fs_line(i: LineOut) -> @location(0) vec4<f32> {
    let a = i.color.a * line_coverage(i);
    if (a < 0.01) {
        discard;
    }
    return vec4<f32>(i.color.rgb, a);
}

struct TriIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct TriOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) color: vec4<f32>,
    @location(1) normal: vec3<f32>,
};

@vertex
fn vs_tri(v: TriIn) -> TriOut {
    var out: TriOut;
    out.pos = u.clip_from_world * vec4<f32>(v.pos, 1.0);
    out.color = v.color;
    out.normal = v.normal;
    return out;
}

@fragment
fn fs_tri(i: TriOut) -> @location(0) vec4<f32> {
    var shade = 1.0;
    if (dot(i.normal, i.normal) > 0.0) {
        let l = normalize(vec3<f32>(0.4, 0.3, 0.85));
        shade = 0.65 + 0.35 * abs(dot(normalize(i.normal), l));
    }
    return vec4<f32>(i.color.rgb * shade, i.color.a);
}

// ---- blit of the offscreen target into egui's render pass ----
@group(0) @binding(0) var src_tex: texture_2d<f32>;
@group(0) @binding(1) var src_smp: sampler;

struct BlitOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_blit(@builtin(vertex_index) idx: u32) -> BlitOut {
    let x = f32((idx << 1u) & 2u);
    let y = f32(idx & 2u);
    var out: BlitOut;
    out.pos = vec4<f32>(x * 2.0 - 1.0, 1.0 - y * 2.0, 0.0, 1.0);
    out.uv = vec2<f32>(x, y);
    return out;
}

@fragment
fn fs_blit(i: BlitOut) -> @location(0) vec4<f32> {
    return textureSample(src_tex, src_smp, i.uv);
}

fn to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

// For an sRGB framebuffer: the target holds gamma-space colours like egui's own.
@fragment
fn fs_blit_srgb(i: BlitOut) -> @location(0) vec4<f32> {
    let c = textureSample(src_tex, src_smp, i.uv);
    return vec4<f32>(to_linear(c.rgb), c.a);
}
