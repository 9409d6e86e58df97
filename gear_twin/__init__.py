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

The public face of ``gear_twin``: its names are the layers, each a package with its own
face, imported on first use by the import system (``from gear_twin import core``). Like
``runtime`` and ``examples`` this face imports no dependency (the sub-packages' faces use
``lazy_loader``): ``import gear_twin`` works with the standard library alone, so that an
example run outside the project's venv can say how to run it.

- ``core`` (module), ``config`` (module): the science core and its configuration schema
- ``io`` (module), ``analysis`` (module), ``report`` (module): data in and out, the analysis
  of recordings, the HTML report
- ``nodes`` (module), ``pipeline`` (module), ``cli`` (module): the ROS 2 nodes, the demo
  pipeline, the ``gear-twin`` command line
- ``runtime`` (module), ``benchmarks`` (module), ``examples`` (module): process plumbing,
  the benchmarks of ``gear-twin bench``, example scripts
- ``units`` (module), ``errors`` (module), ``limits`` (module): unit factors, the one-line
  user errors, the names and limits shared by the CLI, config and core
"""
import os as _os

from gear_twin.runtime.rosenv import (
    ensure_localhost_discovery as _ensure_localhost_discovery,
)

__version__ = '0.1.0'

__all__ = ["analysis", "benchmarks", "cli", "config", "core", "errors", "examples", "io",
           "limits", "nodes", "pipeline", "report", "runtime", "units"]

_ensure_localhost_discovery()
for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS'):
    _os.environ.setdefault(_var, '1')
