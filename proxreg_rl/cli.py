"""``proxreg-rl``: reproduce the seed's Figure 3 protocol, or redraw its figure from a CSV."""

from __future__ import annotations

import argparse
import os
import sys
import textwrap
import time
from collections.abc import Sequence
from pathlib import Path

from proxreg._cli_util import nonneg_int, positive_int, positive_number
from proxreg_rl import systems as systems_mod
from proxreg_rl.learners import METHODS, STEPS

__all__ = ["main"]

_DESCRIPTION = """\
Safe policy search with the seed's Mann and two-step iterations against PNAC on six
benchmark systems (Zhan, Bou Ammar, Taylor, Neural Computation 2017, Figure 3).

  proxreg-rl reproduce                         the full protocol into ./proxreg-rl-results
  proxreg-rl reproduce --systems cartpole --iterations 100 --jobs 2 --out runs/cp
  proxreg-rl reproduce --preset legacy-2026 --set cartpole.gamma=0.99 --out runs/g
  proxreg-rl reproduce --print-config > my.toml;  proxreg-rl reproduce --config my.toml
  proxreg-rl plot --results runs/cp/results.csv --out cp.pdf
  proxreg-rl sweep examples/sweep.toml --out runs/sweep --executor dask --jobs 4
"""

#: Figure formats ``plot --out`` accepts (by suffix).
PLOT_FORMATS = ("png", "pdf", "svg")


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


class _Formatter(argparse.HelpFormatter):
    """Help text wrapped at spaces only: a default or a name is never split mid-word."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        text = self._whitespace_matcher.sub(" ", text).strip()
        return textwrap.wrap(text, width, break_long_words=False, break_on_hyphens=False)

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        text = self._whitespace_matcher.sub(" ", text).strip()
        return textwrap.fill(text, width, initial_indent=indent, subsequent_indent=indent,
                             break_long_words=False, break_on_hyphens=False)


class _RawFormatter(_Formatter):
    """:class:`_Formatter` that keeps the description's own lines (the examples)."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return "".join(indent + line for line in text.splitlines(keepends=True))


class _Renamed(argparse.Action):
    """An option that was renamed: using it is an error naming the new spelling."""

    def __init__(self, option_strings, dest, new: str, **kwargs):
        self.new = new
        super().__init__(option_strings, dest, nargs="?", help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        parser.error(f"{option_string} was renamed {self.new} (how runs are executed: "
                     f"serial, loky, threading or dask); e.g. {self.new} loky --jobs 2")


def _legacy_default(name: str) -> str:
    from proxreg_rl.experiment.config import DEFAULT_PRESET, resolve

    value = getattr(resolve(DEFAULT_PRESET), name)
    if isinstance(value, tuple):
        return ", ".join(value)
    return str(value).lower() if isinstance(value, bool) else str(value)


def _parser() -> argparse.ArgumentParser:
    from proxreg_rl.experiment.config import DEFAULT_PRESET, PRESETS, SYSTEM_FIELDS

    p = _Parser(prog="proxreg-rl", description=_DESCRIPTION, formatter_class=_RawFormatter)
    sub = p.add_subparsers(dest="command", metavar="{reproduce,plot,sweep,report}",
                           parser_class=_Parser)
    sub.required = True
    presets = "; ".join(f"{name}: {pr.description}" for name, pr in PRESETS.items())
    r = sub.add_parser(
        "reproduce", help="run systems x methods x tasks and write results.csv and figure3.png",
        formatter_class=_Formatter,
        description="Run the protocol into a run store. The configuration is built from a "
                    "preset, then --config files, then --set, then the options below; the "
                    "resolved configuration is recorded in the store (config.toml), and a "
                    "store of another configuration is refused. Finished runs are kept: "
                    "re-running the same command after an interruption continues where it "
                    "stopped. results.csv and the figure always hold every run of the store, "
                    "so running a subset of systems, methods or tasks adds to it.")
    g = r.add_argument_group("configuration")
    g.add_argument("--preset", choices=tuple(PRESETS), default=None,
                   help=f"base settings (default {DEFAULT_PRESET}). {presets}")
    g.add_argument("--config", action="append", default=[], metavar="FILE.toml",
                   help="TOML file of settings over the preset (repeatable; the first may set "
                        "preset = \"...\"); a store's config.toml works")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="assign",
                   help="any setting, for every system (gamma=0.99) or one (cartpole.gamma=0.99);"
                        f" settings: {', '.join(SYSTEM_FIELDS)} and the options below")
    g.add_argument("--print-config", action="store_true",
                   help="print the resolved configuration as TOML and exit")
    g.add_argument("--systems", type=_names("system", systems_mod.NAMES), metavar="LIST",
                   help="comma-separated systems or 'all' (default all: "
                        f"{', '.join(systems_mod.NAMES)})")
    g.add_argument("--methods", type=_names("method", tuple(METHODS)), metavar="LIST",
                   help="comma-separated methods or 'all' (default all: mann, two_step, pnac)")
    for flag, kind, what in (
            ("--tasks", positive_int, "tasks per system"),
            ("--iterations", positive_int, "policy updates per run"),
            ("--trajectories", positive_int, "episodes per eNAC estimate"),
            ("--horizon", positive_int, "steps per episode"),
            ("--seed", nonneg_int, "root seed"),
            ("--gamma", float, "discount of psi and the returns"),
            ("--step-size", positive_number, "step length (unit), KL bound (kl) or rate (raw)"),
            ("--k-scale", positive_number, "multiplier of the constraint constant k"),
            ("--alpha", positive_number, "Mann / two-step averaging weight"),
            ("--beta", positive_number, "two-step's weight for mu"),
            ("--rho", positive_number, "Mann / two-step step multiplier")):
        name = flag[2:].replace("-", "_")
        g.add_argument(flag, type=kind, default=None,
                       help=f"{what} (default: the preset's; {DEFAULT_PRESET}: "
                            f"{_legacy_default(name)})")
    g.add_argument("--step", choices=STEPS, default=None,
                   help=f"step rule: unit (step_size w/||w||), kl (KL-bounded), raw "
                        f"(step_size w) (default: the preset's; {DEFAULT_PRESET}: "
                        f"{_legacy_default('step')})")
    g.add_argument("--projection", choices=("exact", "decomposition"), default=None,
                   help="projection of Mann/two-step: proxreg's certified one or the seed's "
                        f"decomposition (default {_legacy_default('projection')})")
    g.add_argument("--safeguard", action=argparse.BooleanOptionalAction, default=None,
                   help="re-project a Mann/two-step combination that cut through the ball "
                        f"(default {_legacy_default('safeguard')})")
    g.add_argument("--reuse-gradient", action=argparse.BooleanOptionalAction, default=None,
                   help="cheap two-step variant: reuse the eNAC estimate at theta for mu "
                        "(default false)")
    e = r.add_argument_group("execution (results do not depend on it)")
    e.add_argument("--out", default="proxreg-rl-results",
                   help="run store and output folder, created with its parents if missing "
                        "(default ./proxreg-rl-results)")
    _execution_options(
        e, executor="how units of work run: serial in this process, loky processes or threads "
                    "through joblib, or a local dask.distributed cluster (or "
                    "DASK_SCHEDULER_ADDRESS); auto: serial for --jobs 1, else loky",
        jobs="units of work run at once",
        runs_per_unit="runs of one system stepped together in one batched rollout (default: "
                      "all runs of a system)")
    e.add_argument("--backend", action=_Renamed, new="--executor")
    pl = sub.add_parser("plot", help="redraw the Figure 3 figure from a results CSV",
                        formatter_class=_Formatter,
                        description="Redraw Figure 3 (mean and ±1 standard error over tasks) "
                                    "from a results.csv written by reproduce.")
    pl.add_argument("--results", required=True,
                    help="results.csv to read (references.csv beside it adds the reference "
                         "lines)")
    pl.add_argument("--column", choices=("reward", "learner_reward"), default="reward",
                    help="reward (no penalty) or learner_reward (PNAC with its penalty) "
                         "(default reward)")
    pl.add_argument("--out", required=True,
                    help="figure to write; the format follows the suffix "
                         f"({', '.join(PLOT_FORMATS)}); a missing parent folder is created")
    _sweep_parser(sub)
    rp = sub.add_parser("report", help="print Markdown tables of a results CSV",
                        formatter_class=_Formatter,
                        description="Print the per-method table, the reference rewards "
                                    "(references.csv beside the results) and the verdict on "
                                    "the seed's claim with paired statistics, as Markdown.")
    rp.add_argument("--results", required=True, help="results.csv to read")
    return p


def _execution_options(group, *, executor: str, jobs: str, runs_per_unit: str) -> None:
    """Add --executor, --jobs, --runs-per-unit, --no-progress and --scheduler to ``group``."""
    group.add_argument("--executor", choices=("auto", "serial", "loky", "threading", "dask"),
                       default="auto", help=f"{executor} (default auto)")
    group.add_argument("--jobs", type=positive_int, default=min(os.cpu_count() or 1, 6),
                       help=f"{jobs} (default: the number of cores, at most 6)")
    group.add_argument("--runs-per-unit", type=positive_int, default=None, help=runs_per_unit)
    group.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    group.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on a dask.distributed cluster: a scheduler address "
                            "(tcp://host:8786) or 'local' (a local cluster of --jobs worker "
                            "processes); implies --executor dask")


def _sweep_parser(sub) -> None:
    s = sub.add_parser(
        "sweep", help="run a grid of settings x seeds x systems x methods x tasks",
        formatter_class=_Formatter,
        description="Run the sweep file CONFIG.toml (seeds = [...]; [base]: the protocol "
                    "every setting starts from; [grid]: lists of values of any setting, "
                    "crossed; [[settings]]: explicit settings) into a sweep store, and write "
                    "results.csv (one row per setting, seed, system, method, task, "
                    "iteration, with the swept settings as columns), timings.csv, "
                    "summary.csv, paired.csv and summary.md (final reward per method, and "
                    "paired comparisons of the methods over the (seed, task) replicates) and "
                    "sweep.png. Re-running the same command continues an interrupted sweep; "
                    "a store of another sweep is refused unless --merge.")
    s.add_argument("config", metavar="CONFIG.toml", help="the sweep file")
    s.add_argument("--out", default=None,
                   help="sweep store, created with its parents if missing (default "
                        "./<CONFIG>-sweep)")
    s.add_argument("--merge", action="store_true",
                   help="add this sweep's settings to a store that holds another sweep; "
                        "results and summary then hold every setting of the store")
    _execution_options(
        s, executor="how units of work run: serial, loky processes, threads, or Dask (one run "
                    "per future; a local cluster of --jobs workers unless --scheduler); auto: "
                    "serial for --jobs 1, else loky",
        jobs="units of work run at once, or local Dask workers",
        runs_per_unit="runs of one setting, seed and system per unit of work (default: all "
                      "of them; 1 with Dask)")
    s.add_argument("--print-plan", action="store_true",
                   help="print the settings and the number of runs, and exit")


def _executor(args: argparse.Namespace):
    """Return the executor of ``--executor``, ``--jobs`` and ``--scheduler``."""
    if args.scheduler is None:
        return args.executor
    if args.executor not in ("auto", "dask"):
        raise ValueError(f"--scheduler runs on Dask; it cannot be combined with --executor "
                         f"{args.executor}")
    from proxreg_rl.experiment.dask_executor import DaskExecutor

    return DaskExecutor(args.jobs, scheduler=args.scheduler)


def _sweep(args: argparse.Namespace, log) -> int:
    from proxreg_rl.experiment import sweep as sweep_mod

    sw = sweep_mod.load_sweep(args.config)
    if args.print_plan:
        print(f"{len(sw.settings)} settings x {len(sw.seeds)} seeds x {len(sw.systems)} "
              f"systems x {len(sw.methods)} methods x {sw.tasks} tasks = {len(sw.runs())} runs")
        for s in sw.settings:
            print(f"  {s.label()}")
        return 0
    out = Path(args.out) if args.out else Path(f"{Path(args.config).stem}-sweep")
    t0 = time.perf_counter()
    path = sweep_mod.run_sweep(sw, out, executor=_executor(args), jobs=args.jobs,
                               runs_per_unit=args.runs_per_unit, merge=args.merge,
                               progress=not args.no_progress, log=log)
    print((out / "summary.md").read_text(), end="")
    print(f"wrote {path}, {out / 'summary.md'} and {out / 'sweep.png'} in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


_FLAG_FIELDS = ("systems", "methods", "tasks", "iterations", "trajectories", "horizon", "seed",
                "gamma", "step_size", "k_scale", "alpha", "beta", "rho", "step", "projection",
                "safeguard", "reuse_gradient")


def protocol_from_args(args: argparse.Namespace):
    """Resolve the :class:`~proxreg_rl.experiment.config.Protocol` of parsed arguments."""
    from proxreg_rl.experiment.config import parse_assignment, resolve

    overrides = dict(parse_assignment(a) for a in args.assign)
    for name in _FLAG_FIELDS:
        value = getattr(args, name)
        if value is not None:
            overrides[name] = value
    return resolve(preset=args.preset, files=args.config, overrides=overrides)


def _plot_path(text: str) -> Path:
    path = Path(text)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in PLOT_FORMATS:
        raise ValueError(f"--out {text}: unknown figure format {path.suffix or '(no suffix)'!r}; "
                         f"use one of {', '.join('.' + f for f in PLOT_FORMATS)}")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``proxreg-rl``; returns the exit status."""
    args = _parser().parse_args(argv)
    from proxreg_rl import experiment, plots

    def log(msg: str) -> None:
        print(msg, file=sys.stderr)

    try:
        if args.command == "plot":
            out = _plot_path(args.out)
            data = experiment.read_results(args.results)
            if not out.parent.exists():
                log(f"created the folder {out.parent}")
            refs = plots.read_references(Path(args.results).with_name("references.csv"))
            plots.figure3(data, out, references=refs, column=args.column)
            print(f"wrote {out}")
            return 0
        if args.command == "sweep":
            return _sweep(args, log)
        if args.command == "report":
            from proxreg_rl.experiment.analysis import markdown_report

            data = experiment.read_results(args.results)
            refs = plots.read_references(Path(args.results).with_name("references.csv"))
            print(markdown_report(data, refs))
            return 0
        protocol = protocol_from_args(args)
        if args.print_config:
            sys.stdout.write(protocol.to_toml(header="proxreg-rl reproduce configuration"))
            return 0
        t0 = time.perf_counter()
        path = experiment.reproduce(protocol, args.out, executor=_executor(args), jobs=args.jobs,
                                    runs_per_unit=args.runs_per_unit,
                                    progress=not args.no_progress, log=log)
        data = experiment.read_results(path)
        refs = plots.read_references(path.parent / "references.csv")
        fig = plots.figure3(data, path.parent / "figure3.png", references=refs)
        fig2 = plots.figure3(data, path.parent / "figure3_penalised.png", references=refs,
                             column="learner_reward")
        from proxreg_rl.experiment.analysis import verdict_table

        print(experiment.summary_table(data))
        print()
        print(verdict_table(data, refs))
        print(f"wrote {path}, {fig} and {fig2} in {time.perf_counter() - t0:.1f} s")
        return 0
    except KeyboardInterrupt:
        print("proxreg-rl: interrupted; re-run the same command to continue", file=sys.stderr)
        return 130
    except (experiment.ProtocolError, OSError, ValueError, FloatingPointError) as exc:
        print(f"proxreg-rl: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
