"""Gaussian mixture models of time-indexed demonstrations, and Gaussian mixture regression.

The public API for any time-indexed data, whatever its dimension (2-D handwriting as
well as 7-D poses)::

    from lfd.gmm import imitate
    # demos: list of arrays, each shape (n_i, 1 + d): time in column 0
    model = imitate(demos, n_components=8, random_state=0)
    path = model.regress(np.linspace(0, 1, 200))     # shape (200, d)

:func:`fit_gmm` runs EM (scikit-learn's ``GaussianMixture``, full covariances) from a
time-based start: the data are cut into ``n_components`` equal time slices, and each
slice's mean and covariance start one Gaussian, so the same data give the same model and
every Gaussian starts where the demos are at its time. :meth:`GaussianMixtureModel.regress`
is GMR (Calinon 2009; the paper's eq. 5): for every time step the responsibilities
``a_n(t)`` of the Gaussians for t, and the expectation of the outputs given t, all time
steps at once. :func:`choose_n_components` picks the number of Gaussians by BIC.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from threadpoolctl import threadpool_limits

from workcell.errors import UserError

__all__ = ["GaussianMixtureModel", "GMMError", "fit_gmm", "imitate", "choose_n_components", "distinct_times",
           "MIN_SAMPLES_PER_COMPONENT", "TIME_TOLERANCE"]

# Each Gaussian must see at least this many distinct time steps; fewer cannot support a
# full covariance over time and space.
MIN_SAMPLES_PER_COMPONENT = 3
_REG_COVAR = 1e-6  # added to covariance diagonals: keeps repeated demos well posed
# Times closer than this fraction of the data's time span are one time step: the same
# step of several demos computed in floating point (0.1 + 0.2 against 0.3) is counted once.
TIME_TOLERANCE = 1e-9


class GMMError(UserError):
    """A model that the data cannot support; the message says what to change."""


@dataclass
class GaussianMixtureModel:
    """A GMM over ``[t, outputs...]``.

    Attributes
    ----------
    priors : array, shape (n_components,)
    means : array, shape (n_components, 1 + d)
        Time first.
    covariances : array, shape (n_components, 1 + d, 1 + d)
    """

    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray

    @property
    def n_components(self) -> int:
        return len(self.priors)

    def responsibilities(self, t: ArrayLike, means: np.ndarray | None = None) -> np.ndarray:
        """``a_n(t)``: the weight of each Gaussian at each time, shape (n_times, n_components)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        means = self.means if means is None else means
        variance = self.covariances[:, 0, 0]
        log_p = (np.log(self.priors) - 0.5 * np.log(2 * np.pi * variance)
                 - 0.5 * (t[:, None] - means[None, :, 0]) ** 2 / variance)
        log_p -= log_p.max(axis=1, keepdims=True)
        weights = np.exp(log_p)
        return weights / weights.sum(axis=1, keepdims=True)

    def regress(self, t: np.ndarray, means: np.ndarray | None = None, holds=()) -> np.ndarray:
        """GMR: the expected outputs given each time.

        Parameters
        ----------
        t : array, shape (n_times,)
        means : array, shape (n_components, 1 + d), optional
            Regress with these means instead (the paper's eq. 6: modified means, the
            learned covariances and priors).
        holds : sequence of (t_start, t_end, component, blend)
            Spans where the demos hold still (at a grasp, a release): there the output is
            that one Gaussian's regression alone, blended into the mixture's over
            ``blend`` on either side (smoothstep). Without holds, plain GMR.

        Returns
        -------
        array, shape (n_times, d)
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        means = self.means if means is None else np.asarray(means, dtype=float)
        weights = self.responsibilities(t, means)
        for t_start, t_end, component, blend in holds:
            outside = np.maximum(np.maximum(t_start - t, t - t_end), 0.0) / max(blend, 1e-9)
            s = np.clip(1.0 - outside, 0.0, 1.0)
            s = s * s * (3.0 - 2.0 * s)
            weights = (1.0 - s)[:, None] * weights
            weights[:, int(component)] += s
        gains = self.covariances[:, 1:, 0] / self.covariances[:, :1, 0]  # Sigma_st Sigma_t^-1, (n, d)
        # mean_s + gain (t - mean_t), per time and Gaussian, weighted and summed.
        offsets = means[:, 1:] - gains * means[:, :1]  # (n, d)
        return weights @ offsets + (weights * t[:, None]) @ gains

    def to_dict(self) -> dict:
        return {"priors": self.priors.tolist(), "means": self.means.tolist(),
                "covariances": self.covariances.tolist()}

    @staticmethod
    def from_dict(data: dict) -> "GaussianMixtureModel":
        return GaussianMixtureModel(np.array(data["priors"]), np.array(data["means"]),
                                    np.array(data["covariances"]))


def _whole_number(n_components) -> int:
    """``n_components`` as an int: a whole number (Python's or numpy's), not a bool or a float."""
    if isinstance(n_components, (bool, np.bool_)) or not isinstance(n_components, (int, np.integer)):
        raise GMMError(f"n_components must be a whole number of Gaussians, got {n_components!r:.60}")
    return int(n_components)


def _as_array(data, what: str) -> np.ndarray:
    try:
        return np.asarray(data, dtype=float)
    except (TypeError, ValueError) as err:  # ragged lists, strings: numpy's own refusal
        raise GMMError(f"{what} must be an array of numbers, shape (n_samples, 1 + d): {err}") from None


def distinct_times(t: np.ndarray) -> int:
    """The number of distinct time steps in ``t``, times within :data:`TIME_TOLERANCE` of
    the time span of each other counted once."""
    t = np.sort(np.asarray(t, dtype=float))
    span = t[-1] - t[0] if len(t) else 0.0
    if span == 0:
        return min(len(t), 1)
    return 1 + int(np.count_nonzero(np.diff(t) > TIME_TOLERANCE * span))


def _check_data(data: np.ndarray, n_components) -> np.ndarray:
    data = _as_array(data, "data")
    n_components = _whole_number(n_components)
    if data.ndim != 2 or data.shape[1] < 2:
        raise GMMError(f"data must have shape (n_samples, 1 + d) with time in column 0, got {data.shape}")
    if not np.all(np.isfinite(data)):
        row = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
        raise GMMError(f"data row {row} is not finite ({data[row]}); remove NaN or inf samples")
    if n_components < 1:
        raise GMMError(f"n_components must be at least 1, got {n_components}")
    distinct = distinct_times(data[:, 0])
    if n_components * MIN_SAMPLES_PER_COMPONENT > distinct:
        raise GMMError(
            f"{n_components} Gaussians for {distinct} distinct time steps: each needs at least "
            f"{MIN_SAMPLES_PER_COMPONENT}; use at most {distinct // MIN_SAMPLES_PER_COMPONENT} "
            f"Gaussians, or choose by BIC")
    per_component = 2 * data.shape[1]  # a full covariance needs more samples than dimensions
    if n_components * per_component > len(data):
        raise GMMError(
            f"{n_components} Gaussians for {len(data)} samples of dimension {data.shape[1]}: each needs "
            f"at least {per_component}; use at most {len(data) // per_component}, or choose by BIC")
    return data


def _time_based_start(data: np.ndarray, n_components: int, breaks=None) -> tuple:
    """Weights, means and precisions of ``n_components`` time slices of ``data``.

    Without ``breaks`` the slices hold equal numbers of samples. With ``breaks`` (times),
    the time axis is first cut there, every piece gets at least one slice and the rest
    go to the pieces in proportion to their duration, each piece cut evenly.
    """
    t = data[:, 0]
    if breaks is None or len(breaks) == 0:
        order = np.argsort(t, kind="stable")
        slices = np.array_split(order, n_components)
    else:
        edges = np.unique(np.r_[t.min(), np.clip(breaks, t.min(), t.max()), t.max()])
        spans = np.diff(edges)
        if n_components < len(spans):
            raise GMMError(f"{n_components} Gaussians cannot start one per time piece cut at "
                           f"{list(np.round(breaks, 3))}: use at least {len(spans)}")
        counts = np.ones(len(spans), dtype=int)
        for _ in range(n_components - len(spans)):  # the longest piece per Gaussian next
            counts[np.argmax(spans / counts)] += 1
        bounds = np.concatenate([np.linspace(a, b, c + 1)[:-1] for a, b, c in zip(edges[:-1], edges[1:], counts)])
        which = np.clip(np.searchsorted(bounds, t, side="right") - 1, 0, n_components - 1)
        slices = [np.flatnonzero(which == k) for k in range(n_components)]
        if any(len(s) == 0 for s in slices):
            raise GMMError("a time slice of the start holds no samples: use fewer Gaussians")
    dim = data.shape[1]
    weights = np.array([len(s) for s in slices], dtype=float) / len(data)
    means = np.array([data[s].mean(axis=0) for s in slices])
    precisions = []
    for s in slices:
        covariance = np.cov(data[s].T) if len(s) > 1 else np.zeros((dim, dim))
        covariance = covariance + (_REG_COVAR + 1e-4 * np.trace(covariance) / dim) * np.eye(dim)
        precisions.append(np.linalg.inv(covariance))
    return weights, means, np.array(precisions)


def _fit_mixture(data: np.ndarray, n_components: int, *, random_state: int, max_iter: int, tol: float,
                 scale=None, breaks=None):
    """scikit-learn's EM on scaled data (so that the covariance regularisation means the
    same in every dimension: metres, quaternion units and time steps differ by orders);
    returns the fitted mixture, the scale and the scaled data. Default scale: each
    dimension's standard deviation."""
    from sklearn.mixture import GaussianMixture  # heavy: 0.6 s that every command, lfd --help too, would pay

    scale = data.std(axis=0) if scale is None else np.array(scale, dtype=float)
    scale[scale == 0] = 1.0
    standard = data / scale
    weights, means, precisions = _time_based_start(
        standard, n_components, None if breaks is None else np.asarray(breaks) / scale[0])
    mixture = GaussianMixture(
        n_components=n_components, covariance_type="full", reg_covar=_REG_COVAR, max_iter=max_iter,
        tol=tol, random_state=random_state, weights_init=weights, means_init=means,
        precisions_init=precisions)
    # One BLAS thread: these matrices are small, and threads fighting over the cores of a
    # busy machine make EM up to ten times slower.
    with threadpool_limits(limits=1):
        mixture.fit(standard)
    return mixture, scale, standard


def fit_gmm(data: np.ndarray, n_components: int, *, random_state: int = 0,
            max_iter: int = 200, tol: float = 1e-4, scale=None, breaks=None) -> GaussianMixtureModel:
    """EM fit of a GMM to ``data`` (time in column 0), from the time-based start.

    Parameters
    ----------
    data : array, shape (n_samples, 1 + d)
    n_components : int
    random_state : int
        Seeds scikit-learn (the time-based start leaves it nothing random to do; it is
        passed for reproducibility should that change).
    scale : array, shape (1 + d,), optional
        What one unit of each dimension is worth to EM (default: its standard
        deviation). Give dimensions that are measured alike one scale, so that EM does
        not spend Gaussians on a dimension that hardly varies (noise made large).
    breaks : array of times, optional
        Where the start's time slices must be cut (e.g. around the stops at a grasp, so
        that a Gaussian starts on each stop, see :func:`_time_based_start`).

    Raises
    ------
    GMMError
        Too many Gaussians for the data, or data that are not finite.
    """
    data = _check_data(data, n_components)
    n_components = int(n_components)
    mixture, scale, _ = _fit_mixture(data, n_components, random_state=random_state, max_iter=max_iter, tol=tol,
                                     scale=scale, breaks=breaks)
    return GaussianMixtureModel(priors=mixture.weights_.copy(), means=mixture.means_ * scale,
                                covariances=mixture.covariances_ * np.outer(scale, scale)[None])


def imitate(demos: list, n_components: int, random_state: int = 0) -> GaussianMixtureModel:
    """A GMM of several time-indexed demos, each an array of shape (n_i, 1 + d).

    Raises
    ------
    GMMError
        ``demos`` is not a list (a stacked 3-D array is refused: pass ``list(array)``),
        a demo is not 2-D or of another width, a demo's clock runs backwards, or the
        data cannot support ``n_components`` (see :func:`fit_gmm`).
    """
    if isinstance(demos, np.ndarray) or not isinstance(demos, (list, tuple)):
        shape = f" of shape {demos.shape}" if isinstance(demos, np.ndarray) else ""
        raise GMMError(f"demos must be a list of arrays, one per demo, each (n_i, 1 + d); got a "
                       f"{type(demos).__name__}{shape} (for a stacked array of demos pass list(array))")
    if not demos:
        raise GMMError("no demos to imitate")
    arrays = [_as_array(d, f"demo {i}") for i, d in enumerate(demos)]
    widths = {a.shape[1] if a.ndim == 2 else None for a in arrays}
    if len(widths) != 1 or None in widths:
        raise GMMError(f"every demo must have shape (n_i, 1 + d) with the same d; got widths {sorted(map(str, widths))}")
    for i, demo in enumerate(arrays):
        backwards = np.flatnonzero(np.diff(demo[:, 0]) < 0)
        if len(backwards):
            k = int(backwards[0])
            raise GMMError(f"demo {i}: its clock runs backwards at row {k + 1} ({demo[k, 0]:g}, then "
                           f"{demo[k + 1, 0]:g}); time (column 0) must not decrease")
    return fit_gmm(np.vstack(arrays), n_components, random_state=random_state)


def choose_n_components(data: np.ndarray, candidates, random_state: int = 0,
                        scale=None, breaks=None) -> tuple[int, dict]:
    """The number of Gaussians with the lowest BIC among ``candidates``, and every BIC.

    BIC is computed on the standardised data (a fixed scaling shifts every candidate's
    BIC by the same amount). Candidates the data cannot support are skipped.
    """
    data = _as_array(data, "data")
    candidates = [_whole_number(k) for k in candidates]
    bics: dict[int, float] = {}  # by number of Gaussians
    for k in candidates:
        try:
            _check_data(data, k)
        except GMMError:
            continue
        try:
            mixture, _, standard = _fit_mixture(data, int(k), random_state=random_state, max_iter=200, tol=1e-4,
                                                scale=scale, breaks=breaks)
        except GMMError:
            continue
        bics[int(k)] = float(mixture.bic(standard))
    if not bics:
        raise GMMError(f"none of {list(candidates)} Gaussians fits {len(data)} samples; try fewer")
    return min(bics, key=bics.__getitem__), bics
