"""The maze graph as data (GraphConfig, NodeSpec: which processes, which parameters and arguments) and
the launch file that ``ros2 launch`` reads (`bresa launch`: ``test_launcher``; the MCAP recorder:
``test_mcap_recording``)."""

import importlib.util
import sys
import types
from pathlib import Path

import pytest

from bresa_agent.graph import node_specs
from bresa_agent.graph.node_specs import GraphConfig, NodeSpec

from ros_domains import ros_domain

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "launch" / "maze.launch.py"


def by_name(config):
    return {spec.name: spec for spec in node_specs.nodes(config)}


@pytest.fixture(scope="module")
def maze_b(tmp_path_factory):
    """Another maze: the shipped one moved by (+20, +30) mm and up by 20 mm, with a 30 mm goal radius."""
    import yaml

    from bresa_msgs_py.share import config_file

    data = yaml.safe_load(config_file("bresa_sim", "maze_layout.yaml").read_text())
    data.update(
        origin=[data["origin"][0] + 0.02, data["origin"][1] + 0.03], floor_z=data["floor_z"] + 0.02, goal_radius=0.03
    )
    path = tmp_path_factory.mktemp("layouts") / "maze_b.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


# --- GraphConfig and NodeSpec ----------------------------------------------------------------------------


def test_default_graph_is_three_nodes_in_lockstep_with_the_sim_publishing_its_clock():
    specs = node_specs.nodes(GraphConfig())
    assert [(s.package, s.executable, s.name) for s in specs] == [
        ("bresa_sim", "maze", "bresa_sim"),
        ("bresa_controller", "controller", "bresa_controller"),
        ("bresa_agent", "train", "bresa_agent"),
    ]
    sim, controller, agent = specs
    assert sim.parameters == {"mode": "lockstep", "seed": 0, "use_sim_time": False}  # it publishes /clock
    # controller and agent on wall time (a /clock callback per tick would cost each of them part of its 1 ms budget);
    # no state-age check in lockstep, where the sim waits for the controller
    assert controller.parameters["use_sim_time"] is False and agent.parameters["use_sim_time"] is False
    assert controller.parameters["max_state_age"] == 0.0
    assert controller.parameters["reflex"] is True and controller.parameters["dry_run"] is False
    assert "eps_safe" not in controller.parameters  # None: the task YAML's
    assert agent.arguments == [
        "--transport",
        "ros",
        "--task",
        "maze",
        "--method",
        "bresa",
        "--seeds",
        "0",
        "--episodes",
        "500",
        "--out",
        "runs/graph",
    ]


def test_on_the_robot_there_is_no_sim_and_the_shipped_franka_files_set_the_nodes():
    """``mode:=robot``: the controller with franka.yaml's settings (dry run, SCHED_FIFO, half speed, the
    F/T loss check, the state-age check) under the graph's own, the agent with franka_agent.yaml's (no sim
    node, the operator's reset); a launch argument or ``controller.<key>:=`` still wins."""
    specs = node_specs.nodes(GraphConfig.from_arguments(["mode:=robot", "run:=runs/maze/bresa"]))
    assert [(s.package, s.executable, s.name) for s in specs] == [
        ("bresa_controller", "torque_guard", "bresa_torque_guard"),
        ("bresa_controller", "controller", "bresa_controller"),
        ("bresa_agent", "evaluate", "bresa_agent"),
    ]
    guard, controller, agent = (s.parameters for s in specs)
    # franka_ros2's topics (franka.yaml): the 1 kHz joint states, the broadcaster's best-effort wrench, the FR3
    # joints; the torques through the guard, whose input is the controller's output
    assert controller["topics.joint_states"] == "/franka/joint_states"
    assert controller["topics.wrench"] == "/franka_robot_state_broadcaster/external_wrench_in_base_frame"
    assert controller["wrench_best_effort"] is True and controller["joint_names"][0] == "fr3_joint1"
    assert "base" in controller["world_frames"]
    assert guard["input_topic"] == controller["topics.effort_commands"] == "/bresa/torque_guard/commands"
    assert "topics.joint_states" not in agent  # the driver's topics are the controller's alone
    moved = node_specs.nodes(
        GraphConfig.from_arguments(["mode:=robot", "topics.effort_commands:=/guard/in", "guard.deadline:=0.004"])
    )
    assert moved[0].parameters["input_topic"] == moved[1].parameters["topics.effort_commands"] == "/guard/in"
    assert moved[0].parameters["deadline"] == 0.004
    with pytest.raises(ValueError, match="guard.input_topic is set by the graph"):
        GraphConfig.from_arguments(["mode:=robot", "guard.input_topic:=/x"])
    with pytest.raises(ValueError, match="the torque guard runs on the robot only"):
        GraphConfig.from_arguments(["guard.deadline:=0.004"])
    franka = node_specs.robot_parameters("bresa_controller")
    assert franka["dry_run"] is True and franka["speed"] == 0.05 and franka["max_wrench_age"] == 0.05
    assert controller["dry_run"] is True and controller["thread_priority"] == 50 and controller["speed"] == 0.05
    assert controller["max_state_age"] == 0.01 and controller["max_wrench_age"] == 0.05
    assert controller["critic_path"] == ""  # not franka.yaml's: the agent sends the run's critic
    assert agent["sim_node"] == "" and agent["reset_service"] == ""
    specs = node_specs.nodes(
        GraphConfig.from_arguments(
            ["mode:=robot", "dry_run:=false", "controller.speed:=0.03", "agent.reset_service:=/bresa_controller/home"]
        )
    )
    controller, agent = (s.parameters for s in specs[1:])
    assert controller["dry_run"] is False and controller["speed"] == 0.03
    assert agent["reset_service"] == "/bresa_controller/home"
    # training on the robot trains in the robot's settings (the agent refuses a run whose env differs from
    # the controller's), a set:= first
    args = node_specs.nodes(GraphConfig.from_arguments(["mode:=robot", "set:=env.speed=0.08"]))[-1].arguments
    sets = [args[i + 1] for i, a in enumerate(args) if a == "--set"]
    assert "env.speed=0.08" in sets and "env.action_time=1.5" in sets and "env.speed=0.05" not in sets
    from bresa_agent.config import load_run_config

    run = load_run_config("maze", "bresa", overrides=sets)
    controller = node_specs.nodes(GraphConfig.from_arguments(["mode:=robot", "set:=env.speed=0.08"]))[1].parameters
    assert (
        node_specs.env_differences(
            vars(run.env), {k: controller[k] for k in node_specs.NODE_ENV_KEYS[node_specs.CONTROLLER]}
        )
        == {}
    )
    with pytest.raises(ValueError, match="mode:=robot starts no sim node: sim.push_force has none"):
        GraphConfig.from_arguments(["mode:=robot", "sim.push_force:=5.0"])
    # the sim's modes keep the sim's defaults: no dry run unless asked
    assert by_name(GraphConfig())["bresa_controller"].parameters["dry_run"] is False


def test_resume_continues_a_training_or_a_model_test_from_its_checkpoints():
    train = node_specs.nodes(GraphConfig.from_arguments(["out:=runs/x", "resume:=true"]))[-1]
    assert train.executable == "train" and train.arguments[-1] == "--resume"
    test = node_specs.nodes(GraphConfig.from_arguments(["run:=runs/x", "resume:=true"]))[-1]
    assert test.executable == "evaluate" and test.arguments[-1] == "--resume"
    assert "--resume" not in node_specs.nodes(GraphConfig())[-1].arguments
    with pytest.raises(ValueError, match="resume must be true or false, got 'later'"):
        GraphConfig.from_arguments(["resume:=later"])


def test_realtime_baseline_evaluation_and_overrides(maze_b):
    nodes = by_name(
        GraphConfig(
            mode="realtime",
            method="baseline",
            eps_safe=0.3,
            seed=4,
            episodes=7,
            critic_path="/tmp/q.pt",
            dry_run=True,
            topics={"joint_states": "/robot/joints"},
            sim_params={"layout": maze_b, "perturbation_duration": 0.5},
            sets=("agent.batch_size=32",),
        )
    )
    assert all(not spec.parameters["use_sim_time"] for spec in nodes.values())
    controller = nodes["bresa_controller"].parameters
    assert controller["reflex"] is False and controller["eps_safe"] == 0.3 and controller["dry_run"] is True
    assert controller["critic_path"] == "/tmp/q.pt"
    assert all(spec.parameters["topics.joint_states"] == "/robot/joints" for spec in nodes.values())
    assert nodes["bresa_sim"].parameters["layout"] == maze_b and nodes["bresa_sim"].parameters["seed"] == 4
    args = nodes["bresa_agent"].arguments
    assert args[args.index("--method") + 1] == "baseline" and args[args.index("--episodes") + 1] == "7"
    assert args[-4:] == ["--set", "agent.batch_size=32", "--set", "agent.eps_safe=0.3"]  # the agent agrees
    evaluate = by_name(GraphConfig(run="runs/x", episodes=200))["bresa_agent"]
    assert (evaluate.executable, evaluate.arguments) == (
        "evaluate",
        ["--transport", "ros", "--run", "runs/x", "--episodes", "200"],
    )
    # eps_safe given only as a training override reaches the controller too
    assert by_name(GraphConfig(sets=("agent.eps_safe=0.2",)))["bresa_controller"].parameters["eps_safe"] == 0.2


def test_the_controllers_goal_and_homing_follow_the_sims_layout(maze_b):
    """The sim's maze sets the controller's goal region, tip height and homing (start, height over the
    walls), unless the controller is told otherwise; on the robot, franka.yaml's (the real maze's)."""
    shipped = by_name(GraphConfig())["bresa_controller"].parameters
    assert shipped["goal"] == pytest.approx([0.5035, 0.1, 0.02]) and shipped["tip_z"] == pytest.approx(0.11)
    assert shipped["home_start"] == pytest.approx([0.40, -0.10, 0.11])
    assert shipped["home_clearance_z"] == pytest.approx(0.16)  # walls' top at 0.14
    moved = by_name(GraphConfig(sim_params={"layout": maze_b}))["bresa_controller"].parameters
    assert moved["goal"] == pytest.approx([0.5235, 0.13, 0.03]) and moved["tip_z"] == pytest.approx(0.13)
    assert moved["home_start"] == pytest.approx([0.42, -0.07, 0.13])
    assert moved["home_clearance_z"] == pytest.approx(0.18)
    # a training's set:=env.layout=... is the sim's layout too; an explicit controller.goal wins
    trained = by_name(GraphConfig(sets=(f"env.layout={maze_b}",), controller_params={"goal": [0.5, 0.1, 0.01]}))
    assert trained["bresa_sim"].parameters["layout"] == maze_b
    assert trained["bresa_controller"].parameters["goal"] == [0.5, 0.1, 0.01]
    assert trained["bresa_controller"].parameters["home_start"] == pytest.approx([0.42, -0.07, 0.13])
    robot = by_name(GraphConfig(mode="robot"))["bresa_controller"].parameters
    assert robot["goal"] == node_specs.robot_parameters("bresa_controller")["goal"] == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="sim.layout 'no_such_maze.yaml'"):
        node_specs.nodes(GraphConfig(sim_params={"layout": "no_such_maze.yaml"}))
    broken = Path(maze_b).with_name("broken.yaml")
    broken.write_text("origin: [0, 0\nspheres: {")
    with pytest.raises(ValueError, match="broken.yaml.*not YAML"):
        node_specs.nodes(GraphConfig(sim_params={"layout": str(broken)}))
    with pytest.raises(ValueError, match="expected a YAML path or a file name"):  # sim.layout:=5 (a number)
        node_specs.nodes(GraphConfig(sim_params={"layout": 5.0}))


def test_a_model_tests_reflex_fires_at_the_runs_threshold(tmp_path):
    """run:=DIR: the controller's eps_safe is the run's (a run trained at 0.3 is not tested at the
    controller.yaml's 0.45), unless eps_safe:= names the test's own."""
    import yaml

    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"method": "bresa", "agent": {"eps_safe": 0.3}, "env": {}}))
    assert by_name(GraphConfig(run=str(tmp_path)))["bresa_controller"].parameters["eps_safe"] == 0.3
    other = GraphConfig(run=str(tmp_path), eps_safe=0.6)
    assert by_name(other)["bresa_controller"].parameters["eps_safe"] == 0.6
    assert "eps_safe" not in by_name(GraphConfig())["bresa_controller"].parameters  # training: controller.yaml's


def test_the_graphs_default_layout_is_the_sims():
    from bresa_sim.maze.env import MazeConfig

    assert node_specs.DEFAULT_LAYOUT == MazeConfig().layout


def test_the_runs_env_settings_reach_the_controller_and_the_sim(tmp_path):
    import yaml

    # training: the env. overrides go to the agent and to the node that runs them (a float parameter each)
    nodes = by_name(
        GraphConfig.from_arguments(
            [
                "set:=env.speed=0.05",
                "set:=env.action_time=2",
                "set:=env.minor_action=from_tip",
                "set:=env.ft_time_constant=0",
                "set:=env.horizon=10",
                "set:=agent.batch_size=32",
                "set:=env.push_force=5",
                "controller.tolerance:=0.003",
            ]
        )
    )
    controller, sim = nodes["bresa_controller"].parameters, nodes["bresa_sim"].parameters
    assert controller["speed"] == 0.05 and controller["action_time"] == 2.0 and type(controller["action_time"]) is float
    assert controller["minor_action"] == "from_tip" and controller["tolerance"] == 0.003
    assert sim["ft_time_constant"] == 0.0 and type(sim["ft_time_constant"]) is float
    assert sim["push_force"] == 5.0 and type(sim["push_force"]) is float and "push_force" not in controller
    assert "horizon" not in controller and "horizon" not in sim  # the agent's alone
    assert nodes["bresa_agent"].arguments.count("--set") == 7  # all of them, to the agent
    # a node parameter named explicitly wins (the agent then refuses the disagreement)
    assert (
        by_name(GraphConfig.from_arguments(["set:=env.speed=0.05", "controller.speed:=0.08"]))[
            "bresa_controller"
        ].parameters["speed"]
        == 0.08
    )
    explicit = by_name(GraphConfig.from_arguments(["sim.push_force:=5", "controller.kr:=[100, 100, 0]"]))
    assert type(explicit["bresa_sim"].parameters["push_force"]) is float  # the nodes' doubles, not ints
    assert explicit["bresa_controller"].parameters["kr"] == [100.0, 100.0, 0.0]
    # numbers in exponent form, which PyYAML reads as strings, are the nodes' doubles too
    exponent = by_name(
        GraphConfig.from_arguments(
            [
                "set:=env.push_force=1e1",
                "controller.force_limit:=3e1",
                "set:=env.kr=[1e2, 1e2, 0]",
                "sim_params:={ft_time_constant: 5e-3}",
            ]
        )
    )
    assert exponent["bresa_sim"].parameters["push_force"] == 10.0
    assert exponent["bresa_sim"].parameters["ft_time_constant"] == 0.005
    assert exponent["bresa_controller"].parameters["force_limit"] == 30.0
    assert exponent["bresa_controller"].parameters["kr"] == [100.0, 100.0, 0.0]
    # a model test: the run's own env, from its config.yaml
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(
        yaml.safe_dump(
            {
                "task": "maze",
                "env": {
                    "speed": 0.05,
                    "kr": [100, 100, 0],
                    "minor_action": "from_tip",
                    "randomize_spheres": False,
                    "horizon": 300,
                },
            }
        )
    )
    nodes = by_name(GraphConfig(run=str(run)))
    assert nodes["bresa_controller"].parameters["kr"] == [100.0, 100.0, 0.0]
    assert nodes["bresa_controller"].parameters["reflex"] is True  # no method in that file: method:='s
    (run / "config.yaml").write_text(yaml.safe_dump({"task": "maze", "method": "baseline", "env": {"speed": 0.05}}))
    assert by_name(GraphConfig(run=str(run)))["bresa_controller"].parameters["reflex"] is False  # the run's method
    assert (
        by_name(GraphConfig.from_arguments([f"run:={run}", "method:=baseline"]))["bresa_controller"].parameters[
            "reflex"
        ]
        is False
    )
    with pytest.raises(ValueError, match="method:=bresa, but .* is a baseline run"):  # not a silent reflex
        node_specs.nodes(GraphConfig.from_arguments([f"run:={run}", "method:=bresa"]))
    assert GraphConfig.from_arguments(["method:="]).method is None  # the launch file's default: the run's
    (run / "config.yaml").write_text(
        yaml.safe_dump(
            {
                "task": "maze",
                "env": {
                    "speed": 0.05,
                    "kr": [100, 100, 0],
                    "minor_action": "from_tip",
                    "randomize_spheres": False,
                    "horizon": 300,
                },
            }
        )
    )
    nodes = by_name(GraphConfig(run=str(run)))
    assert (
        nodes["bresa_controller"].parameters["speed"] == 0.05
        and nodes["bresa_sim"].parameters["randomize_spheres"] is False
    )
    # the agent's check: where a node's value is not the run's
    assert node_specs.env_differences(
        {
            "speed": 0.1,
            "kr": (100.0, 100.0, 0.0),
            "minor_action": "reference",
            "randomize_spheres": True,
            "reflex": True,
        },
        {
            "speed": 0.1 + 1e-12,
            "kr": [100.0, 100.0, 0.0],
            "minor_action": "from_tip",
            "randomize_spheres": True,
            "reflex": False,
            "not_reported": None,
        },
    ) == {"minor_action": ("from_tip", "reference"), "reflex": (False, True)}


def test_from_arguments_reads_launch_arguments():
    config = GraphConfig.from_arguments(
        [
            "mode:=realtime",
            "method=baseline",
            "episodes:=3",
            "seed:=2",
            "eps_safe:=0.4",
            "dry_run:=True",
            "out:=runs/a",
            "topics.wrench:=/ft/w",
            "sim.randomize_spheres:=false",
            "controller.kp:=[1, 2.5]",
            "set:=agent.hidden=[32,32]",
            "set:=env.horizon=10",
            "critic_path:=",
        ]
    )
    assert config == GraphConfig(
        mode="realtime",
        method="baseline",
        episodes=3,
        seed=2,
        eps_safe=0.4,
        dry_run=True,
        out="runs/a",
        topics={"wrench": "/ft/w"},
        sim_params={"randomize_spheres": False},
        controller_params={"kp": [1.0, 2.5]},
        sets=("agent.hidden=[32,32]", "env.horizon=10"),
    )
    assert GraphConfig.from_arguments(["eps_safe:=", "sets:=[]", "topics:={}"]) == GraphConfig()
    assert GraphConfig.from_arguments(["episodes:=5", "episodes:=6"]).episodes == 6  # the last one wins


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["mode:=fast"], "unknown mode 'fast'"),
        (["method:=sac"], "unknown method 'sac'"),
        (["episodes:=zero"], "episodes must be an integer, got 'zero'"),
        (["episodes:=0"], "episodes must be an integer >= 1, got 0"),
        (["eps_safe:=1.5"], "eps_safe must be a number in [0, 1] or None, got 1.5"),
        (["dry_run:=maybe"], "dry_run must be true or false, got 'maybe'"),
        (["speed:=3"], "unknown graph argument 'speed'"),
        (["episodes"], "argument 'episodes' is not key:=value"),
        (["topics.nope:=/x"], "unknown topic parameter 'nope'"),
        (["topics.wrench:=not a topic"], "not a valid ROS topic name: 'not a topic'"),
        (["sim.mode:=realtime"], "sim.mode is set by the graph; use mode:=... instead"),
        (["controller.gains:=[]"], "controller.gains: a ROS parameter cannot be an empty list"),
        (["agent.x:={a: 1}"], "agent.x: {'a': 1} is not a bool, int, float, string"),
        (["run:=runs/x", "set:=agent.lr=1"], "sets apply to training"),
        (["eps_safe:=0.3", "set:=agent.eps_safe=0.4"], "eps_safe=0.3 and set agent.eps_safe=0.4 disagree"),
    ],
)
def test_bad_arguments_are_value_errors_naming_the_value(arguments, message):
    with pytest.raises(ValueError) as err:
        GraphConfig.from_arguments(arguments)
    assert message in str(err.value)


def test_graph_methods_are_the_agents():
    from bresa_agent.config import METHODS

    assert node_specs.METHODS == METHODS


def test_parameters_reach_a_node_with_their_types(monkeypatch):
    """ros_arguments() as rcl parses it: each parameter comes back with its value and ROS type."""
    import rclpy
    from rclpy.node import Node

    monkeypatch.setenv("ROS_DOMAIN_ID", ros_domain(34))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    params = {
        "s": "runs/graph",
        "empty": "",
        "looks_bool": "true",
        "looks_float": "1e-05",
        "quote": "it's",
        "b": True,
        "i": 3,
        "f": 1.0,
        "tiny": 1e-05,
        "fl": [0.5, 1.0],
        "il": [1, 2],
        "sl": ["a", "b c"],
    }
    spec = NodeSpec("pkg", "exe", "renamed_node", params, [])
    context = rclpy.Context()
    rclpy.init(args=["x", *node_specs.ros_arguments(spec)], context=context)
    try:
        node = Node("original", context=context, automatically_declare_parameters_from_overrides=True)
        assert node.get_name() == "renamed_node"
        got = {name: node.get_parameter(name).value for name in params}
        assert got == {k: (list(v) if isinstance(v, list) else v) for k, v in params.items()}
        assert all(type(got[k]) is type(params[k]) for k in params if not isinstance(params[k], list))
        node.destroy_node()
    finally:
        context.try_shutdown()


# --- the launch file ---------------------------------------------------------------------------------------


def test_launch_file_imports_and_names_the_three_nodes():
    spec = importlib.util.spec_from_file_location("maze_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # without `launch` installed: it imports launch lazily
    assert module.NODE_NAMES == ("bresa_sim", "bresa_controller", "bresa_agent")
    assert [exe for _, exe, _ in module.NODES] == ["maze", "controller", "train"]
    assert callable(module.generate_launch_description)
    # the declared defaults read back as the default config
    defaults = [f"{key}:={module._default_text(key)}" for key in GraphConfig.keys()]
    assert GraphConfig.from_arguments(defaults) == GraphConfig()
    if importlib.util.find_spec("launch") is None:
        with pytest.raises(ImportError):
            module.generate_launch_description()
    else:
        assert len(module.generate_launch_description().entities) == len(GraphConfig.keys()) + 2


def _stub_launch(monkeypatch):
    """Minimal `launch` / `launch_ros` modules that record what the launch file builds."""

    class Action:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration(Action):
        def perform(self, context):
            return context.launch_configurations[self.args[0]]

    class LaunchDescription(Action):
        @property
        def entities(self):
            return self.args[0]

    modules = {
        "launch": {"LaunchDescription": LaunchDescription},
        "launch.actions": {"DeclareLaunchArgument": Action, "OpaqueFunction": Action},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Action},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)


def test_launch_file_builds_one_node_per_spec_from_its_arguments(monkeypatch, maze_b):
    _stub_launch(monkeypatch)
    spec = importlib.util.spec_from_file_location("maze_launch_stubbed", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    entities = module.generate_launch_description().entities
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities[:-1]}
    assert set(declared) == {*GraphConfig.keys(), "set"}
    # (the dotted arguments are undeclared ones: ros2 launch keeps them among the configurations too)
    given = {
        **declared,
        "mode": "realtime",
        "method": "baseline",
        "eps_safe": "0.3",
        "set": "env.horizon=9",
        "sim_params": f"{{layout: {maze_b}}}",
        "topics.wrench": "/ft/wrench",
        "controller.thread_priority": "0",
        "agent.reset_service": "/bresa_controller/home",
    }
    nodes = entities[-1].kwargs["function"](types.SimpleNamespace(launch_configurations=given))
    expected = node_specs.nodes(
        GraphConfig(
            mode="realtime",
            method="baseline",
            eps_safe=0.3,
            sets=("env.horizon=9",),
            sim_params={"layout": maze_b},
            topics={"wrench": "/ft/wrench"},
            controller_params={"thread_priority": 0},
            agent_params={"reset_service": "/bresa_controller/home"},
        )
    )
    assert [
        (n.kwargs["package"], n.kwargs["executable"], n.kwargs["name"], n.kwargs["parameters"], n.kwargs["arguments"])
        for n in nodes
    ] == [(s.package, s.executable, s.name, [s.parameters], s.arguments) for s in expected]
    with pytest.raises(ValueError, match="unknown graph argument 'controler.tip_z'"):  # a typo: refused, not dropped
        entities[-1].kwargs["function"](types.SimpleNamespace(launch_configurations={**given, "controler.tip_z": "1"}))
    with pytest.raises(ValueError, match="unknown mode 'fast'"):
        entities[-1].kwargs["function"](types.SimpleNamespace(launch_configurations={**declared, "mode": "fast"}))
