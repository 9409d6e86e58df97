"""QoS of a recording subscriber, adapted to the publishers' offers like rosbag2 does.

rosbag2_transport (``Recorder::adapt_qos_to_publishers``) requests, per topic, a profile
every current publisher can serve: reliability and durability are the *least strict* of
the offers, so that no publisher is left unmatched:

    reliability = reliable         if every offer is reliable,        else best_effort
    durability  = transient_local  if every offer is transient_local, else volatile

(a best-effort subscription matches reliable and best-effort publishers, a volatile one
transient-local and volatile publishers). With no publisher yet the caller's default
applies; when a new publisher appears the subscription is adapted again. An override
file (rosbag2's ``--qos-profile-overrides-path`` YAML: ``topic: {history, depth,
reliability, durability, deadline: {sec, nsec}, lifespan, liveliness,
liveliness_lease_duration, avoid_ros_namespace_conventions}``) fixes a topic's profile;
unspecified policies keep the recorder's default.

Profiles here are plain dicts in the rosbag2 metadata (version 9) layout
(:func:`gear_twin.io.bag.messages.qos_profile`), so this module needs no rclpy.

>>> adapt([{'reliability': 'reliable', 'durability': 'transient_local'},
...        {'reliability': 'best_effort', 'durability': 'volatile'}])
('best_effort', 'volatile')
>>> adapt([{'reliability': 'reliable', 'durability': 'transient_local'}])
('reliable', 'transient_local')
>>> adapt([], default=('reliable', 'volatile'))
('reliable', 'volatile')
"""
from __future__ import annotations

from pathlib import Path
from typing import Any
from collections.abc import Iterable, Mapping

import yaml

from gear_twin.errors import ConfigError

#: the policies of an override entry and their allowed values (None: a number / duration)
POLICIES: dict[str, tuple[str, ...] | None] = {
    'history': ('keep_last', 'keep_all', 'system_default'),
    'depth': None,
    'reliability': ('reliable', 'best_effort', 'system_default'),
    'durability': ('transient_local', 'volatile', 'system_default'),
    'deadline': None, 'lifespan': None,
    'liveliness': ('automatic', 'manual_by_topic', 'system_default'),
    'liveliness_lease_duration': None,
    'avoid_ros_namespace_conventions': None,
}
DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
#: largest override file read (bytes)
MAX_OVERRIDE_BYTES = 1 << 20


def adapt(offers: Iterable[Mapping[str, Any]],
          default: tuple[str, str] = ('reliable', 'transient_local')) -> tuple[str, str]:
    """(reliability, durability) a subscriber requests to match every offer."""
    offers = list(offers)
    if not offers:
        return default
    rel = 'reliable' if all(o.get('reliability') == 'reliable' for o in offers) \
        else 'best_effort'
    dur = 'transient_local' if all(o.get('durability') == 'transient_local'
                                   for o in offers) else 'volatile'
    return rel, dur


def _duration(key: str, v: Any, where: str) -> dict[str, int]:
    if not (isinstance(v, Mapping) and set(v) == {'sec', 'nsec'} and
            all(isinstance(v[k], int) and not isinstance(v[k], bool) and v[k] >= 0
                for k in ('sec', 'nsec'))):
        raise ConfigError(f'{where}.{key} = {v!r}: must be {{sec: int >= 0, '
                          f'nsec: int >= 0}} (both given)')
    return {'sec': int(v['sec']), 'nsec': int(v['nsec'])}


def parse_overrides(data: Any, source: str = 'qos overrides') -> dict[str, dict[str, Any]]:
    """Validate a rosbag2 QoS-override mapping ``{topic: {policy: value}}``."""
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ConfigError(f'{source}: must map topic names to QoS policies, '
                          f'got {type(data).__name__}')
    out: dict[str, dict[str, Any]] = {}
    for topic, pol in data.items():
        where = f'{source}[{topic!r}]'
        if not isinstance(topic, str) or not topic.strip('/'):
            raise ConfigError(f'{where}: the key must be a topic name')
        if not isinstance(pol, Mapping):
            raise ConfigError(f'{where}: must be a mapping of QoS policies')
        entry: dict[str, Any] = {}
        for key, v in pol.items():
            if key not in POLICIES:
                raise ConfigError(f'{where}.{key}: unknown QoS policy (known: '
                                  f'{", ".join(POLICIES)})')
            allowed = POLICIES[key]
            if allowed is not None:
                if v not in allowed:
                    raise ConfigError(f'{where}.{key} = {v!r}: must be one of '
                                      f'{", ".join(allowed)}')
                entry[key] = v
            elif key in DURATIONS:
                entry[key] = _duration(key, v, where)
            elif key == 'depth':
                if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 1 << 20:
                    raise ConfigError(f'{where}.depth = {v!r}: must be an integer in '
                                      f'[0, {1 << 20}]')
                entry[key] = int(v)
            else:
                if not isinstance(v, bool):
                    raise ConfigError(f'{where}.{key} = {v!r}: must be true or false')
                entry[key] = v
        out['/' + topic.strip('/')] = entry
    return out


def load_overrides(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read and validate an override file (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f'qos overrides file {str(p)!r}: not a regular file')
    if p.stat().st_size > MAX_OVERRIDE_BYTES:
        raise ConfigError(f'qos overrides file {str(p)!r}: larger than '
                          f'{MAX_OVERRIDE_BYTES} bytes')
    try:
        data = yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ConfigError(f'qos overrides file {str(p)!r}: not valid YAML: '
                          f'{" ".join(str(exc).split())[:200]}') from None
    return parse_overrides(data, f'qos overrides {p.name}')

