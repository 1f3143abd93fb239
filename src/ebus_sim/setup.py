"""ament_python / pip build script for ebus_sim."""

from setuptools import find_packages, setup

PACKAGE = "ebus_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    package_data={PACKAGE: ["*.dbc", "*.yaml"]},
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ebus-abs team",
    maintainer_email="team@ebus-abs.invalid",
    description="ebus-abs bring-up and tooling: scenarios, graph runner, lockstep clock, MCAP recorder and replayer, metrics, reports, the ebus CLI.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": ["ebus = ebus_sim.cli:main"],
    },
)
