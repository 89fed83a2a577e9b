"""Vehicle files (issue 9 item 9): strict validation with messages that name the file, the key
and what is expected; the bundled presets load and keep their sources."""

from __future__ import annotations

import math

import pytest

import tot_closedform as tc
from tot_closedform import InvalidFileError, YawModel, load_vehicle, vehicle_names

HYDRO = """
name = "test"
source = "made up for a test"

[model]
Iz = 4.0548
N_rdot = -9.106467326935554
N_r = -18.724551962305842
N_rr = -3.5488438847616495
u_max = 30.0
u_min = -30.0
"""

REDUCED = """
[model]
a = -0.27
b = -1.42
alpha = 13.16
u_max = 30.0
u_min = -30.0
"""


def _write(tmp_path, text, name="v.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _error(tmp_path, text) -> InvalidFileError:
    p = _write(tmp_path, text)
    with pytest.raises(InvalidFileError) as exc:
        YawModel.from_toml(p)
    assert str(p) in str(exc.value), "every message names the file"
    assert exc.value.source == str(p)
    with pytest.raises(InvalidFileError):  # load_vehicle by path: the same
        load_vehicle(p)
    return exc.value


def test_valid_files_load(tmp_path):
    m = YawModel.from_toml(_write(tmp_path, HYDRO))
    assert m.name == "test" and m.alpha == pytest.approx(13.1612673, rel=1e-7)
    r = YawModel.from_toml(_write(tmp_path, REDUCED, "reduced.toml"))
    assert (r.a, r.b, r.alpha) == pytest.approx((-0.27, -1.42, 13.16), rel=1e-15)
    assert r.name == "reduced"  # the file's stem when the file has no name


@pytest.mark.parametrize("text,key,expect", [
    (HYDRO.replace("u_max = 30.0", "u_mx = 10"), "u_mx", ["unknown key 'u_mx'", "u_max"]),
    (REDUCED.replace("alpha = 13.16", "aplha = 13.16"), "aplha",
     ["unknown key 'aplha'", "did you mean 'alpha'", "a, b, alpha"]),
    (HYDRO.replace('name = "test"', 'name = "test"\ncolour = "red"'), "colour",
     ["unknown key 'colour' in the top level"]),
])
def test_unknown_keys_are_errors(tmp_path, text, key, expect):
    err = _error(tmp_path, text)
    assert err.name == key
    for e in expect:
        assert e in str(err)


def test_both_parameter_sets_are_an_error(tmp_path):
    err = _error(tmp_path, HYDRO.replace("u_max = 30.0", "u_max = 30.0\na = -0.27"))
    assert "both parameter sets" in str(err) and "a" in str(err) and "Iz" in str(err)


@pytest.mark.parametrize("value", ["true", '"30"', "[30]", "nan", "inf"])
def test_values_that_are_not_finite_numbers_are_errors(tmp_path, value):
    err = _error(tmp_path, HYDRO.replace("u_max = 30.0", f"u_max = {value}"))
    assert err.name == "u_max" and "u_max" in str(err) and "N m" in str(err)


def test_missing_keys_are_named(tmp_path):
    err = _error(tmp_path, HYDRO.replace("N_rr = -3.5488438847616495\n", ""))
    msg = str(err)
    assert "[model] is missing N_rr" in msg
    assert "hydrodynamic model needs Iz, N_rdot, N_r, N_rr, u_max, u_min" in msg
    assert "is not allowed" not in msg  # (not worded as if a value were wrong)
    err = _error(tmp_path, REDUCED.replace("u_max = 30.0\n", "").replace("u_min = -30.0\n", ""))
    assert "[model] is missing u_max, u_min" in str(err) and "reduced" in str(err)


@pytest.mark.parametrize("text", ["model = 5\n", 'model = "paper"\n', "model = [1, 2]\n",
                                  "name = 'x'\n"])
def test_model_that_is_not_a_table_is_a_clean_error(tmp_path, text):
    err = _error(tmp_path, text)
    assert err.name == "model" and "table" in str(err)


def test_invalid_toml_and_invalid_values_name_the_file(tmp_path):
    err = _error(tmp_path, "[model\nIz = 1")
    assert "valid TOML" in str(err)
    # anti-damping beyond the bound: b = 5/13.16, b^2/(4|a|) = 0.54 > c_max = 2.28 is fine,
    # b = 50/13.16 gives 53.5 > 2.28: the brake cannot stop every rate
    err = _error(tmp_path, HYDRO.replace("N_r = -18.724551962305842", "N_r = 50.0"))
    assert err.name == "b = N_r/alpha" and "b^2/(4|a|)" in str(err)
    YawModel.from_toml(_write(tmp_path, HYDRO.replace("N_r = -18.724551962305842",
                                                      "N_r = 5.0")))
    err = _error(tmp_path, REDUCED.replace("alpha = 13.16", "alpha = 1e-160"))
    assert isinstance(err, InvalidFileError) and "c_max" in str(err)


def test_mapping_without_a_file():
    with pytest.raises(InvalidFileError, match="unknown key 'u_mx'"):
        YawModel.from_mapping({"model": {"a": -1.0, "b": -1.0, "alpha": 1.0, "u_max": 1.0,
                                         "u_min": -1.0, "u_mx": 2.0}})
    m = YawModel.from_mapping({"model": {"a": -1.0, "b": -1.0, "alpha": 1.0, "u_max": 1.0,
                                         "u_min": -1.0}}, default_name="m")
    assert m.name == "m" and m.terminal_rate_max == pytest.approx((math.sqrt(5) - 1) / 2)


def test_bundled_presets_load_with_their_sources():
    import tomllib

    assert set(vehicle_names()) >= {"paper", "remus100_prestero", "remus100_fossen"}
    for name in vehicle_names():
        m = load_vehicle(name)
        assert m.name == name
        with open(tc.model.VEHICLE_DIR / f"{name}.toml", "rb") as fh:
            data = tomllib.load(fh)
        assert len(data["source"]) > 40  # the preset's provenance stays next to its numbers
        assert "DESIGN" not in data["source"]  # (nothing points outside the repository)
    with pytest.raises(tc.InvalidParameterError, match="one of"):
        load_vehicle("no_such_vehicle")
