"""The plant: MuJoCo simulation, what its sensors measure (contact wrenches, COPs), pushes, falls."""
