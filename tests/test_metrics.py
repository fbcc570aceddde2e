import numpy as np
import pytest

from navkit.simulator import MOVE_FORWARD, STOP, Agent
from navkit.errors import NavkitError
from navkit.grid import GridSpec
from navkit.metrics import bootstrap_ci, episode_metrics, summarize


def test_success_requires_stop():
    m = episode_metrics(called_stop=False, d0=3.0, path_length=3.0, d_final=0.0)
    assert m["success"] == 0.0 and m["spl"] == 0.0
    assert m["softspl"] == pytest.approx(1.0)


def test_success_distance_is_strict():
    near = episode_metrics(called_stop=True, d0=5.0, path_length=6.0, d_final=0.19)
    far = episode_metrics(called_stop=True, d0=5.0, path_length=6.0, d_final=0.21)
    assert near["success"] == 1.0 and far["success"] == 0.0
    assert near["spl"] == pytest.approx(5.0 / 6.0)
    assert near["softspl"] == pytest.approx((1 - 0.19 / 5.0) * 5.0 / 6.0)
    assert far["spl"] == 0.0
    assert far["softspl"] == pytest.approx((1 - 0.21 / 5.0) * 5.0 / 6.0)
    assert episode_metrics(called_stop=True, d0=5.0, path_length=6.0, d_final=0.2)["success"] == 0.0


def test_path_shorter_than_d0_clamps():
    # L < d0 (the agent stopped early and short): efficiency is d0 / max(d0, L) = 1.
    m = episode_metrics(called_stop=True, d0=4.0, path_length=3.0, d_final=1.0)
    assert m["success"] == 0.0 and m["spl"] == 0.0
    assert m["softspl"] == pytest.approx(0.75)
    m = episode_metrics(called_stop=True, d0=4.0, path_length=3.95, d_final=0.1)
    assert m["spl"] == 1.0
    assert m["softspl"] == pytest.approx(1 - 0.1 / 4.0)


def test_softspl_floor_and_unreachable():
    # Ending farther than d0 from the goal floors soft success at 0.
    assert episode_metrics(called_stop=False, d0=2.0, path_length=5.0, d_final=3.0)["softspl"] == 0.0
    assert episode_metrics(called_stop=True, d0=2.0, path_length=5.0, d_final=np.inf) == \
        {"success": 0.0, "spl": 0.0, "softspl": 0.0}


def test_never_stopping_agent_from_a_trajectory():
    # Walk an Agent straight towards the goal 3 m ahead for 10 steps and never STOP:
    # L = 2.5, d = 0.5, so softspl = (1 - 0.5 / 3) * 3 / 3 and success 0.
    nav = np.ones((80, 40), bool)
    grid = GridSpec(0.0, 0.0, 0.05, 80, 40)
    agent = Agent(nav, grid, [1.0, 0.0, 3.5], 0.0)
    goal = np.array([1.0, 0.0, 0.5])
    path_length = 0.0
    for _ in range(10):
        before = agent.position
        agent.step(MOVE_FORWARD)
        path_length += np.linalg.norm(agent.position - before)
    d_final = np.linalg.norm(agent.position - goal)
    m = episode_metrics(called_stop=False, d0=3.0, path_length=path_length, d_final=d_final)
    assert path_length == pytest.approx(2.5) and d_final == pytest.approx(0.5)
    assert m["success"] == 0.0 and m["spl"] == 0.0
    assert m["softspl"] == pytest.approx(1 - 0.5 / 3.0)
    # Two more steps reach the goal and the agent calls STOP there. Charged with an extra
    # 0.6 m of detour (L = 3.6), SPL = SoftSPL = 3 / 3.6.
    agent.step(MOVE_FORWARD)
    agent.step(MOVE_FORWARD)
    path_length += 0.5
    agent.step(STOP)
    d_final = np.linalg.norm(agent.position - goal)
    m = episode_metrics(called_stop=True, d0=3.0, path_length=path_length + 0.6, d_final=d_final)
    assert m["success"] == 1.0
    assert m["spl"] == pytest.approx(3.0 / 3.6)
    assert m["softspl"] == pytest.approx(3.0 / 3.6)


def test_validation():
    with pytest.raises(NavkitError, match="d0"):
        episode_metrics(called_stop=True, d0=0.0, path_length=1.0, d_final=0.0)
    with pytest.raises(NavkitError, match="path_length"):
        episode_metrics(called_stop=True, d0=1.0, path_length=-1.0, d_final=0.0)
    with pytest.raises(NavkitError, match="d_final"):
        episode_metrics(called_stop=True, d0=1.0, path_length=1.0, d_final=float("nan"))


def test_summarize_against_hand_computation():
    rows = [
        {"success": 1.0, "spl": 0.8, "softspl": 0.9},
        {"success": 0.0, "spl": 0.0, "softspl": 0.5},
        {"success": 1.0, "spl": 0.6, "softspl": 0.7},
        {"success": 0.0, "spl": 0.0, "softspl": 0.1},
        {"valid": False, "error": "start not navigable"},
        {"success": None, "spl": None, "softspl": None},
    ]
    s = summarize(rows)
    assert (s["num_episodes"], s["num_valid"], s["num_invalid"]) == (6, 4, 2)
    assert s["success"]["mean"] == pytest.approx(50.0)
    assert s["spl"]["mean"] == pytest.approx(35.0)
    assert s["softspl"]["mean"] == pytest.approx(55.0)
    for name in ("success", "spl", "softspl"):
        assert s[name]["ci_low"] <= s[name]["mean"] <= s[name]["ci_high"]
        assert 0.0 <= s[name]["ci_low"] and s[name]["ci_high"] <= 100.0
    # The success interval of 4 Bernoulli draws with 2 successes spans the bootstrap
    # whole bootstrap support: resampled means are k / 4 with k ~ Binomial(4, 1/2), and
    # P(k = 0) = P(k = 4) = 1/16 > 2.5 %.
    assert (s["success"]["ci_low"], s["success"]["ci_high"]) == (0.0, 100.0)
    assert summarize(rows) == s  # seeded: the same rows give the same interval


def test_summarize_no_valid_rows():
    s = summarize([{"valid": False}])
    assert s["num_valid"] == 0 and s["num_invalid"] == 1
    assert s["spl"] == {"mean": None, "ci_low": None, "ci_high": None}


def test_ci_contains_mean_and_shrinks_with_n():
    rng = np.random.default_rng(0)
    widths = []
    for n in (20, 80, 320):
        values = rng.random(n)
        low, high = bootstrap_ci(values)
        assert low <= values.mean() <= high
        widths.append(high - low)
        # Against the normal approximation 2 * 1.96 * s / sqrt(n): within 15 %.
        assert high - low == pytest.approx(2 * 1.96 * values.std() / np.sqrt(n), rel=0.15)
    assert widths[0] > widths[1] > widths[2]
    assert widths[0] / widths[2] == pytest.approx(4.0, rel=0.3)  # ~ 1 / sqrt(n)
