from glob import glob

from setuptools import find_packages, setup

package_name = "bresa_sim"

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
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bresa developers",
    maintainer_email="bresa@example.org",
    description="Bresa's simulated tasks: the 2-D navigation CMDP and the MuJoCo Franka maze.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "maze = bresa_sim.sim_node:main",
            "probe-arena = bresa_sim.nav.probe:main",
        ],
    },
)
