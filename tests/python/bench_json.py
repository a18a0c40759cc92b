"""Shared by the benchmark smoke tests: run a bench executable and return its last-line JSON."""
import json
import os
import subprocess

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))


def run_bench(name, *args, keys=()):
    """Run bench/<name> with args from the repo root; check it succeeded, printed progress lines
    before one JSON object on its last line, and that the object holds `keys`. Returns the object."""
    cmd = [os.path.join(ROOT, "bench", name), *args]
    p = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=900)
    assert p.returncode == 0, f"bench/{name} {' '.join(args)} failed (rc {p.returncode}):\n{p.stderr[-3000:]}"
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    assert len(lines) > 1, "expected progress lines before the JSON line"
    result = json.loads(lines[-1])
    assert isinstance(result, dict)
    for k in keys:
        assert k in result, f"missing key {k}"
    return result
