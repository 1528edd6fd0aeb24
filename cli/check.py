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

from . import exitcodes

COMMANDS = ("pose", "mesh", "plot", "convert")
TOLERANCE_KEYS = ("atol", "rtol", "threshold", "fail_fraction")
CASE_KEYS = ("name", "command", "input", "args", "expected", *TOLERANCE_KEYS)
# options of a case's command whose values are files it reads or writes
PATH_OPTIONS = ("hierarchy", "inputs", "angles")
# options a case may not use: fk check chooses the output, and runs one input
# inside the manifest's folder
REFUSED_OPTIONS = {"output": "-o", "from_list": "--from-list", "glob": "--glob", "debug": "--debug",
                   # these change what is written: the expected file's extension says that
                   "explain": "--explain", "format": "--format", "to": "--to"}
OUTSIDE_OPTIONS = {"allow_external_assets": "--allow-external-assets", "allow_external_uris": "--allow-external-uris"}
_OUTPUT_PLACEHOLDER = "\0fk-check-output"


def add_arguments(parser) -> None:
    parser.add_argument("manifest", metavar="MANIFEST", help="the suite (.toml or .json)")
    parser.add_argument("--update", action="store_true", help="rewrite the expected files of cases that differ")
    parser.add_argument("--junit", metavar="OUT.xml", help="also write a JUnit XML report")
    parser.add_argument("--allow-outside", action="store_true",
                        help="let the manifest's paths (inputs, expected files, paths in args) lie outside "
                             "its folder")


def load_manifest(path, allow_outside: bool = False) -> tuple[list[dict], dict]:
    """(cases, defaults) of a manifest, every value checked: its type, its
    tolerances, its command's arguments, and every path in it inside the
    manifest's folder (unless ``allow_outside``). InputError names the case."""
    from fkcore.errors import InputError

    source = str(path)
    doc = _parse_manifest(path)
    if not isinstance(doc, dict):
        raise InputError("not a valid manifest: it is not a table of [defaults] and [[case]]", source)
    unknown = set(doc) - {"case", "defaults"}
    if unknown:
        raise InputError(f"unknown top-level {_keys(unknown)} (a manifest has [defaults] and [[case]])", source)
    cases, defaults = doc.get("case", []), doc.get("defaults", {})
    if not isinstance(defaults, dict):
        raise InputError("[defaults] is not a table", source)
    _check_tolerances(defaults, "defaults", source, only_tolerances=True)
    if not isinstance(cases, list) or not cases:
        raise InputError("the manifest has no [[case]] entries", source)
    folder = Path(path).resolve().parent
    names = set()
    for i, case in enumerate(cases):
        where = f"case {i + 1}"
        if not isinstance(case, dict):
            raise InputError(f"{where} is not a table", source)
        if isinstance(case.get("name"), str) and case["name"]:
            where = f"case {i + 1} ({case['name']!r})"
        _check_case(case, where, folder, allow_outside, source)
        case.setdefault("name", Path(case["expected"]).name)
        if case["name"] in names:
            raise InputError(f"{where}: the name {case['name']!r} is used twice", source)
        names.add(case["name"])
    return cases, defaults


def _keys(names) -> str:
    """'key x' or 'keys x, y' for a message about unknown keys."""
    names = sorted(map(str, names))
    return f"key{'s' if len(names) > 1 else ''} {', '.join(names)}"


def _parse_manifest(path):
    from fkcore.errors import InputError
    from fkcore.files import read_input

    data = read_input(path, max_bytes=64 << 20, what="a manifest")
    try:
        if str(path).endswith(".json"):
            import json

            from fkcore.jsontext import no_duplicate_keys

            # a key given twice ("expected" in one case) is refused, not the
            # last one kept; NaN is read, for the tolerance check to name
            return json.loads(data, object_pairs_hook=no_duplicate_keys)
        import tomllib

        return tomllib.loads(data.decode("utf-8"))
    except InputError as err:
        raise InputError(f"not a valid manifest: {err.message}", str(path)) from None
    except RecursionError:
        raise InputError("not a valid manifest: nested too deeply", str(path)) from None
    except (ValueError, UnicodeDecodeError) as err:
        raise InputError(f"not a valid manifest: {err}", str(path)) from None


def _check_case(case: dict, where: str, folder: Path, allow_outside: bool, source: str) -> None:
    from fkcore.compare import kind_of
    from fkcore.errors import InputError

    unknown = set(case) - set(CASE_KEYS)
    if unknown:
        raise InputError(f"{where}: unknown {_keys(unknown)}", source)
    for key in ("command", "input", "expected"):
        if not isinstance(case.get(key), str) or not case[key]:
            raise InputError(f"{where}: {key!r} is missing or not a string", source)
    if "name" in case and (not isinstance(case["name"], str) or not case["name"]):
        raise InputError(f"{where}: 'name' must be a non-empty string", source)
    if case["command"] not in COMMANDS:
        raise InputError(f"{where}: command {case['command']!r} is not one of {', '.join(COMMANDS)}", source)
    args = case.get("args", [])
    if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
        raise InputError(f"{where}: 'args' must be a list of strings", source)
    _check_tolerances(case, where, source)
    try:
        kind_of(case["expected"])
    except InputError as err:
        raise InputError(f"{where}: expected {case['expected']!r}: {err.message}", source) from None
    paths = [("input", case["input"]), ("expected", case["expected"])]
    paths += _paths_in_args(case, where, allow_outside, source)
    for what, value in paths:
        if not _a_file_or_missing(folder / value):
            raise InputError(f"{where}: {what} {value!r} is not a regular file (a FIFO or a device)", source)
    if not allow_outside:
        for what, value in paths:
            if not _inside(folder, value):
                raise InputError(f"{where}: {what} {value!r} lies outside the manifest's folder "
                                 "(--allow-outside to allow)", source)


def _check_tolerances(table: dict, where: str, source: str, only_tolerances: bool = False) -> None:
    from fkcore.compare import tolerance_problem
    from fkcore.errors import InputError

    if only_tolerances:
        unknown = set(table) - set(TOLERANCE_KEYS)
        if unknown:
            raise InputError(f"{where}: unknown {_keys(unknown)} (it holds {', '.join(TOLERANCE_KEYS)})", source)
    for key in TOLERANCE_KEYS:
        if key in table:
            problem = tolerance_problem(key, table[key])
            if problem:
                raise InputError(f"{where}: {problem}", source)


def _paths_in_args(case: dict, where: str, allow_outside: bool, source: str) -> list[tuple[str, str]]:
    """The files a case's command line names, found by its own parser;
    options that choose the output, a batch, a traceback or reading outside
    the folder are refused."""
    from fkcore.errors import InputError

    ns = _parse_case_args(case, where, source)
    for dest, option in REFUSED_OPTIONS.items():
        value = getattr(ns, dest, None)
        if value and value != _OUTPUT_PLACEHOLDER:
            raise InputError(f"{where}: args may not use {option} (fk check runs one input into its own output)",
                             source)
    _refuse_lifted_limits(ns, where, source)
    if getattr(ns, "angles", None) == "-":
        raise InputError(f"{where}: args may not read stdin (-a -): a case's angle set is a file", source)
    for dest, option in OUTSIDE_OPTIONS.items():
        if getattr(ns, dest, False) and not allow_outside:
            raise InputError(f"{where}: args may not use {option} (--allow-outside to allow)", source)
    found = []
    for dest in PATH_OPTIONS:
        value = getattr(ns, dest, None)
        values = value if isinstance(value, list) else [value]
        strings = [v for v in values if isinstance(v, str) and v != "-"]
        if dest in ("hierarchy", "inputs") and len(strings) > 1:
            raise InputError(f"{where}: args name more inputs ({', '.join(strings[1:])}); a case runs one", source)
        found += [(f"{'--' + dest if dest == 'angles' else 'input'}", v) for v in strings]
    return found


def _refuse_lifted_limits(ns, where: str, source: str) -> None:
    """A case may lower fk's --max-* limits for its run, not lift them over
    this run's (fk check's own, or the defaults): a manifest is a file fk
    reads, and the limits are what keeps a small file from allocating
    gigabytes; lifting one is the choice of whoever runs fk check."""
    from fkcore.errors import InputError
    from fkcore.limits import LIMITS, OPTIONS

    for field, option in OPTIONS.items():
        value = getattr(ns, f"limit_{field}", None)
        if value is not None and value > getattr(LIMITS, field):
            raise InputError(f"{where}: args lift {option} to {value:,}, over this run's {getattr(LIMITS, field):,} "
                             f"(give fk check {option} {value} to allow it)", source)


def _parse_case_args(case: dict, where: str, source: str):
    """The case's command line parsed as its command would parse it; an
    argparse complaint becomes an InputError naming the case."""
    import contextlib
    import io

    from fkcore.errors import InputError

    from . import commands

    parser, _ = commands.build_parser(case["command"])

    def refuse(message):
        raise InputError(f"{where}: args are not valid for fk {case['command']}: {message}", source)

    parser.error = refuse
    argv = ["-o", _OUTPUT_PLACEHOLDER, case["input"], *case.get("args", [])]
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            return parser.parse_args(argv)
    except SystemExit:               # --help, --version
        refuse("it asks for help, not a run")


def _case_files(case: dict, number: int, manifest) -> list[str]:
    """The files a case reads or compares with, relative to the manifest's folder."""
    where = f"case {number}"
    return [case["input"], case["expected"]] + [v for _, v in _paths_in_args(case, where, True, str(manifest))]


def _case_namespace(case: dict, number: int, args, folder: Path, out: Path):
    """The case's options as its command parses them, its paths made the
    manifest folder's (no chdir: the case runs where fk runs), writing
    ``out``."""
    ns = _parse_case_args(case, f"case {number}", str(args.manifest))
    for dest in PATH_OPTIONS:
        value = getattr(ns, dest, None)
        if isinstance(value, list):
            setattr(ns, dest, [str(folder / v) for v in value])
        elif isinstance(value, str) and value != "-":
            setattr(ns, dest, str(folder / value))
    if isinstance(ns.hierarchy, list):
        ns.hierarchy = ns.hierarchy[0]        # a case is one input (checked when the manifest was read)
    ns.output, ns.quiet, ns.debug = str(out), True, args.debug
    return ns


def _a_file_or_missing(path: Path) -> bool:
    """Whether ``path`` (links followed) is a regular file, or nothing (a
    missing expected file is a case that fails, or that --update writes),
    or a folder (the case's run names it): a manifest names files, and
    opening a FIFO it names (an expected file, a case's input) waits for a
    writer for ever, a device may never end."""
    import stat

    try:
        mode = path.stat().st_mode
    except (OSError, ValueError):        # missing, a loop of links, a name too long: the case's run names it
        return True
    return stat.S_ISREG(mode) or stat.S_ISDIR(mode)


def _inside(folder: Path, value: str) -> bool:
    """Whether ``value`` (relative to ``folder``, links followed) names a
    file inside ``folder``."""
    return folder in (folder / value).resolve().parents


def run(args) -> int:
    import contextlib
    import dataclasses
    import importlib
    import io
    import sys
    import tempfile
    import time

    from fkcore.compare import compare
    from fkcore.errors import InputError
    from fkcore.files import inputs_read
    from fkcore.limits import LIMITS

    from . import commands, running

    if args.junit:
        from .output import plan

        plan([args.junit], [args.manifest])          # the report must not be written over the suite
    cases, defaults = load_manifest(args.manifest, getattr(args, "allow_outside", False))
    folder = Path(args.manifest).resolve().parent
    if args.junit:                                   # nor over a case's files: refused before any case runs
        plan([args.junit], [args.manifest, *(str(folder / f) for n, case in enumerate(cases, 1)
                                             for f in _case_files(case, n, args.manifest))])
    results = []
    args.verdict = exitcodes.DIFFERENT      # until every case has run: a closed pipe must not read as a pass
    limits_of_check = dataclasses.asdict(LIMITS)
    read_by_cases: set[str] = set()         # every file a case's command read: --update must not replace one
    with tempfile.TemporaryDirectory(prefix="fk-check-") as tmp:
        for number, case in enumerate(cases, 1):
            started = time.perf_counter()
            expected = folder / case["expected"]
            # named by number: a case's name is only a label
            out = Path(tmp) / f"case{number}{Path(case['expected']).suffix}"
            case_args = _case_namespace(case, number, args, folder, out)
            module = importlib.import_module(commands.COMMANDS[case["command"]][0], __package__)
            err = io.StringIO()
            try:
                with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                    code = running.run_command(module.run, case_args)
            finally:
                _restore_limits(LIMITS, limits_of_check)     # a case's --max-* holds for that case only
            read_by_cases.update(inputs_read())     # (the next case's run forgets them)
            if args.junit:
                _refuse_report_over_what_was_read(args.junit, number)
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
                    outcome = ("error", str(e))
            if outcome[0] == "fail" and args.update and code == 0:
                _update_expected(out, expected, args.manifest, cases, read_by_cases)
                outcome = ("updated", f"{case['expected']} rewritten ({outcome[1]})")
            results.append((case, outcome, time.perf_counter() - started))
            label = {"ok": "ok     ", "fail": "FAIL   ", "error": "ERROR  ", "updated": "UPDATED"}[outcome[0]]
            sys.stdout.write(f"{label} {case['name']}: {outcome[1]}\n")
    passed = sum(1 for _, o, _ in results if o[0] in ("ok", "updated"))
    failed = len(results) - passed
    updated = sum(1 for _, o, _ in results if o[0] == "updated")
    if any(o[0] == "error" for _, o, _ in results):
        args.verdict = exitcodes.BAD_INPUT if not passed and all(o[0] == "error" for _, o, _ in results) \
            else exitcodes.DIFFERENT
    else:
        args.verdict = exitcodes.OK if failed == 0 else exitcodes.DIFFERENT
    sys.stdout.write(f"{passed} passed, {failed} failed" + (f" ({updated} updated)" if updated else "") + "\n")
    if args.junit:
        _write_junit(args.junit, args.manifest, results)
    return args.verdict


def _refuse_report_over_what_was_read(junit, number: int) -> None:
    """The report may not replace a file case ``number`` read that its
    manifest does not name (a glTF's buffer, a USD layer): known only once
    the case has run, and forgotten when the next one starts, so checked
    after each case (the report was written over a .gltf's .bin)."""
    from fkcore.errors import InputError

    from .output import plan

    try:
        plan([junit])
    except InputError as err:
        raise InputError(f"{err.message} (case {number} read it)", err.source) from None


def _restore_limits(limits, values: dict) -> None:
    for field, value in values.items():
        setattr(limits, field, value)


def _update_expected(out: Path, expected: Path, manifest, cases, read_by_cases=()) -> None:
    """Write the case's output over its expected file, whole or not at all
    (through open_output). The comparison read the expected file, which
    made it an input; it is the one input --update may replace, so the
    record starts again from the manifest, the files its cases name and
    the files the cases run so far read (a hierarchy's mesh file, a glTF's
    buffer, a USD layer: one of those as an expected file is refused)."""
    import shutil

    from fkcore.files import forget_inputs, record_input

    from .output import open_output

    forget_inputs()
    folder = Path(manifest).resolve().parent
    record_input(manifest)
    for case in cases:
        for name in (case["input"], *case.get("args", [])):
            if (folder / name).resolve() != expected.resolve():
                record_input(folder / name)
    for name in read_by_cases:
        record_input(name)
    with open_output(str(expected)) as stream, open(out, "rb") as produced:
        shutil.copyfileobj(produced, stream)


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
