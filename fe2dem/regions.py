"""Materials by region: different Gauss-point materials on different cell tags.

A scene of a pile in soil gives its concrete cells a thermo-elastic law and its soil
cells DEM RVEs; each material serves only the Gauss points of its own cells, and the
scene sees one material through the door (:mod:`fe2dem.material`)::

    from fe2dem import by_region
    scene = Scene(mesh, facet_tags,
                  by_region(cell_tags, {PILE: ThermoElastic(30e9, 0.2, 1e-5, plane="3d"),
                                        SOIL: lambda n: DEMMaterial(batch_of(n))}),
                  ...)

``by_region`` returns the factory the Scene calls with its :class:`~fe2dem.spaces.Spaces`;
a value of the dict is a material (sized by its ``allocate``) or a callable
``f(n_points) -> material``. Outputs join: a field that one region does not have is NaN
at its points. An optional method of the door (checkpoints, roll-back, timers) is offered
only if every region's material has it.
"""

from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from .errors import UserError
from .material import GaussPointMaterial, MaterialResponse, optional_method

#: optional methods joined over the regions (``save``/``load`` write one file per region)
_JOINED = ("discard", "predict", "attempt_mark", "rewind", "trial_snapshot",
           "restore_trial", "rearranged", "state", "set_state", "save",
           "load", "snapshot", "restore", "use_timers", "memory_bytes")
#: ... and those bound when any region has them (the others have nothing to change)
_ANY = ("unbound",)


def by_region(cell_tags, materials: Mapping[int, object]) -> Callable:
    """Factory ``f(spaces) -> MaterialsByRegion`` for a Scene (module doc)."""
    if not materials:
        raise UserError("by_region: give at least one cell tag and its material")
    return lambda spaces: MaterialsByRegion(spaces, cell_tags, materials)


def region_of_points(spaces, cell_tags) -> np.ndarray:
    """Cell tag of every owned Gauss point, (n_points,) (-1: untagged cell)."""
    value = np.full(spaces.n_cells, -1, dtype=np.int64)
    idx = np.asarray(cell_tags.indices)
    keep = idx < spaces.n_cells
    value[idx[keep]] = np.asarray(cell_tags.values)[keep]
    return np.repeat(value, spaces.points_per_cell)


class MaterialsByRegion:
    """One Gauss-point material made of a material per cell tag (module doc).

    Parameters
    ----------
    spaces : Spaces
    cell_tags : dolfinx.mesh.MeshTags
        Tags of the cells (e.g. the ``cell_tags`` of :mod:`meshes` builders).
    materials : mapping tag -> material or callable(n_points) -> material

    Attributes
    ----------
    points : dict tag -> (n_tag,) int array
        The Gauss points (indices into the scene's arrays) each material serves.
    """

    def __init__(self, spaces, cell_tags, materials: Mapping[int, object]):
        region = region_of_points(spaces, cell_tags)
        here = set(np.unique(region).tolist())
        tags = set().union(*spaces.mesh.comm.allgather(here))      # collective: one answer
        missing = sorted(int(t) for t in tags - set(materials))
        if missing:
            raise UserError(f"by_region: cells tagged {missing} have no material (tags with "
                            f"one: {sorted(materials)})")
        self.n_points, self.dim = spaces.n_points, spaces.dim
        self.points = {t: np.flatnonzero(region == t) for t in materials}
        self.materials = {t: _sized(m, len(self.points[t]), t) for t, m in materials.items()}
        for name in _JOINED:
            if all(optional_method(m, name) for m in self.materials.values()):
                setattr(self, name, getattr(self, "_" + name))
        for name in _ANY:
            if any(optional_method(m, name) for m in self.materials.values()):
                setattr(self, name, getattr(self, "_" + name))

    # -- the door ------------------------------------------------------------------
    def committed(self) -> MaterialResponse:
        return self._join({t: m.committed() for t, m in self.materials.items()})

    def update(self, grad_du, temperature) -> MaterialResponse:
        grad_du, T = np.asarray(grad_du, dtype=float), np.asarray(temperature, dtype=float)
        return self._join({t: m.update(grad_du[self.points[t]], T[self.points[t]])
                           for t, m in self.materials.items()})

    def commit(self) -> None:
        for m in self.materials.values():
            m.commit()

    def outputs(self) -> dict[str, np.ndarray]:
        parts = {t: m.outputs() for t, m in self.materials.items()}
        out = {}
        for name in sorted({k for p in parts.values() for k in p}):
            shapes = {np.shape(p[name])[1:] for p in parts.values() if name in p}
            if len(shapes) != 1:
                continue                          # differently shaped fields: not joined
            a = np.full((self.n_points,) + shapes.pop(), np.nan)
            for t, p in parts.items():
                if name in p:
                    a[self.points[t]] = p[name]
            out[name] = a
        return out

    # -- optional methods (bound in __init__ when every region has them) -----------
    def _discard(self) -> None:
        for m in self.materials.values():
            m.discard()

    def _predict(self, grad_du, temperature, tangent) -> MaterialResponse:
        p = self.points
        return self._join({t: m.predict(grad_du[p[t]], temperature[p[t]], tangent=tangent[p[t]])
                           for t, m in self.materials.items()})

    def _attempt_mark(self):
        marks = {t: m.attempt_mark() for t, m in self.materials.items()}
        # None: a region cannot repeat this update (warm start), nor can the whole
        return None if any(v is None for v in marks.values()) else marks

    def _rewind(self, mark) -> None:
        for t, m in self.materials.items():
            m.rewind(mark[t])

    def _trial_snapshot(self):
        snaps = {t: m.trial_snapshot() for t, m in self.materials.items()}
        return None if any(v is None for v in snaps.values()) else snaps

    def _restore_trial(self, snap) -> bool:
        return all([m.restore_trial(snap[t]) for t, m in self.materials.items()])

    def _rearranged(self) -> int:
        return int(sum(m.rearranged() for m in self.materials.values()))

    def _state(self) -> dict[str, np.ndarray]:
        return {f"{t}/{k}": v for t, m in self.materials.items() for k, v in m.state().items()}

    def _set_state(self, state) -> None:
        for t, m in self.materials.items():
            prefix = f"{t}/"
            m.set_state({k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)})

    def _save(self, path) -> None:
        for t, m in self.materials.items():
            m.save(f"{path}.region{t}")

    def _load(self, path) -> None:
        for t, m in self.materials.items():
            m.load(f"{path}.region{t}")

    def _snapshot(self):
        return {t: m.snapshot() for t, m in self.materials.items()}

    def _restore(self, snap) -> None:
        for t, m in self.materials.items():
            m.restore(snap[t])

    def _use_timers(self, timers) -> None:
        for m in self.materials.values():
            m.use_timers(timers)

    def _unbound(self, on: bool) -> bool:
        return any([m.unbound(on) for m in self.materials.values()
                    if optional_method(m, "unbound") is not None])

    def _memory_bytes(self) -> int:
        return int(sum(m.memory_bytes() for m in self.materials.values()))

    # -- joining -------------------------------------------------------------------
    def _join(self, parts: dict) -> MaterialResponse:
        """Scatter the regions' responses into arrays over all points."""
        def scatter(name):
            if any(getattr(r, name) is None for r in parts.values()):
                return None                      # one mechanical-only region: no heat
            first = np.asarray(getattr(next(iter(parts.values())), name))
            out = np.empty((self.n_points,) + first.shape[1:])
            for t, r in parts.items():
                out[self.points[t]] = getattr(r, name)
            return out
        shapes = {np.shape(r.stress)[1:] for r in parts.values()}
        if len(shapes) != 1:
            raise ValueError(f"by_region: the materials' stresses differ in shape {shapes}")
        return MaterialResponse(scatter("stress"), scatter("tangent"),
                                scatter("conductivity"), scatter("heat_capacity"))


def _sized(material, n: int, tag: int):
    """The material of a region, built or allocated for its ``n`` points."""
    if callable(material) and not isinstance(material, GaussPointMaterial):
        material = material(n)
    elif getattr(material, "n_points", None) is None:
        allocate = optional_method(material, "allocate")
        if allocate is None:
            raise UserError(f"by_region: the material of tag {tag} has no n_points and no "
                            "allocate(n_points); give it sized or as a callable f(n_points)")
        allocate(n)
    if material.n_points != n:
        raise UserError(f"by_region: the material of tag {tag} serves {material.n_points} "
                        f"points, its cells have {n}")
    return material


__all__ = ["by_region", "MaterialsByRegion", "region_of_points"]
