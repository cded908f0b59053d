# # Write your own material: a surrogate of a granular assembly
#
# A Gauss-point material serves all the Gauss points of a process as arrays, through the
# door of fe2dem/material.py: ``n_points``, ``committed()``, ``update(grad_du,
# temperature)``, ``commit()`` and ``outputs()``. This one is a 20-line surrogate of a
# DEM RVE that softens in shear,
#
#     σ = -p0 1 + K tr(ε) 1 + 2 G dev(ε),   G = G0 / (1 + |dev ε| / γ_ref),
#
# with its secant stiffness as Newton tangent. It is checked in a uniaxial-strain test,
# first on its own, then as the material of a scene (a square compressed by 0.2 %).

# +
import numpy as np
from mpi4py import MPI

from fe2dem import (BOTTOM, LEFT, RIGHT, TOP, Displacement, MaterialResponse, Roller, Scene,
                    TimeStepping, isotropic_mandel, rectangle)

I2 = np.eye(2)


class ShearSoftening:
    """The surrogate at ``n_points`` Gauss points (SI units, tension positive)."""

    def __init__(self, n_points, K=5e6, G0=3e6, gamma_ref=1e-3, p0=20e3):
        self.n_points, self.K, self.G0, self.gamma_ref, self.p0 = n_points, K, G0, gamma_ref, p0
        self.strain = self.trial = np.zeros((n_points, 2, 2))       # committed, trial

    def response(self, strain):
        volumetric = np.trace(strain, axis1=1, axis2=2)[:, None, None] * I2
        dev = strain - 0.5 * volumetric
        G = self.G0 / (1 + np.linalg.norm(dev, axis=(1, 2)) / self.gamma_ref)
        stress = (-self.p0 * I2 + self.K * volumetric + 2 * G[:, None, None] * dev)
        tangent = np.array([isotropic_mandel(self.K, g) for g in G])         # secant
        return MaterialResponse(stress, tangent, np.tile(2.4 * I2, (self.n_points, 1, 1)),
                                np.full(self.n_points, 2e6))   # k [W/(m K)], ρc [J/(m³ K)]

    def committed(self):
        return self.response(self.strain)

    def update(self, grad_du, temperature, active=None):     # from the committed state
        self.trial = self.strain + 0.5 * (grad_du + grad_du.transpose(0, 2, 1))
        return self.response(self.trial)

    def commit(self):
        self.strain = self.trial

    def outputs(self):
        return {"shear_strain": np.linalg.norm(self.strain - 0.5 * np.trace(
            self.strain, axis1=1, axis2=2)[:, None, None] * I2, axis=(1, 2))}
# -

# ## A uniaxial-strain test: the material alone, then in a scene
#
# The square is held by rollers on the left, bottom and top and pushed in by 2 mm on the
# right: ε_xx = -2e-3 everywhere, ε_yy = 0. A scene takes the material, or (as here) a
# factory ``material(spaces)`` that sizes it to the Gauss points of the process.

# +
strain = -2e-3
alone = ShearSoftening(1)
stress_alone = alone.update(np.array([[[strain, 0.0], [0.0, 0.0]]]), np.zeros(1)).stress[0]

mesh, cell_tags, facet_tags = rectangle.build(2, 2, 1.0, 1.0, comm=MPI.COMM_WORLD)
scene = Scene(mesh, facet_tags, lambda spaces: ShearSoftening(spaces.n_points),
              mechanical_bcs=[Roller(LEFT, 0), Roller(BOTTOM, 1), Roller(TOP, 1),
                              Displacement(RIGHT, strain * 1.0, 0)],
              stepping=TimeStepping(verbose=False))
info = scene.step()
if MPI.COMM_WORLD.rank == 0:
    print(f"alone: σ_xx = {stress_alone[0, 0]:.1f} Pa, σ_yy = {stress_alone[1, 1]:.1f} Pa; "
          f"scene: σ_xx = {scene.stress[:, 0, 0].mean():.1f} Pa after "
          f"{info.newton.iterations} Newton iterations")
# -
