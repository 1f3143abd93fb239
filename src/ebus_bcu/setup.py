"""ament_python / pip build script for ebus_bcu."""

from setuptools import find_packages, setup

PACKAGE = "ebus_bcu"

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
    description="Brake control unit: phase-plane ABS, steady/dynamic torque split, baseline strategies, fail-safe; and the BCU node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": ["bcu_node = ebus_bcu.bcu_node:main"],
    },
)
