from glob import glob

from setuptools import find_packages, setup

package_name = "bresa_controller"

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
    description="Bresa's control loop: minor actions, reflex check with the safety critic, Cartesian impedance.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "controller = bresa_controller.controller_node:main",
            "torque_guard = bresa_controller.torque_guard_node:main",
            "preflight = bresa_controller.preflight_node:main",
        ],
    },
)
