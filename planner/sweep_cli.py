"""``hoap2-sweep SPEC.toml``: a learning sweep (motions × seeds × settings × robots), each cell
one ``hoap2-learn`` job, on the batch engine.

    hoap2-sweep examples/sweeps/seeds.toml --out seeds-out            # on a local Ray
    hoap2-sweep spec.toml --out o --engine pool --workers 2           # a process pool
    hoap2-sweep spec.toml --out o --engine ray --address HOST:6379    # join a Ray cluster
    hoap2-sweep spec.toml --out o                                      # again: resumes

Writes OUT/cells/<cell>/ (each cell's hoap2-learn outputs, its checkpoint and cell.json) and the
aggregate OUT/sweep.csv, sweep.json and sweep.html, rewritten after every cell; prints the table
at the end. A rerun skips the finished cells and resumes the others from their checkpoints;
Ctrl-C or SIGTERM stops, keeping what is done. The spec's schema: README.md, "Sweeps".
Exit status: 0 when every cell ran (the table says which learned to step: success), 1 when a
cell failed or timed out, or on a bad spec, 2 on a usage error, 130 when interrupted.
"""

from __future__ import annotations

import os

# One thread per cell: the cells share the cores (the engine sets it in its workers too).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import signal
import sys
from collections.abc import Sequence

from hoap2_description.exceptions import Hoap2Error
from hoap2_description.exitcodes import ExitCode


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hoap2-sweep", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="\n".join(__doc__.split("\n")[2:]))
    parser.add_argument("spec", help="the sweep spec, a TOML file")
    parser.add_argument("--out", default=None,
                        help="output directory (default: sweep-NAME, NAME the spec's name)")
    parser.add_argument("--engine", choices=("ray", "pool", "serial"), default="ray",
                        help="where the cells run: a local Ray (or --address's cluster), a "
                             "process pool, or one after another in this process (default ray)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="cells at once (default: this machine's cores)")
    parser.add_argument("--address", default=None,
                        help="a Ray cluster's address to join (--engine ray; default: start "
                             "one on this machine)")
    parser.add_argument("--timeout", type=float, default=None, metavar="S",
                        help="s, a cell still running after this fails as timed out "
                             "(default: no limit)")
    parser.add_argument("--restart", action="store_true",
                        help="start every cell over (default: skip finished cells, resume "
                             "the others)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.workers < 1:
        _parser().error(f"--workers {args.workers}: expected at least 1")
    if args.address is not None and args.engine != "ray":
        _parser().error("--address joins a Ray cluster: it needs --engine ray")
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _sweep(args)
    except KeyboardInterrupt:
        print("hoap2-sweep: interrupted; the same command skips the finished cells and "
              "resumes the others", file=sys.stderr)
        return ExitCode.INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)


def _sweep(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hoap2_description.fileio import software_versions_line
    from planner.sweep import format_sweep, load_spec, run_sweep

    try:
        spec = load_spec(args.spec)
    except Hoap2Error as exc:
        print(f"hoap2-sweep: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    out = args.out or f"sweep-{spec.name}"
    print(software_versions_line(), flush=True)
    bar = tqdm(total=len(spec.cells), desc=f"sweep {spec.name}", unit="cell",
               disable=args.quiet)

    def ended(row: dict) -> None:
        bar.update()
        verdict = ("success" if row["success"] else f"exit {row['exit_status']}"
                   if row["status"] == "ok" else f"{row['status']}: {row['message']}")
        bar.write(f"{row['cell']}: {verdict}")

    try:
        outcome = run_sweep(spec, out, engine=args.engine, workers=args.workers,
                            address=args.address, timeout_s=args.timeout,
                            restart=args.restart, on_result=ended)
    except Hoap2Error as exc:
        print(f"hoap2-sweep: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    finally:
        bar.close()
    print(format_sweep(outcome.rows))
    succeeded = sum(r["success"] for r in outcome.rows)
    print(f"{len(outcome.rows)} cells ({len(outcome.skipped)} finished before, skipped): "
          f"{succeeded} stepped without falling, {len(outcome.errored)} failed; "
          + ", ".join(str(path) for path in outcome.files.values()))
    return ExitCode.ERROR if outcome.errored else ExitCode.SUCCESS


if __name__ == "__main__":
    sys.exit(main())
