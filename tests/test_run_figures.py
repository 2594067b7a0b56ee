"""The one-pass figures (maglevd/tools/run_figures.py) against their definitions
in metrics.py, signal by signal in NumPy: settling, overshoot, rms, the setpoint of
a ramp, the effort per coil; and compiled against plain Python."""
import math

import numpy as np
import pytest

from maglevd.tools import metrics, run_figures as rf

RATE = 20000.0
N = 4000
STEADY = (3000, 4000)


def _setpoint_numpy(ref, step):
    """The setpoint as report.setpoint computed it with NumPy before the kernel."""
    n = len(ref)
    d = np.abs(np.diff(ref))
    ramp = np.zeros(n, dtype=bool)
    ramp[:-1] = (d > 0.0) & (d <= step * (1 + 1e-9))
    nxt = np.minimum.accumulate(np.where(ramp, n, np.arange(n))[::-1])[::-1]
    return ref[np.minimum(nxt, n - 1)]


def _signals(seed):
    """A decaying, overshooting transient per DOF behind a ramped reference on Z,
    phi, psi (a soft start), noise on top; X starts within its noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / RATE
    steps = np.array([0.0, 0.0, 0.025, 0.15, 0.15]) / RATE
    start = np.array([3e-7, 5.8e-3, 4.5e-4, 3.5e-3, 3.35e-3])
    ref = np.zeros((N, 5))
    for k in range(2, 5):                        # a ramp from the start to 0, then held
        ref[:, k] = np.maximum(start[k] - steps[k] * np.arange(N), 0.0)
    pose = np.empty((N, 5))
    for k in range(5):
        pose[:, k] = ref[:, k] + start[k] * np.exp(-t / 0.01) * np.cos(2 * np.pi * 30 * t) \
            + rng.normal(0, 4e-7, N)
    return t, pose, ref, steps


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_dof_figures_are_metrics_definitions_of_the_error_from_the_setpoint(seed):
    t, pose, ref, steps = _signals(seed)
    out = np.empty((5, rf.N_DOF_FIGURES))
    rf.dof_figures(t, pose, ref, np.zeros(5), steps, *STEADY, out)
    steady = slice(*STEADY)
    excited_seen = set()
    for k in range(5):
        target = _setpoint_numpy(ref[:, k], steps[k]) if steps[k] > 0 else ref[:, k]
        assert np.all(target[:50] == 0.0) if steps[k] > 0 else True      # a ramp is measured from its end
        e = pose[:, k] - target
        res = metrics.rms(e[steady] - np.mean(e[steady]))
        assert out[k, rf.D_INITIAL] == e[0]
        assert out[k, rf.D_RESOLUTION] == pytest.approx(res, rel=1e-9)
        assert out[k, rf.D_STEADY_MEAN] == pytest.approx(np.mean(e[steady]), rel=1e-6, abs=1e-15)
        if abs(e[0]) > 10 * res:
            excited_seen.add(k)
            assert out[k, rf.D_SETTLE_2] == metrics.settling_time(t, e, 0.02)
            assert out[k, rf.D_SETTLE_5] == metrics.settling_time(t, e, 0.05)
            assert (out[k, rf.D_OVERSHOOT], out[k, rf.D_OVERSHOOT_PCT]) == pytest.approx(metrics.overshoot(e))
        else:
            assert math.isnan(out[k, rf.D_SETTLE_2]) and math.isnan(out[k, rf.D_OVERSHOOT])
    assert excited_seen == {1, 2, 3, 4}                                   # X started within its noise
    assert 0.0 < out[2, rf.D_SETTLE_2] < 0.2 and out[2, rf.D_OVERSHOOT] > 0.0


def test_the_setpoint_of_a_ramp_is_its_end_and_a_nan_reference_is_the_configured_one():
    ref = np.concatenate([np.linspace(1e-4, 0.0, 41), np.zeros(20), np.full(10, 5e-5), np.full(9, np.nan)])
    step = 1e-4 / 40
    target = np.empty(len(ref))
    rf.setpoint_column(ref, 2e-5, step, target)
    filled = np.where(np.isnan(ref), 2e-5, ref)
    assert np.array_equal(target, _setpoint_numpy(filled, step))
    assert np.all(target[:41] == 0.0)                   # the ramp, measured against where it ends
    assert target[61] == 5e-5                            # a step (larger than `step`) is not a ramp
    assert np.all(target[-9:] == 2e-5)
    rf.setpoint_column(ref, 2e-5, 0.0, target)          # no rate: the reference throughout
    assert np.array_equal(target, filled)


def test_the_coil_figures_are_the_effort_at_rest_and_over_the_run():
    rng = np.random.default_rng(5)
    currents = rng.normal(1.5, 0.02, (N, 5))
    codes = np.round(rng.normal(300, 40, (N, 5)))
    codes[100:140, 2] = 2047                             # 40 samples at the clamp on IA
    lsb, clamp = 9.0 / 2047, 9.0
    out = np.empty((5, rf.N_COIL_FIGURES))
    rf.coil_figures(currents, codes, lsb, clamp, RATE, *STEADY, out)
    steady = slice(*STEADY)
    v = codes * lsb
    for c in range(5):
        assert out[c, rf.C_PEAK_I] == np.max(np.abs(currents[:, c]))
        assert out[c, rf.C_PEAK_V] == pytest.approx(np.max(np.abs(v[:, c])), rel=1e-12)
        assert out[c, rf.C_REST_RMS_I] == pytest.approx(metrics.rms(currents[steady, c]), rel=1e-9)
        assert out[c, rf.C_REST_RMS_V] == pytest.approx(metrics.rms(v[steady, c]), rel=1e-9)
        assert out[c, rf.C_REST_PEAK_V] == pytest.approx(np.max(np.abs(v[steady, c])), rel=1e-12)
        assert out[c, rf.C_REST_NOISE_V] == pytest.approx(np.std(v[steady, c]), rel=1e-9)
        assert out[c, rf.C_REST_NOISE_I] == pytest.approx(np.std(currents[steady, c]), rel=1e-9)
        assert out[c, rf.C_REST_MEAN_SQ_I] == pytest.approx(np.mean(currents[steady, c] ** 2), rel=1e-9)
        assert out[c, rf.C_CLAMP_S] == np.sum(np.abs(v[:, c]) >= clamp - lsb) / RATE
    assert out[2, rf.C_CLAMP_S] == 40 / RATE
    rf.coil_figures(currents, codes, lsb, clamp, RATE, 10, 10, out)      # nothing at rest: NaN, no error
    assert math.isnan(out[0, rf.C_REST_RMS_V]) and out[0, rf.C_PEAK_I] > 0.0


def test_compiled_and_plain_python_give_the_same_figures():
    t, pose, ref, steps = _signals(3)
    ref[-7:, 4] = np.nan
    a, b = np.empty((5, rf.N_DOF_FIGURES)), np.empty((5, rf.N_DOF_FIGURES))
    rf.dof_figures(t, pose, ref, np.zeros(5), steps, *STEADY, a)
    rf.dof_figures.py_func(t, pose, ref, np.zeros(5), steps, *STEADY, b)
    assert np.array_equal(a, b, equal_nan=True)
    codes = np.round(pose * 1e6)
    a, b = np.empty((5, rf.N_COIL_FIGURES)), np.empty((5, rf.N_COIL_FIGURES))
    rf.coil_figures(pose, codes, 0.004, 9.0, RATE, *STEADY, a)
    rf.coil_figures.py_func(pose, codes, 0.004, 9.0, RATE, *STEADY, b)
    assert np.array_equal(a, b, equal_nan=True)


def test_a_campaign_run_in_chunks_keeps_the_same_samples_as_one_whole_run():
    """maglevd.campaign.run_one runs the cycle CHUNK_SAMPLES rows at a time and keeps
    only the figures' columns: the same numbers as the whole run's rows, and so
    the same row of figures (2.4 chunks here, the last one partial)."""
    from maglevd.campaign import run_one
    from maglevd.config.loader import load
    from tests.conftest import REPO
    config = load(f"{REPO}/configs/table2.yaml", ["controller.type=adaptive", "plant.payload_mass=0.1"])
    seconds = 2.4 * run_one.CHUNK_SAMPLES / config["loop"]["rate_hz"]
    rows, loop = run_one.simulate(config, seconds)
    cols, loop2 = run_one.simulate_figure_columns(config, seconds)
    assert cols.shape == (rows.shape[0], run_one.N_FIGURE_COLUMNS)
    assert np.array_equal(cols, run_one.figure_columns(rows, loop))
    assert np.array_equal(cols[:, run_one.C_POSE], rows[:, loop.layout.pose])
    a, b = run_one.figures_row(cols, loop2, config), run_one.metrics_row(rows, loop, config)
    assert a.keys() == b.keys()
    assert all(a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]) for k in a)     # NaN equal to NaN


def test_a_nan_reference_is_the_configured_one_in_the_dof_figures():
    """Where no controller state was logged the reference is NaN: dof_figures
    measures against ref0 there (a nonzero one, so it shows), as report.reference
    filled it before the kernel; and a step larger than the ramp rate is a step."""
    t, pose, ref, steps = _signals(4)
    ref0 = np.array([1e-5, -2e-4, 3e-5, 1e-4, -1e-4])
    holey = ref.copy()
    holey[:300, 3] = np.nan                                 # phi: no reference logged for the first 15 ms
    holey[2000:, 4] = np.nan                                # psi: none after 0.1 s
    a, b = np.empty((5, rf.N_DOF_FIGURES)), np.empty((5, rf.N_DOF_FIGURES))
    rf.dof_figures(t, pose, holey, ref0, steps, *STEADY, a)
    filled = np.where(np.isnan(holey), ref0, holey)
    rf.dof_figures(t, pose, filled, ref0, steps, *STEADY, b)
    assert np.array_equal(a, b, equal_nan=True)
    steady = slice(*STEADY)
    for k in (3, 4):
        e = pose[:, k] - _setpoint_numpy(filled[:, k], steps[k])
        assert a[k, rf.D_INITIAL] == e[0]
        assert a[k, rf.D_STEADY_MEAN] == pytest.approx(np.mean(e[steady]), rel=1e-6, abs=1e-15)
        if abs(e[0]) > 10 * metrics.rms(e[steady] - np.mean(e[steady])):
            assert a[k, rf.D_SETTLE_2] == metrics.settling_time(t, e, 0.02)
            assert (a[k, rf.D_OVERSHOOT], a[k, rf.D_OVERSHOOT_PCT]) == pytest.approx(metrics.overshoot(e))


def test_the_figures_refuse_columns_of_different_lengths():
    """The kernels index without bounds checks: a truncated column (a recovered log's
    /sim/truth shorter than its samples) is an error naming it, not a read past the end."""
    from maglevd.config.loader import defaults
    from maglevd.tools.report import transient_and_effort
    t, pose, ref, _ = _signals(0)
    with pytest.raises(ValueError, match="pose is"):
        transient_and_effort(t, pose[:-10], ref, pose, pose, defaults(), RATE, slice(3000, 4000))


def test_the_chunked_columns_without_a_logged_reference_and_through_reused_buffers():
    """run_lockstep_columns' NaN columns (controller `none` logs no reference) and
    the column-major reused buffers across runs of other lengths (long, short, long
    again) give what the whole runs' rows give."""
    from maglevd.campaign import run_one
    from maglevd.config.loader import load
    from tests.conftest import REPO
    rate = 10000.0
    for controller, seconds in (("none", 0.03), ("adaptive", 0.13), ("adaptive", 0.03), ("pid", 0.13)):
        config = load(f"{REPO}/configs/table2.yaml", [f"controller.type={controller}", f"loop.rate_hz={rate}"])
        rows, loop = run_one.simulate(config, seconds)
        cols, _ = run_one.simulate_figure_columns(config, seconds, reuse=True)
        assert cols.shape == (rows.shape[0], run_one.N_FIGURE_COLUMNS) and cols.flags.f_contiguous
        expected = run_one.figure_columns(rows, loop)
        assert np.array_equal(cols, expected, equal_nan=True), controller
        assert np.isnan(cols[:, run_one.C_REF]).all() == (controller == "none")
