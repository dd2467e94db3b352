//! Scene points of Gaze tasks estimated live, for a pool that gives none
//! (`Task::point_known`): the streaming form of `analyze`'s estimate.
//!
//! A Gaze task drives the image point `s` of its scene point to the image
//! centre at its rate (eq. 8 with target 0): `ṡ = −λ s`. For a candidate
//! point `p`, the window's outputs give `s(p)` (the camera at the sample's
//! configuration) and `ṡ(p) = A(p) v + B(p) ω` (the camera's velocity
//! `(v, ω) = J_cam q̇` from the smoothed joint velocities at the Jacobian
//! configuration, [`crate::task::image_point`]); the point is the one
//! whose image moves toward the centre at one rate best, the least
//! `Σ‖ṡ + λ s‖² / Σ‖ṡ‖²` over `λ ≥ 0`. The batch takes the point on the
//! recording's last optical axis, where a gaze has converged by the end;
//! a window that ends while the gaze still turns has no such axis, so the
//! point is searched in three coordinates: its image coordinates `(x, y)`
//! at the newest output and its depth `d` along that camera's axis,
//! `p = c + R (x, y, 1) d`.
//!
//! The estimate is made when a segment (the window since the last switch)
//! has [`GAZE_MIN`] s of outputs, again each time it has grown by half, and
//! every [`GAZE_PERIOD`] s; when it moves (by [`GAZE_MOVED`] in the image
//! or a fifth in depth) the Gaze's rows and feature are remade at every
//! raw sample from its camera (kept per sample,
//! [`crate::recognize::samples::Camera`]) and the window is rebuilt over
//! the segment, as after a switch but without one: the hypothesis held
//! meanwhile is kept.

use nalgebra::{Matrix3, Vector3};

use super::switch::SWITCH_CONFIDENCE;
use super::Stream;
use crate::linalg::basis::axpy;
use crate::linalg::minimize::nelder_mead;
use crate::recognize::noise::NoiseModel;
use crate::recognize::samples::{gaze_from_camera, Camera};
use crate::task::image_point;

/// The estimates of the Gaze tasks without a scene point.
#[derive(Debug, Clone, Default)]
pub(super) struct Estimates {
    /// Per such task ([`Stream::gazes`]), the point in use (`None`: the
    /// pool's placeholder).
    points: Vec<Option<Vector3<f64>>>,
    /// The segment, outputs and newest output's time of the last estimate.
    last: Option<(usize, usize, f64)>,
}

impl Estimates {
    /// A new session: its first segment is estimated afresh (the points
    /// stay, the scene's).
    pub(super) fn restart(&mut self) {
        self.last = None;
    }
}

/// Outputs of a segment before its first estimate (s).
const GAZE_MIN: f64 = 0.1;

/// Longest time between two estimates of a segment (s).
const GAZE_PERIOD: f64 = 0.25;

/// Image displacement (rad, at the newest camera) of an estimate that
/// moves the point in use.
const GAZE_MOVED: f64 = 0.01;

/// How much less than the point in use's an estimate's score must be to
/// replace it: a noise-level difference does not rebuild the window.
const GAZE_BETTER: f64 = 0.5;

/// The share of the cameras' rotation's effect on an image point (its
/// `Σ‖B ω‖²`) below which the point's image stands still: a Gaze held
/// converged, without noise.
const GAZE_STILL: f64 = 1e-2;

/// Outputs an estimate reads at most (evenly spaced over the window).
const GAZE_SAMPLES: usize = 200;

/// Image coordinates searched (`|x|, |y|`, about 56°).
const GAZE_FIELD: f64 = 1.5;

/// Depths searched (m).
const GAZE_DEPTHS: (f64, f64) = (0.2, 20.0);

/// The search's grid: steps across the image coordinates, depths (evenly
/// in log depth), and the grid's best points the simplex starts from, for
/// at most this many evaluations each.
const GAZE_GRID: usize = 12;
const GAZE_GRID_DEPTHS: usize = 3;
const GAZE_STARTS: usize = 3;
const GAZE_EVALUATIONS: usize = 300;

/// One output as an estimate reads it: its sample's camera and the
/// camera's velocity at its Jacobian configuration (linear, angular;
/// world axes).
struct View<'a> {
    camera: &'a Camera,
    linear: Vector3<f64>,
    angular: Vector3<f64>,
}

impl Stream {
    /// The estimated scene point of each Gaze task without one (pool index
    /// and point), once estimated.
    pub fn gaze_points(&self) -> Vec<(usize, Vector3<f64>)> {
        self.gazes
            .iter()
            .zip(&self.gaze.points)
            .filter_map(|(&t, p)| p.map(|p| (t, p)))
            .collect()
    }

    /// At a hop: the Gaze points estimated when due, and the window
    /// rebuilt if one moved.
    pub(super) fn estimate_gazes(&mut self) {
        if self.gazes.is_empty() {
            return;
        }
        let dt = self.period();
        let nw = self.outs.len();
        let Some(newest) = self.outs.back().map(|o| o.t) else {
            return;
        };
        if (nw as f64) * dt < GAZE_MIN || nw < 2 * self.settings.min_samples {
            return;
        }
        let due = match self.gaze.last {
            Some((segment, outputs, t)) if segment == self.segment => {
                2 * nw >= 3 * outputs || newest - t >= GAZE_PERIOD
            }
            _ => true,
        };
        if !due {
            return;
        }
        self.gaze.last = Some((self.segment, nw, newest));
        self.gaze.points.resize(self.gazes.len(), None);
        let mut moved = false;
        for g in 0..self.gazes.len() {
            let Some((p, image, better)) = self.estimate_gaze(g) else {
                continue;
            };
            let keep = !better || self.gaze.points[g].is_some_and(|c| !moves(&image, &c, &p));
            if !keep {
                self.gaze.points[g] = Some(p);
                self.pool.set_gaze_point(self.gazes[g], &p);
                moved = true;
            }
        }
        if moved {
            self.regaze();
        }
    }

    /// Gaze `g`'s point estimated over the window (module doc), and the
    /// newest output's camera (rotation, position) it is placed from.
    #[allow(clippy::type_complexity)]
    fn estimate_gaze(
        &self,
        g: usize,
    ) -> Option<(Vector3<f64>, (Matrix3<f64>, Vector3<f64>), bool)> {
        let n = self.n;
        let nw = self.outs.len();
        let stride = nw.div_ceil(GAZE_SAMPLES).max(1);
        let mut views = Vec::with_capacity(nw / stride + 1);
        let mut qd = vec![0.0; n];
        for o in self.outs.iter().rev().step_by(stride) {
            let raw = self.raw(o.raw);
            let Some(cam) = raw.cameras.get(g) else {
                continue;
            };
            let Some((_, kernel)) = self.kernels.get(o.before).and_then(|k| k.as_ref()) else {
                continue;
            };
            qd.fill(0.0);
            let mut known = true;
            for (c, j) in kernel.iter().zip(o.first..) {
                let r = &self.raws[j - self.raw_base];
                if r.p.len() < n {
                    known = false;
                    break;
                }
                axpy(*c, &r.p[..n], &mut qd);
            }
            if !known {
                continue;
            }
            let jc = &cam.at.2;
            let mut twist = [0.0; 6];
            for (k, x) in qd.iter().enumerate() {
                for (i, t) in twist.iter_mut().enumerate() {
                    *t += jc[(i, k)] * x;
                }
            }
            views.push(View {
                camera: cam,
                linear: Vector3::new(twist[0], twist[1], twist[2]),
                angular: Vector3::new(twist[3], twist[4], twist[5]),
            });
        }
        // views[0] is the newest output's
        let newest = views
            .first()
            .map(|v| (v.camera.rotation, v.camera.position))?;
        if views.len() < self.settings.min_samples {
            return None;
        }
        if let Some(c) = self.gaze.points[g] {
            if !self.image_moves(&views, &c) {
                return None;
            }
        }
        let place =
            |x: f64, y: f64, depth: f64| newest.1 + newest.0 * Vector3::new(x, y, 1.0) * depth;
        let score =
            |x: f64, y: f64, log_depth: f64| alignment(&views, &place(x, y, log_depth.exp()));
        // a grid of image coordinates at a few depths, then the simplex
        // from its best few points (the score's valley is narrow and bent)
        let (lo, hi) = (GAZE_DEPTHS.0.ln(), GAZE_DEPTHS.1.ln());
        let step = 2.0 * GAZE_FIELD / GAZE_GRID as f64;
        let mut starts: Vec<([f64; 3], f64)> = Vec::new();
        for k in 0..GAZE_GRID_DEPTHS {
            let d = lo + (hi - lo) * (k as f64 + 0.5) / GAZE_GRID_DEPTHS as f64;
            for i in 0..=GAZE_GRID {
                for j in 0..=GAZE_GRID {
                    let x = [
                        -GAZE_FIELD + step * i as f64,
                        -GAZE_FIELD + step * j as f64,
                        d,
                    ];
                    starts.push((x, score(x[0], x[1], x[2])));
                }
            }
        }
        starts.sort_by(|a, b| a.1.total_cmp(&b.1));
        let scale = [
            0.5 * step,
            0.5 * step,
            0.5 * (hi - lo) / GAZE_GRID_DEPTHS as f64,
        ];
        let best = starts
            .iter()
            .take(GAZE_STARTS)
            .map(|(x, _)| {
                nelder_mead(
                    |p: &[f64; 3]| score(p[0], p[1], p[2].clamp(lo, hi)),
                    *x,
                    scale,
                    GAZE_EVALUATIONS,
                    1e-12,
                )
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        let best = (best.0[0], best.0[1], best.0[2].clamp(lo, hi), best.1);
        // a point is seen only where its image moves beyond the noise (a
        // Gaze held converged keeps its point still while the camera
        // moves; nothing moves the estimate then)
        let p = place(best.0, best.1, best.2.exp());
        if !self.image_moves(&views, &p) {
            return None;
        }
        // the point in use stays unless the estimate explains the window
        // clearly better ([`GAZE_BETTER`])
        let current = self.gaze.points[g].map_or(f64::INFINITY, |c| alignment(&views, &c));
        best.3
            .is_finite()
            .then_some((p, newest, best.3 < GAZE_BETTER * current))
    }

    /// Whether the image of scene point `p` moves beyond the noise over
    /// `views`: `Σ‖ṡ‖²` against what the velocity noise gives through the Gaze's
    /// rows there, at [`SWITCH_CONFIDENCE`], and beyond [`GAZE_STILL`] of
    /// what the cameras' rotation alone would do to it.
    fn image_moves(&self, views: &[View], p: &Vector3<f64>) -> bool {
        let (mut motion, mut trace, mut turn) = (0.0, 0.0, 0.0);
        for v in views {
            let (a, b, _) = image_point(&v.camera.at.0, &v.camera.at.1, p);
            motion += (a * v.linear + b * v.angular).norm_squared();
            turn += (b * v.angular).norm_squared();
            trace += gaze_from_camera(v.camera, p).0.norm_squared();
        }
        let noise = NoiseModel {
            samples: views.len() as f64,
            ..self.noise_model()
        };
        motion > noise.upper(trace, 2.0, SWITCH_CONFIDENCE) && motion > GAZE_STILL * turn
    }

    /// The Gaze rows and features of every raw sample at the points in use,
    /// and the window rebuilt over the segment (no switch: the hypothesis,
    /// the prior and the window's peak stay).
    fn regaze(&mut self) {
        let (n, rows) = (self.n, self.rows);
        let points: Vec<(usize, usize, Vector3<f64>)> = (0..self.gazes.len())
            .filter_map(|g| self.gaze.points[g].map(|p| (g, self.gazes[g], p)))
            .collect();
        let count = self.gazes.len();
        for raw in self.raws.iter_mut() {
            if !raw.evaluated || raw.cameras.len() != count {
                continue;
            }
            for &(g, task, p) in &points {
                let (j, uv) = gaze_from_camera(&raw.cameras[g], &p);
                let a = self.offsets[task];
                for c in 0..n {
                    for r in 0..2 {
                        raw.jac[c * rows + a + r] = j[(r, c)];
                    }
                }
                raw.features[task].linear = Vector3::new(uv[0], uv[1], 0.0);
                raw.jn2[task] = j.norm_squared();
            }
        }
        self.stop_caches.clear();
        let (peak, converged) = (self.peak_rate, self.converged);
        let at = self.segment.max(self.raw_base);
        self.restart_window(at);
        if let Some(newest) = self.newest() {
            for k in self.raw_base..newest {
                if !self.raw(k).u.is_empty() {
                    self.increment(k);
                }
            }
        }
        self.rebuild_outputs(at);
        self.peak_rate = peak;
        self.converged = converged;
        // a segment older than the raw samples kept restarts at the
        // oldest: it is the same segment
        if let Some(last) = self.gaze.last.as_mut() {
            last.0 = self.segment;
        }
    }
}

/// How far a Gaze's image point `s` is from moving toward the image
/// centre at one rate over `views`, for scene point `p`: the least
/// `Σ‖ṡ + λ s‖² / Σ‖ṡ‖²` over `λ ≥ 0` (infinite with the point behind or
/// at a camera).
fn alignment(views: &[View], p: &Vector3<f64>) -> f64 {
    let (mut ee, mut es, mut ss) = (0.0, 0.0, 0.0);
    for v in views {
        let c = v.camera;
        if (c.rotation.transpose() * (p - c.position)).z < 0.05 {
            return f64::INFINITY;
        }
        let (a, b, _) = image_point(&c.at.0, &c.at.1, p);
        let e = a * v.linear + b * v.angular;
        let (_, _, [x, y]) = image_point(&c.rotation, &c.position, p);
        ee += e.norm_squared();
        es += e.x * x + e.y * y;
        ss += x * x + y * y;
    }
    if ee <= 0.0 || ss <= 0.0 {
        return f64::INFINITY;
    }
    let lambda = (-es / ss).max(0.0);
    (ee + 2.0 * lambda * es + lambda * lambda * ss) / ee
}

/// Whether `p` is [`GAZE_MOVED`] from `current` in the image of `camera`
/// (rotation, position), or a fifth nearer or farther.
fn moves(camera: &(Matrix3<f64>, Vector3<f64>), current: &Vector3<f64>, p: &Vector3<f64>) -> bool {
    let local = |x: &Vector3<f64>| camera.0.transpose() * (x - camera.1);
    let (a, b) = (local(current), local(p));
    if a.z <= 0.0 || b.z <= 0.0 {
        return true;
    }
    let shift = ((a.x / a.z - b.x / b.z).powi(2) + (a.y / a.z - b.y / b.z).powi(2)).sqrt();
    shift > GAZE_MOVED || (b.z / a.z).ln().abs() > 0.2
}
