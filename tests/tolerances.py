"""Named tolerances shared by the suite, each with what it allows and why.

A comparison states what it means (tests/test_tolerance_floors.py): a relative error with no
absolute floor (``rel=…, abs=0``), or an absolute tolerance in the quantity's unit."""

# Relative round-off of a short chain of double-precision arithmetic: the unit round-off is
# 1.1e-16, and the suite's exact-in-principle quantities (areas, volumes, lattice densities,
# fitted slopes of exact data) measure 0 to 3e-15 (tests/tolerance_audit.py).
ROUND_OFF = 1e-14
# Absolute round-off of a coordinate of the thesis scenes (|x| ≤ 0.7 m, one ulp 1.1e-16 m):
# measured 0 to 9e-17 m on coordinates built from millimetre inputs.
COORDINATE_ROUND_OFF_M = 1e-15
