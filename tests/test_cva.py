"""One-pass accumulation: moments, chunking, row-range merges, cancellation."""

from __future__ import annotations

import numpy as np
import pytest
import reference_cva as ref
from hypothesis import given, settings
from hypothesis import strategies as st

from cvatool.ident import cva

L, K = 3, 4


def _log(seed: int = 0, steps: int = 900, offset: float = 100.0):
    rng = np.random.default_rng(seed)
    sim = ref.simulate(rng, 2, 2, 3, steps, noise=0.5, offset=offset)
    u, y = sim["u"].copy(), sim["y"].copy()
    ep = np.repeat([0, 1, 5], [300, 250, steps - 550])
    y[40:42, 2] = np.nan
    u[299, 0] = np.nan  # at an episode's last row
    y[551, 1] = np.nan  # just after an episode boundary
    return ep, u, y


def _plain_moments(ep, u, y, l, k):
    ts = ref.valid_windows(ep, u, y, l, k)
    x = np.concatenate([u, y], axis=1)
    x = np.concatenate([np.zeros((L, 5)), x, np.zeros((K, 5))])  # rows outside a window unused
    z = np.array([x[t : t + L + K].ravel() for t in ts])
    zc = z - z.mean(axis=0)
    return len(ts), z.mean(axis=0), zc.T @ zc / len(ts)


@pytest.mark.parametrize("gappy", [False, True])
@pytest.mark.parametrize(("l", "k"), [(1, 1), (2, 3), (3, 4), (1, 4)])
def test_window_set_moments_match_direct_computation(l, k, gappy):
    ep, u, y = _log()
    if gappy:  # most windows invalid: per-class products instead of block-Toeplitz lag sums
        y[::9, 0] = np.nan
    stats = cva.accumulate([(ep, u, y)], L, K)
    ws = stats.window_set(l, k)
    count, mean, cov = _plain_moments(ep, u, y, l, k)
    assert ws.count == count
    layout = cva.Layout(L, 2, 3)
    used = sorted(
        set(layout.past(l, 1) + layout.past(l) + layout.future(k) + layout.future_inputs(k))
    )
    np.testing.assert_allclose(ws.mean[used], mean[used], rtol=1e-12)
    want = cov[np.ix_(used, used)]
    np.testing.assert_allclose(
        ws.cov[np.ix_(used, used)], want, rtol=1e-9, atol=1e-11 * np.abs(want).max()
    )


@pytest.mark.parametrize("block_rows", [7, 50, 262144])
def test_chunking_does_not_change_the_result(block_rows):
    ep, u, y = _log(1)
    one = cva.accumulate([(ep, u, y)], L, K)
    cuts = [0, 1, 2, 7, 299, 300, 301, 555, 556, 899, 900]
    pieces = [(ep[a:b], u[a:b], y[a:b]) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    many = cva.accumulate(pieces, L, K, shift=one.shift, block_rows=block_rows)
    np.testing.assert_array_equal(one.counts, many.counts)
    np.testing.assert_allclose(many.cross, one.cross, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("cut", [42, 300, 302, 551, 600])
def test_merge_of_row_ranges_equals_one_pass(cut):
    ep, u, y = _log(2)
    whole = cva.accumulate([(ep, u, y)], L, K)
    parts = []
    for a, b in ((0, cut), (cut, len(ep))):
        lo, hi = cva.rows_needed(a, b, L, K, len(ep))
        parts.append(
            cva.accumulate(
                [(ep[lo:hi], u[lo:hi], y[lo:hi])],
                L,
                K,
                row_offset=lo,
                anchor_start=a,
                anchor_stop=b,
            )
        )
    merged = parts[0].merge(parts[1])  # different shifts: merge re-shifts exactly
    np.testing.assert_array_equal(merged.counts, whole.counts)
    np.testing.assert_array_equal(merged.episode_counts, whole.episode_counts)
    for l, k in ((1, 1), (3, 3), (2, 4)):
        a, b = merged.window_set(l, k), whole.window_set(l, k)
        used = np.arange((L - l) * 5, (L + k) * 5)  # rows t-l .. t+k-1 (others are unused)
        np.testing.assert_allclose(a.mean[used], b.mean[used], rtol=1e-12)
        want = b.cov[np.ix_(used, used)]
        np.testing.assert_allclose(
            a.cov[np.ix_(used, used)], want, rtol=1e-10, atol=1e-10 * np.abs(want).max()
        )


def test_large_means_do_not_lose_digits():
    ep, u, y = _log(3, offset=1e6)
    ws = cva.accumulate([(ep, u, y)], L, K).window_set(2, 2)
    count, _, cov = _plain_moments(ep, u, y, 2, 2)
    assert ws.count == count
    layout = cva.Layout(L, 2, 3)
    idx = layout.future(2)
    np.testing.assert_allclose(ws.cov[np.ix_(idx, idx)], cov[np.ix_(idx, idx)], rtol=1e-9)


def test_skipped_windows_are_counted():
    ep, u, y = _log(4)
    stats = cva.accumulate([(ep, u, y)], L, K)
    inside = ref.valid_windows(ep, np.zeros_like(u), np.zeros_like(y), 2, 2)  # episodes only
    valid = ref.valid_windows(ep, u, y, 2, 2)  # episodes and finite values
    assert len(inside) > len(valid) > 0  # _log's NaNs do cost windows
    assert stats.n_episode_windows(2, 2) == len(inside)
    assert stats.n_windows(2, 2) == len(valid)


def test_canonical_correlations_in_unit_interval_and_scale_free():
    ep, u, y = _log(5)
    layout = cva.Layout(L, 2, 3)
    a = cva.canonical_fit(cva.accumulate([(ep, u, y)], L, K).window_set(2, 2), layout, 2, 2)
    scale = np.array([3.0, 0.2])
    b = cva.canonical_fit(
        cva.accumulate([(ep, u * scale, y * 5.0)], L, K).window_set(2, 2), layout, 2, 2
    )
    # cvatool clips to [0, 1]: check the reference's unclipped singular values instead,
    # and that cvatool's equal them (a value pushed past 1 and clipped would differ).
    plain = ref.fit(u, y, ref.valid_windows(ep, u, y, 2, 2), 2, 2).correlations
    assert np.all((plain > 0) & (plain < 1))
    np.testing.assert_allclose(a.correlations, plain, rtol=1e-8)
    np.testing.assert_allclose(a.correlations, b.correlations, atol=1e-10)


@pytest.mark.parametrize("n", [24, 25, 37, 300])
def test_block_toeplitz_gram_equals_window_product(n):
    from cvatool.ident.toeplitz import window_gram

    rng = np.random.default_rng(n)
    w, d = 7, 3
    x = rng.normal(size=(n + 2 * w, d)) + 5.0
    x[n + w - 1 :] = 0.0  # rows past the last window are padding
    z = np.array([x[s : s + w].ravel() for s in range(n)])
    sums, gram = window_gram(x, n, w)
    np.testing.assert_allclose(gram, z.T @ z, rtol=1e-12)
    np.testing.assert_allclose(sums, z.sum(axis=0), rtol=1e-12)


@settings(max_examples=15, deadline=None)
@given(scales=st.lists(st.floats(1e-3, 1e3), min_size=5, max_size=5), project=st.booleans())
def test_canonical_correlations_ignore_channel_scales(scales, project):
    ep, u, y = _log(6)
    ep, u, y = ep[:400], u[:400], y[:400]
    layout = cva.Layout(2, 2, 3)
    s = np.asarray(scales)
    a = cva.canonical_fit(
        cva.accumulate([(ep, u, y)], 2, 2).window_set(2, 2), layout, 2, 2, project=project
    )
    b = cva.canonical_fit(
        cva.accumulate([(ep, u * s[:2], y * s[2:])], 2, 2).window_set(2, 2),
        layout,
        2,
        2,
        project=project,
    )
    # Unclipped: the largest singular value itself, from the reference, is below 1.
    plain = ref.fit(u, y, ref.valid_windows(ep, u, y, 2, 2), 2, 2, project=project)
    assert 0 < plain.correlations[-1] and plain.correlations[0] < 1
    np.testing.assert_allclose(a.correlations, plain.correlations, rtol=1e-7)
    np.testing.assert_allclose(a.correlations, b.correlations, atol=1e-8)
