"""Stress: bad files. Hypothesis-generated malformed OBJ and PLY text (bad and out-of-range negative
indices, NaN, truncated binary PLY, empty files) gives MeshError with a one-line message, never another
exception or a hang; through the CLI: exit code 1, one line on stderr, no traceback, no output file."""
import struct
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from polyshade.errors import MeshError
from polyshade.mesh import read_obj, read_ply

number = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
                   st.integers(-5, 5).map(str), st.sampled_from(["nan", "-inf", "1e400", "x", "", "1e-400"]))
index = st.one_of(st.integers(-12, 12).map(str), st.sampled_from(["0", "-99999999999", "1//", "1/2/3/4", "/", "a", ""]))
obj_line = st.one_of(
    st.builds(lambda xs: "v " + " ".join(xs), st.lists(number, min_size=0, max_size=7)),
    st.builds(lambda xs: "vn " + " ".join(xs), st.lists(number, min_size=0, max_size=4)),
    st.builds(lambda xs: "f " + " ".join(xs), st.lists(index, min_size=0, max_size=6)),
    st.sampled_from(["", "# c", "o x", "vt 0 0", "usemtl m", "f", "v", "\\", "\x00", "f 1 2 3 \\"]),
)

SETTINGS = settings(max_examples=150, deadline=2000, suppress_health_check=[HealthCheck.too_slow],
                    derandomize=True)


def _check(reader, data):
    try:
        arrays = reader(data, "bad")
    except MeshError as exc:
        message = str(exc)
        assert message.startswith("bad") and "\n" not in message and len(message) < 400
        return
    # Accepted: it must then also be a valid Mesh (or a clean MeshError from validation).
    from polyshade.mesh import Mesh
    try:
        m = Mesh.from_arrays(**arrays, path="bad")
    except MeshError as exc:
        assert "\n" not in str(exc)
        return
    assert np.all(np.isfinite(m.vertices))
    assert m.triangles.min() >= 0 and m.triangles.max() < len(m.vertices)


@SETTINGS
@given(st.lists(obj_line, min_size=0, max_size=12))
def test_malformed_obj_gives_mesh_error(lines):
    """Random OBJ text: a MeshError with a one-line message naming the file, or a valid mesh."""
    _check(read_obj, ("\n".join(lines)).encode("utf-8", "surrogatepass"))


def _ply_header(fmt, n_vertices, n_faces, extra=""):
    return (f"ply\nformat {fmt} 1.0\nelement vertex {n_vertices}\nproperty float x\nproperty float y\n"
            f"property float z\n{extra}element face {n_faces}\nproperty list uchar int vertex_indices\n"
            f"end_header\n").encode()


@SETTINGS
@given(st.integers(0, 5), st.integers(0, 4), st.lists(number, max_size=20), st.lists(index, max_size=16),
       st.booleans())
def test_malformed_ascii_ply_gives_mesh_error(n_vertices, n_faces, values, indices, header_lies):
    """Random ASCII PLY bodies (values and index lists that may not match the header)."""
    body = " ".join(values) + "\n" + " ".join(indices) + "\n"
    _check(read_ply, _ply_header("ascii", n_vertices + header_lies, n_faces) + body.encode())


def _binary_ply(vertices, faces):
    data = _ply_header("binary_little_endian", len(vertices), len(faces))
    for v in vertices:
        data += struct.pack("<3f", *v)
    for f in faces:
        data += struct.pack("<B", len(f)) + struct.pack(f"<{len(f)}i", *f)
    return data


GOOD_BINARY = _binary_ply([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)], [(0, 1, 2), (1, 3, 2)])


@SETTINGS
@given(st.integers(len(_ply_header("binary_little_endian", 4, 2)), len(GOOD_BINARY) - 1))
def test_truncated_binary_ply_gives_mesh_error(cut):
    """A binary PLY cut anywhere in its body: MeshError."""
    with pytest.raises(MeshError):
        arrays = read_ply(GOOD_BINARY[:cut], "bad")
        from polyshade.mesh import Mesh
        Mesh.from_arrays(**arrays, path="bad")


@SETTINGS
@given(st.lists(st.tuples(st.integers(-10, 10), st.integers(-10, 10), st.integers(-2 ** 31, 2 ** 31 - 1)),
                min_size=1, max_size=4),
       st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=12, max_size=12))
def test_binary_ply_bad_indices_and_nan(faces, coords):
    """Binary PLY with random (out-of-range, negative) indices and NaN/inf coordinates."""
    vertices = [tuple(coords[i:i + 3]) for i in range(0, 12, 3)]
    _check(read_ply, _binary_ply(vertices, faces))


BAD_FILES = {
    "empty.obj": b"",
    "blank.ply": b"\n \n",
    "no-faces.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\n",
    "index-out-of-range.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",
    "negative-out-of-range.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n",
    "index-zero.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
    "nan.obj": b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "huge.obj": b"v 0 0 1e200\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "truncated.ply": GOOD_BINARY[:-5],
    "bad-index.ply": _binary_ply([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 7)]),
    "not-a-ply.ply": b"hello\n",
    "binary-garbage.obj": bytes(range(256)) * 4,
}
SAMPLED = {"empty.obj", "negative-out-of-range.obj", "truncated.ply", "huge.obj"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=() if n in SAMPLED else pytest.mark.slow)
                                  for n in sorted(BAD_FILES)])
def test_cli_render_of_a_bad_file(tmp_path, name):
    """`polyshade render BAD -o out.png`: exit 1, one line on stderr naming the file, no traceback,
    no output file, within 60 s."""
    bad = tmp_path / name
    bad.write_bytes(BAD_FILES[name])
    out = tmp_path / "out.png"
    run = subprocess.run([sys.executable, "-m", "polyshade", "render", str(bad), "-o", str(out)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 1, (run.returncode, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    assert name in lines[0]
    assert not out.exists()
    assert not list(tmp_path.glob(".polyshade-*")), "a temporary file was left behind"
