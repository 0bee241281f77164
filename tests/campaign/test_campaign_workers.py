"""The local workers' process context: Ctrl-C reaches the whole process group and the campaign
process stops the pool, so a worker must ignore SIGINT from its first instruction, before its
initializer runs (a worker forked while the signal landed printed a KeyboardInterrupt traceback
from its initializer, and the campaign's Ctrl-C test failed in CI)."""

import multiprocessing as mp
import signal
from concurrent.futures import ProcessPoolExecutor

import pytest

from ironbird.campaign.execute import _context


def _sigint_handler():
    return signal.getsignal(signal.SIGINT)


@pytest.mark.skipif("forkserver" not in mp.get_all_start_methods(), reason="no fork server here")
def test_a_worker_ignores_ctrl_c_before_any_initializer():
    ctx = _context(mp)
    assert ctx.get_start_method() == "forkserver"
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:  # no initializer at all
        assert pool.submit(_sigint_handler).result(timeout=300) == signal.SIG_IGN
    # the campaign process itself keeps Python's handler: its Ctrl-C stops the pool cleanly
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_importing_the_preload_module_elsewhere_leaves_ctrl_c_alone():
    # a test that imports every module of the package (tests/core/test_jit.py) imported it into
    # pytest's process, whose SIG_IGN the command-line Ctrl-C tests' subprocesses then inherited
    import importlib

    mod = importlib.import_module("ironbird.campaign._preload")
    assert not mod._imported_by_the_fork_server()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
