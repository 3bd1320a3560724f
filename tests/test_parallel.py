"""Population evaluation on other engines (issue 16 item 7): a Dask cluster, executors, maps and
process pools give exactly the one-process results, for DE and for the MCMC samplers."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from iwr_calib.parallel import RowMap, chunk_rows, worker_count


class Rows:
    """A deterministic vectorized function of rows (picklable), counting its calls and row counts."""

    def __init__(self) -> None:
        self.sizes: list[int] = []

    def __call__(self, X: np.ndarray) -> np.ndarray:
        self.sizes.append(len(X))
        return np.column_stack([np.sin(X).sum(axis=1), X[:, 0] * X[:, -1]])


class Linear:
    """y = J theta + noise; residuals of K vectors at once (picklable, for remote workers)."""

    def __init__(self) -> None:
        rng = np.random.default_rng(1)
        self.J = rng.standard_normal((80, 3))
        self.y = self.J @ np.array([0.2, -0.1, 0.4]) + 0.05 * rng.standard_normal(80)
        self.theta = np.linalg.lstsq(self.J, self.y, rcond=None)[0]

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        # row by row, not a BLAS product: a matrix product of 4 rows may round differently from
        # one of 8 in the last bit, and then "the same draws" would hold only to 1e-16
        return (theta[:, None, :] * self.J[None]).sum(axis=-1) - self.y


@pytest.fixture(scope="module")
def client():
    import distributed  # a test dependency (pyproject): missing is a failure, not a skip

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        yield c


def test_chunks_follow_population_and_workers() -> None:
    sizes = lambda sl: [s.stop - s.start for s in sl]  # noqa: E731
    assert sizes(chunk_rows(3000, 2)) == [1500, 1500]
    assert sizes(chunk_rows(100, 3)) == [33, 34, 33]
    assert sizes(chunk_rows(5, 8)) == [1] * 5                 # never more chunks than rows
    assert sizes(chunk_rows(10, 2, chunks=4)) == [2, 3, 3, 2]
    assert chunk_rows(7, 3)[0].start == 0 and chunk_rows(7, 3)[-1].stop == 7
    with ThreadPoolExecutor(3) as ex:
        assert worker_count(ex) == 3 and worker_count(ex.map) == 3
    assert worker_count(None) == 1 and worker_count(4) == 4
    assert worker_count(map) == (os.cpu_count() or 1)
    with pytest.raises(ValueError):
        RowMap(Rows(), "four")


def test_rowmap_equals_one_call_on_every_engine() -> None:
    X = np.random.default_rng(0).standard_normal((101, 5))
    ref = Rows()(X)
    with ThreadPoolExecutor(2) as ex:
        for workers in (None, 1, 3, ex, ex.map, map):
            f = Rows()
            with RowMap(f, workers) as rm:
                out = rm(X)
            np.testing.assert_array_equal(out, ref)
            if workers in (ex, ex.map):
                assert sorted(f.sizes) == [50, 51]            # one chunk per thread
    f = Rows()
    np.testing.assert_array_equal(RowMap(f, map, chunks=4)(X), ref)
    assert f.sizes == [25, 25, 26, 25]


def test_dask_client_and_its_map(client) -> None:
    assert worker_count(client) == 2 and worker_count(client.map) == 2
    X = np.random.default_rng(1).standard_normal((3000, 4))
    ref = Rows()(X)
    for workers in (client, client.map, client.get_executor()):
        with RowMap(Rows(), workers) as rm:
            np.testing.assert_array_equal(rm(X), ref)
            np.testing.assert_array_equal(rm(X[:7]), ref[:7])   # the scattered function is reused


def test_de_on_dask_equals_one_process(client) -> None:
    from iwr_calib.calibrate import identify as I
    from iwr_calib.calibrate.de import DEOptions
    from iwr_calib.iwr import simulation as S
    from iwr_calib.model.robot import load_robot

    dh = load_robot("thesis_dh")
    ex = S.simulate(dh, model="dh36", errors="thesis", n_identification=15, n_validation=2, noise=None, seed=12)
    thetas, costs = [], []
    with ThreadPoolExecutor(2) as pool:
        for workers in (1, client, client.map, pool, 2):
            opts = DEOptions(maxiter=8, population=60, bound=1.0, seed=3, workers=workers)
            cal = I.calibrate(dh, ex.identification, model="dh36", method="de", de=opts, reject_outliers=False)
            thetas.append(cal.theta)
            costs.append([h["cost"] for h in cal.history])
    for t, c in zip(thetas[1:], costs[1:]):
        np.testing.assert_array_equal(t, thetas[0])
        assert c == costs[0]
    assert costs[0][-1] < costs[0][0]          # DE made progress: the comparison is not vacuous


def test_mcmc_on_dask_equals_one_process(client) -> None:
    from iwr_calib.bayes.mcmc import adaptive_metropolis, emcee_sample

    lin = Linear()
    kw = dict(n_samples=400, n_chains=8, sigma=0.05, seed=4)
    ref = adaptive_metropolis(lin, lin.theta, **kw)
    for workers in (client, 2):
        post = adaptive_metropolis(lin, lin.theta, workers=workers, **kw)
        np.testing.assert_array_equal(post.samples, ref.samples)
        np.testing.assert_array_equal(post.log_post, ref.log_post)
    e_ref = emcee_sample(lin, lin.theta, n_samples=960, n_walkers=32, sigma=0.05, seed=5)
    e_dask = emcee_sample(lin, lin.theta, n_samples=960, n_walkers=32, sigma=0.05, seed=5, workers=client)
    np.testing.assert_array_equal(e_dask.samples, e_ref.samples)
    assert np.ptp(ref.samples[:, :, 0]) > 0     # the chains moved


class CountingMap:
    """A map-like that records the chunk sizes of every call (and maps in this process)."""

    def __init__(self) -> None:
        self.calls: list[list[int]] = []

    def __call__(self, fn, chunks):
        chunks = list(chunks)
        self.calls.append([len(c) for c in chunks])
        return map(fn, chunks)


def test_workers_really_evaluate_the_populations() -> None:
    """DE and MCMC send every population through ``workers`` (not only: the same answer)."""
    from iwr_calib.bayes.mcmc import adaptive_metropolis
    from iwr_calib.calibrate import identify as I
    from iwr_calib.calibrate.de import DEOptions
    from iwr_calib.iwr import simulation as S
    from iwr_calib.model.robot import load_robot

    n = os.cpu_count() or 1
    dh = load_robot("thesis_dh")
    ex = S.simulate(dh, model="dh36", errors="thesis", n_identification=12, n_validation=2, noise=None, seed=5)
    cm = CountingMap()
    opts = DEOptions(maxiter=3, population=30, bound=1.0, seed=1, workers=cm, tol=0.0)
    I.calibrate(dh, ex.identification, model="dh36", method="de", de=opts, reject_outliers=False)
    assert len(cm.calls) == 4                       # the initial population and 3 generations
    assert all(sum(c) == 30 and len(c) == min(30, n) for c in cm.calls)
    lin, cm = Linear(), CountingMap()
    adaptive_metropolis(lin, lin.theta, n_samples=80, n_chains=8, sigma=0.05, seed=0, workers=cm,
                        delayed_rejection=False)
    # the initial states and one proposal batch per step (10 steps), 8 chains each
    assert len(cm.calls) == 11 and all(sum(c) == 8 and len(c) == min(8, n) for c in cm.calls)
