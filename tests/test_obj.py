"""polyshade.obj: generated OBJ texts in every form the reader accepts against the plain line-by-line
oracle (tests/meshfile_oracle.py), and the shortcuts of the vectorised reader against its general path.

The shared real meshes are compared with the oracle in test_mesh.py; malformed files in
test_mesh.py (messages) and test_stress_badfiles.py (never another exception).
"""

import re
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import meshfile_oracle as oracle
from polyshade import obj
from polyshade.mesh import Mesh, read_obj

SETTINGS = settings(max_examples=200, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

number = st.one_of(st.integers(-1000, 1000).map(str),
                   st.floats(-1e4, 1e4, allow_nan=False).map(repr),
                   st.sampled_from(["-0", "-0.0", "1e-3", "2.5E+2", ".5", "3.", "+1", "1e-310"]))
unit_colour = st.one_of(st.floats(0, 1).map(repr), st.sampled_from(["0", "1", "0.5"]))
byte_colour = st.integers(0, 255).map(str)
other_line = st.sampled_from([
    ["vt", "0.5", "1"], ["vt", "0", "0", "0"], ["o", "thing"], ["g", "a", "b"], ["s", "1"], ["s", "off"],
    ["usemtl", "red"], ["mtllib", "x.mtl"], ["l", "1", "2"], ["vp", "0.5"], ["#", "a", "comment"], []])


@st.composite
def obj_lines(draw):
    """The lines of a valid OBJ file as token lists: objects of v (optionally coloured, with w or
    alpha), vn, vt and f lines in any order, faces of 3-6 corners in the four corner forms, indices
    positive or relative, other keywords in between."""
    colours = draw(st.sampled_from([None, unit_colour, byte_colour]))
    corner_form = draw(st.sampled_from(["mixed", "v", "v/vt", "v//vn", "v/vt/vn"]))
    face_size = draw(st.sampled_from([None, 3, 4]))  # None: 3 to 6 corners, face by face
    lines, n_v, n_vn = [], 0, 0

    def index(count):
        i = draw(st.integers(1, count))
        return str(i) if draw(st.booleans()) else str(i - count - 1)  # relative: -1 is the last one

    def corner(form):
        if n_vn == 0:  # no normals yet to refer to
            form = "v/vt" if "vt" in form else "v"
        if form == "v":
            return index(n_v)
        if form == "v/vt":
            return f"{index(n_v)}/{draw(st.integers(1, 9))}"
        if form == "v//vn":
            return f"{index(n_v)}//{index(n_vn)}"
        return f"{index(n_v)}/{draw(st.integers(1, 9))}/{index(n_vn)}"

    for _ in range(draw(st.integers(1, 3))):  # objects, each using indices into what precedes it
        for _ in range(draw(st.integers(3, 6))):
            extra = [draw(colours) for _ in range(draw(st.sampled_from([3, 4])))] if colours is not None else \
                draw(st.sampled_from([[], [], ["1"]]))
            lines.append(["v"] + [draw(number) for _ in range(3)] + extra)
            n_v += 1
        for _ in range(draw(st.integers(0, 3))):
            lines.append(["vn"] + [draw(number) for _ in range(3)])
            n_vn += 1
        for _ in range(draw(st.integers(1, 5))):
            if draw(st.integers(0, 2)) == 0:
                lines.append(draw(other_line))
            size = face_size or draw(st.integers(3, 6))
            forms = [draw(st.sampled_from(["v", "v/vt", "v//vn", "v/vt/vn"])) if corner_form == "mixed"
                     else corner_form for _ in range(size)]
            lines.append(["f"] + [corner(form) for form in forms])
    return lines


@st.composite
def obj_texts(draw):
    """An OBJ text of obj_lines, one in four plainly written (single spaces, LF: the reader's fast
    paths), the others with varied blanks, comments, continuations and line ends."""
    lines = draw(obj_lines())
    if draw(st.integers(0, 3)) == 0:
        return "".join(" ".join(tokens) + "\n" for tokens in lines)
    blank = st.sampled_from([" "] * 6 + ["\t", "  ", " \t ", "\t\t"])
    ends = draw(st.sampled_from([["\n"], ["\r\n"], ["\r"], ["\n", "\r\n", "\r"]]))
    text = ""
    for tokens in lines:
        if draw(st.integers(0, 5)) == 0:
            text += draw(st.sampled_from([" ", "\t", "  "]))  # an indented line
        for i, token in enumerate(tokens):
            if i:
                # a backslash at the end of a line continues it on the next
                text += ("\\" + draw(st.sampled_from(ends))) if draw(st.integers(0, 12)) == 0 else ""
                text += draw(blank)
            text += token
        if draw(st.integers(0, 5)) == 0:
            text += draw(st.sampled_from([" ", "\t"]))
        if draw(st.integers(0, 5)) == 0:
            text += draw(st.sampled_from(["#", " # a comment", "\t#f 1 2 3", "# v 1 2 3"]))
        text += draw(st.sampled_from(ends))
        if draw(st.integers(0, 8)) == 0:
            text += draw(st.sampled_from(["\n", "# only a comment\n", "  \n"]))
    if draw(st.booleans()):
        text = text.rstrip("\r\n")  # no line end after the last line
    return text


def expected_from_oracle(path):
    """What read_obj must return for the file at path, from the oracle's polygons and the documented rules."""
    o = oracle.read_obj_polygons(path)
    polygons = o["polygons"]
    corners = [corner for polygon in polygons for corner in polygon]
    colours = o["colours"]
    if colours is not None and colours.max() > 1:
        colours = colours / 255.0  # written 0..255
    if all(vn < 0 for _, vn in corners):
        ids, vertices, normals = [v for v, _ in corners], o["positions"], None
    else:
        # one vertex per distinct (v, vn) pair, in order of first use; NaN normal where no vn
        pairs = list(dict.fromkeys(corners))
        number = {pair: i for i, pair in enumerate(pairs)}
        ids = [number[corner] for corner in corners]
        vertices = o["positions"][[v for v, _ in pairs]]
        normals = np.array([o["normals"][vn] if vn >= 0 else [np.nan] * 3 for _, vn in pairs]).reshape(-1, 3)
        colours = None if colours is None else colours[[v for v, _ in pairs]]
    triangles, start = [], 0
    for polygon in polygons:
        fan = ids[start:start + len(polygon)]
        triangles += [(fan[0], fan[j], fan[j + 1]) for j in range(1, len(fan) - 1)]
        start += len(polygon)
    return dict(vertices=vertices, triangles=np.array(triangles, dtype=np.int64).reshape(-1, 3),
                file_normals=normals, vertex_colors=colours,
                polygon_sizes=dict(Counter(len(polygon) for polygon in polygons)))


def assert_same_arrays(got, expected):
    assert set(got) == set(expected)
    for key, value in expected.items():
        if key == "polygon_sizes" or value is None:
            assert got[key] == value, key
            continue
        assert got[key].dtype == value.dtype and got[key].shape == value.shape, key
        np.testing.assert_array_equal(got[key], value, err_msg=key)  # NaN equal NaN, no tolerance


@SETTINGS
@given(text=obj_texts())
def test_generated_obj_as_the_oracle_reads_it(tmp_path, text):
    """Exactly the oracle's positions, normals and colours, corner by corner, split and numbered as
    documented (no tolerance: both parse with correct rounding)."""
    path = tmp_path / "generated.obj"
    path.write_bytes(text.encode())
    assert_same_arrays(read_obj(path.read_bytes(), str(path)), expected_from_oracle(path))
    Mesh.from_arrays(**read_obj(path.read_bytes(), str(path)))  # and it is a valid mesh


@pytest.mark.parametrize("text", [
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nv 0 0 1\nf -4 -3 -1\nv 1 1 1\nf 2 -1 3",  # kinds alternating
    "  v 0 0 0\n\tv\t1 0 0\n \t v 0 1 0 \n  f  1\t2 3  \nvn 0 0 1\n\t vn\t0 1 0\n f 1//1 2//-1 3//1\n",
    "v 0 0 0#\nv 1 0 0 #x\nv 0 1 0\\\r0 0 1\nf 1 2 3#f 1 2 3\rf 1 2 \\\n 3\r\n",
    "v 0 0 0 1 0 0\nv 1 0 0 0 255 0\nv 0 1 0 0 0 1 1\nf 1/1/1 2/2/1 3/3/1\nvn 0 0 1\nf 1/1/-1 2/2/-1 3/3/-1",
    "vt 0 0\nvn 1 0 0\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1/1 2/1 3/1 4/1\nf 1//1 3//1 4//1\nf 1 2 4\n",
    " " * 30 + "v" + " \t" * 9 + "0 0 0\nv 1 0 0\n\t\t\t\t\t\t\t\t\tv 0 1 0\nf" + " " * 12 + "1 2 3\n",
])
def test_obj_corner_cases_as_the_oracle_reads_them(tmp_path, text):
    """Files the generator makes rarely: every kind switching at each line, only indented lines,
    comments right after a number, a lone-CR continuation, mixed corner forms and polygon sizes,
    long runs of blanks before and after keywords."""
    path = tmp_path / "case.obj"
    path.write_bytes(text.encode())
    assert_same_arrays(read_obj(path.read_bytes(), str(path)), expected_from_oracle(path))


@SETTINGS
@given(lines=obj_lines())
def test_regular_faces_shortcut_gives_the_general_result(lines):
    """Faces all written one way ("1 2 3", "1//1 2//2 3//3", ...) skip the general corner
    bookkeeping and the filling of empty fields; the result must be the same."""
    data = "".join(" ".join(tokens) + "\n" for tokens in lines).encode()
    text = obj._normalize_blanks(obj._geometry_lines(obj._normalize_line_ends(data))[1][obj._F])
    n_faces = text.count(b"\n") + 1
    shortcut = obj._regular_faces(text, n_faces)
    if shortcut is None:
        return
    corner_v, corner_vn, counts = obj._any_faces(text, n_faces, "general.obj")
    np.testing.assert_array_equal(shortcut[0], corner_v)
    np.testing.assert_array_equal(shortcut[2], counts)
    if shortcut[1] is None:
        assert not corner_vn.any()
    else:
        np.testing.assert_array_equal(shortcut[1], corner_vn)


def test_regular_faces_shortcut_is_taken():
    for faces in (b"1 2 3\n3 2 1", b"1/1 2/2 3/3 4/4", b"1//1 2//2 3//3\n1//1 2//2 3//3", b"1/1/1 2/2/2 3/3/3"):
        assert obj._regular_faces(faces, faces.count(b"\n") + 1) is not None, faces
    # (a trailing '/', "1// 2// 3//", also takes the general path: rare, and there the last byte is a separator)
    for faces in (b"1 2 3\n1 2 3 4", b"1//1 2/2 3//3", b"1//1 2/1/1 3//1", b"1 2", b"1 0 2", b"1 2 3\n",
                  b"1 2 x", b"1/2/3/4 1/2/3/4 1/2/3/4", b"1// 2// 3//"):
        assert obj._regular_faces(faces, faces.count(b"\n") + 1) is None, faces


@pytest.mark.parametrize("text", [b"", b"a b", b"a  b", b" a b ", b"a \nb", b"a\n b", b"a \n b\n\nc",
                                  b"a\tb\x0bc\x0cd", b"\n", b"a\n", b"\na", b"  ", b"a \t \n \t b"])
def test_normalize_blanks_shortcut_gives_the_regular_expressions_result(text):
    expected = re.sub(rb" ?\n ?", b"\n", re.sub(rb"[ \t\f\v]+", b" ", text)).strip(b" ")
    assert obj._normalize_blanks(text) == expected


@pytest.mark.parametrize("text", [b"1//3", b"1/", b"1/2/", b"1///", b"1//", b"1/2 3//4\n5/ 6", b"1", b"", b"/",
                                  b"//", b"1/2/3", b"1//2//3", b"1/\n2//"])
def test_fill_empty_fields_as_the_regular_expression(text):
    assert obj._fill_empty_fields(text) == re.sub(rb"/(?=[/ \n]|\Z)", b"/0", text)


@SETTINGS
@given(st.integers(1, 6).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.tuples(st.integers(0, n - 1), st.integers(-1, 2)), min_size=1, max_size=40),
    st.booleans())))
def test_split_by_normal_numbers_pairs_by_first_use(case):
    """Both ways of splitting (without sorting when each position has one normal, by np.unique
    otherwise) number the distinct (v, vn) pairs in order of first use."""
    n_positions, pairs, one_normal_each = case
    if one_normal_each:
        pairs = [(v, v % 3 - 1) for v, _ in pairs]  # vn a function of v, -1 (none) included
    v_index, vn_index = (np.array(column, dtype=np.int64) for column in zip(*pairs))
    corner_vertex, first_corner = obj._split_by_normal(v_index, vn_index, n_positions, 3)
    numbered = {pair: i for i, pair in enumerate(dict.fromkeys(pairs))}
    np.testing.assert_array_equal(corner_vertex, [numbered[pair] for pair in pairs])
    np.testing.assert_array_equal(first_corner, [pairs.index(pair) for pair in numbered])


# ---- the plain-file pass (kernels/objtext.py)

# Numbers always on the kernel's exact path (at most 15 significant digits, a decimal exponent
# within +-22), and numbers that may leave it (repr's 17 digits, huge or tiny exponents).
short_number = st.one_of(
    st.integers(-10**9, 10**9).map(str),
    st.floats(-1e6, 1e6).map(lambda x: f"{x:.6f}"),
    st.floats(-1e12, 1e12).filter(lambda x: x == 0 or abs(x) >= 1e-10).map(lambda x: f"{x:.9g}"),
    st.floats(-1e12, 1e12).filter(lambda x: x == 0 or abs(x) >= 1e-10).map(lambda x: f"{x:.5E}"),
    st.sampled_from(["-0", "-0.0", "+1", ".5", "3.", "1e-3", "2.5E+2", "1e22", "-1e-22", "123456789012345",
                     "0.000000000000000000001", "000000000000000000001.5", "1e+0000000000000005"]))
any_number = st.one_of(short_number, st.floats(allow_nan=False, allow_infinity=False).map(repr),
                       st.sampled_from(["1e23", "1e-23", "1234567890123456", "1e-310", "5e-324",
                                        "1.7976931348623157e308"]))


@st.composite
def plain_obj_texts(draw, numbers):
    """A plain OBJ text (v and vn lines of three numbers, corners v, v/vt, v//vn or v/vt/vn of
    positive indices, in one form a file or mixed, other lines skipped) with varied blanks,
    comments and final line end."""
    blank = st.sampled_from([" "] * 5 + ["\t", "  ", " \t"])
    n_v = draw(st.integers(3, 10))
    n_vn = draw(st.sampled_from([0, 0, 1, 4]))
    lines = [["v"] + [draw(numbers) for _ in range(3)] for _ in range(n_v)]
    lines += [["vn"] + [draw(numbers) for _ in range(3)] for _ in range(n_vn)]
    forms = ["v", "v/vt"] + (["v//vn", "v/vt/vn"] if n_vn else [])
    file_form = draw(st.sampled_from(forms + ["mixed"]))

    def corner():
        form = draw(st.sampled_from(forms)) if file_form == "mixed" else file_form
        v, vt = draw(st.integers(1, n_v)), draw(st.integers(1, 99))
        vn = draw(st.integers(1, n_vn)) if n_vn else 0
        return {"v": f"{v}", "v/vt": f"{v}/{vt}", "v//vn": f"{v}//{vn}", "v/vt/vn": f"{v}/{vt}/{vn}"}[form]

    for _ in range(draw(st.integers(1, 6))):
        lines.insert(draw(st.integers(0, len(lines))), ["f"] + [corner() for _ in range(draw(st.integers(3, 6)))])
    for _ in range(draw(st.integers(0, 3))):
        lines.insert(draw(st.integers(0, len(lines))), draw(other_line))
    text = ""
    for tokens in lines:
        text += draw(st.sampled_from(["", "", " ", "\t"])) + draw(blank).join(tokens)
        text += draw(st.sampled_from(["", "", "", " ", "\t", " # a comment", "#v 1 2 3"])) + "\n"
    return text.rstrip("\n") if draw(st.booleans()) else text


def _general(data):
    """read_obj by its numpy code alone."""
    saved = obj._scan_plain
    obj._scan_plain = lambda data: None
    try:
        return obj.read_obj(data, "general.obj")
    finally:
        obj._scan_plain = saved


def _plain(data):
    """read_obj through the compiled pass, or None when the file is not plain."""
    return None if obj._scan_plain(data) is None else obj.read_obj(data, "plain.obj")


def assert_same_bits(plain, general):
    assert_same_arrays(plain, general)
    # -0.0 and 0.0 are equal numbers: the bits must match too
    for key in ("vertices", "file_normals"):
        if general[key] is not None:
            assert np.array_equal(plain[key].view(np.uint64), general[key].view(np.uint64)), key


@SETTINGS
@given(text=plain_obj_texts(short_number))
def test_plain_files_take_the_compiled_pass_and_read_as_the_general_code(text):
    data = text.encode()
    plain = _plain(data)
    assert plain is not None
    assert_same_bits(plain, _general(data))


@SETTINGS
@given(text=plain_obj_texts(any_number))
def test_numbers_off_the_exact_path_leave_the_file_to_the_general_code(text):
    data = text.encode()
    plain = _plain(data)
    if plain is not None:
        assert_same_bits(plain, _general(data))


@pytest.mark.parametrize("text", [
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1 1\nf 1 2 3\n",    # a normal of four numbers
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\n",      # a normal that is not there
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1/ 2/ 3/\n",  # empty fields
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1/1/1/1 2 3\n",  # four fields
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1/-1/1 2 3\n",  # a relative texture index
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n",           # relative indices
    "v 0 0 0 1\nv 1 0 0 1\nv 0 1 0 1\nf 1 2 3\n",        # w
    "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n",  # colours
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",              # an index past the vertices
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",              # index 0
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n",                # two corners
    "v 0 0 1.5.3\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",          # not a number
    "v 0 0 0.12345678901234567\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # 17 digits
    "v 0 0 1e30\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",           # an exponent beyond 22
    "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n",      # CR line ends
    "v 0 0 \\\n0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",          # a continuation
    "v 0 0 0\nv 1 0 0\nv 0 1 0\n",                       # no faces
    "v 0 0\fnan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",           # a form feed, nan
])
def test_what_is_not_plain_goes_to_the_general_code(text):
    assert _plain(text.encode()) is None


def test_the_bundled_meshes_are_plain(meshes_dir):
    for path in sorted(meshes_dir.glob("*.obj")):
        data = path.read_bytes()
        plain = _plain(data)
        assert plain is not None, path.name
        assert_same_bits(plain, _general(data))


def test_a_face_of_many_corners_gets_the_room_it_needs():
    # 100 vertices and one 100-gon: more corners than three a line, the first room the pass makes.
    angles = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    data = ("".join(f"v {np.cos(a):.6f} {np.sin(a):.6f} 0\n" for a in angles)
            + "f " + " ".join(str(i) for i in range(1, 101)) + "\n").encode()
    plain = _plain(data)
    assert plain is not None and plain["polygon_sizes"] == {100: 1} and len(plain["triangles"]) == 98
    assert_same_bits(plain, _general(data))


def test_indices_with_leading_zeros_read_as_the_general_code():
    data = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 0001 02/0005 000003//00000000001\n"
    plain = _plain(data)
    assert plain is not None
    assert_same_bits(plain, _general(data))


@pytest.mark.parametrize("text", [b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # the compiled pass
                                  b"v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n"])  # the numpy code
def test_a_byte_order_mark_does_not_hide_the_first_line(text):
    # Windows editors may start a UTF-8 file with EF BB BF; the first line is still a vertex.
    with_mark = read_obj(b"\xef\xbb\xbf" + text, "bom.obj")
    assert_same_arrays(with_mark, read_obj(text, "plain.obj"))
    assert len(with_mark["vertices"]) == 3
