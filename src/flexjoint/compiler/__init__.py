"""The compiler layer: how flexjoint compiles its hot paths, below every other subpackage.

- :mod:`flexjoint.compiler.kernels`: the kernel policy (:func:`~flexjoint.compiler.kernels.kernel`,
  :func:`~flexjoint.compiler.kernels.allocating`);
- :mod:`flexjoint.compiler.packed`: the packed-buffer ABI of the controllers (one float64 buffer
  and one int64 index array, segment views inside numba);
- :mod:`flexjoint.compiler.runner`: the compiled-loop runner factory (a controller's step kernel
  and a plant's advance kernel in one numba loop) and :class:`~flexjoint.compiler.runner.CompiledStep`;
- :mod:`flexjoint.compiler.aot`: ahead-of-time compiled entry points (built by ``pip install``);
- :mod:`flexjoint.compiler.jit_cache`: numba's cache of that build, shipped in the package;
- :mod:`flexjoint.compiler.warmup`: compile sharing between processes on a cold numba cache.
"""
