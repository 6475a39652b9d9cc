"""The core without the optional extras (`plot`: matplotlib, `vision`: OpenCV): what imports,
what says which extra it needs, and the main job without figures. Each case runs in a
subprocess whose import system refuses the optional modules and records every attempt."""

import json
import os
import subprocess
import sys
import textwrap

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

BLOCKER = textwrap.dedent('''
    import importlib.abc, sys
    ATTEMPTS = []
    class _Refuse(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("cv2", "matplotlib"):
                ATTEMPTS.append(name)
                raise ModuleNotFoundError(f"No module named {name!r}")
    sys.meta_path.insert(0, _Refuse())
''')


def _run(body, *args):
    code = BLOCKER + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)


def test_core_imports_and_solves_without_the_extras():
    """`import diffterra` and the core subpackages never reach for matplotlib or OpenCV (a
    top-level import of either would show as an attempt), and a solve runs."""
    res = _run('''
        import json
        import jax
        jax.config.update("jax_enable_x64", True)
        import diffterra as dt, diffterra.presets as P, diffterra.vehicle, diffterra.sph
        import inverse
        sol = dt.solve(P.PAPER_WHEEL, P.CLAY_W20, P.paper_angles("clay-w20", 5000.0),
                       5000.0, 0.2)
        print(json.dumps({"attempts": ATTEMPTS, "residual": float(sol.residual),
                          "converged": bool(sol.converged)}))
    ''')
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["attempts"] == []
    assert out["converged"] and abs(out["residual"]) <= 1e-10 * 5000.0


def test_optional_parts_name_their_extra():
    res = _run('''
        import json
        msgs = {}
        for name in ("diffterra.vision", "diffterra.plot"):
            try:
                __import__(name)
                msgs[name] = None
            except ImportError as e:
                msgs[name] = str(e)
        print(json.dumps(msgs))
    ''')
    assert res.returncode == 0, res.stderr[-2000:]
    msgs = json.loads(res.stdout.strip().splitlines()[-1])
    assert "pip install 'diffterra[vision]'" in msgs["diffterra.vision"]
    assert "pip install 'diffterra[plot]'" in msgs["diffterra.plot"]


def test_main_job_without_matplotlib_skips_the_figure(tmp_path):
    """The main job on the embedded default without the `plot` extra: results.json and
    residuals.csv as usual, no fit.png, and a note on stderr that says why."""
    res = _run('''
        import runpy, sys
        sys.argv = ["diffterra.invert", "--json", "--out", sys.argv[1]]
        runpy.run_module("diffterra.invert", run_name="__main__")
    ''', str(tmp_path))
    assert res.returncode == 0, res.stderr[-2000:]
    assert sorted(os.listdir(tmp_path)) == ["residuals.csv", "results.json"]
    assert "pip install 'diffterra[plot]'" in res.stderr
    out = json.loads((tmp_path / "results.json").read_text())
    assert out["converged"]
