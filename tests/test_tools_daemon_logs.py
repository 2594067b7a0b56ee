"""report, plot, export and recover on logs as the daemon writes them: the controller
bank with live switches (each controller's state on its own topic, only while it
runs), gain changes, a fault and its reset, loop timing; strict JSON, clear
messages for a cut-off log, no silent overwrite, a closed pipe.

The logs are written directly with SampleLog from the lockstep cycle running the
bank (make_loop(..., live_switch=True), run by tests.conftest.run_rows), switched
between blocks as the loop's mailbox does it (controllers.bank: gains[PENDING] =
old + 1, gains[ACTIVE] = new), with the events the daemon logs
(maglevd.daemon.control_api, maglevd.log.drain); no daemon is started."""
import copy
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from hal.backends import make_card
from hal.stage_names import COIL_NAMES, DOF_NAMES
from maglevd.config.loader import defaults
from maglevd.controllers import bank
from maglevd.controllers.table import NAMES
from maglevd.log.format import controller_topic
from maglevd.log.reader import Log, LogError
from maglevd.log.sample_log import SampleLog
from maglevd.rt.wiring import make_loop
from maglevd.safety import faults
from maglevd.safety.monitor import latch, try_reset
from maglevd.tools.export import export_log
from maglevd.tools.plot import MIN_ZOOM_SAMPLES, PANELS, figure, plot_log, zoom_window
from maglevd.tools.report import analyse, report_json
from tests.conftest import REPO, maglevd, run_rows

RATE = 10000.0
Z_REF = 2e-5                 # the gain change: controller.reference.Z


def _config():
    config = defaults()
    config["controller"]["type"] = "pid"
    config["plant"]["initial"]["X"] = 3e-4
    config["loop"]["rate_hz"] = RATE
    for name in DOF_NAMES:                      # reference changes as steps: the merge is checked sample-exact
        config["controller"]["reference_rate"][name] = 0.0
    return config


class DaemonStyleLog:
    """Runs the bank in lockstep block by block into a SampleLog as the daemon opens it,
    applying what the control API would at block boundaries and logging its events."""

    def __init__(self, path, config):
        self.config = copy.deepcopy(config)
        self.card = make_card(config)
        self.card.open()
        self.loop = make_loop(config, self.card, live_switch=True)
        self.gains, self.state = self.loop.ctrl
        self.log = SampleLog(path, self.loop.layout, self.card.channels, RATE, card=self.card,
                             controllers=self.loop.logged, active_col=0, with_timing=True)
        self.log.add_config(yaml.safe_dump(config, sort_keys=False), {})
        self.log.event(0.0, "start", json.dumps({"mode": "realtime", "rate_hz": RATE, "part": 0, "config": "test",
                                                 "maglevd": "test"}))
        self.log.event(0.0, "config", json.dumps({"warm_up_s": 0.0, "controller": self.active}))
        self.seq = 0
        self.ran = []                   # (first sample, n, controller name)

    @property
    def active(self):
        return NAMES[int(self.gains[bank.ACTIVE])]

    def event(self, kind, detail):
        self.log.event(self.seq / RATE, kind, json.dumps(dict(detail, sample=self.seq)))

    def run(self, n):
        rows, _ = run_rows(self.config, n, self.seq, self.loop)        # the lockstep cycle
        rows[:, self.loop.layout.timing.start:self.loop.layout.timing.start + 2] = [12_000.0, 3_000.0]   # ns
        for start in range(0, n, 2000):         # one MCAP chunk per 2000 samples, as log.chunk_samples
            self.log.submit(rows[start:start + 2000])
        self.ran.append((self.seq, n, self.active))
        self.seq += n

    def set_gains(self, key, value):
        section, dof = key.split(".")[1:]
        self.config["controller"][section][dof] = value
        new, _ = bank.make_bank_arrays(self.config, active=int(self.gains[bank.ACTIVE]))
        self.gains[2:] = new[2:]
        self.event("gains", {"values": {key: value}})

    def switch(self, name):
        self.gains[bank.PENDING] = self.gains[bank.ACTIVE] + 1
        self.gains[bank.ACTIVE] = NAMES.index(name)
        self.event("switch", {"controller": name})

    def fault(self):
        """An overrun fault, latched as the loop latches one: the next sample is safe."""
        latch(self.loop.safety[1], faults.OVERRUNS, -1, self.seq)
        self.event("fault", dict(faults.describe(self.loop.safety[1]), state="fault"))

    def reset(self):
        cleared = faults.describe(self.loop.safety[1])
        assert try_reset(self.loop.safety[0], self.loop.safety[1])
        _, fresh = bank.make_bank_arrays(self.config, active=int(self.gains[bank.ACTIVE]))
        self.state[:] = fresh
        self.event("reset", {"cleared": cleared})

    def close(self):
        self.log.event((self.seq - 1) / RATE, "stop", json.dumps({"reason": "SIGTERM", "cycles": self.seq}))
        self.log.close()
        self.card.close()


@pytest.fixture(scope="module")
def daemon_log(tmp_path_factory):
    """The initial transient under pid_kinematic, a gain change, three switches (one
    to `none`, whose state is not logged), a fault and its reset."""
    path = str(tmp_path_factory.mktemp("daemon") / "daemon.mcap")
    d = DaemonStyleLog(path, _config())
    d.run(3000)
    d.set_gains("controller.reference.Z", Z_REF)
    d.run(2000)
    d.switch("adaptive")
    d.run(2000)
    d.switch("none")
    d.run(300)
    d.switch("pid_naive")
    d.run(1700)
    d.switch("pid_kinematic")
    d.run(300)
    d.fault()
    d.run(20)
    d.reset()
    d.run(2680)
    d.close()
    return path, d.ran


@pytest.fixture(scope="module")
def excited_log(tmp_path_factory):
    """The bank under pid_kinematic, no switch, a chirp on Z's reference up to 4 kHz: a
    report whose frequency response makes its JSON longer than a pipe's buffer."""
    path = str(tmp_path_factory.mktemp("excited") / "excited.mcap")
    config = _config()
    config["controller"]["excitation"].update(dof="Z", f1_hz=4000.0, start=0.05, duration=1.9)
    d = DaemonStyleLog(path, config)
    d.run(20000)
    d.close()
    return path


def _expected_controller(ran):
    return np.concatenate([np.full(n, "" if name == "none" else name) for _, n, name in ran])


# -- the reader ---------------------------------------------------------------------------------

def test_the_reader_knows_every_controller_topic(daemon_log):
    path, _ = daemon_log
    with Log(path) as log:
        assert log.controller_topics == {name: controller_topic(name)
                                         for name in ("pid_kinematic", "pid_naive", "adaptive")}
        n = {name: len(log.columns(topic)["t"]) for name, topic in log.controller_topics.items()}
        assert controller_topic("none") not in log.messages
    assert n == {"pid_kinematic": 5000 + 300 + 20 + 2680, "adaptive": 2000, "pid_naive": 1700}


def test_common_state_is_merged_in_time_and_aligned_to_the_samples(daemon_log):
    path, ran = daemon_log
    with Log(path) as log:
        t = log.columns("/maglev/sample")["t"]
        state = log.common_state()
        adaptive = log.columns(controller_topic("adaptive"))
    assert np.array_equal(state["t"], t) and len(t) == 12000
    assert state["ref"].shape == state["i_cmd"].shape == (12000, 5)
    assert list(state["controller"]) == list(_expected_controller(ran))
    none = state["controller"] == ""
    assert np.count_nonzero(none) == 300
    assert np.isnan(state["ref"][none]).all() and np.isnan(state["i_cmd"][none]).all()
    assert not np.isnan(state["ref"][~none]).any() and not np.isnan(state["i_cmd"][~none]).any()
    k = np.searchsorted(t, adaptive["t"])
    assert np.array_equal(state["i_cmd"][k], adaptive["i_cmd"]) and np.array_equal(state["ref"][k], adaptive["ref"])
    z = DOF_NAMES.index("Z")
    assert np.all(state["ref"][:3000, z] == 0.0) and np.all(state["ref"][3000:][~none[3000:], z] == Z_REF)
    with Log(path) as log, pytest.raises(ValueError, match="not common state fields"):
        log.common_state(("kp",))


# -- report -------------------------------------------------------------------------------------

def test_report_on_a_log_with_switches_gains_a_fault_and_a_reset(daemon_log):
    path, _ = daemon_log
    rep = analyse(path)
    assert rep["samples"] == 12000
    assert rep["controllers_s"] == pytest.approx({"pid_kinematic": 0.8, "adaptive": 0.2, "none": 0.03,
                                                  "pid_naive": 0.17})
    assert list(rep["controllers_s"]) == ["pid_kinematic", "adaptive", "none", "pid_naive"]
    assert [e["kind"] for e in rep["events"]] == ["gains", "switch", "switch", "switch", "switch", "fault", "reset"]
    assert rep["events"][1]["detail"] == {"controller": "adaptive", "sample": 5000}
    x = rep["dof"]["X"]
    assert x["initial_error"] == pytest.approx(3e-4, rel=0.01)
    r = maglevd("report", path)
    assert r.returncode == 0, r.stderr
    assert "switch -> adaptive" in r.stdout and "fault: overruns" in r.stdout and "reset" in r.stdout
    assert "gains reference.Z=2e-05" in r.stdout


def test_report_json_is_strict_json(daemon_log, excited_log):
    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")
    for path in (excited_log, daemon_log[0]):
        r = maglevd("report", path, "--json")
        assert r.returncode == 0, r.stderr
        rep = json.loads(r.stdout, parse_constant=refuse)
        assert rep["dof"]["theta"]["settling_2pct_s"] is None          # no transient on theta: n/a, as null
    assert len(json.loads(r.stdout)["events"]) == 7
    text = report_json({"a": float("nan"), "b": [1.0, float("inf"), -math.inf], "c": {"d": np.float64("nan")}})
    assert json.loads(text, parse_constant=refuse) == {"a": None, "b": [1.0, None, None], "c": {"d": None}}


def test_report_into_a_pipe_closed_early_ends_quietly(excited_log):
    rep = analyse(excited_log)
    assert rep["frequency_response"]["dof"] == "Z"
    assert len(report_json(rep)) > 2 * 65536                # far more than a pipe holds before head exits
    report = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "report", "--json", excited_log],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    head = subprocess.Popen(["head", "-1"], stdin=report.stdout, stdout=subprocess.PIPE)
    report.stdout.close()                   # head holds the only read end
    first, _ = head.communicate(timeout=120)
    err = report.stderr.read().decode()
    status = report.wait(timeout=120)
    assert first == b"{\n"
    assert err == "", err
    assert status in (0, 141)


# -- plot ---------------------------------------------------------------------------------------

def _axes(fig):
    return {ax.get_label(): ax for ax in fig.axes if ax.get_label()}


def _gids(ax, prefix):
    return [line.get_gid() for line in ax.get_lines() if (line.get_gid() or "").startswith(prefix)]


def test_plot_of_a_daemon_log_marks_events_zooms_the_transient_and_draws_each_coil(daemon_log, tmp_path):
    path, _ = daemon_log
    fig = figure(path)
    axes = _axes(fig)
    assert set(axes) == set(PANELS) | {p + ":zoom" for p in PANELS}
    kinds = ["event:gains"] + ["event:switch"] * 4 + ["event:fault", "event:reset"]
    for panel in PANELS:
        assert sorted(_gids(axes[panel], "event:")) == sorted(kinds), panel
    labels = [t.get_text().strip() for t in axes["X"].texts]
    for words in ("gains reference.Z=2e-05", "switch -> adaptive", "switch -> none", "fault: overruns", "reset"):
        assert words in labels
    # one line per coil: measured and commanded currents, DAC volts per hal.dac_names
    assert _gids(axes["current"], "coil:") == [f"coil:{c}" for c in COIL_NAMES]
    assert _gids(axes["current"], "coil_cmd:") == [f"coil_cmd:{c}" for c in COIL_NAMES]
    assert _gids(axes["dac"], "dac:") == [f"dac:{c}" for c in _config()["hal"]["dac_names"]]
    # the zoom: the initial transient, from the start to before the gain change at 0.3 s
    z0, z1 = axes["timing:zoom"].get_xlim()
    assert z0 == 0.0 and 0.01 < z1 < 0.3
    assert "initial transient" in axes["X:zoom"].get_title()
    assert _gids(axes["X:zoom"], "event:") == []
    assert axes["timing"].get_lines()          # the daemon's loop timing is drawn
    out = tmp_path / "daemon.png"
    assert plot_log(path, str(out)) == str(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_zoom_window_choices():
    config = _config()
    t = np.arange(10000) / RATE
    quiet = np.random.default_rng(0).normal(0, 1e-7, (10000, 5))
    transient = quiet.copy()
    transient[:, 0] += 3e-4 * np.exp(-t / 0.01)
    events = [{"t": 0.5, "kind": "switch", "detail": {"controller": "adaptive"}}]
    t0, t1, what = zoom_window(t, transient, config, events, RATE)
    assert what == "initial transient" and t0 == 0.0 and 0.04 < t1 < 0.1
    t0, t1, what = zoom_window(t, quiet, config, events, RATE)
    assert what == "switch -> adaptive" and t0 < 0.5 < t1
    config["controller"]["excitation"].update(dof="Z", start=0.2, duration=0.05)
    t0, t1, what = zoom_window(t, quiet, config, events, RATE)
    assert what == "excitation on Z" and t0 < 0.2 and t1 <= 0.25
    config["controller"]["excitation"]["dof"] = "none"
    t0, t1, what = zoom_window(t, quiet, config, [], RATE)
    assert (t0, what) == (0.0, "start") and t1 == pytest.approx(0.1, abs=1e-3)
    t0, t1, _ = zoom_window(t[:10], quiet[:10], config, [], RATE)         # shorter than the minimum zoom
    assert t0 == 0.0 and t1 == pytest.approx(MIN_ZOOM_SAMPLES / RATE)


# -- export of a daemon log ---------------------------------------------------------------------

def test_export_of_a_daemon_log(daemon_log, tmp_path):
    path, _ = daemon_log
    info = export_log(path, str(tmp_path / "daemon.csv"), "csv")
    assert info["rows"] == 12000 and info["columns"][:2] == ["t_s", "seq"]
    assert info["columns"][-2:] == ["lateness_us", "exec_us"] and info["units"][-2:] == ["us", "us"]


# -- a log cut off by a crash ---------------------------------------------------------------------

INTERNALS = ("opcode", "record", "length", "exceeds", "magic", "Footer", "struct", "CRC")


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9, 0.999])
def test_a_cut_off_log_points_to_recover_without_mcap_internals(daemon_log, tmp_path, fraction):
    path, _ = daemon_log
    data = Path(path).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(len(data) * fraction)])
    with pytest.raises(LogError) as e:
        Log(str(cut))
    message = str(e.value)
    assert message.startswith(f"{cut}: not a complete MCAP file")
    assert f"maglevd recover {cut} -o " in message and "cut off by a crash" in message
    assert not [w for w in INTERNALS if w in message], message


def test_a_cut_off_log_on_the_command_line(daemon_log, tmp_path):
    path, _ = daemon_log
    data = Path(path).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) // 2])
    r = maglevd("report", str(cut))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"maglevd recover {cut} -o {tmp_path / 'cut-recovered.mcap'}" in r.stderr
    assert not [w for w in INTERNALS if w in r.stderr], r.stderr


# -- existing outputs ---------------------------------------------------------------------------

def test_plot_export_and_recover_refuse_an_existing_output_without_force(excited_log, tmp_path):
    path = excited_log
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(Path(path).read_bytes()[:os.path.getsize(path) * 3 // 4])
    commands = {"plot": ["plot", path, "-o"], "export": ["export", path, "-o"],
                "recover": ["recover", str(cut), "-o"]}
    for name, argv in commands.items():
        out = tmp_path / f"existing.{name}"
        out.write_bytes(b"keep me")
        r = maglevd(*argv, str(out))
        assert r.returncode == 2, (name, r.stdout, r.stderr)
        assert str(out) in r.stderr and "--force" in r.stderr and "Traceback" not in r.stderr
        assert out.read_bytes() == b"keep me", name
        r = maglevd(*argv, str(out), "--force")
        assert r.returncode == 0, (name, r.stderr)
        assert out.read_bytes() != b"keep me", name
    default = os.path.splitext(path)[0] + ".csv"            # export's default output name
    Path(default).write_text("keep me")
    r = maglevd("export", path)
    assert r.returncode == 2 and default in r.stderr and "--force" in r.stderr
    assert Path(default).read_text() == "keep me"
    os.unlink(default)
