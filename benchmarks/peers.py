"""Part 4: the same scenes drawn by Mesa's llvmpipe (OpenGL software rasterizer) through moderngl.

Headless EGL context (moderngl.create_standalone_context(backend="egl")), GLSL 3.30 shaders that
implement SPEC.md's illumination model for every mode, the camera matrix of
polyshade.camera.view_projection, the mesh's ShadingMesh (the same positions, normals and triangles
polyshade renders), back-face culling for closed meshes as SPEC's cull = auto does, strict
less-than depth test, OpenGL's own near/far clipping:

- none: the material colour;
- flat: the model evaluated once per face at its centroid with its face normal, in the vertex
  shader of an un-indexed vertex buffer whose three corners carry the face's centroid and normal,
  passed as a `flat` varying;
- gouraud: per-vertex lighting clamped to [0, 1], interpolated (perspective-correct, as SPEC's
  default);
- phong: the vertex normal and world position interpolated, the normal renormalised, the model
  evaluated per fragment.

Timing: llvmpipe frame = clear + draw + glFinish into an RGBA8 + 24-bit depth framebuffer (the
finished framebuffer; read-back timed separately); polyshade frame = render_frame into its 8-bit
framebuffer as `polyshade render` does it (common.render_timer: keep_depth=False, so that Phong,
and Gouraud with few triangles for its pixels, keep depth a band at a time and hand out none).
"depth kept" times the same frame with its whole depth buffer kept (keep_depth=True, Frame.depth),
as llvmpipe keeps its depth renderbuffer. The three are interleaved in one loop and each ratio is
of their medians. Images: the same shaders draw once more
into an RGBA32F framebuffer, read back, flipped to row 0 at the top, and compared with polyshade's
intensities by SPEC's error figures (coverage from alpha), and llvmpipe's own RGBA8 output with
polyshade's 8-bit image.

Threads: llvmpipe's rasterizer threads come from LP_NUM_THREADS, read when the context is created;
the 1-thread comparison therefore runs in a child process (`python -m benchmarks.peers --child`)
with LP_NUM_THREADS=1 and polyshade threads=1, interleaved there in the same way.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from . import common
from .common import fmt, fmt_ms, log, markdown_table

MAX_LIGHTS = 8

LIGHTING_GLSL = """
uniform vec3 eye;
uniform vec3 ambient_term;
uniform vec3 diffuse;
uniform float ks;
uniform float shininess;
uniform int blinn;
uniform int n_lights;
uniform vec4 light_vec[8];     // xyz: direction towards the light or position; w: 1 = point light
uniform vec3 light_color[8];
uniform vec3 light_atten[8];

vec3 illuminate(vec3 P, vec3 N) {
    vec3 I = ambient_term;
    vec3 V = normalize(eye - P);
    for (int k = 0; k < n_lights; ++k) {
        vec3 L;
        float att = 1.0;
        if (light_vec[k].w != 0.0) {
            L = light_vec[k].xyz - P;
            float d = length(L);
            if (!(d > 0.0)) continue;
            L /= d;
            att = 1.0 / (light_atten[k].x + light_atten[k].y * d + light_atten[k].z * d * d);
        } else {
            L = light_vec[k].xyz;
        }
        float ndl = dot(N, L);
        if (!(ndl > 0.0)) continue;
        float spec = 0.0;
        if (ks != 0.0) {
            float c;
            if (blinn != 0) {
                vec3 H = L + V;
                float hl = length(H);
                c = hl > 0.0 ? dot(N, H) / hl : 0.0;
            } else {
                c = dot(2.0 * ndl * N - L, V);
            }
            c = max(c, 0.0);
            spec = ks * (shininess == 0.0 ? 1.0 : (c > 0.0 ? pow(c, shininess) : 0.0));
        }
        I += light_color[k] * att * (diffuse * ndl + spec);
    }
    return I;
}
"""

SHADERS = {
    "none": ("""
#version 330
uniform mat4 vp;
in vec3 in_pos;
void main() { gl_Position = vp * vec4(in_pos, 1.0); }
""", """
#version 330
uniform vec3 color;
out vec4 frag;
void main() { frag = vec4(color, 1.0); }
"""),
    "flat": ("""
#version 330
uniform mat4 vp;
uniform int two_sided;
in vec3 in_pos;
in vec3 in_centroid;
in vec3 in_fnormal;
flat out vec3 c_front;
flat out vec3 c_back;
""" + LIGHTING_GLSL + """
void main() {
    gl_Position = vp * vec4(in_pos, 1.0);
    c_front = illuminate(in_centroid, in_fnormal);
    c_back = two_sided != 0 ? illuminate(in_centroid, -in_fnormal) : c_front;
}
""", """
#version 330
flat in vec3 c_front;
flat in vec3 c_back;
out vec4 frag;
void main() { frag = vec4(gl_FrontFacing ? c_front : c_back, 1.0); }
"""),
    "gouraud": ("""
#version 330
uniform mat4 vp;
uniform int two_sided;
in vec3 in_pos;
in vec3 in_normal;
out vec3 c_front;
out vec3 c_back;
""" + LIGHTING_GLSL + """
void main() {
    gl_Position = vp * vec4(in_pos, 1.0);
    c_front = clamp(illuminate(in_pos, in_normal), 0.0, 1.0);
    c_back = two_sided != 0 ? clamp(illuminate(in_pos, -in_normal), 0.0, 1.0) : c_front;
}
""", """
#version 330
in vec3 c_front;
in vec3 c_back;
out vec4 frag;
void main() { frag = vec4(gl_FrontFacing ? c_front : c_back, 1.0); }
"""),
    "phong": ("""
#version 330
uniform mat4 vp;
in vec3 in_pos;
in vec3 in_normal;
out vec3 v_pos;
out vec3 v_normal;
void main() {
    gl_Position = vp * vec4(in_pos, 1.0);
    v_pos = in_pos;
    v_normal = in_normal;
}
""", """
#version 330
in vec3 v_pos;
in vec3 v_normal;
out vec4 frag;
""" + LIGHTING_GLSL + """
void main() {
    vec3 n = gl_FrontFacing ? v_normal : -v_normal;
    // SPEC falls back to the face normal below length 1e-6; a smooth closed mesh never gets there.
    frag = vec4(illuminate(v_pos, normalize(n)), 1.0);
}
"""),
}


class Unavailable(Exception):
    pass


def open_context(threads):
    """(moderngl, ctx, info) with llvmpipe's thread count set; raises Unavailable with the reason."""
    os.environ["LP_NUM_THREADS"] = str(int(threads))
    try:
        import moderngl
    except ImportError as exc:
        raise Unavailable(f"moderngl is not installed ({exc}); `pip install -e .[peers]`") from None
    try:
        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as exc:  # noqa: BLE001 -- any EGL failure means: no peer here
        raise Unavailable(f"no headless EGL context ({type(exc).__name__}: {exc}); "
                          "see benchmarks/README.md for the Mesa packages") from None
    info = {"GL_RENDERER": ctx.info.get("GL_RENDERER"), "GL_VERSION": ctx.info.get("GL_VERSION"),
            "moderngl": moderngl.__version__, "LP_NUM_THREADS": os.environ["LP_NUM_THREADS"]}
    if "llvmpipe" not in str(info["GL_RENDERER"]).lower():
        ctx.release()
        raise Unavailable(f"the EGL context is {info['GL_RENDERER']!r}, not llvmpipe")
    return moderngl, ctx, info


class GLScene:
    """One scene ready to draw with llvmpipe: program, buffers, framebuffers."""

    def __init__(self, moderngl, ctx, mesh, scene):
        from polyshade.camera import view_projection
        from polyshade.scene import resolve_camera

        self.moderngl, self.ctx, self.scene = moderngl, ctx, scene
        w, h = scene.width, scene.height
        camera = resolve_camera(scene.camera, *mesh.bounds)
        shading = mesh.shading(scene.normals, scene.crease_angle, orient_outward=(scene.cull == "auto"))
        self.cull = scene.cull == "back" or (scene.cull == "auto" and bool(mesh.closed))
        vs, fs = SHADERS[scene.mode]
        prog = ctx.program(vertex_shader=vs, fragment_shader=fs)
        self.prog = prog
        prog["vp"].write(np.ascontiguousarray(view_projection(camera, w, h).T, dtype="f4").tobytes())
        if scene.mode == "none":
            prog["color"].value = tuple(float(c) for c in scene.material.color)
        else:
            # From the Scene itself, SPEC's terms (not from polyshade's internal packing, which may change).
            mat = scene.material
            color = np.asarray(mat.color, dtype=np.float64)
            if len(scene.lights) > MAX_LIGHTS:
                raise ValueError(f"the GLSL peer takes at most {MAX_LIGHTS} lights")
            prog["eye"].value = tuple(float(x) for x in camera.eye)
            prog["ambient_term"].value = tuple(mat.ka * np.asarray(scene.ambient, dtype=np.float64) * color)
            prog["diffuse"].value = tuple(mat.kd * color)
            prog["ks"].value = float(mat.ks)
            prog["shininess"].value = float(mat.shininess)
            prog["blinn"].value = int(scene.reflection == "blinn")
            prog["n_lights"].value = len(scene.lights)
            vec = np.zeros((MAX_LIGHTS, 4), "f4")
            col = np.zeros((MAX_LIGHTS, 3), "f4")
            att = np.zeros((MAX_LIGHTS, 3), "f4")
            for k, light in enumerate(scene.lights):
                if light.type == "point":
                    vec[k, :3] = light.position
                    vec[k, 3] = 1.0
                    att[k] = light.attenuation if light.attenuation is not None else (1.0, 0.0, 0.0)
                else:
                    d = np.asarray(light.direction, dtype=np.float64)
                    vec[k, :3] = d / np.linalg.norm(d)
                    att[k] = (1.0, 0.0, 0.0)
                col[k] = light.color
            prog["light_vec"].write(vec.tobytes())
            prog["light_color"].write(col.tobytes())
            prog["light_atten"].write(att.tobytes())
        if "two_sided" in prog:
            prog["two_sided"].value = 0 if self.cull else 1
        pos = shading.positions
        tris = shading.triangles
        if scene.mode == "flat":
            corners = pos[tris].reshape(-1, 3)
            centroid = np.repeat(pos[tris].mean(axis=1), 3, axis=0)
            fnormal = np.repeat(shading.face_normals, 3, axis=0)
            data = np.ascontiguousarray(np.hstack([corners, centroid, fnormal]), dtype="f4")
            self.vbo = ctx.buffer(data.tobytes())
            self.ibo = None
            self.vao = ctx.vertex_array(prog, [(self.vbo, "3f 3f 3f", "in_pos", "in_centroid", "in_fnormal")])
        else:
            if scene.mode == "none":
                data = np.ascontiguousarray(pos, dtype="f4")
                content = [(None, "3f", "in_pos")]
            else:
                data = np.ascontiguousarray(np.hstack([pos, shading.normals]), dtype="f4")
                content = [(None, "3f 3f", "in_pos", "in_normal")]
            self.vbo = ctx.buffer(data.tobytes())
            self.ibo = ctx.buffer(np.ascontiguousarray(tris, dtype="u4").tobytes())
            content = [(self.vbo, *c[1:]) for c in content]
            self.vao = ctx.vertex_array(prog, content, index_buffer=self.ibo, index_element_size=4)
        self.fbo8 = ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h), 4)],
                                    depth_attachment=ctx.depth_renderbuffer((w, h)))
        self.fbo32 = ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h), 4, dtype="f4")],
                                     depth_attachment=ctx.depth_renderbuffer((w, h)))

    def _draw(self, fbo):
        mgl, ctx = self.moderngl, self.ctx
        fbo.use()
        ctx.viewport = (0, 0, self.scene.width, self.scene.height)
        ctx.enable(mgl.DEPTH_TEST)
        ctx.depth_func = "<"
        if self.cull:
            ctx.enable(mgl.CULL_FACE)
            ctx.front_face = "ccw"
            ctx.cull_face = "back"
        else:
            ctx.disable(mgl.CULL_FACE)
        bg = self.scene.background
        fbo.clear(bg[0], bg[1], bg[2], 0.0, depth=1.0)
        self.vao.render(mgl.TRIANGLES)

    def frame(self):
        """One finished frame into the RGBA8 framebuffer (timed)."""
        self._draw(self.fbo8)
        self.ctx.finish()

    def read8(self):
        w, h = self.scene.width, self.scene.height
        return np.frombuffer(self.fbo8.read(components=4), np.uint8).reshape(h, w, 4)[::-1]

    def image32(self):
        """(intensity (H, W, 3) float64, coverage (H, W) bool), row 0 at the top."""
        w, h = self.scene.width, self.scene.height
        self._draw(self.fbo32)
        self.ctx.finish()
        a = np.frombuffer(self.fbo32.read(components=4, dtype="f4"), np.float32).reshape(h, w, 4)[::-1]
        return a[..., :3].astype(np.float64), a[..., 3] > 0.5

    def release(self):
        for obj in (self.vao, self.vbo, self.ibo, self.fbo8, self.fbo32, self.prog):
            if obj is not None:
                obj.release()


def build_mesh(kind, arg, width, height):
    from polyshade import primitives

    from .accuracy import TORUS_RADII
    from .scaling import layers

    if kind == "ico":
        return common.prepare_mesh(*primitives.icosphere(int(arg)))
    if kind == "torus":
        return common.prepare_mesh(*primitives.torus(*TORUS_RADII, *arg))
    if kind == "layers":
        return common.prepare_mesh(*layers(int(arg), width, height))
    raise ValueError(kind)


def eye_for(kind):
    from .accuracy import SURFACE_EYES

    return SURFACE_EYES["torus"] if kind == "torus" else (0.0, 0.0, 3.0)


def _with_polyshade_at_rest(frame):
    """frame, called once polyshade's pool threads have stopped polling for work: after a frame they
    poll for 2 ms (polyshade.workers.POLL_SECONDS), a core each, which llvmpipe's frame right after
    would otherwise start without. The rest costs llvmpipe's timing a few microseconds."""
    from polyshade import workers

    def at_rest():
        workers.rest()
        return frame()

    return at_rest


def compare(scenes, threads, repeats):
    """Rows of the side-by-side comparison of `scenes` [(label, kind, arg, mode, w, h)]."""
    from polyshade.image import to_output
    from polyshade.metrics import image_error, quantize
    from polyshade.pipeline import render_frame

    mgl, ctx, info = open_context(threads)
    rows = []
    meshes = {}
    try:
        for label, kind, arg, mode, w, h in scenes:
            key = (kind, json.dumps(arg), w, h) if kind == "layers" else (kind, json.dumps(arg))
            if key not in meshes:
                meshes = {key: build_mesh(kind, arg, w, h)}  # one mesh alive at a time
            mesh = meshes[key]
            scene = common.make_scene(mode, w, h, eye=eye_for(kind))
            gl = GLScene(mgl, ctx, mesh, scene)
            ps = common.StatsRecorder(common.render_timer(mesh, scene, threads))
            fns = {"polyshade": ps, "polyshade_depth": common.render_timer(mesh, scene, threads, keep_depth=True),
                   "llvmpipe": _with_polyshade_at_rest(gl.frame)}
            for _ in range(2):  # warm-up: JIT / shader variants, first-touch of the buffers
                for f in fns.values():
                    f()
            ps.reset()
            times, results = common.time_interleaved(fns, repeats, warmup=0)
            t_read, _ = common.time_call(gl.read8, max(3, repeats // 2), warmup=1)
            frame = render_frame(mesh, scene, threads=threads)  # untimed, float: for the image difference
            gl_int, gl_cov = gl.image32()
            err = image_error(gl_int, frame.intensity, gl_cov, frame.coverage)
            gl8 = gl.read8()
            ps8 = to_output(frame.intensity, frame.coverage, alpha=True)
            err8 = image_error(gl8, ps8)
            diff = np.abs(quantize(gl_int).astype(np.int32) - quantize(frame.intensity).astype(np.int32))
            both = gl_cov & frame.coverage
            over1 = int((diff[both].max(axis=-1) > 1).sum()) if both.any() else 0
            t_ps, t_gl = common.median(times["polyshade"]), common.median(times["llvmpipe"])
            t_ps_depth = common.median(times["polyshade_depth"])
            rows.append({
                "label": label, "kind": kind, "mode": mode, "width": w, "height": h, "threads": threads,
                "triangles": int(mesh.triangles.shape[0]),
                "polyshade_s": t_ps, "llvmpipe_s": t_gl, "ratio": t_ps / t_gl,
                "polyshade_depth_s": t_ps_depth, "ratio_depth": t_ps_depth / t_gl,
                "paired_ratio_median": common.median([a / b for a, b in zip(times["polyshade"], times["llvmpipe"])]),
                "polyshade_all": times["polyshade"], "llvmpipe_all": times["llvmpipe"],
                "llvmpipe_readback_s": common.median(t_read),
                "polyshade_stages": common.stage_medians(ps.stats),
                "mae": err.mae, "max_abs": err.max_abs, "psnr": err.psnr, "covered_both": err.covered_both,
                "only_llvmpipe": err.only_image, "only_polyshade": err.only_reference,
                "px_over_1": over1,
                "mae8": err8.mae, "max8": err8.max_abs, "psnr8": err8.psnr,
                "overdraw": frame.stats.get("overdraw"),
            })
            log(f"  peers {threads}t {label:28s} {mode:8s} polyshade {t_ps * 1e3:7.1f} ms  llvmpipe "
                f"{t_gl * 1e3:7.1f} ms  ratio {t_ps / t_gl:5.2f}  MAE {err.mae:.3f} max {err.max_abs:.0f} "
                f"coverage +{err.only_image}/-{err.only_reference}")
            if mode == "phong" and kind == "ico" and "diff_example" not in info:
                info["diff_example"] = label
            gl.release()
    finally:
        ctx.release()
    return rows, info


def difference_maps(scenes, threads):
    """{label mode: (H, W) max-channel |llvmpipe - polyshade| map} for a few scenes (for plots)."""
    from .accuracy import error_map

    mgl, ctx, info = open_context(threads)
    out = {}
    try:
        for label, kind, arg, mode, w, h in scenes:
            mesh = build_mesh(kind, arg, w, h)
            scene = common.make_scene(mode, w, h, eye=eye_for(kind))
            gl = GLScene(mgl, ctx, mesh, scene)
            from polyshade.pipeline import render_frame

            frame = render_frame(mesh, scene, threads=threads)
            gl_int, gl_cov = gl.image32()
            m = error_map(gl_int, gl_cov, frame.intensity, frame.coverage)
            # Differences are single pixels: show a 41x41 crop around the largest one (or a mismatch).
            score = np.where(np.isnan(m), -2.0, np.where(m < 0, 1e9, m))
            y, x = np.unravel_index(int(np.argmax(score)), m.shape)
            r = 20
            y0, x0 = max(0, y - r), max(0, x - r)
            out[f"{label} {mode}: crop at x={x}, y={y}"] = m[y0:y + r + 1, x0:x + r + 1]
            gl.release()
    finally:
        ctx.release()
    return out


def run(cfg, threads=common.DEFAULT_THREADS):
    """{'rows': [...], 'info': {...}, 'skipped': reason or None, 'child_rows': [...]}"""
    result = {"rows": [], "info": {}, "skipped": None, "thread_rows": [], "thread_skipped": None}
    try:
        rows, info = compare(cfg.peer_scenes, threads, cfg.peer_repeats)
    except Unavailable as exc:
        result["skipped"] = str(exc)
        log(f"  peer llvmpipe skipped: {exc}")
        return result
    result["rows"], result["info"] = rows, info
    if cfg.peer_thread_scenes:
        with tempfile.TemporaryDirectory() as tmp:
            spec = os.path.join(tmp, "scenes.json")
            out = os.path.join(tmp, "rows.json")
            with open(spec, "w") as f:
                json.dump({"scenes": cfg.peer_thread_scenes, "repeats": cfg.peer_repeats}, f)
            env = common.child_env(LP_NUM_THREADS="1")
            proc = subprocess.run([sys.executable, "-m", "benchmarks.peers", "--child", spec, out, "--threads", "1"],
                                  cwd=common.REPO_ROOT, env=env, capture_output=True, text=True)
            sys.stdout.write(proc.stdout)
            if proc.returncode != 0 or not os.path.exists(out):
                result["thread_skipped"] = f"1-thread child failed (exit {proc.returncode}): {proc.stderr[-2000:]}"
                log("  " + result["thread_skipped"])
            else:
                with open(out) as f:
                    child = json.load(f)
                result["thread_rows"] = child["rows"]
                result["thread_info"] = child["info"]
    return result


def _main():
    ap = argparse.ArgumentParser(description="child process of the peer comparison (one thread count)")
    ap.add_argument("--child", nargs=2, metavar=("SCENES_JSON", "OUT_JSON"), required=True)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    with open(args.child[0]) as f:
        spec = json.load(f)
    common.warm_up_kernels(args.threads)
    scenes = [tuple(s) for s in spec["scenes"]]
    scenes = [(lab, kind, tuple(arg) if isinstance(arg, list) else arg, mode, w, h)
              for lab, kind, arg, mode, w, h in scenes]
    rows, info = compare(scenes, args.threads, spec["repeats"])
    with open(args.child[1], "w") as f:
        json.dump({"rows": rows, "info": info}, f)


# --------------------------------------------------------------------------------------------------
# Tables


def ratio_table(rows):
    header = ["scene", "mode", "triangles", "size", "threads", "polyshade ms", "llvmpipe ms",
              "ratio polyshade / llvmpipe", "(median of paired ratios)", "polyshade ms, depth kept",
              "ratio, depth kept", "llvmpipe read-back ms"]
    body = [[r["label"], r["mode"], fmt(r["triangles"]), f"{r['width']}x{r['height']}", r["threads"],
             fmt_ms(r["polyshade_s"]), fmt_ms(r["llvmpipe_s"]), f"**{r['ratio']:.2f}**",
             f"{r['paired_ratio_median']:.2f}", fmt_ms(r["polyshade_depth_s"]), f"{r['ratio_depth']:.2f}",
             fmt_ms(r["llvmpipe_readback_s"])] for r in rows]
    return markdown_table(header, body)


def diff_table(rows):
    header = ["scene", "mode", "threads", "MAE", "max", "PSNR dB", "pixels > 1 apart", "covered both",
              "only llvmpipe", "only polyshade", "8-bit outputs: MAE", "max", "PSNR dB"]
    body = [[r["label"], r["mode"], r["threads"], fmt(r["mae"], 4), fmt(r["max_abs"], 0), fmt(r["psnr"], 1),
             fmt(r["px_over_1"]), fmt(r["covered_both"]), fmt(r["only_llvmpipe"]), fmt(r["only_polyshade"]),
             fmt(r["mae8"], 4), fmt(r["max8"], 0), fmt(r["psnr8"], 1)] for r in rows]
    return markdown_table(header, body)


if __name__ == "__main__":
    _main()
