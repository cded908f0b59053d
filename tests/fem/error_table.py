"""Print the error tables of the hollow disk (mesh sizes) and the bar (time steps).

    scripts/in-env python3 tests/fem/error_table.py

Not a test (pytest does not collect it); the numbers back the assertions of
test_hollow_disk.py and test_bar.py.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

from mpi4py import MPI  # noqa: E402

import test_bar  # noqa: E402
import test_hollow_disk  # noqa: E402


def main():
    rank0 = MPI.COMM_WORLD.rank == 0
    say = print if rank0 else (lambda *a, **k: None)
    say("hollow disk, T0 = 50, S2 + 2x2 Gauss (T, u: relative L2; stresses: max at Gauss "
        "points / max thermal stress)")
    say(f"{'cells':>6} {'n_r x n_c':>9} {'geometry':>8} {'T':>9} {'sigma_r':>9} "
        f"{'sigma_th':>9} {'sigma_rth':>9} {'u':>9}")
    for n_r, n_c in ((5, 20), (10, 40), (20, 80)):
        for order in (1, 2):
            e = test_hollow_disk.errors(test_hollow_disk.solve(n_r, n_c, order=order))
            say(f"{n_r * n_c:6d} {f'{n_r}x{n_c}':>9} {'curved' if order == 2 else 'straight':>8} "
                f"{e['T']:9.2e} {e['sigma_r']:9.2e} {e['sigma_theta']:9.2e} "
                f"{e['sigma_rtheta']:9.2e} {e['u']:9.2e}")
    say("\nbar (exact 1D setting), max errors at the Gauss points / (100, beta 100, Kx beta 100)")
    say(f"{'case':>4} {'mesh':>5} {'dt':>6} {'t':>5} {'T':>9} {'u':>9} {'sigma_x':>9}")
    for case in (1, 2):
        for nx, dt in ((10, 0.01), (40, 0.02), (40, 0.01), (40, 0.005)):
            for t in (0.1, 0.5):
                _, eT, eu, es = test_bar.run_bar(case, t, nx=nx, dt=dt, policy="ignore")
                say(f"{case:4d} {nx:>3}x1 {dt:6.3f} {t:5.2f} {eT:9.2e} {eu:9.2e} {es:9.2e}")


if __name__ == "__main__":
    main()
