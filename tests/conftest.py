"""Shared test helpers: sample paths, tolerances, running the fk command."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# One OpenBLAS thread in each test process and the fk processes it starts (set before numpy loads it,
# and before pytest-xdist starts its workers, which inherit it): with a pool of one thread a CPU each,
# the workers' idle pool threads spun on the cores the other workers needed (25 s of CPU a run).
# A value set by the user is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _hypothesis_storage() -> str:
    """Hypothesis's folder (its example database, the constants it collects
    from fk's modules, its Unicode tables) in the system's temporary folder,
    one per user, kept from run to run, not .hypothesis/ in the folder the
    suite runs in (the repository): tests write only in temporary folders."""
    import tempfile

    folder = os.path.join(tempfile.gettempdir(), f"fk-tests-hypothesis-{os.getuid()}")
    os.makedirs(folder, mode=0o700, exist_ok=True)
    if os.lstat(folder).st_uid != os.getuid() or os.path.islink(folder):
        raise RuntimeError(f"{folder} is not this user's own folder: set HYPOTHESIS_STORAGE_DIRECTORY")
    return folder


# read by Hypothesis when it first stores something; inherited by pytest-xdist's workers
os.environ.setdefault("HYPOTHESIS_STORAGE_DIRECTORY", _hypothesis_storage())


def _bytecode_for_children() -> str | None:
    """With PYTHONDONTWRITEBYTECODE set, every Python the suite starts (a
    couple of hundred fk processes, the workers, Dask's) compiled fk's own
    modules from source: 0.08 s of a 0.2 s start. Made here instead: a
    folder for PYTHONPYCACHEPREFIX, in the system's temporary folder, one per
    user and kept from run to run (as Hypothesis's is), with fk's modules
    (and the tests') compiled from the sources as they are now, and links to
    the bytecode Python and the installed packages already have (under a
    prefix Python looks nowhere else). Each module is compiled again when its
    source's time or size is not the one its bytecode records (what Python
    checks), so a run compiles only what changed since the last; Python
    itself ignores bytecode that does not match its source, and a link to a
    file that is gone. Nothing is written while the tests run:
    PYTHONDONTWRITEBYTECODE still holds, and a module changed meanwhile is
    compiled from its source as before. Not when bytecode may be written
    (Python's usual __pycache__ folders serve then), nor when
    PYTHONPYCACHEPREFIX is the user's own (or this session's, in a worker)."""
    import importlib.util
    import py_compile
    import sysconfig
    import tempfile

    if not os.environ.get("PYTHONDONTWRITEBYTECODE") or os.environ.get("PYTHONPYCACHEPREFIX"):
        return None
    prefix = os.path.join(tempfile.gettempdir(), f"fk-tests-bytecode-{os.getuid()}")
    os.makedirs(prefix, mode=0o700, exist_ok=True)
    if os.lstat(prefix).st_uid != os.getuid() or os.path.islink(prefix):
        raise RuntimeError(f"{prefix} is not this user's own folder: set PYTHONPYCACHEPREFIX")
    root, stdlib = str(ROOT.resolve()), os.path.realpath(sysconfig.get_paths()["stdlib"])
    libraries = {os.path.realpath(p) for p in [stdlib, *sys.path] if os.path.isdir(p)} - {root}
    unused = {"site-packages", "dist-packages"}         # of the stdlib's folder: on sys.path if used
    for library in libraries:
        for folder, subfolders, files in os.walk(library):
            subfolders[:] = [name for name in subfolders if name not in unused and not (
                folder == stdlib and name in ("test", "idlelib", "tkinter", "turtledemo", "lib2to3"))]
            if os.path.basename(folder) != "__pycache__":
                continue
            linked = prefix + os.path.dirname(folder)          # where Python looks under the prefix
            os.makedirs(linked, exist_ok=True)
            for name in files:
                if name.endswith(f".{sys.implementation.cache_tag}.pyc"):
                    try:
                        os.symlink(os.path.join(folder, name), os.path.join(linked, name))
                    except FileExistsError:
                        pass
    ours = sys.pycache_prefix
    sys.pycache_prefix = prefix                 # for cache_from_source's answers only
    try:
        for package in ("fkcore", "cli", "tests"):
            for path in sorted((ROOT / package).rglob("*.py")):
                cfile = importlib.util.cache_from_source(str(path))
                if _compiled_from(cfile, path.stat()):
                    continue
                try:
                    py_compile.compile(str(path), cfile=cfile, doraise=True)
                except py_compile.PyCompileError:
                    pass                        # compiled (and refused) where it is imported, as ever
    finally:
        sys.pycache_prefix = ours
    os.environ["PYTHONPYCACHEPREFIX"] = prefix                  # for every process started from here on
    sys.pycache_prefix = prefix
    return prefix


def _compiled_from(cfile: str, source: os.stat_result) -> bool:
    """Whether ``cfile`` is bytecode Python takes for a source of this time
    and size (its header: magic number, timestamp flags, mtime, size)."""
    import importlib.util

    try:
        with open(cfile, "rb") as pyc:
            header = pyc.read(16)
    except OSError:
        return False
    return (len(header) == 16 and header[:4] == importlib.util.MAGIC_NUMBER
            and int.from_bytes(header[4:8], "little") == 0
            and int.from_bytes(header[8:12], "little") == int(source.st_mtime) & 0xFFFFFFFF
            and int.from_bytes(header[12:16], "little") == source.st_size & 0xFFFFFFFF)


_BYTECODE = _bytecode_for_children()

import numpy as np  # noqa: E402
import pytest  # noqa: E402

SAMPLES = ROOT / "samples"
ACTUAL = ROOT / "tests" / "actual"   # ignored by git: outputs of failing golden tests

# Tolerances, named once. Golden tables are compared numerically, never as text.
ATOL = 1e-12            # float64 results against exact or closed-form values
GOLDEN_ATOL = 1e-12     # our tables against the committed expected tables


def run_fk(*args, stdin: bytes | None = None, cwd=None, env=None) -> subprocess.CompletedProcess:
    """Run ``fk`` as a user would, inside this process (tests/in_process.py:
    its own descriptors, streams, folder, environment and state)."""
    from tests.in_process import run

    return run(args, stdin=stdin, cwd=cwd, env=env)


def run_fk_subprocess(*args, stdin: bytes | None = None, cwd=None, env=None) -> subprocess.CompletedProcess:
    """Run ``fk`` in a process of its own (python -m fk_cli.main): for what
    only a real process shows (its start-up, exit and signals, limits on
    it), and to keep the real entry path covered."""
    from tests.in_process import child_environment

    return subprocess.run([sys.executable, "-m", "fk_cli.main", *map(str, args)], input=stdin,
                          capture_output=True, cwd=cwd or ROOT, env=child_environment(env), timeout=120)


def read_csv_table(data: bytes | str):
    """(header, rows as lists of str) of a CSV table."""
    import csv
    import io

    text = data.decode() if isinstance(data, bytes) else data
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], rows[1:]


def table_positions(data) -> tuple[list[tuple[int, str]], np.ndarray]:
    """Keys (frame, joint) and positions (rows, 3) of a CSV joint table."""
    header, rows = read_csv_table(data)
    assert header[:5] == ["frame", "joint", "x", "y", "z"]
    keys = [(int(r[0]), r[1]) for r in rows]
    return keys, np.array([[float(v) for v in r[2:5]] for r in rows])


@pytest.fixture
def tmp_out(tmp_path):
    return tmp_path


def assert_table_matches_golden(actual: bytes, expected_path: Path, atol: float = GOLDEN_ATOL) -> None:
    """Numeric comparison of a CSV joint table with its committed golden file.

    On a mismatch the actual table goes to tests/actual/ (ignored by git), to
    inspect or to copy over the golden once the change is understood
    (``samples/regenerate.sh`` rewrites them all).
    """
    expected = expected_path.read_bytes()
    keys_a, pos_a = table_positions(actual)
    keys_e, pos_e = table_positions(expected)
    ok = keys_a == keys_e and pos_a.shape == pos_e.shape and np.allclose(pos_a, pos_e, atol=atol, rtol=0)
    if not ok:
        ACTUAL.mkdir(parents=True, exist_ok=True)
        out = ACTUAL / expected_path.name
        out.write_bytes(actual)
        worst = np.max(np.abs(pos_a - pos_e)) if pos_a.shape == pos_e.shape else "shape differs"
        raise AssertionError(f"{expected_path.name}: table differs (worst {worst}); actual written to {out}")


def gltf_validator_path() -> Path:
    """Where the README's test command installs the Khronos glTF-Validator."""
    return Path(os.environ.get("FK_GLTF_VALIDATOR", ROOT / ".venv" / "npm" / "node_modules"))


_VALIDATOR: dict = {}        # the running glTF-Validator of this test process: its Popen and stderr file


def validate_gltf(*paths) -> list[dict]:
    """Khronos glTF-Validator reports for the files (run with node). One
    validator process serves every call of a test process (a start is
    0.25 s, a file some 0.05 s): it reads each path on its stdin and answers
    a report line."""
    import json
    import select
    import tempfile

    modules = gltf_validator_path()
    if not (modules / "gltf-validator").is_dir():
        raise AssertionError(f"the Khronos glTF-Validator is not installed in {modules}: run the README's "
                             "test command (it installs it with npm), or set FK_GLTF_VALIDATOR")
    proc = _VALIDATOR.get("proc")
    if proc is None or proc.poll() is not None:
        _VALIDATOR["stderr"] = tempfile.TemporaryFile()
        proc = _VALIDATOR["proc"] = subprocess.Popen(
            ["node", str(ROOT / "tests" / "tools" / "validate_gltf.js"), "-"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=_VALIDATOR["stderr"], env={**os.environ, "NODE_PATH": str(modules)})

    def failed(why):
        _VALIDATOR["stderr"].seek(0)
        return AssertionError(f"glTF-Validator {why}: {_VALIDATOR['stderr'].read().decode(errors='replace')}")

    reports = []
    for path in map(str, paths):
        proc.stdin.write(json.dumps(path).encode() + b"\n")
        proc.stdin.flush()
        if not select.select([proc.stdout], [], [], 120)[0]:
            proc.kill()
            raise failed(f"gave no report on {path} in 120 s")
        line = proc.stdout.readline()
        if not line:
            raise failed(f"ended (exit {proc.wait()}) on {path}")
        report = json.loads(line)
        assert "error" not in report and report["file"] == path, report
        reports.append(report)
    return reports


def pytest_sessionfinish(session):
    import gc

    # what pytest_collection_finish set aside, back in the collector's care for the interpreter's
    # shutdown, which collects what is left as ever (nanobind, under OpenImageIO's bindings, reports
    # the instances still alive at exit as leaks)
    gc.unfreeze()
    proc = _VALIDATOR.pop("proc", None)
    if proc is not None:
        proc.stdin.close()                 # the validator ends with its input
        proc.wait(timeout=60)
        _VALIDATOR.pop("stderr").close()


# -- running in parallel (pytest-xdist; pyproject's addopts) ------------------------------------

def pytest_configure(config):
    """Import Hypothesis, as Python imports it (its cached bytecode), before
    a test module does: pytest rewrites the asserts of every module of a
    pytest plugin's distribution, Hypothesis whole, and with
    PYTHONDONTWRITEBYTECODE set it did so in each worker on each run (a
    second of CPU each). Assertions of the tests are rewritten as ever."""
    if _is_xdist_controller(config):
        _rewritten_tests_for_workers(config)    # before it starts the workers
        return                                  # Hypothesis: once they are started (pytest_sessionstart)
    _import_hypothesis_unrewritten()


@pytest.hookimpl(wrapper=True)
def pytest_runtestloop(session):
    """pytest-xdist's controller runs no test, but Hypothesis's plugin
    imports hypothesis there for its terminal summary, at the end of the run,
    and pytest rewrote the whole of it (0.5 s of CPU and wall): imported here
    as in the workers, once pytest-xdist has started them (in its
    pytest_sessionstart), while they collect."""
    if _is_xdist_controller(session.config):
        _import_hypothesis_unrewritten()
    return (yield)


def _is_xdist_controller(config) -> bool:
    return bool(getattr(config.option, "numprocesses", None)) and not hasattr(config, "workerinput")


def _import_hypothesis_unrewritten() -> None:
    import importlib

    rewriters = [hook for hook in sys.meta_path if type(hook).__name__ == "AssertionRewritingHook"]
    places = [sys.meta_path.index(hook) for hook in rewriters]
    for hook in rewriters:
        sys.meta_path.remove(hook)
    try:
        importlib.import_module("hypothesis")
        importlib.import_module("hypothesis.strategies")
    finally:
        for place, hook in zip(places, rewriters):
            sys.meta_path.insert(place, hook)


def _rewritten_tests_for_workers(config) -> None:
    """The test modules and this conftest with their asserts rewritten, as
    pytest caches them, in the bytecode folder (_bytecode_for_children)
    before pytest-xdist starts its workers: under PYTHONDONTWRITEBYTECODE each
    worker rewrote and compiled all of them again on each run (1.5 s of CPU a
    worker). pytest's own cache, read by its own import hook, which checks the
    source's hash: a module changed since is rewritten here again, one changed
    meanwhile is rewritten from its source in the workers, as before. Best
    effort (pytest's private functions): anything amiss and the workers
    rewrite as they did."""
    import fnmatch

    if _BYTECODE is None or config.getoption("assertmode", "rewrite") != "rewrite":
        return
    try:
        from _pytest.assertion import rewrite

        state = config.stash[rewrite.assertstate_key]
        patterns = config.getini("python_files")
        for path in sorted((ROOT / "tests").rglob("*.py")):
            if path.name != "conftest.py" and not any(fnmatch.fnmatch(path.name, p) for p in patterns):
                continue
            pyc = rewrite.get_cache_dir(path) / (path.name[:-3] + rewrite.PYC_TAIL)
            if rewrite._read_pyc(path, pyc) is not None:
                continue                        # rewritten by an earlier run from this very source
            source_hash, code = rewrite._rewrite_test(path, config)
            pyc.parent.mkdir(parents=True, exist_ok=True)
            rewrite._write_pyc(state, code, source_hash, pyc)
    except Exception:       # noqa: BLE001 (a pytest whose private functions differ: rewritten in the workers)
        return


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker per CPU this process may run on."""
    return len(os.sched_getaffinity(0))


# The tests that take longest (a second or more of CPU, theirs and their
# processes'), run first so that the workers end together on the many short
# ones; measured serially. The xdist groups (test_dask.py and test_signals.py,
# test_real_world.py) go first anyway: --dist loadgroup hands out the largest
# groups first.
SLOW_FIRST = [
    "test_packaging.py::test_the_wheel_installs",
    "test_cli.py::test_streaming_100k_frames_in_bounded_memory",
    "test_hostile_readers.py::test_many_link_shapes_are_counted_together",
    "test_hostile_readers.py::test_a_20000_joint_chain_works_in_bounded_memory_and_output",
    "test_split_frames.py::",
    "test_fast_tables.py::test_the_bulk_writer_gives_the_general_writers_bytes",
    "test_fast_tables.py::test_arrows_numbers_are_the_general_readers_numbers",
    "test_hostile_readers.py::test_random_values_in_a_",
    "test_hunt_findings_fast_paths.py::test_fk_pose_writing_to_a_pipe_nobody_reads",
    "test_jsonl_rows.py::test_jsonl_rows_are_orjsons_dicts_to_the_byte",
    "test_hostile_findings.py::test_a_long_chain_to_usd_is_refused_fast",
    "test_kinematics.py::test_chunked_threaded_walk_equals_reference",
    "test_hostile_urdf.py::test_deeply_nested_xml_does_not_break_the_reader",
    "test_bvh.py::test_every_frame_matches_the_description",
    "test_fast_tables.py::test_fk_pose_of_a_large_",
    "test_fast_tables.py::test_read_angles_in_bulk_",
    "test_outputs.py::test_a_file_size_limit_is_a_clean_error",
    "test_raster_triangles.py::test_triangles_sharing_edges_take_each_sample_once",
    "test_raster_triangles.py::test_fills_after_the_first_reuse_their_memory",
    "test_readme.py::",
]


def pytest_collection_modifyitems(config, items):
    def rank(item):
        name = item.nodeid.split("/")[-1]
        return next((k for k, prefix in enumerate(SLOW_FIRST) if name.startswith(prefix)), len(SLOW_FIRST))
    items.sort(key=rank)                   # stable: the rest keep their order


def pytest_collection_finish(session):
    """What the collection made (the test modules, their items, Hypothesis's
    and the libraries' objects: most of a worker's heap) set aside from the
    cyclic garbage collector, which walked all of it again in each full
    collection while the tests ran (the workers' collections: 7.0 s of CPU a
    run, 4.4 s now). Only what exists now, which lives until the session
    ends anyway; the tests' own objects are collected as ever."""
    import gc

    gc.collect()
    gc.freeze()
