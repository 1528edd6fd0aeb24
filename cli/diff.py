"""Compare two outputs of fk: joint tables, meshes or images.

Tables (.csv, .tsv, .json, .jsonl, .parquet from fk pose) are compared row
by row by frame and joint, every numeric column both share: equal when
|a - b| <= atol + rtol * |b| everywhere (defaults: atol 1e-9, rtol 1e-9),
whatever formats the two are in. Meshes
(.glb, .gltf, .obj, .ply, .stl, .usd*) vertex by vertex, after checking the
vertex and face counts. Images (.png, ...) pixel by pixel as OpenImageIO's
idiff does: a pixel fails above --threshold (default 2/255), and at most
--fail-fraction of them may fail (default 0).

Exit codes: 0 equal within tolerance, 1 different, 2 bad input. The report
names the worst frames and joints (or vertices, or pixel); --json prints it
for machines.

examples:
  fk diff expected.csv actual.csv
  fk diff a.csv b.csv --atol 1e-6 --json | jq .worst
  fk diff golden.png new.png --threshold 0.01 --fail-fraction 0.001
"""

from __future__ import annotations

from . import exitcodes


def add_arguments(parser) -> None:
    from fkcore.compare import DEFAULT_ATOL, DEFAULT_RTOL

    parser.add_argument("first", metavar="A", help="the output to check: a joint table, a mesh or an image")
    parser.add_argument("second", metavar="B", help="what it should be (the expected file), of the same kind")
    parser.add_argument("--atol", type=float, default=DEFAULT_ATOL, help=f"absolute tolerance (default {DEFAULT_ATOL:g})")
    parser.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help=f"relative tolerance (default {DEFAULT_RTOL:g})")
    parser.add_argument("--threshold", type=float, default=2.0 / 255,
                        help="images: a pixel fails above this difference in any channel (default 2/255)")
    parser.add_argument("--fail-fraction", type=float, default=0.0,
                        help="images: the fraction of pixels allowed to fail (default 0)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args) -> int:
    import sys

    from fkcore.compare import compare

    from . import common

    # (a NaN tolerance would let every comparison pass)
    for option, value in (("--atol", args.atol), ("--rtol", args.rtol), ("--threshold", args.threshold)):
        common.check_number(value, option, minimum=0.0)
    common.check_number(args.fail_fraction, "--fail-fraction", minimum=0.0, maximum=1.0)
    result = compare(args.first, args.second, atol=args.atol, rtol=args.rtol, pixel_threshold=args.threshold,
                     fail_fraction=args.fail_fraction)
    args.verdict = exitcodes.OK if result.equal else exitcodes.DIFFERENT         # stands even if the reader of the report goes away
    if args.json:
        import orjson

        sys.stdout.buffer.write(orjson.dumps({"a": args.first, "b": args.second, **result.as_dict()},
                                             option=orjson.OPT_INDENT_2) + b"\n")
    else:
        sys.stdout.write(result.summary + "\n")
        if not result.equal:
            for w in result.worst:
                sys.stdout.write("  " + ", ".join(f"{k} {v!r}" if isinstance(v, str) else f"{k} {v:g}"
                                                   for k, v in w.items()) + "\n")
    return args.verdict
