"""Put objects built in their own frame onto streets, all at once.

``Placer.put`` records an object and where it stands in a street's coordinates (s, d), turned by
``yaw`` from the street's heading; ``Placer.build`` resolves every position, heading and ground
height of a street in one vectorised pass and moves each object's boxes there. Objects stand on
the designed ground height (``Street.height``) plus ``lift`` (a lot's raise, a step).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reliocc.data.synthetic import exactmath as em
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.layout import Street

__all__ = ["Placer"]


@dataclass(slots=True)
class Placer:
    streets: tuple[Street, ...]
    _items: list[tuple] = field(default_factory=list)

    def put(self, boxes: BoxSet, street: int, s: float, d: float, *, yaw: float = 0.0, lift: float = 0.0,
            follow_grade: bool = False, z: float | None = None) -> None:
        """Place ``boxes`` at (s, d) of ``street``, its x axis ``yaw`` radians left of the street's direction.

        ``follow_grade`` pitches it with the street's grade (a parked car); ``z`` overrides the height.
        """
        if len(boxes):
            self._items.append((boxes, street, float(s), float(d), float(yaw), float(lift), bool(follow_grade),
                                np.nan if z is None else float(z)))

    def __len__(self) -> int:
        return len(self._items)

    def build(self) -> BoxSet:
        if not self._items:
            return BoxSet.empty()
        n = len(self._items)
        x = np.empty(n)
        y = np.empty(n)
        z = np.empty(n)
        heading = np.empty(n)
        grade = np.empty(n)
        cols = list(zip(*self._items))
        street_of = np.asarray(cols[1], dtype=np.int64)
        s = np.asarray(cols[2])
        d = np.asarray(cols[3])
        for k, street in enumerate(self.streets):
            m = street_of == k
            if not m.any():
                continue
            x[m], y[m] = street.plan.point(s[m], d[m])
            heading[m] = street.plan.at(s[m])[2]
            z[m] = street.height(s[m], d[m])
            grade[m] = street.profile.grade(s[m])
        yaw = heading + np.asarray(cols[4])
        lift = np.asarray(cols[5])
        given = np.asarray(cols[7])
        z = np.where(np.isnan(given), z + lift, given)
        follow = np.asarray(cols[6])
        # the grade along the object's own x: the street's grade times cos(yaw offset)
        along = grade * em.cos(np.asarray(cols[4]))
        pitch = np.where(follow, -em.atan(along), 0.0)
        R = tf.rotation_zyx(yaw, pitch, np.zeros(n))
        sets = cols[0]
        counts = np.array([len(b) for b in sets])
        idx = np.repeat(np.arange(n), counts)
        local = BoxSet.concat(list(sets))
        Ri = R[idx]
        t = np.stack([x, y, z], axis=-1)[idx]
        return BoxSet(lo=local.lo, hi=local.hi, rot=tf.matmul(Ri, local.rot), pos=tf.apply_rotation(Ri, local.pos) + t,
                      raw=local.raw, material=local.material, colour=local.colour, seed=local.seed, params=local.params)
