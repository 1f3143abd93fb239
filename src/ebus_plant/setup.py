"""ament_python / pip build script for ebus_plant."""

from setuptools import find_packages, setup

PACKAGE = "ebus_plant"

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
    description="Electric city bus plant: 7-DOF body, Burckhardt tyres and roads, pneumatic brakes, motor, driveline, battery; and the plant node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": ["plant_node = ebus_plant.plant_node:main"],
    },
)
