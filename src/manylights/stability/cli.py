"""``manylights stability``: the stability table and the summation chart.

Runs every degenerate-but-valid case (``manylights.stability.cases``) against every
registered method (:func:`manylights.methods.names`; brute force in its float32/float64,
specialized/general and compensated/naive builds) and writes, to ``--out``:

* ``stability.md`` — the table case × method → max rel. error, NaN/Inf, verdict;
* ``stability.json`` — every row, with notes, warnings and timings;
* ``summation.png`` — float32 rel-RMSE against light count (1e2..1e6) for naive,
  compensated and float64 summation.

Every file is written to a temporary name and renamed, so Ctrl-C leaves no half file.
A progress bar (stderr) counts the runs; stdout gets a short summary (runs per verdict, the
FAIL rows, the documented limits reached), the files have the rest.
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
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar on stderr (default: on a terminal)",
    )


#: Rows of one kind the summary lists before it says "... and N more".
SUMMARY_ROWS = 8


def summary_lines(result: dict) -> list[str]:
    """The short summary printed to stdout: runs per verdict, then the FAIL and limit rows."""
    rows = result["rows"]
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
    per = ", ".join(f"{n} {v}" for v, n in sorted(counts.items(), key=lambda kv: -kv[1]))
    lines = [f"stability: {len(rows)} runs in {result['seconds']:.0f} s: {per}"]
    for verdict, title in (("FAIL", "FAIL"), ("limit", "documented limits reached")):
        picked = [r for r in rows if r["verdict"] == verdict]
        if not picked:
            continue
        lines.append(f"{title} ({len(picked)}):")
        for r in picked[:SUMMARY_ROWS]:
            err = r.get("max_rel_error")
            err = "" if err is None else f" (max rel. error {err:.1e})"
            lines.append(f"  {r['case']} × {r['variant']}{err}: {r['note']}")
        if len(picked) > SUMMARY_ROWS:
            lines.append(f"  ... and {len(picked) - SUMMARY_ROWS} more (see stability.md)")
    return lines


def run(args: argparse.Namespace) -> int:
    """Run the suite, write the report, print the table; 1 if any row is FAIL."""
    from ..conventions import check_choice
    from ..methods import names
    from ..progress import progress_bar
    from .cases import CASES
    from .report import write_report
    from .run import run_suite, variants
    from .summation import COUNTS, plot_summation, summation_errors

    for m in args.method or ():
        check_choice("method", m, names())
    n_cases = len(CASES) if args.case is None else len({c.name for c in CASES} & set(args.case))
    total = n_cases * len(variants(args.method))
    bar = progress_bar(args.progress, total, long=True, unit="run", desc="stability")

    def log(line: str) -> None:  # called once per row, as it is done
        if bar is not None:
            bar.update(1)
        if args.verbose:
            (bar.write if bar is not None else print)(line, file=sys.stderr)

    try:
        result = run_suite(quick=args.quick, cases=args.case, methods=args.method, log=log)
    finally:
        if bar is not None:
            bar.close()
    summation = None
    out = Path(args.out)
    if not args.no_chart:
        counts = tuple(n for n in COUNTS if not args.quick or n <= 100_000)
        summation = summation_errors(counts)
        plot_summation(summation, out / "summation.png")
    paths = write_report(out, result, summation)
    print("\n".join(summary_lines(result)))
    written = [*paths, *([] if summation is None else [out / "summation.png"])]
    print("wrote " + ", ".join(str(p) for p in written))
    fails = sum(r["verdict"] == "FAIL" for r in result["rows"])
    if fails:
        print(f"{fails} FAIL rows (see 'Failures')", file=sys.stderr)
    return 1 if fails else 0
