"""ParticleSet: the simulation state as a structure of arrays.

Arrays are kept in cell order for cache locality (the neighbour search reorders them in
place, so references to the arrays stay valid); ``id`` maps each row to its original index,
and output is always written in ``id`` order.
"""

from __future__ import annotations

import numpy as np

FLUID, WALL, BODY = 0, 1, 2
KIND_NAMES = ("fluid", "wall", "body")


class ParticleSet:
    """Per-particle arrays: ``pos`` and ``vel`` (n, 2) in m and m/s, ``rho`` kg/m^3, ``p`` Pa,
    ``m`` kg, ``kind`` (0 fluid, 1 wall, 2 body), ``material`` (index into the material list,
    -1 for walls), ``id``; plus any fields stages add with :meth:`add_field`."""

    BASE = ("pos", "vel", "rho", "p", "m", "kind", "material", "id")

    def __init__(self, pos: np.ndarray, kind: np.ndarray, material: np.ndarray,
                 m: np.ndarray, rho: np.ndarray) -> None:
        n = len(pos)
        self.fields: dict[str, np.ndarray] = {}
        self.fields["pos"] = np.ascontiguousarray(pos, dtype=np.float64).reshape(n, 2)
        self.fields["vel"] = np.zeros((n, 2))
        self.fields["rho"] = np.ascontiguousarray(rho, dtype=np.float64)
        self.fields["p"] = np.zeros(n)
        self.fields["m"] = np.ascontiguousarray(m, dtype=np.float64)
        self.fields["kind"] = np.ascontiguousarray(kind, dtype=np.int8)
        self.fields["material"] = np.ascontiguousarray(material, dtype=np.int16)
        self.fields["id"] = np.arange(n, dtype=np.int64)
        self.version = 0
        self._index_cache: dict[tuple[str, int], np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.fields["pos"])

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["fields"][name]
        except KeyError:
            raise AttributeError(name) from None

    def add_field(self, name: str, shape: tuple[int, ...] = (), dtype: type = np.float64,
                  fill: float = 0.0) -> np.ndarray:
        """Allocate (once) a per-particle field that follows every reordering."""
        if name in self.fields:
            return self.fields[name]
        arr = np.full((len(self), *shape), fill, dtype=dtype)
        self.fields[name] = arr
        return arr

    def has(self, name: str) -> bool:
        return name in self.fields

    def reorder(self, perm: np.ndarray) -> None:
        """Permute every field in place (``new[i] = old[perm[i]]``)."""
        for arr in self.fields.values():
            arr[...] = arr[perm]
        self.version += 1
        self._index_cache.clear()

    def indices(self, kind: int) -> np.ndarray:
        """Row indices of particles of one kind, cached until the next reordering."""
        key = ("kind", kind)
        if key not in self._index_cache:
            self._index_cache[key] = np.flatnonzero(self.fields["kind"] == kind)
        return self._index_cache[key]

    def solids(self) -> np.ndarray:
        """Row indices of wall and body particles, cached until the next reordering."""
        key = ("solid", 0)
        if key not in self._index_cache:
            self._index_cache[key] = np.flatnonzero(self.fields["kind"] != FLUID)
        return self._index_cache[key]

    def in_id_order(self, name: str) -> np.ndarray:
        """A field with rows in original particle order."""
        order = self._id_order()
        return self.fields[name][order]

    def _id_order(self) -> np.ndarray:
        key = ("id", 0)
        if key not in self._index_cache:
            self._index_cache[key] = np.argsort(self.fields["id"], kind="stable")
        return self._index_cache[key]
