"""Small PETSc helpers shared by the heat and mechanics solvers."""

from __future__ import annotations

from petsc4py import PETSc

_HAVE_MUMPS = None


def have_mumps() -> bool:
    global _HAVE_MUMPS
    if _HAVE_MUMPS is None:
        try:
            _HAVE_MUMPS = bool(PETSc.Sys.hasExternalPackage("mumps"))
        except Exception:  # pragma: no cover - very old petsc4py
            _HAVE_MUMPS = False
    return _HAVE_MUMPS


def direct_solver(comm, prefix: str, options: dict | None = None) -> PETSc.KSP:
    """A KSP doing one direct LU solve (MUMPS when available, required in parallel).
    ``options`` (PETSc options without the prefix) override the defaults."""
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    opts = PETSc.Options()
    defaults = {"ksp_type": "preonly", "pc_type": "lu"}
    if have_mumps():
        defaults["pc_factor_mat_solver_type"] = "mumps"
    defaults.update(options or {})
    for k, v in defaults.items():
        opts[prefix + k] = v
    ksp.setFromOptions()
    return ksp
