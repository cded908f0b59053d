"""fe2dem: hierarchical FEM x DEM thermo-mechanics of granular materials (macro scale).

Public API (imported lazily, so ``fe2dem.material`` needs no DOLFINx)::

    from fe2dem import Scene, Spaces, HeatProblem, MechanicsProblem, ThermoElastic
    from fe2dem import NewtonOptions, HeatOptions, TimeStepping
    from fe2dem import Temperature, HeatFlux, Displacement, Roller, Traction, Pressure
    from fe2dem import rectangle, LEFT, RIGHT, BOTTOM, TOP       # a tagged rectangle mesh
    from fe2dem import stress_to_mandel, mandel_to_stress, tensor_to_mandel, RunFolder

A scene of one's own: docs/scene.md; a material of one's own: docs/material.md.

Modules, one idea each: ``material`` (the Gauss-point material door), ``spaces``
(function and quadrature spaces, Gauss-point arrays), ``bcs`` (boundary conditions and
loads), ``thermal`` (heat conduction, Eq. 7), ``mechanics`` (residual, Jacobian, Newton),
``newton`` (Newton iterations, step cutting, roll-back), ``scene_options`` (the validated
option records ``NewtonOptions``, ``HeatOptions``, ``TimeStepping``), ``tangent`` (tangent
choices), ``elastic`` (thermo-elastic material), ``coupling``
(the staggered Scene), ``io`` (XDMF / HDF5), ``analytical`` (Eqs. 26-30),
``dem_material`` (DEM RVEs behind the door), ``checkpoint`` (save / resume a Scene),
``runs`` (a run's output folder: lock, summary), ``strict_json`` (summaries without NaN),
``signals`` (SIGTERM held back during a write), ``provenance`` (version, git commit),
``timing`` (where a run's time and memory go: the summary's breakdown).

Example (the hollow disk of §3.2)::

    from meshes import hollow_disk
    mesh, _, facets = hollow_disk.build(10, 40, order=2)
    scene = Scene(mesh, facets, ThermoElastic(8.8e6, 0.372, 1e-4, initial_stress=-2e4),
                  heat_options=HeatOptions(mode="steady"),
                  thermal_bcs=[Temperature(hollow_disk.INNER, 50.0),
                               Temperature(hollow_disk.OUTER, 0.0)],
                  mechanical_bcs=[Pressure(hollow_disk.INNER, 2e4),
                                  Pressure(hollow_disk.OUTER, 2e4)],
                  output="hollow_disk")
    scene.step()
"""

from __future__ import annotations

import importlib

#: public name -> the module that defines it (imported on first use)
_WHERE = {
    "coupling": "Scene StepInfo",
    "spaces": "Spaces evaluate_at_points",
    "thermal": "HeatProblem",
    "mechanics": "MechanicsProblem",
    "newton": "NewtonResult ConvergenceError NewtonSolver",
    "scene_options": "NewtonOptions HeatOptions TimeStepping",
    "material": "TrialCommitMaterial GaussPointMaterial MaterialResponse "
                "tensor_to_mandel stress_to_mandel mandel_to_stress",
    "elastic": "ThermoElastic",
    "io": "Output",
    "tangent": "make_tangent isotropic_mandel ScaledTangent",
    "bcs": "Temperature TemperatureField HeatFlux Displacement DisplacementField Roller "
           "Traction Pressure square_wave",
    "dem_material": "DEMMaterial PrescribedThermal",
    "regions": "by_region MaterialsByRegion",
    "checkpoint": "save_checkpoint load_checkpoint",
    # what a user scene needs besides the Scene: a tagged rectangle and its tag names,
    # the run-folder helper and the one-line error
    "runs": "RunFolder",
    "errors": "UserError",
    "meshes": "rectangle",
    "meshes.rectangle": "LEFT RIGHT BOTTOM TOP",
}
_API = {name: where for where, names in _WHERE.items() for name in names.split()}

__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        where = _API[name]                      # "meshes...": the installed meshes package
        module = importlib.import_module(where if where.startswith("meshes")
                                         else f".{where}", __name__)
        return getattr(module, name) if hasattr(module, name) else (
            importlib.import_module(f"{where}.{name}"))
    raise AttributeError(f"module 'fe2dem' has no attribute {name!r}")
