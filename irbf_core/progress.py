"""Progress reporting for long steps: a callback ``progress(fraction, stage) -> bool | None``.

``fraction`` runs from 0 to 1 within the whole computation, ``stage`` names the step being done.
Returning ``False`` asks for cancellation; the computation then raises :class:`Cancelled`.
"""
from __future__ import annotations

from .errors import Cancelled


class Progress:
    """Maps the sub-steps of a pipeline onto one 0..1 bar and forwards to a user callback.

    Parameters
    ----------
    callback : callable or None
        ``callback(fraction: float, stage: str)``; a return value of ``False`` cancels.
    stages : list of (str, float)
        Stage names with their relative cost, in the order they run.
    """

    def __init__(self, callback=None, stages=()):
        self.callback = callback
        total = float(sum(w for _, w in stages)) or 1.0
        self._start = {}
        acc = 0.0
        for name, weight in stages:
            self._start[name] = (acc / total, weight / total)
            acc += weight

    def report(self, stage, fraction_of_stage=0.0):
        """Report that ``stage`` is ``fraction_of_stage`` done; raise Cancelled if asked to stop."""
        if self.callback is None:
            return
        start, width = self._start.get(stage, (0.0, 0.0))
        answer = self.callback(min(1.0, start + width * float(fraction_of_stage)), stage)
        if answer is False:
            raise Cancelled(f"cancelled during '{stage}'")

    def sub(self, stage):
        """A plain ``fraction -> None`` callback for one stage, for functions that take one."""
        return lambda fraction: self.report(stage, fraction)
