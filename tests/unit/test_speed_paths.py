"""The fast paths of issue 24 give what the plain code gives, to the bit, on synthetic arrays:
AppendSamples and BufferedSamples (buffers with room, views) against Samples, the clock prior's vectorised break
test against its per-coefficient definition, the clock search's fit memo against fit_spline,
the hourly precession-nutation terms computed alone or among others, the gyro readings'
in-order path against the general one. The solutions themselves are compared bit for bit by
test_solve_reference.py and test_time_tagging.py; bench/bench_speed.py --check does it for
every calibration."""
import dataclasses

import numpy as np

from hipcal_ros.calibrations.gyro.inputs import clean_readings
from hipcal_ros.calibrations.gyro.stage import AppendSamples
from hipcal_ros.estimators.base import config_from
from hipcal_ros.estimators.clock import ClockConfig, ClockStage
from hipcal_ros.estimators.clock_spline import _crosses_break, fit_spline, knot_vector
from hipcal_ros.framework.windows import BufferedSamples, Samples
from hipcal_ros.mission import geometry

COLUMNS = {"obt": np.int64, "rate": np.float64}


def _merges(rng):
    """Blocks as telemetry brings them: mostly in order, some repeated or out of order."""
    t = 0
    for i in range(60):
        n = int(rng.integers(1, 40))
        keys = t + np.arange(n) * 3
        t = int(keys[-1]) + 3
        if i % 11 == 5:                       # a block again, revised
            keys = keys - 30
        elif i % 13 == 7:                     # out of order
            keys = rng.permutation(keys)
        yield {"obt": keys, "rate": rng.normal(size=n)}, int(i % 11 == 5)


def test_append_samples_keeps_what_samples_keeps_and_views_stay_put():
    rng = np.random.default_rng(4)
    plain, fast = Samples(COLUMNS, "obt", "obt"), AppendSamples(COLUMNS, "obt", "obt")
    seen = []
    for i, (values, revision) in enumerate(_merges(rng)):
        plain.merge(values, revision)
        fast.merge(values, revision)
        if i % 7 == 3:
            cut = float(fast["obt"][fast.size // 3])
            plain.trim_before(cut)
            fast.trim_before(cut)
        assert fast.size == plain.size
        for name in ("obt", "rate", "revision"):
            np.testing.assert_array_equal(fast[name], plain[name])
            np.testing.assert_array_equal(fast.columns[name], plain.columns[name])
        seen.append((fast["rate"], fast["rate"].copy()))
    for view, copy in seen:      # a column handed out never changes afterwards
        np.testing.assert_array_equal(view, copy)


def test_append_samples_appends_without_copying_what_is_held():
    fast = AppendSamples(COLUMNS, "obt", "obt")
    fast.merge({"obt": np.arange(1000), "rate": np.zeros(1000)}, 0)
    fast.merge({"obt": np.arange(1000, 1010), "rate": np.ones(10)}, 0)    # room now
    held = fast["rate"]
    fast.merge({"obt": np.arange(1010, 1020), "rate": np.ones(10)}, 0)
    fast.trim_before(500)
    assert np.shares_memory(held, fast["rate"])      # neither the append nor the trim copied
    assert fast.size == 520 and fast["obt"][0] == 500


def test_buffered_samples_keep_what_samples_keep_whatever_the_time_order():
    """The clock's rows: a time column not always in the key's order (a revised row's time
    moves), so a trim is a leading run only sometimes; the rows kept are Samples' rows."""
    rng = np.random.default_rng(5)
    columns = {"key": np.int64, "t": np.float64, "name": object}
    plain, fast = Samples(columns, "key", "t"), BufferedSamples(columns, "key", "t")
    seen = []
    for i, (values, revision) in enumerate(_merges(rng)):
        keys = values["obt"]
        t = keys + rng.normal(scale=4.0 if i % 5 == 2 else 0.0, size=keys.size)
        block = {"key": keys, "t": t, "name": np.array([f"s{k % 3}" for k in keys])}
        plain.merge(block, revision)
        fast.merge(block, revision)
        if i % 6 == 4:
            cut = float(np.median(fast["t"]))
            plain.trim_before(cut)
            fast.trim_before(cut)
        assert fast.size == plain.size
        for name in ("key", "t", "name", "revision"):
            np.testing.assert_array_equal(fast[name], plain[name])
        seen.append((fast["t"], fast["t"].copy()))
    for view, copy in seen:
        np.testing.assert_array_equal(view, copy)


def _crosses_break_by_definition(knots, j0, j1, degree):
    inner = knots[j0 + 1:j1 + degree + 1]
    _, counts = np.unique(inner, return_counts=True)
    return bool(np.any(counts >= degree + 1))


def test_crosses_break_is_the_per_coefficient_definition():
    knots = knot_vector(0.0, 40_000.0, np.array([9_000.5, 9_001.0, 25_000.0]), 1_800.0)
    p = knots.size - 4
    j = np.arange(p - 2)
    want = [_crosses_break_by_definition(knots, k, k + 2, 3) for k in j]
    assert any(want) and not all(want)
    np.testing.assert_array_equal(_crosses_break(knots, j, j + 2, 3), want)


def test_the_clock_search_memo_gives_fit_splines_fit_and_arrays_of_its_own():
    rng = np.random.default_rng(2)
    x = np.sort(rng.uniform(0, 40_000, 3000))
    y = 1e-9 * (x - 20_000) ** 2 / 2e4 + rng.normal(0, 2e-4, x.size)
    used = rng.uniform(size=x.size) > 0.02
    zero_id = np.where((x > 10_000) & (x < 14_000), 0, -1)
    knots = knot_vector(0.0, 40_000.0, np.zeros(0), 3600.0)
    stage = ClockStage(config_from(ClockConfig, {}))
    want = fit_spline(x, y, used, knots, stage.config.curvature_sigma_per_s, 3600.0, zero_id,
                      np.array([0.1]))
    first = stage._fit(x, y, used, knots, 3600.0, zero_id, np.array([0.1]))
    again = stage._fit(x.copy(), y.copy(), used.copy(), knots.copy(), 3600.0, zero_id.copy(),
                       np.array([0.1]))
    assert len(stage._fits) == 1                     # the second was the first's inputs
    for f in (first, again):
        for name in ("knots", "coefficients", "information", "residuals"):
            np.testing.assert_array_equal(getattr(f, name), getattr(want, name))
        assert (f.rms_s, f.edf, f.gcv) == (want.rms_s, want.edf, want.gcv)
    assert not np.shares_memory(first.residuals, again.residuals)
    other = stage._fit(x, y, ~used, knots, 3600.0, zero_id, np.array([0.1]))
    assert len(stage._fits) == 2 and other.gcv != first.gcv


def test_hourly_terms_are_the_same_alone_or_among_others():
    geometry._HOURLY.clear()
    hours = 630_000_000.0 + 3600.0 * np.arange(5)
    together = geometry._hourly_terms(hours)
    geometry._HOURLY.clear()
    alone = [geometry._hourly_terms(hours[i:i + 1]) for i in range(5)]
    cached = geometry._hourly_terms(hours[::-1])
    for i in range(5):
        np.testing.assert_array_equal(alone[i][0][0], together[0][i])
        assert alone[i][1][0] == together[1][i]
        np.testing.assert_array_equal(cached[0][4 - i], together[0][i])


def test_gyro_readings_in_order_take_the_short_path_to_the_same_readings():
    ticks = np.arange(0, 64_000 * 200, 64_000, dtype=np.int64)
    counts = np.random.default_rng(1).integers(-5000, 5000, ticks.size)
    fast = clean_readings(ticks, counts, 1.5e-7, 1 / 15)
    shuffled = np.random.default_rng(2).permutation(ticks.size)
    general = clean_readings(ticks[shuffled], counts[shuffled], 1.5e-7, 1 / 15)
    np.testing.assert_array_equal(fast.obt_ticks, general.obt_ticks)
    np.testing.assert_array_equal(fast.rate_rad_s, general.rate_rad_s)
    assert fast.rejected == {} and general.rejected["obt_backwards"] > 0
    assert not np.shares_memory(fast.obt_ticks, ticks)


def _reference_merge(held: dict, values: dict, revision: int) -> None:
    """Samples' rule spelled out: per key the row of the highest revision, the later arrival
    on a tie."""
    for i, k in enumerate(np.asarray(values["obt"]).tolist()):
        if k not in held or revision >= held[k][1]:
            held[k] = (float(values["rate"][i]), revision)


def test_samples_append_path_keeps_the_rows_the_sort_keeps():
    rng = np.random.default_rng(7)
    rows, held = Samples(COLUMNS, "obt", "obt"), {}
    blocks = list(_merges(rng))
    blocks.insert(3, ({"obt": np.array([400, 400, 401]), "rate": np.ones(3)}, 0))  # a key twice
    for values, revision in blocks:
        rows.merge(values, revision)
        _reference_merge(held, values, revision)
        keys = sorted(held)
        np.testing.assert_array_equal(rows["obt"], keys)
        np.testing.assert_array_equal(rows["rate"], [held[k][0] for k in keys])
        np.testing.assert_array_equal(rows["revision"], [held[k][1] for k in keys])


def _fields_of(cls, rng, n: int) -> dict:
    """Every field of message class ``cls`` filled: n samples per numeric array (times its
    width), station-like strings, the rclpy defaults for scalars."""
    from hipcal_ros.convert import WIDTHS, _layout
    sequences, others, _ = _layout(cls)
    defaults, fields = cls(), {}
    for name, element in sequences.items():
        width = WIDTHS.get(cls.__name__, {}).get(name, 1)
        if element is None:
            fields[name] = [("GOL", "KOU", "ODE")[i % 3] for i in range(n * width)]
        elif element in ("float", "double"):
            fields[name] = rng.normal(size=n * width)
        elif element == "boolean":
            fields[name] = rng.integers(0, 2, n * width).astype(bool)
        else:
            fields[name] = rng.integers(0, 100, n * width)
    for name in others:
        if name != "header":
            fields[name] = getattr(defaults, name)
    return fields


def test_decode_block_gives_the_block_of_the_rclpy_message():
    """cdr.decode_block (hipcal solve's reader) against to_block(decode()), for every block
    type: the same block to the dtype and the bit, or the same BlockError."""
    from hipcal_ros import blocks
    from hipcal_ros.bag import cdr
    from hipcal_ros.convert import BlockError, message_class, to_block
    rng = np.random.default_rng(3)
    decoded = 0
    for type_name, block_cls in sorted(blocks.BY_TYPE.items(), key=lambda kv: kv[0]):
        cls = message_class(type_name)
        try:
            data = cdr.encode(type_name, stamp_ns=1_234_567_890_123_456_789,
                              **_fields_of(cls, rng, 5))
        except BlockError:
            continue      # a type whose fields must hang together more than random ones do
        try:
            want = to_block(cdr.decode(type_name, data, cls))
        except BlockError as exc:
            try:
                cdr.decode_block(type_name, data)
            except BlockError as got:
                assert str(got) == str(exc)
                continue
            raise AssertionError(f"{type_name}: decode_block took what to_block refused") from exc
        got = cdr.decode_block(type_name, data)
        assert type(got) is block_cls and got.stamp_utc_ns == want.stamp_utc_ns
        for f in dataclasses.fields(block_cls):
            a, b = getattr(got, f.name), getattr(want, f.name)
            if isinstance(b, np.ndarray):
                assert a.dtype == b.dtype, (type_name, f.name)
                assert a.flags.writeable == b.flags.writeable, (type_name, f.name)
                np.testing.assert_array_equal(a, b)
            else:
                assert type(a) is type(b) and a == b, (type_name, f.name)
        decoded += 1
    for raw in ("TimeTagBlock", "EphemerisBlock", "AttitudeBlock", "GyroBlock",
                "ThrusterBlock"):
        assert any(c.__name__ == raw for c in blocks.BY_TYPE.values())
    assert decoded >= 5, decoded


def _overlap_by_masks(cfg, flags, t, edge_utc_s, direction):
    """The clock's widening rule on masks of every row (its form before the index ranges)."""
    from hipcal_ros.blocks import FLAG_DELAY_UNCALIBRATED, FLAG_REJECTED_OUTLIER
    reach = max(cfg.overlap_s, cfg.max_overlap_s)
    usable = (flags & FLAG_REJECTED_OUTLIER) == 0
    calibrated = usable & ((flags & FLAG_DELAY_UNCALIBRATED) == 0)
    base = edge_utc_s + direction * cfg.overlap_s
    lo, hi = (edge_utc_s, base) if direction > 0 else (base, edge_utc_s)
    near = (t >= lo) & (t < hi)
    far = t >= hi if direction > 0 else t < lo
    outward = slice(None) if direction > 0 else slice(None, None, -1)
    inside = np.flatnonzero(usable & near)[outward]
    if not inside.size or calibrated[inside[-1]]:
        return cfg.overlap_s
    beyond = np.flatnonzero(calibrated & far)[outward]
    if not beyond.size:
        return reach
    return float(min(reach, abs(t[beyond[0]] - edge_utc_s) + cfg.overlap_s))


def test_clock_overlap_on_index_ranges_is_the_rule_on_masks():
    rng = np.random.default_rng(5)
    stage = ClockStage(config_from(ClockConfig, {}))
    cfg = stage.config
    n = 4000
    t = np.sort(rng.uniform(0, 6 * cfg.max_overlap_s, n))
    # stretches of uncalibrated delay and outliers, so that every branch is taken
    uncal = ((np.sin(t / (0.37 * cfg.overlap_s)) > 0.3)
             | (t < 2 * cfg.overlap_s) | (t > t[-1] - 2 * cfg.overlap_s)) * 4
    flags = (uncal | (rng.uniform(size=n) < 0.05) * 2).astype(np.uint8)
    stage.rows.merge({"fc": np.arange(n), "obt": np.arange(n), "utc": t, "tt": t,
                      "flags": flags, "delay_sigma": np.zeros(n),
                      "station": np.array(["GOL"] * n, object), "correction": np.zeros(n)}, 0)
    answers = set()
    for edge in np.linspace(-cfg.overlap_s, t[-1] + cfg.overlap_s, 301):
        for direction in (1, -1):
            got = stage._overlap(float(edge), direction)
            assert got == _overlap_by_masks(cfg, flags, t, float(edge), direction)
            answers.add("overlap" if got == cfg.overlap_s else "reach"
                        if got == max(cfg.overlap_s, cfg.max_overlap_s) else "beyond")
    assert answers == {"overlap", "reach", "beyond"}


def test_hermite_cells_kept_across_calls_give_the_same_bits():
    """The light time's iterations keep the Hermite cells of their last call: positions the
    same to the bit as a call without, when the instants stay in their cells and when a
    shift takes some across a sample."""
    from hipcal_ros.mission.light_time import hermite_state
    rng = np.random.default_rng(6)
    et = 1.0e8 + np.arange(50) * 60.0
    pos, vel = rng.normal(size=(50, 3)) * 1e7, rng.normal(size=(50, 3)) * 1e3
    t = et[3] + 59.99 + np.arange(40) * 2.1
    cells: dict = {}
    for shift in (0.0, 1e-3, 0.02, 0.0, -5.0):
        got = hermite_state(t - shift, et, pos, vel, velocity=False, cells=cells)[0]
        want = hermite_state(t - shift, et, pos, vel, velocity=False)[0]
        assert got.tobytes() == want.tobytes()
