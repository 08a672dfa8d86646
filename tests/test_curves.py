"""`cassie-dash curves`: binned learning curves of metrics.csv files side by side."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cassie_dash.analysis.curves import binned, curve_table, load_curve
from cassie_dash.commands.analysis import curves_main


def write_metrics(path: Path, rows: list[dict[str, object]]) -> Path:
    cols = list(rows[0])
    lines = [",".join(cols)] + [",".join(str(r.get(c, "")) for c in cols) for r in rows]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def a_run(folder: Path, n: int = 40, per_it: int = 100_000, fall: float = 0.01) -> Path:
    rows = [
        {
            "iteration": i,
            "samples": i * per_it,
            "wall_s": 10.0 * i,
            "fall_rate": fall * i,
            "speed_max": "" if i < 10 else 1.5,
        }  # fmt: skip
        for i in range(1, n + 1)
    ]
    return write_metrics(folder / "metrics.csv", rows)


def test_binned_means_match_a_plain_loop() -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 10, 500)
    y = rng.normal(size=500)
    y[::7] = math.nan  # skipped, as empty cells are
    centres, means = binned(x, y, 0.75)
    want: dict[int, list[float]] = {}
    for xi, yi in zip(x, y, strict=True):
        if math.isfinite(yi):
            want.setdefault(int(xi // 0.75), []).append(yi)
    assert centres.tolist() == pytest.approx([(k + 0.5) * 0.75 for k in sorted(want)])
    assert means.tolist() == pytest.approx([sum(want[k]) / len(want[k]) for k in sorted(want)])
    with pytest.raises(ValueError, match="bin width=0"):
        binned(x, y, 0.0)


def test_table_means_rows_near_each_mark(tmp_path: Path) -> None:
    curve = load_curve(a_run(tmp_path / "runA"))
    assert curve.name == "runA" and math.isnan(curve.cols["speed_max"][0])
    rows = curve_table([curve], ["fall_rate", "speed_max"], [1.0, 0.5, 0.2], width=0.25)
    # samples 0.9M..1.1M: iterations 9, 10, 11; speed_max is empty at 9
    assert rows[0]["fall_rate"] == pytest.approx(0.10)
    assert rows[0]["speed_max"] == pytest.approx(1.5)
    assert math.isnan(rows[1]["speed_max"])  # logged only from iteration 10
    assert rows[2]["fall_rate"] == pytest.approx(0.02)  # 1, 2, 3: width / 2 either side of 0.2M


def test_curves_command_draws_and_reports(tmp_path: Path, capsys) -> None:
    a = a_run(tmp_path / "a")
    b = a_run(tmp_path / "b", n=20, fall=0.02)
    out = tmp_path / "figs" / "curves.png"
    argv = [f"first={a}", str(b.parent), "--cols", "fall_rate", "speed_max", "--out", str(out)]
    assert curves_main([*argv, "--marks", "1", "--bin", "0.25", "--json"]) == 0
    assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["rows"]
    assert [r["run"] for r in rows] == ["first", "b"]
    assert rows[1]["fall_rate"] == pytest.approx(0.20)
    assert curves_main([*argv, "--x", "hours", "--x-max", "0.05"]) == 0


def test_a_run_folder_with_an_equals_sign_is_a_path(tmp_path: Path, capsys) -> None:
    """runs/gamma=0.98 exists: taken whole (named after its folder), not as NAME=PATH; a name
    may still be given in front, and a spec that is neither is named in the error."""
    g = a_run(tmp_path / "gamma=0.98")
    out = tmp_path / "c.png"
    argv = [str(g.parent), str(g), f"g98={g.parent}", "--marks", "1", "--bin", "0.25"]
    assert curves_main([*argv, "--cols", "fall_rate", "--out", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["rows"]
    assert [r["run"] for r in rows] == ["gamma=0.98", "gamma=0.98", "g98"]
    missing = f"{tmp_path}/gamma=0.5"
    assert curves_main([missing, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{missing}: no such run folder or metrics.csv (nor '0.5' as NAME=PATH)" in err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--cols", "no_such_column"], "no_such_column"),
        (["--x", "minutes"], "minutes"),
        (["--bin", "-1"], "--bin -1"),
        (["--x-max", "0"], "--x-max 0"),
        (["--x-max", "inf"], "--x-max inf: must be a finite number > 0"),
        (["--bin", "inf"], "--bin inf: must be a finite number > 0"),
        (["--marks", "1", "nan"], "--marks nan: must be a finite x value"),
        (["--marks", "inf"], "--marks inf: must be a finite x value"),
        (["--x-max", "nan"], "--x-max nan: must be a finite number > 0"),
    ],
)
def test_curves_command_names_bad_input(tmp_path: Path, capsys, extra, message) -> None:
    run = a_run(tmp_path / "a")
    try:
        code = curves_main([str(run), "--out", str(tmp_path / "c.png"), *extra])
    except SystemExit as e:  # the flag parser's own refusal (a choice outside the allowed)
        code = e.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "c.png").exists()


def test_curves_command_refuses_a_folder_without_metrics(tmp_path: Path, capsys) -> None:
    (tmp_path / "empty").mkdir()
    assert curves_main([str(tmp_path / "empty"), "--out", str(tmp_path / "c.png")]) == 2
    assert "no metrics.csv" in capsys.readouterr().err
    bad = write_metrics(tmp_path / "other.csv", [{"speed": 1}])
    assert curves_main([str(bad), "--out", str(tmp_path / "c.png")]) == 2
    assert "not a training metrics.csv" in capsys.readouterr().err


def test_a_run_within_one_bin_is_drawn_as_a_dot(tmp_path: Path, monkeypatch) -> None:
    """A short run beside a long one has one bin: a line through one point would not show."""
    import cassie_dash.analysis.curves as C

    drawn = {}
    monkeypatch.setattr(C, "save_figure", lambda fig, path: drawn.update(fig=fig))
    long, short = (load_curve(a_run(tmp_path / k, n=n)) for k, n in (("long", 40), ("short", 2)))
    C.curves_figure(tmp_path / "c.png", [long, short], ["fall_rate"], width=0.5)
    lines = {ln.get_label(): ln for ln in drawn["fig"].axes[0].get_lines()}
    assert len(lines["short"].get_xdata()) == 1 and lines["short"].get_marker() == "o"
    assert lines["long"].get_marker() in ("", "None")
    # a long run cut by x_max to its first bin is a dot too
    C.curves_figure(tmp_path / "c.png", [long], ["fall_rate"], width=0.5, x_max=0.5)
    (cut,) = drawn["fig"].axes[0].get_lines()
    assert len(cut.get_xdata()) == 1 and cut.get_marker() == "o"
