"""vrmpo-report: grid resampling, statistics over seeds, best-lr selection, tables, plot and CLI.

Synthetic runs with known answers: return = slope * iteration + offset[seed], with offsets
0, 1 and 5, so the across-seed mean is slope * iteration + 2 and its standard error is
std([0, 1, 5], ddof=1) / sqrt(3) = sqrt(7 / 3) at every iteration.
"""

import math
import re

import numpy as np
import pandas as pd
import pytest

from vrmpo import report
from vrmpo.results import write_csv

OFFSETS = {0: 0.0, 1: 1.0, 2: 5.0}
SE = math.sqrt(7 / 3)
F32 = {v: float(np.float32(v)) for v in (0.01, 0.1)}  # what a float32 lr reads back as
SLOPES = {(2.0, F32[0.01]): 1.0, (2.0, F32[0.1]): 2.0, (3.0, F32[0.01]): 3.0, (3.0, F32[0.1]): 0.5}


def runs(values, iterations=10, batch=1, seeds=OFFSETS, **config):
    """One run per seed: ``values(iteration) + offset`` at each iteration, ``batch`` trajectories each."""
    config = {"env": "short_corridor", "algo": "vrmpo", "p": 2.0, "lr": F32[0.01], "gamma": 1.0} | config
    it = np.arange(1, iterations + 1)
    return pd.concat([pd.DataFrame(config | {
        "seed": seed, "iteration": it, "trajectories": it * batch, "env_steps": it * batch * 7,
        "return_mean": values(it) + offset, "length_mean": 7.0}) for seed, offset in seeds.items()],
        ignore_index=True)


def grid_frame():
    """3 seeds x 2 p x 2 lr, linear in iteration."""
    return pd.concat([runs(lambda it, s=slope: s * it, p=p, lr=lr) for (p, lr), slope in SLOPES.items()],
                     ignore_index=True)


def row(table, **where):
    mask = np.logical_and.reduce([table[k] == v for k, v in where.items()])
    assert mask.sum() == 1, where
    return table[mask].iloc[0]


def test_config_columns_keep_the_canonical_order():
    frame = pd.DataFrame(columns=["seed", "lr", "env", "p", "return_mean", "algo"])
    assert report.config_columns(frame) == ["env", "algo", "p", "lr"]


def test_step_function_on_a_common_grid():
    small = runs(lambda it: 1.0 * it, iterations=20, seeds={0: 0.0}, algo="reinforce")
    big = runs(lambda it: 100.0 * it, iterations=3, batch=10, seeds={0: 0.0}, algo="vrmpo")
    grid = report.on_grid(pd.concat([small, big]), "return_mean", num_points=20)
    # From the smallest first x (1) to the largest x every run reaches (20, not big's 30).
    assert report.x_grid(pd.concat([small, big]), num_points=20).tolist() == list(range(1, 21))
    s, b = (grid[grid.algo == a] for a in ("reinforce", "vrmpo"))
    assert s.trajectories.tolist() == list(range(1, 21))
    assert s.return_mean.tolist() == [float(i) for i in range(1, 21)]
    # 10 trajectories per iteration: no value before x = 10, then held until the next batch.
    assert b.trajectories.tolist() == list(range(10, 21))
    assert b.return_mean.tolist() == [100.0] * 10 + [200.0]
    assert grid.columns.tolist() == ["env", "algo", "p", "lr", "gamma", "seed", "trajectories", "return_mean"]


def test_integer_grid_is_floored_and_float_grid_is_linspace():
    frame = runs(lambda it: 1.0 * it, iterations=5, seeds={0: 0.0})
    assert report.x_grid(frame, num_points=3).tolist() == [1, 3, 5]
    assert report.x_grid(frame, num_points=100).tolist() == [1, 2, 3, 4, 5]
    frame["trajectories"] = frame.trajectories / 2.0
    assert report.x_grid(frame, num_points=3).tolist() == [0.5, 1.5, 2.5]


def test_on_grid_refuses_a_run_read_twice():
    frame = runs(lambda it: 1.0 * it)
    with pytest.raises(ValueError, match="two metrics.csv"):
        report.on_grid(pd.concat([frame, frame]), "return_mean")


def test_curves_mean_and_standard_error():
    curve = report.curves(grid_frame(), "return_mean")
    point = row(curve, p=3.0, lr=F32[0.01], trajectories=5)
    by_hand = np.array([15.0, 16.0, 20.0])  # 3 * 5 + offsets
    assert point["mean"] == pytest.approx(17.0)
    assert point["se"] == pytest.approx(by_hand.std(ddof=1) / math.sqrt(3))
    assert point["se"] == pytest.approx(1.5275252, abs=1e-6)
    assert point["n"] == 3
    assert curve.columns.tolist() == ["env", "algo", "p", "lr", "gamma", "trajectories", "mean", "se", "n"]
    assert len(curve) == 4 * 10
    one_seed = report.curves(runs(lambda it: 1.0 * it, seeds={0: 0.0}), "return_mean")
    assert one_seed.se.tolist() == [0.0] * 10 and one_seed.n.tolist() == [1] * 10


def test_summary_final_window_max_average_and_auc():
    table = report.summary(grid_frame(), final_window=0.2)
    assert table.columns.tolist() == ["env", "algo", "p", "lr", "gamma", "seeds", "diverged", "final_mean",
                                      "final_se", "max_average", "max_average_se", "max_average_x",
                                      "auc_mean"]
    assert len(table) == 4
    r = row(table, p=2.0, lr=F32[0.1])  # slope 2
    assert (r.seeds, r.diverged) == (3, 0)
    assert r.final_mean == pytest.approx(2 * 9.5 + 2)  # iterations 9 and 10
    assert r.final_se == pytest.approx(SE)
    assert r.max_average == pytest.approx(2 * 10 + 2) and r.max_average_x == 10
    assert r.max_average_se == pytest.approx(SE)
    assert r.auc_mean == pytest.approx(2 * 5.5 + 2)
    assert row(report.summary(grid_frame(), final_window=0.25), p=2.0, lr=F32[0.1]).final_mean == \
        pytest.approx(2 * 9 + 2)  # ceil(2.5) = 3 iterations: 8, 9, 10
    assert row(report.summary(grid_frame(), final_window=1.0), p=2.0, lr=F32[0.1]).final_mean == \
        pytest.approx(2 * 5.5 + 2)


def test_final_window_is_not_widened_by_float_noise():
    # 0.55 * 100 = 55.00000000000001 in floats: still the last 55 iterations (46..100), not 56.
    table = report.summary(runs(lambda it: 1.0 * it, iterations=100, seeds={0: 0.0}), final_window=0.55)
    assert table.final_mean.tolist() == [73.0]


def test_max_average_picks_the_peak_of_the_mean_curve():
    peaked = runs(lambda it: -((it - 4.0) ** 2))
    r = report.summary(peaked).iloc[0]
    assert r.max_average == pytest.approx(2.0) and r.max_average_x == 4
    assert r.max_average_se == pytest.approx(SE)
    assert r.auc_mean == pytest.approx(2.0 - 10.5)  # mean of (it - 4)^2 over 1..10 is 10.5
    assert r.final_mean == pytest.approx(-36.0 + 2.0)  # last 10% = iteration 10


def test_max_average_only_where_every_seed_has_a_value():
    # env_steps differ between seeds: seed 1 starts at 30 with a huge first return that only it has.
    frame = runs(lambda it: 1.0 * it, iterations=3, seeds={0: 0.0, 1: 0.0})
    frame["env_steps"] = np.where(frame.seed == 0, frame.iteration * 10, frame.iteration * 10 + 20)
    frame.loc[(frame.seed == 1) & (frame.iteration == 1), "return_mean"] = 50.0
    frame.loc[frame.seed == 1, "return_mean"] -= 100.0
    r = report.summary(frame, x="env_steps").iloc[0]
    curve = report.curves(frame, "return_mean", x="env_steps")
    assert curve.n.min() == 1  # env_steps 10 to 29: seed 0 only
    assert r.max_average_x == 30  # from 30 on both seeds count
    assert r.max_average == pytest.approx((3 + (50 - 100)) / 2)


def test_diverged_runs_are_counted_and_left_out():
    clean = report.summary(grid_frame(), final_window=0.2)
    nan_run = runs(lambda it: np.where(it == 5, np.nan, 1000.0 * it), seeds={3: 0.0}, p=2.0, lr=F32[0.01])
    inf_run = runs(lambda it: np.where(it == 9, np.inf, 1000.0 * it), seeds={3: 0.0}, p=3.0, lr=F32[0.1])
    table = report.summary(pd.concat([grid_frame(), nan_run, inf_run]), final_window=0.2)
    for p, lr in [(2.0, F32[0.01]), (3.0, F32[0.1])]:
        r, expected = row(table, p=p, lr=lr), row(clean, p=p, lr=lr)
        assert (r.seeds, r.diverged) == (4, 1)
        stats = ["final_mean", "final_se", "max_average", "max_average_se", "max_average_x", "auc_mean"]
        assert r[stats].tolist() == pytest.approx(expected[stats].tolist())
    assert row(table, p=2.0, lr=F32[0.1]).diverged == 0


def test_a_run_with_status_diverged_is_left_out_and_listed_with_where_it_stopped(tmp_path, capsys, figures):
    """vrmpo-train ends a diverged run's rows early and marks them, while its values stay finite."""
    stopped = runs(lambda it: 1000.0 * it, iterations=4, seeds={3: 0.0}, p=3.0, lr=F32[0.1])
    frame = pd.concat([grid_frame().assign(status="ok"), stopped.assign(status="diverged")], ignore_index=True)
    table = report.summary(frame, final_window=0.2)
    r, expected = row(table, p=3.0, lr=F32[0.1]), row(report.summary(grid_frame(), final_window=0.2), p=3.0,
                                                       lr=F32[0.1])
    assert (r.seeds, r.diverged) == (4, 1) and r.final_mean == pytest.approx(expected.final_mean)
    gone = report.diverged(frame)
    assert gone[["p", "lr", "seed", "last_iteration"]].values.tolist() == [[3.0, F32[0.1], 3, 4]]
    write_csv(frame, tmp_path / "runs" / "metrics.csv")
    report.main([str(tmp_path / "runs"), "--final-window", "0.2"])
    assert (tmp_path / "runs" / "report" / "diverged.md").is_file()
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[-1].startswith("note: return_mean is the mean of one iteration's sampled returns")
    assert "1 diverged runs (left out above):" in out and lines[-2].split() == [
        "short_corridor", "vrmpo", "3", "0.1", "3", "4"]


def test_a_config_whose_every_run_diverged_has_nan_statistics():
    frame = pd.concat([grid_frame(), runs(lambda it: np.full(it.shape, np.nan), algo="mpo")])
    r = row(report.summary(frame), algo="mpo")
    assert (r.seeds, r.diverged) == (3, 3)
    assert r[["final_mean", "final_se", "max_average", "auc_mean"]].isna().all()


def test_best_picks_the_best_lr_for_each_p_and_ignores_nan():
    table = pd.DataFrame({"env": "e", "p": [2.0, 2.0, 2.0, 3.0, 3.0, 4.0],
                          "lr": [0.01, 0.1, 1.0, 0.01, 0.1, 0.1],
                          "final_mean": [1.0, 2.0, np.nan, 5.0, 4.0, np.nan]})
    chosen = report.best(table, over="lr")
    assert chosen[["p", "lr", "final_mean"]].values.tolist() == [[2.0, 0.1, 2.0], [3.0, 0.01, 5.0]]
    assert report.best(table, over="p")[["p", "lr"]].values.tolist() == [[3.0, 0.01], [3.0, 0.1]]
    from_summary = report.best(report.summary(grid_frame(), final_window=0.2))
    assert from_summary[["p", "lr"]].values.tolist() == [[2.0, F32[0.1]], [3.0, F32[0.01]]]
    assert from_summary.final_mean.tolist() == pytest.approx([21.0, 30.5])
    with pytest.raises(ValueError):
        report.best(table, over="step_size")


def test_write_tables(tmp_path):
    table = report.summary(grid_frame(), final_window=0.2)
    paths = report.write_tables(table, tmp_path / "out" / "summary")
    assert [p.name for p in paths] == ["summary.md", "summary.tex", "summary.csv"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [p.name for p in sorted(paths)]
    md = paths[0].read_text()
    assert re.search(r"\|\s+0\.01\s+\|", md)  # float32 lr 0.0099999998 printed as 0.01
    assert "0.0099999" not in md and "1.5275" in md and "30.5" in md
    tex = paths[1].read_text()
    assert tex.startswith("\\begin{tabular}") and "\\toprule" in tex and "final\\_mean" in tex
    assert pd.read_csv(paths[2]).final_mean.tolist() == pytest.approx([11.5, 21.0, 30.5, 6.75])


@pytest.fixture
def figures(monkeypatch):
    """Every Figure that report makes, to read the legend back."""
    made = []

    class Recording(report.Figure):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(report, "Figure", Recording)
    return made


def labels(figure):
    return [ax.get_legend_handles_labels()[1] for ax in figure.axes if ax.get_visible()]


def test_plot_curves(tmp_path, figures):
    two_envs = pd.concat([grid_frame(), grid_frame().assign(env="cartpole")])
    curve = report.curves(two_envs, "return_mean")
    path = report.plot_curves(curve, tmp_path / "curves.png")
    assert path.read_bytes().startswith(b"\x89PNG") and [p.name for p in tmp_path.iterdir()] == ["curves.png"]
    expected = ["p=2, lr=0.01", "p=2, lr=0.1", "p=3, lr=0.01", "p=3, lr=0.1"]
    assert labels(figures[0]) == [expected, expected]
    titles = [ax.get_title() for ax in figures[0].axes if ax.get_visible()]
    assert titles == ["env=cartpole", "env=short_corridor"]
    with pytest.raises(ValueError, match="tell the configs"):
        report.plot_curves(curve, tmp_path / "bad.png", hue=["p"])


def write_runs(root):
    """grid_frame as two runs directories, as two vrmpo-train calls write them."""
    frame = grid_frame()
    for p in (2.0, 3.0):
        write_csv(frame[frame.p == p], root / f"p{p:g}" / "metrics.csv")
    return root


def test_cli_writes_tables_and_plot(tmp_path, capsys, figures):
    root = write_runs(tmp_path / "runs")
    report.main([str(root), "--final-window", "0.2"])
    out_dir = root / "report"
    names = ["best.csv", "best.md", "best.tex", "curves.png", "summary.csv", "summary.md", "summary.tex"]
    assert sorted(p.name for p in out_dir.iterdir()) == names
    stdout = capsys.readouterr().out.splitlines()
    assert sorted(line.removeprefix(f"wrote {out_dir}/") for line in stdout[:7]) == names
    assert stdout[7].split() == ["env", "p", "lr", "seeds", "diverged", "final_mean", "final_se",
                                 "max_average", "max_average_se", "auc_mean"]
    assert stdout[8].split()[:6] == ["short_corridor", "2", "0.1", "3", "0", "21"]
    assert stdout[9].split()[:6] == ["short_corridor", "3", "0.01", "3", "0", "30.5"]
    summary_md = (out_dir / "summary.md").read_text()
    for number in ("11.5", "21", "30.5", "6.75", "1.5275", "22", "32", "7"):
        assert f" {number} " in summary_md
    best_md = (out_dir / "best.md").read_text()
    assert len(best_md.splitlines()) == 4 and " 30.5 " in best_md and " 11.5 " not in best_md
    for stem in ("summary", "best"):
        assert (out_dir / f"{stem}.tex").read_text().startswith("\\begin{tabular}")
    assert pd.read_csv(out_dir / "best.csv").lr.tolist() == pytest.approx([0.1, 0.01])
    assert (out_dir / "curves.png").stat().st_size > 1000
    assert labels(figures[0]) == [["p=2, lr=0.1", "p=3, lr=0.01"]]  # the best lr of each p


def test_cli_without_best_and_other_options(tmp_path, capsys, figures):
    root = write_runs(tmp_path / "runs")
    report.main([str(root), "--out", str(tmp_path / "elsewhere"), "--best-over", "none", "--x", "env_steps",
                 "--metric", "length_mean"])
    assert sorted(p.name for p in (tmp_path / "elsewhere").iterdir()) == [
        "curves.png", "summary.csv", "summary.md", "summary.tex"]
    assert not (root / "report").exists()
    assert len(labels(figures[0])[0]) == 4
    assert pd.read_csv(tmp_path / "elsewhere" / "summary.csv").final_mean.tolist() == [7.0] * 4
    assert "wrote" in capsys.readouterr().out


def test_help_describes_every_option(capsys):
    with pytest.raises(SystemExit) as exit_info:
        report.main(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: vrmpo-report [-h] [--version] [--out DIR] [--metric METRIC]")
    for option in ("RUNS_DIR", "--out", "--metric", "--x", "--final-window", "--best-over", "none",
                   "env_steps", "iteration", "summary.{md,tex,csv}", "curves.png"):
        assert option in text


@pytest.mark.parametrize("args, message", [
    (["{missing}"], "is not a directory"),
    (["{empty}"], "no metrics.csv under"),
    (["{root}", "--metric", "nope"], "no numeric column 'nope'"),
    (["{root}", "--metric", "algo"], "no numeric column 'algo'"),
    (["{root}", "--final-window", "0"], "--final-window must be in (0, 1]"),
    (["{root}", "--final-window", "1.5"], "--final-window must be in (0, 1]"),
    (["{root}", "--final-window", "-0.1"], "--final-window must be in (0, 1]"),
    (["{root}", "--final-window", "nan"], "--final-window must be in (0, 1]"),
    (["{root}", "--final-window", "abc"], "invalid float value"),
    (["{root}", "--x", "seconds"], "invalid choice"),
    (["{root}", "--best-over", "seed"], "invalid choice"),
    (["{twice}"], "two metrics.csv"),
    ([], "required: RUNS_DIR"),
])
def test_bad_input_is_one_line_and_status_2(tmp_path, capsys, args, message):
    root = write_runs(tmp_path / "runs")
    (tmp_path / "empty").mkdir()
    twice = write_runs(tmp_path / "twice" / "a").parent
    write_runs(twice / "b")
    dirs = {"root": root, "missing": tmp_path / "missing", "empty": tmp_path / "empty", "twice": twice}
    with pytest.raises(SystemExit) as exit_info:
        report.main([a.format(**dirs) for a in args])
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and captured.err.startswith("vrmpo-report: error: ")
    assert message in captured.err
    assert not any(path.name == "report" for path in tmp_path.rglob("*"))


def epoch_runs(algo: str, form: str, slope: float) -> pd.DataFrame:
    """An epoch-form run per seed, as vrmpo-train writes them: evaluation returns over env steps."""
    it = np.arange(1, 6)
    return pd.concat([pd.DataFrame({
        "env": "pendulum", "backend": "gymnax", "algo": algo, "form": form, "lr": F32[0.01], "gamma": 0.99,
        "seed": seed, "status": "ok", "epoch": it, "iteration": it * 10, "env_steps": it * 100,
        "train_return_mean": -1000.0, "eval_return_mean": slope * it + offset}) for seed, offset in OFFSETS.items()],
        ignore_index=True)


def test_defaults_follow_each_form_and_a_mixed_folder_is_reported_per_form(tmp_path, capsys, figures):
    """Epoch forms on eval_return_mean over env_steps, trajectory runs on value_exact where it exists; a folder
    holding both gets one report per form (their columns differ: one merged table would mix str and NaN)."""
    trajectory = runs(lambda it: it * 1.0, form="trajectory", estimator="recursive").assign(
        value_exact=lambda f: -f.iteration.astype(float))
    write_csv(trajectory, tmp_path / "runs" / "mpo" / "metrics.csv")
    write_csv(epoch_runs("td3", "deterministic", 2.0), tmp_path / "runs" / "td3" / "metrics.csv")
    write_csv(epoch_runs("ppo", "on_policy", 1.0), tmp_path / "runs" / "ppo" / "metrics.csv")
    report.main([str(tmp_path / "runs"), "--best-over", "none"])
    out = capsys.readouterr().out
    assert "trajectory-form runs (vrmpo): value_exact over trajectories" in out
    assert "epoch-form runs (ppo, td3): eval_return_mean over env_steps" in out
    epoch = pd.read_csv(tmp_path / "runs" / "report" / "epoch" / "summary.csv")
    assert epoch.set_index("algo").max_average.to_dict() == pytest.approx({"td3": 12.0, "ppo": 7.0})  # slope*5 + 2
    exact = pd.read_csv(tmp_path / "runs" / "report" / "trajectory" / "summary.csv")
    assert exact.max_average.tolist() == pytest.approx([-1.0]) and exact.final_mean.tolist() == pytest.approx([-10.0])
    assert "note:" not in out  # neither metric is a per-iteration sample mean
    report.main([str(tmp_path / "runs" / "td3")])  # one form: no per-form folders
    assert sorted(p.name for p in (tmp_path / "runs" / "td3" / "report").iterdir()) == [
        "curves.png", "summary.csv", "summary.md", "summary.tex"]
