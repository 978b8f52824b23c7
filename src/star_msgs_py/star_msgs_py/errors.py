"""Typed errors raised by the contract's codecs; all are ``ValueError`` so callers can catch one type."""


class ContractError(ValueError):
    """A message or array does not satisfy the interface contract."""


class EncodingError(ContractError):
    """Unsupported or inconsistent pixel encoding."""


class ShapeError(ContractError):
    """An array or message has the wrong size, shape, step or layout."""


class NonFiniteError(ContractError):
    """A numeric field holds NaN or infinity."""


class MissingNameError(ContractError):
    """A named vector lacks names the caller asked for."""


class FieldError(ContractError):
    """A PointCloud2 lacks a field, or a field has the wrong type or offset."""


def require_finite(array, what: str) -> None:
    """Raise :class:`NonFiniteError` naming ``what`` and the first bad indices if NaN/inf is present."""
    import numpy as np

    values = np.asarray(array, dtype=np.float64)
    finite = np.isfinite(values)
    if not finite.all():
        bad = np.argwhere(~finite.reshape(-1))[:5, 0].tolist()
        raise NonFiniteError(f"{what} holds NaN or inf (flat indices {bad})")
