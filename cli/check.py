"""Run a regression suite: each case runs an fk command and compares its
output with an expected file (the comparators of fk diff).

The manifest is TOML (or JSON with the same keys); paths are relative to it:

  [defaults]              # optional: atol, rtol, threshold, fail_fraction
  atol = 1e-12

  [[case]]
  name = "arm4"                                  # optional (default: expected's name)
  command = "pose"                               # pose, mesh, plot or convert
  input = "arm4/arm4.json"
  args = ["-a", "arm4/arm4.angles.csv"]          # optional
  expected = "arm4/arm4.expected.csv"            # its extension picks the output format
  atol = 1e-9                                    # optional, per case

One line per case and a summary; exit 0 when all pass, 1 when some differ,
2 on a bad manifest. --update rewrites the expected files of the cases that
differ (and lists them); --junit writes a JUnit XML report.

examples:
  fk check samples/check.toml
  fk check samples/check.toml --junit report.xml
  fk check samples/check.toml --update
"""

from __future__ import annotations

from pathlib import Path

COMMANDS = ("pose", "mesh", "plot", "convert")
TOLERANCE_KEYS = ("atol", "rtol", "threshold", "fail_fraction")


def add_arguments(parser) -> None:
    parser.add_argument("manifest", metavar="MANIFEST", help="the suite (.toml or .json)")
    parser.add_argument("--update", action="store_true", help="rewrite the expected files of cases that differ")
    parser.add_argument("--junit", metavar="OUT.xml", help="also write a JUnit XML report")


def load_manifest(path) -> tuple[list[dict], dict]:
    from fkcore.errors import InputError
    from fkcore.files import read_input

    data = read_input(path, max_bytes=64 << 20, what="a manifest")
    try:
        if str(path).endswith(".json"):
            import json

            doc = json.loads(data)
        else:
            import tomllib

            doc = tomllib.loads(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise InputError(f"not a valid manifest: {err}", str(path)) from None
    cases, defaults = doc.get("case", []), doc.get("defaults", {})
    if not isinstance(cases, list) or not cases:
        raise InputError("the manifest has no [[case]] entries", str(path))
    names = set()
    for i, case in enumerate(cases):
        where = f"case {i + 1}"
        for key in ("command", "input", "expected"):
            if not isinstance(case.get(key), str):
                raise InputError(f"{where}: {key!r} is missing or not a string", str(path))
        if case["command"] not in COMMANDS:
            raise InputError(f"{where}: command {case['command']!r} is not one of {', '.join(COMMANDS)}", str(path))
        unknown = set(case) - {"name", "command", "input", "args", "expected", *TOLERANCE_KEYS}
        if unknown:
            raise InputError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}", str(path))
        case.setdefault("name", Path(case["expected"]).name)
        if case["name"] in names:
            raise InputError(f"{where}: the name {case['name']!r} is used twice", str(path))
        names.add(case["name"])
    return cases, defaults


def run(args) -> int:
    import contextlib
    import io
    import os
    import shutil
    import sys
    import tempfile
    import time

    from fkcore.compare import compare
    from fkcore.errors import InputError

    from . import main as cli_main

    cases, defaults = load_manifest(args.manifest)
    folder = Path(args.manifest).resolve().parent
    results = []
    with tempfile.TemporaryDirectory(prefix="fk-check-") as tmp:
        for case in cases:
            started = time.perf_counter()
            expected = folder / case["expected"]
            out = Path(tmp) / (case["name"].replace("/", "_") + Path(case["expected"]).suffix)
            argv = [case["command"], case["input"], *map(str, case.get("args", [])), "-o", str(out), "-q"]
            err = io.StringIO()
            cwd = os.getcwd()
            try:
                os.chdir(folder)
                with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                    code = cli_main.main(argv)
            finally:
                os.chdir(cwd)
            if code != 0:
                outcome = ("error", err.getvalue().strip().splitlines()[-1] if err.getvalue().strip()
                           else f"fk {case['command']} exited {code}")
            elif not expected.exists():
                outcome = ("fail", f"expected file {case['expected']} does not exist")
            else:
                tol = {k: case.get(k, defaults.get(k)) for k in TOLERANCE_KEYS if k in case or k in defaults}
                options = {"atol": tol.get("atol", 1e-9), "rtol": tol.get("rtol", 1e-9),
                           "pixel_threshold": tol.get("threshold", 2.0 / 255),
                           "fail_fraction": tol.get("fail_fraction", 0.0)}
                try:
                    result = compare(out, expected, **options)
                    outcome = ("ok" if result.equal else "fail", result.summary)
                except InputError as e:
                    outcome = ("error", f"{e.source}: {e}" if e.source else str(e))
            if outcome[0] == "fail" and args.update and code == 0:
                expected.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(out, expected)
                outcome = ("updated", f"{case['expected']} rewritten ({outcome[1]})")
            results.append((case, outcome, time.perf_counter() - started))
            label = {"ok": "ok     ", "fail": "FAIL   ", "error": "ERROR  ", "updated": "UPDATED"}[outcome[0]]
            sys.stdout.write(f"{label} {case['name']}: {outcome[1]}\n")
    passed = sum(1 for _, o, _ in results if o[0] in ("ok", "updated"))
    failed = len(results) - passed
    updated = sum(1 for _, o, _ in results if o[0] == "updated")
    sys.stdout.write(f"{passed} passed, {failed} failed" + (f" ({updated} updated)" if updated else "") + "\n")
    if args.junit:
        _write_junit(args.junit, args.manifest, results)
    if any(o[0] == "error" for _, o, _ in results):
        return 2 if not passed and all(o[0] == "error" for _, o, _ in results) else 1
    return 0 if failed == 0 else 1


def _write_junit(path, manifest, results) -> None:
    from xml.etree import ElementTree as ET

    from .output import open_output

    failures = sum(1 for _, o, _ in results if o[0] == "fail")
    errors = sum(1 for _, o, _ in results if o[0] == "error")
    suite = ET.Element("testsuite", name=str(manifest), tests=str(len(results)), failures=str(failures),
                       errors=str(errors), time=f"{sum(t for _, _, t in results):.3f}")
    for case, (status, message), seconds in results:
        element = ET.SubElement(suite, "testcase", classname=f"fk.{case['command']}", name=case["name"],
                                time=f"{seconds:.3f}")
        if status == "fail":
            ET.SubElement(element, "failure", message=message).text = message
        elif status == "error":
            ET.SubElement(element, "error", message=message).text = message
    suites = ET.Element("testsuites")
    suites.append(suite)
    with open_output(path) as out:
        out.write(ET.tostring(suites, encoding="utf-8", xml_declaration=True))
