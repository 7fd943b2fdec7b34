"""Property tests (hypothesis): ``--set NAME=VALUE`` for every initialiser and refiner is accepted
only within the parameter's declaration.
"""

from __future__ import annotations

import math

from fuzz_fixtures import FUZZ, count_example
from hypothesis import given
from hypothesis import strategies as st

_VALUES = st.one_of(
    st.text(max_size=12),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**25), 10**25).map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e999", "-1e999", "none", "", "0", "-0", "1_000", " 5 ", "true", "off",
                     "0x10", "1e-400", "9" * 5000, "2.0", "adjoint", "sinkhorn"]),
)


def _plugin_specs():
    from corrkit.registry import registry

    reg = registry()
    return reg.of_kind("initialiser"), reg.of_kind("refiner")


INITS, REFINERS = _plugin_specs()


@FUZZ
@given(init=st.sampled_from(INITS), refiner=st.sampled_from(REFINERS), data=st.data())
def test_parameters_are_accepted_only_within_their_declarations(init, refiner, data):
    from corrkit.cli import route_parameters
    from corrkit.errors import ParameterError

    count_example("parameters")
    names = [p.name for p in refiner.params] + [f"init.{p.name}" for p in init.params] + ["bogus", "init.", "=x"]
    items = data.draw(st.lists(st.tuples(st.sampled_from(names), _VALUES).map(lambda t: f"{t[0]}={t[1]}"),
                               min_size=1, max_size=4))
    try:
        ivals, rvals = route_parameters(items, init, refiner)
        resolved = [(init, init.resolve(ivals)), (refiner, refiner.resolve(rvals))]
    except ParameterError:
        return
    for spec, values in resolved:
        for p in spec.params:
            v = values[p.name]
            if v is None:
                assert p.optional or p.default is None
                continue
            if p.type == "float":
                assert isinstance(v, float) and math.isfinite(v)
            if p.type in ("int", "float"):
                assert (p.low is None or v > p.low or (v == p.low and not p.low_exclusive))
                assert p.high is None or v <= p.high
            if p.type == "choice":
                assert v in p.choices
