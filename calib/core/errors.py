"""The project's own error types.

Every failure a user can cause (bad input, no pattern in the image, an unobservable
focal length) raises a :class:`FocalgridError`; the CLI turns it into one line on
stderr and exit status 2. Anything else escaping is a bug.
"""


class FocalgridError(Exception):
    """Base class of every error focalgrid reports to a user (CLI exit status 2)."""


class InputError(FocalgridError, ValueError):
    """A parameter, file or image that focalgrid cannot work with."""


class PatternNotFoundError(FocalgridError):
    """The image shows no usable pattern (no lines, one family, too few lines)."""


class NotObservableError(FocalgridError):
    """The focal length cannot be determined from this view (e.g. fronto-parallel)."""
