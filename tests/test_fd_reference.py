"""The compact FD reference file (hoigen.eval.reference): pooling, round trips, bad files, the shipped one."""

import numpy as np
import pytest

from hoigen.errors import HoigenError
from hoigen.eval.fd import FD_KEYS, frechet_distance, gaussian_stats
from hoigen.eval.reference import SHIPPED_REFERENCE, STORED_KEYS, pool, read_reference, write_reference

UNION_OF = {
    "interaction": ("interaction_sit", "interaction_liedown"),
    "overall": STORED_KEYS,
}


def rows_by_class(rng, d=12):
    """Random anisotropic feature rows (n, D) of each stored frame class, of different sizes and means."""
    scale = np.arange(1, d + 1)
    return {k: rng.normal(size=(30 + 10 * i, d)) * scale + i for i, k in enumerate(STORED_KEYS)}


def stats_and_counts(rows):
    """What phase_feature_stats returns for these classes: every FD key's Gaussian and frame count."""
    every = dict(rows) | {k: np.concatenate([rows[p] for p in parts]) for k, parts in UNION_OF.items()}
    return {k: gaussian_stats(x) for k, x in every.items()}, {k: len(x) for k, x in every.items()}


def test_pool_is_the_gaussian_of_all_rows():
    rows = rows_by_class(np.random.default_rng(0))
    n, mu, sigma = pool([(len(x), *gaussian_stats(x)) for x in rows.values()])
    mu_all, sigma_all = gaussian_stats(np.concatenate(list(rows.values())))
    assert n == sum(len(x) for x in rows.values())
    np.testing.assert_allclose(mu, mu_all, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sigma, sigma_all, rtol=1e-10, atol=1e-10)


def test_round_trip_keeps_every_key_and_the_frechet_distance(tmp_path):
    rng = np.random.default_rng(1)
    stats, counts = stats_and_counts(rows_by_class(rng))
    other, _ = stats_and_counts(rows_by_class(rng))
    write_reference(tmp_path / "ref.npz", stats, counts, ["b", "a"])
    ref = read_reference(tmp_path / "ref.npz")
    assert ref.clips == ("a", "b") and ref.source == "shipped ref.npz (2 training clips)"
    assert set(ref.stats) == set(FD_KEYS)
    for k in FD_KEYS:  # the union keys rebuilt from the stored classes
        (mu, sigma), (mu2, sigma2) = stats[k], ref.stats[k]
        np.testing.assert_allclose(mu2, mu, rtol=1e-6)
        np.testing.assert_allclose(sigma2, sigma, atol=1e-3 * np.abs(sigma).max())  # fp16 covariance
        assert frechet_distance(mu, sigma, mu2, sigma2, method="eigh") == pytest.approx(0.0, abs=0.05)
        fresh = frechet_distance(*other[k], mu, sigma, method="eigh")
        assert frechet_distance(*other[k], mu2, sigma2, method="eigh") == pytest.approx(fresh, rel=1e-3)


def test_write_refuses_incomplete_or_overlapping_phases(tmp_path):
    stats, counts = stats_and_counts(rows_by_class(np.random.default_rng(2)))
    with pytest.raises(ValueError, match="lack the FD keys leave"):
        write_reference(tmp_path / "x.npz", {k: v for k, v in stats.items() if k != "leave"}, counts, ["a"])
    with pytest.raises(ValueError, match="'overall' is not the disjoint union"):
        write_reference(tmp_path / "x.npz", stats, counts | {"overall": counts["overall"] + 5}, ["a"])
    assert not (tmp_path / "x.npz").exists()


def test_missing_or_broken_files_give_one_line(tmp_path):
    with pytest.raises(HoigenError, match="missing.npz: FD reference statistics not found"):
        read_reference(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(HoigenError, match="junk.npz: not a readable FD reference") as e:
        read_reference(tmp_path / "junk.npz")
    assert "\n" not in str(e.value)
    np.savez(tmp_path / "partial.npz", clips=np.array(["a"]), **{"approach.mu": np.zeros(3)})
    with pytest.raises(HoigenError, match="partial.npz: not a readable FD reference"):
        read_reference(tmp_path / "partial.npz")


def test_the_shipped_reference_is_complete():
    ref = read_reference(SHIPPED_REFERENCE)
    assert set(ref.stats) == set(FD_KEYS) and len(ref.clips) == 59
    assert all(mu.shape == (1807,) and sigma.shape == (1807, 1807) for mu, sigma in ref.stats.values())
