"""The card backends, by `hal.backend`: the one place a new backend is listed.

Each is imported when first used, so reading a config needs no numba."""
import importlib

BACKENDS = {"sim": "hal.sim_card.SimCard", "comedi": "hal.comedi_card.ComediCard"}


def card_class(backend):
    try:
        path = BACKENDS[backend]
    except KeyError:
        raise ValueError(f"hal.backend: unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}") from None
    module, name = path.rsplit(".", 1)
    return getattr(importlib.import_module(module), name)


def make_card(config):
    """The configured card, not yet opened."""
    return card_class(config["hal"]["backend"]).from_config(config)
