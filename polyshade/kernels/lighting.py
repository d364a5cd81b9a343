"""The illumination model of SPEC.md, one function for every mode.

    I = ka * ambient * color
      + sum over lights of  light.color * att * ( kd * max(N.L, 0) * color  +  ks * specular )

with L towards the light, V = normalize(eye - P) (local viewer), Phong specular max(R.V, 0)^n with
R = 2 (N.L) N - L, or Blinn-Phong max(N.H, 0)^n with H = normalize(L + V). A light adds nothing where
N.L <= 0. All vectors are world space; N must be unit length and point to the side being lit (the
caller flips it for a visible back face).

`illuminate` is called per face (flat), per vertex (Gouraud) and per pixel (Phong), with the surface
colour at that point (the material colour, or the mesh's vertex colours). Its scene-wide
inputs are packed once per frame by `pack_lighting` into two float64 arrays so that kernels never
see Python objects.
"""
import math

import numpy as np
from .jit import njit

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


# Points lit per part at least (polyshade.workers.parts_for): about 0.1 ms of work.
MIN_POINTS_PER_PART = 4096

# illuminate_points' `only` argument meaning "every point".
EVERY_POINT = np.zeros(0, np.uint8)


def illuminate_points(positions, normals, colors, flip, material, lights, clamp, only, out):
    """Light many points: out[i] = illuminate(positions[i], normals[i] * (-1 if flip else 1), colors[i]).

    positions, normals: (k, 3) float64 world space, normals unit length. colors: (k, 3) surface
    colour per point, or (1, 3): the same colour for every point. flip: light the other side
    (two-sided lighting of back faces). clamp: clamp each channel to [0, 1] (Gouraud's vertex
    intensities, SPEC). only: (k,) uint8, light just the points where it is nonzero (out is left
    as it was elsewhere), or EVERY_POINT. out: (k, 3) float64, written.
    """
    run_parts(illuminate_points_part, parts_for(positions.shape[0], MIN_POINTS_PER_PART), positions, normals, colors,
              flip, material, lights, clamp, only, out)


@njit(cache=True, nogil=True, error_model="numpy")
def illuminate_points_part(part, n_parts, positions, normals, colors, flip, material, lights, clamp, only, out):
    """illuminate_points() for points [part * k // n_parts, (part + 1) * k // n_parts)."""
    sign = -1.0 if flip else 1.0
    color_step = 1 if colors.shape[0] > 1 else 0  # 0: one colour row shared by every point
    every = only.shape[0] == 0
    k = positions.shape[0]
    for i in range(part * k // n_parts, (part + 1) * k // n_parts):
        if not every and only[i] == 0:
            continue
        c = i * color_step
        r, g, b = illuminate(positions[i, 0], positions[i, 1], positions[i, 2],
                             sign * normals[i, 0], sign * normals[i, 1], sign * normals[i, 2],
                             colors[c, 0], colors[c, 1], colors[c, 2], material, lights)
        if clamp:
            r = min(max(r, 0.0), 1.0)
            g = min(max(g, 0.0), 1.0)
            b = min(max(b, 0.0), 1.0)
        out[i, 0] = r
        out[i, 1] = g
        out[i, 2] = b
