from setuptools import find_packages, setup

package_name = "bresa_core"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bresa developers",
    maintainer_email="bresa@example.org",
    description="Bresa's fast loop and what it runs on: the control loop, the reflex, the robot model, the impedance law.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
)
