"""calib/core/errors.py: every error a user can cause is a FocalgridError (the
command line's exit status 2); InputError is also a ValueError, so callers that
catch ValueError keep working; the two the pipeline raises are not ValueErrors
(a caller may tell bad input from an unreadable view)."""

from __future__ import annotations

import pytest

from focalgrid.calib import core
from focalgrid.calib.core.errors import (
    FocalgridError,
    InputError,
    NotObservableError,
    PatternNotFoundError,
)

ERRORS = (InputError, PatternNotFoundError, NotObservableError)


def test_the_hierarchy():
    assert issubclass(FocalgridError, Exception)
    assert not issubclass(FocalgridError, ValueError)
    for cls in ERRORS:
        assert issubclass(cls, FocalgridError), cls
    assert issubclass(InputError, ValueError)
    assert not issubclass(PatternNotFoundError, ValueError)
    assert not issubclass(NotObservableError, ValueError)
    # three distinct kinds: none is another's subclass
    for a in ERRORS:
        for b in ERRORS:
            assert a is b or not issubclass(a, b), (a, b)


@pytest.mark.parametrize("cls", ERRORS)
def test_each_is_caught_as_a_focalgrid_error_with_its_message(cls):
    with pytest.raises(FocalgridError, match=r"^one line$") as info:
        raise cls("one line")
    assert type(info.value) is cls and str(info.value) == "one line"


def test_an_input_error_is_caught_by_value_error_handlers():
    try:
        raise InputError("bad")
    except ValueError as exc:
        assert isinstance(exc, FocalgridError)
    else:  # pragma: no cover
        pytest.fail("InputError escaped a ValueError handler")


def test_the_door_and_the_package_export_the_same_classes():
    import focalgrid.calib as calib

    for cls in (FocalgridError, *ERRORS):
        assert getattr(core, cls.__name__) is cls
        assert getattr(calib, cls.__name__) is cls, cls.__name__
