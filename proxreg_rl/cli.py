"""``proxreg-rl``: reproduce the seed's Figure 3 protocol, or redraw its figure from a CSV."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence

from proxreg._cli_util import nonneg_int, positive_int, positive_number
from proxreg_rl import systems as systems_mod
from proxreg_rl.learners import METHODS

__all__ = ["main"]

_DESCRIPTION = """\
Safe policy search with the seed's Mann and two-step iterations against PNAC on six
benchmark systems (Zhan, Bou Ammar, Taylor, Neural Computation 2017, Figure 3).

  proxreg-rl reproduce                         the full default protocol into ./proxreg-rl-results
  proxreg-rl reproduce --systems cartpole --iterations 100 --jobs 2 --out runs/cp
  proxreg-rl plot --results runs/cp/results.csv --out cp.png
"""


def _names(kind: str, valid: Sequence[str]):
    def parse(text: str) -> tuple[str, ...]:
        names = tuple(n.strip() for n in text.split(",") if n.strip())
        if text.strip() == "all":
            return tuple(valid)
        bad = [n for n in names if n not in valid]
        if bad or not names:
            raise argparse.ArgumentTypeError(
                f"unknown {kind} {', '.join(bad) or repr(text)}; valid: {', '.join(valid)} or all")
        return names
    return parse


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="proxreg-rl", description=_DESCRIPTION,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", metavar="{reproduce,plot}", parser_class=_Parser)
    sub.required = True
    r = sub.add_parser(
        "reproduce", help="run systems x methods x tasks and write results.csv and figure3.png",
        description="Run the protocol (seed defaults: 10 tasks, 1000 iterations, 50 trajectories "
                    "of 150 steps). Finished runs in --out are kept; re-running the same command "
                    "after an interruption continues where it stopped.")
    r.add_argument("--systems", type=_names("system", systems_mod.NAMES),
                   default=systems_mod.NAMES, metavar="LIST",
                   help="comma-separated systems or 'all' (default all: "
                        f"{','.join(systems_mod.NAMES)})")
    r.add_argument("--methods", type=_names("method", tuple(METHODS)), default=tuple(METHODS),
                   metavar="LIST",
                   help="comma-separated methods or 'all' (default mann,two_step,pnac)")
    r.add_argument("--tasks", type=positive_int, default=10, help="tasks per system (default 10)")
    r.add_argument("--iterations", type=positive_int, default=1000,
                   help="policy updates per run (default 1000)")
    r.add_argument("--trajectories", type=positive_int, default=50,
                   help="episodes per eNAC estimate (default 50)")
    r.add_argument("--horizon", type=positive_int, default=150,
                   help="steps per episode (default 150)")
    r.add_argument("--seed", type=nonneg_int, default=0, help="root seed (default 0)")
    r.add_argument("--out", default="proxreg-rl-results",
                   help="run store and output folder (default ./proxreg-rl-results)")
    r.add_argument("--jobs", type=positive_int, default=min(os.cpu_count() or 1, 6),
                   help="systems run in parallel (default: the number of cores, at most 6); "
                        "results do not depend on it")
    r.add_argument("--backend", choices=("loky", "threading", "dask"), default="loky",
                   help="joblib backend for --jobs > 1 (dask: a local dask.distributed cluster, "
                        "or DASK_SCHEDULER_ADDRESS)")
    r.add_argument("--projection", choices=("exact", "decomposition"), default="exact",
                   help="projection of Mann/two-step: proxreg's certified one (default) or the "
                        "seed's decomposition")
    r.add_argument("--step", choices=("unit", "kl", "raw"), default="unit",
                   help="normalisation of the eNAC step (default unit: w/||w||)")
    r.add_argument("--step-size", type=positive_number, default=0.1,
                   help="length of the normalised step (default 0.1)")
    r.add_argument("--reuse-gradient", action="store_true",
                   help="cheap two-step variant: reuse the eNAC estimate at theta for mu")
    r.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    pl = sub.add_parser("plot", help="redraw the Figure 3 PNG from a results CSV",
                        description="Redraw Figure 3 (mean and ±1 standard error over tasks) "
                                    "from a results.csv written by reproduce.")
    pl.add_argument("--results", required=True, help="results.csv to read")
    pl.add_argument("--out", required=True, help="PNG to write")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``proxreg-rl``; returns the exit status."""
    args = _parser().parse_args(argv)
    from proxreg_rl import experiment, plots

    try:
        if args.command == "plot":
            data = experiment.read_results(args.results)
            plots.figure3(data, args.out)
            print(f"wrote {args.out}")
            return 0
        protocol = experiment.Protocol(
            systems=args.systems, methods=args.methods, tasks=args.tasks,
            iterations=args.iterations, trajectories=args.trajectories, horizon=args.horizon,
            seed=args.seed, step=args.step, step_size=args.step_size,
            projection=args.projection, reuse_gradient=args.reuse_gradient)
        t0 = time.perf_counter()
        path = experiment.reproduce(protocol, args.out, jobs=args.jobs, backend=args.backend,
                                    progress=not args.no_progress,
                                    log=lambda msg: print(msg, file=sys.stderr))
        data = experiment.read_results(path)
        fig = plots.figure3(data, path.parent / "figure3.png")
        print(experiment.summary_table(data))
        print(f"wrote {path} and {fig} in {time.perf_counter() - t0:.1f} s")
        return 0
    except KeyboardInterrupt:
        print("proxreg-rl: interrupted; re-run the same command to continue", file=sys.stderr)
        return 130
    except (experiment.ProtocolError, OSError, ValueError, FloatingPointError) as exc:
        print(f"proxreg-rl: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
