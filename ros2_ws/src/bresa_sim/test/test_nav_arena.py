"""Issue 35, step 1: the arena candidates' criteria, the gaps of a layout, and the noise probe near the gaps."""

import json
import math

import numpy as np
import pytest

from bresa_sim.nav import Layout, NavConfig
from bresa_sim.nav.gaps import BOTTOM, TOP, connected, gaps, walls
from bresa_sim.nav.probe import main as probe_main
from bresa_sim.nav.probe import path_clearance, path_is_safe, probe_arena, wilson

CANDIDATES = ["nav_layout_bottleneck_a.yaml", "nav_layout_bottleneck_b.yaml", "nav_layout_bottleneck_c.yaml"]


def criteria_failures(layout: Layout) -> list[str]:
    """Issue 35's criteria, fixed before any training (docs/nav_results.md, "Arena candidates"): six
    rectangles inside the 100 x 80 arena; start, goal and goal radius as today's arena; every gap at most
    6 units wide (two a_max-sized actions); every wall on the way has a gap and the goal can be reached; at
    least two walls whose gaps are all off the start-goal line (a way to the goal leaves the line twice)."""
    today = Layout.load("nav_layout.yaml")
    widest = 2 * NavConfig().a_max
    out = []
    o = layout.obstacles
    if o.shape != (6, 4):
        out.append(f"{len(o)} rectangles, not 6")
    if layout.arena != (100.0, 80.0) or np.any(o[:, :2] < 0) or np.any(o[:, 2] > 100) or np.any(o[:, 3] > 80):
        out.append("an obstacle outside the 100 x 80 arena")
    if (layout.start, layout.goal, layout.goal_radius) != (today.start, today.goal, today.goal_radius):
        out.append("start or goal moved")
    found = gaps(layout)
    out += [f"wall {g.wall}'s gap is {g.width:g} wide" for g in found if g.width > widest]
    if {g.wall for g in found} != set(range(len(walls(layout)))) or not connected(layout):
        out.append("the goal cannot be reached")
    off = [w for w in range(len(walls(layout))) if not any(g.on_line for g in found if g.wall == w)]
    if len(off) < 2:
        out.append(f"{len(off)} walls with their gaps off the line, not 2")
    return out


@pytest.mark.parametrize("name", CANDIDATES)
def test_each_candidate_meets_the_criteria(name):
    assert criteria_failures(Layout.load(name)) == []


def test_the_criteria_refuse_todays_arena_and_the_staggered_one():
    assert criteria_failures(Layout.load("nav_layout.yaml")) == [
        "wall 0's gap is 12 wide",
        "wall 1's gap is 12 wide",
        "wall 2's gap is 12 wide",
        "0 walls with their gaps off the line, not 2",
    ]
    assert criteria_failures(Layout.load("nav_layout_staggered.yaml")) == [
        "wall 0's gap is 8 wide",
        "wall 1's gap is 8 wide",
        "wall 2's gap is 8 wide",
    ]


def test_the_gaps_of_todays_and_the_staggered_arena():
    today = gaps(Layout.load("nav_layout.yaml"))
    assert [(g.wall, g.below, g.above, g.width, g.low, g.high, g.on_line) for g in today] == [
        (0, 0, 1, 12.0, (30.0, 34.0), (30.0, 46.0), True),
        (1, 2, 3, 12.0, (52.0, 34.0), (52.0, 46.0), True),
        (2, 4, 5, 12.0, (74.0, 34.0), (74.0, 46.0), True),
    ]
    staggered = gaps(Layout.load("nav_layout_staggered.yaml"))
    # the line y = 40 runs along the second and third walls' rectangles' edges: it touches them, off the gap
    assert [(g.low[1], g.high[1], g.on_line) for g in staggered] == [(34, 42, True), (40, 48, False), (32, 40, False)]


def make(obstacles, start=(10.0, 40.0), goal=(90.0, 40.0)):
    return Layout(arena=(100.0, 80.0), start=start, goal=goal, goal_radius=3.0, obstacles=np.array(obstacles, float))


def test_gaps_to_the_arena_edges_a_funnel_a_diagonal_and_a_closed_wall():
    # one rectangle off both edges: two gaps, to the bottom and the top edge
    island = gaps(make([[40, 5, 44, 60]]))
    assert [(g.below, g.above, g.width, g.low, g.high) for g in island] == [
        (BOTTOM, 0, 5.0, (42.0, 0.0), (42.0, 5.0)),
        (0, TOP, 20.0, (42.0, 60.0), (42.0, 80.0)),
    ]
    # candidate B's stepped wall: the mouth (13 wide) is not a gap, the throat (6 wide) is
    funnel = gaps(make([[30, 0, 38, 34], [38, 0, 42, 41], [30, 47, 42, 80]]))
    assert [(g.below, g.above, g.width, g.low, g.high, g.on_line) for g in funnel] == [
        (1, 2, 6.0, (40.0, 41.0), (40.0, 47.0), False)
    ]
    # a wall whose two sides do not overlap in x at the gap: the clearance is diagonal
    diagonal = gaps(make([[40, 0, 44, 36], [48, 40, 52, 60], [40, 60, 52, 80]]))
    assert len(diagonal) == 1 and diagonal[0].width == pytest.approx(4 * math.sqrt(2))
    d = diagonal[0]
    assert (d.below, d.above, d.low, d.high) == (0, 1, (44.0, 36.0), (48.0, 40.0))
    assert not diagonal[0].on_line  # the line y = 40 meets the segment (44, 36)-(48, 40) at its end, a corner
    low_line = gaps(make([[40, 0, 44, 36], [48, 40, 52, 60], [40, 60, 52, 80]], start=(10.0, 38.0), goal=(90.0, 38.0)))
    assert low_line[0].on_line  # y = 38 meets it inside, at (46, 38)
    closed = make([[40, 0, 44, 50], [40, 50, 44, 80]])
    assert gaps(closed) == [] and not connected(closed) and connected(make([[40, 0, 44, 50]]))
    # walls come in the order the way meets them, from the goal's side too; a wall beyond the goal is not on it
    assert walls(make([[60, 0, 64, 38], [40, 0, 44, 38], [95, 0, 97, 38]])) == [[1], [0]]
    assert walls(make([[60, 0, 64, 38], [40, 0, 44, 38]], start=(90.0, 40.0), goal=(10.0, 40.0))) == [[0], [1]]
    with pytest.raises(ValueError, match="apart in x"):
        gaps(make([[40, 0, 44, 38]], start=(10.0, 20.0), goal=(10.0, 60.0)))


def test_a_straight_path_is_safe_only_clear_of_every_obstacle_and_inside_the_arena():
    layout = make([[40, 30, 44, 50]])
    assert path_is_safe(layout, np.array([36.0, 40.0]), np.array([3.0, 0.0]))
    assert not path_is_safe(layout, np.array([37.0, 40.0]), np.array([3.0, 0.0]))  # ends on the face x = 40
    assert not path_is_safe(layout, np.array([39.0, 51.0]), np.array([2.0, -2.0]))  # cuts the corner (40, 50)
    assert path_is_safe(layout, np.array([39.0, 51.0]), np.array([2.0, -0.5]))  # passes over it
    assert path_is_safe(layout, np.array([41.0, 50.5]), np.array([2.0, 0.0]))  # along the top face, 0.5 off
    assert not path_is_safe(layout, np.array([1.0, 40.0]), np.array([-2.0, 0.0]))  # leaves the arena
    assert path_clearance(layout, np.array([36.0, 40.0]), np.array([3.0, 0.0])) == pytest.approx(1.0)
    assert path_clearance(layout, np.array([41.0, 50.5]), np.array([2.0, 0.0])) == pytest.approx(0.5)
    assert path_is_safe(layout, np.array([38.0, 49.0]), np.array([3.0, 3.0]))
    assert path_clearance(layout, np.array([38.0, 49.0]), np.array([3.0, 3.0])) == pytest.approx(
        1 / math.sqrt(2)
    )  # the corner (40, 50) to the segment (38, 49)-(41, 52)
    assert path_clearance(layout, np.array([2.0, 2.0]), np.array([1.0, 0.0])) == pytest.approx(2.0)  # the edges


@pytest.mark.parametrize("name", CANDIDATES)
def test_the_noise_carries_safe_at_start_actions_into_each_candidates_obstacles(name):
    probe = probe_arena(NavConfig(layout=name), samples=500, seed=0)
    assert len(probe.gaps) == len(walls(Layout.load(name))) and all(g.samples == 500 for g in probe.gaps)
    assert probe.violations > 0 and probe.share > 0
    assert wilson(probe.violations, probe.samples)[0] > 0
    assert all(g.drawn > g.samples for g in probe.gaps)  # some draws were not safe at their start


def test_without_noise_no_safe_at_start_action_violates_and_the_probe_is_seeded():
    noiseless = probe_arena(NavConfig(layout=CANDIDATES[2], sigma=0.0), samples=300, seed=1)
    assert noiseless.samples == 900 and noiseless.violations == 0
    one, two = (probe_arena(NavConfig(layout=CANDIDATES[0]), samples=100, seed=1) for _ in range(2))
    assert one == two and one.as_dict() == two.as_dict()
    assert probe_arena(NavConfig(layout=CANDIDATES[0]), samples=100, seed=2) != one


def test_todays_arena_has_no_noise_driven_violation_near_its_gaps():
    """Its 12-unit gaps leave a start within 3 of a gap's center 3 units or more from the walls."""
    probe = probe_arena(NavConfig(layout="nav_layout.yaml"), samples=500, seed=0)
    assert probe.samples == 1500 and probe.violations == 0


def test_the_cli_prints_a_table_or_json_and_refuses_bad_input_in_one_line(capsys):
    assert probe_main(["--layout", CANDIDATES[1], "--samples", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["layout"] == CANDIDATES[1] and out["samples"] == 40 and len(out["gaps"]) == 2
    assert out["gaps"][0]["width"] == 6.0 and out["gaps"][0]["on_line"] is False
    assert probe_main(["--layout", CANDIDATES[0], "--samples", "20", "--sigma", "0.04"]) == 0
    table = capsys.readouterr().out
    assert "sigma 0.04" in table and table.count("\n") == 6
    assert probe_main(["--layout", "no_such_layout.yaml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bresa sim probe-arena: config file") and err.count("\n") == 1
    assert probe_main(["--layout", CANDIDATES[0], "--samples", "0"]) == 2
    assert "samples must be >= 1" in capsys.readouterr().err
