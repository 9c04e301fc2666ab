"""A controller's step as a position-independent object file: no Python, no numba runtime.

:func:`make_step` wraps a controller's compiled step (the shared packed-buffer interface,
``kernel(t, meas, ref, u, (buf, ints, u_view))``) in one numba function over raw pointers that
first runs the simulator's measurement processing (:func:`flexjoint.sim.sensors.filtered_difference`)
and then the step; it is compiled with the runtime off (``_nrt=False``) and
``error_model="numpy"``. :func:`emit_object` gives it a C entry point :data:`ENTRY` that returns
numba's status as an integer (numba's ``cfunc`` wrapper would report an error through the Python
C API), keeps only that symbol, removes the dead Python wrappers of the callees, renames the numba
helpers the kernels call to their copies in ``csrc/flexjoint_controller.c`` (:data:`RENAMED`) and
emits a PIC object for the host CPU with the CPU features numba's JIT uses.

C signature of the entry::

    int64_t fj__kernel_step(double t, const double *theta, const double *tau, const double *ref,
                            double *u, double *meas, double *filt, const double *fpar, double *buf,
                            int64_t nbuf, int64_t *ints, int64_t nints, int64_t uoff, int64_t n);

``meas`` (4, n) work, ``filt`` (4, n) filter state (θ, τ of the previous sample; θ̇, τ̇),
``fpar`` = (α_θ̇, α_τ̇, T); returns 0, or −1 if numba's function reported an error.
"""
from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

__all__ = ["ENTRY", "RENAMED", "make_step", "emit_object"]


def _array_codegen(arrty):
    def codegen(context, builder, signature, args):
        p = args[0]
        shp = [context.cast(builder, a, t, types.intp) for a, t in zip(args[1:], signature.args[1:])]
        ary = make_array(arrty)(context, builder)
        isz = context.get_abi_sizeof(context.get_data_type(arrty.dtype))
        strides = []
        acc = context.get_constant(types.intp, isz)
        for s in reversed(shp):
            strides.append(acc)
            acc = builder.mul(acc, s)
        strides.reverse()
        populate_array(ary, data=p, shape=cgutils.pack_array(builder, shp),
                       strides=cgutils.pack_array(builder, strides),
                       itemsize=context.get_constant(types.intp, isz), meminfo=None)
        return ary._getvalue()

    return codegen


@intrinsic
def _as_array1(typingctx, ptr, n):
    """A 1-D C array (n,) over the memory at ``ptr`` (no copy, no owner, no checks)."""
    if not isinstance(ptr, types.CPointer):
        return None
    arrty = types.Array(ptr.dtype, 1, "C")
    return arrty(ptr, n), _array_codegen(arrty)


@intrinsic
def _as_array2(typingctx, ptr, r, c):
    """A 2-D C array (r, c) over the memory at ``ptr`` (no copy, no owner, no checks)."""
    if not isinstance(ptr, types.CPointer):
        return None
    arrty = types.Array(ptr.dtype, 2, "C")
    return arrty(ptr, r, c), _array_codegen(arrty)




from ..sim.sensors import filtered_difference  # noqa: E402 - the simulator's measurement processing


def make_step(kernel):
    """The deployable step of a controller's compiled-loop ``kernel``, compiled for raw pointers.

    Parameters
    ----------
    kernel : numba dispatcher
        ``CompiledStep.kernel`` of a controller (``kernel(t, meas, ref, u, (buf, ints, u_view))``).

    Returns
    -------
    (dispatcher, tuple)
        The compiled numba function and its argument types.
    """
    f64p = types.CPointer(types.float64)
    i64p = types.CPointer(types.int64)

    def fj_kernel_step(t, theta_p, tau_p, ref_p, u_p, meas_p, filt_p, fpar_p, buf_p, nbuf, ints_p, nints, uoff, n):
        theta = _as_array1(theta_p, n)
        tau = _as_array1(tau_p, n)
        ref = _as_array2(ref_p, 5, n)
        u = _as_array1(u_p, n)
        meas = _as_array2(meas_p, 4, n)
        filt = _as_array2(filt_p, 4, n)
        fpar = _as_array1(fpar_p, 3)
        buf = _as_array1(buf_p, nbuf)
        ints = _as_array1(ints_p, nints)
        a_th = fpar[0]
        a_tau = fpar[1]
        T = fpar[2]
        for i in range(n):
            filt[2, i] = filtered_difference(filt[2, i], theta[i], filt[0, i], a_th, T)
            filt[3, i] = filtered_difference(filt[3, i], tau[i], filt[1, i], a_tau, T)
            filt[0, i] = theta[i]
            filt[1, i] = tau[i]
            meas[0, i] = theta[i]
            meas[1, i] = tau[i]
            meas[2, i] = filt[2, i]
            meas[3, i] = filt[3, i]
        kernel(t, meas, ref, u, (buf, ints, buf[uoff:uoff + n]))
        return 0

    sig = (types.float64, f64p, f64p, f64p, f64p, f64p, f64p, f64p, f64p, types.int64, i64p, types.int64,
           types.int64, types.int64)
    disp = njit(_nrt=False, error_model="numpy", no_cpython_wrapper=True, no_cfunc_wrapper=True)(fj_kernel_step)
    disp.compile(sig)
    return disp, sig


ENTRY = "fj__kernel_step"
#: numba helper functions the kernels call, and their copies in csrc/flexjoint_controller.c
RENAMED = {"numba_attempt_nocopy_reshape": "fj__attempt_nocopy_reshape"}


def emit_object(disp, sig, path):
    """Write the object file of :func:`make_step`'s function with the C entry :data:`ENTRY`.

    Parameters
    ----------
    disp : numba dispatcher
        From :func:`make_step` (compiled once).
    sig : tuple
        Its argument types (from :func:`make_step`).
    path : path
        The object file to write.

    Returns
    -------
    llvmlite.binding.ModuleRef
        The final LLVM module (for inspection).
    """
    from llvmlite import ir
    import llvmlite.binding as llvm

    cres = disp.overloads[disp.signatures[0]]
    ctx = cres.target_context
    fndesc = cres.fndesc
    codegen = ctx.codegen()
    wlib = codegen.create_library("flexjoint_deploy")
    mod = wlib.create_ir_module("fj_wrapper")
    fnty = ctx.call_conv.get_function_type(fndesc.restype, fndesc.argtypes)
    callee = ir.Function(mod, fnty, fndesc.llvm_func_name)
    wty = ir.FunctionType(ir.IntType(64), [ctx.get_value_type(a) for a in fndesc.argtypes])
    w = ir.Function(mod, wty, ENTRY)
    b = ir.IRBuilder(w.append_basic_block("entry"))
    status, out = ctx.call_conv.call_function(b, callee, fndesc.restype, fndesc.argtypes, w.args)
    b.ret(b.select(status.is_error, ir.Constant(ir.IntType(64), -1), out))
    wlib.add_ir_module(mod)
    wlib.add_linking_library(cres.library)
    from numba.core.compiler_lock import global_compiler_lock

    with global_compiler_lock:
        wlib.finalize()
    m = llvm.parse_assembly(str(wlib._final_module))
    for f in m.functions:
        if not f.is_declaration and f.name != ENTRY:
            f.linkage = "internal"
    for f in m.functions:
        if f.is_declaration and f.name in RENAMED:
            f.name = RENAMED[f.name]
    for g in m.global_variables:
        if not g.is_declaration:
            g.linkage = "internal"
    mpm = llvm.create_new_module_pass_manager()
    mpm.add_global_dead_code_eliminate_pass()
    mpm.add_strip_dead_prototype_pass()
    pb = llvm.create_pass_builder(codegen._tm, llvm.create_pipeline_tuning_options())
    mpm.run(m, pb)
    tm = llvm.Target.from_triple(m.triple).create_target_machine(
        cpu=codegen._get_host_cpu_name(), features=codegen._tm_features, opt=3, reloc="pic", codemodel="default")
    obj = tm.emit_object(m)
    with open(path, "wb") as fh:
        fh.write(obj)
    return m
