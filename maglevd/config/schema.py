"""Every configuration key maglevd accepts, gathered from the packages that own them.

The schema is data: nested dicts whose leaves are ``Param`` (config/param.py).
Each package defines the sections it reads in its own ``schema.py`` as
``SECTIONS``; this module only puts them in order.  SI units unless the key
says otherwise (``rate_hz``, ``range_v``).

    loop, kinematics                    maglevd/rt/schema.py
    controller                          maglevd/controllers/schema.py
    hal                                 hal/schema.py
    plant, scenario, sim                sim_plant/schema.py
    safety                              maglevd/safety/schema.py
    log                                 maglevd/log/schema.py
    daemon                              maglevd/daemon/schema.py
    foxglove, telemetry                 maglevd/net/schema.py
"""
from hal.schema import SECTIONS as _HAL
from maglevd.config.param import Param
from maglevd.controllers.schema import RELATIONS as _CONTROLLER_RELATIONS
from maglevd.controllers.schema import SECTIONS as _CONTROLLERS
from maglevd.daemon.schema import SECTIONS as _DAEMON
from maglevd.log.schema import SECTIONS as _LOG
from maglevd.net.schema import SECTIONS as _NET
from maglevd.rt.schema import SECTIONS as _RT
from maglevd.safety.schema import SECTIONS as _SAFETY
from sim_plant.schema import SECTIONS as _SIM_PLANT

__all__ = ["RELATIONS", "SCHEMA", "Param"]

# the order `maglevd config` prints the sections in
ORDER = ("loop", "controller", "kinematics", "hal", "plant", "safety", "scenario", "sim", "log", "daemon",
         "foxglove", "telemetry")


def _gather(*owners):
    sections = {}
    for owner in owners:
        for name, section in owner.items():
            if name in sections:
                raise ImportError(f"config section {name!r} is defined by two owners")
            sections[name] = section
    if set(sections) != set(ORDER):
        raise ImportError(f"config sections {sorted(set(sections) ^ set(ORDER))} are not both owned and ordered")
    return {name: sections[name] for name in ORDER}


SCHEMA = _gather(_RT, _CONTROLLERS, _HAL, _SIM_PLANT, _SAFETY, _LOG, _DAEMON, _NET)

# checks across keys (a section's own schema.py defines them as RELATIONS)
RELATIONS = _CONTROLLER_RELATIONS
