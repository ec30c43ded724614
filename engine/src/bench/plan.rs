//! `tson bench plan`: what the adaptive plan (`planning`) saves. On simulated samples (the
//! paper's four and the mixed one, `simulate::Preset`, the simulator's noise), the σ and k error
//! against the truth after each capture of an adaptive run (the seed, then one greedy
//! pick after each refit), of the paper's 69 captures, and of equal-area plans of about as many
//! captures; the captures each needs to reach the paper's 69-capture accuracy; and the
//! planner's own time per pick for a large set, measured on its representative texels.
//!
//! Every plan is taken by the same simulated camera (`sim_camera`) at the same exposure, the one
//! `tson simulate` gives the paper's plan; only the adaptive picks may be taken shorter where the
//! planner predicts saturation (down to `DEFAULT_SHORTEST` of it).

use std::time::Instant;

use serde::Serialize;

use super::sim_camera::{capture, fit_shots, Shot, SimCamera};
use super::Spread;
use crate::fit::{FitResult, Status};
use crate::plan::{self, Capture, Plan, PAPER_INCIDENT};
use crate::planning::candidates::face_pairs;
use crate::planning::information::Params;
use crate::planning::seed::SEED;
use crate::planning::{choose, cluster, Camera, Criterion, Problem, Taken, DEFAULT_SHORTEST};
use crate::simulate::{truth, Preset};
use crate::Result;

#[derive(Clone, Debug)]
pub struct PlanBenchOptions {
    /// The simulated sets' side, texels.
    pub size: usize,
    pub noise: f64,
    /// Candidates: every pair of an equal-area sampling of this many faces.
    pub faces: usize,
    pub representatives: usize,
    /// Captures of each adaptive run (the seed included).
    pub budget: usize,
    /// The side of the set the planner's speed is measured on.
    pub timing_size: usize,
    pub seed: u64,
    pub criterion: Criterion,
}

impl Default for PlanBenchOptions {
    fn default() -> Self {
        PlanBenchOptions {
            size: 32,
            noise: 0.01,
            faces: 60,
            representatives: crate::planning::DEFAULT_REPRESENTATIVES,
            budget: 69,
            timing_size: 1024,
            seed: 1,
            criterion: Criterion::default(),
        }
    }
}

/// Errors against the truth after some captures: RMS and median |Δ| over every texel (a texel
/// whose fit failed counts with what it reports).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Accuracy {
    pub captures: usize,
    pub sigma_rms: f64,
    pub k_rms: f64,
    pub sigma_median: f64,
    pub k_median: f64,
}

impl Accuracy {
    /// At least as accurate as `other` in both σ and k (RMS).
    pub fn reaches(&self, other: &Accuracy) -> bool {
        self.sigma_rms <= other.sigma_rms && self.k_rms <= other.k_rms
    }
}

/// One sample's figures.
#[derive(Clone, Debug, Serialize)]
pub struct SampleRow {
    pub sample: String,
    pub paper: Accuracy,
    /// After each capture of the adaptive run, from the seed on.
    pub adaptive: Vec<Accuracy>,
    /// The equal-area plans (`tson plan --faces N` at the paper's incidences), by capture count.
    pub equal_area: Vec<Accuracy>,
    /// The fewest captures reaching the paper's 69-capture accuracy (None: not within the budget,
    /// or not among the equal-area plans measured).
    pub adaptive_needed: Option<usize>,
    pub equal_area_needed: Option<usize>,
    /// Adaptive picks taken shorter than the planned exposure.
    pub shortened_picks: usize,
    /// The picks of the adaptive run, in order.
    pub picks: Vec<Capture>,
    pub seconds: f64,
}

impl SampleRow {
    /// The adaptive run's accuracy after `n` captures.
    pub fn adaptive_at(&self, n: usize) -> Option<&Accuracy> {
        self.adaptive.iter().find(|a| a.captures == n)
    }

    /// The equal-area plan of the count nearest `n`.
    pub fn equal_area_near(&self, n: usize) -> Option<&Accuracy> {
        self.equal_area.iter().min_by_key(|a| a.captures.abs_diff(n))
    }
}

/// The planner's speed on a large set.
#[derive(Clone, Debug, Serialize)]
pub struct PickTiming {
    pub texels: usize,
    pub representatives: usize,
    pub candidates: usize,
    /// Clustering every texel into the representatives, once per planning step.
    pub clustering_s: Spread,
    /// One greedy pick on the representatives (a step of `picks` divided by `picks`).
    pub per_pick_s: Spread,
    pub picks: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct PlanBench {
    pub size: usize,
    pub noise: f64,
    pub faces: usize,
    pub candidates: usize,
    pub representatives: usize,
    pub budget: usize,
    pub criterion: Criterion,
    /// The paper's captures, and the target: the paper's accuracy with at most a third of them.
    pub paper_captures: usize,
    pub target_captures: usize,
    pub samples: Vec<SampleRow>,
    pub timing: PickTiming,
    pub seconds: f64,
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn accuracy(results: &[FitResult], camera: &SimCamera, captures: usize) -> Accuracy {
    let ds: Vec<f64> = results.iter().zip(&camera.texels).map(|(r, t)| (r.sigma - t.sigma).abs()).collect();
    let dk: Vec<f64> = results.iter().zip(&camera.texels).map(|(r, t)| (r.k - t.k).abs()).collect();
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    Accuracy {
        captures,
        sigma_rms: rms(&ds),
        k_rms: rms(&dk),
        sigma_median: quantile(ds, 0.5),
        k_median: quantile(dk, 0.5),
    }
}

/// The fitted parameters the planner clusters (the fits that determined something).
fn fitted(results: &[FitResult]) -> Vec<Params> {
    results
        .iter()
        .filter(|r| r.status != Status::InvalidInput && r.scale > 0.0)
        .map(|r| Params { sigma: r.sigma, k: r.k, scale: r.scale })
        .collect()
}

/// The adaptive run: the seed, then a pick after each refit, to `budget` captures.
fn adaptive(
    camera: &SimCamera,
    candidates: &[Capture],
    planned: Camera,
    o: &PlanBenchOptions,
) -> (Vec<Accuracy>, Vec<Capture>, usize) {
    let texels = camera.texels.len();
    let mut shots: Vec<Shot> = SEED.iter().map(|&c| camera.shoot(&capture(c), planned.exposure)).collect();
    let (mut curve, mut picks, mut shortened) = (Vec::new(), Vec::new(), 0);
    loop {
        let results = fit_shots(&shots, texels);
        curve.push(accuracy(&results, camera, shots.len()));
        if shots.len() >= o.budget {
            break;
        }
        let params = fitted(&results);
        if params.is_empty() {
            break;
        }
        let reps = cluster(&params, o.representatives);
        let taken: Vec<Taken> = shots
            .iter()
            .map(|s| Taken {
                light: s.capture.light.direction(),
                view: s.capture.view.direction(),
                exposure: Some(s.exposure),
            })
            .collect();
        let problem = Problem {
            representatives: &reps,
            taken: &taken,
            candidates,
            camera: Some(planned),
            isotropic: true,
            criterion: o.criterion,
        };
        let Some(pick) = choose(&problem, 1).pop() else { break };
        let exposure = pick.exposure.unwrap_or(planned.exposure);
        if exposure < planned.exposure {
            shortened += 1;
        }
        picks.push(pick.capture);
        shots.push(camera.shoot(&pick.capture, exposure));
    }
    (curve, picks, shortened)
}

/// Face counts whose equal-area plans (at the paper's three incidences) span 10 to 3 × 69 captures.
fn equal_area_plans() -> Result<Vec<Plan>> {
    let mut plans: Vec<Plan> = Vec::new();
    for faces in 2..=160 {
        let p = Plan::equal_area(faces, &PAPER_INCIDENT)?;
        let n = p.captures.len();
        let last = plans.last().map_or(0, |q| q.captures.len());
        // About 15 % apart, from 9 captures on: enough points for the curve at a bounded cost.
        if n >= 9 && n as f64 >= last as f64 * 1.15 && n <= 3 * 69 {
            plans.push(p);
        }
    }
    Ok(plans)
}

fn sample(preset: Preset, candidates: &[Capture], o: &PlanBenchOptions) -> Result<SampleRow> {
    let started = Instant::now();
    let camera = SimCamera::new(preset, o.size, o.noise, o.seed);
    let texels = camera.texels.len();
    let paper: Vec<Capture> = plan::paper69_degrees().into_iter().map(capture).collect();
    let exposure = camera.exposure_for(&paper);
    let shoot_all = |cs: &[Capture]| -> Vec<Shot> { cs.iter().map(|c| camera.shoot(c, exposure)).collect() };
    let paper_accuracy = accuracy(&fit_shots(&shoot_all(&paper), texels), &camera, paper.len());
    let planned = Camera { min_exposure: exposure * DEFAULT_SHORTEST, ..Camera::at(exposure) };
    let (curve, picks, shortened_picks) = adaptive(&camera, candidates, planned, o);
    let mut equal_area = Vec::new();
    let mut equal_area_needed = None;
    for p in equal_area_plans()? {
        let a = accuracy(&fit_shots(&shoot_all(&p.captures), texels), &camera, p.captures.len());
        equal_area.push(a);
        if a.reaches(&paper_accuracy) {
            equal_area_needed = Some(a.captures);
            break;
        }
    }
    Ok(SampleRow {
        sample: preset.name().to_string(),
        paper: paper_accuracy,
        adaptive_needed: curve.iter().find(|a| a.reaches(&paper_accuracy)).map(|a| a.captures),
        adaptive: curve,
        equal_area,
        equal_area_needed,
        shortened_picks,
        picks,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The planner on a `timing_size²` set of the mixed sample (its true parameters standing for a
/// fit): clustering every texel, then picks on the representatives.
fn timing(candidates: &[Capture], o: &PlanBenchOptions) -> PickTiming {
    let texels: Vec<Params> = truth(Preset::Mixed, o.timing_size, o.seed)
        .iter()
        .map(|t| Params { sigma: t.sigma, k: t.k, scale: t.specular() + t.grey_albedo() })
        .collect();
    let picks = 5;
    let (mut clustering, mut per_pick) = (Vec::new(), Vec::new());
    let taken: Vec<Taken> = SEED
        .iter()
        .map(|&c| {
            let c = capture(c);
            Taken { light: c.light.direction(), view: c.view.direction(), exposure: Some(1.0) }
        })
        .collect();
    let camera = Camera { min_exposure: DEFAULT_SHORTEST, ..Camera::at(1.0) };
    let mut reps = Vec::new();
    for _ in 0..3 {
        let t = Instant::now();
        reps = cluster(&texels, o.representatives);
        clustering.push(t.elapsed().as_secs_f64());
        let problem = Problem {
            representatives: &reps,
            taken: &taken,
            candidates,
            camera: Some(camera),
            isotropic: true,
            criterion: o.criterion,
        };
        let t = Instant::now();
        let chosen = choose(&problem, picks);
        per_pick.push(t.elapsed().as_secs_f64() / chosen.len().max(1) as f64);
    }
    PickTiming {
        texels: texels.len(),
        representatives: reps.len(),
        candidates: candidates.len(),
        clustering_s: Spread::of(clustering),
        per_pick_s: Spread::of(per_pick),
        picks,
    }
}

/// Runs the whole comparison, calling `progress` after each part.
pub fn run(o: &PlanBenchOptions, progress: &dyn Fn(&str)) -> Result<PlanBench> {
    let started = Instant::now();
    let candidates = face_pairs(o.faces)?;
    let mut samples = Vec::new();
    for preset in Preset::ALL {
        let row = sample(preset, &candidates, o)?;
        progress(&format!("{}: {:.1} s", row.sample, row.seconds));
        samples.push(row);
    }
    let timing = timing(&candidates, o);
    progress("the planner's time per pick");
    Ok(PlanBench {
        size: o.size,
        noise: o.noise,
        faces: o.faces,
        candidates: candidates.len(),
        representatives: o.representatives,
        budget: o.budget,
        criterion: o.criterion,
        paper_captures: 69,
        target_captures: 23,
        samples,
        timing,
        seconds: started.elapsed().as_secs_f64(),
    })
}

impl PlanBench {
    /// The report as Markdown: the table of captures needed and errors at equal counts.
    pub fn markdown(&self, plot: Option<&str>) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "Simulated {0}×{0} sets of each sample at noise {1}, one exposure for every plan (the one `tson simulate` \
             gives the paper's); the adaptive run starts from the {2}-capture seed and picks one capture per refit ({6}-criterion) \
             among {3} candidates (every pair of {4} equal-area faces) for {5} representative texels. Error: RMS over the \
             texels of |Δσ| (rad) and |Δk| against the truth.\n",
            self.size,
            self.noise,
            SEED.len(),
            self.candidates,
            self.faces,
            self.representatives,
            self.criterion.name().to_uppercase()
        );
        let _ = writeln!(
            s,
            "| sample | paper 69: σ / k RMS | captures to reach it: adaptive | equal-area | target ≤ {} |",
            self.target_captures
        );
        let _ = writeln!(s, "|---|---|---|---|---|");
        let needed = |n: Option<usize>, limit: usize| n.map_or(format!("> {limit}"), |n| n.to_string());
        for r in &self.samples {
            let met = r.adaptive_needed.is_some_and(|n| n <= self.target_captures);
            let last_equal = r.equal_area.last().map_or(0, |a| a.captures);
            let _ = writeln!(
                s,
                "| {} | {:.4} / {:.4} | {} | {} | {} |",
                r.sample,
                r.paper.sigma_rms,
                r.paper.k_rms,
                needed(r.adaptive_needed, self.budget),
                needed(r.equal_area_needed, last_equal),
                if met { "met" } else { "not met" }
            );
        }
        let _ =
            writeln!(s, "\nError at equal capture counts, σ / k RMS (equal-area: the plan of the nearest count):\n");
        let _ = writeln!(s, "| sample | captures | adaptive | equal-area (count) | paper |");
        let _ = writeln!(s, "|---|---|---|---|---|");
        for r in &self.samples {
            for n in [10, 20, 30, 69] {
                let ad = r.adaptive_at(n).map_or("—".into(), |a| format!("{:.4} / {:.4}", a.sigma_rms, a.k_rms));
                let ea = r
                    .equal_area_near(n)
                    .map_or("—".into(), |a| format!("{:.4} / {:.4} ({})", a.sigma_rms, a.k_rms, a.captures));
                let paper =
                    if n == 69 { format!("{:.4} / {:.4}", r.paper.sigma_rms, r.paper.k_rms) } else { "—".into() };
                let _ = writeln!(s, "| {} | {n} | {ad} | {ea} | {paper} |", r.sample);
            }
        }
        let t = &self.timing;
        let _ = writeln!(
            s,
            "\nThe planner on a {}-texel set: clustering {:.3} s [{:.3}, {:.3}] per step; one pick among {} candidates \
             for {} representatives {:.4} s [{:.4}, {:.4}].",
            t.texels,
            t.clustering_s.median,
            t.clustering_s.min,
            t.clustering_s.max,
            t.candidates,
            t.representatives,
            t.per_pick_s.median,
            t.per_pick_s.min,
            t.per_pick_s.max
        );
        if let Some(plot) = plot {
            let _ = writeln!(s, "\n![error against captures]({plot})");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::candidates::{same_capture, vectors};

    /// A small run: every sample, each adaptive curve from the seed to the budget without a capture
    /// twice, more accurate at the end than after the seed, and the report naming every sample.
    #[test]
    fn a_small_plan_bench_runs_every_sample_to_its_budget() {
        let o = PlanBenchOptions { size: 8, faces: 12, budget: 12, timing_size: 16, ..Default::default() };
        let b = run(&o, &|_| {}).unwrap();
        assert_eq!(b.samples.len(), Preset::ALL.len());
        for s in &b.samples {
            let counts: Vec<usize> = s.adaptive.iter().map(|a| a.captures).collect();
            assert_eq!(counts, (SEED.len()..=12).collect::<Vec<_>>(), "{}", s.sample);
            let (first, last) = (s.adaptive[0], *s.adaptive.last().unwrap());
            assert!(last.sigma_rms < first.sigma_rms, "{}: {first:?} → {last:?}", s.sample);
            let mut taken: Vec<_> = SEED.iter().map(|&c| vectors(&capture(c))).collect();
            for p in &s.picks {
                assert!(!taken.iter().any(|&t| same_capture(t, vectors(p), true)), "{}: {p:?} twice", s.sample);
                taken.push(vectors(p));
            }
            assert!(s.equal_area.windows(2).all(|w| w[0].captures < w[1].captures));
        }
        let report = b.markdown(None);
        assert!(Preset::ALL.iter().all(|p| report.contains(p.name())), "{report}");
        assert!(b.timing.per_pick_s.median > 0.0 && b.timing.texels == 256);
    }
}
