"""The thread comparison's second process: one-thread frames rendered at the same moment as the
main process's own, to measure what this machine gives two busy cores.

A two-thread frame gains at most what the machine gives two one-thread frames rendered at once,
each on its own core: where the machine slows each core down when both work (a shared physical
core, the host's other guests, memory), both slow down alike. So the thread comparison (scaling.py)
times, beside its one- and two-thread frames, rounds in which this process and the main one each
render the same one-thread frame, started on the same clock reading, sharing nothing but the
machine; two one-thread frames in that time are the machine's two-core speed-up.

    Partner(cfg_name, scene_index)    a child process with the thread comparison's scene
    partner.prepare(mode)             its first frame of a mode, untimed
    partner.frame_at_once(mode, own)  both render a frame starting at the same moment: (own, partner) seconds

The child (`python -m benchmarks.partner CFG INDEX`) reads one line a request: "MODE" renders a
first, untimed frame of the mode (buffers allocated, the mesh's shading prepared) and answers "ok";
"MODE START" (START a time.perf_counter() reading: CLOCK_MONOTONIC, the same clock in every process
here) waits until then, renders, and answers with the frame's seconds.
"""
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import common

# How far ahead the frames are started: longer than a blocked child takes to read its line (a
# blocked thread here ran again 0.15-0.45 ms after it was woken, 1.1 ms at the 90th percentile).
LEAD_SECONDS = 0.003


def _config(name):
    from . import run

    return {"full": run.FULL, "quick": run.QUICK}[name]


class Partner:
    """A child process rendering scaling.thread_scenes(cfg)[scene_index] on one thread on request."""

    def __init__(self, cfg_name, scene_index):
        # The child's stderr goes to a file: a pipe nobody reads could fill and stall it, and reading
        # a pipe of a child still running would wait for it to end.
        self._errors = tempfile.TemporaryFile(mode="w+")
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "benchmarks.partner", cfg_name, str(scene_index)],
            cwd=Path(__file__).resolve().parents[1], env=common.child_env(), stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=self._errors, text=True, bufsize=1)
        self._expect("ready")

    def prepare(self, mode):
        """Have the partner render its first frame of `mode`, untimed."""
        self._proc.stdin.write(f"{mode}\n")
        self._proc.stdin.flush()
        self._expect("ok")

    def _expect(self, word):
        answer = self._proc.stdout.readline()
        if answer.strip() != word:
            raise self._failure(answer)

    def _failure(self, answer):
        """The error for an unexpected answer, with the end of the child's stderr; the child is stopped."""
        self._proc.kill()
        self._proc.wait()
        self._errors.seek(0)
        return RuntimeError(f"the thread comparison's partner process failed: {answer!r} "
                            f"{self._errors.read()[-2000:]}")

    def frame_at_once(self, mode, own_frame):
        """Start own_frame() (a callable rendering one frame) and the partner's frame of `mode` on the
        same clock reading; (own seconds, partner seconds)."""
        start = time.perf_counter() + LEAD_SECONDS
        self._proc.stdin.write(f"{mode} {start!r}\n")
        self._proc.stdin.flush()
        while time.perf_counter() < start:
            pass
        own_frame()
        own = time.perf_counter() - start
        answer = self._proc.stdout.readline()
        try:
            return own, float(answer)
        except ValueError:
            raise self._failure(answer) from None

    def close(self):
        if self._proc.poll() is None:
            self._proc.stdin.close()
            try:
                self._proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        self._errors.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def main(argv):
    from . import scaling

    cfg_name, index = argv[0], int(argv[1])
    cfg = _config(cfg_name)
    _, factory, width, height = scaling.thread_scenes(cfg)[index]
    mesh = common.prepare_mesh(*factory())
    common.warm_up_kernels(1)
    timers = {}
    print("ready", flush=True)
    for line in sys.stdin:
        mode, *start = line.split()
        if not start:
            timers[mode] = common.render_timer(mesh, common.make_scene(mode, width, height), 1)
            timers[mode]()
            print("ok", flush=True)
            continue
        start = float(start[0])
        while time.perf_counter() < start:
            pass
        timers[mode]()
        print(repr(time.perf_counter() - start), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
