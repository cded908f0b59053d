"""XDMF (ParaView) and Gauss-point HDF5 output, read back as ParaView's XDMF reader
does (the XML plus the HDF5 datasets it points to) and with h5py."""

import os
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from fe2dem import Roller, Scene, Temperature, ThermoElastic
from fe2dem.scene_options import TimeStepping
from meshes import bar


@pytest.mark.parametrize("order", [1, 2])
def test_output_files(tmp_path, order):
    comm = MPI.COMM_WORLD
    path = comm.bcast(str(tmp_path / "bar"), root=0)
    mesh, _, ft = bar.build(5, 1, order=order)
    mat = ThermoElastic(1e7, 0.0, 1e-4, initial_stress=-1e5, conductivity=1.0,
                        heat_capacity=1.0)
    scene = Scene(mesh, ft, mat, stepping=TimeStepping(dt=0.02, verbose=False), output=path,
                  thermal_bcs=[Temperature(bar.LEFT, 0.0), Temperature(bar.RIGHT, 100.0)],
                  mechanical_bcs=[Roller(bar.LEFT, 0), Roller(bar.RIGHT, 0),
                                  Roller(bar.BOTTOM, 1), Roller(bar.TOP, 1)])
    scene.run(3)
    scene.close()
    stress = scene.stress
    if comm.rank != 0:
        return
    points, series = read_xdmf(path + ".xdmf")
    assert points.shape[0] == (12 if order == 1 else 33)
    for name in ("T", "u", "sigma_xx", "sigma_yy", "sigma_xy", "volumetric_strain",
                 "shear_strain"):
        assert name in series, series.keys()
        assert [t for t, *_ in series[name]] == pytest.approx([0, 0.02, 0.04, 0.06])
    t, center, kind, T = series["T"][3]
    assert center == "Node" and kind == "Scalar"
    t, center, kind, u = series["u"][3]
    assert kind == "Vector" and u.shape == (points.shape[0], 3)      # 2D padded to 3
    point_data = {"T": T}
    cell_data = {k: [v[3][3]] for k, v in series.items() if v[3][1] == "Cell"}
    assert all(series[k][3][2] == "Scalar" for k in cell_data)      # no 2x2 tensors
    T = point_data["T"].ravel()
    assert T.min() == pytest.approx(0.0, abs=1e-9) and T.max() == pytest.approx(100.0)
    assert np.all(np.isclose(T[np.isclose(points[:, 0], 1.0)], 100.0))
    for name in ("sigma_xx", "sigma_yy", "sigma_xy", "volumetric_strain", "shear_strain"):
        assert name in cell_data, cell_data.keys()
    sxx = np.concatenate([np.ravel(c) for c in cell_data["sigma_xx"]])
    assert sxx.shape == (5,)
    assert np.allclose(sxx, stress[0, 0, 0], rtol=1e-8)       # uniform sigma_x in the bar
    assert np.allclose(np.concatenate([np.ravel(c) for c in cell_data["sigma_yy"]]),
                       np.mean(stress[:, 1, 1].reshape(5, 4), axis=1), rtol=0.05)
    with h5py.File(path + "_gauss.h5", "r") as f:
        X = f["coordinates"][...]
        assert X.shape == (20, 2)
        assert sorted(f.keys()) == ["coordinates"] + [f"step_{i:06d}" for i in range(4)]
        g = f["step_000003"]
        assert g.attrs["t"] == pytest.approx(0.06)
        assert np.allclose(g["stress"][...], stress)
        assert np.allclose(g["temperature"][...], scene.T_gauss)
        assert g["shear_strain"].shape == (20,)


def read_xdmf(filename):
    """Geometry and {name: [(t, center, type, values), ...]} of a DOLFINx XDMF file."""
    root = ET.parse(filename).getroot()
    folder = os.path.dirname(filename)

    def data(item):
        h5name, dset = item.text.strip().split(":")
        with h5py.File(os.path.join(folder, h5name), "r") as f:
            return f[dset][...]

    domain = root.find("Domain")
    points = data(domain.find("Grid/Geometry/DataItem"))
    series = {}
    for coll in domain.findall("Grid[@GridType='Collection']"):
        for grid in coll.findall("Grid"):
            t = float(grid.find("Time").get("Value"))
            for att in grid.findall("Attribute"):
                series.setdefault(att.get("Name"), []).append(
                    (t, att.get("Center"), att.get("AttributeType"), data(att.find("DataItem"))))
    return points, series
