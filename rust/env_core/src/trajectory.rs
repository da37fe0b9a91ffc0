//! The tangential path: where the sensor is along the track at time t (the robot holds it exactly).

use crate::config::{TrajectoryConfig, TrajectoryKind};

/// Position and progress along the configured path with a smooth start-up ramp.
#[derive(Debug, Clone)]
pub struct Trajectory {
    cfg: TrajectoryConfig,
    speed_m_s: f64,
    length_m: f64,
}

impl Trajectory {
    pub fn new(cfg: &TrajectoryConfig) -> Self {
        let length_m = match cfg.kind {
            TrajectoryKind::Line => cfg.line_length_m,
            TrajectoryKind::Circle => 2.0 * std::f64::consts::PI * cfg.circle_radius_m,
        };
        Self { cfg: cfg.clone(), speed_m_s: cfg.speed_mm_s / 1000.0, length_m }
    }

    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    pub fn speed_m_s(&self) -> f64 {
        self.speed_m_s
    }

    /// Arc length travelled at time t: a linear velocity ramp over `ramp_s`, then constant speed.
    pub fn distance_at(&self, t: f64) -> f64 {
        let (v, r) = (self.speed_m_s, self.cfg.ramp_s);
        let s = if t <= 0.0 {
            0.0
        } else if t < r {
            0.5 * v * t * t / r
        } else {
            0.5 * v * r + v * (t - r)
        };
        s.min(self.length_m)
    }

    /// Time at which the path is complete.
    pub fn duration_s(&self) -> f64 {
        self.length_m / self.speed_m_s + 0.5 * self.cfg.ramp_s
    }

    /// Fraction of the path done at time t, 0–1.
    pub fn progress_at(&self, t: f64) -> f64 {
        if t >= self.duration_s() {
            1.0 // exactly, not the rounding of distance / length
        } else {
            self.distance_at(t) / self.length_m
        }
    }

    /// Point (x, y) of the path at arc length s.
    pub fn point_at_distance(&self, s: f64) -> [f64; 2] {
        match self.cfg.kind {
            TrajectoryKind::Line => [self.cfg.line_start_m[0] + s, self.cfg.line_start_m[1]],
            TrajectoryKind::Circle => {
                let [cx, cy] = self.cfg.circle_centre_m;
                let r = self.cfg.circle_radius_m;
                // Starts at the circle's −y point so the first motion is along +x, as on the line.
                let a = s / r - std::f64::consts::FRAC_PI_2;
                [cx + r * a.cos(), cy + r * a.sin()]
            }
        }
    }

    pub fn point_at(&self, t: f64) -> [f64; 2] {
        self.point_at_distance(self.distance_at(t))
    }
}
