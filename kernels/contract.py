"""What the kernels and the sweep agree on: the pantograph limits the kernels' data layout
is sized for, and the failure codes a lane stops with, with their texts. The kernels own
them (``kernels`` imports nothing from ``sweep``); `sweep.dynamics.types` re-exports them
under the same names. No Taichi here: importing this module starts no runtime.
"""

MAX_PANTOGRAPH_MASSES = 4  # pantograph masses per head (the kernels' arrays are padded to it)
MAX_PANTOGRAPHS = 4  # heads on one train

# Failure codes of a lane (the kernels' status, the twins' errors).
OK, NON_FINITE, TOO_LARGE, NOT_CONVERGED, NOT_CONVERGED_GEOMETRIC, CONTACT_NOT_SETTLED = 0, 1, 2, 3, 4, 5
FAILURE_TEXT = {
    NON_FINITE: "non-finite value",
    TOO_LARGE: "catenary displacement exceeds max_displacement_m",
    NOT_CONVERGED: "slack-dropper iteration did not converge",
    NOT_CONVERGED_GEOMETRIC: "geometric (cable remainder) iteration did not converge",
    CONTACT_NOT_SETTLED: "the pantographs' contact active set did not settle",
}
