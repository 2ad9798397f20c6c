"""The particle filter of every lane-following track at once: rejuvenate, predict, weight,
resample.

Particles of all tracks live in ``(agents, particles)`` arrays, so that one cycle is a
handful of numpy calls whatever the number of agents. Each particle carries a hypothesis
index, a speed and an acceleration. Prediction relaxes the particle's speed towards what a
driver following its hypothesis would do at this point (curve speeds, stop lines), plus
process noise; weighting multiplies Gaussian consistencies of the observed pose and heading
with the hypothesis' lane, and of the observed speed and acceleration with the particle
(OpenPlanner weighs the same cues, as a weighted sum; a product is the Bayes update of
independent cues). Resampling is systematic. filterpy's ``systematic_resample`` draws its
offset from the global ``np.random``, which would make runs depend on process-wide state and
forces one call per track, so this module reimplements the same scheme vectorised with the
offsets drawn from the predictor's own seeded ``numpy.random.Generator``; ``reference.py``
calls filterpy itself with those same offsets.
"""

from dataclasses import dataclass, field
from statistics import NormalDist

import numpy as np
from numpy.typing import NDArray

from giveway.services.prediction.arrays import Array, clip, scaled_square
from giveway.services.prediction.params import PredictionParams


@dataclass
class Draws:
    """The random numbers of one cycle's filter, drawn in one fixed order (shared with the
    reference). Only the tracks whose hypotheses changed draw more, after these: a row of
    uniforms each, for the compatible hypothesis each particle moves to.

    The normals come from the 2^16-level quantile table of the standard normal indexed by
    16 random bits each: a fifth of the cost of exact draws (numpy's ziggurat, ~10 ns a
    number here), and as good as normal for process noise (steps of < 1e-4 sigma near 0,
    tails cut at 4.3 sigma, beyond which a normal falls once in 65,536 draws)."""

    rejuvenate: Array  # (L, P) uniform: is the particle re-drawn
    hyp: Array  # (L, P) uniform: hypothesis of a re-drawn or new particle
    speed: Array  # (L, P) standard normal
    accel: Array  # (L, P) standard normal
    resample: Array  # (L,) uniform offsets of systematic resampling


NORMAL_BITS = 16


def normal_quantiles() -> Array:
    """The standard normal's quantiles at the midpoints of 2^16 equal steps of probability."""
    levels = 1 << NORMAL_BITS
    inv_cdf = NormalDist().inv_cdf
    table = np.array([inv_cdf((k + 0.5) / levels) for k in range(levels)])
    table.flags.writeable = False  # the draws index it; nothing writes it
    return table


def draw(rng: np.random.Generator, normals: Array, lanes: int, particles: int) -> Draws:
    """One cycle's Draws for ``lanes`` tracks of ``particles`` each; ``normals``: the
    normal_quantiles table."""
    # Generator fills arrays in order, so one call per distribution draws the same numbers
    # as one call per field.
    u = rng.random((2, lanes, particles))
    z = normals.take(rng.integers(0, 1 << NORMAL_BITS, (2, lanes, particles), dtype=np.uint16))
    return Draws(u[0], u[1], z[0], z[1], rng.random(lanes))


@dataclass
class FilterInput:
    """Per lane-following agent (row) and hypothesis (column, padded to the widest row)."""

    n_hyp: NDArray[np.int64]  # (L,)
    lik: Array  # (L, H) pose x heading consistency of each hypothesis
    v_exp: Array  # (L, H) [m/s] speed a driver on that hypothesis has here
    v_obs: Array  # (L,)
    a_obs: Array  # (L,)
    has_a: NDArray[np.bool_]  # (L,) acceleration observed (track seen before)
    dt: Array  # (L,) [s] since the track's previous observation
    hyp: NDArray[np.int64]  # (L, P)
    pv: Array  # (L, P)
    pa: Array  # (L, P)


@dataclass
class FilterOutput:
    probs: Array  # (L, H) weight share of each hypothesis
    v_mode: Array  # (L, H) [m/s] weighted mean particle speed per hypothesis
    hyp: NDArray[np.int64] = field(repr=False)
    pv: Array = field(repr=False)
    pa: Array = field(repr=False)


def particle_filter(f: FilterInput, d: Draws, *, params: PredictionParams) -> FilterOutput:
    """Rejuvenate, predict, weight, resample: all tracks at once (in place where a
    temporary would cost an allocation per step)."""
    p = params
    L, P = f.hyp.shape
    H = f.lik.shape[1]
    # Only the few re-drawn particles (rejuvenation, 10 %) are computed.
    redrawn = (d.rejuvenate < p.rejuvenation).ravel().nonzero()[0]
    n = f.n_hyp[redrawn // P]
    hyp = f.hyp.copy()
    hyp.ravel()[redrawn] = np.minimum((d.hyp.ravel()[redrawn] * n).astype(np.int64), n - 1)
    # Flat indices into the (L, H) tables: cheaper than take_along_axis on small arrays.
    flat = (hyp + np.arange(0, L * H, H)[:, None]).ravel()
    # Each particle's hypothesis' expected speed and pose consistency, in one gather.
    pair = np.empty((L * H, 2))
    pair[:, 0], pair[:, 1] = f.v_exp.ravel(), f.lik.ravel()
    v_exp, lik = pair.take(flat, axis=0).T
    a, v = _move(f, d, v_exp.reshape(L, P), params=p)
    w = _likelihoods(f, a, v, lik.reshape(L, P), params=p)
    # Normalising is left to the few per-row results: the cumulative sums resampling needs
    # end in each row's total, weighted mean speeds need no normalising at all.
    cum = w.cumsum(axis=1)
    total = cum[:, -1].copy()
    lost = ~(total > 0.0)
    if lost.any():  # no particle fits the observation: all of them equally likely
        w[lost], total[lost] = 1.0, P
        cum[lost] = np.arange(1.0, P + 1.0)
    probs = np.bincount(flat, w.ravel(), L * H).reshape(L, H)
    vsum = np.bincount(flat, (w * v).ravel(), L * H).reshape(L, H)
    v_mode = np.divide(vsum, probs, out=np.zeros((L, H)), where=probs > 0.0)
    probs /= total[:, None]
    idx = systematic_resample(cum, total, d.resample)
    return FilterOutput(
        probs,
        v_mode,
        hyp.take(idx).reshape(L, P),
        v.take(idx).reshape(L, P),
        a.take(idx).reshape(L, P),
    )


def _move(f: FilterInput, d: Draws, v_exp: Array, *, params: PredictionParams) -> tuple[Array, Array]:
    """Each particle's acceleration (relaxing towards its hypothesis' speed, plus noise)
    and its speed one ``dt`` later."""
    p = params
    a = v_exp - f.pv
    a /= p.relax_time
    clip(a, -p.max_decel, p.max_accel, out=a)
    a += p.accel_noise * d.accel
    v = a * f.dt[:, None]
    v += f.pv
    v += p.speed_noise * d.speed
    np.maximum(v, 0.0, out=v)
    return a, v


def _likelihoods(f: FilterInput, a: Array, v: Array, lik: Array, *, params: PredictionParams) -> Array:
    """Unnormalised weights: pose x heading consistency times the speed and acceleration
    ones, the product as one exp of the summed exponents."""
    p = params
    expo = scaled_square(v - f.v_obs[:, None], p.sigma_speed)
    accel = scaled_square(a - f.a_obs[:, None], p.sigma_accel)
    if not f.has_a.all():
        accel[~f.has_a] = 0.0
    expo += accel
    expo *= -0.5
    w = np.exp(expo, out=expo)
    w *= lik
    return w


def systematic_resample(cumulative: Array, total: Array, offsets: Array) -> NDArray[np.int64]:
    """Row-wise systematic resampling of ``(L, P)`` weights given by their cumulative sums along
    each row, whose totals are ``total`` (> 0), with offsets ``(L,)`` in [0, 1): the chosen
    particles as indices into the weights' ravel(), row after row. ``cumulative`` is used up.

    Index i of row r is the first j with ``(offsets[r] + i) / P < cumulative[r, j] / total[r]``,
    as in filterpy's loop; computed by counting how many positions fall below each cumulative
    weight (the same up to a rounding tie at the last bit).
    """
    L, P = cumulative.shape
    below = cumulative
    below *= (P / total)[:, None]
    below -= offsets[:, None]
    np.ceil(below, out=below)  # >= 0 already: the offsets are under 1
    np.minimum(below, P, out=below)
    below[:, -1] = P  # every position is below the total, even if it rounds under it
    below = below.astype(np.int64).ravel()  # positions below each cumulative weight ...
    counts = np.empty_like(below)  # ... and per weight: differences along the flat rows,
    counts[0] = below[0]
    np.subtract(below[1:], below[:-1], out=counts[1:])
    counts[::P] = below[::P]  # except at each row's first weight
    return np.arange(L * P).repeat(counts)
