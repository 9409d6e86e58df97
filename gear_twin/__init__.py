"""gear_twin — digital twin of a helical gear test rig (ROS 2 Jazzy, ament_python).

Importing the package is cheap (no numpy, no rclpy). It applies the one process-wide
default this project needs on every machine: DDS discovery stays on the local host
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless the user has set the variable.
See :mod:`gear_twin.runtime.rosenv` and DESIGN.md section 8.

It also defaults OpenBLAS / OpenMP to one thread (``OPENBLAS_NUM_THREADS=1``,
``OMP_NUM_THREADS=1``) unless set: the core multiplies and solves many small matrices
(22×22 transition matrices, 33×33 contact systems, 97×97 harmonic-balance systems), for
which BLAS threads only add overhead — on a busy 2-core machine a 22×22 ``expm`` took
7.6 ms with the default threads and 0.04 ms with one. Parallelism comes from the process
pool / Dask instead. This only takes effect when ``gear_twin`` is imported before numpy.
"""
import os as _os

from gear_twin.runtime.rosenv import (
    ensure_localhost_discovery as _ensure_localhost_discovery,
)

__version__ = '0.1.0'

_ensure_localhost_discovery()
for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS'):
    _os.environ.setdefault(_var, '1')
