"""Joints by name: which entries of a JointState-like sample are the pinion and the gear.

A grating sample names its joints (``JointState.name``) and carries one position per
name. The consumer is told the two names it needs, in the order (pinion, gear) — the
twin's ``('pinion', 'gear')`` or a rig's ``('input_encoder', 'output_encoder')`` — and
resolves them *per message*: the order in a message does not matter and may change from
one message to the next. A message that cannot be resolved is malformed and never used;
the reason is one of :data:`NAME_REASONS`:

* ``no_names``        the message names no joint;
* ``name_count``      the number of names differs from the number of positions;
* ``duplicate_names`` a name occurs twice;
* ``missing_names``   a wanted name is absent and every name present is a wanted one;
* ``unknown_names``   a wanted name is absent and the message names other joints.

Extra joints beside the two wanted ones are allowed (a DAQ may publish more channels).

>>> r = JointResolver(('input_encoder', 'output_encoder'))
>>> r.resolve(('output_encoder', 'input_encoder'), 2)
(1, 0)
>>> r.resolve((), 2), r.resolve(('input_encoder',), 2), r.resolve(('a', 'b'), 2)
('no_names', 'missing_names', 'unknown_names')
>>> r.resolve(('input_encoder', 'output_encoder'), 1)
'name_count'
"""
from __future__ import annotations

from collections.abc import Sequence

from gear_twin.errors import GearTwinError

NAME_REASONS = ('no_names', 'name_count', 'duplicate_names', 'missing_names',
                'unknown_names')
#: distinct name lists remembered (a stream normally has one or two)
CACHE_SIZE = 64


class JointResolver:
    """Indices of the wanted joints ``names = (pinion, gear)`` in each message."""

    def __init__(self, names: Sequence[str] = ('pinion', 'gear')) -> None:
        names = tuple(str(n) for n in names)
        if len(names) != 2 or len(set(names)) != 2 or not all(n.strip() for n in names):
            raise GearTwinError(f'joint_names = {list(names)!r}: must be two different, '
                                f'non-empty names (pinion, gear)')
        self.names = names
        self._cache: dict[tuple[str, ...], tuple[int, int] | str] = {}

    def resolve(self, names: Sequence[str], n_positions: int) -> tuple[int, int] | str:
        """(i_pinion, i_gear) into the positions, or the reason the message is refused."""
        key = tuple(names)
        got = self._cache.get(key)
        if got is None:
            got = self._resolve(key)
            if len(self._cache) >= CACHE_SIZE:
                self._cache.clear()
            self._cache[key] = got
        if isinstance(got, str):
            return got
        if len(key) != n_positions:
            return 'name_count'
        return got

    def _resolve(self, names: tuple[str, ...]) -> tuple[int, int] | str:
        if not names:
            return 'no_names'
        if len(set(names)) != len(names):
            return 'duplicate_names'
        if all(n in names for n in self.names):
            return names.index(self.names[0]), names.index(self.names[1])
        if all(n in self.names for n in names):
            return 'missing_names'
        return 'unknown_names'
