"""Electric city bus plant: 7-DOF body, Burckhardt tyres and roads, pneumatic brakes, motor, driveline, battery; and the plant node."""
