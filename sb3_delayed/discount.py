"""Delayed geometric discounts Phi_D(t) and their shifted criteria f^n(eta)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def check_gammas(
    gammas: Sequence[float] | np.ndarray, n_levels: int | None = None, name: str = "gammas"
) -> np.ndarray:
    """Validated float64 copy of discounts, each strictly inside (0, 1); errors name ``name``."""
    try:
        values = np.asarray(gammas, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a sequence of floats, got {gammas!r}") from error
    if values.size == 0:
        raise ValueError(f"{name} must hold at least one discount (delay D needs D+1 gammas)")
    if n_levels is not None and values.size != n_levels:
        raise ValueError(f"{name} must have length delay+1 = {n_levels}, got {values.size}")
    not_finite = np.flatnonzero(~np.isfinite(values))
    if not_finite.size:
        raise ValueError(f"{name} must be finite; {name}[{not_finite[0]}] = {values[not_finite[0]]!r}")
    bad = np.flatnonzero((values <= 0.0) | (values >= 1.0))
    if bad.size:
        raise ValueError(f"{name} must lie strictly inside (0, 1); {name}[{bad[0]}] = {values[bad[0]]!r}")
    return values


def check_weights(
    weights: Sequence[float] | np.ndarray | None, n_levels: int, name: str = "weights"
) -> np.ndarray:
    """Validated float64 weights of length ``n_levels``; ``None`` gives the one-hot ``e_D`` (``L_D``)."""
    if weights is None:
        # the paper's criterion L_D: one-hot on the last level
        one_hot = np.zeros(n_levels)
        one_hot[-1] = 1.0
        return one_hot
    try:
        values = np.asarray(weights, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a sequence of floats, got {weights!r}") from error
    if values.size != n_levels:
        raise ValueError(f"{name} must have length delay+1 = {n_levels}, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{name} must be finite, got {values.tolist()}")
    return values


class DelayedDiscount:
    """The criterion ``eta(t) = sum_d w_d Phi_d(t)`` built from discounts ``gamma_0 .. gamma_D``.

    ``Phi_d(t) = h_t(gamma_0, .., gamma_d)`` is the complete homogeneous symmetric polynomial:
    the sum over compositions ``a_0 + .. + a_d = t`` of ``prod_i gamma_i^a_i``.

    :param gammas: the D+1 discounts, each strictly inside (0, 1).
    :param weights: the D+1 real weights ``w_d``; default one-hot on D (the paper's ``L_D``).
    """

    def __init__(
        self, gammas: Sequence[float] | np.ndarray, weights: Sequence[float] | np.ndarray | None = None
    ):
        #: the discounts ``gamma_0 .. gamma_D``, shape (D+1,), read-only
        self.gammas: np.ndarray = check_gammas(gammas)
        #: the criterion's weights ``w_0 .. w_D``, shape (D+1,), read-only
        self.weights: np.ndarray = check_weights(weights, self.gammas.size)
        self.gammas.setflags(write=False)
        self.weights.setflags(write=False)

    @property
    def delay(self) -> int:
        """The delay D (number of discounts minus one)."""
        return int(self.gammas.size - 1)

    @property
    def n_levels(self) -> int:
        """D + 1, the number of value levels."""
        return int(self.gammas.size)

    def phi(self, horizon: int) -> np.ndarray:
        """``Phi_d(t)`` for d = 0..D and t = 0..horizon-1, shape (D+1, horizon)."""
        horizon = int(horizon)
        if horizon < 0:
            raise ValueError(f"horizon must be >= 0, got {horizon}")
        table = np.zeros((self.n_levels, horizon))
        if horizon == 0:
            return table
        # imported here: scipy.signal takes about a second to import, and most users never call phi
        from scipy.signal import lfilter

        # Phi_0(t) = gamma_0^t, by repeated products (the first-order filter of an impulse)
        impulse = np.zeros(horizon)
        impulse[0] = 1.0
        table[0] = lfilter([1.0], [1.0, -self.gammas[0]], impulse)
        # recurrence: Phi_d(t) = Phi_{d-1}(t) + gamma_d * Phi_d(t-1), a first-order filter of Phi_{d-1}
        for d in range(1, self.n_levels):
            table[d] = lfilter([1.0], [1.0, -self.gammas[d]], table[d - 1])
        return table

    def eta(self, horizon: int) -> np.ndarray:
        """``eta(t) = sum_d w_d Phi_d(t)`` for t = 0..horizon-1, shape (horizon,)."""
        return self.weights @ self.phi(horizon)

    @property
    def gamma_matrix(self) -> np.ndarray:
        """Upper-triangular ``Gamma[i, j] = gamma_i`` for ``j >= i``: ``f(eta)`` has weights ``Gamma @ w``."""
        return np.triu(np.repeat(self.gammas[:, None], self.n_levels, axis=1))

    def gamma_power(self, n: int) -> np.ndarray:
        """``Gamma^n``; column d holds the bootstrap weights of level d after n steps."""
        if int(n) < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        return np.linalg.matrix_power(self.gamma_matrix, int(n))

    def shifted(self, n: int) -> DelayedDiscount:
        """The criterion ``f^n(eta)``: same gammas, weights ``Gamma^n @ w``.

        Its value at t is ``eta(t + n)``: following the shifted criterion from step n on is
        following ``eta`` from step 0.
        """
        return DelayedDiscount(self.gammas, self.gamma_power(n) @ self.weights)

    def shifted_weights(self, horizon: int) -> np.ndarray:
        """The weights of ``shifted(n)`` for n = 0..horizon-1, each row rescaled by a positive factor to
        ``sum_d |c_d| m_d = mass()`` (``m_d`` the level masses), shape (horizon, D+1); for non-negative
        weights row 0 is ``weights`` and every row has this criterion's mass.

        A positive factor does not change what a policy maximises, and it keeps the rows at one scale
        (``Gamma^n @ w`` itself decays like ``gamma^n``; the absolute values keep the factor positive and
        away from 0 for signed weights): row n is what GSAC's actor maximises after n steps of an episode
        under ``criterion_origin="episode"``. Computed by the recursion ``w_{n+1} = Gamma @ w_n`` with
        the rescaling at every step (no underflow for long horizons)."""
        horizon = int(horizon)
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        masses, mass = self.level_masses(), self.mass()
        if not mass > 0.0:
            raise ValueError(f"shifted weights need a positive criterion mass, got {mass} for {self!r}")
        rows = np.empty((horizon, self.n_levels))
        rows[0] = self.weights * (mass / float(np.abs(self.weights) @ masses))
        for n in range(1, horizon):
            shifted = self.gamma_matrix @ rows[n - 1]
            rows[n] = shifted * (mass / float(np.abs(shifted) @ masses))
        return rows

    def is_time_consistent(self, horizon: int = 1000) -> bool:
        """Whether ``shifted(n)`` is this criterion up to a positive factor for every n < ``horizon`` (a
        geometric discount, e.g. delay 0 or weights on level 0 only): then the greedy policy of the
        stationary criterion keeps its plan and the elapsed step carries no information."""
        rows = self.shifted_weights(horizon)
        return bool(np.allclose(rows, rows[0], rtol=1e-12, atol=1e-12 * np.abs(rows[0]).max()))

    def rises(self, horizon: int = 1000) -> bool:
        """Whether ``eta(t + 1) > eta(t)`` for some t < ``horizon``: a reward paid once then looks better
        when it is paid later, and a stationary greedy agent postpones it (SPEC section 8)."""
        return bool(np.any(np.diff(self.eta(int(horizon) + 1)) > 0.0))

    def mean_delay(self) -> float:
        """The mean of ``eta / mass`` as a distribution over t: ``sum_d w_d m_d mu_d / sum_d w_d m_d`` with
        ``mu_d = sum_{i<=d} gamma_i / (1 - gamma_i)``, the mean of a sum of d+1 geometric delays
        (``Phi_1`` with gammas 0.99: 198 steps). Needs a positive mass."""
        masses, mass = self.level_masses(), self.mass()
        if not mass > 0.0:
            raise ValueError(f"the mean delay needs a positive criterion mass, got {mass} for {self!r}")
        level_means = np.cumsum(self.gammas / (1.0 - self.gammas))
        return float((self.weights * masses) @ level_means / mass)

    def matched_gamma(self) -> float:
        """The geometric discount with the same mean delay: ``gamma / (1 - gamma) = mean_delay()``, so
        ``gamma = mu / (1 + mu)`` (``Phi_1``, gammas 0.99: 0.99497; ``Phi_0 + 0.1 Phi_1``: 0.99474). The
        horizon-matched baseline of SPEC section 8."""
        mean = self.mean_delay()
        return mean / (1.0 + mean)

    def level_masses(self) -> np.ndarray:
        """``sum_t Phi_d(t) = prod_{i<=d} 1 / (1 - gamma_i)`` for each level d."""
        return np.cumprod(1.0 / (1.0 - self.gammas))

    def absorbing_gains(self) -> np.ndarray:
        """``(1 - gamma_0) m_d - 1`` for each level d (``m_d`` the level masses): what a reward ``r`` paid
        at every step from now on at the rate ``(1 - gamma_0) r`` adds to level d's value beyond ``r``
        itself. Level 0 gains nothing (``sum_t gamma_0^t (1 - gamma_0) r = r``)."""
        gains = (1.0 - self.gammas[0]) * self.level_masses() - 1.0
        gains[0] = 0.0  # exactly: (1 - gamma_0) / (1 - gamma_0) - 1 may round to 1e-16
        return gains

    def mass(self) -> float:
        """``sum_t eta(t) = sum_d w_d prod_{i<=d} 1/(1 - gamma_i)``."""
        return float(self.weights @ self.level_masses())

    @classmethod
    def toward_geometric(cls, gamma: float, target_gamma: float, delay: int) -> DelayedDiscount:
        """A monotone criterion close to the geometric discount ``target_gamma^t`` whose levels all
        bootstrap with the smaller ``gamma``.

        For equal discounts ``sum_{K>=0} delta^K Phi_K(t) = (gamma / (1 - delta))^t / (1 - delta)``, so with
        ``delta = 1 - gamma / target_gamma`` the weights ``w_K = (1 - delta) delta^K``, ``K = 0..delay``,
        give ``eta(t) -> target_gamma^t`` as the delay grows (the truncation only removes weight at late t;
        ``geometric_deviation`` says how much). ``eta`` is decreasing: no hump, so no time inconsistency
        of the kind ``L_D`` has. Use its weights as GSAC's ``delay_weights``, with
        ``gammas=[gamma] * (delay + 1)``.

        :param gamma: the discount of every level, in (0, 1)
        :param target_gamma: the geometric discount to approach, in (gamma, 1)
        :param delay: D >= 0 (D = 0 is the geometric discount ``gamma`` itself)
        """
        check_gammas([gamma, target_gamma], name="(gamma, target_gamma)")
        if not target_gamma > gamma:
            raise ValueError(f"target_gamma must be larger than gamma, got {target_gamma} <= {gamma}")
        if isinstance(delay, bool) or int(delay) != delay or delay < 0:
            raise ValueError(f"delay must be an integer >= 0, got {delay!r}")
        delta = 1.0 - gamma / target_gamma
        weights = (1.0 - delta) * delta ** np.arange(int(delay) + 1)
        return cls([gamma] * (int(delay) + 1), weights)

    def geometric_deviation(self, target_gamma: float, horizon: int = 400) -> float:
        """``max_{t < horizon} |eta(t) / target_gamma^t - 1|``: how far ``eta`` is from ``target_gamma^t``."""
        check_gammas([target_gamma], name="target_gamma")
        horizon = int(horizon)
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        reference = target_gamma ** np.arange(horizon)
        return float(np.max(np.abs(self.eta(horizon) / reference - 1.0)))

    def __repr__(self) -> str:
        return f"DelayedDiscount(gammas={self.gammas.tolist()}, weights={self.weights.tolist()})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DelayedDiscount):
            return NotImplemented
        return np.array_equal(self.gammas, other.gammas) and np.array_equal(self.weights, other.weights)

    def __hash__(self) -> int:
        return hash((self.gammas.tobytes(), self.weights.tobytes()))
