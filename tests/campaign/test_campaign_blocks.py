"""The campaign worker's own block driver (campaign.blocks) against sim.batch.simulate_batch: the
same records bit for bit, the same status counts and energy balance, with the block arrays
reused from batch to batch (other shapes, fewer lanes, more than one block)."""

import numpy as np
import pytest

from ironbird.campaign.blocks import _BUFFERS, simulate_blocks
from ironbird.core import layout as L
from ironbird.core import soa as K
from ironbird.params import load_params
from ironbird.sim.batch import Instance, simulate_batch

SIGNALS = ["rod_position_m", "i_q_a", "i_a_a", "status", "tts_fraction", "common_node_current_a"]
PS = load_params()
COL = {n: L.INPUT_NAMES.index(n) for n in L.INPUT_NAMES}


def _instances(n: int, frames: int, seed: int) -> list:
    """Runs with a position step and the electrical faults switched on part way, dispersed."""
    rng = np.random.default_rng(seed)
    faults = ["magnet_degradation", "eccentricity", "tts_onset", "switch_open", None]
    out = []
    for k in range(n):
        u = np.zeros((frames, L.N_INPUTS))
        u[:, COL["position_cmd_m"]] = 0.004 * (k % 3 + 1) * (np.arange(frames) >= 2)
        name = faults[k % len(faults)]
        if name is not None:
            u[frames // 2 :, COL[name]] = {"switch_open": 3.0, "tts_onset": 1.0}.get(name, 0.3)
        ps = PS.with_overrides(
            [f"motor.resistance_ohm={PS['motor.resistance_ohm'] * rng.uniform(0.95, 1.05)!r}"]
        )
        out.append(Instance(ps, "full", u))
    return out


def _same(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.t_s, y.t_s)
        assert list(x.signals) == list(y.signals) == SIGNALS
        for s in SIGNALS:
            assert x.signals[s].tobytes() == y.signals[s].tobytes(), s
        assert x.status_counts == y.status_counts
        assert x.energy_balance == y.energy_balance or (
            np.isnan(x.energy_balance) and np.isnan(y.energy_balance)
        )


@pytest.mark.parametrize(("n", "frames"), [(3, 40), (K.W + 2, 12), (5, 40)])
def test_blocks_record_what_simulate_batch_records(n, frames):
    # in this order: a first shape, then more lanes than a block holds (two blocks) in another
    # shape, then the first shape again with other runs (buffers of an earlier batch reused)
    inst = _instances(n, frames, seed=n)
    t = {}
    mine = simulate_blocks(inst, SIGNALS, 1000.0, 4, timings=t)
    _same(mine, simulate_batch(_instances(n, frames, seed=n), SIGNALS, 1000.0, 4))
    assert set(t) == {"prepare_s", "prepare_cpu_s", "kernel_s", "kernel_cpu_s", "call_s", "call_cpu_s"}
    assert 0.0 < t["call_cpu_s"] <= t["kernel_cpu_s"]
    assert len(_BUFFERS) == 1  # only the last shape's arrays are kept
    assert mine[2].signals["tts_fraction"][-1] > 0.0 == mine[2].signals["tts_fraction"][0]  # EMTTS acted


def test_blocks_refuse_what_simulate_batch_refuses():
    inst = _instances(1, 4, seed=0)
    with pytest.raises(ValueError, match="anti_alias_order"):
        simulate_blocks(inst, SIGNALS, 1000.0, 9)
    with pytest.raises(ValueError, match="unknown signal"):
        simulate_blocks(inst, ["nope"], 1000.0)
    with pytest.raises(ValueError, match="must divide the step rate"):
        simulate_blocks(inst, SIGNALS, 700.0)


def test_default_batch_is_one_block_of_the_lane_kernel():
    from ironbird.campaign.spec import DEFAULT_BATCH

    assert DEFAULT_BATCH == K.W


def test_the_last_batches_are_halved_so_the_workers_finish_together():
    from ironbird.campaign.execute import _balanced

    batches = [[f"{i:03d}-{k}" for k in range(32)] for i in range(8)]
    out = _balanced(batches, 2)
    assert [r for b in out for r in b] == [r for b in batches for r in b]  # every run once, in order
    assert [len(b) for b in out] == [32] * 4 + [16] * 8
    assert _balanced(batches, 1) == batches  # one worker: nothing to balance
    assert _balanced(batches[:2], 2) == batches[:2]  # as many batches as workers: left alone
    small = [[1] * 10, [2] * 12, [3] * 9]
    assert _balanced(small, 1) == small and _balanced(small, 2) == small  # not below 8 runs


def test_categorical_labels_are_the_dictionary_encoding_of_the_strings():
    import pyarrow as pa

    from ironbird.campaign.dataset import _categorical

    for names in (["healthy"] * 5, ["EMSE"] * 4, ["healthy"] * 3 + ["EMSE"] * 2, ["a", "b", "a", "c"], []):
        v = np.array(names, dtype=str)
        want = pa.array(names, pa.string()).dictionary_encode()
        assert _categorical(v).equals(want)
        assert _categorical(v).dictionary.equals(want.dictionary)


def test_a_local_worker_reports_the_compiled_kernel_and_all_of_its_cpu(tmp_path):
    import multiprocessing as mp
    import os

    from campaign_helpers import tiny_text, write_spec

    from ironbird.campaign import load_spec, run_campaign

    if not hasattr(os, "sched_setaffinity"):
        pytest.skip("needs os.sched_setaffinity (one CPU: the worker gets one Numba thread)")
    spec = load_spec(write_spec(tmp_path, tiny_text(("healthy", "EMTTS"))), output_dir=tmp_path / "ds")
    cpus = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cpus)})  # one core: one worker with one Numba thread
    try:
        s = run_campaign(spec, workers=1, progress=False)
    finally:
        os.sched_setaffinity(0, cpus)
    assert (s["done"], s["failed"]) == (2, 0)
    ts = s["time_split"]
    call, cpu = ts["kernel_call_s"], ts["worker_cpu_s"]
    # the one-thread worker drove the block kernel itself: its calls are part of the kernel phase
    assert 0.0 < call["cpu"] <= cpu["kernel"] and 0.0 < call["wall"] <= ts["worker_s"]["kernel"]
    # all the CPU: at least every phase, and the worker process's own total with the fork server
    fork = ts["fork_server_s"]["startup_cpu"]
    assert ts["worker_process_cpu_s"] >= fork
    assert ts["cpu_s"] >= sum(cpu.values()) + ts["campaign_process_s"]["cpu"] - 1e-9
    assert ts["cpu_s"] >= ts["worker_process_cpu_s"] + ts["campaign_process_s"]["cpu"] - 1e-9
    assert ts["kernel_call_cpu_share"] == pytest.approx(call["cpu"] / ts["cpu_s"])
    if "forkserver" in mp.get_all_start_methods():  # the fork server loaded the block kernel
        assert fork > 0.0 and cpu["startup"] >= fork
