"""A scan's simplification in a child process (scanrig.workers): the same model, or the
in-process one when the child cannot help, and no process left behind."""
import os
import stat
import sys

import numpy as np
import pytest
from corpus import icosphere
from helpers import SAMPLE

from scanrig.jobs import open_scan
from scanrig.machine import cpu_model, has_free_core, matmul_probe_s, usable_cores
from scanrig.rigging.pipeline import simplify_now
from scanrig.workers import SimplifyProcess


@pytest.fixture(scope="module")
def sphere():
    v, f = icosphere(5)                                  # 20,480 triangles
    return np.asarray(v, np.float64), np.asarray(f, np.int32)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_the_child_simplifies_exactly_as_this_process_does(sphere, monkeypatch):
    import scanrig.workers
    v, f = sphere
    want_v, want_f = simplify_now(v, f, 2000)()

    def no_fallback(*args):
        raise AssertionError("the child did not answer: simplified in this process")
    monkeypatch.setattr(scanrig.workers, "simplify_now", no_fallback)
    with SimplifyProcess() as worker:
        pid = worker._proc.pid
        got_v, got_f = worker(v, f, 2000)()
    assert got_v.dtype == want_v.dtype and got_f.dtype == want_f.dtype
    np.testing.assert_array_equal(got_v, want_v)
    np.testing.assert_array_equal(got_f, want_f)
    assert 1800 <= len(got_f) <= 2000
    assert not _alive(pid), "the child was not reaped"


def test_a_child_that_cannot_start_falls_back(sphere, tmp_path):
    v, f = sphere
    want = simplify_now(v, f, 1500)()
    got = SimplifyProcess(python=str(tmp_path / "no-such-python"))(v, f, 1500)()
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("program", [
    "#!/bin/sh\nexit 1\n",                                      # dies at once
    "#!/bin/sh\nread x\necho 'garbage here'\nexit 0\n",        # answers nonsense
    "#!/bin/sh\ncat > /dev/null\nprintf '\\200\\005\\225'\nexit 0\n",  # cut off mid-pickle
])
def test_a_child_that_fails_falls_back_to_this_process(sphere, tmp_path, program):
    v, f = sphere
    fake = tmp_path / "python"
    fake.write_text(program)
    fake.chmod(fake.stat().st_mode | stat.S_IXUSR)
    want = simplify_now(v, f, 1500)()
    with SimplifyProcess(python=str(fake)) as worker:
        got = worker(v, f, 1500)()
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)


def test_a_second_call_and_a_closed_worker_simplify_here(sphere):
    v, f = sphere
    want = simplify_now(v, f, 1000)()
    worker = SimplifyProcess()
    worker.close()
    worker.close()                                              # closing twice is harmless
    for got in (worker(v, f, 1000)(), worker(v, f, 1000)()):
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)


def test_an_unused_worker_is_stopped_on_close():
    worker = SimplifyProcess(python=sys.executable)
    pid = worker._proc.pid
    worker.close()
    assert not _alive(pid)


def test_open_scan_in_parallel_gives_the_same_model():
    one = open_scan(SAMPLE)
    two = open_scan(SAMPLE, parallel=True)
    np.testing.assert_array_equal(one.simp_vertices, two.simp_vertices)
    np.testing.assert_array_equal(one.simp_faces, two.simp_faces)
    np.testing.assert_array_equal(one.full_to_simp, two.full_to_simp)
    assert one.auto_landmarks.keys() == two.auto_landmarks.keys()
    for name, lm in one.auto_landmarks.items():
        np.testing.assert_array_equal(lm.position, two.auto_landmarks[name].position)


def test_the_machine_reports_its_cores():
    assert usable_cores() >= 1
    assert isinstance(has_free_core(), bool)
    assert has_free_core(margin=-1e9) == (usable_cores() >= 2)


def test_the_machine_reports_its_cpu_and_speed():
    assert isinstance(cpu_model(), str)
    t = matmul_probe_s(n=200, repeats=2)
    assert 0.0 < t < 5.0


def test_no_interpreter_to_start_simplifies_here(sphere, monkeypatch):
    v, f = sphere
    want = simplify_now(v, f, 1200)()
    monkeypatch.setattr(sys, "executable", "")          # as in some embedded Pythons
    with SimplifyProcess() as worker:
        assert worker._proc is None
        got = worker(v, f, 1200)()
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)
