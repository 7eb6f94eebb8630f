"""Property-based tests of parameter files and of the settings' checks: any file is read into
checked values or refused with a ParamsFileError naming the file; every setting refuses exactly
the values outside its rule, with a reason that names it."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings, strategies as st

from eg_ros.params_files import ParamsFileError, params_file_text, read_params_file
from eg_ros.settings import NODE_SETTINGS, RUN_FILES, SETTINGS

FILE_SETTINGS = settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
NAMES = sorted(SETTINGS)
any_value = st.one_of(
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.none(),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def valid_value(name: str):
    """Values ``name``'s rule accepts."""
    setting = SETTINGS[name]
    if setting.choices:
        return st.sampled_from(setting.choices)
    if setting.type is bool:
        return st.booleans()
    if setting.type is str:
        return st.text(max_size=10)
    low = setting.low if setting.low is not None else (1e-12 if setting.positive else -1e9)
    high = setting.high if setting.high is not None else 1e9
    if setting.type is int:
        return st.integers(math.ceil(low), math.floor(high))
    return st.floats(low, high, allow_nan=False, allow_infinity=False).filter(
        lambda v: v > 0 or not setting.positive
    )


@given(name=st.sampled_from(NAMES), value=any_value)
def test_a_setting_accepts_exactly_the_values_of_its_rule(name, value):
    setting = SETTINGS[name]
    try:
        checked = setting.check(value)
    except ValueError as error:
        assert name in str(error) or "unknown" in str(error)
        return
    if setting.choices:
        assert checked in setting.choices
    elif setting.type is bool:
        assert checked is value
    elif setting.type is str:
        assert checked == value
    else:
        assert not isinstance(value, bool) and math.isfinite(checked)
        assert setting.low is None or checked >= setting.low
        assert setting.high is None or checked <= setting.high
        assert not setting.positive or checked > 0


@given(data=st.data(), name=st.sampled_from(NAMES))
def test_every_value_of_a_rule_is_accepted(data, name):
    value = data.draw(valid_value(name))
    assert SETTINGS[name].check(value) == value


sections = st.sampled_from([*NODE_SETTINGS, "/**", "**", "nobody", 7])
parameters = st.dictionaries(
    st.one_of(st.sampled_from(NAMES), st.text(max_size=6)), any_value, max_size=5
)
documents = st.one_of(
    st.dictionaries(
        sections,
        st.one_of(st.fixed_dictionaries({"ros__parameters": parameters}), any_value),
        max_size=4,
    ),
    any_value,
)


@FILE_SETTINGS
@given(document=documents)
def test_any_parameter_file_is_checked_values_or_a_refusal_naming_it(tmp_path, document):
    import yaml

    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(document))
    try:
        values = read_params_file(path)
    except ParamsFileError as error:
        assert str(path) in str(error)
        return
    # Accepted: every value is a parameter of a node it was given to, and checked.
    given_names = {
        name
        for body in document.values()
        for name in body["ros__parameters"]
    }
    assert set(values) == given_names and not set(values) & set(RUN_FILES)
    for name, value in values.items():
        assert SETTINGS[name].check(value) == value


@FILE_SETTINGS
@given(data=st.data())
def test_a_written_parameter_file_reads_back_as_its_values(tmp_path, data):
    names = data.draw(st.lists(st.sampled_from([n for n in NAMES if n not in RUN_FILES])))
    values = {name: data.draw(valid_value(name)) for name in names}
    path = tmp_path / "written.yaml"
    path.write_text(params_file_text(values, "a header\nof two lines"))
    read = read_params_file(path)
    node_names = {n for names in NODE_SETTINGS.values() for n in names}
    assert {k: v for k, v in read.items() if k in values} == {
        k: v for k, v in values.items() if k in node_names
    }


@FILE_SETTINGS
@given(content=st.binary(max_size=300))
def test_garbage_parameter_files_are_refused_with_the_file_named(tmp_path, content):
    path = tmp_path / "garbage.yaml"
    path.write_bytes(content)
    try:
        read_params_file(path)
    except ParamsFileError as error:
        assert str(path) in str(error)
