"""What pins and lines share: some items of one of a camera's collections (cam.tltc.pins,
cam.tltc.lines) in the order of `rows`, their properties read in one foreach_get each, the report's
name of each, their weights, and the refusal codes of their kind. Each kind is a subclass that says
its prefix ('pin_', 'line_') and how a report names an item; a check shared by both kinds raises
`code(...)` of the set it reads, so no code is ever rewritten after the fact."""

from __future__ import annotations

import numpy as np

from .refusal import Refusal


def column(collection, attr, width=1, dtype=float) -> np.ndarray:
    """A property of every item of a collection as an array, read in one foreach_get ((n,) or (n, width))."""
    buf = np.empty(len(collection) * width, dtype=dtype)
    collection.foreach_get(attr, buf)
    return buf if width == 1 else buf.reshape(-1, width)


class ItemSet:
    """Some items of a collection, in the order of `rows` (their indices in it)."""

    prefix = ""  # the kind's refusal codes start with it
    noun = ""  # what a report calls one item ('pin', 'line')

    def __init__(self, collection, rows):
        self.collection = collection
        self.rows = np.asarray(rows, dtype=int)
        everyone = list(collection)  # one pass: indexing an RNA collection by number walks it
        self.items = [everyone[i] for i in self.rows]

    def __len__(self) -> int:
        return len(self.rows)

    @staticmethod
    def name(item, index: int) -> str:
        """How a report names `item`, the index-th of its collection (each kind says)."""
        raise NotImplementedError

    def label(self, k: int) -> str:
        """The report's name of the k-th item of the set."""
        return self.name(self.items[k], int(self.rows[k]))

    def code(self, what: str) -> str:
        """The kind's refusal code for `what` ('without_object' -> 'pin_without_object')."""
        return self.prefix + what

    def column(self, attr, width=1, dtype=float) -> np.ndarray:
        if not len(self.collection):
            return np.zeros((0, width) if width > 1 else 0, dtype=dtype)
        return column(self.collection, attr, width, dtype)[self.rows]

    def weights(self) -> np.ndarray:
        """(n,) each item's Weight; Refusal for one that is not a number."""
        w = self.column("weight")
        bad = ~np.isfinite(w)
        if np.any(bad):
            k = int(np.argmax(bad))
            message = f"{self.label(k)} has a weight that is not a number: set its weight"
            raise Refusal(self.code("weight_not_finite"), message)
        return w
