"""polyshade.precompile: PLAN is what renders compile, and a cold cache is compiled in two processes."""
import json
import os
import subprocess
import sys
import textwrap

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba.core import types

import polyshade
from polyshade import precompile

# The folder holding the polyshade package under test, first on the subprocesses' path.
PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(polyshade.__file__)))

# The frames PLAN covers: every mode, a mesh made in memory and one read from a file, the default
# camera (nothing clipped), a frame large enough for Phong's bands to be binned, one on two threads.
RENDER_EVERY_MODE = textwrap.dedent('''
    import polyshade
    from polyshade.mesh import Mesh
    from polyshade.pipeline import render_frame
    from polyshade.primitives import icosphere
    from polyshade.scene import load_scene
    meshes = [Mesh.from_arrays(*icosphere(3)), polyshade.load_mesh(MESH_FILE)]
    for mesh in meshes:
        for mode in ("none", "flat", "gouraud", "phong"):
            for output in ("float", "uint8"):
                render_frame(mesh, load_scene({"mode": mode, "width": 256, "height": 256}), output=output)
    # Large enough to be split between two threads, whose pool polls with its own kernel.
    render_frame(meshes[0], load_scene({"width": 1024, "height": 768, "camera": {"eye": [0, 0, 3]}}), threads=2)
''')


def _python(code, tmp_path, **env):
    environment = dict(os.environ, PYTHONPATH=PACKAGE_ROOT, **env)
    done = subprocess.run([sys.executable, "-c", code], env=environment, capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_signature_strings_name_numba_types():
    assert precompile.argument_types("i64 f64[2]ro u8[3] bool i32[1]") == (
        types.int64, types.Array(types.float64, 2, "C", readonly=True), types.Array(types.uint8, 3, "C"),
        types.boolean, types.Array(types.int32, 1, "C"))
    for _, signature, _ in precompile.PLAN:
        assert precompile.signature_text(precompile.argument_types(signature)) == signature
    with pytest.raises(ValueError):
        precompile.signature_text((types.Array(types.float64, 2, "A"),))


def test_plan_names_each_kernel_once_with_its_arguments():
    names = [name for name, _, _ in precompile.PLAN]
    assert len(set(names)) == len(names)
    for name, signature, seconds in precompile.PLAN:
        function = precompile.kernel(name).py_func
        assert function.__code__.co_argcount == len(precompile.argument_types(signature)), name
        assert seconds > 0
    assert set(precompile.COMPILE_WITH.values()) <= set(names) and set(precompile.COMPILE_WITH) <= set(names)


def test_plan_is_exactly_what_renders_of_every_mode_compile(tmp_path, meshes_dir):
    # In a fresh process with the precompile step switched off, so that every signature a kernel
    # holds afterwards is one a render asked for. A kernel whose arguments changed fails here, with
    # the string PLAN should hold.
    code = textwrap.dedent('''
        import json
        import polyshade.precompile as precompile
        precompile._done = True
    ''') + RENDER_EVERY_MODE.replace("MESH_FILE", repr(str(meshes_dir / "torus.obj"))) + textwrap.dedent('''
        print(json.dumps({name: [precompile.signature_text(s) for s in precompile.kernel(name).signatures]
                          for name, _, _ in precompile.PLAN}))
    ''')
    compiled = _python(code, tmp_path)
    for name, signature, _ in precompile.PLAN:
        assert compiled[name] == [signature], f"PLAN's {name} should read {compiled[name]}"


def test_a_cold_cache_is_compiled_in_two_processes_and_renders_then_compile_nothing(tmp_path, meshes_dir):
    code = textwrap.dedent('''
        import json, os
        import polyshade.precompile as precompile
        from numba.core import event
        assert sorted(precompile.missing_kernels()) == sorted(name for name, _, _ in precompile.PLAN)
        split = precompile.compile_kernels(precompile.missing_kernels(), jobs=2)
        indexes = {name: os.path.exists(precompile._cache_index(precompile.kernel(name)))
                   for name, _, _ in precompile.PLAN}
        compiled = []
        class Listener(event.Listener):
            def on_start(self, e):
                compiled.append(e.data["dispatcher"].py_func.__name__)
            def on_end(self, e):
                pass
        event.register("numba:compile", Listener())
        precompile._done = True
    ''') + RENDER_EVERY_MODE.replace("MESH_FILE", repr(str(meshes_dir / "cube.obj"))) + textwrap.dedent('''
        plan_functions = {name.split(".")[1] for name, _, _ in precompile.PLAN}
        print(json.dumps({"split": split, "indexes": indexes, "missing_after": precompile.missing_kernels(),
                          "compiled_by_renders": [f for f in compiled if f in plan_functions]}))
    ''')
    result = _python(code, tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    split = result["split"]
    assert split["child_ok"] and split["child"] and split["here"]
    assert sorted(split["here"] + split["child"]) == sorted(name for name, _, _ in precompile.PLAN)
    assert all(result["indexes"].values()), result["indexes"]      # the child's kernels are in the cache
    assert result["missing_after"] == []
    assert result["compiled_by_renders"] == []                       # ... and the renders loaded them


def test_a_child_that_fails_leaves_its_kernels_to_their_first_use(tmp_path):
    code = textwrap.dedent('''
        import json, subprocess, sys
        import polyshade.precompile as precompile
        precompile._start_child = lambda names: subprocess.Popen([sys.executable, "-c", "raise SystemExit(3)"],
                                                                 stderr=subprocess.PIPE)
        names = ["normals.face_normals", "normals.signed_volume_sum"]  # one each way
        split = precompile.compile_kernels(names, jobs=2)
        print(json.dumps({"split": split, "missing": precompile.missing_kernels()}))
    ''')
    result = _python(code, tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    split = result["split"]
    assert not split["child_ok"] and len(split["child"]) == 1 and len(split["here"]) == 1
    assert split["child"][0] in result["missing"] and split["here"][0] not in result["missing"]


def test_without_jit_nothing_is_compiled_or_started(tmp_path):
    code = textwrap.dedent('''
        import json
        import polyshade.precompile as precompile
        def no_child(names):
            raise AssertionError("started a child")
        precompile._start_child = no_child
        precompile.ensure_compiled(jobs=2)
        print(json.dumps(precompile.missing_kernels()))
    ''')
    assert _python(code, tmp_path, NUMBA_DISABLE_JIT="1") == []


def test_ensure_compiled_runs_once_a_process(monkeypatch):
    calls = []
    monkeypatch.setattr(precompile, "_done", False)
    monkeypatch.setattr(precompile, "missing_kernels", lambda: ["normals.normalize_rows"])
    monkeypatch.setattr(precompile, "compile_kernels", lambda names, jobs: calls.append((names, jobs)))
    precompile.ensure_compiled(jobs=1)
    precompile.ensure_compiled(jobs=1)
    assert calls == [(["normals.normalize_rows"], 1)]


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from([f"k{i}" for i in range(12)]), st.floats(0.05, 5.0), min_size=1),
       st.floats(0.0, 1.0), st.booleans())
def test_the_split_places_every_kernel_once_and_evenly(weights, head_start, with_partner):
    names = sorted(weights)
    with_ = {names[-1]: names[0]} if with_partner and len(names) > 1 else {}
    here, child = precompile.split_by_weight(names, weights, with_, head_start)
    assert sorted(here + child) == names
    for name, partner in with_.items():
        assert (name in here) == (partner in here)
    # Greedy heaviest-first: the two loads differ by at most the heaviest unit.
    unit_weights = [weights[n] + sum(weights[m] for m, p in with_.items() if p == n) for n in names if n not in with_]
    load_here = sum(weights[n] for n in here)
    load_child = head_start + sum(weights[n] for n in child)
    assert abs(load_here - load_child) <= max(max(unit_weights), head_start) + 1e-9


@pytest.mark.parametrize("setting, cores, jobs", [("", 2, 2), ("", 8, 2), ("", 1, 1), ("1", 2, 1), ("2", 1, 2),
                                                  ("3", 2, 2), ("many", 1, 1)])
def test_the_default_job_count(monkeypatch, setting, cores, jobs):
    monkeypatch.setenv("POLYSHADE_COMPILE_JOBS", setting)
    monkeypatch.setattr(precompile, "_usable_cores", lambda: cores)
    assert precompile.default_jobs() == jobs


def test_a_child_that_hangs_is_stopped(monkeypatch):
    monkeypatch.setattr(precompile, "CHILD_TIMEOUT_S", 0.5)
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"], stderr=subprocess.PIPE)
    assert precompile._wait(child) is False
    assert child.poll() is not None


def test_a_frozen_app_starts_no_child(monkeypatch):
    monkeypatch.setattr(sys, "frozen", True, raising=False)
    assert precompile._start_child(["normals.face_normals"]) is None


def test_a_failing_head_start_does_not_fail_the_render(monkeypatch):
    def broken(names, jobs):
        raise RuntimeError("no compiler today")

    monkeypatch.setattr(precompile, "_done", False)
    monkeypatch.setattr(precompile, "missing_kernels", lambda: ["normals.normalize_rows"])
    monkeypatch.setattr(precompile, "compile_kernels", broken)
    precompile.ensure_compiled(jobs=2)
    assert precompile._done


def test_the_module_fills_an_empty_cache(tmp_path):
    environment = dict(os.environ, PYTHONPATH=PACKAGE_ROOT, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    done = subprocess.run([sys.executable, "-m", "polyshade.precompile"], env=environment, capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    check = "import json, polyshade.precompile as p; print(json.dumps(p.missing_kernels()))"
    assert _python(check, tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "cache")) == []
