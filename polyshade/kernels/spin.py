"""Waiting for another thread without giving up the core: a counter polled with the GIL released.

This machine is a virtual machine whose idle vCPU halts (no guest halt-polling: cpuidle driver
"none"), and a halted vCPU runs again only when the host schedules it: a thread that had blocked
for 10-45 ms took 0.15-0.45 ms (medians of 200 hand-offs) to run again once woken, 0.26-1.1 ms at
the 90th percentile, against 20 us when it was woken right after it blocked. A frame hands work
between its two threads at every stage; polyshade.workers has each side poll for the other's signal
for a while here, as OpenMP's runtimes do (OMP_WAIT_POLICY), before it blocks.
"""
import platform

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .jit import njit


@intrinsic
def _load_acquire(typingctx, array, index):
    """array[index] as an atomic load with acquire ordering: LLVM may neither hoist it out of a loop
    nor merge it with another load, so a loop polling it sees another thread's store."""
    signature = array.dtype(array, index)

    def codegen(context, builder, sig, args):
        array_type = sig.args[0]
        view = context.make_array(array_type)(context, builder, args[0])
        pointer = cgutils.get_item_pointer(context, builder, array_type, view, [args[1]], wraparound=False)
        return builder.load_atomic(pointer, "acquire", array_type.dtype.bitwidth // 8)

    return signature, codegen


_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")


@intrinsic
def _pause(typingctx):
    """The x86 PAUSE instruction (nothing elsewhere): a polling loop's hint to the core (it yields
    to a sibling hyper-thread and spares the memory-order flush when the polled line changes)."""

    def codegen(context, builder, sig, args):
        if not _X86:
            return context.get_dummy_value()
        function = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), []),
                                                  "llvm.x86.sse2.pause")
        builder.call(function, [])
        return context.get_dummy_value()

    return types.void(), codegen


@intrinsic
def _atomic_increment(typingctx, array, index):
    """array[index] += 1 as one atomic read-modify-write (sequentially consistent)."""

    def codegen(context, builder, sig, args):
        array_type = sig.args[0]
        view = context.make_array(array_type)(context, builder, args[0])
        pointer = cgutils.get_item_pointer(context, builder, array_type, view, [args[1]], wraparound=False)
        builder.atomic_rmw("add", pointer, ir.Constant(pointer.type.pointee, 1), "seq_cst")
        return context.get_dummy_value()

    return types.void(array, index), codegen


@njit(cache=True, nogil=True)
def spin_until_changed(counter, index, seen, max_polls, linger_polls, signal, signal_index):
    """Poll counter[index] (int64) until it differs from `seen`, at most max_polls times, and then
    linger_polls times more; whether it did. First, when `signal` (int64) is not empty, add 1 to
    signal[signal_index], atomically.

    The GIL is released for all of it, which is the point of signalling here: a thread polling
    `signal` for this one sees the store while this one does not hold the GIL, so it need not wait
    for it (a thread that waits for the GIL blocks, and took 0.15-0.25 ms to run again here). The
    linger does the same for the thread that changed `counter`: it has Python to run before its own
    kernel releases the GIL again. One poll took 23-27 ns here."""
    if signal.shape[0] > 0:
        _atomic_increment(signal, signal_index)
    for _ in range(max_polls):
        if _load_acquire(counter, index) != seen:
            for _ in range(linger_polls):
                _pause()
            return True
        _pause()
    return False
