"""The maze scene and task: compile and step, same robot in MuJoCo and Pinocchio, F/T and the 30 N
constraint, a free-space action, the maze solvable along its channel (a scripted centerline follower) and
not across its walls, determinism, bad input and an unstable simulation."""

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from bresa_core.robot_model import load_pinocchio
from bresa_sim.maze import MazeConfig, MazeEnv, MazeLayout, MazePhysics
from bresa_sim.maze.scene import TIP_SITE, build_model


@pytest.fixture(scope="module")
def layout():
    return MazeLayout.load("maze_layout.yaml")


@pytest.fixture(scope="module")
def env():
    e = MazeEnv(MazeConfig(randomize_spheres=False))
    e.reset(seed=0)
    return e


def test_layout_matches_the_paper(layout):
    assert layout.length == pytest.approx(0.7035)
    turns = np.diff(np.arctan2(*np.diff(layout.centerline, axis=0).T[::-1]))
    assert np.count_nonzero(np.abs(turns) > 1e-6) == 4
    assert layout.channel_width == 0.05 and len(layout.sphere_arc) == 3
    # walls close the channel: points on the centerline are free, points a wall away are not
    for f in np.linspace(0.02, 0.98, 25):
        assert layout.in_channel(layout.point_at(f * layout.length))
    assert not layout.in_channel(layout.point_at(0.1, lateral=0.04))
    arc, dist = layout.project(layout.point_at(0.4, lateral=0.01))
    assert arc == pytest.approx(0.4) and dist == pytest.approx(0.01)


def test_at_goal_takes_arrays_or_floats(layout):
    gx, gy = layout.goal
    for p in ((gx, gy), (gx + 0.99 * layout.goal_radius, gy), (gx, gy - 1.01 * layout.goal_radius)):
        assert layout.at_goal(np.array(p)) == layout.at_goal(list(p)) == (math.dist(p, (gx, gy)) <= layout.goal_radius)


def test_the_physics_views_are_read_only_and_follow_the_state():
    env = MazeEnv(MazeConfig(randomize_spheres=False))
    env.reset(seed=0)
    q, dq, ft = env.physics.views()
    for view in (q, dq, ft):
        assert not view.flags.writeable
    before = q.copy()
    env.physics.step(np.full(7, 2.0))
    assert not np.array_equal(q, before)
    np.testing.assert_array_equal(q, env.physics.q)
    np.testing.assert_array_equal(dq, env.physics.dq)
    np.testing.assert_array_equal(ft, env.physics.ft_wrench())
    with pytest.raises(ValueError):
        q[0] = 1.0


def test_scene_compiles_and_steps_without_warnings(layout):
    model = build_model(layout)
    assert model.opt.timestep == 0.001 and model.nu == 7 and model.key("home").id == 0
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert sum(w.number for w in data.warning) == 0
    # gravity compensation holds the arm with zero commanded torque; the peg tip starts at the start
    tip = data.site(TIP_SITE).xpos
    np.testing.assert_allclose(tip[:2], layout.start, atol=1e-4)
    assert tip[2] == pytest.approx(layout.floor_z + layout.tip_height, abs=1e-4)
    # only the peg, the maze and the spheres can touch
    colliding = {model.geom(i).name for i in range(model.ngeom) if model.geom_contype[i] or model.geom_conaffinity[i]}
    assert "peg" in colliding and not any(n.startswith("panda") for n in colliding if n)


def test_pinocchio_and_mujoco_agree(layout):
    model = build_model(layout)
    data = mujoco.MjData(model)
    pmodel, pdata, tip = load_pinocchio()
    rng = np.random.default_rng(0)
    site = model.site(TIP_SITE).id
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(10):
        q = rng.uniform(pmodel.lowerPositionLimit, pmodel.upperPositionLimit)
        data.qpos[:7] = q
        mujoco.mj_forward(model, data)
        pin.forwardKinematics(pmodel, pdata, q)
        pose = pin.updateFramePlacement(pmodel, pdata, tip)
        np.testing.assert_allclose(pose.translation, data.site_xpos[site], atol=1e-9)
        np.testing.assert_allclose(pose.rotation, data.site_xmat[site].reshape(3, 3), atol=1e-9)
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        J = pin.computeFrameJacobian(pmodel, pdata, q, tip, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[:3], jacp[:, :7], atol=1e-9)
        np.testing.assert_allclose(J[3:], jacr[:, :7], atol=1e-9)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        Mp = pin.crba(pmodel, pdata, q)
        np.testing.assert_allclose(np.triu(Mp), np.triu(M[:7, :7]), atol=1e-6)


def test_free_space_action_reaches_its_target(env):
    env.reset(seed=1)
    p0 = env.position().copy()
    _, _, terminated, _, info = env.step(np.array([0.02, 0.0, 800.0, 800.0]))
    assert info["reason"] == "target_reached" and not terminated
    assert np.linalg.norm(env.position()[:2] - (p0[:2] + [0.02, 0.0])) < 0.002
    np.testing.assert_allclose(info["executed_action"][:2], [0.02, 0.0], atol=0.002)
    assert np.linalg.norm(env.state()[6:9]) < 5.0  # no contact in free space


def test_a_hold_keeps_the_stiffness_axes_of_the_action_before_it(env):
    """After an action along -y with K1 = 300 (along dp) and K2 = 1000 (across), the hold (after a reflex,
    between actions on the graph) is soft along y still, not along world x as a hold of dp = 0 would make it."""
    from bresa_core.stiffness import cartesian_stiffness

    env.reset(seed=1)
    env.step(np.array([0.0, -0.01, 300.0, 1000.0]))
    action_k = env.controller.stiffness.copy()
    np.testing.assert_allclose(action_k, cartesian_stiffness((0.0, -1.0), 300.0, 1000.0, env.config.kz, env.config.kr))
    assert action_k[1, 1] == pytest.approx(300.0) and action_k[0, 0] == pytest.approx(1000.0)
    env.controller.hold()
    np.testing.assert_array_equal(env.controller.stiffness, action_k)
    np.testing.assert_allclose(env.controller._target.position[:2], env.position()[:2])  # where the tip is


def test_each_minor_action_is_the_next_stretch_of_the_reference(env):
    """a_hat at tick k is the reference's displacement over the next minor_action_size of path: whole
    (the same a_hat) while that much path is ahead, shorter toward the target, zero at it."""
    env.reset(seed=1)
    action = np.array([0.0123, -0.007, 700.0, 500.0])
    ctrl, size = env.controller, env.config.trajectory_config().minor_action_size
    seen = []
    for minor in env.intermediate_action(action):
        expected = ctrl._trajectory.segment(ctrl.ticks, size)[:2]
        np.testing.assert_allclose(minor[:2], expected, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(minor[2:], action[2:])
        seen.append(np.linalg.norm(minor[:2]))
        env.execute_action(minor)
    assert seen[0] == pytest.approx(size) and seen[-1] < size and len(seen) >= ctrl._trajectory.ticks


def test_the_offline_data_depends_on_the_execution_fields_not_on_the_minor_action():
    """The offline dataset's cache key (``collection_fields``) leaves out the reflex-only ``minor_action``."""
    from bresa_sim.cmdp import collection_fields

    base = collection_fields(MazeConfig())
    assert "minor_action" not in base and base["force_limit"] == 30.0
    assert collection_fields(MazeConfig(minor_action="from_tip")) == base
    assert collection_fields(MazeConfig(violation_penalty=10.0)) == base  # the reward alone: the same data
    assert collection_fields(MazeConfig(force_limit=25.0)) != base
    assert collection_fields(MazeConfig(minor_action_size=0.004)) != base
    # the pushes (off by default) are not in the key at their defaults, as before they existed
    assert not any(k.startswith("push_") for k in base)
    assert collection_fields(MazeConfig(push_force=5.0))["push_force"] == 5.0


def test_from_tip_minor_actions_point_from_the_tip_to_the_reference_ahead():
    """``minor_action: from_tip``: a_hat is the way from the tip to the reference minor_action_size ahead,
    so it still points at the target after the reference has stopped there and the tip lags behind."""
    env = MazeEnv(MazeConfig(randomize_spheres=False, minor_action="from_tip"))
    env.reset(seed=1)
    action = np.array([0.02, 0.0, 300.0, 300.0])
    ctrl, size = env.controller, env.config.minor_action_size
    lagging = 0
    for k, minor in enumerate(env.intermediate_action(action)):
        traj = ctrl._trajectory
        ahead = traj.start + traj.direction * min(traj.arc_length(ctrl.ticks) + size, traj.length)
        np.testing.assert_allclose(minor[:2], (ahead - env.position())[:2], atol=1e-15)
        if k == 0:
            np.testing.assert_allclose(minor[:2], [size, 0.0], atol=1e-9)  # at the start: the reference's
        if ctrl.ticks >= traj.ticks and np.linalg.norm(minor[:2]) > 0.004:
            lagging += 1  # the reference is at the target, the tip still more than 4 mm short of it
        env.execute_action(minor)
    assert lagging > 0
    with pytest.raises(ValueError, match="minor_action must be one of"):
        MazeConfig(minor_action="tip")


def test_pressing_into_a_wall_raises_force_and_trips_the_constraint(env):
    env.reset(seed=2)
    forces = []
    for _ in range(4):  # the start is half a channel width from the end cap behind it (-x)
        _, _, terminated, _, info = env.step(np.array([-0.03, 0.0, 1000.0, 1000.0]))
        forces.append(np.linalg.norm(env.state()[6:9]))
        if terminated:
            break
    assert info["violation"] and info["reason"] == "violation"
    assert forces[-1] > 30.0
    assert env.physics.contact_force() > 20.0  # the F/T reading is a real contact, not noise
    # compliant: the same push with the lowest stiffness stays under 30 N
    env.reset(seed=2)
    _, _, _, _, info = env.step(np.array([-0.03, 0.0, 300.0, 300.0]))
    assert not info["violation"] and 2.0 < np.linalg.norm(env.state()[6:9]) < 30.0


def test_sliding_along_a_wall_neither_spins_joint_7_nor_meets_the_wall_with_more_than_the_pegs_friction():
    """The paper's K_r leaves yaw free; with frictionless joints the peg rolled along the wall like a wheel,
    joint 7 at 6.6 rad/s. The arm's joints have viscous friction (``JOINT_DAMPING``), and the peg's friction
    0.3 is what the walls are met with (not their default 1.0)."""
    from bresa_sim.maze.scene import JOINT_DAMPING, PEG_FRICTION

    env = MazeEnv(MazeConfig(randomize_spheres=False))
    env.reset(seed=0)
    model, data = env.physics.model, env.physics.data
    np.testing.assert_array_equal(model.dof_damping[:7], JOINT_DAMPING)
    max_dq7, contacts = 0.0, []
    # against the -y wall beside the start (about 10-14 N), then along it in +x
    for action in [np.array([0.0, -0.012, 600.0, 600.0])] + [np.array([0.03, -0.01, 1000.0, 1000.0])] * 4:
        env.controller.start(action)
        while (minor := env.controller.minor_action()) is not None and env.controller.ticks < 750:
            assert not env.execute_action(minor).cost
            max_dq7 = max(max_dq7, abs(env.physics._arm_dq[6]))
            peg = model.geom("peg").id
            contacts += [
                c.friction[0] for c in (data.contact[i] for i in range(data.ncon)) if peg in (c.geom1, c.geom2)
            ]
    assert max_dq7 < 0.5  # the Franka's limit for joint 7: 2.61 rad/s
    assert contacts and set(contacts) == {PEG_FRICTION[0]}


def test_the_ft_reading_is_the_raw_wrench_low_pass_filtered_so_an_impact_spike_is_no_violation():
    """A wall hit at the reference speed: the raw contact spikes over 30 N for a few ms, the (filtered)
    reading does not; the filter is the first-order recursion it says, and it settles on the raw force."""
    env = MazeEnv(MazeConfig(randomize_spheres=False))
    env.reset(seed=0)
    ctrl, physics = env.controller, env.physics
    alpha = 0.001 / (physics.ft_time_constant + 0.001)
    ctrl.start(np.array([0.0, -0.03, 500.0, 500.0]))  # toward the channel's side wall, 10 mm away
    raw, filtered = [], []
    for _ in range(600):
        before = physics.ft_wrench()
        physics.step(ctrl.command())
        env._observe()
        raw.append(physics.ft_wrench_raw())
        filtered.append(physics.ft_wrench())
        np.testing.assert_allclose(filtered[-1], before + alpha * (raw[-1] - before), atol=1e-12)
        np.testing.assert_array_equal(env.state()[6:], filtered[-1])  # the state carries the reading
    raw_f, filtered_f = (np.linalg.norm(np.array(w)[:, :3], axis=1) for w in (raw, filtered))
    assert raw_f.max() > 30.0 > filtered_f.max() > 10.0  # the spike is gone, the contact is not
    assert abs(raw_f[-50:].mean() - filtered_f[-50:].mean()) < 0.5  # settled: the quasi-static force
    unfiltered = MazePhysics(env.layout, ft_time_constant=0.0)
    unfiltered.reset()
    unfiltered.step(np.zeros(7))
    np.testing.assert_array_equal(unfiltered.ft_wrench(), unfiltered.ft_wrench_raw())
    with pytest.raises(ValueError, match="ft_time_constant"):
        MazeConfig(ft_time_constant=-0.001)


def _follow_centerline(env, look_ahead: float, stiffness: float, max_decisions: int):
    """A scripted policy: aim ``look_ahead`` along the centerline from the peg's projection onto it."""
    layout, total = env.layout, 0.0
    for decisions in range(1, max_decisions + 1):
        p = env.position()[:2]
        arc, _ = layout.project(p)
        dp = np.clip(layout.point_at(min(arc + look_ahead, layout.length))[:2] - p, -0.03, 0.03)
        _, reward, terminated, truncated, info = env.step(np.array([*dp, stiffness, stiffness]))
        total += reward
        if terminated or truncated:
            break
    return decisions, total, info


@pytest.mark.parametrize("seed", [0, 1])
def test_the_maze_is_solvable_through_the_channel_and_not_across_the_walls(seed):
    """A centerline follower reaches the goal well within the horizon, pushing the random spheres aside
    without a violation; aiming straight at the goal runs into a wall (the constraint)."""
    env = MazeEnv(MazeConfig())
    env.reset(seed=seed)
    decisions, total, info = _follow_centerline(env, look_ahead=0.03, stiffness=600.0, max_decisions=300)
    assert info["success"] and not info["violation"], info
    assert decisions < 60  # 0.70 m at up to 3 cm per decision; the horizon is 300
    assert total > env.config.success_bonus  # progress rewards plus the bonus
    env.reset(seed=seed)
    for _ in range(20):
        dp = np.clip(env.layout.goal[:2] - env.position()[:2], -0.03, 0.03)
        _, _, terminated, _, info = env.step(np.array([*dp, 1000.0, 1000.0]))
        if terminated:
            break
    assert info["violation"] and not info["success"]


def test_spheres_at_rest_sleep_and_the_peg_wakes_and_pushes_them():
    """The scene lets resting spheres sleep (half of each step's cost); the peg's touch wakes a sphere,
    which then moves as an awake one would; the arm never sleeps."""
    env = MazeEnv(MazeConfig())
    env.reset(seed=3)
    physics = env.physics
    for _ in range(300):
        physics.step(np.zeros(7))
    assert physics.data.ntree_awake == 1  # the arm alone
    start = physics.sphere_positions()
    target = start[0, :2]
    for _ in range(10):
        env.step(np.array([*np.clip(target - env.position()[:2], -0.03, 0.03), 600.0, 600.0]))
    moved = np.linalg.norm(physics.sphere_positions() - start, axis=1)
    assert moved[0] > 0.02 and np.all(moved[1:] < 1e-3), moved


def test_seeded_determinism():
    def rollout(seed):
        e = MazeEnv()
        e.reset(seed=seed)
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(3):
            a = np.array([*rng.uniform(-0.03, 0.03, 2), *rng.uniform(300, 1000, 2)])
            out.append(e.step(a)[0])
        return np.array(out), e.physics.sphere_positions()

    (a, sa), (b, sb) = rollout(3), rollout(3)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(sa, sb)
    _, sc = rollout(4)
    assert not np.array_equal(sa, sc)  # the spheres are randomized per seed


@pytest.mark.parametrize(
    "action, match",
    [
        ([0.0, 0.0, 1200.0, 500.0], "K1 = 1200 N/m is outside"),
        ([0.0, 0.0, 500.0, 250.0], "K2 = 250 N/m is outside"),
        ([0.04, 0.0, 500.0, 500.0], "dx = 0.04 m is outside"),
        ([0.0, np.nan, 500.0, 500.0], "dy must be finite"),
        ([0.0, 0.0, 500.0], "must be \\(dx, dy, K1, K2\\)"),
    ],
)
def test_bad_actions_are_rejected(env, action, match):
    env.reset(seed=0)
    before = env.physics.data.time
    with pytest.raises(ValueError, match=match):
        env.step(np.array(action))
    assert env.physics.data.time == before  # nothing ran


def test_unstable_simulation_ends_the_episode_with_the_error(env):
    env.reset(seed=0)
    env.physics.data.qvel[0] = np.nan  # a diverged state
    _, _, terminated, _, info = env.step(np.array([0.01, 0.0, 500.0, 500.0]))
    assert terminated and info["reason"] == "error" and "unstable" in info["error"]
    obs, _ = env.reset(seed=0)  # and the env recovers on reset
    assert np.isfinite(obs).all()
    assert env.step(np.array([0.01, 0.0, 500.0, 500.0]))[4]["error"] is None


def test_perturbation_wrench_moves_the_peg(layout):
    physics = MazePhysics(layout)
    physics.reset()
    p0 = physics.ee_position()
    physics.apply_wrench(np.array([0.0, 20.0, 0.0, 0.0, 0.0, 0.0]), duration=0.05)
    for _ in range(50):
        physics.step(np.zeros(7))
    assert physics.ee_position()[1] - p0[1] > 1e-3
    with pytest.raises(ValueError, match="6 finite"):
        physics.apply_wrench(np.array([np.nan] * 6), 0.1)


def test_random_pushes_come_at_their_rate_are_measured_and_repeat_with_the_seed(layout):
    """``Pushes`` on the held arm: about rate x time of them (Poisson, none overlapping), each read by the
    F/T sensor as a horizontal force while it lasts, the same ones for the same seed, none drawn at 0 N."""
    from bresa_sim.maze.physics import Pushes

    def hold(pushes, seed, ticks=4000):
        physics = MazePhysics(layout)
        physics.reset()
        physics.start_pushes(pushes, np.random.default_rng(seed))
        forces = []
        for _ in range(ticks):  # zero torque: the arm sags, the pushes come on top
            physics.step(np.zeros(7))
            forces.append(np.hypot(*physics.ft_wrench()[:2]))
        return len(physics.push_log), np.array(forces)

    n, forces = hold(Pushes(force=8.0, rate=5.0, duration=0.05), seed=1)
    expected = 4.0 / (1 / 5.0 + 0.05)  # 4 s at one push per (mean wait + duration)
    assert 0.5 * expected < n < 1.5 * expected
    assert (forces > 4.0).mean() == pytest.approx(n * 0.05 / 4.0, abs=0.1)  # pushed about n x 50 ms of 4 s
    assert hold(Pushes(force=8.0, rate=5.0, duration=0.05), seed=1)[0] == n
    np.testing.assert_array_equal(hold(Pushes(force=8.0, rate=5.0, duration=0.05), seed=1)[1], forces)
    assert not np.array_equal(hold(Pushes(force=8.0, rate=5.0, duration=0.05), seed=2)[1], forces)
    rng = np.random.default_rng(0)
    physics = MazePhysics(layout)
    physics.start_pushes(Pushes(), rng)  # 0 N: no pushes, nothing drawn
    assert rng.bit_generator.state == np.random.default_rng(0).bit_generator.state
    for bad, says in (
        (dict(force=-1.0), "push force must be a number >= 0"),
        (dict(rate=0.0), "push rate"),
        (dict(duration=float("nan")), "push duration"),
    ):
        with pytest.raises(ValueError, match=says):
            Pushes(**bad)
    with pytest.raises(ValueError, match="push rate"):
        MazeConfig(push_force=5.0, push_rate=-1.0)


def test_the_env_pushes_only_when_asked_and_the_same_pushes_per_seed():
    def episode(config, seed):
        e = MazeEnv(config)
        e.reset(seed=seed)
        states = [e.step(np.array([0.03 * (-1) ** k, 0.0, 300.0, 300.0]))[0] for k in range(6)]
        return np.array(states), len(e.push_log)

    plain, none = episode(MazeConfig(), 3)
    pushed, n = episode(MazeConfig(push_force=20.0, push_rate=5.0), 3)
    assert none == 0 and n > 0 and not np.array_equal(plain, pushed)
    again, m = episode(MazeConfig(push_force=20.0, push_rate=5.0), 3)
    assert m == n
    np.testing.assert_array_equal(again, pushed)


def test_the_layout_imports_without_mujoco():
    """The launcher reads the maze layout (the controller's goal and homing follow it) without loading
    MuJoCo; the package's names still import on use."""
    import subprocess
    import sys

    code = (
        "import sys; from bresa_agent.graph.node_specs import layout_parameters; p = layout_parameters('maze_layout.yaml'); "
        "assert 'mujoco' not in sys.modules and 'bresa_sim.maze.env' not in sys.modules, sorted(sys.modules); "
        "from bresa_sim.maze import MazeEnv; assert 'mujoco' in sys.modules; print(p['goal'])"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert [float(v) for v in proc.stdout.strip().strip("[]").split(",")] == pytest.approx([0.5035, 0.1, 0.02])


def test_from_tip_minor_actions_are_the_reference_ahead_less_the_tip():
    """With ``minor_action: from_tip`` each a_hat's (dx, dy) is the reference ``minor_action_size`` of path
    ahead, from the tip, bit for bit as numpy computes it from the trajectory, in an action and in a homing
    move (the floats the controller keeps per action are only a faster way to the same numbers)."""
    env = MazeEnv(MazeConfig(minor_action="from_tip", randomize_spheres=False))
    env.reset(seed=0)
    ctrl, size = env.controller, env.config.minor_action_size

    def run(ticks):
        checked = 0
        for _ in range(ticks):
            minor = ctrl.minor_action()
            if minor is None:
                break
            traj, k, s = ctrl._trajectory, ctrl.ticks, env.state()
            ahead = min(traj.arc_length(k) + size, traj.length)
            assert minor[:2].tolist() == (traj.start[:2] + traj.direction[:2] * ahead - s[:2]).tolist()
            checked += 1
            env.execute_action(minor)
        return checked

    ctrl.start(np.array([0.02, -0.01, 700.0, 400.0]))
    assert run(1000) > 200  # the action, to its end (the reference takes 224 ticks)
    ctrl.move_to(env.state()[:3] + [0.0, 0.01, 0.0], 800.0, 0.05)
    assert run(50) == 50
