"""One compile and cache policy (``ironbird.core.jit``): every compiled function goes through it,
is registered, and its on-disk cache follows every source it can compile in."""

import ast
import importlib
import json
import os
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from numba.core.caching import FunctionCache
from numba.core.dispatcher import Dispatcher

import ironbird
from ironbird.core import jit
from ironbird.hifi import layout as H
from ironbird.hifi.controller import eacu_sample

PACKAGE = Path(ironbird.__file__).parent
POLICY = PACKAGE / "core" / "jit.py"
# every Numba entry point that compiles a Python function
COMPILERS = {"njit", "jit", "vectorize", "guvectorize", "cfunc", "stencil", "generated_jit", "jit_module"}


def _direct_compiles(source: str):
    """Uses of a Numba compiler in ``source``: ``from numba[...] import njit`` or ``numba[...].njit``."""
    tree = ast.parse(source)
    numba_names = {
        a.asname or a.name.split(".")[0]
        for n in ast.walk(tree)
        if isinstance(n, ast.Import)
        for a in n.names
        if a.name.split(".")[0] == "numba"
    }
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "numba":
            yield from (f"from {node.module} import {a.name}" for a in node.names if a.name in COMPILERS)
        elif isinstance(node, ast.Attribute) and node.attr in COMPILERS:
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in numba_names:
                yield f"{ast.unparse(node)}"


def test_no_module_compiles_around_the_policy():
    offenders = [
        f"{p.relative_to(PACKAGE)}: {use}"
        for p in sorted(PACKAGE.rglob("*.py"))
        if p != POLICY
        for use in _direct_compiles(p.read_text())
    ]
    assert offenders == []


def test_the_check_detects_every_form_of_direct_compile():
    src = (
        "from numba import njit, prange\nimport numba as nb\nimport numba.core.decorators\n"
        "from numba.core.decorators import cfunc\n"
        "f = nb.vectorize(g)\nh = numba.core.decorators.jit(g)\nk = nb.prange(3)\n"
    )
    assert list(_direct_compiles(src)) == [
        "from numba import njit",
        "from numba.core.decorators import cfunc",
        "nb.vectorize",
        "numba.core.decorators.jit",
    ]


def _package_modules():
    """Every module of the package, imported (``__main__`` would run the command line)."""
    mods = [ironbird]
    for info in pkgutil.walk_packages(ironbird.__path__, "ironbird."):
        if not info.name.endswith(".__main__"):
            mods.append(importlib.import_module(info.name))
    return mods


def test_every_compiled_function_is_registered_and_its_cache_bound_to_its_sources():
    found = {
        f"{m.__name__}.{v.py_func.__qualname__}": v
        for m in _package_modules()
        for v in vars(m).values()
        if isinstance(v, Dispatcher) and v.py_func.__module__ == m.__name__
    }
    assert len(found) > 100
    assert {n: jit.KERNELS.get(n) for n in found} == found
    for name, disp in jit.KERNELS.items():
        if isinstance(disp._cache, FunctionCache):
            stamp = disp._cache._cache_file._source_stamp
            assert stamp[1:] == ("ironbird-sources", jit.sources_digest(disp.py_func.__code__.co_filename)), (
                name
            )
            if name.startswith("ironbird.core."):
                assert disp.targetoptions["error_model"] == "numpy", name


def _reads_outside(py_func, scope):
    """The modules and compiled functions of the package that ``py_func`` reads as globals from
    outside the folders/files ``scope``."""
    for g in py_func.__code__.co_names:
        obj = py_func.__globals__.get(g)
        if isinstance(obj, Dispatcher):
            obj = obj.py_func
        path = getattr(obj, "__file__", None) or getattr(getattr(obj, "__code__", None), "co_filename", None)
        if path is None or not Path(path).resolve().is_relative_to(PACKAGE):
            continue
        if not any(Path(path).resolve().is_relative_to(root) for root in scope):
            yield f"{g} ({Path(path).resolve().relative_to(PACKAGE)})"


def test_kernels_use_only_core_and_their_own_subpackage():
    """A kernel's cache follows core/ and its own subpackage: every module and compiled function
    it reads as a global must live there (else an edit of it would not invalidate the kernel)."""
    _package_modules()
    outside = [
        f"{name}: {use}"
        for name, disp in jit.KERNELS.items()
        for use in _reads_outside(disp.py_func, jit.source_scope(disp.py_func.__code__.co_filename))
    ]
    assert outside == []


def _reads_hifi_and_a_kernel_of_it(y):
    return H.N_Y + eacu_sample(y)


def test_the_scope_check_detects_a_read_outside():
    scope = (jit.CORE,)
    assert list(_reads_outside(_reads_hifi_and_a_kernel_of_it, scope)) == [
        "H (hifi/layout.py)",
        "eacu_sample (hifi/controller.py)",
    ]
    assert list(_reads_outside(_reads_hifi_and_a_kernel_of_it, scope + (PACKAGE / "hifi",))) == []


def test_source_scope_is_core_plus_the_own_subpackage(tmp_path):
    assert jit.source_scope(PACKAGE / "core" / "physics" / "eacu.py") == (jit.CORE,)
    assert jit.source_scope(PACKAGE / "hifi" / "controller.py") == (jit.CORE, PACKAGE / "hifi")
    assert jit.source_scope(PACKAGE / "link" / "server.py") == (jit.CORE, PACKAGE / "link")
    assert jit.source_scope(PACKAGE / "cli.py") == (jit.CORE, PACKAGE / "cli.py")
    assert jit.source_scope(tmp_path / "x.py") == (jit.CORE, (tmp_path / "x.py").resolve())


def test_tree_digest_follows_the_names_and_contents_of_the_sources(tmp_path):
    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    (root / "a.py").write_text("A = 1\n")
    (root / "sub" / "b.py").write_text("B = 2\n")
    d0 = jit.tree_digest(root)
    (root / "notes.txt").write_text("not a source")
    assert jit.tree_digest(root) == d0
    (root / "sub" / "b.py").write_text("B = 3\n")
    assert jit.tree_digest(root) != d0
    (root / "sub" / "b.py").write_text("B = 2\n")
    assert jit.tree_digest(root) == d0
    (root / "sub" / "b.py").rename(root / "sub" / "c.py")
    assert jit.tree_digest(root) != d0
    assert jit.tree_digest(root / "a.py") != jit.tree_digest(root)


# One run of the real-time step, the hifi controller and the link's output kernel, in a new
# process; prints the current-loop integrator after the first sample of the first two and the
# cache hits and misses of the three kernels.
_RUN = r"""
import json
import numpy as np
import ironbird
from ironbird.core import layout as L
from ironbird.core.drivers.run import step_n
from ironbird.core.physics import servo as SV
from ironbird.hifi import layout as H
from ironbird.hifi.controller import INPUT_KEYS, eacu_sample
from ironbird.core.physics.eacu import E_INT_IQ
from ironbird.link import codec as C, icd as I, server as S
from ironbird.sim.model import Model

m = Model(level="full")
m.inputs["position_cmd_m"] = 0.001
m.step_n(1)
ii = np.array([L.INPUT_NAMES.index(k) for k in INPUT_KEYS], dtype=np.int64)
cs, ks, q = np.zeros(H.N_CS), np.zeros(H.N_KS, dtype=np.int64), np.zeros(H.N_Q)
eacu_sample(np.zeros(H.N_Y), m.u, ii, m.coefficients, cs, ks, q, True)
f = C.Frame(["float"])
G = np.zeros(I.N_GLOBALS)
S.tx_frame(f.u8, f.values, np.array([I.KIND_GLOBAL]), np.zeros(1, dtype=np.int64),
           np.array([I.G_BUS_POWER]), f.types, m.y[None, :], np.zeros((0, SV.N_SV_OUTPUTS)), G, f._scratch,
           0, 1, 0, 0)
kernels = {"step": step_n, "hifi": eacu_sample, "link": S.tx_frame}
print(json.dumps({
    "package": ironbird.__file__,
    "step": m.state["int_iq"], "hifi": cs[H.CS_EACU + E_INT_IQ],
    "bus_power": [G[I.G_BUS_POWER], m.y[L.Y_PDC]],
    "hits": {k: sum(d.stats.cache_hits.values()) for k, d in kernels.items()},
    "misses": {k: sum(d.stats.cache_misses.values()) for k, d in kernels.items()}}))
"""

_INTEGRATE = "e[e0 + E_INT_IQ] += c[L.C_KII] * e_q * c[L.C_DT]"


@pytest.mark.slow
def test_an_edit_of_core_reaches_every_cached_kernel_in_the_next_process(tmp_path):
    pkg = tmp_path / "pkg"
    shutil.copytree(PACKAGE, pkg / "ironbird", ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PYTHONPATH=str(pkg), NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def run():
        out = subprocess.run(
            [sys.executable, "-c", _RUN], env=env, capture_output=True, text=True, cwd=tmp_path, timeout=900
        )
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout.strip().splitlines()[-1])

    cold = run()
    assert Path(cold["package"]).is_relative_to(pkg)
    assert cold["step"] != 0.0 and cold["hifi"] != 0.0
    assert cold["bus_power"][0] == cold["bus_power"][1]
    assert all(n > 0 for n in cold["misses"].values())
    warm = run()  # the cache serves every kernel
    assert (warm["step"], warm["hifi"]) == (cold["step"], cold["hifi"])
    assert all(n > 0 for n in warm["hits"].values()) and not any(warm["misses"].values())

    # integrate the q-current error twice as fast: core/physics/eacu.py, called by the real-time
    # step (core/drivers/run.py) and the hifi controller (hifi/controller.py); neither file changes
    eacu = pkg / "ironbird" / "core" / "physics" / "eacu.py"
    text = eacu.read_text()
    assert text.count(_INTEGRATE) == 1
    eacu.write_text(text.replace(_INTEGRATE, _INTEGRATE.replace("+= c", "+= 2.0 * c")))
    edited = run()
    assert edited["step"] == 2.0 * cold["step"]  # the first sample integrates once
    assert edited["hifi"] == 2.0 * cold["hifi"]
    assert not any(edited["hits"].values())  # no stale copy, the link's included
    assert all(n > 0 for n in edited["misses"].values())
