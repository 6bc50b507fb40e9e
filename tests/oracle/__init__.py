"""An independent NumPy oracle of skyflock's laws and lockstep loop.

The shipped code holds each law once, as a compiled function over one vehicle; these are the
readable whole-swarm NumPy forms they were first written in (eq. 1-7, 9-25, 26-50), kept only
to check the compiled path against (equal to 1e-9 in tests/test_fast_path.py and the law
tests) and as the baseline of the benchmarks.
"""
