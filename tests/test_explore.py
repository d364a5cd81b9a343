"""`polyshade explore`: the HTTP interface (every parameter, bad values, oversized images, path
traversal, other methods, concurrent and coalesced requests), the engine (its cached sphere reference
is raycast_sphere's image, meshes are prepared once) and the command (address on stdout, warning off
loopback, clean stop on Ctrl-C, one-line errors). The page in a browser: test_explore_browser.py.
"""
import base64
import http.client
import io
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from urllib.parse import quote

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

from polyshade.cli import main
from polyshade.explore import PARAMS, Explorer, make_server, parse_query
from polyshade.explore.engine import SPHERE_CAMERA, light_direction
from polyshade.explore.params import MAX_SIDE, defaults
from polyshade.kernels.lighting import pack_lighting
from polyshade.mesh import load_mesh
from polyshade.reference import raycast_sphere
from polyshade.scene import Camera, resolve_camera

SMALL = "width=96&height=96"


def _serve(explorer):
    server = make_server(explorer, "127.0.0.1", 0, warm=False)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    return server, thread


@pytest.fixture(scope="module")
def server():
    srv, thread = _serve(Explorer())
    yield srv
    srv.shutdown()
    srv.server_close()
    thread.join(5)


@pytest.fixture(scope="module")
def cube_server(meshes_dir):
    srv, thread = _serve(Explorer(load_mesh(meshes_dir / "cube.obj")))
    yield srv
    srv.shutdown()
    srv.server_close()
    thread.join(5)


def request(srv, path, method="GET"):
    """(status, headers, body) of a raw request: the path is sent exactly as given."""
    host, port = srv.server_address[:2]
    connection = http.client.HTTPConnection(host, port, timeout=60)
    try:
        connection.putrequest(method, path, skip_accept_encoding=True)
        connection.endheaders()
        response = connection.getresponse()
        return response.status, dict(response.getheaders()), response.read()
    finally:
        connection.close()


def get_json(srv, path):
    status, headers, body = request(srv, path)
    assert headers["Content-Type"].startswith("application/json")
    return status, json.loads(body)


def frame(srv, query=""):
    status, data = get_json(srv, "/api/frame?" + query)
    assert status == 200, data
    return data


def decode(data_url):
    assert data_url.startswith("data:image/png;base64,")
    return iio.imread(io.BytesIO(base64.b64decode(data_url.split(",", 1)[1])), extension=".png")


# ---------------------------------------------------------------------------------------------
# The page and its assets.

def test_page_and_assets_are_served_with_a_strict_policy(server):
    for path, kind in (("/", "text/html"), ("/index.html", "text/html"), ("/static/app.js", "text/javascript"),
                       ("/static/style.css", "text/css")):
        status, headers, body = request(server, path)
        assert status == 200 and headers["Content-Type"].startswith(kind), path
        assert "default-src 'none'" in headers["Content-Security-Policy"]
        assert headers["X-Content-Type-Options"] == "nosniff"
        # Nothing from outside the machine: no absolute URL anywhere in the page's files.
        assert not re.search(rb"(https?:)?//[a-z0-9]", body, re.I), path
    status, headers, body = request(server, "/", "HEAD")
    assert status == 200 and body == b"" and int(headers["Content-Length"]) > 1000


def test_params_lists_every_parameter_with_its_default(server):
    status, data = get_json(server, "/api/params")
    assert status == 200
    assert [p["name"] for p in data["params"]] == [p.name for p in PARAMS]
    by_name = {p["name"]: p for p in data["params"]}
    assert by_name["left"]["default"] == "gouraud" and by_name["right"]["default"] == "phong"
    assert by_name["width"]["high"] == MAX_SIDE and by_name["level"]["high"] == 6
    assert data["mesh"] == {"builtin": True, "name": "built-in icosphere", "reference": "exact ray-cast sphere"}


def test_defaults_are_specs_scene():
    """An empty query is SPEC's default scene (material, light [-1, 1, 1], reflection, normals)."""
    explorer = Explorer()
    query = parse_query("")
    scene = explorer.scene_for(query, explorer.mesh_for(query), "phong")
    assert scene.material.color == (0.9, 0.5, 0.2)
    assert (scene.material.ka, scene.material.kd, scene.material.ks, scene.material.shininess) == (0.2, 0.7, 0.5, 32)
    assert np.allclose(scene.lights[0].direction, np.array([-1, 1, 1]) / np.sqrt(3), atol=1e-15)
    assert scene.lights[0].color == (1, 1, 1) and scene.reflection == "phong" and scene.normals == "mean"
    assert scene.crease_angle is None and scene.perspective_correct and (scene.width, scene.height) == (512, 512)


# ---------------------------------------------------------------------------------------------
# Frames.

def test_default_frame(server):
    data = frame(server)
    left, right = data["panes"]
    assert (left["side"], left["mode"], right["side"], right["mode"]) == ("left", "gouraud", "right", "phong")
    for pane in (left, right):
        image = decode(pane["image"])
        assert image.shape == (512, 512, 3) and image.dtype == np.uint8
        assert pane["ms"] > 0 and pane["triangles_drawn"] > 0
        error = pane["error"]
        assert error["covered_both"] > 100_000 and 0 < error["mae"] < 5 and error["psnr"] > 25
    # Phong is closer to the exact sphere than Gouraud (the lecture's point).
    assert right["error"]["mae"] < left["error"]["mae"] and right["error"]["max_abs"] < left["error"]["max_abs"]
    assert data["error"]["reference"] == "exact ray-cast sphere" and data["error"]["of"] == "left"
    assert decode(data["error"]["image"]).shape == (512, 512, 3)
    profile = data["profile"]
    assert profile["row"] == 256 and profile["source"] == "left" and profile["width"] == 512
    for key in ("gouraud", "reference_values"):
        assert all(len(profile[key][c]) == 512 for c in "rgb")
    assert all(len(profile["gouraud_derivative"][c]) == 511 for c in "rgb")
    assert profile["gouraud"]["r"][0] is None and profile["gouraud"]["r"][256] > 0  # background, sphere
    assert set(data["timing_ms"]) >= {"total", "reference", "encode"}


# One non-default value per parameter; True: the left pane's image must change with it.
VALUES = [
    ("left", "flat", True), ("left", "none", True), ("left", "phong", True), ("right", "gouraud", False),
    ("reflection", "blinn", True), ("ka", "0.5", True), ("kd", "0.3", True), ("ks", "0", True),
    ("shininess", "5", True), ("color", "#3366cc", True), ("color", "0.1,0.8,0.3", True),
    ("light_type", "point", True), ("azimuth", "60", True), ("elevation", "-20", True),
    ("light_color", "1,0.5,0.5", True), ("level", "1", True), ("level", "0", True), ("normals", "area", False),
    ("normals", "angle", False), ("crease", "5", True), ("crease", "off", False), ("interpolation", "screen", False),
    ("width", "64", True), ("height", "80", True), ("error_of", "right", False), ("error_scale", "64", False),
    ("row", "10", False), ("row", "middle", False), ("session", "abc-DEF_1", False),
]


@pytest.mark.parametrize("name,value,changes", VALUES, ids=[f"{n}={v}" for n, v, _ in VALUES])
def test_every_parameter(server, name, value, changes):
    base = frame(server, SMALL)
    query = f"{SMALL}&{name}={quote(value)}" if name not in ("width", "height") else \
        SMALL.replace(f"{name}=96", f"{name}={value}")
    data = frame(server, query)
    if changes:
        assert data["panes"][0]["image"] != base["panes"][0]["image"], f"{name}={value} changed nothing"
    if name in ("left", "right"):
        assert {p["side"]: p["mode"] for p in data["panes"]}[name] == value
    if name == "error_of":
        assert data["error"]["of"] == "right" and data["error"]["image"] != base["error"]["image"]
    if name == "error_scale":
        assert data["error"]["scale"] == 64 and data["error"]["image"] != base["error"]["image"]
    if name == "row":
        assert data["profile"]["row"] == (48 if value == "middle" else 10)
    if name == "width":
        assert decode(data["panes"][0]["image"]).shape == (96, 64, 3)
    if name == "level":
        assert data["mesh"]["triangles"] == 20 * 4 ** int(value)


def test_point_light_distance(server):
    near = frame(server, f"{SMALL}&light_type=point&distance=1.5")
    far = frame(server, f"{SMALL}&light_type=point&distance=20")
    assert near["panes"][0]["image"] != far["panes"][0]["image"]


def test_image_endpoint(server):
    data = frame(server, SMALL)
    for pane in ("left", "right", "error"):
        status, headers, body = request(server, f"/api/image.png?{SMALL}&pane={pane}")
        assert status == 200 and headers["Content-Type"] == "image/png"
        expected = data["error"]["image"] if pane == "error" else data["panes"][pane == "right"]["image"]
        assert np.array_equal(iio.imread(body, extension=".png"), decode(expected))


def test_normals_and_crease_change_the_cube(cube_server):
    """With a MODEL: no tessellation, Phong is the reference, the crease angle keeps the cube's edges."""
    status, data = get_json(cube_server, "/api/params")
    assert data["mesh"]["builtin"] is False and data["mesh"]["reference"] == "Phong render"
    smooth = frame(cube_server, SMALL)
    creased = frame(cube_server, SMALL + "&crease=30")
    assert smooth["error"]["reference"] == "Phong render"
    assert smooth["panes"][1]["error"]["mae"] == 0 and smooth["panes"][1]["error"]["psnr"] == "inf"
    assert creased["panes"][0]["image"] != smooth["panes"][0]["image"]
    assert frame(cube_server, SMALL + "&level=5")["mesh"]["triangles"] == smooth["mesh"]["triangles"]
    # The Gouraud scanline comes from a render of its own when no pane shows Gouraud.
    assert frame(cube_server, SMALL + "&left=flat&right=none")["profile"]["source"] == "separate render"


# ---------------------------------------------------------------------------------------------
# Bad input: HTTP 400 and one clear line.

BAD = [
    ("nonsense=1", "unknown parameter 'nonsense'"),
    ("ka=0.1&ka=0.2", "given more than once"),
    ("ka=abc", "ka must be a number between 0 and 1"),
    ("ka=", "ka must be a number"),
    ("ka=-0.1", "ka must be between 0 and 1, got -0.1"),
    ("ks=1.5", "ks must be between 0 and 1"),
    ("kd=nan", "kd must be a finite number"),
    ("shininess=inf", "shininess must be a finite number"),
    ("shininess=1e999", "shininess must be a finite number"),
    ("shininess=600", "shininess must be between 0 and 512"),
    ("left=wireframe", "left must be one of none, flat, gouraud, phong"),
    ("right=PHONG", "right must be one of"),
    ("reflection=cook", "reflection must be one of phong, blinn"),
    ("light_type=spot", "light_type must be one of directional, point"),
    ("normals=file", "has no vertex normals"),
    ("normals=weighted", "normals must be one of mean, area, angle, file"),
    ("interpolation=linear", "interpolation must be one of perspective, screen"),
    ("color=%2312345", "color must look like R,G,B or #rrggbb"),
    ("color=2,0,0", "color must be 3 numbers in [0, 1]"),
    ("color=red", "color must look like R,G,B"),
    ("light_color=0.5,0.5", "light_color must look like R,G,B"),
    ("azimuth=181", "azimuth must be between -180 and 180"),
    ("elevation=-91", "elevation must be between -90 and 90"),
    ("distance=0", "distance must be between 0.1 and 50"),
    ("level=7", "level must be an integer between 0 and 6, got 7"),
    ("level=1.5", "level must be an integer"),
    ("level=-1", "level must be an integer between 0 and 6"),
    ("crease=200", "crease must be between 0 and 180"),
    ("crease=sharp", "crease must be a number between 0 and 180 or off"),
    ("width=0", "width must be an integer between 16 and 2048, got 0"),
    ("width=4096", "width must be an integer between 16 and 2048, got 4096"),
    ("height=2049", "height must be an integer between 16 and 2048"),
    ("width=99999999999999999999", "width must be an integer"),
    ("height=1e3", "height must be an integer"),
    ("width=2048&height=100000", "height must be an integer between 16 and 2048"),
    ("row=512", "row must be below the image height 512, got 512"),
    ("height=64&row=64", "row must be below the image height 64"),
    ("row=-1", "row must be an integer"),
    ("error_of=error", "error_of must be one of left, right"),
    ("error_scale=0", "error_scale must be between 1 and 255"),
    ("session=" + quote("a b/../c"), "session must be up to 64 letters"),
    ("session=" + "x" * 65, "session must be up to 64 letters"),
    ("&".join(f"p{i}=1" for i in range(70)), "bad query string"),
]


@pytest.mark.parametrize("query,message", BAD, ids=[q[:40] for q, _ in BAD])
def test_bad_values_are_400_with_a_clear_message(server, query, message):
    status, data = get_json(server, "/api/frame?" + query)
    assert status == 400, data
    assert message in data["error"], data["error"]
    assert "\n" not in data["error"] and len(data["error"]) < 300 and "Traceback" not in data["error"]


def test_bad_pane_of_the_image_endpoint(server):
    status, data = get_json(server, "/api/image.png?pane=middle")
    assert status == 400 and "pane must be one of left, right, error" in data["error"]
    status, data = get_json(server, "/api/frame?pane=left")  # pane belongs to image.png only
    assert status == 400 and "unknown parameter 'pane'" in data["error"]


def test_oversized_images_are_refused_before_rendering(server):
    before = server.explorer.frames_rendered
    for query in ("width=2049&height=2049", "width=100000&height=100000", "width=2048&height=4096"):
        status, data = get_json(server, "/api/frame?" + query)
        assert status == 400
    assert server.explorer.frames_rendered == before


# ---------------------------------------------------------------------------------------------
# Only the page, its assets and renders: no file from disk, whatever the path says.

TRAVERSALS = [
    "/../../etc/passwd", "/../../../../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd",
    "/static/../../../etc/passwd", "/static/%2e%2e/%2e%2e/%2e%2e/etc/passwd", "/static/..%2f..%2f..%2fetc%2fpasswd",
    "/static/..%5c..%5c..%5cetc%5cpasswd", "/static/app.js/../../../../etc/passwd", "//etc/passwd", "/etc/passwd",
    "/static/", "/static", "/static/app.js%00.png", "/static/%61pp.js/..", "/api/../../etc/passwd",
    "/api/frame/../../../etc/passwd", "/polyshade/explore/server.py", "/static/../server.py", "/static/../params.py",
    "/static/index.html/..", "/..%252f..%252fetc%252fpasswd", "/api/image.png/../../../../etc/passwd",
    "/%c0%ae%c0%ae/%c0%ae%c0%ae/etc/passwd", "/file:///etc/passwd", "/static/./app.js/../../../../etc/hostname",
]


@pytest.mark.parametrize("path", TRAVERSALS)
def test_path_traversal_is_404(server, path):
    status, headers, body = request(server, path)
    assert status == 404, path
    assert json.loads(body)["error"].startswith("not found")
    assert b"root:" not in body and b"import" not in body


def test_absolute_url_and_mesh_path_are_not_served(cube_server, meshes_dir):
    for path in ("http://127.0.0.1/etc/passwd", str(meshes_dir / "cube.obj"), "/" + quote(str(meshes_dir / "cube.obj"))):
        status, _, body = request(cube_server, path)
        assert status == 404 and b"v " not in body


@pytest.mark.parametrize("method", ["POST", "PUT", "DELETE", "PATCH", "OPTIONS"])
def test_other_methods_are_405(server, method):
    status, headers, body = request(server, "/api/frame", method)
    assert status == 405 and headers["Allow"] == "GET, HEAD"


def test_favicon_is_empty(server):
    assert request(server, "/favicon.ico")[0] == 204


# ---------------------------------------------------------------------------------------------
# Concurrency and coalescing.

def test_concurrent_requests_each_get_their_own_frame(server):
    queries = [f"{SMALL}&ks={ks:.2f}&left={mode}" for ks in (0.1, 0.4, 0.7, 1.0) for mode in ("flat", "gouraud")]
    with ThreadPoolExecutor(len(queries)) as pool:
        results = list(pool.map(lambda q: frame(server, q), queries))
    for query, data in zip(queries, results):
        again = frame(server, query)  # alone: the same images and figures, so no mix-up
        assert [(p["image"], p["error"]) for p in data["panes"]] == [(p["image"], p["error"]) for p in again["panes"]]
        assert data["error"]["image"] == again["error"]["image"] and data["profile"] == again["profile"]
    assert len({r["panes"][0]["image"] for r in results}) == len(queries)


def test_requests_of_one_session_are_coalesced_to_the_latest(server):
    explorer = server.explorer
    n = 6
    with explorer.render_lock:  # a render in progress: requests queue up behind it
        issued = explorer.coalescer.issued
        pool = ThreadPoolExecutor(n)
        futures = []
        for i in range(n):
            futures.append(pool.submit(get_json, server, f"/api/frame?{SMALL}&session=drag&ks=0.{i + 1}1"))
            deadline = time.monotonic() + 10
            while explorer.coalescer.issued < issued + i + 1:  # keep the arrival order known
                assert time.monotonic() < deadline
                time.sleep(0.005)
        rendered_before = explorer.frames_rendered
    statuses = [f.result()[0] for f in futures]
    pool.shutdown()
    assert statuses == [409] * (n - 1) + [200]
    assert "superseded" in futures[0].result()[1]["error"]
    assert futures[-1].result()[1]["panes"][0]["side"] == "left"
    assert explorer.frames_rendered - rendered_before == 2  # one frame: its two panes, nothing stale


def test_other_sessions_are_not_coalesced(server):
    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(lambda i: get_json(server, f"/api/frame?{SMALL}&session=s{i}&kd=0.{i}5"), range(4)))
    assert [status for status, _ in results] == [200] * 4


# ---------------------------------------------------------------------------------------------
# The engine.

@pytest.mark.parametrize("query", ["", "light_type=point&distance=2&reflection=blinn&shininess=0",
                                   "azimuth=150&elevation=-30&width=200&height=120&ks=1&light_color=%23ff8040"])
def test_cached_sphere_reference_is_raycast_sphere(query):
    explorer = Explorer()
    q = parse_query(query)
    scene = explorer.scene_for(q, explorer.mesh_for(q), "phong")
    camera = resolve_camera(scene.camera, (-1, -1, -1), (1, 1, 1))
    intensity, coverage = explorer.sphere_reference(scene, camera)
    material, lights = pack_lighting(scene, np.asarray(camera.eye, dtype=np.float64))
    expected, expected_coverage = raycast_sphere((0, 0, 0), 1.0, camera, scene.width, scene.height, material, lights)
    assert np.array_equal(coverage, expected_coverage)
    assert np.allclose(intensity, expected, rtol=0, atol=1e-12)


def test_sphere_camera_frames_the_unit_sphere():
    camera = Camera(**SPHERE_CAMERA)
    assert camera.eye[2] == pytest.approx(1 / np.sin(np.radians(22.5)) * 1.1)
    assert np.allclose(light_direction(-45, defaults()["elevation"]), np.array([-1, 1, 1]) / np.sqrt(3))


def test_meshes_are_prepared_once_per_level_normals_crease():
    explorer = Explorer()
    a = explorer.mesh_for(parse_query("level=2"))
    assert explorer.mesh_for(parse_query("level=2&ks=0.9&width=64")) is a
    assert explorer.mesh_for(parse_query("level=2&crease=20")) is not a
    assert explorer.mesh_for(parse_query("level=2&normals=area")) is not a
    assert len(a._shading_cache) == 1  # its ShadingMesh, built once


def test_frames_follow_a_slider_in_time():
    """512x512 default frames after warm-up. The budget here is loose (a shared CI machine);
    the numbers measured on an idle machine are in the README."""
    explorer = Explorer()
    explorer.frame(parse_query("ks=0.05"))
    pane_ms, total_ms = [], []
    for i in range(5):
        data = explorer.frame(parse_query(f"ks=0.{i + 1}"))
        pane_ms += [p["ms"] for p in data["panes"]]
        total_ms.append(data["timing_ms"]["total"])
    print(f"512x512 pane render ms: {sorted(pane_ms)}; whole frame ms: {sorted(total_ms)}")
    assert sorted(pane_ms)[len(pane_ms) // 2] < 500 and sorted(total_ms)[2] < 2000


# ---------------------------------------------------------------------------------------------
# The command.

def _start(*args):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    process = subprocess.Popen([sys.executable, "-m", "polyshade", "explore", *args], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env)
    url = process.stdout.readline().strip()
    if not url:
        process.wait(timeout=15)
        pytest.fail(f"polyshade explore exited {process.returncode} before serving: {process.stderr.read()}")
    port = int(url.rsplit(":", 1)[1].strip("/"))
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    connection.request("GET", "/api/frame?width=32&height=32")  # it serves: the signal comes after that
    assert connection.getresponse().status == 200
    connection.close()
    return process, url


def test_command_prints_its_address_and_stops_cleanly_on_ctrl_c():
    process, url = _start("--port", "0")
    try:
        match = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/", url)
        assert match, url
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=15) == 0
        stderr = process.stderr.read()
        assert "serving the built-in icosphere" in stderr and "stopped" in stderr and "Traceback" not in stderr
    finally:
        process.kill() if process.poll() is None else None
    with pytest.raises(OSError):  # the port is released
        socket.create_connection(("127.0.0.1", int(match[1])), timeout=2).close()


def test_command_warns_off_loopback_and_stops_on_sigterm(meshes_dir):
    process, url = _start(str(meshes_dir / "cube.obj"), "--host", "0.0.0.0")
    try:
        assert url.startswith("http://0.0.0.0:")
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=15) == 0
        stderr = process.stderr.read()
        assert "warning: listening on 0.0.0.0, not a loopback address" in stderr
        assert "cube.obj" in stderr
    finally:
        process.kill() if process.poll() is None else None


def test_command_errors_are_one_line(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["explore", str(tmp_path / "missing.obj")])
    assert result.exit_code == 1 and result.output.count("\n") == 1 and "no such file" in result.output
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        result = runner.invoke(main, ["explore", "--port", str(port)])
    assert result.exit_code == 1 and "cannot listen on 127.0.0.1:%d" % port in result.output
    result = runner.invoke(main, ["explore", "--port", "70000"])
    assert result.exit_code == 2
    assert "explore" in runner.invoke(main, ["--help"]).output


def test_a_client_that_resets_the_connection_leaves_no_traceback(server, capfd):
    """A browser (or the test above) that closes a kept-alive connection with a reset while the
    server waits for its next request is not an error: no traceback on stderr (it made the Ctrl-C
    test above fail when it happened just before the signal)."""
    import struct

    host, port = server.server_address[:2]
    client = socket.create_connection((host, port), timeout=30)
    client.sendall(b"GET /api/params HTTP/1.1\r\nHost: x\r\n\r\n")
    assert client.recv(12).startswith(b"HTTP/1.")
    client.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))   # close = RST
    client.close()
    time.sleep(0.5)   # the handler's thread reads the reset
    err = capfd.readouterr().err
    assert "Traceback" not in err and "ConnectionResetError" not in err, err
