"""The numba decorators of the compiled kernels, chosen for what compiling them costs.

``kernel``: a compiled function that Python calls, cached on disk (``kernel_cache``). ``callee``: one that
only compiled code calls, compiled without the Python wrapper (the unboxing and boxing
code numba would otherwise compile with every function). ``inlined``: inlined into its
callers by numba: a function with a single caller whose own callees would otherwise be
optimised and compiled once more in it, or one too small for a compilation of its own.
None gets numba's C-callable wrapper (for first-class function use, which the model has
none of).
"""
from .kernel_cache import cached_njit

kernel = cached_njit(no_cfunc_wrapper=True)
callee = cached_njit(no_cfunc_wrapper=True, no_cpython_wrapper=True)
inlined = cached_njit(inline="always")
