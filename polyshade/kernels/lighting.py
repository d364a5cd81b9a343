"""The illumination model of SPEC.md, the same for every mode.

    I = ka * ambient * color
      + sum over lights of  light.color * att * ( kd * max(N.L, 0) * color  +  ks * specular )

with L towards the light, V = normalize(eye - P) (local viewer), Phong specular max(R.V, 0)^n with
R = 2 (N.L) N - L, or Blinn-Phong max(N.H, 0)^n with H = normalize(L + V). A light adds nothing where
N.L <= 0. All vectors are world space; N must be unit length and point to the side being lit (the
caller flips it for a visible back face).

`illuminate` is the model for one point, as SPEC states it. The kernels light many points at once
with `illuminate_columns`, the same operations in SIMD loops (the same bits: tests/test_lighting.py
compares them), per face (flat), per vertex (Gouraud) and per pixel (Phong), with the surface
colour at that point (the material colour, or the mesh's vertex colours). Their scene-wide
inputs are packed once per frame by `pack_lighting` into two float64 arrays so that kernels never
see Python objects.
"""
import math

import numpy as np
from .indexing import unsigned
from .jit import njit
from .quantize import quantize_level

from ..workers import parts_for, run_parts

# Layout of the `material` vector.
M_EYE = 0            # 0..2  eye position, world space
M_AMBIENT = 3        # 3..5  ka * ambient light colour (the surface colour multiplies it per point)
M_KD = 6             # kd
M_COLOR = 7          # 7..9  material colour (the surface colour where no vertex colours are used)
M_KS = 10            # ks
M_SHININESS = 11     # Phong exponent n
M_BLINN = 12         # 1.0 for Blinn-Phong, 0.0 for Phong reflection
M_POWER_STEPS = 13   # the shininess as a whole number 1..MAX_INTEGER_SHININESS, else 0 (see _power)
M_SIZE = 14

# Whole shininess up to this is raised by repeated squaring (a handful of multiplies) instead of
# math.pow (tens of nanoseconds, once per pixel in Phong shading). Each squaring doubles the relative
# rounding error, so the result is within about n * 2**-53 of math.pow: 3e-14 at n = 256.
MAX_INTEGER_SHININESS = 256

# Layout of one row of the `lights` array (n_lights, L_SIZE).
L_POINT = 0          # 1.0 for a point light, 0.0 for a directional one
L_VEC = 1            # 1..3  directional: unit direction towards the light; point: position
L_COLOR = 4          # 4..6  light colour
L_ATTEN = 7          # 7..9  kc, kl, kq (point lights; 1, 0, 0 = no attenuation)
L_SIZE = 10

# Largest attenuation factor: 1 / (kc + kl d + kq d^2) can overflow to inf (kc = 1e-320), and a light
# colour channel of 0 times inf is NaN. Capped, a zero channel stays zero and the rest saturates.
MAX_ATTENUATION = 1e300


def material_color(material):
    """(1, 3) float64: the material colour as a one-row colour table for illuminate_points."""
    return np.ascontiguousarray(material[M_COLOR:M_COLOR + 3].reshape(1, 3))


def pack_lighting(scene, eye):
    """(material (M_SIZE,), lights (n, L_SIZE)) float64 arrays for the kernels, from a Scene."""
    mat = scene.material
    color = np.asarray(mat.color, dtype=np.float64)
    material = np.zeros(M_SIZE)
    material[M_EYE:M_EYE + 3] = eye
    material[M_AMBIENT:M_AMBIENT + 3] = mat.ka * np.asarray(scene.ambient, dtype=np.float64)
    material[M_KD] = mat.kd
    material[M_COLOR:M_COLOR + 3] = color
    material[M_KS] = mat.ks
    material[M_SHININESS] = mat.shininess
    material[M_BLINN] = 1.0 if scene.reflection == "blinn" else 0.0
    n = float(mat.shininess)
    material[M_POWER_STEPS] = n if n.is_integer() and 1 <= n <= MAX_INTEGER_SHININESS else 0.0
    lights = np.zeros((len(scene.lights), L_SIZE))
    for row, light in zip(lights, scene.lights):
        if light.type == "point":
            row[L_POINT] = 1.0
            row[L_VEC:L_VEC + 3] = light.position
            row[L_ATTEN:L_ATTEN + 3] = light.attenuation if light.attenuation is not None else (1.0, 0.0, 0.0)
        else:
            direction = np.asarray(light.direction, dtype=np.float64)
            row[L_VEC:L_VEC + 3] = direction / np.linalg.norm(direction)
            row[L_ATTEN:L_ATTEN + 3] = (1.0, 0.0, 0.0)
        row[L_COLOR:L_COLOR + 3] = light.color
    return material, lights


@njit(cache=True)
def _power(base, exponent, whole):
    """base ** exponent for base in [0, 1]; by repeated squaring when `whole` (the exponent as a whole
    number >= 1) is nonzero, within about exponent * 2**-53 relative of math.pow."""
    if whole == 0.0:
        return math.pow(base, exponent)
    n = int(whole)
    result = 1.0
    square = base
    while n > 0:
        if n & 1:
            result *= square
        square *= square
        n >>= 1
    return result


# _nrt=False: borrow the arrays without reference counting, which in a per-pixel call cost two
# atomic operations (docs/architecture.md, 'No array arguments in per-pixel or per-triangle calls').
@njit(cache=True, _nrt=False)
def illuminate(px, py, pz, nx, ny, nz, cr, cg, cb, material, lights):
    """Intensity (r, g, b), unclamped, at world point P with unit world normal N and surface colour C."""
    r = material[M_AMBIENT] * cr
    g = material[M_AMBIENT + 1] * cg
    b = material[M_AMBIENT + 2] * cb
    kd = material[M_KD]
    ks = material[M_KS]
    shininess = material[M_SHININESS]
    power_steps = material[M_POWER_STEPS]
    blinn = material[M_BLINN] != 0.0
    # V is only needed for specular; computing it lazily keeps ks = 0 scenes cheap.
    vx = vy = vz = 0.0
    have_v = False
    for k in range(lights.shape[0]):
        if lights[k, L_POINT] != 0.0:
            lx = lights[k, L_VEC] - px
            ly = lights[k, L_VEC + 1] - py
            lz = lights[k, L_VEC + 2] - pz
            dist = math.sqrt(lx * lx + ly * ly + lz * lz)
            if not dist > 0.0:
                continue  # the light sits on the surface: no direction, so no contribution
            lx /= dist
            ly /= dist
            lz /= dist
            att = min(1.0 / (lights[k, L_ATTEN] + lights[k, L_ATTEN + 1] * dist
                             + lights[k, L_ATTEN + 2] * dist * dist), MAX_ATTENUATION)
        else:
            lx = lights[k, L_VEC]
            ly = lights[k, L_VEC + 1]
            lz = lights[k, L_VEC + 2]
            att = 1.0
        n_dot_l = nx * lx + ny * ly + nz * lz
        if not n_dot_l > 0.0:
            continue  # SPEC: no diffuse and no specular where N.L <= 0
        spec = 0.0
        if ks != 0.0:
            if not have_v:
                vx = material[M_EYE] - px
                vy = material[M_EYE + 1] - py
                vz = material[M_EYE + 2] - pz
                vlen = math.sqrt(vx * vx + vy * vy + vz * vz)
                if vlen > 0.0:
                    vx /= vlen
                    vy /= vlen
                    vz /= vlen
                have_v = True
            if blinn:
                hx = lx + vx
                hy = ly + vy
                hz = lz + vz
                hlen = math.sqrt(hx * hx + hy * hy + hz * hz)
                cos_spec = (nx * hx + ny * hy + nz * hz) / hlen if hlen > 0.0 else 0.0
            else:
                two_ndl = 2.0 * n_dot_l
                cos_spec = (two_ndl * nx - lx) * vx + (two_ndl * ny - ly) * vy + (two_ndl * nz - lz) * vz
            # max(cos, 0) ** n, with 0 ** 0 = 1 so that shininess 0 gives specular 1 (SPEC).
            spec = ks * _power(max(cos_spec, 0.0), shininess, power_steps)
        lr = lights[k, L_COLOR] * att
        lg = lights[k, L_COLOR + 1] * att
        lb = lights[k, L_COLOR + 2] * att
        r += lr * (kd * n_dot_l * cr + spec)
        g += lg * (kd * n_dot_l * cg + spec)
        b += lb * (kd * n_dot_l * cb + spec)
    return r, g, b


# illuminate_columns lights up to COLUMNS points at a time, held column-wise: row k of its work
# array is work[k * COLUMNS : (k + 1) * COLUMNS], one value per point. Each step of the model is
# then a loop over the points with unit stride, which LLVM turns into SIMD (4 points per
# instruction with AVX2): a pixel's lighting is a chain of square roots and divisions too long for
# the processor to overlap many pixels of the scalar illuminate(). Rows of 1 KB keep the work
# array (22 KB) in the L1 cache.
COLUMNS = 128
W_NX, W_NY, W_NZ = 0, 1, 2     # in: unit normal, world space, towards the side lit
W_PX, W_PY, W_PZ = 3, 4, 5     # in: world position
W_CR, W_CG, W_CB = 6, 7, 8     # in: surface colour
W_R, W_G, W_B = 9, 10, 11      # out: intensity, unclamped
W_VX, W_VY, W_VZ = 12, 13, 14  # V (unit, towards the eye)
W_ATT = 15                     # one light's colour factor (attenuation)
W_NDL = 16                     # one light's N.L, or -1 where it adds nothing
W_BASE = 17                    # max(cos, 0), then its squares
W_SPEC = 18                    # ks * specular
W_LX, W_LY, W_LZ = 19, 20, 21  # a point light's L (unit, towards the light)
W_ROWS = 22


# error_model="numpy": a division by zero gives inf or NaN instead of raising (a point light on
# the surface divides L by a zero distance; the result is masked).
@njit(cache=True, _nrt=False, error_model="numpy")
def illuminate_columns(work, m, material, lights):
    """illuminate() of points 0..m-1 (m <= COLUMNS) of `work` (W_ROWS * COLUMNS,) float64, held
    column-wise (see COLUMNS): reads rows W_N*, W_P*, W_C*, writes W_R, W_G, W_B and overwrites the
    other rows.

    The same operations in the same order as illuminate(), so the same bits; its branches become
    selects, and what illuminate() computes lazily (V) is computed for every point when ks != 0.
    """
    kd = material[M_KD]
    ks = material[M_KS]
    shininess = material[M_SHININESS]
    power_steps = material[M_POWER_STEPS]
    blinn = material[M_BLINN] != 0.0
    ex, ey, ez = material[M_EYE], material[M_EYE + 1], material[M_EYE + 2]
    ar, ag, ab = material[M_AMBIENT], material[M_AMBIENT + 1], material[M_AMBIENT + 2]
    n = COLUMNS
    for j in range(m):
        work[W_R * n + j] = ar * work[W_CR * n + j]
        work[W_G * n + j] = ag * work[W_CG * n + j]
        work[W_B * n + j] = ab * work[W_CB * n + j]
    if ks != 0.0:
        for j in range(m):
            vx = ex - work[W_PX * n + j]
            vy = ey - work[W_PY * n + j]
            vz = ez - work[W_PZ * n + j]
            vlen = math.sqrt(vx * vx + vy * vy + vz * vz)
            if vlen > 0.0:
                vx /= vlen
                vy /= vlen
                vz /= vlen
            work[W_VX * n + j] = vx
            work[W_VY * n + j] = vy
            work[W_VZ * n + j] = vz
    for k in range(lights.shape[0]):
        point = lights[k, L_POINT] != 0.0
        qx, qy, qz = lights[k, L_VEC], lights[k, L_VEC + 1], lights[k, L_VEC + 2]
        kc, kl, kq = lights[k, L_ATTEN], lights[k, L_ATTEN + 1], lights[k, L_ATTEN + 2]
        if point:
            # A point light's L and attenuation in a loop of their own: inside the loop below,
            # LLVM computed them (a square root and four divisions a point) and then selected
            # the directional values, for directional lights too.
            for j in range(m):
                lx = qx - work[W_PX * n + j]
                ly = qy - work[W_PY * n + j]
                lz = qz - work[W_PZ * n + j]
                dist = math.sqrt(lx * lx + ly * ly + lz * lz)
                # NaN where dist = 0 (error_model="numpy"), which the W_NDL flag below masks.
                work[W_LX * n + j] = lx / dist
                work[W_LY * n + j] = ly / dist
                work[W_LZ * n + j] = lz / dist
                work[W_ATT * n + j] = min(1.0 / (kc + kl * dist + kq * dist * dist), MAX_ATTENUATION)
                # W_NDL holds whether the light is lit until the loop below: not where the light
                # sits on the surface (dist = 0), which it then adds nothing to.
                work[W_NDL * n + j] = 1.0 if dist > 0.0 else -1.0
        for j in range(m):
            if point:
                lx = work[W_LX * n + j]
                ly = work[W_LY * n + j]
                lz = work[W_LZ * n + j]
                att = work[W_ATT * n + j]
                lit = work[W_NDL * n + j] > 0.0
            else:
                lx, ly, lz = qx, qy, qz
                att = 1.0
                lit = True
            nx = work[W_NX * n + j]
            ny = work[W_NY * n + j]
            nz = work[W_NZ * n + j]
            n_dot_l = nx * lx + ny * ly + nz * lz
            work[W_ATT * n + j] = att
            work[W_NDL * n + j] = n_dot_l if lit else -1.0
            if ks != 0.0:
                if blinn:
                    hx = lx + work[W_VX * n + j]
                    hy = ly + work[W_VY * n + j]
                    hz = lz + work[W_VZ * n + j]
                    hlen = math.sqrt(hx * hx + hy * hy + hz * hz)
                    cos_spec = (nx * hx + ny * hy + nz * hz) / hlen if hlen > 0.0 else 0.0
                else:
                    two_ndl = 2.0 * n_dot_l
                    cos_spec = ((two_ndl * nx - lx) * work[W_VX * n + j] + (two_ndl * ny - ly) * work[W_VY * n + j]
                                + (two_ndl * nz - lz) * work[W_VZ * n + j])
                work[W_BASE * n + j] = max(cos_spec, 0.0)
        # W_SPEC = ks * _power(W_BASE, shininess, power_steps), 0 where ks = 0. The repeated squaring
        # runs step by step over all the points (the steps are the same for every point), so each step
        # is a SIMD loop, with _power's multiplies in its order (1 * x is left out: it is x). Written
        # here, not in a function: called per light, a function of these loops took 20% of the stage.
        if ks == 0.0:
            for j in range(m):
                work[W_SPEC * n + j] = 0.0
        elif power_steps == 0.0:
            for j in range(m):
                work[W_SPEC * n + j] = ks * math.pow(work[W_BASE * n + j], shininess)
        else:
            steps = int(power_steps)
            first = True
            while steps > 0:
                if steps & 1:
                    if first:
                        for j in range(m):
                            work[W_SPEC * n + j] = work[W_BASE * n + j]
                        first = False
                    else:
                        for j in range(m):
                            work[W_SPEC * n + j] *= work[W_BASE * n + j]
                steps >>= 1
                if steps > 0:  # the last square would go unused
                    for j in range(m):
                        work[W_BASE * n + j] *= work[W_BASE * n + j]
            for j in range(m):
                work[W_SPEC * n + j] = ks * work[W_SPEC * n + j]
        lr, lg, lb = lights[k, L_COLOR], lights[k, L_COLOR + 1], lights[k, L_COLOR + 2]
        for j in range(m):
            n_dot_l = work[W_NDL * n + j]
            att = work[W_ATT * n + j]
            spec = work[W_SPEC * n + j]
            r = work[W_R * n + j]
            g = work[W_G * n + j]
            b = work[W_B * n + j]
            if n_dot_l > 0.0:  # SPEC: no diffuse and no specular where N.L <= 0
                r += lr * att * (kd * n_dot_l * work[W_CR * n + j] + spec)
                g += lg * att * (kd * n_dot_l * work[W_CG * n + j] + spec)
                b += lb * att * (kd * n_dot_l * work[W_CB * n + j] + spec)
            work[W_R * n + j] = r
            work[W_G * n + j] = g
            work[W_B * n + j] = b


# Points lit per part at least (polyshade.workers.parts_for): about 0.1 ms of work.
MIN_POINTS_PER_PART = 4096

# illuminate_points' `only` argument meaning "every point".
EVERY_POINT = np.zeros(0, np.uint8)

# illuminate_points' `out_8bit` argument meaning "no 8-bit levels".
NO_LEVELS = np.zeros((0, 3), np.uint8)


def illuminate_points(positions, normals, colors, flip, material, lights, clamp, only, out, out_8bit=NO_LEVELS,
                      faces=None):
    """Light many points: out[i] = illuminate(positions[i], normals[i] * (-1 if flip else 1), colors[i]),
    the same bits, through illuminate_columns.

    positions, normals: (k, 3) float64 world space, normals unit length. colors: (k, 3) surface
    colour per point, or (1, 3): the same colour for every point. flip: light the other side
    (two-sided lighting of back faces). clamp: clamp each channel to [0, 1] (Gouraud's vertex
    intensities, SPEC). only: (k,) uint8, light just the points where it is nonzero (out is left
    as it was elsewhere), or EVERY_POINT. out: (k, 3) float64, written. out_8bit: (k, 3) uint8, also
    written with SPEC's 8-bit level of each value of out (quantize.quantize_value), or NO_LEVELS.

    faces: None, or (triangles (m, 3) int32, face (T,) int32, side (T,) int8): flat mode's points,
    gathered as they are lit instead of written out first: T points, point t on face f = face[t] of
    the mesh `triangles` indexes, at its centroid (a + b + c) / 3 of its corners in `positions` (the
    bits numpy's mean gives), with the face normal normals[f] * side[t] (normals: (m, 3) face
    normals; side -1 for a back face), and, when colors has a row per vertex, the mean of its
    corners' colours. out, out_8bit and only then have a row per point (T).
    """
    triangles, face, side = _NO_FACES if faces is None else faces
    n_points = positions.shape[0] if faces is None else face.shape[0]
    n_parts = parts_for(n_points, MIN_POINTS_PER_PART)
    work = np.empty((n_parts, W_ROWS * COLUMNS))
    picked = np.empty((n_parts, COLUMNS), np.int64)
    run_parts(illuminate_points_part, n_parts, positions, normals, colors, flip, material, lights, clamp, only, out,
              out_8bit, work, picked, triangles, face, side)


# illuminate_points' `faces` when there are none: the points are given. Typed as flat mode's
# arguments are (the mesh's triangles read-only, the draw list's arrays not), so that the kernel
# compiles once.
_NO_FACES = (np.zeros((0, 3), np.int32), np.zeros(0, np.int32), np.zeros(0, np.int8))
_NO_FACES[0].flags.writeable = False


@njit(cache=True, nogil=True, error_model="numpy")
def illuminate_points_part(part, n_parts, positions, normals, colors, flip, material, lights, clamp, only, out,
                           out_8bit, work, picked, triangles, face, side):
    """illuminate_points() for points [part * k // n_parts, (part + 1) * k // n_parts), COLUMNS at a
    time (k: the points, or with faces, face.shape[0] of them). work: (n_parts, W_ROWS * COLUMNS)
    float64, picked: (n_parts, COLUMNS) int64: each part's rows, overwritten. triangles, face,
    side: illuminate_points' faces, or 0-length (_NO_FACES) when the points are given."""
    sign = -1.0 if flip else 1.0
    color_step = 1 if colors.shape[0] > 1 else 0  # 0: one colour row shared by every point
    every = only.shape[0] == 0
    levels = out_8bit.shape[0] > 0
    by_face = face.shape[0] > 0
    k = face.shape[0] if by_face else positions.shape[0]
    own = work[part]
    chosen = picked[part]
    n = COLUMNS
    end = (part + 1) * k // n_parts
    i = part * k // n_parts
    while i < end:
        m = 0
        while i < end and m < n:
            if every or only[i] != 0:
                chosen[m] = i
                m += 1
            i += 1
        if by_face:
            for j in range(m):
                t = unsigned(chosen[j])  # no wrap-around (kernels/indexing.py)
                f = unsigned(face[t])
                a = unsigned(triangles[f, 0])
                b = unsigned(triangles[f, 1])
                c = unsigned(triangles[f, 2])
                facing = side[t]
                own[W_NX * n + j] = sign * (normals[f, 0] * facing)
                own[W_NY * n + j] = sign * (normals[f, 1] * facing)
                own[W_NZ * n + j] = sign * (normals[f, 2] * facing)
                own[W_PX * n + j] = (positions[a, 0] + positions[b, 0] + positions[c, 0]) / 3.0
                own[W_PY * n + j] = (positions[a, 1] + positions[b, 1] + positions[c, 1]) / 3.0
                own[W_PZ * n + j] = (positions[a, 2] + positions[b, 2] + positions[c, 2]) / 3.0
                if color_step:
                    own[W_CR * n + j] = (colors[a, 0] + colors[b, 0] + colors[c, 0]) / 3.0
                    own[W_CG * n + j] = (colors[a, 1] + colors[b, 1] + colors[c, 1]) / 3.0
                    own[W_CB * n + j] = (colors[a, 2] + colors[b, 2] + colors[c, 2]) / 3.0
                else:
                    own[W_CR * n + j] = colors[0, 0]
                    own[W_CG * n + j] = colors[0, 1]
                    own[W_CB * n + j] = colors[0, 2]
        else:
            for j in range(m):
                p = unsigned(chosen[j])  # no wrap-around (kernels/indexing.py)
                c = unsigned(chosen[j] * color_step)
                own[W_NX * n + j] = sign * normals[p, 0]
                own[W_NY * n + j] = sign * normals[p, 1]
                own[W_NZ * n + j] = sign * normals[p, 2]
                own[W_PX * n + j] = positions[p, 0]
                own[W_PY * n + j] = positions[p, 1]
                own[W_PZ * n + j] = positions[p, 2]
                own[W_CR * n + j] = colors[c, 0]
                own[W_CG * n + j] = colors[c, 1]
                own[W_CB * n + j] = colors[c, 2]
        illuminate_columns(own, m, material, lights)
        for j in range(m):
            p = unsigned(chosen[j])  # no wrap-around (kernels/indexing.py)
            r = own[W_R * n + j]
            g = own[W_G * n + j]
            b = own[W_B * n + j]
            if clamp:
                r = min(max(r, 0.0), 1.0)
                g = min(max(g, 0.0), 1.0)
                b = min(max(b, 0.0), 1.0)
            out[p, 0] = r
            out[p, 1] = g
            out[p, 2] = b
            if levels:
                out_8bit[p, 0] = np.uint8(quantize_level(r))
                out_8bit[p, 1] = np.uint8(quantize_level(g))
                out_8bit[p, 2] = np.uint8(quantize_level(b))
