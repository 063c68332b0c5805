"""The codes of the particles' `kind` array, one definition for the particles, the neighbour
search and the pair loops."""

FLUID = 0
WALL = 1  # a wall ghost of the solid (§3.5.1): fixed, or a piston moving at its wall_u
