"""fkcore.threads: blocks on fk's own threads, the BLAS on one thread
meanwhile, and skinning split into blocks giving the same numbers on any
number of threads."""

import threading
import time

import numpy as np
import pytest
import threadpoolctl

from fkcore import skinning, threads
from tests.test_skinning import random_matrices, random_part


def blas_threads() -> int:
    return max(info["num_threads"] for info in threadpoolctl.threadpool_info() if info["user_api"] == "blas")


def test_blocks_run_on_several_threads_with_the_blas_on_one_and_it_is_restored_after(monkeypatch):
    monkeypatch.setattr(threads, "cpu_count", lambda: 2)
    seen = []
    both_started = threading.Barrier(2, timeout=10)     # only two threads at once can pass it

    def work(block):
        both_started.wait()
        seen.append((block, threading.get_ident(), blas_threads()))

    threads.run_blocks(lambda block: None, [0, 1])      # (what it looks up once is looked up before)
    # (the tests run with OPENBLAS_NUM_THREADS=1: raised here, as a user's machine has it)
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        assert blas_threads() == 2
        threads.run_blocks(work, [0, 1])
        assert blas_threads() == 2
    assert sorted(b for b, _, _ in seen) == [0, 1]
    assert len({ident for _, ident, _ in seen}) == 2
    assert all(n == 1 for _, _, n in seen)


def test_one_block_or_one_cpu_runs_in_the_callers_thread(monkeypatch):
    monkeypatch.setattr(threads, "cpu_count", lambda: 1)
    idents = []
    threads.run_blocks(lambda b: idents.append(threading.get_ident()), [0, 1, 2])
    assert idents == [threading.get_ident()] * 3


def test_a_blocks_error_is_raised_to_the_caller(monkeypatch):
    monkeypatch.setattr(threads, "cpu_count", lambda: 2)

    def work(block):
        if block == 3:
            raise ValueError("block 3")

    with pytest.raises(ValueError, match="block 3"):
        threads.run_blocks(work, list(range(6)))


def test_after_an_error_the_blocks_not_started_never_start(monkeypatch):
    monkeypatch.setattr(threads, "cpu_count", lambda: 2)
    ran = []

    def work(block):
        ran.append(block)
        if block == 0:
            raise ValueError("block 0")
        time.sleep(0.02)

    with pytest.raises(ValueError, match="block 0"):
        threads.run_blocks(work, list(range(200)))
    time.sleep(0.1)
    # (the other thread had time for a few blocks at most, not 4 s of them)
    assert len(ran) < 20


def test_blocks_keep_the_callers_numpy_error_handling(monkeypatch):
    monkeypatch.setattr(threads, "cpu_count", lambda: 2)
    states = []
    with np.errstate(over="ignore", invalid="raise"):
        threads.run_blocks(lambda b: states.append(np.geterr()), [0, 1, 2, 3])
    assert all(s["over"] == "ignore" and s["invalid"] == "raise" for s in states)


def test_skinning_gives_the_same_numbers_on_one_thread_and_on_several(monkeypatch):
    rng = np.random.default_rng(3)
    part = random_part(rng, n_vertices=5000, n_skin=30, n_joints=30)
    world = random_matrices(rng, (20, 30))
    # Several blocks (at least MIN_BLOCKS of PARALLEL_ROWS rows each).
    monkeypatch.setattr(skinning, "PARALLEL_ROWS", 500)
    results = []
    for cpus in (1, 2, 3):
        monkeypatch.setattr(threads, "cpu_count", lambda cpus=cpus: cpus)
        results.append(skinning.linear_blend(part, world))
    for positions, normals in results[1:]:
        assert np.array_equal(positions, results[0][0])
        assert np.array_equal(normals, results[0][1])
