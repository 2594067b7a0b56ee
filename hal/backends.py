"""The card backends, by `hal.backend`: the one place a new backend is listed."""
from hal.sim_card import SimCard

BACKENDS = {"sim": SimCard}


def card_class(backend):
    try:
        return BACKENDS[backend]
    except KeyError:
        raise ValueError(f"hal.backend: unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}") from None


def make_card(config):
    """The configured card, not yet opened."""
    return card_class(config["hal"]["backend"]).from_config(config)
