"""The fuzzy-logic approximator (29)-(32) and its adaptive law (33).

``f_hat(x) = Theta^T xi(x)`` with ``m`` rules, Gaussian memberships
``mu_jl(x_j) = exp(-((x_j - c_jl) / b_jl)^2)`` and the normalised basis
``xi_l = prod_j mu_jl / sum_l prod_j mu_jl``. A product of 15 Gaussians underflows to
``0 / 0`` far from every centre, so the basis is computed as the softmax of the summed
negative squared distances (identical in exact arithmetic, never 0/0, always sums to 1).

The paper gives no rule count, centres or widths (spec decision, docs/model.md): inputs are
normalised by fixed scales, the centres are a scrambled Halton set in [-1, 1]^n (seeded,
so deterministic) and all widths are equal.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.control.base import N_FLS_INPUTS
from stratoship.numerics import exp_nonpositive

__all__ = [
    "DEFAULT_INPUT_SCALE",
    "FuzzyApproximator",
    "adapt",
    "fls_basis",
    "fls_output",
    "kernel_tables",
]

FloatArray = npt.NDArray[np.float64]

#: Scales of the paper's input x = [e, e_dot, eta, eta_dot, eta_ddot] (m, m/s, m/s^2; rad,
#: rad/s, rad/s^2): the size of each signal in the yang2019 manoeuvre.
DEFAULT_INPUT_SCALE: Final[tuple[float, ...]] = (
    2000.0, 2000.0, math.pi,
    100.0, 100.0, 1.0,
    2000.0, 2000.0, math.pi,
    100.0, 100.0, 1.0,
    10.0, 10.0, 1.0,
)  # fmt: skip


@dataclass(frozen=True, slots=True, init=False)
class FuzzyApproximator:
    """Gaussian-rule fuzzy approximator with the adaptive law (33).

    Parameters
    ----------
    n_rules : int
        Number of rules m (>= 1).
    width : float
        Common membership width b in normalised input units (> 0).
    input_scale : sequence of float
        Scale of each input (> 0); the rules see ``x_j / input_scale_j``. Its length is the
        number of inputs (15 for the paper's x).
    gamma_W : float
        Adaptation gain, ``Gamma_W = gamma_W I_m`` (> 0).
    beta_W : float
        Leakage (sigma-modification) gain of (33) (> 0).
    seed : int
        Seed of the scrambled Halton centres (>= 0).
    """

    n_rules: int
    width: float
    input_scale: tuple[float, ...]
    gamma_W: float
    beta_W: float
    seed: int

    def __init__(
        self,
        *,
        n_rules: int = 8,
        width: float = 1.0,
        input_scale: Sequence[float] = DEFAULT_INPUT_SCALE,
        gamma_W: float = 2.0,
        beta_W: float = 0.01,
        seed: int = 0,
    ) -> None:
        if isinstance(n_rules, bool) or not isinstance(n_rules, int) or n_rules < 1:
            raise ValueError(f"controller.fls.n_rules must be an integer >= 1, got {n_rules!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"controller.fls.seed must be an integer >= 0, got {seed!r}")
        scales = tuple(float(v) for v in input_scale)
        if not scales or not all(math.isfinite(v) and v > 0.0 for v in scales):
            raise ValueError(
                f"controller.fls.input_scale must be positive finite numbers, got {list(scales)}"
            )
        for field, value in (("width", width), ("gamma_W", gamma_W), ("beta_W", beta_W)):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"controller.fls.{field} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"controller.fls.{field} must be finite and > 0, got {value!r}")
        object.__setattr__(self, "n_rules", n_rules)
        object.__setattr__(self, "width", float(width))
        object.__setattr__(self, "input_scale", scales)
        object.__setattr__(self, "gamma_W", float(gamma_W))
        object.__setattr__(self, "beta_W", float(beta_W))
        object.__setattr__(self, "seed", seed)

    @property
    def n_inputs(self) -> int:
        """Number of inputs of the approximator."""
        return len(self.input_scale)

    def centres(self) -> FloatArray:
        """Rule centres, shape (n_rules, n_inputs), normalised units in [-1, 1]."""
        return _halton_centres(self.n_inputs, self.n_rules, self.seed).copy()

    def inv_width(self) -> FloatArray:
        """Reciprocal widths ``1 / b_jl``, shape (n_rules, n_inputs)."""
        return np.full((self.n_rules, self.n_inputs), 1.0 / self.width)

    def in_scale(self) -> FloatArray:
        """Reciprocal input scales, shape (n_inputs,)."""
        return 1.0 / np.asarray(self.input_scale, dtype=np.float64)

    def basis(self, x: npt.ArrayLike) -> FloatArray:
        """The basis xi(x) of (30) for a batch of inputs.

        Parameters
        ----------
        x : array_like, shape (n_samples, n_inputs) or (n_inputs,)
            Inputs in physical units.

        Returns
        -------
        numpy.ndarray, shape (n_samples, n_rules) or (n_rules,)
            Non-negative, each row sums to 1.
        """
        arr = np.asarray(x, dtype=np.float64)
        single = arr.ndim == 1
        arr = np.atleast_2d(arr)
        if arr.shape[1] != self.n_inputs:
            raise ValueError(f"x must have {self.n_inputs} columns, got shape {arr.shape}")
        z = arr * self.in_scale()
        d = (((z[:, None, :] - self.centres()[None, :, :]) * self.inv_width()) ** 2).sum(axis=2)
        logits = -d
        logits -= logits.max(axis=1, keepdims=True)
        w = np.exp(logits)
        xi: FloatArray = w / w.sum(axis=1, keepdims=True)
        return np.asarray(xi[0] if single else xi, dtype=np.float64)

    def fit(self, x: npt.ArrayLike, y: npt.ArrayLike, *, ridge: float = 1e-9) -> FloatArray:
        """Least-squares weights Theta* of (31) for samples of a target function (offline).

        Parameters
        ----------
        x : array_like, shape (n_samples, n_inputs)
        y : array_like, shape (n_samples, n_outputs)
        ridge : float
            Tikhonov regularisation, relative to the largest singular value squared.

        Returns
        -------
        numpy.ndarray, shape (n_rules, n_outputs)
        """
        xi = self.basis(x)
        target = np.asarray(y, dtype=np.float64)
        if target.ndim == 1:
            target = target[:, None]
        gram = xi.T @ xi
        reg = ridge * np.linalg.norm(gram, 2)
        return np.asarray(
            np.linalg.solve(gram + reg * np.eye(self.n_rules), xi.T @ target), dtype=np.float64
        )

    def gains_dict(self) -> dict[str, object]:
        return {
            "n_rules": self.n_rules,
            "width": self.width,
            "input_scale": list(self.input_scale),
            "gamma_W": self.gamma_W,
            "beta_W": self.beta_W,
            "seed": self.seed,
        }


@functools.lru_cache(maxsize=64)
def _halton_centres(n_inputs: int, n_rules: int, seed: int) -> FloatArray:
    """Scrambled Halton points mapped to [-1, 1] (cached: building the sampler costs ~1 ms)."""
    from scipy.stats import qmc

    sampler = qmc.Halton(d=n_inputs, scramble=True, seed=seed)
    return np.asarray(2.0 * sampler.random(n_rules) - 1.0, dtype=np.float64)


def _check_inputs(n: int) -> None:
    if n != N_FLS_INPUTS:
        raise ValueError(
            f"controller.fls.input_scale must have {N_FLS_INPUTS} values "
            f"(x = [e, e_dot, eta, eta_dot, eta_ddot]) in closed loop, got {n}"
        )


def kernel_tables(
    centres: FloatArray, inv_width: FloatArray, in_scale: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The rule tables in the form :func:`fls_basis` takes.

    When each input's width is the same for every rule (always so for
    :class:`FuzzyApproximator`), ``1 / b_j`` is folded into the input scale and the centres
    (exact for the default unit widths), and the centres become the affine form of the
    logits (see :func:`fls_basis`); otherwise the tables pass through.

    Parameters
    ----------
    centres, inv_width : numpy.ndarray, shape (n_rules, n_inputs)
        Rule centres (normalised units) and reciprocal widths.
    in_scale : numpy.ndarray, shape (n_inputs,)
        Reciprocal input scales.

    Returns
    -------
    tuple of numpy.ndarray
        ``(centres, inv_width, in_scale)``, C-contiguous: shapes (n_rules, n_inputs + 1),
        (n_rules, 0) and (n_inputs,) in the affine form.
    """
    if centres.shape[0] > 0 and np.all(inv_width == inv_width[0]):
        in_scale = in_scale * inv_width[0]
        c = centres * inv_width[0]
        centres = np.hstack([2.0 * c, -(c * c).sum(axis=1, keepdims=True)])
        inv_width = np.zeros((centres.shape[0], 0))
    return (
        np.ascontiguousarray(centres, dtype=np.float64),
        np.ascontiguousarray(inv_width, dtype=np.float64),
        np.ascontiguousarray(in_scale, dtype=np.float64),
    )


@njit(cache=True, inline="always")
def _dot4(z: FloatArray, c: FloatArray, w: FloatArray, n: int, affine: bool) -> float:
    """``sum_j z_j c_j`` (``affine``) or ``-sum_j ((z_j - c_j) w_j)^2``, j < n.

    Four partial sums, so the chain of dependent additions is a quarter as long.
    """
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    j = 0
    if affine:
        while j + 4 <= n:
            a0 += z[j] * c[j]
            a1 += z[j + 1] * c[j + 1]
            a2 += z[j + 2] * c[j + 2]
            a3 += z[j + 3] * c[j + 3]
            j += 4
        while j < n:
            a0 += z[j] * c[j]
            j += 1
    else:
        while j + 4 <= n:
            t0 = (z[j] - c[j]) * w[j]
            t1 = (z[j + 1] - c[j + 1]) * w[j + 1]
            t2 = (z[j + 2] - c[j + 2]) * w[j + 2]
            t3 = (z[j + 3] - c[j + 3]) * w[j + 3]
            a0 -= t0 * t0
            a1 -= t1 * t1
            a2 -= t2 * t2
            a3 -= t3 * t3
            j += 4
        while j < n:
            t0 = (z[j] - c[j]) * w[j]
            a0 -= t0 * t0
            j += 1
    return (a0 + a1) + (a2 + a3)


@njit(cache=True, inline="always")
def fls_basis(
    z: FloatArray, centres: FloatArray, inv_width: FloatArray, g: FloatArray, xi: FloatArray
) -> None:
    """Softmax form of the fuzzy basis xi(x) of (30), written into ``xi``.

    ``xi_l = exp(g_l - max_k g_k) / sum_k exp(g_k - max_k g_k)`` with the logits
    ``g_l = -d_l``, ``d_l = sum_j ((z_j - c_lj) / b_lj)^2``: the largest term is exp(0) = 1,
    so the basis is never 0/0 and sums to 1.

    Parameters
    ----------
    z : numpy.ndarray, shape (n_inputs,)
        Normalised input.
    centres, inv_width : numpy.ndarray, shape (n_rules, n_inputs)
        Rule centres and reciprocal widths, one row per rule. When every rule has the same
        width on each input, the widths are folded into ``z`` and the centres, and
        ``inv_width`` has shape (n_rules, 0); ``centres`` then holds the affine form of the
        logits, shape (n_rules, n_inputs + 1): ``2 c_lj`` and a last column
        ``-sum_j c_lj^2``. The ``-sum_j z_j^2`` that completes ``-d_l`` is the same for
        every rule and cancels in the softmax, so ``g_l = -sum_j c_lj^2 + sum_j z_j 2 c_lj``
        (one multiply-add per term).
    g : numpy.ndarray, shape (n_rules,)
        Scratch space for the logits.
    xi : numpy.ndarray, shape (n_rules,)
        Output: the basis, non-negative, summing to 1.
    """
    m = centres.shape[0]
    n = z.shape[0]
    affine = inv_width.shape[1] == 0
    for ell in range(m):
        c = centres[ell]
        if affine:
            g[ell] = c[n] + _dot4(z, c, c, n, True)
        else:
            g[ell] = _dot4(z, c, inv_width[ell], n, False)
    g_max = -np.inf
    for ell in range(m):
        g_max = max(g_max, g[ell])
    for ell in range(m):  # a loop of its own, free of the sum, so LLVM can vectorise it
        xi[ell] = exp_nonpositive(g[ell] - g_max)
    total = 0.0
    for ell in range(m):
        total += xi[ell]
    inv_total = 1.0 / total
    for ell in range(m):
        xi[ell] *= inv_total


@njit(cache=True, inline="always")
def fls_output(theta_T: FloatArray, xi: FloatArray) -> tuple[float, float, float]:
    """``f_hat = Theta^T xi`` of (30); ``theta_T`` is Theta transposed, shape (3, n_rules)."""
    f0 = 0.0
    f1 = 0.0
    f2 = 0.0
    for ell in range(xi.shape[0]):
        f0 += theta_T[0, ell] * xi[ell]
        f1 += theta_T[1, ell] * xi[ell]
        f2 += theta_T[2, ell] * xi[ell]
    return f0, f1, f2


@njit(cache=True, inline="always")
def adapt(
    theta_T: FloatArray,
    xi: FloatArray,
    s0: float,
    s1: float,
    s2: float,
    gamma_W: float,
    beta_W: float,
    dt: float,
) -> None:
    """One step of the adaptive law (33), in place: semi-implicit in the leakage.

    ``Theta_dot = Gamma_W xi s^T - beta_W ||s|| Gamma_W Theta``, ``Gamma_W = gamma_W I``,
    over one controller sample with ``xi`` and ``s`` held::

        Theta_(k+1) = (Theta_k + dt gamma_W xi s^T) / (1 + dt gamma_W beta_W ||s||)

    (backward Euler on the leakage, forward on the forcing). It is first order like explicit
    Euler, keeps the law's equilibrium ``Theta* = xi s^T / (beta_W ||s||)`` exactly, and is
    stable for every gain: explicit Euler's leakage factor ``1 - dt gamma_W beta_W ||s||``
    turns negative, and the weights oscillate and grow, once ``dt gamma_W beta_W ||s|| > 2``,
    which the large ``s`` of the reaching phase reaches at ``beta_W = 0.1``.

    Parameters
    ----------
    theta_T : numpy.ndarray, shape (3, n_rules)
        Theta transposed, updated in place.
    xi : numpy.ndarray, shape (n_rules,)
        Basis at the current sample.
    s0, s1, s2 : float
        Sliding variable.
    gamma_W, beta_W : float
        Adaptation and leakage gains.
    dt : float
        Controller sample time, s.
    """
    g = gamma_W * dt
    shrink = 1.0 / (1.0 + g * beta_W * math.sqrt(s0 * s0 + s1 * s1 + s2 * s2))
    for ell in range(xi.shape[0]):
        gx = g * xi[ell]
        theta_T[0, ell] = (theta_T[0, ell] + gx * s0) * shrink
        theta_T[1, ell] = (theta_T[1, ell] + gx * s1) * shrink
        theta_T[2, ell] = (theta_T[2, ell] + gx * s2) * shrink
