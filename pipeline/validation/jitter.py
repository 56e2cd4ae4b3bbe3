"""Mean-square stability of the sampled loop under random timing: computed torque's error equation
per joint (the double integrator under PD, [14.25] with [14.26]) with a zero-order hold, whose
command sent at t_k arrives after a random delay tau_k in [0, h) drawn independently at each
sample, or is lost with probability `loss` (the previous command then stays held).

Each period is then one of a set of linear maps of the state s_k = (e_k, e_dot_k, u_{k-1}) (u_{k-1}
the command held at t_k): A(tau) when the sample arrives tau after t_k (the held command acts over
[t_k, t_k + tau], the new one after: margins.sampled_loop_matrix), A_lost when it is lost. With the
modes drawn i.i.d. (probability p_i of A_i), the second moment S_k = E[s_k s_k^T] evolves exactly
by vec(S_{k+1}) = Lambda vec(S_k), Lambda = sum_i p_i A_i (x) A_i (a jump linear system's
second-moment operator), so the loop is mean-square stable, E|s_k|^2 -> 0 from every start, if
and only if the spectral radius of Lambda is below 1 (Costa, Fragoso and Marques, "Discrete-Time
Markov Jump Linear Systems", 2005, for the i.i.d. case of a Markov chain). Delays of a period or
more (where samples can overtake one another) are not modelled here.
"""
from __future__ import annotations

import itertools

import numpy as np

from .margins import sampled_loop_matrix


def lost_matrix(h: float) -> np.ndarray:
    """The period whose sample is lost: the held command u_{k-1} acts over the whole period and
    stays held (state e, e_dot, u_{k-1}; e'' = u)."""
    return np.array([[1.0, h, 0.5 * h * h], [0.0, 1.0, h], [0.0, 0.0, 1.0]])


def uniform_delays(low: float, high: float, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """A delay uniform over [low, high] quantised to the grid of `resolution` [s] (the master's
    resolution, or coarser): the grid's points in the interval, equally likely (delays, probabilities)."""
    if not 0.0 <= low <= high:
        raise ValueError(f"expected 0 <= low <= high, got [{low:g}, {high:g}]")
    k0, k1 = int(np.ceil(low / resolution - 1e-9)), int(np.floor(high / resolution + 1e-9))
    taus = np.arange(k0, max(k0, k1) + 1) * resolution
    return taus, np.full(len(taus), 1.0 / len(taus))


def second_moment_operator(Kp: float, Kd: float, h: float, delays, probabilities, loss: float = 0.0) -> np.ndarray:
    """Lambda = (1 - loss) sum_i p_i A(tau_i) (x) A(tau_i) + loss A_lost (x) A_lost (9 x 9), for
    delays tau_i in [0, h) with probabilities p_i (summing to 1)."""
    delays, probabilities = np.asarray(delays, float), np.asarray(probabilities, float)
    if np.any(delays < 0) or np.any(delays >= h):
        raise ValueError("delays must lie in [0, h): a delay of a period or more is not this model's")
    if abs(probabilities.sum() - 1.0) > 1e-9 or np.any(probabilities < 0) or not 0.0 <= loss <= 1.0:
        raise ValueError("expected probabilities >= 0 summing to 1 and a loss probability in [0, 1]")
    out = np.zeros((9, 9))
    for tau, p in zip(delays, probabilities):
        A = sampled_loop_matrix(Kp, Kd, h, float(tau))
        out += (1.0 - loss) * p * np.kron(A, A)
    L = lost_matrix(h)
    return out + loss * np.kron(L, L)


def mean_square_radius(Kp: float, Kd: float, h: float, delays, probabilities, loss: float = 0.0) -> float:
    """The spectral radius rho of the second-moment operator: below 1 if and only if the loop is
    mean-square stable (E|s_k|^2 then decays like rho^k)."""
    return float(np.max(np.abs(np.linalg.eigvals(second_moment_operator(Kp, Kd, h, delays, probabilities, loss)))))


def _jitter_steps(h: float, low: float, resolution: float) -> int:
    """The most grid steps of jitter above `low` whose delays all stay below a period: the largest k
    with low + k resolution < h (-1 when `low` itself is a period or more)."""
    return int(np.floor((h - low) / resolution - 1e-9))


def _largest_stable(stable, lo: int, top: int) -> int:
    """The largest k in [lo, top] with stable(k), by bisection: stable(lo) is known, and stability is
    taken to hold on a prefix of the grid (the margins' premise, checked by the tests on a scan)."""
    if lo >= top or stable(top):
        return max(lo, top)
    hi = top
    while hi - lo > 1:  # stable at lo, not at hi
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def mean_square_jitter_margin(Kp: float, Kd: float, h: float, low: float, resolution: float,
                              loss: float = 0.0) -> float:
    """The largest J on the grid of `resolution` with low + J < h for which delays uniform over
    [low, low + J] (quantised to `resolution`) keep the loop mean-square stable; 0.0 when none does
    (the loop is not stable at `low` alone), the grid's last J below a period when all of them do."""
    def stable(j: float) -> bool:
        return mean_square_radius(Kp, Kd, h, *uniform_delays(low, low + j, resolution), loss) < 1.0

    top = _jitter_steps(h, low, resolution)
    if top < 0 or not stable(0.0):
        return 0.0
    return _largest_stable(lambda k: stable(k * resolution), 0, top) * resolution


def almost_sure_exponent(Kp: float, Kd: float, h: float, low: float, high: float, resolution: float,
                         loss: float = 0.0, steps: int = 40_000, seed: int = 0) -> float:
    """The top Lyapunov exponent per period of the same random loop (delays uniform over [low, high]
    on the grid of `resolution`, i.i.d., losses with probability `loss`): lim 1/N log |A_N ... A_1 s|,
    estimated over `steps` periods (the draws from `seed`, the same uniforms for every [low, high]:
    common random numbers). Below 0 every sample path converges, almost surely (Furstenberg and
    Kesten, 1960); mean-square stability (mean_square_radius < 1) implies it, not the converse: a
    run, one sample path, can converge where the expected energy grows."""
    taus, _ = uniform_delays(low, high, resolution)
    mats = np.array([sampled_loop_matrix(Kp, Kd, h, float(t)) for t in taus])
    rng = np.random.default_rng(seed)
    pick = (rng.random(steps) * len(taus)).astype(int)
    lost = rng.random(steps) < loss
    L = lost_matrix(h)
    s, total = np.array([1.0, 0.0, 0.0]), 0.0
    for k in range(steps):
        s = (L if lost[k] else mats[pick[k]]) @ s
        n = float(np.sqrt(s @ s))
        total += np.log(n)
        s = s / n
    return total / steps


def almost_sure_jitter_margin(Kp: float, Kd: float, h: float, low: float, resolution: float,
                              loss: float = 0.0, steps: int = 40_000) -> float:
    """The largest J on the grid with low + J < h for which delays uniform over [low, low + J] keep the
    top Lyapunov exponent below 0 (almost_sure_exponent), to one grid step (mean_square_jitter_margin's
    bracket as its lower end: mean-square stability implies almost-sure)."""
    def stable(j: float) -> bool:
        return almost_sure_exponent(Kp, Kd, h, low, low + j, resolution, loss, steps) < 0.0

    top = _jitter_steps(h, low, resolution)
    if top < 0:
        return 0.0
    lo = int(round(mean_square_jitter_margin(Kp, Kd, h, low, resolution, loss) / resolution))
    return _largest_stable(lambda k: stable(k * resolution), lo, top) * resolution


# ---- delays that vary in any way within [low, high] (no distribution): the worst case ----------------
def worst_switching(Kp: float, Kd: float, h: float, low: float, high: float, points: int = 5,
                    longest: int = 4) -> tuple[float, tuple[float, ...]]:
    """The fastest growth per period over the periodic delay sequences of length <= `longest` on
    `points` delays spread over [low, high]: (rho(A(tau_k) ... A(tau_1))^(1/k), the sequence). A lower
    bound of the joint spectral radius: above 1, that sequence repeated destabilises the loop even
    where every constant delay of [low, high] keeps it stable."""
    taus = np.linspace(low, high, points)
    mats = {float(t): sampled_loop_matrix(Kp, Kd, h, float(t)) for t in taus}
    best, worst = -1.0, ()
    for k in range(1, longest + 1):
        for seq in itertools.product(mats, repeat=k):
            if seq[0] != min(seq):  # (a rotation of a sequence has the same growth)
                continue
            P = np.eye(3)
            for t in seq:
                P = mats[t] @ P
            r = float(np.max(np.abs(np.linalg.eigvals(P)))) ** (1.0 / k)
            if r > best + 1e-12:
                best, worst = r, seq
    return best, worst


def _real_eigenbasis(A: np.ndarray) -> np.ndarray | None:
    """R with R A R^-1 block diagonal in A's real eigenbasis (a complex pair a +- ib as the block
    [[a, b], [-b, a]], whose 2-norm is its modulus): |A|_R = rho(A). None when A is defective. LAPACK's
    eigenvalues of a real matrix (numpy.linalg.eig) have an imaginary part exactly 0 when real, and a
    complex pair comes as its two conjugates: the one with b > 0 gives the pair's columns (Re v, Im v)."""
    lam, V = np.linalg.eig(A)
    cols = []
    for l, v in zip(lam, V.T):
        if l.imag > 0:
            cols += [v.real, v.imag]
        elif l.imag == 0:
            cols.append(v.real)
    B = np.array(cols).T
    if np.linalg.cond(B) > 1e12:
        return None
    return np.linalg.inv(B)


def worst_case_rate(Kp: float, Kd: float, h: float, low: float, high: float, grid: int = 200) -> float:
    """An upper bound of the growth per period under any sequence of delays in [low, high]: the largest
    norm max_tau |R A(tau) R^-1|_2 on a grid of the interval, R the real eigenbasis of the loop at the
    interval's middle delay (where |A|_R is its spectral radius). Below 1: the quadratic Lyapunov
    function |R x|^2 decreases at every period whatever the delays, so the loop is stable for every
    delay sequence within [low, high] (a common Lyapunov function; sufficient, not necessary). The
    grid is of the smooth map tau -> A(tau): `grid` points, the bound between them not taken."""
    R = _real_eigenbasis(sampled_loop_matrix(Kp, Kd, h, 0.5 * (low + high)))
    if R is None:
        return float("inf")
    Ri = np.linalg.inv(R)
    return max(float(np.linalg.norm(R @ sampled_loop_matrix(Kp, Kd, h, float(t)) @ Ri, 2))
               for t in np.linspace(low, high, grid))


def worst_case_jitter_margin(Kp: float, Kd: float, h: float, low: float, resolution: float) -> float:
    """The largest J (to `resolution`, J + low < h) for which worst_case_rate < 1 over [low, low + J]:
    every delay sequence within it keeps the loop stable (the common-Lyapunov-function bound, the
    worst-case counterpart of the jitter margin of Kao and Lincoln, 2004); 0.0 when none does."""
    def stable(k: int) -> bool:
        return worst_case_rate(Kp, Kd, h, low, low + k * resolution) < 1.0

    top = _jitter_steps(h, low, resolution)
    if top < 0 or not stable(0):
        return 0.0
    return _largest_stable(stable, 0, top) * resolution
