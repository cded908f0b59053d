"""Strict JSON summaries: undefined values are null with a reason, never NaN."""

import math

import numpy as np
import pytest

from fe2dem.strict_json import Undefined, dumps, loads, ratio


def test_undefined_keeps_its_reason_through_arithmetic_and_format():
    u = Undefined("T0 = 0: no thermal load")
    assert math.isnan(u) and (100 * u).reason == u.reason and (u / 2).reason == u.reason
    assert f"{u:.2e}" == "undefined"


def test_ratio():
    assert ratio(1.0, 4.0, "why") == 0.25 and type(ratio(1.0, 4.0, "why")) is float
    assert ratio(1.0, 0.0, "zero load").reason == "zero load"
    assert ratio(0.0, 0.0, "zero load").reason == "zero load"


def test_dumps_writes_null_with_reasons_and_parses_strictly(capsys):
    data = {"a": Undefined("no load"), "b": [1.0, np.float64(np.nan)], "n": np.int64(3),
            "c": {"x": np.inf, "ok": np.array([1.0, 2.0])}}
    s = loads(dumps(data))
    assert s["a"] is None and s["undefined"]["a"] == "no load"
    assert s["b"] == [1.0, None] and "not a finite number (nan)" in s["undefined"]["b[1]"]
    assert s["c"]["x"] is None and "inf" in s["c"]["undefined"]["x"]
    assert s["n"] == 3 and s["c"]["ok"] == [1.0, 2.0]
    err = capsys.readouterr().err
    assert "b[1]" in err and "c.x" in err and ".a" not in err    # explained values: no warning


def test_loads_refuses_nan():
    with pytest.raises(ValueError, match="NaN"):
        loads('{"a": NaN}')
    with pytest.raises(TypeError, match="object"):
        dumps({"a": object()})
