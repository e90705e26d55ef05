"""CSV output: tidy rows, atomic replacement, reading many runs back."""

import numpy as np
import pandas as pd
import pytest

from vrmpo import results


def test_tidy_rows_and_cumulative_counts():
    metrics = {"return_mean": np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]),
               "steps": np.array([[5, 6, 7], [1, 1, 1]]), "trajectories": np.array([[2, 1, 1], [2, 3, 1]])}
    frame = results.tidy(metrics, {"seed": np.array([0, 1])}, {"env": "e"})
    assert frame.columns.tolist() == ["env", "seed", "iteration", "trajectories", "env_steps", "return_mean"]
    assert frame.trajectories.tolist() == [2, 3, 4, 2, 5, 6]
    assert frame.env_steps.tolist() == [5, 11, 18, 1, 2, 3]
    assert frame.seed.tolist() == [0, 0, 0, 1, 1, 1]


def test_write_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "metrics.csv"
    results.write_csv(pd.DataFrame({"a": [1, 2]}), path)
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.csv"]

    def explode(self, *args, **kwargs):
        args[0].write("a\n3\n")  # half a file, then the process fails
        raise OSError("disk full")

    monkeypatch.setattr(pd.DataFrame, "to_csv", explode)
    with pytest.raises(OSError):
        results.write_csv(pd.DataFrame({"a": [3, 4]}), path)
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.csv"]
    assert pd.read_csv(path).a.tolist() == [1, 2]


def test_read_runs_concatenates_every_csv(tmp_path):
    for i in range(3):
        results.write_csv(pd.DataFrame({"seed": [i]}), tmp_path / f"job{i}" / "metrics.csv")
    assert sorted(results.read_runs(tmp_path).seed) == [0, 1, 2]
    with pytest.raises(FileNotFoundError):
        results.read_runs(tmp_path / "none")


def test_write_text_replaces_the_file_whole_and_leaves_no_temporary(tmp_path):
    import os

    path = results.write_text(tmp_path / "sub" / "table.md", "old\n")
    assert results.write_text(path, "new\n") == path and path.read_text() == "new\n"
    assert os.stat(path).st_mode & 0o777 == 0o644  # readable by all, unlike mkstemp's 0600
    assert [p.name for p in path.parent.iterdir()] == ["table.md"]
