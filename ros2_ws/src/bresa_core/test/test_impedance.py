"""The Cartesian impedance law (Eq. 2) on the real Pinocchio model of the Panda with the F/T sensor and peg."""

import numpy as np
import pinocchio as pin
import pytest

from bresa_core.impedance import CartesianImpedance, ImpedanceConfig, ImpedanceTarget, saturate_torque
from bresa_core.robot_model import HOME_POSTURE, TORQUE_LIMITS, load_pinocchio
from bresa_core.stiffness import cartesian_stiffness, damping_double_diagonalization, translational_stiffness
from bresa_core.trajectory import LinearTrajectory

K_MOTION = ImpedanceConfig().stiffness([1.0, 0.5], 600.0, 300.0)


@pytest.fixture(scope="module")
def robot():
    return load_pinocchio()


def controller(robot, config=ImpedanceConfig()):
    model, _, frame = robot
    return CartesianImpedance(model, model.createData(), frame, config)


def hold_target(ctrl, stiffness=K_MOTION, velocity=np.zeros(3)):
    """The current peg-tip pose as the target."""
    return ImpedanceTarget(ctrl.position, ctrl.rotation, velocity, stiffness)


def task_force(ctrl, tau):
    """J^+T tau = Lambda J M^-1 tau: the task-space wrench a joint torque makes (dynamically consistent)."""
    J = ctrl.jacobian
    return ctrl.cartesian_inertia @ J @ np.linalg.solve(ctrl.mass_matrix, tau)


def random_postures(n, seed=0, scale=0.4):
    rng = np.random.default_rng(seed)
    return [HOME_POSTURE + scale * rng.uniform(-1.0, 1.0, 7) for _ in range(n)]


def test_zero_torque_on_target_at_the_posture(robot):
    ctrl = controller(robot)
    ctrl.forward(HOME_POSTURE, np.zeros(7))
    tau = ctrl.torque(hold_target(ctrl))
    np.testing.assert_allclose(tau, 0.0, atol=1e-9)
    np.testing.assert_allclose(ctrl.wrench, 0.0, atol=1e-9)
    assert not ctrl.near_singular


@pytest.mark.parametrize("q", random_postures(3, seed=1))
def test_off_the_posture_the_torque_lies_in_the_nullspace(robot, q):
    ctrl = controller(robot)
    ctrl.forward(q, np.zeros(7))
    J = ctrl.jacobian
    dq = 0.3 * np.linalg.svd(J)[2][-1]  # a joint velocity that does not move the tip
    ctrl.forward(q, dq)
    np.testing.assert_allclose(ctrl.twist, 0.0, atol=1e-12)
    tau = ctrl.torque(hold_target(ctrl))
    np.testing.assert_allclose(ctrl.wrench, 0.0, atol=1e-9)
    posture_torque = tau - ctrl.coriolis
    assert np.linalg.norm(posture_torque) > 0.01
    np.testing.assert_allclose(posture_torque, ctrl.nullspace_torque, atol=1e-12)
    # the raw posture torque makes a wrench, the projected one none (up to the 1e-11 regularization of Lambda)
    raw = ctrl.config.nullspace_stiffness * (HOME_POSTURE - q) - ctrl.config.nullspace_damping * dq
    raw_force = np.linalg.norm(task_force(ctrl, raw))
    assert raw_force > 0.1
    assert np.linalg.norm(task_force(ctrl, posture_torque)) < 1e-6 * raw_force


@pytest.mark.parametrize("direction", [(1, 0), (0, 1), (1, 1), (-1, 2), (3, -1), (-1, -1), (0.2, 0.7, 5.0)])
def test_stiffness_principal_axes_follow_the_motion(direction):
    K1, K2, Kz = 800.0, 200.0, 750.0
    Kt = translational_stiffness(direction, K1, K2, Kz)
    u = np.array([direction[0], direction[1], 0.0]) / np.hypot(direction[0], direction[1])
    u_perp = np.array([-u[1], u[0], 0.0])
    np.testing.assert_allclose(Kt, Kt.T, atol=1e-12)
    np.testing.assert_allclose(Kt @ u, K1 * u, atol=1e-9)  # K1 along dp, not along dp mirrored in x
    np.testing.assert_allclose(Kt @ u_perp, K2 * u_perp, atol=1e-9)
    np.testing.assert_allclose(Kt @ [0, 0, 1], [0, 0, Kz], atol=1e-9)
    values, vectors = np.linalg.eigh(Kt)
    np.testing.assert_allclose(values, [K2, Kz, K1], atol=1e-9)
    assert abs(vectors[:, 2] @ u) == pytest.approx(1.0)
    assert abs(vectors[:, 0] @ u_perp) == pytest.approx(1.0)
    assert abs(vectors[2, 1]) == pytest.approx(1.0)


def test_zero_direction_uses_the_x_axis_and_the_full_stiffness_is_block_diagonal():
    np.testing.assert_allclose(translational_stiffness([0.0, 0.0], 800.0, 200.0), np.diag([800.0, 200.0, 750.0]))
    K = cartesian_stiffness([0.0, 1.0], 800.0, 200.0)
    np.testing.assert_allclose(K[:3, :3], np.diag([200.0, 800.0, 750.0]), atol=1e-12)
    np.testing.assert_allclose(K[3:, 3:], np.diag([100.0, 100.0, 0.0]))
    np.testing.assert_allclose(K[:3, 3:], 0.0)
    with pytest.raises(ValueError, match="K1"):
        translational_stiffness([1.0, 0.0], -1.0, 200.0)
    with pytest.raises(ValueError, match="Kr"):
        cartesian_stiffness([1.0, 0.0], 1.0, 1.0, Kr=(1.0, 2.0))


def assert_double_diagonalization(D, K, Lambda, zeta):
    np.testing.assert_allclose(D, D.T, atol=1e-9 * np.abs(D).max())
    assert np.linalg.eigvalsh(D)[0] >= -1e-9 * np.abs(D).max()
    # D is the PSD solution of D Lambda^-1 D = 4 zeta^2 K: every mode damped with ratio zeta
    np.testing.assert_allclose(D @ np.linalg.solve(Lambda, D), 4.0 * zeta**2 * K, atol=1e-6 * np.abs(K).max())


def test_damping_for_identity_inertia_is_twice_zeta_sqrt_k():
    K = cartesian_stiffness([1.0, -2.0], 900.0, 100.0)
    sqrt_K = cartesian_stiffness([1.0, -2.0], 30.0, 10.0, np.sqrt(750.0), (10.0, 10.0, 0.0))
    for zeta in (1.0, 0.7):
        np.testing.assert_allclose(damping_double_diagonalization(K, np.eye(6), zeta), 2 * zeta * sqrt_K, atol=1e-9)
    np.testing.assert_allclose(damping_double_diagonalization(np.zeros((6, 6)), np.eye(6)), 0.0)


def test_damping_is_symmetric_psd_for_random_inertia_and_singular_stiffness():
    rng = np.random.default_rng(3)
    for _ in range(20):
        X = rng.standard_normal((6, 6))
        Lambda = X @ X.T + 0.05 * np.eye(6)
        K = cartesian_stiffness(rng.standard_normal(2), *rng.uniform(50.0, 1500.0, 2))  # Kr_z = 0: singular
        assert np.linalg.matrix_rank(K) == 5
        zeta = rng.uniform(0.3, 1.5)
        assert_double_diagonalization(damping_double_diagonalization(K, Lambda, zeta), K, Lambda, zeta)


def test_damping_rejects_bad_inputs():
    with pytest.raises(ValueError, match="symmetric"):
        damping_double_diagonalization(np.triu(np.ones((6, 6))), np.eye(6))
    with pytest.raises(ValueError, match="Lambda"):
        damping_double_diagonalization(np.eye(6), np.diag([1.0, 1, 1, 1, 1, 0]))
    with pytest.raises(ValueError, match="Lambda"):
        damping_double_diagonalization(np.eye(6), np.eye(5))


@pytest.mark.parametrize("q", random_postures(5, seed=2))
def test_controller_damping_is_the_double_diagonalization_of_the_real_inertia(robot, q):
    ctrl = controller(robot)
    dq = np.random.default_rng(4).uniform(-0.5, 0.5, 7)
    ctrl.forward(q, dq)
    target = hold_target(ctrl)
    tau = ctrl.torque(target.with_reference(ctrl.position + [0.01, -0.02, 0.005], [0.02, 0.0, -0.01]))
    J, M = ctrl.jacobian, ctrl.mass_matrix
    Lambda = np.linalg.inv(J @ np.linalg.solve(M, J.T))
    np.testing.assert_allclose(ctrl.cartesian_inertia, Lambda, rtol=1e-9, atol=1e-9 * np.abs(Lambda).max())
    D = damping_double_diagonalization(K_MOTION, Lambda, 1.0)
    np.testing.assert_allclose(ctrl.damping, D, atol=1e-8 * np.abs(D).max())
    assert_double_diagonalization(ctrl.damping, K_MOTION, Lambda, 1.0)
    wrench = K_MOTION @ ctrl.pose_error + D @ ctrl.velocity_error
    np.testing.assert_allclose(ctrl.wrench, wrench, atol=1e-8)
    np.testing.assert_allclose(tau, J.T @ wrench + ctrl.nullspace_torque + ctrl.coriolis, atol=1e-8)


@pytest.mark.parametrize("q", [np.zeros(7), np.array([0.0, 1e-3, 0.0, -1e-3, 0.0, 1e-3, 0.0])])
def test_at_and_near_a_singularity_the_inertia_is_floored(robot, q):
    config = ImpedanceConfig()
    ctrl = controller(robot, config)
    ctrl.forward(q, np.full(7, 0.1))  # upright: joints 1 and 7 aligned, J M^-1 J^T (nearly) singular
    tau = ctrl.torque(hold_target(ctrl).with_reference(ctrl.position + [0.0, 0.0, 0.01], np.zeros(3)))
    assert ctrl.near_singular and np.all(np.isfinite(tau))
    Lambda = ctrl.cartesian_inertia
    assert np.linalg.eigvalsh(Lambda)[-1] <= 1.0 / config.inverse_inertia_floor * (1 + 1e-9)
    assert_double_diagonalization(ctrl.damping, K_MOTION, Lambda, config.zeta)


def test_the_floored_path_agrees_with_the_fast_path_away_from_singularities(robot):
    fast, floored = controller(robot), controller(robot, ImpedanceConfig(inverse_inertia_floor=0.07))
    for ctrl in (fast, floored):
        ctrl.forward(HOME_POSTURE + 0.05, np.full(7, 0.2))
        ctrl.torque(hold_target(ctrl).with_reference(ctrl.position + [0.02, 0.01, 0.0], [0.01, 0, 0]))
    assert floored.near_singular and not fast.near_singular
    assert np.linalg.eigvalsh(np.linalg.inv(fast.cartesian_inertia))[0] > 0.07  # so the floor changes nothing
    np.testing.assert_allclose(floored.damping, fast.damping, atol=1e-9)
    np.testing.assert_allclose(floored.unsaturated_torque, fast.unsaturated_torque, atol=1e-9)


def test_a_displaced_target_gives_a_restoring_wrench(robot):
    ctrl = controller(robot)
    ctrl.forward(HOME_POSTURE, np.zeros(7))
    K = cartesian_stiffness([1.0, 0.0], 600.0, 300.0)
    here = hold_target(ctrl, K)
    for offset, force in (([0.01, 0, 0], [6.0, 0, 0]), ([0, 0.01, 0], [0, 3.0, 0]), ([0, 0, -0.01], [0, 0, -7.5])):
        tau = ctrl.torque(here.with_reference(ctrl.position + offset, np.zeros(3)))
        np.testing.assert_allclose(ctrl.wrench, force + [0.0] * 3, atol=1e-9)
        acceleration = ctrl.jacobian @ np.linalg.solve(ctrl.mass_matrix, tau)
        assert acceleration[:3] @ offset > 0.0  # the tip accelerates toward the target
    tilted = ImpedanceTarget(ctrl.position, pin.exp3(np.array([0.02, 0.0, 0.0])) @ ctrl.rotation, np.zeros(3), K)
    ctrl.torque(tilted)
    np.testing.assert_allclose(ctrl.pose_error, [0, 0, 0, 0.02, 0, 0], atol=1e-12)
    np.testing.assert_allclose(ctrl.wrench, [0, 0, 0, 2.0, 0, 0], atol=1e-9)


def test_damping_opposes_the_velocity(robot):
    ctrl = controller(robot)
    for q in random_postures(5, seed=5):
        dq = np.random.default_rng(6).uniform(-0.5, 0.5, 7)
        ctrl.forward(q, dq)
        ctrl.torque(hold_target(ctrl))
        np.testing.assert_allclose(ctrl.velocity_error, -ctrl.twist, atol=1e-12)
        assert ctrl.wrench @ ctrl.twist < 0.0


def test_saturate_torque_limits_rate_then_magnitude():
    tau = saturate_torque([5.0, -5.0, 0.5, -0.5, 3.0, 0.0, -2.0], np.zeros(7))
    np.testing.assert_allclose(tau, [1.0, -1.0, 0.5, -0.5, 1.0, 0.0, -1.0])
    near_limit = TORQUE_LIMITS - 0.5
    np.testing.assert_allclose(saturate_torque(np.full(7, 100.0), near_limit), TORQUE_LIMITS)
    np.testing.assert_allclose(saturate_torque(np.full(7, -100.0), -near_limit), -TORQUE_LIMITS)
    np.testing.assert_allclose(saturate_torque(np.full(7, 100.0), np.zeros(7), max_delta=200.0), TORQUE_LIMITS)
    np.testing.assert_allclose(saturate_torque(np.full(7, 2.0), np.full(7, 2.5), max_delta=1.0), 2.0)


def test_saturate_torque_propagates_nan_and_checks_shapes():
    tau = saturate_torque([np.nan, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0], [0.0, np.nan, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert np.isnan(tau[:2]).all() and np.isfinite(tau[2:]).all()
    with pytest.raises(ValueError, match="one shape"):
        saturate_torque(np.zeros(7), np.zeros(6))


def test_the_tick_compiles_once_for_targets_and_trajectory_references(robot):
    """warm_up compiles the kernels a process's ticks then use, once: a target's own reference (read-only
    arrays) and a trajectory's (fresh arrays), a joint state's read-only q, dq and a simulator's views reach
    the kernels as one array type each."""
    from bresa_core import impedance, impedance_kernels

    model, _, frame = robot
    impedance.warm_up(model, frame)
    kernels = (
        impedance_kernels.impedance_torque,
        impedance_kernels.forward_terms,
        impedance_kernels.forward_tick,
        impedance_kernels.trajectory_torque,
    )
    compiled = [set(k.signatures) for k in kernels]
    ctrl = controller(robot)
    ctrl.forward(np.array(HOME_POSTURE), np.zeros(7))
    target = hold_target(ctrl)
    ctrl.torque(target)
    ctrl.torque(target, np.zeros(7), LinearTrajectory(ctrl.position, ctrl.position + 0.01, 0.1, 0.001).reference(3))
    ctrl.torque(target.with_reference(ctrl.position, np.zeros(3)), np.zeros(7))
    q, dq = np.array(HOME_POSTURE), np.zeros(7)  # a joint state's arrays are read-only (the contract's)
    q.setflags(write=False)
    dq.setflags(write=False)
    ctrl.forward(q, dq)
    ctrl.torque(target, np.zeros(7))
    wrench = np.zeros(6)
    wrench.setflags(write=False)
    ctrl.forward(q, dq, wrench, np.zeros(12))  # the simulation's read-only views, into the controller's s_hat
    ctrl.trajectory_torque(target, np.zeros(7), LinearTrajectory(ctrl.position, ctrl.position + 0.01, 0.1), 2)
    assert [set(k.signatures) for k in kernels] == compiled
    assert len(impedance_kernels.impedance_torque.signatures) == 1  # (every caller in this test run, one type)


def test_the_tick_kernels_give_the_numbers_of_the_law_s_own_calls(robot):
    """``trajectory_torque`` (the trajectory controller's tick) is ``torque`` at the trajectory's reference,
    and ``forward`` with a state fills [p, v, wrench], bit for bit, on and past the trajectory's end."""
    for i, q in enumerate(random_postures(4, seed=3)):
        dq = np.random.default_rng(i).normal(0.0, 0.3, 7)
        ctrl, wrench, state = controller(robot), np.arange(6.0) - 2.5, np.full(12, np.nan)
        ctrl.forward(q, dq, wrench, state)
        assert state.tolist() == [*ctrl.position, *ctrl.twist[:3], *wrench]
        target = hold_target(ctrl)
        path = LinearTrajectory(ctrl.position, ctrl.position + [0.02, -0.01, 0.0], 0.1)
        tau_prev = np.random.default_rng(i).normal(0.0, 1.0, 7)
        for k in (0, 1, path.ticks // 2, path.ticks, path.ticks + 5):
            expected = ctrl.torque(target, tau_prev, path.reference(k))
            assert ctrl.trajectory_torque(target, tau_prev, path, k).tolist() == expected.tolist()


def test_the_controller_saturates_when_given_the_last_command(robot):
    ctrl = controller(robot)
    ctrl.forward(HOME_POSTURE, np.zeros(7))
    far = hold_target(ctrl, cartesian_stiffness([1.0, 0.0], 3000.0, 3000.0)).with_reference(
        ctrl.position + [0.3, 0.0, 0.0], np.zeros(3)
    )
    assert np.abs(ctrl.torque(far)).max() > 5.0
    tau = ctrl.torque(far, np.zeros(7))
    assert np.abs(tau).max() == pytest.approx(1.0)
    assert np.all(np.abs(tau) <= 1.0)


def test_closed_loop_tracks_a_linear_trajectory_and_settles(robot):
    model, _, frame = robot
    ctrl = controller(robot)
    sim = model.createData()
    q, dq, dt = HOME_POSTURE.copy(), np.zeros(7), 0.001
    ctrl.forward(q, dq)
    start, rotation = ctrl.position, ctrl.rotation
    path = LinearTrajectory(start, start + [0.03, 0.03, -0.02], speed=0.05, dt=dt)
    target = ImpedanceTarget(start, rotation, np.zeros(3), ImpedanceConfig().stiffness([1.0, 1.0], 900.0, 600.0))
    tau, worst = np.zeros(7), 0.0
    for k in range(path.ticks + 1500):
        ctrl.forward(q, dq)
        reference, velocity = path.reference(k)
        tau = ctrl.torque(target.with_reference(reference, velocity), tau)
        dq = dq + dt * pin.aba(model, sim, q, dq, tau)  # zero gravity, as the driver compensates it
        q = q + dt * dq
        worst = max(worst, np.linalg.norm(ctrl.position - reference))
    assert worst < 0.003  # 1.4 mm with these gains
    np.testing.assert_allclose(ctrl.position, path.target, atol=1e-4)
    tilt = pin.log3(rotation @ ctrl.rotation.T)[:2]  # Kr_z = 0: only the tilt is held
    np.testing.assert_allclose(tilt, 0.0, atol=1e-4)


def test_config_and_target_validation_name_the_field(robot):
    for kwargs, field in (
        ({"Kz": -1.0}, "Kz"),
        ({"Kr": (1.0, 2.0)}, "Kr"),
        ({"zeta": float("nan")}, "zeta"),
        ({"dt": 0.0}, "dt"),
        ({"torque_limits": (87.0,) * 6}, "torque_limits"),
        ({"nullspace_stiffness": -1.0}, "nullspace_stiffness"),
        ({"torque_rate_limit": 0.0}, "torque_rate_limit"),
        ({"inverse_inertia_floor": 0.0}, "inverse_inertia_floor"),
    ):
        with pytest.raises(ValueError, match=field):
            ImpedanceConfig(**kwargs)
    config = ImpedanceConfig(Kr=[1, 2, 3], posture=list(HOME_POSTURE))
    assert config.Kr == (1.0, 2.0, 3.0) and config.max_torque_delta == pytest.approx(1.0)
    with pytest.raises(ValueError, match="posture"):
        controller(robot, ImpedanceConfig(posture=(0.0,) * 6, torque_limits=(1.0,) * 6))
    good = dict(position=np.zeros(3), rotation=np.eye(3), velocity=np.zeros(3), stiffness=K_MOTION)
    for field, bad in (
        ("position", [0.0, np.nan, 0.0]),
        ("rotation", 2 * np.eye(3)),
        ("velocity", np.zeros(2)),
        ("stiffness", np.triu(K_MOTION + 1.0)),
        ("stiffness", -K_MOTION),
    ):
        with pytest.raises(ValueError, match=field):
            ImpedanceTarget(**{**good, field: bad})
    target = ImpedanceTarget(**good)
    with pytest.raises(ValueError, match="velocity"):
        target.with_reference(np.zeros(3), [np.inf, 0.0, 0.0])
    assert not target.position.flags.writeable and not target.stiffness.flags.writeable
    # an action's target from a checked one: its rotation, at rest, the new stiffness (a copy, read-only)
    K = ImpedanceConfig().stiffness([1.0, 2.0], 900.0, 300.0)
    action = target.at_rest([0.1, 0.2, 0.3], K)
    full = ImpedanceTarget(np.array([0.1, 0.2, 0.3]), np.eye(3), np.zeros(3), K)
    for name in ("position", "rotation", "velocity", "stiffness", "_twist"):
        np.testing.assert_array_equal(getattr(action, name), getattr(full, name))
        assert not getattr(action, name).flags.writeable
    K[0, 0] = 0.0
    assert action.stiffness[0, 0] == full.stiffness[0, 0]
    for bad in ([0.0, np.nan, 0.0], np.zeros(2)):
        with pytest.raises(ValueError, match="position"):
            target.at_rest(bad, full.stiffness)
    with pytest.raises(ValueError, match="stiffness"):
        target.at_rest(np.zeros(3), np.eye(3))


def test_torque_needs_forward_first(robot):
    ctrl = controller(robot)
    with pytest.raises(RuntimeError, match="forward"):
        ctrl.torque(ImpedanceTarget(np.zeros(3), np.eye(3), np.zeros(3), K_MOTION))
    with pytest.raises(RuntimeError, match="forward"):
        ctrl.position
