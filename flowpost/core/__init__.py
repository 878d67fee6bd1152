"""The shared layer's small modules, which the analysis and the engine both stand on: the input
checks (:mod:`~flowpost.core.checks`), quaternions (:mod:`~flowpost.core.quaternion`), the
version (:mod:`~flowpost.core.version`), the CPUs a process may use
(:mod:`~flowpost.core.cpus`) and Numba's cache kept in step with the kernels' sources
(:mod:`~flowpost.core.kernel_cache`). Nothing here imports anything of flowpost outside
``flowpost.core`` and ``flowpost.io``."""

__all__: list[str] = []   # nothing here: import the modules (flowpost.core.checks, ...)
