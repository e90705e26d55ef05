"""scripts/sample_complexity.py: hitting counts, schedules and fits against hand-computed values,
and a tiny end-to-end run of the script."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

SCRIPTS = Path(__file__).parents[1] / "scripts"
sys.path.insert(0, str(SCRIPTS))
import sample_complexity as sc


def test_first_hit_counts_the_trajectories_spent_before_the_first_eps_stationary_iterate():
    frame = pd.DataFrame({"lr": 0.1, "seed": [0] * 4 + [1] * 4, "iteration": [1, 2, 3, 4] * 2,
                          "trajectories": [16, 20, 24, 40] * 2,
                          "grad_norm_exact": [2.0, 0.9, 0.4, 0.3, 2.0, 1.5, 1.2, 1.1]})
    hits = sc.first_hits(frame, 0.5)
    assert hits[(0.1, 0)] == 20.0  # theta_3 is the first with ||grad J|| <= 0.5; 16 + 4 trajectories made it
    assert np.isnan(hits[(0.1, 1)])  # never reached: censored
    assert sc.first_hits(frame, 5.0)[(0.1, 0)] == 0.0  # theta_0 already stationary


def test_schedules_follow_each_theorem():
    assert sc.schedule("mc", 2.0, 4, 16, 4) == ["algo.big_batch=16"]  # N r^2
    assert sc.schedule("one", 2.0, 4, 16, 4) == []  # MPO: one trajectory per iteration
    assert sc.schedule("recursive", 2.0, 4, 16, 4) == ["algo.big_batch=64", "algo.batch=8", "algo.inner_steps=8"]
    assert sc.schedule("svrpg", 8.0, 4, 16, 4) == ["algo.big_batch=1024", "algo.batch=64", "algo.inner_steps=16"]
    assert {sc.THEORY[e][2] for e in ("vrmpo", "hapg", "srvr_pg", "storm_pg")} == {"recursive"}
    assert sc.schedule("page", 2.0, 4, 16, 4) == ["algo.big_batch=64", "algo.batch=8", "algo.inner_steps=8",
                                                  "algo.estimator.refresh_prob=0.111111"]  # N2 / (N1 + N2)


def test_fit_recovers_a_known_exponent_and_drops_eps_most_seeds_missed():
    eps = [0.4, 0.2, 0.1, 0.05]
    rows = [{"eps": e, "seed": s, "n": 7.0 * e ** -3 * (1 + 0.1 * s)} for e in eps for s in range(6)]
    f = sc.fit(pd.DataFrame(rows), 200, np.random.default_rng(0))
    assert f["slope"] == pytest.approx(3.0, abs=1e-6) and f["eps_fitted"] == 4
    assert f["lo"] <= 3.0 + 1e-6 and f["hi"] >= 3.0 - 1e-6
    censored = [r | {"n": np.nan} if r["eps"] == 0.05 and r["seed"] < 4 else r for r in rows]
    f = sc.fit(pd.DataFrame(censored), 200, np.random.default_rng(0))
    assert f["eps_fitted"] == 3 and f["slope"] == pytest.approx(3.0, abs=1e-6)


@pytest.mark.slow
def test_script_end_to_end_writes_table_figures_and_resumes(tmp_path):
    out = tmp_path / "sc"
    cmd = [sys.executable, str(SCRIPTS / "sample_complexity.py"), "--env", "short_corridor", "--estimators",
           "reinforce", "mpo", "vrmpo", "--eps", "1.0", "0.7071", "--cap0", "200", "--lrs", "0.001", "0.01",
           "--seeds", "3", "--tune-seeds", "2", "--bootstrap", "50", "--out", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=900, check=False)
    assert res.returncode == 0, res.stderr[-3000:]
    hits = pd.read_csv(out / "hits.csv")
    assert len(hits) == 3 * 2 * 3 and set(hits.estimator) == {"reinforce", "mpo", "vrmpo"}
    assert (hits.n.dropna() >= 0).all() and (hits.n.dropna() <= hits.cap[hits.n.notna()]).all()
    assert sorted(p.name for p in (out / "runs").iterdir()) == [
        "mpo_all", "mpo_tune", "reinforce_0", "reinforce_1", "reinforce_tune", "vrmpo_0", "vrmpo_1", "vrmpo_tune"]
    vrmpo = pd.read_csv(out / "runs" / "vrmpo_1" / "metrics.csv")
    assert vrmpo.trajectories.max() <= 566 and set(vrmpo.seed) == {0, 1, 2}  # cap0 r^3 = 200 * 2^1.5
    assert "algo.big_batch=32" in (out / "runs" / "vrmpo_1" / "overrides.txt").read_text()  # 16 r^2
    table = (out / "table1.md").read_text().splitlines()
    assert len(table) == 2 + 3 and table[2].startswith("| reinforce | O(eps^-4)")
    assert (out / "sample_complexity.png").stat().st_size > 10_000 and (out / "variance.png").stat().st_size > 10_000
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert again.returncode == 0 and again.stdout.count(": kept") == 8
    assert pd.read_csv(out / "hits.csv").equals(hits)
    other = subprocess.run([*cmd, "--cap0", "300"], capture_output=True, text=True, timeout=300, check=False)
    assert other.returncode != 0 and "was made with" in other.stderr and "Traceback" not in other.stderr


def test_a_run_that_blows_up_or_goes_non_finite_is_unstable():
    frame = pd.DataFrame({"seed": [0, 0, 0, 1, 1, 1], "iteration": [3, 1, 2, 1, 2, 3],
                          "grad_norm_exact": [0.5, 2.0, 1.0, 2.0, 1.5, 0.2]})
    assert sc.stays_stable(frame)
    assert not sc.stays_stable(frame.assign(grad_norm_exact=[0.5, 2.0, 21.0, 2.0, 1.5, 0.2]))
    assert not sc.stays_stable(frame.assign(grad_norm_exact=[np.nan, 2.0, 1.0, 2.0, 1.5, 0.2]))


def test_a_bad_setting_is_one_line_naming_it(tmp_path):
    cmd = [sys.executable, str(SCRIPTS / "sample_complexity.py"), "--estimators", "reinforce", "--lrs", "-0.1",
           "--out", str(tmp_path / "bad")]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert res.stderr.strip() == "sample_complexity.py: error: reinforce_tune: sweep.lr[0] must be > 0.0, got -0.1"
    assert not (tmp_path / "bad" / "runs" / "reinforce_tune" / "metrics.csv").exists()
