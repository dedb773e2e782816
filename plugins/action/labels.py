"""Label bookkeeping of the action filters: names to integer codes, and per-person sequences."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from plugins.messages import Action


class LabelTrack:
    """An ordered label set that grows as new labels are seen; codes are indices into ``names``."""

    def __init__(self, names: Iterable[str] = ()) -> None:
        self.names: list[str] = []
        self._codes: dict[str, int] = {}
        for name in names:
            self.code(name)

    def code(self, name: str) -> int:
        if name not in self._codes:
            self._codes[name] = len(self.names)
            self.names.append(name)
        return self._codes[name]

    def __len__(self) -> int:
        return len(self.names)


def label_codes(
    messages: Sequence[Action], person_id: int, labels: LabelTrack
) -> tuple[np.ndarray, np.ndarray]:
    """One person's label codes and scores over a run of messages (``-1`` and 0 where absent)."""
    codes = np.full(len(messages), -1, dtype=np.int64)
    scores = np.zeros(len(messages))
    for t, message in enumerate(messages):
        for person in message.people:
            if person.id == person_id:
                codes[t] = labels.code(person.label)
                scores[t] = person.score
                break
    return codes, scores
