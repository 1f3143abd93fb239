"""ament_python / pip build script for ebus_msgs_py."""

from setuptools import find_packages, setup

PACKAGE = "ebus_msgs_py"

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
    description="The ebus-abs contract: CAN matrix (DBC), E2E-protected frame codecs, topic table, QoS, units.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [],
    },
)
