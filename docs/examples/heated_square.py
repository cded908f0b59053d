# # Write your own scene: a heated square
#
# A 1 m x 1 m thermo-elastic square is brought to ΔT = 50 K on all four sides (steady
# heat conduction: T = ΔT everywhere). Held by rollers on two sides only it expands
# freely, ε = β ΔT 1 and σ = 0; held by rollers on all four it cannot move, u = 0 and
# σ = -2 K β ΔT 1 (the 2D law of fe2dem.elastic, K = E / (2 (1 - ν))). Both are exact, so
# the computed strain and stress must match them to rounding.

# +
import numpy as np
import ufl
from mpi4py import MPI

from fe2dem import (BOTTOM, LEFT, RIGHT, TOP, HeatOptions, Roller, Scene, Temperature,
                    ThermoElastic, TimeStepping, rectangle)

E, nu, beta, dT = 10e6, 0.25, 1e-4, 50.0          # Pa, -, 1/K, K
mesh, cell_tags, facet_tags = rectangle.build(4, 4, 1.0, 1.0, comm=MPI.COMM_WORLD)
heated = [Temperature(side, dT) for side in (LEFT, RIGHT, BOTTOM, TOP)]


def heated_square(rollers):
    """Strain (n, 2, 2) and stress (n, 2, 2) at the Gauss points after one steady step;
    ``rollers``: (side, fixed component) pairs."""
    material = ThermoElastic(E, nu, beta, conductivity=2.4, heat_capacity=2e6)
    scene = Scene(mesh, facet_tags, material, heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=heated, stepping=TimeStepping(verbose=False),
                  mechanical_bcs=[Roller(side, c) for side, c in rollers])
    scene.step()
    return scene.spaces.evaluate(ufl.sym(ufl.grad(scene.u))), scene.stress


free_strain, free_stress = heated_square([(LEFT, 0), (BOTTOM, 1)])
held_strain, held_stress = heated_square([(LEFT, 0), (RIGHT, 0), (BOTTOM, 1), (TOP, 1)])
# -

# ## Compare with the closed form

# +
K = E / (2 * (1 - nu))
error_free = np.abs(free_strain - beta * dT * np.eye(2)).max() / (beta * dT)
error_held = np.abs(held_stress + 2 * K * beta * dT * np.eye(2)).max() / (2 * K * beta * dT)
if MPI.COMM_WORLD.rank == 0:
    print(f"free: max |ε - β ΔT 1| / (β ΔT) = {error_free:.1e}; "
          f"held: max |σ + 2 K β ΔT 1| / (2 K β ΔT) = {error_held:.1e}")
# -
