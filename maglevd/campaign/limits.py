"""A campaign's `spec:` lines: `metric op value` limits, pass/fail per run, and the yield.

    settling_5pct_s.Z <= 0.05        metric names are the result columns (maglevd.campaign.run_one)
    rest_rms_voltage_V.IA <= 0.5
    fault == none

A metric that is NaN (a transient that never settled) fails a numeric limit.
The yield's interval is Clopper-Pearson (exact binomial), scipy.stats.binomtest.
"""
import math
import operator
import re
from dataclasses import dataclass

from maglevd.config.loader import ConfigError

OPS = {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt, "==": operator.eq,
       "!=": operator.ne}
_LINE = re.compile(r"^\s*([A-Za-z_][\w.\[\]]*)\s*(<=|>=|==|!=|<|>)\s*(\S+)\s*$")


@dataclass(frozen=True)
class Limit:
    metric: str
    op: str
    value: object
    text: str

    def passes(self, row):
        """Whether a result row (a dict of columns) meets this limit."""
        v = row.get(self.metric)
        if isinstance(self.value, str):
            return OPS[self.op](str(v if v not in (None, "") else "none"), self.value)
        if v is None or isinstance(v, str) or (isinstance(v, float) and math.isnan(v)):
            return False
        return OPS[self.op](v, self.value)

    def violation(self, row):
        """How far past the limit a numeric metric is (<= 0: within it; inf: NaN)."""
        v = row.get(self.metric)
        if isinstance(self.value, str):
            return 0.0 if self.passes(row) else 1.0
        if v is None or isinstance(v, str) or (isinstance(v, float) and math.isnan(v)):
            return math.inf
        return (v - self.value) if self.op in ("<=", "<") else (self.value - v) if self.op in (">=", ">") \
            else (0.0 if self.passes(row) else abs(v - self.value))


def meets(limits, row):
    """Whether a result row meets every limit."""
    return all(lim.passes(row) for lim in limits)


def parse_limits(lines):
    if not isinstance(lines, list):
        raise ConfigError(f"spec: expected a list of 'metric op value' lines, got {lines!r}")
    out = []
    for i, line in enumerate(lines):
        m = _LINE.match(str(line))
        if not m:
            raise ConfigError(f"spec[{i}]: {line!r}: expected 'metric op value', e.g. 'settling_5pct_s.Z <= 0.05'")
        metric, op, raw = m.groups()
        try:
            value = float(raw)
        except ValueError:
            if op not in ("==", "!="):
                raise ConfigError(f"spec[{i}]: {line!r}: {op} needs a number") from None
            value = raw
        out.append(Limit(metric, op, value, str(line).strip()))
    return out


def yield_interval(passed, total, confidence=0.95):
    """(fraction, low, high): the yield and its Clopper-Pearson interval."""
    from scipy.stats import binomtest
    if total == 0:
        return math.nan, math.nan, math.nan
    ci = binomtest(passed, total).proportion_ci(confidence_level=confidence, method="exact")
    return passed / total, float(ci.low), float(ci.high)
