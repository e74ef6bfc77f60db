"""Errors the client raises: every answer the daemon refuses carries its status, code and field."""
from typing import Optional


class HbakeError(Exception):
    """An error answer from the daemon (docs/api.md "Errors"), or a client-side failure.

    status: the HTTP status (0 when no answer came); code: the API's error code
    (``invalid_spec``, ``not_found``, ...); field: the request field it names, if any;
    retry_after: seconds the daemon asked to wait (429, 503), if it said.
    """

    def __init__(self, message: str, status: int = 0, code: str = "", field: str = "",
                 retry_after: Optional[float] = None):
        super().__init__(message)
        self.message = message
        self.status = status
        self.code = code
        self.field = field
        self.retry_after = retry_after

    def __str__(self) -> str:
        where = f" (field {self.field})" if self.field else ""
        what = f"{self.status} {self.code}: " if self.status else ""
        return f"{what}{self.message}{where}"


class ServerUnreachable(HbakeError):
    """No answer: the daemon is down, the address is wrong, or the connection broke."""


class JobNotSucceeded(HbakeError):
    """An operation that needs a succeeded job (download) on one that failed or was canceled."""
