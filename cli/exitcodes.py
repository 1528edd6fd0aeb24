"""Exit codes of ``fk``, listed in ``fk --help`` and the README."""

OK = 0            # done
DIFFERENT = 1     # a comparison found differences (as diff(1) does)
BAD_INPUT = 2     # bad usage or bad input: one line on stderr says what and where
INTERNAL = 3      # a bug in fk: please report it with the output of --debug

DESCRIPTIONS = (
    (OK, "done"),
    (DIFFERENT, "a comparison found differences"),
    (BAD_INPUT, "bad usage or bad input (one line on stderr names the file and the problem)"),
    (INTERNAL, "internal error, a bug in fk (run again with --debug for a traceback)"),
    ("128+n", "stopped by signal n (130: Ctrl-C, 143: SIGTERM); temporary files removed"),
)
