"""One replay check's outcome (:class:`Finding`), as ``tether-hil bag check`` reports it."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Finding:
    """One check's outcome: PASS, FAIL, SKIP (not checked, acceptable) or WARN (passed,
    with something the user should know)."""

    check: str
    ok: bool
    detail: str
    skipped: bool = False
    warning: bool = False

    @property
    def status(self) -> str:
        if not self.ok:
            return 'FAIL'
        return 'SKIP' if self.skipped else 'WARN' if self.warning else 'PASS'

    def line(self) -> str:
        return f'{self.status} {self.check}: {self.detail}'

    def as_dict(self) -> dict[str, Any]:
        return {'check': self.check, 'status': self.status, 'ok': self.ok,
                'detail': self.detail}


def skip(check: str, detail: str) -> Finding:
    return Finding(check, True, f'not checked: {detail}', skipped=True)
