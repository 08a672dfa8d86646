"""`cassie-dash search` (gait-parameter search), `cassie-dash mechanics` (vs human running) and
`cassie-dash curves` (learning curves of training runs).

search and mechanics take the policy through `--policy`, or as an object through the Python API
(`search_main(argv, policy=...)`, `mechanics_main(argv, policy=...)`), which tests use.
Bad input prints `error: ...` and exits 2.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from cassie_dash.analysis.curves import DEFAULT_COLUMNS
from cassie_dash.analysis.mechanics import MechanicsConfig
from cassie_dash.analysis.search import SearchConfig
from cassie_dash.cli import command, emit_json
from cassie_dash.io import check_out

DEFAULT_SEARCH_DIR = "runs/search"
"""Where `search` writes and `mechanics` looks for search results by default."""


@dataclass
class SearchArgs:
    """Grid search of (swing ratio, stride frequency) per speed; top 5; cubic schedule fit."""

    policy: str = "policies/run"
    """Policy folder, policy.pt or training checkpoint (e.g. runs/train-run/latest.pt)."""
    out: str = DEFAULT_SEARCH_DIR
    """Output folder: grid.csv, top5.csv, schedule.json, table.json, schedule.png."""
    quick: bool = False
    """Test-sized search: 2 speeds, 3 x 3 grid, 10 settling + 10 cost steps (overrides those)."""
    json: bool = False
    """Print one JSON object (paths, fitted coefficients) as the last line."""
    ray_address: str | None = None
    """Spread the chunks over a Ray cluster ('auto', 'ray://host:port', or 'local')."""
    search: Annotated[SearchConfig, tyro.conf.OmitArgPrefixes] = field(default_factory=SearchConfig)
    """Search settings."""


@dataclass
class MechanicsArgs:
    """Running mechanics per speed and a figure like the paper's: rows `hand` (hand-tuned
    schedule), `optimized` (the search's top-5 gaits averaged), `fitted` (its cubic schedule)
    and `human` (published human running data)."""

    policy: str = "policies/run"
    """Policy folder, policy.pt or training checkpoint."""
    schedule: str | None = None
    """Fitted schedule JSON (default: runs/search/schedule.json, else the shipped optimized)."""
    top5: str | None = None
    """Search top5.csv whose combinations are averaged per speed (default: runs/search/top5.csv,
    else the shipped policies/search_top5.csv)."""
    out: str = "runs/mechanics"
    """Output folder: mechanics.csv, mechanics.png (finished chunks of `max_worlds` worlds wait
    in .mechanics_chunks until then: an interrupted study resumes when rerun)."""
    quick: bool = False
    """Test-sized study: 2 speeds, 10 settling + 14 analysed steps (overrides those)."""
    json: bool = False
    """Print one JSON object (paths, per-speed numbers) as the last line."""
    ray_address: str | None = None
    """Spread the chunks over a Ray cluster."""
    mechanics: Annotated[MechanicsConfig, tyro.conf.OmitArgPrefixes] = field(
        default_factory=MechanicsConfig
    )
    """Study settings."""


def load_policy(path: str) -> Any:
    """Policy.load with a clear error when the path is missing."""
    from cassie_dash.learn.policy import Policy

    if not Path(path).exists():
        raise ValueError(
            f"policy {path!r} not found: export a trained policy there or pass "
            "--policy PATH (a policy folder or a checkpoint such as runs/train-run/latest.pt)"
        )
    try:
        return Policy.load(path)
    except FileNotFoundError as e:
        raise ValueError(str(e)) from e


def _fail(e: Exception) -> int:
    print(f"error: {e}", file=sys.stderr)
    return 2


def search_main(argv: list[str], prog: str = "cassie-dash search", policy: Any = None) -> int:
    """Parse, run the search, print a summary (and JSON); returns the exit code."""
    from cassie_dash.analysis.search import run_search, wider_than_trained
    from cassie_dash.learn.interface import policy_record

    try:
        args = tyro.cli(SearchArgs, args=argv, prog=prog)
        cfg = args.search
        if args.quick:
            q = SearchConfig.quick()
            keep = ("speed_min", "speed_max", "speed_step", "ratio_points", "freq_points")
            keep += ("settle_min", "settle_max", "window")
            cfg = replace(cfg, **{k: getattr(q, k) for k in keep})
        check_out(args.out, "dir")
        fitted_on = None  # a policy object passed in has no file to record
        if policy is None:
            policy = load_policy(args.policy)
            fitted_on = policy_record(args.policy)
        for w in wider_than_trained(policy, cfg):
            print(f"note: {w} (--{w.split(':')[0].replace('_', '-')} narrows it)")
        res = run_search(policy, cfg, args.out, True, args.ray_address, fitted_on)
    except (ValueError, ImportError) as e:
        return _fail(e)
    t = res.table
    alive = 1.0 - float(t["fell"].mean())
    print(f"{len(t['speed'])} combinations, {alive:.0%} did not fall; outputs in {args.out}")
    sched = res.schedule
    if sched is None:
        print("no schedule fitted: fewer than 2 speeds had a combination that did not fall")
    else:
        print(f"ratio(v) coefficients {[round(c, 5) for c in sched.ratio_coef]}")
        print(f"freq(v) coefficients  {[round(c, 5) for c in sched.freq_coef]}")
    if args.json:
        emit_json(
            {
                "paths": res.paths,
                "ratio_coef": list(sched.ratio_coef) if sched else None,
                "freq_coef": list(sched.freq_coef) if sched else None,
                "speed_range": list(sched.speed_range) if sched else None,
                "combinations": len(t["speed"]),
                "fell_fraction": round(1.0 - alive, 4),
            }
        )
    return 0


def _find(given: str | None, defaults: tuple[str, ...], what: str) -> Path | None:
    """The given path (which must exist), else the first existing default, else None."""
    if given is not None:
        if not Path(given).is_file():
            raise ValueError(f"{what} {given!r}: file not found")
        return Path(given)
    return next((Path(p) for p in defaults if Path(p).is_file()), None)


def load_inputs(args: MechanicsArgs) -> tuple[Any, dict | None, list[str]]:
    """(fitted schedule or None, top-5 columns or None, notes on what was used)."""

    from cassie_dash.analysis.figures import read_table
    from cassie_dash.gait.schedule import Polynomial, fitted_on
    from cassie_dash.learn.interface import measured_on_other

    notes = []
    sched_path = _find(
        args.schedule,
        (f"{DEFAULT_SEARCH_DIR}/schedule.json", "policies/schedule_optimized.json"),
        "schedule",
    )
    fitted = None
    if sched_path is not None:
        fitted = Polynomial.load(sched_path)
        notes.append(f"fitted schedule: {sched_path}")
        other = measured_on_other(fitted_on(str(sched_path)), args.policy, str(sched_path))
        notes += [other] if other else []
    top_path = _find(
        args.top5, (f"{DEFAULT_SEARCH_DIR}/top5.csv", "policies/search_top5.csv"), "top5"
    )
    top5 = read_table(top_path, ("speed", "ratio", "freq")) if top_path else None
    if top_path:
        notes.append(f"top-5 combinations: {top_path}")
    if fitted is None and top5 is None:
        notes.append("no search results found: the optimized column is empty")
    return fitted, top5, notes


def mechanics_main(argv: list[str], prog: str = "cassie-dash mechanics", policy: Any = None) -> int:
    """Parse, run the mechanics study, print a summary (and JSON); returns the exit code."""
    from cassie_dash.analysis.mechanics import METRICS, run_mechanics
    from cassie_dash.learn.interface import weights_sha256

    try:
        args = tyro.cli(MechanicsArgs, args=argv, prog=prog)
        cfg = args.mechanics
        if args.quick:
            q = MechanicsConfig.quick()
            keep = ("speed_min", "speed_max", "speed_step", "settle", "ramp", "window")
            cfg = replace(cfg, **{k: getattr(q, k) for k in keep})
        check_out(args.out, "dir")
        fitted, top5, notes = load_inputs(args)
        policy_id = None  # a policy object passed in has no file to key a resume by
        if policy is None:
            policy, policy_id = load_policy(args.policy), weights_sha256(args.policy)
        res = run_mechanics(policy, cfg, args.out, fitted, top5, True, args.ray_address, policy_id)
    except (ValueError, ImportError) as e:
        return _fail(e)
    for n in notes:
        print(n)
    t = res["table"]
    print(f"outputs: {res['paths']['csv']}, {res['paths']['figure']}")
    robot = [i for i, s in enumerate(t["schedule"]) if s != "human"]
    for i in robot:
        print(
            f"{t['schedule'][i]:>9} {t['speed'][i]:4.2f} m/s  contact {t['contact_time'][i]:.3f} s"
            f"  GRF_eff {t['grf_eff'][i]:.2f}  top saturating {t['top_saturating'][i] or '-'}"
        )
    if args.json:
        cols = ("schedule", "speed", "n_worlds", "n_fallen", *METRICS, "top_saturating")
        rows = [{c: _plain(t[c][i]) for c in cols} for i in robot]
        emit_json({"paths": res["paths"], "notes": notes, "rows": rows})
    return 0


def _plain(v: Any) -> Any:
    """JSON-safe scalar (NaN -> None)."""
    v = v.item() if hasattr(v, "item") else v
    return None if isinstance(v, float) and v != v else v


@command("search", "gait-parameter search: scores, top 5, the optimized schedule")
def search_cmd(argv: list[str], prog: str) -> int:
    return search_main(argv, prog)


@command("mechanics", "running mechanics vs human running, with a figure")
def mechanics_cmd(argv: list[str], prog: str) -> int:
    return mechanics_main(argv, prog)


@dataclass
class CurvesArgs:
    """Learning curves of training runs side by side: one panel per metrics.csv column, one
    line per run, binned means along samples, iterations or wall-clock hours."""

    runs: tyro.conf.Positional[list[str]]
    """Runs: a run folder or its metrics.csv, each optionally as NAME=PATH (the legend label;
    default: the folder's name). A path that exists is taken whole, '=' and all
    (runs/gamma=0.98)."""
    cols: list[str] = field(default_factory=lambda: list(DEFAULT_COLUMNS))
    """metrics.csv columns to draw, one panel each."""
    x: Literal["samples", "iteration", "hours"] = "samples"
    """x axis: samples [M], PPO iterations, or wall-clock hours."""
    bin: float | None = None
    """Bin width in the x axis' unit (M samples, iterations, hours); default: 1/100 of the
    longest run."""
    x_max: float | None = None
    """Draw the x axis up to this value (e.g. 70 to compare runs over their first 70M
    samples); default: the longest run."""
    marks: list[float] = field(default_factory=list)
    """Also print each run's means at these x values (within half a bin), e.g. 10 20 40."""
    out: str = "runs/curves.png"
    """Output figure (PNG)."""
    json: bool = False
    """Print one JSON object (the figure's path, the marks' rows) as the last line."""


def run_spec(spec: str) -> tuple[str | None, str]:
    """A `curves` run argument -> (legend name or None for the folder's name, path): the whole
    argument where it exists as a path (a folder such as runs/gamma=0.98), else NAME=PATH split
    at the first '='."""
    name, sep, path = spec.partition("=")
    if Path(spec).exists() or not sep:
        return None, spec
    if not Path(path).exists():
        raise ValueError(f"{spec}: no such run folder or metrics.csv (nor {path!r} as NAME=PATH)")
    return name or None, path


def curves_main(argv: list[str], prog: str = "cassie-dash curves") -> int:
    """Parse, draw the curves, print the table at the marks (and JSON); returns the exit code."""
    from cassie_dash.analysis.curves import curve_table, curves_figure, load_curve

    try:
        args = tyro.cli(CurvesArgs, args=argv, prog=prog)
        if not args.runs:
            raise ValueError("no runs given: pass run folders or metrics.csv files")
        for flag, v in (("--bin", args.bin), ("--x-max", args.x_max)):
            if v is not None and not 0 < v < math.inf:  # also NaN
                raise ValueError(f"{flag} {v}: must be a finite number > 0")
        bad = [m for m in args.marks if not math.isfinite(m)]
        if bad:
            raise ValueError(f"--marks {bad[0]}: must be a finite x value")
        check_out(args.out, "file")
        curves = [load_curve(path, name) for name, path in map(run_spec, args.runs)]
        curves_figure(args.out, curves, args.cols, args.x, args.bin, args.x_max)
        rows = curve_table(curves, args.cols, args.marks, args.x, args.bin, args.x_max)
    except ValueError as e:
        return _fail(e)
    print(f"figure: {args.out}")
    if rows:
        print(" ".join(f"{c[:14]:>14}" for c in (args.x, "run", *args.cols)))
        for r in rows:
            print(" ".join(f"{_cell_text(r[c]):>14}" for c in (args.x, "run", *args.cols)))
    if args.json:
        emit_json(
            {"figure": args.out, "rows": [{k: _plain(v) for k, v in r.items()} for r in rows]}
        )
    return 0


def _cell_text(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)[:14]


@command("curves", "learning curves of training runs side by side (metrics.csv), a figure")
def curves_cmd(argv: list[str], prog: str) -> int:
    return curves_main(argv, prog)
