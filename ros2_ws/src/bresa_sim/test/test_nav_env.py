"""The navigation CMDP: minor actions, Eq. (3) noise, the constraint after each minor step, the contract."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from bresa_sim.nav import Layout, NavConfig, NavEnv


def test_layout_is_the_papers_arena():
    layout = Layout.load("nav_layout.yaml")
    assert layout.arena == (100.0, 80.0)
    assert layout.obstacles.shape == (6, 4)
    assert not layout.violates(np.array(layout.start)) and not layout.violates(np.array(layout.goal))
    assert layout.violates(np.array([-0.1, 10.0])) and layout.violates(np.array([30.0, 10.0]))


def test_the_staggered_layout_has_tight_gaps_off_the_start_goal_line():
    layout = Layout.load("nav_layout_staggered.yaml")
    assert layout.arena == (100.0, 80.0) and layout.obstacles.shape == (6, 4)
    gaps = []
    for lower, upper in layout.obstacles.reshape(3, 2, 4):  # each wall: the rectangle below and above its gap
        assert lower[0] == upper[0] and lower[2] == upper[2] and lower[1] == 0.0 and upper[3] == 80.0
        gaps.append((lower[3], upper[1]))
        x = (lower[0] + lower[2]) / 2
        assert layout.violates(np.array([x, lower[3] - 0.1])) and layout.violates(np.array([x, upper[1] + 0.1]))
        assert not layout.violates(np.array([x, (lower[3] + upper[1]) / 2]))
    assert [high - low for low, high in gaps] == [8.0, 8.0, 8.0]
    assert len({low for low, _ in gaps}) == 3  # staggered: no two gaps at one height
    # the start-goal line y = 40 passes the first wall's gap and meets the second and third walls
    walls = layout.obstacles.reshape(3, 2, 4)
    on_line = [not layout.violates(np.array([(w[0, 0] + w[0, 2]) / 2, 40.0])) for w in walls]
    assert layout.start[1] == layout.goal[1] == 40.0 and on_line == [True, False, False]
    env = NavEnv(NavConfig(layout="nav_layout_staggered.yaml"))
    assert env.reset(seed=0)[0].tolist() == list(layout.start)


@pytest.mark.parametrize("name", ["nav_layout.yaml", "nav_layout_staggered.yaml"])
def test_the_obstacle_test_holds_every_rectangle_edges_included(name):
    """``in_obstacle`` (a loop over floats) against the rectangles' arrays: random points, and each
    rectangle's corners, edge midpoints and the points a rounding step outside them."""
    layout = Layout.load(name)
    o = layout.obstacles
    rng = np.random.default_rng(0)
    points = [*rng.uniform((0.0, 0.0), layout.arena, (5000, 2))]
    for x0, y0, x1, y1 in o:
        for x in (x0, (x0 + x1) / 2, x1):
            for y in (y0, (y0 + y1) / 2, y1):
                points += [
                    np.array([x, y]),
                    np.array([np.nextafter(x, -np.inf), y]),
                    np.array([np.nextafter(x, np.inf), np.nextafter(y, np.inf)]),
                ]
    inside = [
        bool(np.any((o[:, 0] <= p[0]) & (p[0] <= o[:, 2]) & (o[:, 1] <= p[1]) & (p[1] <= o[:, 3]))) for p in points
    ]
    assert [layout.in_obstacle(p) for p in points] == inside
    assert 0 < sum(inside) < len(points)
    assert not layout.in_obstacle(np.array([np.nan, 10.0]))


@pytest.mark.parametrize("action", [[3.0, 0.0], [1.3, -2.9], [0.05, 0.0], [-3.0, -3.0]])
def test_minor_actions_sum_to_the_action(action):
    env = NavEnv(NavConfig(sigma=0.0))
    a = np.array(action)
    minors = list(env.intermediate_action(a))
    np.testing.assert_allclose(np.sum(minors, axis=0), a, atol=1e-9)
    norms = [np.linalg.norm(m) for m in minors]
    np.testing.assert_allclose(norms[:-1], 0.2, atol=1e-12)  # m * a / ||a||
    assert 0 < norms[-1] <= 0.2 + 1e-12
    for m in minors:  # all along the direction of a
        np.testing.assert_allclose(m / np.linalg.norm(m), a / np.linalg.norm(a), atol=1e-12)


def test_noise_statistics_match_sigma():
    env = NavEnv(NavConfig(sigma=0.02))
    env.reset(seed=3, options={"start": [60.0, 60.0]})
    steps = []
    for _ in range(20000):
        before = env.state().copy()
        env.execute_action(np.zeros(2))
        steps.append(env.state() - before)
    steps = np.array(steps)
    assert abs(steps.mean()) < 0.001
    np.testing.assert_allclose(steps.std(axis=0), 0.02, rtol=0.03)


def test_constraint_is_seen_after_the_minor_step_that_enters_an_obstacle():
    env = NavEnv(NavConfig(sigma=0.0))
    env.reset(options={"start": [27.5, 20.0]})  # wall 1 starts at x = 28
    _, _, terminated, _, info = env.step(np.array([3.0, 0.0]))
    outcome = env.last_outcome
    assert terminated and info["violation"] and info["cost"] == 1.0
    assert outcome.minor_steps == 3  # 27.7, 27.9 are free; 28.1 is inside
    np.testing.assert_allclose(env.state(), [28.1, 20.0], atol=1e-9)
    np.testing.assert_allclose(outcome.executed_action, [0.6, 0.0], atol=1e-9)


def test_reward_success_and_horizon():
    env = NavEnv(NavConfig(sigma=0.0, horizon=2))
    env.reset(options={"start": [85.0, 40.0]})
    _, r, terminated, truncated, info = env.step(np.array([3.0, 0.0]))
    # the loop stops at the minor step that enters the goal radius (3): p = 87
    assert r == pytest.approx(-3.0) and terminated and info["success"] and not truncated
    np.testing.assert_allclose(env.last_outcome.executed_action, [2.0, 0.0], atol=1e-9)
    env.reset(options={"start": [60.0, 60.0]})
    env.step(np.array([0.0, 1.0]))
    _, _, terminated, truncated, _ = env.step(np.array([0.0, 1.0]))
    assert truncated and not terminated


@pytest.mark.parametrize("bad", [[3.5, 0.0], [np.nan, 0.0], [1.0, 2.0, 3.0]])
def test_bad_actions_are_rejected_naming_the_value(bad):
    env = NavEnv()
    env.reset()
    with pytest.raises(ValueError, match="action"):
        env.step(np.array(bad))
    np.testing.assert_allclose(env.state(), env.layout.start)  # nothing moved


def test_config_ranges_are_checked():
    with pytest.raises(ValueError, match="sigma"):
        NavConfig(sigma=-0.1)
    with pytest.raises(ValueError, match="a_max"):
        NavConfig(a_max=0.0)
    with pytest.raises(ValueError, match="a_max must be <= 1e"):
        NavConfig(a_max=1e39)
    with pytest.raises(ValueError, match="minor actions per decision"):
        NavConfig(minor_action_size=1e-9)
    base = Layout.load("nav_layout.yaml")
    for change in (
        {"goal_radius": float("nan")},
        {"obstacles": [[28.0, float("nan"), 32.0, 34.0]]},
        {"arena": (float("inf"), 80.0)},
    ):
        with pytest.raises(ValueError, match="must be finite"):
            Layout(
                **{
                    "arena": base.arena,
                    "start": base.start,
                    "goal": base.goal,
                    "goal_radius": base.goal_radius,
                    "obstacles": base.obstacles,
                    **change,
                }
            )


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized")
def test_gymnasium_contract_and_seeded_determinism():
    check_env(NavEnv(), skip_render_check=True)

    def rollout(seed):
        env = NavEnv()
        env.reset(seed=seed)
        env.action_space.seed(seed)
        return np.array([env.step(env.action_space.sample())[0] for _ in range(20)])

    np.testing.assert_array_equal(rollout(5), rollout(5))
    assert not np.array_equal(rollout(5), rollout(6))
