"""The lane work array: its named blocks, laid out from their declaration.

The kernel runs ``L`` runs in lockstep ("lanes"); every fixed-size variable of the closed
loop is a block of ``L`` consecutive floats in one flat work array ``W``, variable ``v`` of
lane ``n`` at ``W[v * L + n]``. The blocks are declared once, here, by name and size, and
their offsets follow from the declaration (:class:`Blocks`); a control law's own
fixed-size blocks come after the core's, at an offset the kernel assembly gives it
(:mod:`stratoship.engine.codegen`). The module-level offsets below are compile-time
constants for numba.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Final

from stratoship.engine.config import METRIC_NAMES

__all__ = ["CORE", "Blocks"]


class Blocks:
    """Named blocks of consecutive variables, offsets in declaration order.

    Parameters
    ----------
    blocks : sequence of (str, int)
        ``(name, size)`` pairs; names unique, sizes >= 0.
    start : int
        Offset of the first block.

    Raises
    ------
    ValueError
        On a repeated name or a negative size.
    """

    def __init__(self, blocks: Sequence[tuple[str, int]], *, start: int = 0) -> None:
        self._offset: dict[str, int] = {}
        self._size: dict[str, int] = {}
        offset = start
        for name, size in blocks:
            if name in self._offset:
                raise ValueError(f"block {name!r} is declared twice")
            if isinstance(size, bool) or not isinstance(size, int) or size < 0:
                raise ValueError(f"block {name!r} must have an integer size >= 0, got {size!r}")
            self._offset[name] = offset
            self._size[name] = size
            offset += size
        self.start = start
        self.end = offset

    def __getitem__(self, name: str) -> int:
        """The offset of block ``name``."""
        return self._offset[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._offset)

    def size(self, name: str) -> int:
        """The size of block ``name``."""
        return self._size[name]

    @property
    def total(self) -> int:
        """Variables from ``start`` to the end of the last block."""
        return self.end - self.start


#: The core's blocks: the plant, the signals every law reads or writes, the RK4 scratch,
#: the online metrics.
CORE: Final = Blocks(
    [
        ("x", 1), ("y", 1), ("psi", 1), ("u", 1), ("v", 1), ("r", 1),  # state, in this order
        ("cos", 1), ("sin", 1),  # cos psi, sin psi, carried by rotation
        ("params", 9),  # the lane's airship, stratoship.params.PARAM_NAMES order
        ("K23", 1),  # its K^(2/3), m^2
        ("Minv", 9),  # its M^-1, row-major
        ("eta_d", 3),  # its target (constant reference) or its offset (moving reference)
        ("ref", 3),  # eta_d(t) at this sample, m, m, rad
        ("ref_dot", 3),  # eta_d_dot(t)
        ("ref_ddot", 3),  # eta_d_ddot(t), the feed-forward
        ("e", 3),  # e = eta - eta_d(t), yaw wrapped
        ("e_dot", 3),  # e_dot = eta_dot - eta_d_dot(t)
        ("e_dot_prev", 3),  # e_dot at the previous sample
        ("j_dot_nu", 2),  # J_dot nu (earth frame)
        ("s", 3),  # the law's sliding variable (or what it reports in its place)
        ("a", 3),  # the law's earth-frame acceleration command
        ("f_hat", 3),  # the law's estimate of f (zero unless it has one)
        ("tau", 3),  # the body force and moment sent to the plant
        ("k1", 6),  # first RK4 stage (x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot)
        ("d", 6),  # the stage derivative being computed
        ("acc", 6),  # k1 + 2 k2 + 2 k3 + k4
        ("stage", 5),  # the stage's (u, v, r, cos, sin)
        ("delta", 1),  # the heading increment of a rotation
        ("metrics", len(METRIC_NAMES)),  # the online metrics
        ("sign0", 3),  # sign(s) at t = 0
        ("last_violation", 1),  # last sample outside the tolerances (-1: none)
        ("a_prev", 3),  # a at the previous sample
        ("tau_prev", 3),  # tau at the previous sample
        ("code", 1),  # the status found at this step
        ("wind_now", 2),  # the earth-frame wind at the airship at this sample, m/s
        ("airspeed", 1),  # |nu - nu_w| at this sample, m/s
        ("turb_now", 2),  # body-axis turbulence (u_g, v_g) at the last turbulence sample
        ("turb_next", 2),  # ... and at the next one (linear in between), m/s
        ("turb_x", 3),  # the Dryden filters' states (x_u, x_1, x_2), dimensionless
        ("turb_at", 2),  # the turbulence at this sample (between now and next), m/s
        ("stage_pos", 2),  # the RK4 stage's (x, y), m (a wind field varies in space)
        ("field", 6),  # the wind field's w, its rate along the path, the air's acceleration
        ("p2", 10),  # P-square markers of the excursion's 95th percentile: heights, positions
        ("vane", 2),  # a weathervaning watch circle's filtered wind (w_x, w_y), m/s
    ]
)  # fmt: skip

# Offsets as plain module constants (numba freezes globals at compile time).
X: Final = CORE["x"]
Y: Final = CORE["y"]
PSI: Final = CORE["psi"]
U: Final = CORE["u"]
V: Final = CORE["v"]
R: Final = CORE["r"]
C: Final = CORE["cos"]
S: Final = CORE["sin"]
P: Final = CORE["params"]
K23: Final = CORE["K23"]
MINV: Final = CORE["Minv"]
ETA_D: Final = CORE["eta_d"]
REF: Final = CORE["ref"]
REF_DOT: Final = CORE["ref_dot"]
REF_DDOT: Final = CORE["ref_ddot"]
E: Final = CORE["e"]
ED: Final = CORE["e_dot"]
ED_PREV: Final = CORE["e_dot_prev"]
JD: Final = CORE["j_dot_nu"]
SV: Final = CORE["s"]
A: Final = CORE["a"]
FH: Final = CORE["f_hat"]
TAU: Final = CORE["tau"]
K1: Final = CORE["k1"]
D: Final = CORE["d"]
ACC: Final = CORE["acc"]
ST: Final = CORE["stage"]
DELTA: Final = CORE["delta"]
MET: Final = CORE["metrics"]
SIGN0: Final = CORE["sign0"]
LAST_VIOLATION: Final = CORE["last_violation"]
A_PREV: Final = CORE["a_prev"]
TAU_PREV: Final = CORE["tau_prev"]
CODE: Final = CORE["code"]
WIND_NOW: Final = CORE["wind_now"]
AIRSPEED: Final = CORE["airspeed"]
TURB_NOW: Final = CORE["turb_now"]
TURB_NEXT: Final = CORE["turb_next"]
TURB_X: Final = CORE["turb_x"]
TURB_AT: Final = CORE["turb_at"]
SP: Final = CORE["stage_pos"]
FIELD: Final = CORE["field"]
P2: Final = CORE["p2"]
VANE: Final = CORE["vane"]
#: Where a law's own fixed-size blocks start.
N_CORE: Final = CORE.end

# Metric offsets within the metrics block.
N_MET: Final = len(METRIC_NAMES)
M_SETTLE: Final = METRIC_NAMES.index("settling_time")
M_REACH: Final = METRIC_NAMES.index("reach_time_x")
M_EREACH: Final = METRIC_NAMES.index("e_reach_x")
M_ZERO: Final = METRIC_NAMES.index("zero_time_x")
M_IAE: Final = METRIC_NAMES.index("iae_x")
M_ISE: Final = METRIC_NAMES.index("ise_x")
M_ITAE: Final = METRIC_NAMES.index("itae_x")
M_EFFORT: Final = METRIC_NAMES.index("effort_u")
M_TV_A: Final = METRIC_NAMES.index("chatter_a_x")
M_TV_TAU: Final = METRIC_NAMES.index("chatter_tau_u")
M_PEAK_SPEED: Final = METRIC_NAMES.index("peak_speed")
M_PEAK_TAU: Final = METRIC_NAMES.index("peak_tau_u")
M_FINAL: Final = METRIC_NAMES.index("final_e_x")
M_WIND_MEAN: Final = METRIC_NAMES.index("wind_mean")
M_WIND_MAX: Final = METRIC_NAMES.index("wind_max")
M_TURB_SIGMA: Final = METRIC_NAMES.index("turbulence_sigma")
M_PEAK_AIRSPEED: Final = METRIC_NAMES.index("peak_airspeed")
M_WITHIN_1: Final = METRIC_NAMES.index("within_1km")
M_WITHIN_5: Final = METRIC_NAMES.index("within_5km")
M_P95: Final = METRIC_NAMES.index("p95_excursion")
M_MAX_EXC: Final = METRIC_NAMES.index("max_excursion")
