"""maglevd.tools.plot (PNG overview) and maglevd.tools.export (CSV / Parquet table) on a small sim log."""
import csv
import os

import numpy as np
import pytest
import yaml

from hal.stage_names import COIL_NAMES, DOF_NAMES
from maglevd.config.loader import defaults
from maglevd.log.reader import Log, LogError
from maglevd.tools.export import export_log
from maglevd.tools.plot import envelope, plot_log

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _config():
    config = defaults()
    config["controller"]["type"] = "pid"
    config["plant"]["initial"]["X"] = 3e-4
    config["loop"]["rate_hz"] = 10000.0
    return config


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    from maglevd.tools.offline_sim import run_sim
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    run_sim(_config(), 0.2, str(path), progress=False)
    return str(path)


ADC_NAMES = ["h1", "h2", "h3", "h4", "h5", "mon I1", "mon I2", "mon IA", "mon IC", "mon ID"]
DAC_NAMES = ["amp_I1", "amp_I2", "amp_IA", "amp_IC", "amp_ID"]


@pytest.fixture(scope="module")
def timing_log(tmp_path_factory):
    """A log with /maglev/timing, as the daemon writes one (lockstep rows with made-up timings);
    its config names the converter channels ADC_NAMES / DAC_NAMES."""
    from maglevd.log.sample_log import SampleLog
    from tests.conftest import run_rows
    config = _config()
    rows, loop = run_rows(config, 3000)
    rows[:, loop.layout.timing.start:loop.layout.timing.start + 2] = np.random.default_rng(1).uniform(500.0, 30000.0, (3000, 2))   # ns
    path = str(tmp_path_factory.mktemp("timing") / "daemon.mcap")
    log = SampleLog(path, loop.layout, loop.card.channels, config["loop"]["rate_hz"], card=loop.card,
                    controllers=loop.logged, with_timing=True)
    config["hal"].update(adc_names=ADC_NAMES, dac_names=DAC_NAMES)
    log.add_config(yaml.safe_dump(config, sort_keys=False), {})
    log.submit(rows)
    log.close()
    return path


def _sample_table(path):
    """{column name: array} the export should reproduce, straight from Log.columns."""
    with Log(path) as log:
        s = log.columns("/maglev/sample")
        tr = log.columns("/sim/truth")
        hal = log.config["hal"]
    unit = {"X": "m", "theta": "rad", "Z": "m", "phi": "rad", "psi": "rad"}
    want = {"t_s": s["t"], "seq": s["seq"]}
    want.update({f"adc_{name}_code": s["adc"][:, k] for k, name in enumerate(hal["adc_names"])})
    want.update({f"dac_{name}_code": s["dac"][:, k] for k, name in enumerate(hal["dac_names"])})
    want.update({f"{name}_{unit[name]}": s[name] for name in DOF_NAMES})
    want.update({f"i_{coil}_A": s["i"][:, k] for k, coil in enumerate(COIL_NAMES)})
    want.update({f"truth_{name}_{unit[name]}": tr[name] for name in DOF_NAMES})
    want.update({f"truth_{name}_dot_{unit[name]}_per_s": tr[name + "_dot"] for name in DOF_NAMES})
    want.update({f"truth_i_{coil}_A": tr["i"][:, k] for k, coil in enumerate(COIL_NAMES)})
    return want


def _png_ok(path):
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == PNG_SIGNATURE
    width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    assert 800 <= width <= 4000 and 800 <= height <= 4000
    assert 20_000 < os.path.getsize(path) < 20_000_000


def _no_temp_files(directory):
    return [f for f in os.listdir(directory) if f.endswith(".tmp")] == []


# -- plot ---------------------------------------------------------------------------------------

def test_plot_writes_a_png_and_closes_its_figure(sim_log, tmp_path):
    import matplotlib.pyplot as plt
    before = plt.get_fignums()
    out = tmp_path / "run.png"
    assert plot_log(sim_log, str(out)) == str(out)
    _png_ok(out)
    assert plt.get_fignums() == before          # no figure left open (none is ever registered)
    assert _no_temp_files(tmp_path)
    out_truth = tmp_path / "truth.png"
    plot_log(sim_log, str(out_truth), truth=True)
    _png_ok(out_truth)


def test_plot_of_a_log_with_loop_timing(timing_log, tmp_path):
    out = tmp_path / "daemon.png"
    plot_log(timing_log, str(out))
    _png_ok(out)


def test_envelope_keeps_the_extremes():
    t = np.arange(100_003) / 20000.0
    y = np.sin(t * 40) + 0.01 * np.random.default_rng(0).standard_normal(len(t))
    y[54_321] = 7.0
    td, yd = envelope(t, y, 5000)
    assert len(td) <= 5002 and len(td) == len(yd)
    assert np.all(np.diff(td) >= 0)
    assert yd.max() == 7.0 and yd.min() == y.min()
    t2, y2 = envelope(t, np.stack([y, -y], axis=1), 5000)
    assert y2.shape == t2.shape and y2[:, 1].min() == -7.0
    short_t, short_y = envelope(t[:100], y[:100], 5000)
    assert short_t is not None and len(short_y) == 100


# -- export -------------------------------------------------------------------------------------

def test_export_csv_round_trips_every_sample_exactly(sim_log, tmp_path):
    out = tmp_path / "run.csv"
    info = export_log(sim_log, str(out), "csv")
    want = _sample_table(sim_log)
    assert info["path"] == str(out)
    assert info["rows"] == len(want["t_s"]) == 2000
    assert info["columns"] == list(want)
    with open(out, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        body = list(reader)
    assert header == info["columns"]
    assert len(body) == info["rows"]
    cols = list(zip(*body))
    for k, name in enumerate(header):
        a = want[name]
        if np.issubdtype(a.dtype, np.integer):
            got = np.array([int(v) for v in cols[k]], dtype=a.dtype)
        else:
            got = np.array([float(v) for v in cols[k]])
        assert np.array_equal(got, a), name
    assert _no_temp_files(tmp_path)


def test_export_parquet_round_trips(sim_log, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "run.parquet"
    info = export_log(sim_log, str(out), "parquet")
    want = _sample_table(sim_log)
    table = pq.read_table(str(out))
    assert table.column_names == info["columns"] == list(want)
    assert table.num_rows == info["rows"] == 2000
    for name, a in want.items():
        got = table.column(name).to_numpy()
        assert got.dtype == a.dtype, name
        assert np.array_equal(got, a), name


def test_export_names_the_columns_with_their_units(sim_log, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    info = export_log(sim_log, str(tmp_path / "run.csv"), "csv")
    assert info["columns"][:3] == ["t_s", "seq", "adc_gap1_code"]
    assert {"adc_i_I1_code", "dac_I1_code", "X_m", "theta_rad", "i_I1_A", "truth_X_dot_m_per_s",
            "truth_theta_dot_rad_per_s", "truth_i_ID_A"} <= set(info["columns"])
    assert dict(zip(info["columns"], info["units"]))["truth_X_dot_m_per_s"] == "m/s"
    export_log(sim_log, str(tmp_path / "run.parquet"), "parquet")
    schema = pq.read_schema(str(tmp_path / "run.parquet"))
    units = {f.name: f.metadata[b"unit"].decode() for f in schema}
    assert units["t_s"] == "s" and units["X_m"] == "m" and units["theta_rad"] == "rad"
    assert units["dac_I1_code"] == units["adc_gap1_code"] == "code" and units["i_IA_A"] == "A"
    assert units["truth_psi_dot_rad_per_s"] == "rad/s"
    assert schema.field("adc_gap3_code").metadata[b"source"] == b"/maglev/sample adc[2]"
    assert yaml.safe_load(schema.metadata[b"maglevd.config"])["loop"]["rate_hz"] == 10000.0


def test_export_of_a_log_with_loop_timing(timing_log, tmp_path):
    info = export_log(timing_log, str(tmp_path / "daemon.csv"), "csv")
    assert info["columns"][-2:] == ["lateness_us", "exec_us"]
    # the config's channel names, a space made an underscore
    assert info["columns"][2:17] == ["adc_h1_code", "adc_h2_code", "adc_h3_code", "adc_h4_code", "adc_h5_code",
                                     "adc_mon_I1_code", "adc_mon_I2_code", "adc_mon_IA_code", "adc_mon_IC_code",
                                     "adc_mon_ID_code"] + [f"dac_{name}_code" for name in DAC_NAMES]
    with open(tmp_path / "daemon.csv") as f:
        header = f.readline().strip().split(",")
        first = f.readline().strip().split(",")
    assert header == info["columns"]
    assert 0.5 <= float(first[-2]) <= 30.0 and 0.5 <= float(first[-1]) <= 30.0    # µs


# -- bad input ----------------------------------------------------------------------------------

def _bad_inputs(sim_log, tmp_path):
    missing = tmp_path / "missing.mcap"
    foreign = tmp_path / "foreign.mcap"
    foreign.write_bytes(b"t,X\n0,1\n" * 200)
    truncated = tmp_path / "truncated.mcap"
    data = open(sim_log, "rb").read()
    truncated.write_bytes(data[: len(data) // 2])
    return [(missing, "cannot open"), (foreign, "not a complete MCAP file"),
            (truncated, "not a complete MCAP file")]


@pytest.mark.parametrize("what", ["plot", "csv", "parquet"])
def test_bad_inputs_give_a_clear_error_and_no_output(sim_log, tmp_path, what):
    for path, message in _bad_inputs(sim_log, tmp_path):
        out = tmp_path / ("out.png" if what == "plot" else f"out.{what}")
        with pytest.raises(LogError) as e:
            if what == "plot":
                plot_log(str(path), str(out))
            else:
                export_log(str(path), str(out), what)
        assert str(path) in str(e.value) and message in str(e.value)
        assert not out.exists()
        assert _no_temp_files(tmp_path)


def test_bad_arguments(sim_log, tmp_path):
    with pytest.raises(ValueError, match="must be one of csv, parquet"):
        export_log(sim_log, str(tmp_path / "x.xlsx"), "xlsx")
    with pytest.raises(ValueError, match="does not exist"):
        export_log(sim_log, str(tmp_path / "no_dir" / "x.csv"), "csv")
    with pytest.raises(ValueError, match="does not exist"):
        plot_log(sim_log, str(tmp_path / "no_dir" / "x.png"))
    with pytest.raises(ValueError, match="is a directory"):
        plot_log(sim_log, str(tmp_path))
    with pytest.raises(ValueError, match="input log itself"):
        export_log(sim_log, sim_log, "csv")
    assert os.listdir(tmp_path) == []
