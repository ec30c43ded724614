//! Greedy choice of the next captures (docs/planning.md#the-criteria): each pick is the candidate
//! of the largest gain over the representative texels r, weighted by their area shares,
//!
//!   D-optimal:  gain(c) = Σ_r share_r · ln(1 + w_rc · j_rcᵀ M_r⁻¹ j_rc),
//!               the increase of Σ share·log det M (every parameter, each texel relative to itself);
//!   A (σ, k):   gain(c) = Σ_r share_r · (Δvar σ_rc / V_σ + Δvar k_rc / V_k),
//!               the relative decrease of the area-mean variances V_σ = Σ share·(M_r⁻¹)_σσ and V_k
//!               (the squared RMS errors of the maps, which the figures measure),
//!
//! then every M_r takes the pick in (M_r += w_rc j_rc j_rcᵀ) before the next. A representative
//! whose predicted pixel would saturate gains nothing from the capture; a capture that would
//! saturate some is also tried at the exposure that saturates none (`Camera::shortened`), the
//! better of the two kept. Greedy selection of a D-optimal design is the classical sequential
//! construction (Wynn 1970; Fedorov 1972); its value is within 1 − 1/e of the best for a
//! submodular gain such as this one (Nemhauser, Wolsey & Fisher 1978).

use glam::DVec3;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use super::camera::Camera;
use super::candidates::{same_capture, vectors};
use super::information::{gain, jacobian, variance_reduction, Information};
use super::representatives::Representative;
use crate::model::ObservationGeometry;
use crate::plan::Capture;

/// The prior's share of a typical candidate's information about each parameter: it keeps
/// log det finite where the captures so far do not determine a texel (the seed's first few) and
/// changes nothing once they do.
pub const PRIOR: f64 = 1e-3;

/// A capture already in the set: its directions and exposure (None: a radiometer's, weight 1).
#[derive(Clone, Copy, Debug)]
pub struct Taken {
    pub light: DVec3,
    pub view: DVec3,
    pub exposure: Option<f64>,
}

/// One chosen capture.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Pick {
    /// Its index among the candidates.
    pub candidate: usize,
    pub capture: Capture,
    /// The exposure to take it at (None without a camera).
    pub exposure: Option<f64>,
    /// What the criterion expects it to gain: D, the increase of the area-weighted log det of the
    /// representatives' information, nats (exp(gain): by how much the confidence ellipsoids'
    /// squared volume shrinks); A, the relative decrease of the mean variance of σ plus that of k.
    pub gain: f64,
    /// The area share of the representatives it would saturate at that exposure.
    pub saturated_share: f64,
}

/// What a pick maximizes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Criterion {
    /// The area-weighted increase of log det of each texel's information (σ, k and ln a).
    D,
    /// The relative decrease of the area-mean variances of σ and of k: the default, as it reaches
    /// a given accuracy of the σ and k maps in fewer captures (BENCHMARKS.md).
    #[default]
    A,
}

impl Criterion {
    pub const ALL: [Criterion; 2] = [Criterion::D, Criterion::A];

    pub fn name(self) -> &'static str {
        match self {
            Criterion::D => "d",
            Criterion::A => "a",
        }
    }
}

/// Each representative's current covariance, and the A-criterion's normalization.
struct State {
    inverses: Vec<Matrix3<f64>>,
    /// V_σ and V_k: the area-mean variances.
    mean_variance: (f64, f64),
}

impl State {
    fn of(information: &[Information], representatives: &[Representative]) -> State {
        let inverses: Vec<Matrix3<f64>> =
            information.iter().map(|m| m.inverse().unwrap_or_else(Matrix3::zeros)).collect();
        let mean = |i: usize| inverses.iter().zip(representatives).map(|(c, r)| r.share * c[(i, i)]).sum::<f64>();
        let mean_variance = (mean(0).max(1e-300), mean(1).max(1e-300));
        State { inverses, mean_variance }
    }
}

/// What the planner chooses from.
#[derive(Clone, Copy, Debug)]
pub struct Problem<'a> {
    pub representatives: &'a [Representative],
    pub taken: &'a [Taken],
    pub candidates: &'a [Capture],
    /// None: measurements of equal weight that never saturate (a radiometer).
    pub camera: Option<Camera>,
    /// Candidates the same as a capture taken up to a rotation about the normal count as taken
    /// (far-field sets); else only the same directions do.
    pub isotropic: bool,
    pub criterion: Criterion,
}

/// A candidate's gain at its better exposure, and the share it saturates there.
#[derive(Clone, Copy, Debug)]
struct Scored {
    gain: f64,
    exposure: Option<f64>,
    saturated: f64,
}

/// One candidate's prediction for one representative at unit exposure: y and j over (σ, k, ln a).
#[derive(Clone, Copy)]
struct Row {
    y: f64,
    bright: f64,
    j: Vector3<f64>,
}

impl Problem<'_> {
    fn weight(&self, y: f64, exposure: Option<f64>) -> f64 {
        match (self.camera, exposure) {
            (Some(c), Some(e)) => c.weight(y, e),
            _ => 1.0,
        }
    }

    fn saturates(&self, bright: f64, exposure: Option<f64>) -> bool {
        match (self.camera, exposure) {
            (Some(c), Some(e)) => c.saturates(bright, e),
            _ => false,
        }
    }

    /// The candidates the set has not taken yet.
    pub fn available(&self) -> Vec<bool> {
        let taken: Vec<(DVec3, DVec3)> = self.taken.iter().map(|t| (t.light, t.view)).collect();
        self.candidates
            .par_iter()
            .map(|c| {
                let v = vectors(c);
                v.0.z > 0.0 && !taken.iter().any(|&t| same_capture(t, v, self.isotropic))
            })
            .collect()
    }

    /// Each representative's information from the captures taken, and the prior.
    fn information(&self, rows: &[Vec<Row>]) -> Vec<Information> {
        let planned = self.camera.map(|c| c.exposure);
        self.representatives
            .iter()
            .zip(rows)
            .map(|(rep, rows)| {
                let p = rep.params();
                let bright = super::information::Params { scale: rep.bright_scale, ..p };
                let mut m = Information::zero();
                for t in self.taken {
                    let g = ObservationGeometry::new(t.light, t.view);
                    let (y, j) = jacobian(&g, &p);
                    if !self.saturates(jacobian(&g, &bright).0, t.exposure) {
                        m.add(&j, self.weight(y, t.exposure));
                    }
                }
                // A typical candidate's information per parameter, at the planned exposure.
                let typical = rows.iter().map(|r| self.weight(r.y, planned) * r.j.norm_squared()).sum::<f64>()
                    / (3.0 * rows.len().max(1) as f64);
                m.0 += Information::isotropic(PRIOR * typical.max(1e-300)).0;
                m
            })
            .collect()
    }

    /// The gain of candidate `c` at exposure `e`, and the share it saturates.
    fn gain_at(&self, state: &State, rows: &[Vec<Row>], c: usize, e: Option<f64>) -> (f64, f64) {
        let (mut total, mut saturated) = (0.0, 0.0);
        let (vs, vk) = state.mean_variance;
        for ((rep, inv), rows) in self.representatives.iter().zip(&state.inverses).zip(rows) {
            let row = &rows[c];
            if self.saturates(row.bright, e) {
                saturated += rep.share;
                continue;
            }
            let w = self.weight(row.y, e);
            total += rep.share
                * match self.criterion {
                    Criterion::D => gain(inv, &row.j, w),
                    Criterion::A => {
                        let (ds, dk) = variance_reduction(inv, &row.j, w);
                        ds / vs + dk / vk
                    }
                };
        }
        (total, saturated)
    }

    /// The better of the planned exposure and the shortened one for candidate `c`.
    fn best_exposure(&self, state: &State, rows: &[Vec<Row>], c: usize) -> Scored {
        let planned = self.camera.map(|cam| cam.exposure);
        let (gain, saturated) = self.gain_at(state, rows, c, planned);
        let mut best = Scored { gain, exposure: planned, saturated };
        if let Some(cam) = self.camera {
            let peak = rows.iter().map(|r| r[c].bright).fold(0.0, f64::max);
            if let Some(e) = cam.shortened(peak) {
                let (gain, saturated) = self.gain_at(state, rows, c, Some(e));
                if gain > best.gain {
                    best = Scored { gain, exposure: Some(e), saturated };
                }
            }
        }
        best
    }
}

/// Every candidate's prediction for every representative (representative-major).
fn rows(problem: &Problem<'_>, geometry: &[(DVec3, DVec3)]) -> Vec<Vec<Row>> {
    problem
        .representatives
        .par_iter()
        .map(|rep| {
            let p = rep.params();
            let bright = super::information::Params { scale: rep.bright_scale, ..p };
            geometry
                .iter()
                .map(|&(l, v)| {
                    let g = ObservationGeometry::new(l, v);
                    let (y, j) = jacobian(&g, &p);
                    Row { y, bright: jacobian(&g, &bright).0, j }
                })
                .collect()
        })
        .collect()
}

/// The next `count` captures of `problem`, greedily (fewer where fewer candidates gain anything).
pub fn choose(problem: &Problem<'_>, count: usize) -> Vec<Pick> {
    let mut available = problem.available();
    let geometry: Vec<(DVec3, DVec3)> = problem.candidates.iter().map(vectors).collect();
    let rows = rows(problem, &geometry);
    let mut information = problem.information(&rows);
    let mut picks = Vec::with_capacity(count);
    while picks.len() < count {
        let state = State::of(&information, problem.representatives);
        let scored: Vec<Option<Scored>> = (0..problem.candidates.len())
            .into_par_iter()
            .map(|c| available[c].then(|| problem.best_exposure(&state, &rows, c)))
            .collect();
        // The largest gain, the first candidate of it on a tie: the same picks on every run.
        let mut best: Option<(usize, Scored)> = None;
        for (c, s) in scored.into_iter().enumerate() {
            if let Some(s) = s.filter(|s| s.gain > 0.0) {
                if best.is_none_or(|(_, b)| s.gain > b.gain) {
                    best = Some((c, s));
                }
            }
        }
        let Some((c, Scored { gain: g, exposure, saturated })) = best else { break };
        for (m, rows) in information.iter_mut().zip(&rows) {
            let row = &rows[c];
            if !problem.saturates(row.bright, exposure) {
                m.add(&row.j, problem.weight(row.y, exposure));
            }
        }
        for (a, &v) in available.iter_mut().zip(&geometry) {
            *a = *a && !same_capture(v, geometry[c], problem.isotropic);
        }
        picks.push(Pick {
            candidate: c,
            capture: problem.candidates[c],
            exposure,
            gain: g,
            saturated_share: saturated,
        });
    }
    picks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Angles;
    use crate::planning::candidates::face_pairs;

    fn rep(sigma: f64, k: f64, scale: f64, share: f64) -> Representative {
        Representative { sigma, k, scale, bright_scale: scale, share, texels: 1 }
    }

    fn taken_of(captures: &[crate::plan::CaptureDegrees], exposure: Option<f64>) -> Vec<Taken> {
        captures
            .iter()
            .map(|&((ti, pi), (tr, pr))| Taken {
                light: Angles { theta: ti, phi: pi }.direction(),
                view: Angles { theta: tr, phi: pr }.direction(),
                exposure,
            })
            .collect()
    }

    /// The area-weighted log det of the representatives' information (with the prior) after
    /// adding `extra` at `exposure`, computed from scratch by determinants.
    fn brute_log_det(problem: &Problem<'_>, extra: &[(usize, Option<f64>)]) -> f64 {
        let geometry: Vec<(DVec3, DVec3)> = problem.candidates.iter().map(vectors).collect();
        let rows = rows(problem, &geometry);
        let information = problem.information(&rows);
        problem
            .representatives
            .iter()
            .zip(information)
            .zip(&rows)
            .map(|((rep, mut m), rows)| {
                for &(c, e) in extra {
                    if !problem.saturates(rows[c].bright, e) {
                        m.add(&rows[c].j, problem.weight(rows[c].y, e));
                    }
                }
                rep.share * m.log_det()
            })
            .sum()
    }

    /// Each pick is the candidate of largest log det increase found by evaluating every candidate's
    /// determinant, and the gains it reports add up to the increase of the whole sequence.
    #[test]
    fn greedy_picks_are_the_brute_force_argmax_of_log_det() {
        let reps = [rep(0.35, 0.03, 0.4, 0.6), rep(0.1, 0.3, 0.9, 0.3), rep(0.42, 0.01, 0.5, 0.1)];
        let candidates = face_pairs(10).unwrap();
        for (seeded, camera) in [(0, None), (3, Some(Camera::at(1.0))), (6, Some(Camera::at(1.0)))] {
            let taken = taken_of(&crate::planning::seed::SEED[..seeded], camera.map(|c| c.exposure));
            let problem = Problem {
                representatives: &reps,
                taken: &taken,
                candidates: &candidates,
                camera,
                isotropic: true,
                criterion: Criterion::D,
            };
            let picks = choose(&problem, 4);
            assert_eq!(picks.len(), 4);
            let mut so_far: Vec<(usize, Option<f64>)> = Vec::new();
            for pick in &picks {
                let before = brute_log_det(&problem, &so_far);
                let brute_gain = |c: usize| {
                    let mut with = so_far.clone();
                    with.push((c, pick.exposure));
                    brute_log_det(&problem, &with) - before
                };
                let mut best = (f64::NEG_INFINITY, 0);
                for c in 0..candidates.len() {
                    let v = vectors(&candidates[c]);
                    let repeat = taken.iter().any(|t| same_capture((t.light, t.view), v, true))
                        || so_far.iter().any(|&(o, _)| same_capture(vectors(&candidates[o]), v, true));
                    if !repeat && brute_gain(c) > best.0 {
                        best = (brute_gain(c), c);
                    }
                }
                // The same candidate, or one of the same gain (a rotation of it: ties to rounding).
                let picked = brute_gain(pick.candidate);
                let tol = 1e-9 * (1.0 + best.0.abs());
                assert!(picked >= best.0 - tol, "seeded {seeded}: {pick:?} gains {picked}; brute force {best:?}");
                assert!((pick.gain - picked).abs() <= tol, "{} vs {picked}", pick.gain);
                so_far.push((pick.candidate, pick.exposure));
            }
            let total: f64 = picks.iter().map(|p| p.gain).sum();
            let brute = brute_log_det(&problem, &so_far) - brute_log_det(&problem, &[]);
            assert!((total - brute).abs() <= 1e-8 * (1.0 + brute.abs()), "{total} vs {brute}");
            // Gains fall: each pick is worth at most what the one before was (submodularity).
            assert!(picks.windows(2).all(|w| w[1].gain <= w[0].gain * (1.0 + 1e-9)), "{picks:?}");
        }
    }

    /// The A-criterion's gain of each pick is the relative decrease of the area-mean variances of σ
    /// and k that inverting the information before and after the pick gives.
    #[test]
    fn a_criterion_gains_are_the_brute_force_decrease_of_mean_variance() {
        let reps = [rep(0.35, 0.03, 0.4, 0.6), rep(0.1, 0.3, 0.9, 0.4)];
        let candidates = face_pairs(10).unwrap();
        let taken = taken_of(&crate::planning::seed::SEED, None);
        let problem = Problem {
            representatives: &reps,
            taken: &taken,
            candidates: &candidates,
            camera: None,
            isotropic: true,
            criterion: Criterion::A,
        };
        let geometry: Vec<(DVec3, DVec3)> = candidates.iter().map(vectors).collect();
        let rows = rows(&problem, &geometry);
        let mut information = problem.information(&rows);
        let mean = |info: &[Information], i: usize| -> f64 {
            info.iter().zip(&reps).map(|(m, r)| r.share * m.inverse().unwrap()[(i, i)]).sum()
        };
        for pick in choose(&problem, 3) {
            let before = (mean(&information, 0), mean(&information, 1));
            for (m, rows) in information.iter_mut().zip(&rows) {
                m.add(&rows[pick.candidate].j, 1.0);
            }
            let after = (mean(&information, 0), mean(&information, 1));
            let brute = (before.0 - after.0) / before.0 + (before.1 - after.1) / before.1;
            assert!(brute > 0.0 && (pick.gain - brute).abs() <= 1e-6 * brute, "{} vs {brute}", pick.gain);
        }
    }

    /// A capture taken, or the same up to a rotation about the normal, is never picked, nor is one
    /// picked twice.
    #[test]
    fn no_pick_repeats_a_capture() {
        let reps = [rep(0.3, 0.1, 1.0, 1.0)];
        let candidates = face_pairs(8).unwrap();
        let taken = taken_of(&crate::planning::seed::SEED, None);
        let problem = Problem {
            representatives: &reps,
            taken: &taken,
            candidates: &candidates,
            camera: None,
            isotropic: true,
            criterion: Criterion::D,
        };
        let picks = choose(&problem, 30);
        let mut seen: Vec<(DVec3, DVec3)> = taken.iter().map(|t| (t.light, t.view)).collect();
        for p in &picks {
            let v = vectors(&p.capture);
            assert!(!seen.iter().any(|&s| same_capture(s, v, true)), "{p:?} repeats");
            seen.push(v);
        }
    }

    /// A glossy texel's mirror captures saturate at the planned exposure: a camera that cannot
    /// take them shorter never picks one that saturates the only texel; one that can takes them
    /// shorter, and no pick is predicted to saturate what it counts on.
    #[test]
    fn picks_respect_saturation() {
        let glossy = [rep(0.1, 0.3, 1.0, 1.0)];
        let candidates = face_pairs(24).unwrap();
        let planned = 1.0;
        let peak = |c: &Capture| {
            let (l, v) = vectors(c);
            jacobian(&ObservationGeometry::new(l, v), &glossy[0].params()).0
        };
        let fixed = Camera::at(planned);
        assert!(candidates.iter().any(|c| fixed.saturates(peak(c), planned)), "some candidates saturate");
        let taken = taken_of(&crate::planning::seed::SEED, Some(planned));
        let problem = Problem {
            representatives: &glossy,
            taken: &taken,
            candidates: &candidates,
            camera: Some(fixed),
            isotropic: true,
            criterion: Criterion::D,
        };
        let picks = choose(&problem, 12);
        assert!(!picks.is_empty());
        for p in &picks {
            assert_eq!(p.exposure, Some(planned));
            assert!(!fixed.saturates(peak(&p.capture), planned) && p.saturated_share == 0.0, "{p:?}");
        }
        let shorter = Camera { min_exposure: planned / 64.0, ..fixed };
        let problem = Problem { camera: Some(shorter), ..problem };
        let picks = choose(&problem, 12);
        assert!(picks.iter().any(|p| p.exposure.unwrap() < planned), "the mirror peaks, taken shorter: {picks:?}");
        for p in &picks {
            let e = p.exposure.unwrap();
            assert!((shorter.min_exposure..=planned).contains(&e));
            assert!(p.saturated_share > 0.0 || !shorter.saturates(peak(&p.capture), e), "{p:?}");
        }
    }
}
