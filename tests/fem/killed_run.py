"""A thermo-elastic bar that writes its steps and is then killed; run by test_io_kill.py.

    python killed_run.py PATH N_STEPS KILL         # N_STEPS steps written, then SIGKILL
    python killed_run.py PATH N_STEPS TERM-WRITE   # SIGTERM arrives inside the next write
"""

import os
import signal
import sys

from dolfinx import io as dio

from fe2dem import Roller, Scene, Temperature, ThermoElastic
from fe2dem.scene_options import TimeStepping
from meshes import bar

path, n_steps, how = sys.argv[1], int(sys.argv[2]), sys.argv[3]
mesh, _, ft = bar.build(5, 1)
material = ThermoElastic(1e7, 0.0, 1e-4, initial_stress=-1e5, conductivity=1.0,
                         heat_capacity=1.0)
scene = Scene(mesh, ft, material, stepping=TimeStepping(dt=0.02, verbose=False), output=path,
              thermal_bcs=[Temperature(bar.LEFT, 0.0), Temperature(bar.RIGHT, 100.0)],
              mechanical_bcs=[Roller(bar.LEFT, 0), Roller(bar.RIGHT, 0),
                              Roller(bar.BOTTOM, 1), Roller(bar.TOP, 1)])
scene.run(n_steps)                   # the initial state and n_steps steps are written
if how == "KILL":
    os.kill(os.getpid(), signal.SIGKILL)
elif how == "TERM-WRITE":
    write_function = dio.XDMFFile.write_function

    def terminated_while_writing(self, *args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        return write_function(self, *args, **kwargs)
    dio.XDMFFile.write_function = terminated_while_writing
    scene.run(1)
print("not killed")
