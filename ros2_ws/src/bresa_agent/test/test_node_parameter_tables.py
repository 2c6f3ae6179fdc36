"""The graph's nodes' parameter tables against the components they configure (pure: no node). A node refuses what
is outside a row's range itself (``ParameterSpec.check``, the descriptor's source too); here the other side:
whatever a row without further rules admits, up to its very ends, the node's components take as well, so that
the range ``ros2 param describe`` shows is the range the node runs with."""

import math

import pytest

from bresa_agent.graph.agent_parameters import AGENT_PARAMETERS
from bresa_controller.controller_parameters import CONTROLLER_PARAMETERS, controller_parameters
from bresa_controller.torque_guard import GUARD_PARAMETERS, GuardConfig
from bresa_msgs_py.parameter_table import defaults
from bresa_msgs_py.topics import TopicNames
from bresa_sim.maze.physics import FT_TIME_CONSTANT, Pushes, check_ft_time_constant
from bresa_sim.sim_parameters import SIM_PARAMETERS

TABLES = {
    "controller": CONTROLLER_PARAMETERS,
    "sim": SIM_PARAMETERS,
    "agent": AGENT_PARAMETERS,
    "torque_guard": GUARD_PARAMETERS,
    "topics": TopicNames.parameter_table(),
}


def _ends(row) -> list:
    """The extreme values a row admits: its closed ends, just inside an open one, far out where it is unbounded."""
    step = 1e-6 if row.is_float else 1
    low = None if row.low is None else row.low + (step if row.low_open else 0)
    high = row.high if row.high is not None else (None if row.low is None else (1e6 if row.is_float else 10**6))
    return [v for v in (low, high) if v is not None]


def _free_rows(table):
    """The rows whose range is the whole rule (no other parameter, no length in it)."""
    return [row for row in table.values() if (row.low is not None or row.high is not None) and not row.constraints]


@pytest.mark.parametrize("node", sorted(TABLES))
def test_every_row_is_described_read_only_and_its_default_keeps_its_own_range(node):
    for row in TABLES[node].values():
        assert row.description.strip() and row.read_only, row.name
        assert row.check(row.default) == row.default, row.name


@pytest.mark.parametrize("node", sorted(TABLES))
def test_every_quantity_has_its_range_in_its_descriptor(node):
    """A row with a unit (s, N, m/s) is a quantity: its range is in the ParameterDescriptor that ``ros2 param
    describe`` shows (and that test_node_parameters.py reads back from the running node), as a ROS range or,
    where a ROS range cannot hold it (an open end), in its additional constraints."""
    from bresa_msgs_py.parameters import descriptor

    for row in TABLES[node].values():
        if row.unit:
            d = descriptor(row)
            ranges = [*d.floating_point_range, *d.integer_range]
            assert row.rule(), f"{node}: {row.name} ({row.unit}) has no range"
            assert ranges or row.rule() in d.additional_constraints, row.name


def test_an_actions_time_limit_is_positive_and_at_least_one_tick():
    row = CONTROLLER_PARAMETERS["action_time"]
    assert (row.low, row.low_open, row.unit) == (0.0, True, "s")
    with pytest.raises(ValueError, match="action_time must be finite and > 0 s, got 0.0"):
        row.check(0.0)
    with pytest.raises(ValueError, match=r"action_time must be at least one tick \(0.001 s\), got 0.0005"):
        controller_parameters({**defaults(CONTROLLER_PARAMETERS), "action_time": row.check(0.0005)})


@pytest.mark.parametrize("row", _free_rows(CONTROLLER_PARAMETERS), ids=lambda r: r.name)
def test_the_controller_takes_each_value_its_table_admits(row):
    for value in _ends(row):
        values = {**defaults(CONTROLLER_PARAMETERS), row.name: type(row.default)(value)}
        controller_parameters({name: CONTROLLER_PARAMETERS[name].check(v) for name, v in values.items()})


def test_the_controller_table_holds_every_setting_of_its_record_and_the_record_its_defaults():
    record = controller_parameters(defaults(CONTROLLER_PARAMETERS))
    assert (record.eps_safe, record.force_limit, record.limits.dp_max) == (0.45, 30.0, 0.03)
    assert (record.trajectory.speed, record.action_time, record.trajectory.minor_action) == (0.05, 1.5, "from_tip")
    with pytest.raises(KeyError):  # (a row missing from the table would be a KeyError in the record)
        controller_parameters({k: v for k, v in defaults(CONTROLLER_PARAMETERS).items() if k != "eps_safe"})


def test_the_sims_components_take_each_value_its_table_admits_and_share_its_defaults():
    free = {row.name: row for row in _free_rows(SIM_PARAMETERS)}
    assert {"push_force", "push_rate", "push_duration", "ft_time_constant", "perturbation_duration"} <= set(free)
    for name in ("force", "rate", "duration"):
        for value in _ends(free[f"push_{name}"]):
            Pushes(**{name: value})
    for value in _ends(free["ft_time_constant"]):
        check_ft_time_constant(value)
    pushes = Pushes()
    assert (SIM_PARAMETERS["push_force"].default, SIM_PARAMETERS["push_rate"].default) == (pushes.force, pushes.rate)
    assert SIM_PARAMETERS["push_duration"].default == pushes.duration
    assert SIM_PARAMETERS["ft_time_constant"].default == FT_TIME_CONSTANT
    with pytest.raises(ValueError, match="push_rate must be finite and > 0 1/s, got 0.0"):
        SIM_PARAMETERS["push_rate"].check(0.0)


def test_the_torque_guard_takes_each_value_its_table_admits():
    for value in _ends(GUARD_PARAMETERS["deadline"]):
        GuardConfig(deadline=value, repeat=max(value, GuardConfig().repeat))
    for value in _ends(GUARD_PARAMETERS["repeat"]):
        GuardConfig(deadline=min(value, GuardConfig().deadline), repeat=value)
    with pytest.raises(ValueError, match=r"deadline must be in \(0, 1\] s, got 0.0"):
        GUARD_PARAMETERS["deadline"].check(0.0)
    assert math.isclose(GUARD_PARAMETERS["deadline"].default, GuardConfig().deadline)
