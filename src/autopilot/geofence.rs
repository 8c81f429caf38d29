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
