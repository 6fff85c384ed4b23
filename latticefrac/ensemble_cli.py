"""``latticefrac ensemble``: many runs of one scene on Dask, one table (``latticefrac.ensemble``).

    latticefrac ensemble double-edge-notched --seeds 0-99 --set min_distance=4 --workers 2 --out den
    latticefrac ensemble double-edge-notched --seeds 0-9 --set min_distance=4 \\
        --vary 'width,height,notch_depth=50,50,5;100,100,10;200,200,20' --plot --out size-effect
    latticefrac ensemble ... --scheduler tcp://host:8786     # a cluster of 'dask scheduler' / 'dask worker'

Writes OUT/ensemble.parquet, OUT/ensemble.csv, OUT/runs/*.json (``--record``: *.rrd too),
OUT/statistics.json and with ``--plot`` the figures. Re-running the command runs only what is
missing. Exit 0 when every run converged, 3 when a run failed or did not converge (its row holds why).
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Any

EXIT_NOT_CONVERGED = 3


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``ensemble`` command to ``subparsers`` (from ``ArgumentParser.add_subparsers``)."""
    p = subparsers.add_parser("ensemble", help="many runs of a scene (seeds, varied parameters) on Dask, one table")
    p.add_argument("scene", help="scene name (see 'latticefrac scenes') or a .toml scene file")
    p.add_argument("--seeds", metavar="RANGE", help="values of the scene's 'seed': 0-99 or 0,1,2 (one run each)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter in every run (repeatable)")
    p.add_argument(
        "--vary",
        action="append",
        metavar="K=V1,V2|K1,K2=A1,A2;B1,B2",
        help="runs for each value of K, or each ';'-separated group of K1,K2,... together (similar sizes); "
        "several --vary combine as a product (repeatable)",
    )
    p.add_argument("--workers", type=int, default=1, metavar="N", help="local Dask workers, 1 thread each (default 1)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this Dask cluster instead of a local one")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (resumed when it holds a table)")
    p.add_argument("--record", action="store_true", help="also write each run's Rerun recording, DIR/runs/*.rrd")
    p.add_argument("--plot", action="store_true", help="draw the load band, the peak histogram (and the size effect)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=main)
    return p


class _RunBar:
    """A rich progress bar over runs on standard error (plain lines when not a terminal)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self._bar: Any = None
        self._task: Any = None

    def __enter__(self) -> _RunBar:
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(
                TextColumn("runs"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.fields[status]}"),
                console=Console(stderr=True),
            )
            self._bar.start()
        return self

    def say(self, message: str) -> None:
        """A message line above the bar."""
        if self._bar is not None:
            self._bar.console.print(message, markup=False, highlight=False)

    def update(self, done: int, total: int, row: dict[str, Any]) -> None:
        """After each run: the count and the run's peak or error."""
        if self._bar is None:
            return
        if self._task is None:
            self._task = self._bar.add_task("runs", total=total, status="")
        peak = row.get("peak_load")
        status = f"error: {row['error'][:60]}" if row.get("error") else f"peak {peak:.4g} N" if peak is not None else ""
        self._bar.update(self._task, completed=done, status=f"seed {row.get('seed')}: {status}")

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.stop()


def main(args: argparse.Namespace) -> int:
    """Run ``latticefrac ensemble`` from parsed ``args``: 0, or 3 when a run failed or did not converge."""
    from pathlib import Path

    from latticefrac.ensemble import run_ensemble

    draw = None
    if args.plot:
        from latticefrac.viewers import viewer

        draw = viewer("ensemble")  # refused now, not after the runs, when no viewer is installed
    logging.getLogger("distributed").setLevel(logging.WARNING)
    with _RunBar(not args.quiet) as bar:
        result = run_ensemble(
            args.scene,
            seeds=args.seeds,
            sets=args.set,
            vary=args.vary,
            out=args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            record=args.record,
            progress=bar.update,
            say=bar.say,
        )
    stats = result.statistics
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr))
    if stats["n"]:
        cv = f", CV {stats['cv']:.3f}" if stats["cv"] is not None else ""
        say(f"peak load over {stats['n']} runs: mean {stats['mean']:.4g} N{cv}")
    say(f"wrote {result.table} ({len(result.rows)} rows), {Path(args.out) / 'statistics.json'}")
    if draw is not None:
        for path in draw(Path(args.out), result.rows, stats):
            say(f"wrote {path}")
    bad = [row for row in result.rows if not row.get("converged")]
    if bad:
        print(
            f"latticefrac: error: {len(bad)} of {len(result.rows)} runs failed or did not converge "
            f"(exit {EXIT_NOT_CONVERGED}; the table's error and converged columns say which)",
            file=sys.stderr,
        )
        return EXIT_NOT_CONVERGED
    return 0
