"""Parameter files, presets, --set overrides and validation."""

from __future__ import annotations

import pytest

from shimmylab import InputError, load_source, preset_names
from shimmylab.models import Xiao2025Parameters

# Table 1 of the paper, transcribed independently of the preset file.
TABLE1 = dict(m=15, R=0.1, delta=0.157, zeta=0.5, H=1, H1=0.3, Lg=0.5, d=0.1, L=0.07,
              Lcg=0.01, I=1, Ks=130600, Cs=0.012, Ktheta=5400, Ctheta=0.022, K1=99000,
              C1=0.01, KDelta=112000, CDelta=200, Kphi=1, Cphi=0.9, sigma=0.22, Csh=100)
TABLE2 = dict(m=0.5, R=0.05, delta=0.157, zeta=0.5, H=0.31, Lg=0.18, d=0.2, I=1.56e-4,
              Ks=2.71e5, Cs=6.6, Ktheta=1.03e5, Ctheta=2.5, KDelta=12000, CDelta=100,
              Kphi=700, Cphi=0.8)
SEED_NAMES = "m R delta zeta H H1 Lg d L Lcg I Ks Cs Ktheta Ctheta K1 C1 KDelta CDelta " \
             "Kphi Cphi sigma Csh".split()


def test_parameter_names_are_the_papers():
    assert Xiao2025Parameters.names() == [*SEED_NAMES, "E", "G", "Fmax", "Cq", "Tc", "b"]
    # H (the landing-gear height) is not in eqs. 1-10: optional, kept in the presets
    assert Xiao2025Parameters.required_names() == [n for n in SEED_NAMES if n != "H"]
    assert not Xiao2025Parameters.used("H")
    assert all(Xiao2025Parameters.used(n) for n in SEED_NAMES if n != "H")


def test_presets_ship():
    assert {"xiao2025-table1", "xiao2025-table2"} <= set(preset_names())


def test_table1_preset_is_verbatim(table1):
    assert table1.values() == pytest.approx(TABLE1, rel=0, abs=0)
    assert table1.assumed == {}
    assert table1.options == {"tire": "point", "geometry": "exact", "force": "linear",
                              "damper": "linear", "strut": "geometry"}


def test_table2_preset_is_verbatim_and_marks_assumptions():
    gear = load_source("xiao2025-table2")
    values = gear.values()
    for name, value in TABLE2.items():
        assert values[name] == value, name
    missing = set(SEED_NAMES) - set(TABLE2)
    assert missing == {"L", "Lcg", "sigma", "Csh", "H1", "K1", "C1"}
    assert set(gear.assumed) == missing
    assert all(reason for reason in gear.assumed.values())


def test_set_overrides(table1):
    gear = load_source("xiao2025-table1", sets=["Csh=50", "m=1e1"])
    assert gear.values()["Csh"] == 50.0
    assert gear.values()["m"] == 10.0
    assert gear.overrides == {"Csh": 50.0, "m": 10.0}


def test_toml_file(tmp_path):
    body = "\n".join(f"{k} = {float(v)!r}" for k, v in TABLE1.items())
    path = tmp_path / "gear.toml"
    path.write_text(f'model = "xiao2025"\n[options]\ntire = "stretched-string"\n'
                    f'[parameters]\n{body}\n')
    gear = load_source(str(path))
    assert gear.values() == TABLE1
    assert gear.options["tire"] == "stretched-string"


@pytest.mark.parametrize("sets, fragment", [
    (["Kss=1"], "unknown parameter 'Kss' (did you mean 'Ks'?)"),
    (["m=abc"], "sets m: 'abc' is not a number"),
    (["m=nan"], "sets m: must be a finite number"),
    (["m=inf"], "sets m: must be a finite number"),
    (["m=-1"], "parameter 'm'"),
    (["I=0"], "parameter 'I'"),
    (["sigma=0"], "parameter 'sigma'"),
    (["KDelta=-5"], "parameter 'KDelta'"),
    (["E=2e11"], "E and G must be given together"),
    (["Lcg=0.5"], "must exceed m*Lcg^2"),
    (["m"], "expected NAME=VALUE"),
])
def test_bad_values(sets, fragment):
    with pytest.raises(InputError) as info:
        load_source("xiao2025-table1", sets=sets)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_files(tmp_path):
    cases = {
        "bad.toml": ("model = \n", "malformed TOML"),
        "nomodel.toml": ("[parameters]\nm = 1.0\n", "missing key 'model'"),
        "unknown.toml": ('model = "xiao2024"\n[parameters]\n', "unknown model 'xiao2024'"),
        "missing.toml": ('model = "xiao2025"\n[parameters]\nm = 1.0\n',
                         "missing required parameter 'R'"),
        "string.toml": ('model = "xiao2025"\n[parameters]\n' +
                        "\n".join(f"{k} = {v!r}" for k, v in {**TABLE1, "m": "15"}.items()),
                        "parameter 'm' = '15' is not a number"),
    }
    for name, (text, fragment) in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(InputError) as info:
            load_source(str(path))
        assert fragment in str(info.value), name
        assert name in str(info.value), name
    with pytest.raises(InputError, match="no such file"):
        load_source(str(tmp_path / "absent.toml"))
    with pytest.raises(InputError, match="unknown preset"):
        load_source("xiao2025-table3")


def test_with_values_validates(table1):
    assert table1.with_values(Csh=10.0).values()["Csh"] == 10.0
    with pytest.raises(InputError):
        table1.with_values(m=-1.0)


def test_batch_arrays_one_shape_scalars_broadcast():
    """The one rule of the batch routes (ParameterSet.validate_batch, linear.batch)."""
    import numpy as np
    import pandas as pd

    from shimmylab.models.parameters import batch_arrays

    arrays, shape = batch_arrays({"a": pd.Series([1, 2, 3]), "b": 4, "c": np.zeros(3)},
                                 where="values")
    assert shape == (3,) and arrays["b"].shape == () and arrays["a"].dtype == float
    assert list(arrays["a"]) == [1.0, 2.0, 3.0] and float(arrays["b"]) == 4.0
    assert batch_arrays({"a": 1.5}, where="values")[1] == ()
    for bad in (True, [1 + 2j, 3], b"1", ["1", "2"], None, {"x": 1}):
        with pytest.raises(InputError, match=r"^values: a must be a number or an array of "
                                             r"numbers of one shape \(got "):
            batch_arrays({"a": bad}, where="values")
    # one parameter named per shape, in the order given
    with pytest.raises(InputError) as exc:
        batch_arrays({"a": np.ones(2), "b": np.ones(2), "c": np.ones((1, 2))}, where="design")
    assert str(exc.value) == ("design: a has shape (2,), c has shape (1, 2): the arrays must "
                              "have one shape (or be scalars)")
