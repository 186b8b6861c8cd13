"""``manylights stability``: the stability table and the summation chart.

Runs every degenerate-but-valid case (``manylights.stability.cases``) against every
registered method (:func:`manylights.methods.names`; brute force in its float32/float64,
specialized/general and compensated/naive builds) and writes, to ``--out``:

* ``stability.md`` — the table case × method → max rel. error, NaN/Inf, verdict;
* ``stability.json`` — every row, with notes, warnings and timings;
* ``summation.png`` — float32 rel-RMSE against light count (1e2..1e6) for naive,
  compensated and float64 summation.

Every file is written to a temporary name and renamed, so Ctrl-C leaves no half file.
Exit status: 0 when no row is FAIL, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "stability suite: where each method stops being right (table + summation chart)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``stability`` options to ``parser``."""
    parser.add_argument("--out", default="out/stability", help="output folder")
    parser.add_argument(
        "--quick", action="store_true", help="smaller cases and light counts up to 1e5 (for CI)"
    )
    parser.add_argument(
        "--case", action="append", metavar="NAME", help="run only this case (repeatable)"
    )
    parser.add_argument(
        "--method", action="append", metavar="NAME", help="run only this method (repeatable)"
    )
    parser.add_argument("--no-chart", action="store_true", help="skip the summation chart")
    parser.add_argument("--verbose", action="store_true", help="print each row as it is done")


def run(args: argparse.Namespace) -> int:
    """Run the suite, write the report, print the table; 1 if any row is FAIL."""
    from ..conventions import check_choice
    from ..methods import names
    from .report import to_markdown, write_report
    from .run import run_suite
    from .summation import COUNTS, plot_summation, summation_errors

    for m in args.method or ():
        check_choice("method", m, names())
    log = (lambda s: print(s, file=sys.stderr)) if args.verbose else None
    result = run_suite(quick=args.quick, cases=args.case, methods=args.method, log=log)
    summation = None
    out = Path(args.out)
    if not args.no_chart:
        counts = tuple(n for n in COUNTS if not args.quick or n <= 100_000)
        summation = summation_errors(counts)
        plot_summation(summation, out / "summation.png")
    paths = write_report(out, result, summation)
    print(to_markdown(result, summation))
    written = [*paths, *([] if summation is None else [out / "summation.png"])]
    print("wrote " + ", ".join(str(p) for p in written))
    fails = sum(r["verdict"] == "FAIL" for r in result["rows"])
    if fails:
        print(f"{fails} FAIL rows (see 'Failures')", file=sys.stderr)
    return 1 if fails else 0
