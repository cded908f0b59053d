"""DEMParams ranges and Packing.load's errors (issue 11 item 6)."""

import h5py
import pytest

from dem_kernel import DEMParams, Packing, PackingFileError, packing_path
from dem_kernel.params import MAX_STRAIN_PER_STEP


@pytest.mark.parametrize("kwargs, name", [
    (dict(strain_per_step=10.0), "strain_per_step"),
    (dict(strain_per_step=1.01 * MAX_STRAIN_PER_STEP), "strain_per_step"),
    (dict(strain_per_step=0.0), "strain_per_step"),
    (dict(ftol=1.0), "ftol"), (dict(ftol=0.0), "ftol"),
    (dict(dt_safety=1.5, fire_dt_max=0.5), "dt_safety"),
    (dict(max_steps=0), "max_steps"), (dict(max_steps=float("nan")), "max_steps"),
    (dict(min_steps=-1), "min_steps"), (dict(damping=float("nan")), "damping"),
    (dict(mu=-0.1), "mu"), (dict(kn=0.0), "kn")])
def test_out_of_range_parameters_are_refused(kwargs, name):
    with pytest.raises(ValueError, match=f"DEMParams.{name}") as err:
        DEMParams(**kwargs).validate()
    assert "\n" not in str(err.value)


def test_bounds_are_inclusive_where_documented():
    DEMParams(strain_per_step=MAX_STRAIN_PER_STEP, dt_safety=0.5, fire_dt_max=2.0).validate()
    DEMParams().validate()


def test_cli_bound_is_the_kernel_bound():
    from fe2dem import cli
    assert cli.MAX_STRAIN_PER_STEP == MAX_STRAIN_PER_STEP


def test_packing_file_errors_name_the_file(tmp_path):
    not_h5 = tmp_path / "not_h5.h5"
    not_h5.write_text("text")
    partial = tmp_path / "partial.h5"
    with h5py.File(partial, "w") as f:
        f.attrs["kind"] = "disk"
        f["cell"] = [[1.0, 0.0], [0.0, 1.0]]
    for path, why in ((tmp_path / "missing.h5", "not found"), (not_h5, "not a readable"),
                      (partial, "lacks 'positions'")):
        with pytest.raises(PackingFileError, match=why) as err:
            Packing.load(path)
        assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_packing_load_reads_a_shipped_packing():
    p = Packing.load(packing_path("disks_random_100_20kPa.h5"))
    assert p.n == 100
