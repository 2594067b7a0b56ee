"""The Comedi backend through its real call path, against a fake libcomedi built here
(tests/fake_comedi/fake_comedi.c: comedilib's signatures and struct layouts, an
output->input loopback, configurable maxdata, ranges and failures)."""
import ctypes
import os
import shutil
import subprocess

import numpy as np
import pytest
import yaml

from tests.conftest import REPO, cli, maglevd
from hal import comedi_lib as cl
from hal.backends import make_card
from hal.comedi_card import comedi_read_adc, comedi_write_dac
from hal.comedi_lib import ComediError
from hal.rt_clock import timespec
from maglevd.config.loader import load
from maglevd.rt import shared as sh
from maglevd.rt.wiring import loop_params, make_loop
from maglevd.safety import faults
from maglevd.safety.monitor import S_CHANNEL, S_LATCH, try_reset
from tests.mcap_read import read_log, summary

FAKE = os.path.join(REPO, "tests", "fake_comedi")
CC = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler to build the fake libcomedi")

# an NI M-series-like card: 16-bit inputs, a 16-bit and a 12-bit output subdevice, DIO
CARD = """driver ni_pcimio
board pci-6259
subdevice ai 32 65535 -10 10 -5 5 -1 1
subdevice ao 4 65535 -10 10 -5 5
subdevice ao 8 4095 -10 10
subdevice dio 32 1 0 5
convert_ns 0 800
"""
LOOPS = "".join(f"loop 2 {k} 0 {5 + k}\n" for k in range(5))      # each coil output to its current monitor input


@pytest.fixture(scope="session")
def fake_lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("fake_comedi")
    lib = str(d / "libfakecomedi.so")
    subprocess.run([CC, "-O2", "-Wall", "-Werror", "-Wno-unused-parameter", "-shared", "-fPIC", "-o", lib,
                    os.path.join(FAKE, "fake_comedi.c"), "-lm"], check=True)
    return lib


@pytest.fixture
def card_file(tmp_path):
    def write(extra="", base=CARD + LOOPS):
        path = tmp_path / "card.txt"
        path.write_text(base + f"stats {tmp_path / 'stats.txt'}\n" + extra)
        return str(path)
    return write


def comedi_config(fake_lib, device, *overrides):
    return load(None, ["hal.backend=comedi", f"hal.comedi.device={device}", f"hal.comedi.library={fake_lib}",
                       "hal.comedi.ao_subdevice=2", *overrides])


def counters(fake_lib):
    lib = ctypes.CDLL(fake_lib)
    out = (ctypes.c_ulong * 4)()
    assert lib.fake_comedi_counters(out) == 0
    return dict(zip(("insnlist", "insns", "reads", "writes"), out))


def ao_values(fake_lib, sd=2, n=5):
    lib = ctypes.CDLL(fake_lib)
    lib.fake_comedi_ao.restype = ctypes.c_long
    return [lib.fake_comedi_ao(sd, k) for k in range(n)]


def stats(tmp_path):
    lines = (tmp_path / "stats.txt").read_text().split("\n")
    return {ln.split()[0]: int(ln.split()[1]) for ln in lines if ln and not ln.startswith("ao")}, \
        {(int(a), int(b)): int(v) for _, a, b, v in (ln.split() for ln in lines if ln.startswith("ao"))}


# -- the layouts and prototypes ------------------------------------------------------------
def _layout(tmp_path, real):
    exe = str(tmp_path / ("layout_real" if real else "layout_fake"))
    cmd = [CC, "-Wall", "-Werror", "-Wno-unused-function", "-Wno-unused-parameter", "-I", FAKE, "-o", exe,
           os.path.join(FAKE, "layout.c"), "-lm"]
    subprocess.run(cmd[:1] + (["-DREAL"] if real else []) + cmd[1:] + (["-lcomedi"] if real else []), check=True)
    return dict(ln.rsplit(" ", 1)[0].split(" ", 1) if ln.count(" ") == 2 else ln.split(" ", 1)
                for ln in subprocess.run([exe], capture_output=True, text=True, check=True).stdout.splitlines())


def _python_layout():
    import ctypes as c
    out = {"comedi_insn": str(cl.INSN_DTYPE.itemsize), "comedi_insnlist": str(cl.INSNLIST_DTYPE.itemsize),
           "comedi_range": str(c.sizeof(cl.ComediRange)), "comedi_polynomial_t": str(c.sizeof(cl.ComediPolynomial)),
           "comedi_cmd": str(c.sizeof(cl.ComediCmd)), "INSN_READ": str(cl.INSN_READ),
           "INSN_WRITE": str(cl.INSN_WRITE), "CR_PACK(3,2,1)": str(cl.cr_pack(3, 2, 1))}
    for name in cl.INSN_DTYPE.names:
        out[f"comedi_insn.{name}"] = str(cl.INSN_DTYPE.fields[name][1])
    for name in cl.INSNLIST_DTYPE.names:
        out[f"comedi_insnlist.{name}"] = str(cl.INSNLIST_DTYPE.fields[name][1])
    for struct, key in ((cl.ComediRange, "comedi_range"), (cl.ComediPolynomial, "polynomial_t"),
                        (cl.ComediCmd, "comedi_cmd")):
        for name, _ in struct._fields_:
            out[f"{key}.{name}"] = str(getattr(struct, name).offset)
    return out


def _compare(c_layout, py):
    for key, value in c_layout.items():
        if key in py:
            assert py[key] == value.split()[0], key
    assert {"comedi_insn.data", "comedi_insnlist.insns", "comedi_cmd.convert_arg"} <= set(c_layout) & set(py)


def test_the_fakes_structs_are_the_backends(tmp_path):
    _compare(_layout(tmp_path, real=False), _python_layout())


@pytest.mark.skipif(not os.path.exists("/usr/include/comedilib.h"), reason="libcomedi-dev is not installed "
                    "(<comedilib.h>): the real header cannot be compared")
def test_the_structs_and_prototypes_match_comedilib_h(tmp_path):
    """Built against the real header with -Werror: a prototype the backend or the fake
    declares differently fails to compile; every offset must be the backend's."""
    real = _layout(tmp_path, real=True)
    _compare(real, _python_layout())
    assert real == _layout(tmp_path, real=False)


# -- open: checks and refusals --------------------------------------------------------------
def test_probe_shows_the_card_and_the_match(fake_lib, card_file, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"hal": {"backend": "comedi", "comedi": {
        "device": card_file(), "library": fake_lib, "ao_subdevice": 2}}}))
    r = maglevd("card", "probe", "--config", str(cfg))
    assert r.returncode == 0, r.stderr
    for text in ("driver name: ni_pcimio", "board name: pci-6259", "number of subdevices: 4", "subdevice 2:",
                 "max data value: 4095  (12-bit)", "ranges (channel 0): [-10,10] V [-5,5] V [-1,1] V",
                 "rated aggregate speed: 1,250 kS/s", "matches the config: ok: inputs on subdevice 0, outputs on "
                 "subdevice 2"):
        assert text in r.stdout, text
    r = maglevd("card", "probe", "--config", str(cfg), "--set", "hal.comedi.ao_subdevice=1")
    assert r.returncode == 1 and "matches the config: NO: hal.comedi.ao_channels[0] (I1): the card's converter " \
        "is 16-bit (maxdata 65535), hal.dac_bits is 12" in r.stdout
    r = maglevd("card", "probe", "--config", str(cfg), "--json")
    assert r.returncode == 0 and '"board": "pci-6259"' in r.stdout


def test_card_commands_refuse_the_sim_backend():
    r = maglevd("card", "probe")
    assert r.returncode == 2 and "hal.backend is 'sim'" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("overrides, base, message", [
    (["hal.comedi.ao_subdevice=1"], None, "hal.comedi.ao_channels[0] (I1): the card's converter is 16-bit "
                                          "(maxdata 65535), hal.dac_bits is 12"),
    (["hal.adc_bits=12"], None, "hal.comedi.ai_channels[0] (gap1): the card's converter is 16-bit (maxdata 65535), "
                                "hal.adc_bits is 12"),
    (["hal.adc_range_v=2.5"], None, "hal.comedi.ai_ranges[0] (gap1): channel 0 has no [-2.5, 2.5] V range; it "
                                    "offers 0: [-10, 10] V, 1: [-5, 5] V, 2: [-1, 1] V"),
    (["hal.comedi.ai_ranges=[1,0,0,0,0,0,0,0,0,0]"], None, "hal.comedi.ai_ranges[0] (gap1): range 1 of channel 0 "
                                                          "is [-5, 5] V, the config needs [-10, 10] V"),
    (["hal.comedi.ai_ranges=[7,0,0,0,0,0,0,0,0,0]"], None, "hal.comedi.ai_ranges[0] (gap1): range 7 does not exist"),
    (["hal.comedi.ao_channels=[0,1,2,3,8]"], None, "hal.comedi.ao_channels[4] (ID): channel 8, but subdevice 2 has "
                                                   "channels 0..7"),
    (["hal.comedi.ai_subdevice=3"], None, "hal.comedi.ai_subdevice: subdevice 3 is dio, not analog input"),
    (["hal.comedi.ai_subdevice=9"], None, "hal.comedi.ai_subdevice: 9, but the card has subdevices 0..3"),
    (["hal.comedi.ao_subdevice=-1"], CARD.replace("subdevice ao 4 65535 -10 10 -5 5\n", "").replace(
        "subdevice ao 8 4095 -10 10\n", ""), "hal.comedi.ao_subdevice: the card has no analog output subdevice"),
])
def test_open_refuses_each_mismatch_naming_it(fake_lib, card_file, overrides, base, message):
    config = comedi_config(fake_lib, card_file(base=base) if base else card_file(), *overrides)
    card = make_card(config)
    with pytest.raises(ComediError) as e:
        card.open()
    assert message in str(e.value)
    assert card.device is None and card.handle is None


def test_a_missing_library_or_device_is_one_line_and_exit_2(fake_lib, tmp_path, card_file):
    cfg = tmp_path / "c.yaml"
    for comedi, expect in (({"library": str(tmp_path / "nope.so"), "device": card_file()},
                            "hal.comedi.library: cannot load"),
                           ({"library": fake_lib, "device": str(tmp_path / "comedi9")},
                            "hal.comedi.device: cannot open"),
                           ({"library": "libc.so.6", "device": card_file()}, "has no comedi_open(); is it comedilib?")):
        cfg.write_text(yaml.safe_dump({"hal": {"backend": "comedi", "comedi": dict(comedi, ao_subdevice=2)}}))
        for cmd in (("card", "probe"), ("card", "test", "--seconds", "0.1")):
            r = maglevd(*cmd, "--config", str(cfg))
            assert r.returncode == 2 and expect in r.stderr and "Traceback" not in r.stderr, (cmd, r.stderr)
            assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    cfg.write_text(yaml.safe_dump({"hal": {"backend": "comedi", "comedi": {"ai_arefs": ["diff"] * 9 + ["differential"]}}}))
    r = maglevd("card", "probe", "--config", str(cfg))
    assert r.returncode == 2 and "hal.comedi.ai_arefs[9]: expected one of ['ground', 'common', 'diff', 'other']" in r.stderr


@pytest.mark.skipif(not os.path.exists("/usr/lib/x86_64-linux-gnu/libcomedi.so.0") and
                    not os.path.exists("/usr/lib/libcomedi.so.0"), reason="Debian's libcomedi0 is not installed")
def test_the_real_comedilib_without_a_card_is_a_clear_error(tmp_path):
    config = load(None, ["hal.backend=comedi", f"hal.comedi.device={tmp_path / 'comedi0'}"])
    with pytest.raises(ComediError, match=r"hal.comedi.device: cannot open .*comedi0.*no such device: is the "
                                          r"driver loaded"):
        make_card(config).open()


# -- the kernels: codes, loopback, safe outputs ----------------------------------------------
@pytest.mark.parametrize("timing", ["next_sample", "immediate"])
def test_every_dac_code_round_trips_through_the_loopback(fake_lib, card_file, timing):
    """Write code k on each coil output, read it back on the looped current-monitor
    input: a 12-bit code k is the 16-bit code 16 k (both offset binary, same span)."""
    card = make_card(comedi_config(fake_lib, card_file(), f"hal.comedi.output_timing={timing}"))
    card.open()
    adc, aux = np.zeros(10, np.int32), np.zeros(3)
    dac = np.zeros(5, np.int32)
    got = []
    for k in range(-2048, 2048):
        dac[:] = [k, -k - 1, k, (k * 7) % 4096 - 2048, k // 2]
        assert comedi_write_dac(card.device, 0.0, dac) == 0
        assert comedi_read_adc(card.device, 0.0, adc, aux) == 0
        assert list(adc[5:10]) == [16 * int(c) for c in dac], k
        got.append(int(adc[5]))
    assert got == [16 * k for k in range(-2048, 2048)]
    assert aux[2] == 0 and aux[0] > 0
    card.close()


def test_outputs_are_safe_on_open_and_on_close(fake_lib, card_file, tmp_path):
    card = make_card(comedi_config(fake_lib, card_file("value 2 0 4000\n")))
    card.open()
    assert ao_values(fake_lib) == [2048] * 5                  # 0 V before anything else
    assert counters(fake_lib)["insnlist"] == 1
    comedi_write_dac(card.device, 0.0, np.full(5, 900, np.int32))
    comedi_read_adc(card.device, 0.0, np.zeros(10, np.int32), np.zeros(3))
    assert ao_values(fake_lib) == [2048 + 900] * 5
    card.close()
    _, ao = stats(tmp_path)
    assert [ao[(2, k)] for k in range(5)] == [2048] * 5


def _run(loop, cycles, mailbox=None, status=None):
    status = sh.new_status() if status is None else status
    ring = np.zeros((cycles + 8, loop.layout.width))
    loop.entry.run_realtime(loop.card.device, loop.io, loop.ctrl, loop.safety, loop.buf, ring,
                            loop.layout.timing.start, status, sh.new_mailbox(8) if mailbox is None else mailbox,
                            sh.new_timing(), loop_params(loop_config(loop), cycles, True), timespec())
    return ring[:int(status[sh.CYCLES])], status


_CONFIGS = {}


def loop_config(loop):
    return _CONFIGS[id(loop)]


def _loop(fake_lib, device, *overrides):
    config = comedi_config(fake_lib, device, "controller.type=none", "safety.enabled=false", "loop.rate_hz=5000",
                           *overrides)
    card = make_card(config)
    card.open()
    loop = make_loop(config, card)
    _CONFIGS[id(loop)] = config
    return loop


@pytest.mark.parametrize("timing, per_cycle", [("next_sample", 1), ("immediate", 2)])
def test_the_compiled_loop_makes_one_insnlist_per_cycle(fake_lib, card_file, timing, per_cycle):
    loop = _loop(fake_lib, card_file(), f"hal.comedi.output_timing={timing}")
    before = counters(fake_lib)
    rows, status = _run(loop, 500)
    after = counters(fake_lib)
    n = int(status[sh.CYCLES])
    assert n == 500
    # per cycle: 10 reads and 5 writes; then the loop's own safe_output at its end (one list of 5 writes)
    assert after["insnlist"] - before["insnlist"] == per_cycle * n + 1
    assert after["reads"] - before["reads"] == 10 * n
    assert after["writes"] - before["writes"] == 5 * n + 5
    assert ao_values(fake_lib) == [2048] * 5                  # the loop ended in the safe state
    io = rows[:, loop.layout.aux]
    assert np.all(io[:, 0] > 0) and np.all(io[:, 2] == 0)     # io_us measured, no driver errors
    loop.card.close()


def test_a_driver_error_mid_run_is_a_card_io_fault_with_the_safe_state(fake_lib, card_file):
    """The fake refuses the insnlist after its 101st call (open's safe write was the
    first), 3 times: the loop latches card_io, writes the safe state, keeps cycling;
    a reset re-arms once the card answers again.  The safety checks are off: card_io
    latches regardless."""
    loop = _loop(fake_lib, card_file("fail_insnlist_after 101\nfail_insnlist_count 3\n"), "controller.type=pid")
    rows, status = _run(loop, 400)
    assert int(status[sh.CYCLES]) == 400                       # not a crash: it kept cycling
    assert int(status[sh.STATE]) == sh.STOPPED and int(status[sh.FAULT_CODE]) != 0
    sstate = loop.safety[1]
    assert faults.NAMES[int(sstate[S_LATCH])] == "card_io" and int(sstate[S_CHANNEL]) == 5      # EIO
    fault_col = loop.layout.fault
    first = int(np.argmax(rows[:, fault_col] != 0))
    assert first == 100 and np.all(rows[first:, loop.layout.dac] == 0)     # safe from that cycle on
    assert np.any(rows[:first, loop.layout.dac] != 0)                     # and the PID drove them before
    assert ao_values(fake_lib) == [2048] * 5
    assert rows[-1, loop.layout.aux][2] == 3                    # three refused calls counted
    assert try_reset(loop.safety[0], sstate) and int(sstate[S_LATCH]) == 0
    loop.card.close()


def test_the_warm_up_device_never_calls_the_card(fake_lib, card_file):
    config = comedi_config(fake_lib, card_file(), "controller.type=none", "loop.rate_hz=5000")
    card = make_card(config)
    card.open()                                                 # the real one, to read the counters
    before = counters(fake_lib)
    dry = make_card(config)
    dry.open_for_warm_up()
    loop = make_loop(config, dry)
    _CONFIGS[id(loop)] = config
    _run(loop, 50)
    assert counters(fake_lib) == before
    card.close()


# -- the daemon on the comedi backend ---------------------------------------------------------
def test_maglevd_run_on_the_comedi_backend_logs_every_sample_and_no_sim_truth(fake_lib, card_file, daemon_env, tmp_path):
    cfg = yaml.safe_load(open(daemon_env["config"]))
    cfg["hal"] = {"backend": "comedi", "comedi": {"device": card_file("noise 1\n"), "library": fake_lib,
                                                  "ao_subdevice": 2}}
    cfg["controller"] = {"type": "none"}
    path = tmp_path / "comedi.yaml"
    path.write_text(yaml.safe_dump(cfg))
    r = cli(daemon_env, "run", "--config", str(path), "--log", daemon_env["log"], "--duration", "2")
    assert r.returncode == 0, r.stderr
    samples = read_log(daemon_env["log"], "/maglev/sample")
    seqs = [m.seq for m in samples]
    assert seqs == list(range(len(seqs))) and len(seqs) == int(2 * cfg["loop"]["rate_hz"])
    io = read_log(daemon_env["log"], "/card/io")
    assert len(io) == len(seqs) and all(m.errors == 0 for m in io)
    topics = {c.topic for c in summary(daemon_env["log"]).channels.values()}
    assert "/card/io" in topics and "/sim/truth" not in topics
    st, ao = stats(tmp_path)
    assert [ao[(2, k)] for k in range(5)] == [2048] * 5        # closed safe
    assert st["insnlist"] >= len(seqs)


def test_card_test_reports_io_time_with_the_outputs_safe(fake_lib, card_file, daemon_env, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"loop": {"rate_hz": 5000.0}, "hal": {"backend": "comedi", "comedi": {
        "device": card_file(), "library": fake_lib, "ao_subdevice": 2}}}))
    r = cli(daemon_env, "card", "test", "--config", str(cfg), "--seconds", "1")
    assert "5000 cycles at 5000 Hz (1.0 s), outputs at their safe value throughout" in r.stdout, r.stdout + r.stderr
    assert "card I/O" in r.stdout and "rated AI speed 1,250 kS/s; the loop needs 10 x 5000 Hz = 50 kS/s: enough" \
        in r.stdout
    assert r.returncode in (0, 1) and ("the card keeps up" in r.stdout) == (r.returncode == 0)


def test_maglevd_sim_refuses_a_hardware_card(tmp_path):
    r = maglevd("sim", "--config", os.path.join(REPO, "configs", "default.yaml"), "--duration", "0.1", "--out",
                str(tmp_path / "x.mcap"), "--set", "hal.backend=comedi")
    assert r.returncode == 2 and "`maglevd sim` runs the simulated stage" in r.stderr
    assert not (tmp_path / "x.mcap").exists()


# -- opt-in: the kernel's comedi_test driver ---------------------------------------------------
COMEDI_TEST_DEVICE = os.environ.get("MAGLEVD_COMEDI_TEST_DEVICE")


@pytest.mark.skipif(not COMEDI_TEST_DEVICE, reason="opt-in: `sudo modprobe comedi_test` and set "
                    "MAGLEVD_COMEDI_TEST_DEVICE=/dev/comediN (README, \"A Comedi card\")")
def test_the_kernels_comedi_test_driver(tmp_path):
    """comedi_test: 8 AI and 8 AO channels, 16-bit, each AO channel read back on the AI
    channel of the same number.  The coil outputs 0..4 are read back as the current
    monitors; the gap sensors read the flat channels 5..7."""
    overrides = ["hal.backend=comedi", f"hal.comedi.device={COMEDI_TEST_DEVICE}", "hal.adc_bits=16",
                 "hal.dac_bits=16", "hal.comedi.ai_channels=[5,6,7,5,6,0,1,2,3,4]",
                 "hal.comedi.ai_arefs=[ground,ground,ground,ground,ground,ground,ground,ground,ground,ground]"]
    config = load(None, overrides)
    card = make_card(config)
    card.open()
    adc, aux, dac = np.zeros(10, np.int32), np.zeros(3), np.zeros(5, np.int32)
    for k in range(-32768, 32768, 97):
        dac[:] = k
        assert comedi_write_dac(card.device, 0.0, dac) == 0 and comedi_read_adc(card.device, 0.0, adc, aux) == 0
        assert list(adc[5:10]) == [k] * 5
    card.close()
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"loop": {"rate_hz": 5000.0}}))
    sets = [a for o in overrides for a in ("--set", o)]
    r = maglevd("card", "probe", "--config", str(cfg), *sets)
    assert r.returncode == 0 and "driver name: comedi_test" in r.stdout, r.stdout + r.stderr
    r = maglevd("card", "test", "--config", str(cfg), "--seconds", "1", *sets)
    assert "outputs at their safe value throughout" in r.stdout, r.stdout + r.stderr


def test_outputs_on_a_second_card_one_insnlist_per_card_per_cycle(fake_lib, tmp_path):
    """An M-series board has 4 analog outputs, the stage needs 5: hal.comedi.ao_device
    puts the outputs on a second card (a PCI-6733 beside a PCI-6259)."""
    inputs, outputs = tmp_path / "6259.txt", tmp_path / "6733.txt"
    inputs.write_text("board pci-6259\nsubdevice ai 32 65535 -10 10\nsubdevice ao 4 65535 -10 10\n"
                      f"stats {tmp_path / 'in.txt'}\n")
    outputs.write_text(f"board pci-6733\nsubdevice ao 8 65535 -10 10\nstats {tmp_path / 'out.txt'}\n")
    config = comedi_config(fake_lib, str(inputs), f"hal.comedi.ao_device={outputs}", "hal.comedi.ao_subdevice=-1",
                           "hal.dac_bits=16", "controller.type=pid", "safety.enabled=false", "loop.rate_hz=5000")
    card = make_card(config)
    card.open()
    loop = make_loop(config, card)
    _CONFIGS[id(loop)] = config
    rows, status = _run(loop, 200)
    assert np.any(rows[:, loop.layout.dac] != 0)
    card.close()
    read_in = dict(ln.split() for ln in (tmp_path / "in.txt").read_text().splitlines() if not ln.startswith("ao"))
    read_out = (tmp_path / "out.txt").read_text().splitlines()
    assert int(read_in["insnlist"]) == 200 and int(read_in["writes"]) == 0          # the inputs' card: reads only
    out = dict(ln.split() for ln in read_out if not ln.startswith("ao"))
    assert int(out["insnlist"]) == 200 + 3 and int(out["reads"]) == 0              # + safe on open, loop end, close
    assert [ln for ln in read_out if ln.startswith("ao 0 ")][:5] == [f"ao 0 {k} 32768" for k in range(5)]
    r = maglevd("card", "probe", "--set", "hal.backend=comedi", "--set", f"hal.comedi.device={inputs}",
                "--set", f"hal.comedi.ao_device={outputs}", "--set", f"hal.comedi.library={fake_lib}",
                "--set", "hal.dac_bits=16")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "board name: pci-6259" in r.stdout and "board name: pci-6733" in r.stdout
    assert f"outputs on subdevice 0 of {outputs}" in r.stdout


def test_the_example_config_matches_the_cards_it_describes(fake_lib, tmp_path):
    """configs/comedi_example.yaml against fakes shaped like a PCI-6259 and a PCI-6733."""
    inputs, outputs = tmp_path / "6259.txt", tmp_path / "6733.txt"
    inputs.write_text("driver ni_pcimio\nboard pci-6259\nsubdevice ai 32 65535 -10 10 -5 5 -2 2 -1 1 -0.5 0.5 "
                      "-0.2 0.2 -0.1 0.1\nsubdevice ao 4 65535 -10 10 -5 5\nflags 0 2000\n")
    outputs.write_text("driver ni_pcimio\nboard pci-6733\nsubdevice unused 0 0\nsubdevice ao 8 65535 -10 10\n")
    r = maglevd("card", "probe", "--config", os.path.join(REPO, "configs", "comedi_example.yaml"),
                "--set", f"hal.comedi.device={inputs}", "--set", f"hal.comedi.ao_device={outputs}",
                "--set", f"hal.comedi.library={fake_lib}")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "matches the config: ok: inputs on subdevice 0, outputs on subdevice 1 of" in r.stdout
    assert "soft-calibrated card without a calibration file (run comedi_soft_calibrate): uncalibrated" in r.stdout


def test_a_software_calibration_is_applied_both_ways(fake_lib, card_file):
    """NI M-series: comedilib's polynomials (comedi_get_softcal_converter) map raw <->
    volts; here an input offset of 10 mV and an output gain error of +1 %."""
    cal = ("flags 0 2000\nflags 2 2000\n"
           f"softcal 0 0 0.01 {20 / 65536!r} 32768\n"          # inputs: volts = 0.01 + (raw - 32768) * 20/65536
           f"softcal 2 1 2048 {1.01 * 4096 / 20!r} 0\n"        # outputs: raw = 2048 + 1.01 * volts * 4096/20
           "value 0 0 32768\n")
    card = make_card(comedi_config(fake_lib, card_file(cal)))
    card.open()
    assert card.calibration == "inputs: software (comedi_get_softcal_converter); outputs: software " \
                               "(comedi_get_softcal_converter)"
    adc, aux = np.zeros(10, np.int32), np.zeros(3)
    comedi_write_dac(card.device, 0.0, np.array([1000, -1000, 0, 2047, -2048], np.int32))
    assert comedi_read_adc(card.device, 0.0, adc, aux) == 0
    assert adc[0] == round(0.01 / (10 / 32768))                          # 10 mV offset: 33 codes
    assert ao_values(fake_lib) == [2048 + round(1.01 * k) for k in (1000, -1000, 0)] + [4095, 0]   # clipped
    card.close()
    card = make_card(comedi_config(fake_lib, card_file(cal), "hal.comedi.calibration=none"))
    card.open()
    assert card.calibration.startswith("inputs: none")
    comedi_read_adc(card.device, 0.0, adc, aux)
    assert adc[0] == 0
    card.close()


def test_maglevd_run_with_a_missing_card_is_one_line_and_exit_2_before_the_warm_up(fake_lib, daemon_env, tmp_path):
    cfg = yaml.safe_load(open(daemon_env["config"]))
    cfg["hal"] = {"backend": "comedi", "comedi": {"device": str(tmp_path / "comedi7"), "library": fake_lib}}
    path = tmp_path / "missing.yaml"
    path.write_text(yaml.safe_dump(cfg))
    r = cli(daemon_env, "run", "--config", str(path), "--log", daemon_env["log"], "--duration", "1")
    assert r.returncode == 2 and "hal.comedi.device: cannot open" in r.stderr and "Traceback" not in r.stderr
    assert "warming up" not in r.stderr                       # refused before the compile
    assert not os.path.exists(daemon_env["log"])
