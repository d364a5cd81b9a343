"""Run the stress suite and write docs/stress.md from what it measured.

    python tests/stress_report.py            # the full set (passes --runslow to pytest)
    python tests/stress_report.py --sampled  # only the default CI subset

Every case (test) is listed with its docstring (what it asserts), its outcome, and the figures it
recorded through stresshelp.measure(). The document is written by this script only; do not edit it.
"""
import os
import platform
import sys
import time
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
OUT = ROOT / "docs" / "stress.md"


class Collector:
    def __init__(self):
        self.docs = {}
        self.outcomes = {}
        self.durations = {}
        self.start = time.perf_counter()

    def pytest_collection_modifyitems(self, items):
        for item in items:
            doc = (getattr(item.function, "__doc__", None) or "").strip()
            self.docs[item.nodeid] = " ".join(doc.split())
            module = item.module.__doc__ or ""
            self.docs.setdefault(item.module.__name__, " ".join(module.strip().split()))

    def pytest_runtest_logreport(self, report):
        if report.when == "call" or (report.when == "setup" and report.outcome != "passed"):
            outcome = "xfail" if hasattr(report, "wasxfail") else report.outcome
            self.outcomes[report.nodeid] = outcome
            self.durations[report.nodeid] = self.durations.get(report.nodeid, 0.0) + report.duration


def _fmt(value):
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def main(argv):
    sampled = "--sampled" in argv
    files = sorted(str(p) for p in TESTS.glob("test_stress_*.py"))
    collector = Collector()
    args = ["-q", "-p", "no:cacheprovider", *files] + ([] if sampled else ["--runslow"])
    code = pytest.main(args, plugins=[collector])
    seconds = time.perf_counter() - collector.start
    measurements = sys.modules["stresshelp"].MEASUREMENTS

    lines = ["# Stress suite: cases and measured bounds", "",
             "Written by `python tests/stress_report.py` (" + ("default subset" if sampled else "full set, --runslow")
             + f") on {platform.machine()} with {os.cpu_count()} cores, in {seconds:.0f} s; do not edit by hand.",
             "Source: tests/test_stress_*.py (issue 4). Default CI runs the sampled subset "
             "(`python -m pytest tests/test_stress_*.py`); `--runslow` runs them all.", "",
             "Outcomes: passed; xfail = a known bug kept as a strict expected failure (its reason says where).", ""]
    counts = {}
    for outcome in collector.outcomes.values():
        counts[outcome] = counts.get(outcome, 0) + 1
    lines += ["Totals: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())), ""]

    by_file = {}
    for nodeid in collector.outcomes:
        by_file.setdefault(nodeid.split("::")[0], []).append(nodeid)
    for path in sorted(by_file):
        module = Path(path).stem
        lines += [f"## {module}", "", collector.docs.get(module, ""), ""]
        by_function = {}
        for nodeid in by_file[path]:
            by_function.setdefault(nodeid.split("::")[1].split("[")[0], []).append(nodeid)
        for function, nodeids in by_function.items():
            doc = collector.docs.get(nodeids[0], "")
            outcomes = [collector.outcomes[n] for n in nodeids]
            summary = ", ".join(f"{outcomes.count(o)} {o}" for o in sorted(set(outcomes)))
            lines += [f"### {function}", "", doc, "", f"Cases: {len(nodeids)} ({summary}).", ""]
            rows = []
            for n in nodeids:
                for name, value, bound, unit in measurements.get(n, []):
                    rows.append(f"| {name.replace('|', chr(92) + '|')} | {_fmt(value)}{' ' + unit if unit else ''} | "
                                f"{'' if bound is None else _fmt(bound)} | {collector.outcomes[n]} |")
            xfails = [n for n in nodeids if collector.outcomes[n] == "xfail"]
            if rows:
                lines += ["| measured | value | asserted bound | outcome |", "|---|---|---|---|", *rows, ""]
            for n in xfails:
                lines += [f"- xfail `{n.split('::', 1)[1]}`", ""]
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text("\n".join(lines).rstrip() + "\n")
    print(f"wrote {OUT.relative_to(ROOT)} ({len(collector.outcomes)} cases, {seconds:.0f} s)")
    return code


if __name__ == "__main__":
    sys.path.insert(0, str(TESTS))
    sys.exit(main(sys.argv[1:]))
