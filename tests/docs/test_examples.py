"""The scripts behind docs/scene.md and docs/material.md run as a newcomer would copy
them, and give the physics their pages promise."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dolfinx")

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"


def test_heated_square_expands_freely_by_beta_dT_and_held_gives_minus_2K_beta_dT():
    g = runpy.run_path(str(EXAMPLES / "heated_square.py"))
    beta_dT = g["beta"] * g["dT"]
    assert np.allclose(g["free_strain"], beta_dT * np.eye(2), rtol=0, atol=1e-10 * beta_dT)
    thermal = 2 * g["E"] / (2 * (1 - g["nu"])) * beta_dT          # 2 K beta dT
    assert np.abs(g["free_stress"]).max() < 1e-9 * thermal
    assert np.allclose(g["held_stress"], -thermal * np.eye(2), rtol=1e-10, atol=0)
    assert np.abs(g["held_strain"]).max() < 1e-10 * beta_dT
    assert g["error_free"] < 1e-10 and g["error_held"] < 1e-10


def _uniaxial(e, K, G0, gamma_ref, p0):
    """Closed form of the surrogate under uniaxial strain diag(e, 0)."""
    G = G0 / (1 + abs(e) / np.sqrt(2) / gamma_ref)
    return -p0 + K * e + G * e, -p0 + K * e - G * e


def test_surrogate_material_uniaxial_stress_alone_and_in_a_scene():
    g = runpy.run_path(str(EXAMPLES / "surrogate_material.py"))
    m = g["alone"]
    sxx, syy = _uniaxial(g["strain"], m.K, m.G0, m.gamma_ref, m.p0)
    assert g["stress_alone"] == pytest.approx(np.array([[sxx, 0], [0, syy]]), rel=1e-12,
                                              abs=1e-9)
    s = g["scene"].stress
    assert np.allclose(s[:, 0, 0], sxx, rtol=1e-9) and np.allclose(s[:, 1, 1], syy, rtol=1e-9)
    assert abs(sxx - (-m.p0 + (m.K + m.G0) * g["strain"])) > 0.05 * abs(sxx)   # it softens


def test_surrogate_material_starts_every_update_from_the_committed_state():
    g = runpy.run_path(str(EXAMPLES / "surrogate_material.py"))
    mat = g["ShearSoftening"](3)
    step = np.tile(np.array([[1e-3, 0.0], [0.0, 0.0]]), (3, 1, 1))
    first = mat.update(step, np.zeros(3)).stress
    assert np.array_equal(mat.update(step, np.zeros(3)).stress, first)   # no accumulation
    mat.commit()
    assert np.array_equal(mat.committed().stress, first)
    from fe2dem import GaussPointMaterial
    assert isinstance(mat, GaussPointMaterial)                   # the door's Protocol
