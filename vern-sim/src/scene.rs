//! Ray casting against a world: an angular index of the objects around a sensor, and the
//! intersection of a ray with each kind of solid.

use core::f64::consts::TAU;

use crate::world::{Object, World};

/// Which part of an object a ray hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Part {
    Trunk,
    Canopy,
    Bush,
    Person,
}

/// A ray's hit on a solid object.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SolidHit {
    pub t: f64,
    pub object: usize,
    pub part: Part,
    /// Outward unit normal at the hit.
    pub normal: [f64; 3],
}

/// Which geometry an index holds: everything near the ground (trunks, bushes, people, grass),
/// or the trees' canopies, which only rays that climb (or start high) can reach.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Layer {
    Low,
    Canopy,
}

impl Layer {
    /// The ground circle of `obj`'s part in this layer, if it has one.
    fn bounds(self, obj: &Object) -> Option<([f64; 2], f64)> {
        match (self, obj) {
            (Layer::Low, Object::Tree(t)) => Some((t.at, t.trunk_radius)),
            (Layer::Low, o) => {
                let (c, r, _) = o.bounds();
                Some((c, r))
            }
            (Layer::Canopy, Object::Tree(t)) => Some((t.at, t.canopy_radius)),
            (Layer::Canopy, _) => None,
        }
    }
}

/// The objects around a sensor, bucketed by the bearing under which the sensor sees them, so
/// that a ray only tests the objects in its bearing's bucket.
#[derive(Clone, Debug, Default)]
pub(crate) struct AngularIndex {
    bins: usize,
    /// The lowest point of what the index holds, m (canopy bases for the canopy layer).
    pub lowest: f64,
    offsets: Vec<u32>,
    items: Vec<u32>,
    spans: Vec<(u32, i64, i64)>,
    /// Working memory of `build`: the next free slot of each bin.
    fill: Vec<u32>,
}

impl AngularIndex {
    /// Rebuilds the index for a sensor at `(x, y)` that sees up to `range` metres.
    pub fn build(&mut self, world: &World, x: f64, y: f64, range: f64, bins: usize, layer: Layer) {
        self.bins = bins.max(1);
        self.spans.clear();
        self.lowest = f64::INFINITY;
        let w = TAU / self.bins as f64;
        for (i, o) in world.objects.iter().enumerate() {
            let Some((c, r)) = layer.bounds(o) else {
                continue;
            };
            self.lowest = self.lowest.min(match o {
                Object::Tree(t) if layer == Layer::Canopy => t.canopy_base,
                _ => 0.0,
            });
            let (dx, dy) = (c[0] - x, c[1] - y);
            let dist = dx.hypot(dy);
            if dist - r > range {
                continue;
            }
            if dist <= r + 1e-9 {
                self.spans.push((i as u32, 0, self.bins as i64 - 1));
                continue;
            }
            let half = (r / dist).asin() + 1e-9;
            let b = dy.atan2(dx);
            let lo = ((b - half) / w).floor() as i64;
            let hi = ((b + half) / w).floor() as i64;
            let hi = hi.min(lo + self.bins as i64 - 1);
            self.spans.push((i as u32, lo, hi));
        }
        self.offsets.clear();
        self.offsets.resize(self.bins + 1, 0);
        let n = self.bins as i64;
        for &(_, lo, hi) in &self.spans {
            for k in lo..=hi {
                self.offsets[k.rem_euclid(n) as usize + 1] += 1;
            }
        }
        for k in 0..self.bins {
            self.offsets[k + 1] += self.offsets[k];
        }
        self.items.clear();
        self.items.resize(self.offsets[self.bins] as usize, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.offsets[..self.bins]);
        for &(obj, lo, hi) in &self.spans {
            for k in lo..=hi {
                let b = k.rem_euclid(n) as usize;
                self.items[self.fill[b] as usize] = obj;
                self.fill[b] += 1;
            }
        }
    }

    /// The objects whose bearing range holds `bearing` (rad), in index order.
    #[inline]
    pub fn candidates(&self, bearing: f64) -> &[u32] {
        let w = TAU / self.bins as f64;
        let b = ((bearing / w).floor() as i64).rem_euclid(self.bins as i64) as usize;
        &self.items[self.offsets[b] as usize..self.offsets[b + 1] as usize]
    }
}

/// The first hit of the ray `o + t d` (`d` unit) on the solid part of `obj` in `layer`, if
/// it has one.
#[inline]
pub(crate) fn hit_solid(
    index: usize,
    obj: &Object,
    o: [f64; 3],
    d: [f64; 3],
    layer: Layer,
) -> Option<SolidHit> {
    match obj {
        Object::Tree(t) if layer == Layer::Low => cylinder(o, d, t.at, t.trunk_radius, t.height)
            .map(|(t, normal)| SolidHit {
                t,
                object: index,
                part: Part::Trunk,
                normal,
            }),
        Object::Tree(t) => {
            let zc = 0.5 * (t.canopy_base + t.height);
            let hz = 0.5 * (t.height - t.canopy_base);
            spheroid(o, d, [t.at[0], t.at[1], zc], t.canopy_radius, hz).map(|(t, normal)| {
                SolidHit {
                    t,
                    object: index,
                    part: Part::Canopy,
                    normal,
                }
            })
        }
        _ if layer == Layer::Canopy => None,
        Object::Bush(b) => spheroid(o, d, [b.at[0], b.at[1], 0.0], b.radius, b.height)
            .filter(|(t, _)| o[2] + t * d[2] >= 0.0)
            .map(|(t, normal)| SolidHit {
                t,
                object: index,
                part: Part::Bush,
                normal,
            }),
        Object::Person(p) => cylinder(o, d, p.at, p.radius, p.height).map(|(t, normal)| SolidHit {
            t,
            object: index,
            part: Part::Person,
            normal,
        }),
        Object::Grass(_) => None,
    }
}

/// Entry of the ray into a capped vertical cylinder standing on the ground.
#[inline]
fn cylinder(o: [f64; 3], d: [f64; 3], c: [f64; 2], r: f64, h: f64) -> Option<(f64, [f64; 3])> {
    let (a0, a1) = crate::geometry::circle_interval([o[0], o[1]], [d[0], d[1]], c, r)?;
    let (s0, s1) = if d[2].abs() < 1e-12 {
        if o[2] < 0.0 || o[2] > h {
            return None;
        }
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        let (p, q) = (-o[2] / d[2], (h - o[2]) / d[2]);
        (p.min(q), p.max(q))
    };
    let t0 = a0.max(s0);
    let t1 = a1.min(s1);
    if t0 >= t1 || t0 <= 1e-9 {
        return None;
    }
    if s0 > a0 {
        // Through the top cap.
        Some((t0, [0.0, 0.0, if d[2] < 0.0 { 1.0 } else { -1.0 }]))
    } else {
        let (x, y) = (o[0] + t0 * d[0] - c[0], o[1] + t0 * d[1] - c[1]);
        let n = (x * x + y * y).sqrt().max(1e-12);
        Some((t0, [x / n, y / n, 0.0]))
    }
}

/// Entry of the ray into a spheroid of horizontal radius `r` and vertical semi-axis `hz`.
#[inline]
fn spheroid(o: [f64; 3], d: [f64; 3], c: [f64; 3], r: f64, hz: f64) -> Option<(f64, [f64; 3])> {
    let k = r / hz;
    let p = [o[0] - c[0], o[1] - c[1], (o[2] - c[2]) * k];
    let q = [d[0], d[1], d[2] * k];
    let a = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
    let b = p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
    let cc = p[0] * p[0] + p[1] * p[1] + p[2] * p[2] - r * r;
    let disc = b * b - a * cc;
    if disc <= 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    if t <= 1e-9 {
        return None;
    }
    let h = [p[0] + t * q[0], p[1] + t * q[1], (p[2] + t * q[2]) * k];
    let n = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt().max(1e-12);
    Some((t, [h[0] / n, h[1] / n, h[2] / n]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Bush, Tree};

    #[test]
    fn index_finds_objects_by_bearing() {
        let mut w = World::empty("t", [10.0, 0.0]);
        w.objects.push(Object::Bush(Bush {
            at: [5.0, 0.0],
            radius: 0.5,
            height: 0.3,
        }));
        w.objects.push(Object::Bush(Bush {
            at: [0.0, -5.0],
            radius: 0.5,
            height: 0.3,
        }));
        let mut idx = AngularIndex::default();
        idx.build(&w, 0.0, 0.0, 30.0, 360, Layer::Low);
        assert_eq!(idx.candidates(0.0), &[0]);
        assert_eq!(idx.candidates(0.09), &[0]);
        assert!(idx.candidates(0.2).is_empty());
        assert_eq!(idx.candidates(-core::f64::consts::FRAC_PI_2), &[1]);
        // Out of range: not indexed.
        idx.build(&w, 0.0, 0.0, 4.0, 360, Layer::Low);
        assert!(idx.candidates(0.0).is_empty());
    }

    #[test]
    fn trunk_and_canopy() {
        let t = Object::Tree(Tree {
            at: [5.0, 0.0],
            trunk_radius: 0.25,
            canopy_radius: 2.0,
            height: 6.0,
            canopy_base: 3.0,
        });
        let h = hit_solid(0, &t, [0.0, 0.0, 0.6], [1.0, 0.0, 0.0], Layer::Low).unwrap();
        assert_eq!(h.part, Part::Trunk);
        assert!((h.t - 4.75).abs() < 1e-9 && (h.normal[0] + 1.0).abs() < 1e-9);
        // Straight up from under the canopy.
        let h = hit_solid(0, &t, [4.0, 0.0, 0.6], [0.0, 0.0, 1.0], Layer::Canopy).unwrap();
        assert!(hit_solid(0, &t, [4.0, 0.0, 0.6], [0.0, 0.0, 1.0], Layer::Low).is_none());
        assert_eq!(h.part, Part::Canopy);
        assert!(h.t > 2.4 && h.t < 3.0);
    }
}
