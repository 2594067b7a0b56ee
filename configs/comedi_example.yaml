# maglevd on a real stage through Comedi: a typical National Instruments wiring.
#
#   /dev/comedi0  NI PCI-6259 (M-series, driver ni_pcimio): the 10 inputs, 16-bit, +-10 V
#   /dev/comedi1  NI PCI-6733 (driver ni_pcimio): the 5 coil amplifier inputs, 16-bit, +-10 V
#                 (an M-series board has only 4 analog outputs; the stage needs 5)
#
# Before the first run, in this order (README, "A Comedi card"):
#   1. maglevd card probe --config configs/comedi_example.yaml
#        what the cards offer, and "matches the config: ok"; fix what it names otherwise
#   2. maglevd card test --config configs/comedi_example.yaml --seconds 10
#        with the coil amplifiers DISCONNECTED: the loop at 20 kHz, outputs held at 0 V,
#        the I/O time per cycle and whether the cards keep up
#   3. maglevd run --config configs/comedi_example.yaml --duration 5
#        still open loop (controller none below): check every gap reading in the log
#        (`maglevd report`, PlotJuggler) against a feeler gauge before closing the loop
#   4. controller.type: pid with gains well below configs/default.yaml's, the safety
#        monitor on (it is, by default), a hand on the emergency stop
#
# Permissions: /dev/comedi* belong to the group `iocard` (Debian's udev rule
# /lib/udev/rules.d/90-comedi.rules); `sudo usermod -aG iocard $USER`, log in again.
# Every key and its default: `maglevd config --config configs/comedi_example.yaml`.
loop:
  rate_hz: 20000

controller:
  type: none            # open loop until the readings are checked (step 3); then pid, then adaptive

hal:
  backend: comedi
  adc_bits: 16          # the PCI-6259's converter (the card is checked: a mismatch refuses to start)
  adc_range_v: 10.0     # +-10 V input range
  dac_bits: 16          # the PCI-6733's
  dac_range_v: 10.0
  # your sensors' calibration: the volts each gap sensor reads at the nominal 1 mm gap, and
  # metres per volt; the current monitors' amperes per volt (your amplifiers' data sheet)
  adc_zero_v: [1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  adc_scale: [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0, 1.0, 1.0, 1.0, 1.0]
  comedi:
    device: /dev/comedi0
    ao_device: /dev/comedi1           # leave out (or "") when one card has all 5 outputs
    library: libcomedi.so.0           # Debian's libcomedi0
    ai_subdevice: 0                   # -1 finds the first analog-input subdevice
    ao_subdevice: 1                   # on ao_device; the PCI-6733's analog outputs
    # which screw terminal each signal is on.  Differential inputs on an M-series board
    # are channels 0-7 and 16-23 (AI 0 pairs with AI 8, AI 16 with AI 24).
    #            gap1 gap2 gap3 gap4 gap5 i_I1 i_I2 i_IA i_IC i_ID    (hal.adc_names)
    ai_channels: [0,   1,   2,   3,   4,   5,   6,   7,   16,  17]
    ai_ranges:   [-1,  -1,  -1,  -1,  -1,  -1,  -1,  -1,  -1,  -1]    # -1: the card's +-adc_range_v range
    ai_arefs:    [diff, diff, diff, diff, diff, diff, diff, diff, diff, diff]
    #            I1  I2  IA  IC  ID                                   (hal.dac_names)
    ao_channels: [0,  1,  2,  3,  4]
    ao_ranges:   [-1, -1, -1, -1, -1]
    ao_arefs:    [ground, ground, ground, ground, ground]
    output_timing: next_sample        # one insnlist per card per cycle; outputs latched one period later
    calibration: auto                 # the PCI-6259 is software calibrated: run `comedi_soft_calibrate -f /dev/comedi0` once

safety:
  enabled: true

log:
  rotate_mb: 500
