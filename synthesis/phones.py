"""Time-aligned phonemes: the input of the articulatory model, whatever produced it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Phone:
    """One phoneme with its start and end time in seconds.

    ``symbol`` is the label as the source wrote it (an eSpeak NG mnemonic, an IPA symbol from a
    TextGrid, an ARPAbet label from a forced aligner); ``synthesis.visemes`` maps it to a class.
    """

    symbol: str
    start: float
    end: float

    @property
    def centre(self) -> float:
        """Return the segment's temporal centre (tau in the Cohen-Massaro model)."""
        return 0.5 * (self.start + self.end)

    @property
    def duration(self) -> float:
        """Return the segment's length in seconds."""
        return self.end - self.start
