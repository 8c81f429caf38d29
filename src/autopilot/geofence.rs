//! Fence geometry: PX4's cylinder around home (GF_MAX_HOR_DIST,
//! GF_MAX_VER_DIST) and uploaded zones (MISSION_TYPE_FENCE inclusion and
//! exclusion circles and polygons), in the local frame (x north, y west
//! [m] from home).

use std::sync::Arc;

/// What the vehicle does on a geofence breach (PX4's GF_ACTION).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FenceAction {
    /// 0
    None,
    /// 1: announce only
    Warn,
    /// 2
    Hold,
    /// 3
    ReturnToLaunch,
    /// 4: stop the motors
    Terminate,
    /// 5
    Land,
}

/// One uploaded fence zone.
#[derive(Debug, Clone, PartialEq)]
pub enum Zone {
    /// the vehicle must stay inside (of at least one inclusion zone)
    InclusionPolygon(Vec<[f64; 2]>),
    InclusionCircle {
        center: [f64; 2],
        radius: f64,
    },
    /// the vehicle must stay outside
    ExclusionPolygon(Vec<[f64; 2]>),
    ExclusionCircle {
        center: [f64; 2],
        radius: f64,
    },
}

impl Zone {
    fn covers(&self, p: [f64; 2]) -> bool {
        match self {
            Zone::InclusionPolygon(v) | Zone::ExclusionPolygon(v) => polygon_contains(v, p),
            Zone::InclusionCircle { center, radius } | Zone::ExclusionCircle { center, radius } => {
                (p[0] - center[0]).hypot(p[1] - center[1]) <= *radius
            }
        }
    }

    /// Distance from `p` to the zone's boundary [m].
    fn boundary_distance(&self, p: [f64; 2]) -> f64 {
        match self {
            Zone::InclusionPolygon(v) | Zone::ExclusionPolygon(v) => polygon_distance(v, p),
            Zone::InclusionCircle { center, radius } | Zone::ExclusionCircle { center, radius } => {
                ((p[0] - center[0]).hypot(p[1] - center[1]) - radius).abs()
            }
        }
    }

    fn inclusion(&self) -> bool {
        matches!(
            self,
            Zone::InclusionPolygon(_) | Zone::InclusionCircle { .. }
        )
    }
}

/// Even-odd ray casting; a polygon of fewer than 3 vertices covers nothing.
pub fn polygon_contains(v: &[[f64; 2]], p: [f64; 2]) -> bool {
    if v.len() < 3 {
        return false;
    }
    let mut inside = false;
    let mut j = v.len() - 1;
    for i in 0..v.len() {
        let (a, b) = (v[i], v[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Distance from `p` to the nearest edge of a polygon [m] (infinite for
/// fewer than 2 vertices).
pub fn polygon_distance(v: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let mut best = f64::INFINITY;
    if v.len() < 2 {
        return best;
    }
    let mut j = v.len() - 1;
    for i in 0..v.len() {
        let (a, b) = (v[j], v[i]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l2 = dx * dx + dy * dy;
        let t = if l2 > 0.0 {
            (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy);
        best = best.min(d);
        j = i;
    }
    best
}

/// The geofence: a cylinder around home (0 disables a limit) and zones.
#[derive(Debug, Clone, PartialEq)]
pub struct Geofence {
    pub max_hor_m: f64,
    pub max_ver_m: f64,
    pub action: FenceAction,
    pub zones: Arc<Vec<Zone>>,
}

impl Default for Geofence {
    fn default() -> Self {
        Geofence {
            max_hor_m: 0.0,
            max_ver_m: 0.0,
            action: FenceAction::Hold,
            zones: Arc::new(Vec::new()),
        }
    }
}

impl Geofence {
    /// No limit and no zone: everything is inside.
    pub fn is_open(&self) -> bool {
        self.max_hor_m <= 0.0 && self.max_ver_m <= 0.0 && self.zones.is_empty()
    }

    /// Whether a point (x, y [m] from home; z above home, None: any) is
    /// inside: within the cylinder, inside at least one inclusion zone if
    /// there are any (PX4's rule), and outside every exclusion zone.
    pub fn contains(&self, xy: [f64; 2], z: Option<f64>) -> bool {
        let hor2 = xy[0] * xy[0] + xy[1] * xy[1];
        let cylinder = (self.max_hor_m <= 0.0 || hor2 <= self.max_hor_m * self.max_hor_m)
            && (self.max_ver_m <= 0.0 || z.is_none_or(|z| z <= self.max_ver_m));
        if !cylinder {
            return false;
        }
        let mut any_inclusion = false;
        let mut in_inclusion = false;
        for zone in self.zones.iter() {
            if zone.inclusion() {
                any_inclusion = true;
                in_inclusion |= zone.covers(xy);
            } else if zone.covers(xy) {
                return false;
            }
        }
        !any_inclusion || in_inclusion
    }

    /// How far a point is outside, horizontally and vertically [m] (0
    /// inside): beyond the cylinder's radius or inside an exclusion zone
    /// or short of the nearest inclusion zone (horizontal), above
    /// GF_MAX_VER_DIST (vertical). `contains` is true exactly when both
    /// are 0.
    pub fn excess(&self, xy: [f64; 2], z: f64) -> [f64; 2] {
        let mut hor = 0.0f64;
        if self.max_hor_m > 0.0 {
            hor = hor.max(xy[0].hypot(xy[1]) - self.max_hor_m);
        }
        let ver = if self.max_ver_m > 0.0 {
            (z - self.max_ver_m).max(0.0)
        } else {
            0.0
        };
        let mut any_inclusion = false;
        let mut to_inclusion = f64::INFINITY;
        for zone in self.zones.iter() {
            let inside = zone.covers(xy);
            if zone.inclusion() {
                any_inclusion = true;
                to_inclusion = to_inclusion.min(if inside {
                    0.0
                } else {
                    zone.boundary_distance(xy)
                });
            } else if inside {
                // at least a millimetre: on the edge counts as inside the zone
                hor = hor.max(zone.boundary_distance(xy).max(1e-3));
            }
        }
        if any_inclusion && to_inclusion > 0.0 {
            hor = hor.max(to_inclusion.max(1e-3));
        }
        [hor.max(0.0), ver]
    }

    /// Whether the straight segment from `a` to `b` stays inside, checked
    /// every metre (targets and mission legs are refused up front).
    pub fn segment_inside(&self, a: [f64; 2], b: [f64; 2], z: Option<f64>) -> bool {
        let d = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (d.ceil() as usize).clamp(1, 100_000);
        (0..=n).all(|i| {
            let t = i as f64 / n as f64;
            self.contains([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])], z)
        })
    }
}

/// Most corner points a route is planned over (a fence of more vertices
/// returns straight, as PX4 does).
const MAX_ROUTE_NODES: usize = 200;

/// Most work a route may take, in points checked times zone vertices
/// (about 10 ms): the plan runs in the simulation step, and a fence from
/// the network must not stall it. Past it, no route is found.
const ROUTE_BUDGET: u64 = 4_000_000;

impl Geofence {
    /// Distance from `p` to the nearest zone edge (infinite without zones) [m].
    fn clearance(&self, p: [f64; 2]) -> f64 {
        self.zones
            .iter()
            .map(|z| z.boundary_distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Corner points a route may turn at: every exclusion polygon vertex
    /// pushed out along its bisector, every inclusion polygon vertex pushed
    /// in, and a 16-gon around every exclusion circle, `margin` from the
    /// edges; only those inside the fence.
    fn route_nodes(&self, margin: f64) -> Vec<[f64; 2]> {
        let mut out = Vec::new();
        for zone in self.zones.iter() {
            match zone {
                Zone::ExclusionPolygon(v) | Zone::InclusionPolygon(v) if v.len() >= 3 => {
                    let n = v.len();
                    for i in 0..n {
                        let (prev, here, next) = (v[(i + n - 1) % n], v[i], v[(i + 1) % n]);
                        let unit = |a: [f64; 2], b: [f64; 2]| {
                            let l = (b[0] - a[0]).hypot(b[1] - a[1]).max(1e-9);
                            [(b[0] - a[0]) / l, (b[1] - a[1]) / l]
                        };
                        let (d_in, d_out) = (unit(prev, here), unit(here, next));
                        let mut w = [d_in[0] - d_out[0], d_in[1] - d_out[1]];
                        let l = w[0].hypot(w[1]);
                        if l < 1e-9 {
                            // a straight vertex: along the edge's normal
                            w = [-d_in[1], d_in[0]];
                        } else {
                            w = [w[0] / l, w[1] / l];
                        }
                        // a sharp corner needs more than `margin` along the
                        // bisector to be `margin` from both edges
                        let reach = margin * 1.5;
                        let probe =
                            |k: f64| [here[0] + k * w[0] * reach, here[1] + k * w[1] * reach];
                        // out of an exclusion zone, into an inclusion zone
                        let want_inside = zone.inclusion();
                        let k = if polygon_contains(v, probe(1.0)) == want_inside {
                            1.0
                        } else {
                            -1.0
                        };
                        out.push(probe(k));
                    }
                }
                Zone::ExclusionCircle { center, radius } => {
                    let k = 16;
                    let r = (radius + margin) / (std::f64::consts::PI / k as f64).cos();
                    for i in 0..k {
                        let a = std::f64::consts::TAU * i as f64 / k as f64;
                        out.push([center[0] + r * a.cos(), center[1] + r * a.sin()]);
                    }
                }
                _ => {}
            }
        }
        out.retain(|&p| self.contains(p, None));
        out
    }

    /// Whether the leg `a` -> `b` can be flown: once inside the fence
    /// (a start outside may leave it), never out of it again; and, more
    /// than `margin` from either end, at least `clear` from every zone
    /// edge. Checked every 0.25 m.
    fn leg_clear(
        &self,
        a: [f64; 2],
        b: [f64; 2],
        margin: f64,
        clear: f64,
        budget: &mut u64,
    ) -> bool {
        let d = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = ((d / 0.25).ceil() as usize).clamp(1, 40_000);
        let cost = (n as u64 + 1) * self.vertex_count();
        if cost > *budget {
            *budget = 0;
            return false;
        }
        *budget -= cost;
        let mut entered = false;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            let inside = self.contains(p, None);
            if !inside {
                if entered {
                    return false;
                }
                continue;
            }
            entered = true;
            let from_ends = (t * d).min((1.0 - t) * d);
            if clear > 0.0 && from_ends > margin && self.clearance(p) < clear {
                return false;
            }
        }
        entered
    }

    /// A horizontal path from `a` to `b` that does not leave the fence
    /// (zones; the cylinder is convex around home): the shortest over the
    /// zones' corners `margin` out (Dijkstra's on their visibility graph,
    /// as ArduPilot's AP_OADijkstra plans around fences; PX4 v1.16's RTL
    /// flies straight). The legs keep half the margin from every edge
    /// where they can. Returns the points to fly through, ending at `b`;
    /// `[b]` when the straight leg is clear, None when no path exists.
    pub fn route(&self, a: [f64; 2], b: [f64; 2], margin: f64) -> Option<Vec<[f64; 2]>> {
        let mut budget = ROUTE_BUDGET;
        if self.zones.is_empty() || self.leg_clear(a, b, margin, 0.0, &mut budget) {
            return Some(vec![b]);
        }
        let corners = self.route_nodes(margin);
        if corners.len() > MAX_ROUTE_NODES {
            return None;
        }
        for clear in [0.5 * margin, 0.0] {
            if let Some(path) = self.shortest(a, b, &corners, margin, clear, &mut budget) {
                return Some(path);
            }
        }
        None
    }

    /// Vertices over all zones (a circle counts as 4), at least 1.
    fn vertex_count(&self) -> u64 {
        let n: usize = self
            .zones
            .iter()
            .map(|z| match z {
                Zone::InclusionPolygon(v) | Zone::ExclusionPolygon(v) => v.len(),
                _ => 4,
            })
            .sum();
        n.max(1) as u64
    }

    fn shortest(
        &self,
        a: [f64; 2],
        b: [f64; 2],
        corners: &[[f64; 2]],
        margin: f64,
        clear: f64,
        budget: &mut u64,
    ) -> Option<Vec<[f64; 2]>> {
        // nodes: 0 = a, 1 = b, then the corners
        let mut nodes = vec![a, b];
        nodes.extend_from_slice(corners);
        let n = nodes.len();
        let mut dist = vec![f64::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut done = vec![false; n];
        dist[0] = 0.0;
        loop {
            let u = (0..n)
                .filter(|&i| !done[i] && dist[i].is_finite())
                .min_by(|&i, &j| dist[i].total_cmp(&dist[j]))?;
            if u == 1 {
                break;
            }
            done[u] = true;
            for v in 1..n {
                if done[v] || v == u {
                    continue;
                }
                let (p, q) = (nodes[u], nodes[v]);
                let w = (q[0] - p[0]).hypot(q[1] - p[1]);
                if *budget == 0 {
                    return None;
                }
                if dist[u] + w < dist[v] && self.leg_clear(p, q, margin, clear, budget) {
                    dist[v] = dist[u] + w;
                    prev[v] = u;
                }
            }
        }
        let mut path = vec![b];
        let mut at = 1;
        while prev[at] != 0 {
            at = prev[at];
            if at == usize::MAX {
                return None;
            }
            path.push(nodes[at]);
        }
        path.reverse();
        Some(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(c: [f64; 2], h: f64) -> Vec<[f64; 2]> {
        vec![
            [c[0] - h, c[1] - h],
            [c[0] + h, c[1] - h],
            [c[0] + h, c[1] + h],
            [c[0] - h, c[1] + h],
        ]
    }

    fn flown_inside(f: &Geofence, from: [f64; 2], path: &[[f64; 2]]) -> bool {
        let mut a = from;
        path.iter().all(|&b| {
            let ok = f.segment_inside(a, b, None);
            a = b;
            ok
        })
    }

    #[test]
    fn a_route_goes_around_exclusion_zones_and_straight_when_clear() {
        let wall = Geofence {
            zones: Arc::new(vec![Zone::ExclusionPolygon(vec![
                [20.0, -30.0],
                [30.0, -30.0],
                [30.0, 10.0],
                [20.0, 10.0],
            ])]),
            ..Default::default()
        };
        let (a, home) = ([60.0, 0.0], [0.0, 0.0]);
        assert!(!wall.segment_inside(a, home, None));
        let path = wall.route(a, home, 4.0).expect("a way around");
        assert_eq!(*path.last().unwrap(), home);
        assert!(path.len() >= 3, "{path:?}");
        assert!(flown_inside(&wall, a, &path), "{path:?}");
        // around the short side (y = +10), not the long one
        assert!(path.iter().all(|p| p[1] > 0.0 || *p == home), "{path:?}");
        let len: f64 = std::iter::once(a)
            .chain(path.iter().copied())
            .collect::<Vec<_>>()
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum();
        assert!(len < 60.0 + 2.0 * 14.0 + 10.0, "{len}");
        // a clear line is flown straight
        assert_eq!(
            wall.route([60.0, 40.0], [0.0, 40.0], 4.0),
            Some(vec![[0.0, 40.0]])
        );
        // a circle, and a start inside the zone (after a breach): out, then around
        let disc = Geofence {
            zones: Arc::new(vec![Zone::ExclusionCircle {
                center: [30.0, 0.0],
                radius: 10.0,
            }]),
            ..Default::default()
        };
        let path = disc.route(a, home, 4.0).unwrap();
        assert!(flown_inside(&disc, a, &path), "{path:?}");
        let from_inside = [35.0, 0.0];
        let path = disc.route(from_inside, home, 4.0).unwrap();
        let mut leg_start = from_inside;
        for &p in &path[1..] {
            assert!(disc.segment_inside(leg_start, p, None) || leg_start == from_inside);
            leg_start = p;
        }
        assert!(disc.contains(path[0], None));
        // walled in: no route
        let walled = Geofence {
            zones: Arc::new(vec![Zone::ExclusionCircle {
                center: [0.0, 0.0],
                radius: 10.0,
            }]),
            ..Default::default()
        };
        assert_eq!(walled.route([50.0, 0.0], [0.0, 0.0], 4.0), None);
        // an L-shaped inclusion zone: around its inner corner
        let ell = Geofence {
            zones: Arc::new(vec![Zone::InclusionPolygon(vec![
                [0.0, 0.0],
                [60.0, 0.0],
                [60.0, 20.0],
                [20.0, 20.0],
                [20.0, 60.0],
                [0.0, 60.0],
            ])]),
            ..Default::default()
        };
        let (a, b) = ([50.0, 10.0], [10.0, 50.0]);
        assert!(!ell.segment_inside(a, b, None));
        let path = ell.route(a, b, 4.0).unwrap();
        assert!(flown_inside(&ell, a, &path), "{path:?}");
    }

    #[test]
    fn a_route_over_a_huge_fence_gives_up_within_its_budget() {
        // 12 exclusion 16-gons across the way (192 corners, under the
        // node limit): the plan stops at its budget
        let zones: Vec<Zone> = (0..12)
            .map(|i| {
                let c = [20.0 + 15.0 * (i % 6) as f64, 30.0 * (i / 6) as f64];
                Zone::ExclusionPolygon(
                    (0..16)
                        .map(|k| {
                            let a = std::f64::consts::TAU * k as f64 / 16.0;
                            [c[0] + 5.0 * a.cos(), c[1] + 5.0 * a.sin()]
                        })
                        .collect(),
                )
            })
            .collect();
        let f = Geofence {
            zones: Arc::new(zones),
            ..Default::default()
        };
        assert_eq!(f.route_nodes(3.0).len(), 192);
        let r = f.route([200.0, 0.0], [0.0, 0.0], 3.0);
        assert!(r.as_ref().is_none_or(|p| flown_inside(&f, [200.0, 0.0], p)));
        // more corners than the limit: straight away
        let mut many = (*f.zones).clone();
        many.extend((*f.zones).iter().cloned());
        let f = Geofence {
            zones: Arc::new(many),
            ..Default::default()
        };
        assert_eq!(f.route([200.0, 0.0], [0.0, 0.0], 3.0), None);
    }

    #[test]
    fn the_cylinder_limits_distance_and_height() {
        let f = Geofence {
            max_hor_m: 50.0,
            max_ver_m: 20.0,
            ..Default::default()
        };
        assert!(f.contains([30.0, 30.0], Some(19.0)));
        assert!(!f.contains([40.0, 40.0], Some(10.0)));
        assert!(!f.contains([0.0, 0.0], Some(21.0)));
        assert!(f.contains([0.0, 0.0], None));
        assert!(Geofence::default().contains([1e6, 1e6], Some(1e4)));
    }

    #[test]
    fn polygons_contain_by_ray_casting() {
        let sq = square([0.0, 0.0], 10.0);
        assert!(polygon_contains(&sq, [0.0, 0.0]));
        assert!(polygon_contains(&sq, [9.9, -9.9]));
        assert!(!polygon_contains(&sq, [10.1, 0.0]));
        // a concave L: the notch is outside
        let l = vec![
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 4.0],
            [4.0, 4.0],
            [4.0, 10.0],
            [0.0, 10.0],
        ];
        assert!(polygon_contains(&l, [2.0, 8.0]));
        assert!(polygon_contains(&l, [8.0, 2.0]));
        assert!(!polygon_contains(&l, [8.0, 8.0]));
        assert!(!polygon_contains(&l[..2], [1.0, 0.0]));
    }

    #[test]
    fn inclusions_union_and_exclusions_cut_holes() {
        let f = Geofence {
            zones: Arc::new(vec![
                Zone::InclusionPolygon(square([0.0, 0.0], 10.0)),
                Zone::InclusionCircle {
                    center: [30.0, 0.0],
                    radius: 5.0,
                },
                Zone::ExclusionCircle {
                    center: [5.0, 5.0],
                    radius: 2.0,
                },
                Zone::ExclusionPolygon(square([-5.0, -5.0], 1.0)),
            ]),
            ..Default::default()
        };
        assert!(f.contains([0.0, 0.0], None));
        assert!(f.contains([32.0, 1.0], None), "second inclusion");
        assert!(!f.contains([20.0, 0.0], None), "between the inclusions");
        assert!(!f.contains([5.5, 5.5], None), "exclusion circle");
        assert!(!f.contains([-5.0, -5.0], None), "exclusion polygon");
        assert!(!f.segment_inside([0.0, 0.0], [30.0, 0.0], None));
        assert!(f.segment_inside([-8.0, 0.0], [8.0, 0.0], None));
    }

    #[test]
    fn excess_measures_how_far_outside() {
        let f = Geofence {
            max_hor_m: 50.0,
            max_ver_m: 20.0,
            zones: Arc::new(vec![
                Zone::InclusionPolygon(square([0.0, 0.0], 30.0)),
                Zone::ExclusionCircle {
                    center: [10.0, 0.0],
                    radius: 5.0,
                },
            ]),
            ..Default::default()
        };
        assert_eq!(f.excess([0.0, 0.0], 10.0), [0.0, 0.0]);
        assert!((f.excess([0.0, 0.0], 23.0)[1] - 3.0).abs() < 1e-12);
        // 2 m into the exclusion circle
        assert!((f.excess([7.0, 0.0], 5.0)[0] - 2.0).abs() < 1e-12);
        // 4 m outside the inclusion square (the cylinder is further)
        assert!((f.excess([0.0, 34.0], 5.0)[0] - 4.0).abs() < 1e-12);
        // beyond the cylinder too: the larger counts
        assert!((f.excess([0.0, 55.0], 5.0)[0] - 25.0).abs() < 1e-12);
        for p in [
            [7.0, 0.0],
            [0.0, 34.0],
            [0.0, 0.0],
            [29.0, 29.0],
            [31.0, 0.0],
        ] {
            for z in [0.0, 19.0, 21.0] {
                let e = f.excess(p, z);
                assert_eq!(f.contains(p, Some(z)), e == [0.0, 0.0], "{p:?} {z}");
            }
        }
    }

    #[test]
    fn only_exclusions_leave_the_rest_open() {
        let f = Geofence {
            zones: Arc::new(vec![Zone::ExclusionCircle {
                center: [0.0, 100.0],
                radius: 10.0,
            }]),
            ..Default::default()
        };
        assert!(f.contains([500.0, -500.0], None));
        assert!(!f.contains([0.0, 95.0], None));
    }
}
