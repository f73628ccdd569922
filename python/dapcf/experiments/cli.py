"""python -m dapcf.experiments {hover,circle,lemniscate,tunnels,ablation,all,faults,suite,noise,sweep}

The paper's experiments (§IV) as reproducible batches of simulated flights: hover beside a wall
at three heights, the circle and lemniscate tracking tests (MDNMPC alone vs MDNMPC + INDI), the
three tunnels (Table III) and the ablation (fixed speeds, no INDI, RotorPy's SE3 baseline).
--perception picks every flight's state estimate; --compare-realisation or --compare-perception
flies the same batch again with another plant or perception, side by side.
Trial i of every configuration flies with seed S + i; flights are lockstep and bit-reproducible,
so the numbers are the same on any number of workers or on a Dask cluster.

Writes, under --out: <experiment>.csv (one row per flight), results.md (our numbers beside the
paper's) and figures/<experiment>.png. --json prints one object (the batch keys) on stdout.
`suite` (generated tunnels of every family), `noise` (the planner's run-to-run noise beside the
speed policy's effect) and `sweep` (a grid of FlightParams values) have their own options:
`suite --help`, `noise --help`, `sweep --help`.
Exit status: 0 done, 2 bad input.
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Optional

from . import batches, report
from ..limits import shown
from .._core import ConfigError
from ..realisations import DEFAULT_REALISATION, profile_fields, profile_names
from .runner import Runner, default_workers
from ..fly import DEFAULT_PERCEPTION, PERCEPTION

PERCEPTIONS = tuple(PERCEPTION)

DEFAULT_TRIALS = 3
DEFAULT_OUT = "runs/experiments"   # a single experiment
DEFAULT_OUT_ALL = "docs"           # `all` regenerates docs/results.md and docs/figures/


NOTES = (
    "Set-ups: scenes in `configs/scenes/` (`wall-room`, `circle-room`, `lemniscate-room`); trajectories in "
    "`python/dapcf/experiments/trajectories.py` (quintic Hermite pieces of the analytic curves, C²).",
    "Circle boxes: the paper's \"0.6 m-high boxes, 0.15 m between box top and trajectory\" at a 0.85 m flight "
    "height only adds up for the vehicle's underside (0.10 m below its centre, the take-off height): box tops "
    "at 0.6 m, 0.25 m below the centre line; the side boxes stand 0.3 m outside the path.",
    "Tracking flights have no LiDAR with `ideal` perception (trajectory missions do not plan; the flight is "
    "bit-identical with it); with `realistic` perception they keep it, because the LIO odometry is computed from "
    "the scans.",
    "Hover and tracking errors are |p_true − p_ref| over the measured window (hover: after the first 2 s; "
    "circle: the laps after the climb; lemniscate: the laps). Failed flights count in the success columns; "
    "their errors are kept when the window has samples.",
    "SE3 baseline: `rotorpy.controllers.quadrotor_control.SE3Control` with RotorPy's default gains, our "
    "vehicle's parameters (`dapcf.bench.sim.rotorpy_params`), true state, 100 Hz, rotor speeds → thrusts "
    "k_η ω² clipped to the rotor limits, 10 physics steps per command in `dapcf._core.Simulator` with the "
    "world's `AerodynamicEffect` and a `CollisionChecker`; reference = the adaptive DAPCF flight's p/v/a "
    "(take-off to the end of the goal hover). Success = no collision, tunnel exit reached, within the goal "
    "tolerance at the end.",
    "Intervals: success rates with a 95 % Wilson score interval, means with a 95 % percentile bootstrap "
    "(2000 resamples, fixed seed) over the flights that did not fail; failed flights are counted beside the "
    "means, not in them. The odometry error and the degenerate time are means over every flight, failed ones "
    "included (a flight lost to odometry drift is what they are about).",
    "Reproducibility: the same build, seed and command give bit-identical flights (lockstep clock). The core "
    "is built for its machine (`DAPCF_NATIVE_ARCH`, `-march=native` by default), so another CPU or compiler "
    "gives other flights; compare across machines through the intervals, not the digits.",
)


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise UsageError(message)


def parse_sub(parse, argv: list, prog: str):
    """A sub-command's own arguments parsed, or None after its one-line error (exit status 2)."""
    try:
        return parse(argv)
    except UsageError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return None


PAPER_TUNNELS = ("straight", "sloped", "curved")


def paper_tunnels(text: str) -> list:
    """--tunnels: a comma-separated list of the paper tunnels."""
    out = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in out if t not in PAPER_TUNNELS]
    if bad or not out:
        raise UsageError(f"--tunnels: must name paper tunnels ({', '.join(PAPER_TUNNELS)}), got '{bad[0] if bad else ''}'")
    return out


def check_seed_and_workers(a: argparse.Namespace) -> None:
    if not (0 <= a.seed < 2**63 - 2**20):
        raise UsageError(f"--seed: must be in [0, 2^63), got {a.seed}")
    if a.workers is not None and a.workers < 1:
        raise UsageError(f"--workers: must be ≥ 1, got {a.workers}")


def fly_specs(specs: list, a: argparse.Namespace, prog: str, desc: str = "flights") -> Optional[list]:
    """The specs flown on --workers local processes; None after a one-line error."""
    try:
        with Runner(workers=a.workers, progress=not a.no_progress) as runner:
            return runner.run(specs, desc=desc)
    except OSError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return None


def out_dir(text: str) -> Path:
    """--out: a directory, or a path that does not exist yet."""
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: not a directory: {out}")
    return out


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = _Parser(prog="python -m dapcf.experiments", description=__doc__.split("\n\n")[0],
                 epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("experiment", choices=list(batches.EXPERIMENTS) + ["all", "faults", "suite", "noise", "sweep"],
                    help="which experiment(s); suite: generated tunnels (its options: suite --help); noise: the "
                         "planner's run-to-run noise (noise --help); sweep: a grid of parameter values (sweep --help)")
    ap.add_argument("--trials", type=int, default=DEFAULT_TRIALS, help=f"flights per configuration (default {DEFAULT_TRIALS})")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first trial (default 0)")
    ap.add_argument("--out", metavar="DIR", default=None,
                    help=f"output directory (default {DEFAULT_OUT_ALL} for all, else {DEFAULT_OUT})")
    ap.add_argument("--realisation", metavar="PROFILE", default=DEFAULT_REALISATION,
                    help="how the simulated plant differs from the vehicle file: a profile of "
                         f"configs/realisations.yaml ({', '.join(profile_names())}; default {DEFAULT_REALISATION})")
    ap.add_argument("--compare-realisation", metavar="PROFILE", default=None,
                    help="also fly the same batch (same seeds) with plants drawn from this profile, and put its key "
                         "figures beside the main ones (results.md section \"The plant\"; JSON key \"comparison\"; "
                         "CSV files <experiment>-PROFILE.csv)")
    ap.add_argument("--perception", choices=PERCEPTIONS, default=DEFAULT_PERCEPTION,
                    help="the state estimate of every flight (fly --perception; docs/perception.md): ideal "
                         "(16-line instantaneous scan, truth-plus-noise odometry, observer prediction; default) or "
                         "realistic (sweeping Livox Mid-360, LIO odometry model, error-state Kalman filter). Hover, "
                         "circle and lemniscate fly without the LiDAR when ideal (their missions do not plan); "
                         "realistic keeps it on for them, because the LIO odometry is computed from the scans")
    ap.add_argument("--compare-perception", metavar="SETTING", choices=PERCEPTIONS, default=None,
                    help="also fly the same batch (same seeds, same --realisation) with this perception, and put "
                         "its key figures beside the main ones (results.md section \"The perception\", with the "
                         "odometry error and the estimator's degenerate time; JSON key \"comparison\"; CSV files "
                         "<experiment>-SETTING.csv). Not with --compare-realisation: one comparison axis a batch")
    ap.add_argument("--json", action="store_true", help="print one JSON object with the results on stdout")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    ap.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask distributed scheduler instead")
    ap.add_argument("--hover-seconds", type=float, default=batches.HOVER_DURATION_S, metavar="S",
                    help=f"length of each hover (default {batches.HOVER_DURATION_S:g} s)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--report", metavar="FILE.html", help="also write the batch's web page: the results tables "
                    "and interactive figures (dapcf.report)")
    ap.add_argument("--classes", metavar="A,B", default=None,
                    help="faults: only these fault classes (comma-separated; default all)")
    a = ap.parse_args(argv)
    if a.experiment in ("suite", "noise", "sweep"):  # main() hands these to their own parsers
        raise UsageError(f"{a.experiment}: give it first, its own options after it "
                         f"(python -m dapcf.experiments {a.experiment} --help)")
    if a.classes is not None:
        from .faults import CLASSES
        if a.experiment != "faults":
            raise UsageError("--classes: only with the faults experiment")
        a.classes = [c.strip() for c in a.classes.split(",") if c.strip()]
        bad = [c for c in a.classes if c not in CLASSES]
        if bad or not a.classes:
            raise UsageError(f"--classes: must be among {', '.join(CLASSES)}, got {shown(','.join(bad))}")
    if a.report:
        from ..report import ReportError, check_out_path
        try:
            check_out_path(a.report, "--report")
        except ReportError as e:
            raise UsageError(str(e)) from None
    for opt, profile in (("--realisation", a.realisation), ("--compare-realisation", a.compare_realisation)):
        if profile is None:
            continue
        try:
            profile_fields(profile)
        except ConfigError as e:  # unknown or invalid profile
            raise UsageError(f"{opt}: {e}") from None
    if a.compare_realisation is not None and a.experiment == "faults":
        raise UsageError("--compare-realisation: not with the faults experiment (it flies one plant profile)")
    if a.compare_realisation == a.realisation:
        raise UsageError(f"--compare-realisation: the same profile as --realisation ({a.realisation!r})")
    if a.compare_perception is not None:
        if a.experiment == "faults":
            raise UsageError("--compare-perception: not with the faults experiment (it flies one perception)")
        if a.compare_realisation is not None:
            raise UsageError("--compare-perception and --compare-realisation exclude each other (one comparison "
                             "axis a batch; run the batch twice)")
        if a.compare_perception == a.perception:
            raise UsageError(f"--compare-perception: the same setting as --perception ({a.perception!r})")
    if a.experiment == "faults" and a.perception != DEFAULT_PERCEPTION:
        raise UsageError("--perception: not with the faults experiment (its flights set their own sensors)")
    if a.trials < 1:
        raise UsageError(f"--trials: must be ≥ 1, got {a.trials}")
    if not (0 <= a.seed < 2**63 - 2**20):
        raise UsageError(f"--seed: must be in [0, 2^63), got {a.seed}")
    if not (math.isfinite(a.hover_seconds) and 0.5 <= a.hover_seconds <= 50.0):
        raise UsageError(f"--hover-seconds: must be in [0.5, 50], got {a.hover_seconds}")
    if a.workers is not None and a.workers < 1:
        raise UsageError(f"--workers: must be ≥ 1, got {a.workers}")
    if a.workers is not None and a.scheduler:
        raise UsageError("--workers and --scheduler exclude each other")
    if a.out is None:
        a.out = DEFAULT_OUT_ALL if a.experiment == "all" else DEFAULT_OUT
    out = Path(a.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: not a directory: {out}")
    return a


def run_batch(names: list[str], trials: int, seed: int, runner: Runner,
              hover_s: float = batches.HOVER_DURATION_S, realisation: str = DEFAULT_REALISATION,
              perception: str = DEFAULT_PERCEPTION) -> dict:
    """Results per experiment name: the flights' result dicts, all experiments flown as one batch
    (shared flights once), then the second stage (SE3 baseline). Every flight draws its plant
    from the ``realisation`` profile and its seed, and flies with the ``perception`` setting."""
    specs = {n: (batches.SPECS[n](trials, seed, hover_s) if n == "hover" else batches.SPECS[n](trials, seed))
             for n in names}
    for n in names:
        for s in specs[n]:
            s["realisation"] = realisation
            s["perception"] = perception
    flat = [s for n in names for s in specs[n]]
    res = runner.run(flat, desc="flights")
    out, i = {}, 0
    for n in names:
        out[n] = res[i:i + len(specs[n])]
        i += len(specs[n])
    stage2 = {n: batches.STAGE2[n](specs[n], out[n]) for n in names if n in batches.STAGE2}
    flat2 = [s for n in stage2 for s in stage2[n]]
    if flat2:
        res2 = runner.run(flat2, desc="baseline")
        i = 0
        for n in stage2:
            out[n] = out[n] + res2[i:i + len(stage2[n])]
            i += len(stage2[n])
    return out


def _jsonable(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def comparison_axis(a: argparse.Namespace) -> Optional[tuple]:
    """(axis, primary, other) of the batch's second run, or None: the same seeds flown again
    with another plant profile or another perception setting."""
    if a.compare_realisation is not None:
        return "realisation", a.realisation, a.compare_realisation
    if a.compare_perception is not None:
        return "perception", a.perception, a.compare_perception
    return None


def write_outputs(names: list[str], results: dict, summaries: dict, out: Path, meta: dict,
                  comparison_results: Optional[dict] = None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    figs = {}
    for n in names:
        report.write_csv(out / f"{n}.csv", batches.rows(results[n]))
        if comparison_results is not None:  # the other setting names the file (profile and perception names differ)
            report.write_csv(out / f"{n}-{meta['comparison']['other']}.csv", batches.rows(comparison_results[n]))
        p = report.write_figures(n, results[n], summaries[n], out / "figures")
        if p is not None:
            figs[n] = report.relpath(p, out)
    (out / "results.md").write_text(report.markdown(summaries, meta, figs))
    return figs


def main(argv: Optional[list[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["suite"]:
        from .suite import main as suite_main

        return suite_main(argv[1:])
    if argv[:1] == ["noise"]:
        from .noise import main as noise_main

        return noise_main(argv[1:])
    if argv[:1] == ["sweep"]:
        from .sweep import main as sweep_main

        return sweep_main(argv[1:])
    try:
        a = parse_args(argv)
    except UsageError as e:
        print(f"dapcf.experiments: {e}", file=sys.stderr)
        return 2
    if a.experiment == "faults":
        return faults_main(a, argv)
    names = list(batches.EXPERIMENTS) if a.experiment == "all" else [a.experiment]
    runner = Runner(workers=a.workers, scheduler=a.scheduler, progress=not a.no_progress)
    start = time.perf_counter()
    cmp_results = None
    axis = comparison_axis(a)
    try:
        with runner:
            results = run_batch(names, a.trials, a.seed, runner, a.hover_seconds, a.realisation, a.perception)
            if axis is not None:
                other = {"realisation": a.realisation, "perception": a.perception, axis[0]: axis[2]}
                cmp_results = run_batch(names, a.trials, a.seed, runner, a.hover_seconds, **other)
    except OSError as e:
        print(f"dapcf.experiments: {e}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - start
    summaries = {n: batches.SUMMARIZE[n](results[n]) for n in names}
    comparison = None
    if cmp_results is not None:
        comparison = {"axis": axis[0], "primary": axis[1], "other": axis[2],
                      "summaries": {n: batches.SUMMARIZE[n](cmp_results[n]) for n in names}}
    meta = {"command": "python -m dapcf.experiments " + " ".join(shlex.quote(x) for x in argv),
            "trials": a.trials, "seed": a.seed, "realisation": a.realisation, "perception": a.perception,
            "wall_s": wall, **report.provenance(),
            "flights": sum(len(results[n]) + len((cmp_results or {}).get(n, [])) for n in names),
            "comparison": comparison,
            "runner": f"Dask scheduler {a.scheduler}" if a.scheduler else f"{runner.workers} local worker(s)",
            "hover_s": a.hover_seconds, "notes": NOTES}
    write_outputs(names, results, summaries, Path(a.out), meta, cmp_results)
    if a.report:
        from ..report import write_batch_report
        write_batch_report(a.report, names, results, summaries, meta)
    if a.json:
        js = {n: summaries[n]["json"] for n in names}
        out_js = dict(js if a.experiment == "all" else js[a.experiment])
        out_js["perception"] = a.perception
        if comparison is not None:
            # the axis's own key names the other setting ("realisation": "exact", "perception": "realistic")
            out_js["comparison"] = {"axis": comparison["axis"], "primary": comparison["primary"],
                                    comparison["axis"]: comparison["other"],
                                    **{n: comparison["summaries"][n]["json"] for n in names}}
        print(json.dumps(_jsonable(out_js)))
    else:
        print(f"dapcf.experiments: {meta['flights']} flights in {wall:.0f} s; wrote {Path(a.out) / 'results.md'}",
              file=sys.stderr)
    return 0


def faults_main(a: argparse.Namespace, argv: list) -> int:
    """The fault campaign: every class, --trials flights each (faults.py)."""
    from . import faults

    start = time.perf_counter()
    runner = Runner(workers=a.workers, scheduler=a.scheduler, progress=not a.no_progress,
                    task_fn=faults.run_fault_task)
    try:
        tasks = faults.specs(a.trials, a.seed, a.classes or faults.CLASSES)
        # Real-time link flights one at a time (their watchdogs need the cores); lockstep ones
        # on the workers.
        lock = [t for t in tasks if t["kind"] == "fault"]
        link = [t for t in tasks if t["kind"] == "link_fault"]
        with runner:
            results = runner.run(lock, desc="fault flights")
        # The link flights are real time (the same spec does not fly the same flight twice):
        # their flight logs are kept beside the table, one per flight.
        logs = Path(a.out) / "logs"
        if link:
            logs.mkdir(parents=True, exist_ok=True)
        results += [faults.run_link_fault(t, log=str(logs / f"{t['fault']}-seed{t['seed']}.mcap")) for t in link]
    except OSError as e:
        print(f"dapcf.experiments: {e}", file=sys.stderr)
        return 2
    summary = faults.summarize(results)
    command = "python -m dapcf.experiments " + " ".join(shlex.quote(x) for x in argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    report.write_csv(out / "faults.csv", [{**{k: v for k, v in r["spec"].items() if k != "faults"},
                                           **{k: v for k, v in r["metrics"].items()
                                              if k not in ("vehicle_events", "fault_events", "companion_events")}} for r in results])
    (out / "faults.md").write_text(faults.faults_markdown(summary, command))
    # The link flights' event records (the vehicle's, the companion's around the fault), for
    # telling what each flight hit and when.
    events = [{**r["spec"], **{k: r["metrics"][k] for k in ("vehicle_events", "fault_events", "companion_events")}}
              for r in results if r["spec"]["kind"] == "link_fault"]
    if events:
        (out / "faults-link-events.json").write_text(json.dumps(_jsonable(events), indent=1))
    if a.json:
        print(json.dumps(_jsonable(summary)))
    else:
        print(f"dapcf.experiments: {len(results)} fault flights in {time.perf_counter() - start:.0f} s; "
              f"wrote {out / 'faults.md'}", file=sys.stderr)
    return 0
