"""ament_python / pip build script for ebus_mcu."""

from setuptools import find_packages, setup

PACKAGE = "ebus_mcu"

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
    description="Motor control unit: torque envelope, battery limits, CAN status; and the MCU node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": ["mcu_node = ebus_mcu.mcu_node:main"],
    },
)
