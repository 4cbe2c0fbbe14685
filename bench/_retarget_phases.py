"""One ``retarget`` run of a file, timed stage by stage, for ``bench/retarget_speed.py``.

    python bench/_retarget_phases.py SOURCE OUT

runs ``retarget SOURCE -o OUT`` (``retarget.cli.main``, its printout discarded) in this process
and prints one JSON object: the wall seconds of each stage. ``import``: from this script's
first line until the libraries and modules of the run are loaded (NumPy, Pinocchio and placo,
which the run loads on first use, are loaded first so that this holds them all); ``read``: the
reader (``read_motion``); ``scale``: calibration and scaling (``build_targets``); ``solve``: the
IK (``MarkerIK.solve``); ``report``: the quality report (``assess``, which records
``software_versions()``); ``write``: the output file; ``other``: the rest of the run (options,
marker set, gate, printing). The bench adds the interpreter's start-up, which this process
cannot see.
"""

import time

STARTED = time.perf_counter()

import contextlib  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

import numpy  # noqa: E402, F401
import pinocchio  # noqa: E402, F401
import placo  # noqa: E402, F401

import retarget.cli  # noqa: E402
import retarget.ik  # noqa: E402
import retarget.pipeline  # noqa: E402

STAGES = {"read": (retarget.pipeline, "read_motion"), "scale": (retarget.pipeline, "build_targets"),
          "solve": (retarget.ik.MarkerIK, "solve"), "report": (retarget.pipeline, "assess"),
          "write": (retarget.cli, "write_output")}


def timed(seconds: dict[str, float], stage: str, function):
    def run(*args, **kwargs):
        started = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            seconds[stage] += time.perf_counter() - started
    return run


def main() -> None:
    seconds = {"import": time.perf_counter() - STARTED, **dict.fromkeys(STAGES, 0.0)}
    for stage, (owner, name) in STAGES.items():
        setattr(owner, name, timed(seconds, stage, getattr(owner, name)))
    started = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        status = retarget.cli.main([sys.argv[1], "-o", sys.argv[2]])
    if status != 0:
        sys.exit(f"retarget exited with {status}")
    run = time.perf_counter() - started
    seconds["other"] = run - sum(seconds[stage] for stage in STAGES)
    seconds["process"] = time.perf_counter() - STARTED
    print(json.dumps(seconds))


if __name__ == "__main__":
    main()
