"""Launching a compiled kernel without Taichi's per-call argument processing.

A Taichi kernel call inspects and sets every argument each time (~10-20 µs per NumPy-backed
array on the 2-core machine), which for the force pass' ~40 arrays would cost more than the
pass itself on small scenes. :class:`PreparedKernel` does that once: it compiles (or finds) the
kernel for the given arguments and keeps the arrays' device allocations; afterwards it only
hands the same arrays and the new scalars to each launch. The arrays are fixed; a grown buffer needs a
new PreparedKernel (cheap: the compiled kernel is found again by its argument types).

Taichi 1.7's launch API (``Kernel.ensure_compiled``, ``make_launch_context``,
``Program.launch_kernel``) is used as Taichi's own ``Kernel.__call__`` uses it; pyproject pins
Taichi below 1.8.
"""
from __future__ import annotations

import taichi as ti
from taichi.lang import impl
from taichi.lang._ndarray import Ndarray
from taichi.types import primitive_types


class PreparedKernel:
    """``method`` (a kernel of a ``@ti.data_oriented`` object, or a plain kernel) bound to
    ``args``: calling it with the scalar arguments alone, in their order, launches it and
    returns what the kernel returns (a scalar or None)."""

    def __init__(self, method, *args):
        owner = getattr(method, "_kernel_owner", None)
        primal = method._primal
        full = (owner, *args) if owner is not None and not method._is_staticmethod else args
        key = primal.ensure_compiled(*full)
        self._kernel = primal.compiled_kernels[key]
        self._program = impl.get_runtime().prog
        self._compiled = self._program.compile_kernel(self._program.config(), self._program.get_device_caps(),
                                                      self._kernel)
        self._scalars = []  # (argument index, is float)
        self._arrays = []  # (argument index, the array's device allocation)
        index = 0
        for position, value in enumerate(full):
            annotation = primal.arguments[position].annotation
            if isinstance(annotation, ti.template):
                continue
            if isinstance(value, Ndarray):
                # the Python object too: its finaliser would free the memory behind the allocation
                self._arrays.append(((index,), value.arr, value))
            elif id(annotation) in primitive_types.real_type_ids:
                self._scalars.append((index, True))
            elif id(annotation) in primitive_types.integer_type_ids:
                self._scalars.append((index, False))
            else:
                raise TypeError(f"PreparedKernel takes Taichi ndarrays and scalars, not {type(value).__name__}")
            index += 1
        returns = primal.return_type or ()
        if len(returns) > 1:
            raise TypeError("PreparedKernel returns one scalar at most")
        self._returns = bool(returns)
        self._returns_float = bool(returns) and returns[0] in primitive_types.real_types

    def __call__(self, *scalars):
        # a launch consumes its context (Taichi frees its buffers), so each launch has a new one
        context = self._kernel.make_launch_context()
        for index, allocation, _ in self._arrays:
            context.set_arg_ndarray(index, allocation)
        for (index, is_float), value in zip(self._scalars, scalars):
            if is_float:
                context.set_arg_float((index,), float(value))
            else:
                context.set_arg_int((index,), int(value))
        self._program.launch_kernel(self._compiled, context)
        if not self._returns:
            return None
        ti.sync()
        if self._returns_float:
            return context.get_struct_ret_float((0,))
        return context.get_struct_ret_int((0,))


class LaunchCache:
    """Kernels called like ordinary kernels (all arguments), each prepared once per set of
    arrays and compile-time arguments: a call with the same arrays only passes the scalars.
    Holds the arrays it was given; :meth:`clear` lets go of them (after buffers were replaced)."""

    def __init__(self):
        self._prepared = {}
        self._layouts = {}

    def _layout(self, method):
        """Positions of the compile-time (template) and of the scalar arguments of ``method``."""
        primal = method._primal
        layout = self._layouts.get(primal)
        if layout is None:
            offset = 0 if getattr(method, "_kernel_owner", None) is None or method._is_staticmethod else 1
            annotations = [argument.annotation for argument in primal.arguments[offset:]]
            templates = tuple(k for k, annotation in enumerate(annotations) if isinstance(annotation, ti.template))
            scalars = tuple(k for k, annotation in enumerate(annotations)
                            if id(annotation) in primitive_types.real_type_ids
                            or id(annotation) in primitive_types.integer_type_ids)
            layout = self._layouts[primal] = (templates, scalars)
        return layout

    def __call__(self, method, *args):
        templates, scalars = self._layout(method)
        key = (method._primal, getattr(method, "_kernel_owner", None) and id(method._kernel_owner),
               tuple(id(value) for value in args if isinstance(value, Ndarray)),
               tuple(args[k] for k in templates))
        prepared = self._prepared.get(key)
        if prepared is None:
            prepared = self._prepared[key] = PreparedKernel(method, *args)
        return prepared(*(args[k] for k in scalars))

    def clear(self):
        self._prepared.clear()
