"""The package: version, layout, exceptions (hierarchy, detail, pickling)."""

from __future__ import annotations

import pathlib
import pickle
import re

import pytest

import vsa


def test_version_is_the_crate_version() -> None:
    cargo = pathlib.Path(__file__).parents[3] / "Cargo.toml"
    m = re.search(r'^\[workspace\.package\][^\[]*?^version = "([^"]+)"', cargo.read_text(), re.M | re.S)
    assert m is not None
    assert vsa.__version__ == m.group(1)


def test_the_native_module_is_private_and_typed() -> None:
    import vsa._vsa as native

    assert native.lqr is vsa.lqr
    root = pathlib.Path(vsa.__file__).parent
    assert (root / "py.typed").exists()
    assert (root / "_vsa.pyi").exists()


@pytest.mark.parametrize(
    ("name", "builtin"),
    [
        ("ConfigError", ValueError),
        ("ProtocolError", None),
        ("TimeoutError", TimeoutError),
        ("LimitError", ValueError),
        ("DisconnectedError", ConnectionError),
        ("UnsupportedError", None),
        ("DivergedError", ArithmeticError),
        ("ConvergenceError", ArithmeticError),
    ],
)
def test_one_base_and_a_subclass_per_kind(name: str, builtin) -> None:
    cls = getattr(vsa, name)
    assert issubclass(cls, vsa.VsaError)
    if builtin is not None:
        assert issubclass(cls, builtin)


def test_errors_carry_the_detail_through_pickle() -> None:
    with pytest.raises(vsa.ConfigError) as info:
        vsa.lqr([[0, 1]], [[0], [1]], [[1, 0], [0, 1]], [[1]])
    e = pickle.loads(pickle.dumps(info.value))
    assert type(e) is vsa.ConfigError
    assert (e.kind, e.field, str(e)) == ("config", "A", str(info.value))
