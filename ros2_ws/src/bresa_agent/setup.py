from glob import glob

from setuptools import find_packages, setup

package_name = "bresa_agent"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    include_package_data=True,
    package_data={"": ["*.yaml", "*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/studies", glob("config/studies/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bresa developers",
    maintainer_email="bresa@example.org",
    description="Bresa's decision loop: SAC task policy, DDPG recovery policy, safety critic, training and evaluation.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "bresa = bresa_agent.cli:main",
            "train = bresa_agent.training.train:main",
            "compare = bresa_agent.experiments.compare:main",
            "evaluate = bresa_agent.training.evaluate:main",
            "bench = bresa_agent.bench.benchmarks:main",
            "launch = bresa_agent.graph.launcher:main",
            "record = bresa_agent.graph.record_node:main",
            "study = bresa_agent.experiments.study:main",
            "report = bresa_agent.experiments.report:main",
            "results = bresa_agent.experiments.results_export:main",
            "tune = bresa_agent.experiments.tune:main",
            "trigger = bresa_agent.graph.trigger:main",
            "faults = bresa_agent.faults.catalogue_command:main",
            "offline = bresa_agent.experiments.offline_command:main",
        ],
    },
)
