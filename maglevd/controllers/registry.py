"""The configured controller's kernel (controllers.table), and the gain and
state arrays a controller runs on, filled from the validated config."""
import math

import numpy as np

from hal.stage_names import DOF_NAMES
from maglevd.controllers.layout import COMMON_GAINS
from maglevd.controllers.schema import RATE_WHERE_NULL
from maglevd.controllers.table import CONTROLLERS, index_of


def controller_entry(config):
    """The table row (controllers.table.Controller) the config selects."""
    return CONTROLLERS[index_of(config["controller"])]


def controller_module(config):
    return controller_entry(config).module


def has_common_state(module):
    """True when the module's gains and state start with the common fields (controllers.layout)."""
    return module.GAINS.fields[:len(COMMON_GAINS.fields)] == COMMON_GAINS.fields


def reference_rates(config, module=None):
    """Per DOF the reference's rate (m/s, rad/s; 0: a step): controller.reference_rate,
    and where that is null the controller module's own (its REFERENCE_RATE), else
    schema.RATE_WHERE_NULL.  module None: the configured controller's."""
    own = dict(RATE_WHERE_NULL, **getattr(module or controller_module(config), "REFERENCE_RATE", {}))
    rates = config["controller"]["reference_rate"]
    return [rates[n] if rates[n] is not None else own[n] for n in DOF_NAMES]


def reference_accelerations(config, module=None, entry=None):
    """Per DOF the share of a ramp spent accelerating: controller.reference_acceleration,
    and where that is null the controller's own (its table row's), else 0.  The
    controller by its module or its table row; neither: the configured one."""
    if entry is None:
        entry = controller_entry(config) if module is None else \
            next(c for c in CONTROLLERS if c.module_name == module.__name__)
    own = entry.reference_acceleration or {}
    shares = config["controller"]["reference_acceleration"]
    return [shares[n] if shares[n] is not None else own.get(n, 0.0) for n in DOF_NAMES]


def _fill_common(config, gains, module):
    c = config["controller"]
    g = lambda name: gains[COMMON_GAINS.slice(name)]   # noqa: E731
    g("dt")[:] = 1.0 / config["loop"]["rate_hz"]
    g("vel_w")[:] = 2 * math.pi * c["velocity_filter"]["frequency_hz"]
    g("vel_zeta")[:] = c["velocity_filter"]["damping"]
    cl = c["current_loop"]
    wc = 2 * math.pi * cl["bandwidth_hz"]
    r, ind, k_a = np.array(cl["coil_resistance"]), np.array(cl["coil_inductance"]), cl["amplifier_gain"]
    g("cur_kp")[:] = ind * wc / k_a            # the PI zero cancels the coil pole R/L
    g("cur_ki")[:] = r * wc / k_a
    g("cur_ff")[:] = r / k_a
    g("v_clamp")[:] = cl["clamp_v"]
    g("i_max")[:] = cl["current_limit"]
    g("ref")[:] = [c["reference"][n] for n in DOF_NAMES]
    g("ref_rate")[:] = reference_rates(config, module)
    g("ref_sync")[:] = 1.0 if c["reference_coordinated"] else 0.0
    g("ref_accel")[:] = reference_accelerations(config, module)
    g("ref_decel")[:] = c["reference_deceleration"]
    if c["rates"] == "observer":
        from maglevd.controllers.rate_observer import MASS_SCALED_DOFS, observer_gains, startup_gains
        o = c["observer"]
        design = (o["accel_per_pose"], o["accel_per_u"], o["pose_noise"], o["bandwidth_hz"], o["bias_hz"],
                  1.0 / config["loop"]["rate_hz"])
        ad, bd, gain = observer_gains(*design)
        g("obs_noise_z")[:], g("obs_p0_z")[:] = startup_gains(*design, o["initial_load_std"])
        g("rates")[:] = 1.0
        if o["load_feedforward"]:            # the vertical DOFs, which carry the static load
            g("obs_ff")[2:5] = [1.0 / b for b in o["accel_per_u"][2:5]]
        g("obs_ad")[:], g("obs_bd")[:], g("obs_l")[:] = ad.ravel(), bd.ravel(), gain.ravel()
        for d in MASS_SCALED_DOFS:
            g("obs_mass")[d] = 1.0 if o["mass_from_load"] else 0.0
    if c["allocation"]["enabled"]:
        g("alloc_w")[:] = c["allocation"]["weights"]
    exc = c["excitation"]
    dof = -1 if exc["dof"] == "none" else DOF_NAMES.index(exc["dof"])
    g("exc")[:] = (dof, 1 if exc["kind"] == "chirp" else 2, exc["amplitude"], exc["f0_hz"], exc["f1_hz"],
                   exc["start"], exc["duration"])


def make_arrays(config, module):
    """(gains, state) for the controller module, from the validated config."""
    gains = np.zeros(module.GAINS.size)
    if has_common_state(module):
        _fill_common(config, gains, module)
    module.fill_gains(config, gains)
    state = np.zeros(module.STATE.size)
    if hasattr(module, "init_state"):
        module.init_state(gains, state)
    return gains, state
