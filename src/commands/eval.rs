//! `eval`: evidence on a real scan. Samples the file with each method at one ratio and
//! measures every sample against the whole cloud (`pcresample::eval`): Chamfer and
//! Hausdorff-95 in units of the median spacing h, the share of kept points among the
//! cloud's top 10% by surface variation, the mean normal deviation, and ICP registration
//! errors over seeded trials. CPU only, so timings compare like with like.

use crate::args::{EvalMethod, IoArgs};
use crate::files::read_table;
use anyhow::{Context, Result};
use pcresample::eval::{self, icp, metrics, Evaluation, Method, Reference, Spread};
use pcresample::{Engine, Size};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// What `eval` is asked to do.
pub(crate) struct EvalJob<'a> {
    pub(crate) input: &'a Path,
    pub(crate) ratio: f64,
    pub(crate) methods: &'a [EvalMethod],
    pub(crate) seed: u64,
    pub(crate) trials: usize,
    pub(crate) json: bool,
}

/// `eval`: reads the file, builds the reference geometry once, runs and measures each method.
pub(crate) fn eval_file(job: &EvalJob<'_>, io: &IoArgs, quiet: bool) -> Result<()> {
    let show = crate::progress::enabled(quiet);
    let (_, cloud) = read_table(job.input, io, show)?;
    let name = job.input.display().to_string();
    let t = Instant::now();
    let reference = Reference::new(cloud.positions()).with_context(|| name.clone())?;
    let seconds_reference = t.elapsed().as_secs_f64();
    let m = Size::Ratio(job.ratio).resolve(cloud.len());
    let engine = Engine::cpu();
    let bar = crate::progress::Stage::start("eval", Some(job.methods.len() as u64), show);
    let mut rows = Vec::with_capacity(job.methods.len());
    for (done, &method) in job.methods.iter().enumerate() {
        let method = Method::from(method);
        log::info!("{name}: {} for {m} points", method.name());
        let e = eval::evaluate(&cloud, &reference, method, m, job.seed, job.trials, &engine)
            .with_context(|| format!("{name}: {}", method.name()))?;
        rows.push(Row::from(&e));
        bar.set(done as u64 + 1);
    }
    bar.done();
    let summary = Summary {
        command: "eval",
        input: name,
        points: cloud.len(),
        ratio: job.ratio,
        target: m,
        seed: job.seed,
        trials: job.trials,
        device: engine.describe(),
        spacing_h: reference.spacing,
        neighbours: metrics::NEIGHBOURS,
        feature_share_of_cloud: metrics::FEATURE_SHARE,
        icp_motion_degrees: icp::ROTATION_DEGREES,
        icp_motion_shift_h: icp::SHIFT_H,
        seconds_reference,
        methods: rows,
    };
    if job.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        summary.print();
    }
    Ok(())
}

impl From<EvalMethod> for Method {
    fn from(m: EvalMethod) -> Self {
        match m {
            EvalMethod::Uniform => Self::Uniform,
            EvalMethod::Voxel => Self::Voxel,
            EvalMethod::Fps => Self::Fps,
            EvalMethod::Poisson => Self::Poisson,
            EvalMethod::Default => Self::Default,
            EvalMethod::HighPass => Self::HighPass,
            EvalMethod::Pairwise => Self::Pairwise,
        }
    }
}

/// What `eval` reports: printed as JSON (`--json`) or as a text table.
#[derive(Serialize)]
struct Summary {
    command: &'static str,
    input: String,
    points: usize,
    ratio: f64,
    /// M, the points each method is asked for.
    target: usize,
    seed: u64,
    trials: usize,
    device: String,
    /// The unit h of every distance (the cloud's units).
    spacing_h: f64,
    neighbours: usize,
    feature_share_of_cloud: f64,
    icp_motion_degrees: f64,
    icp_motion_shift_h: f64,
    seconds_reference: f64,
    methods: Vec<Row>,
}

/// Median, min and max, as serialised.
#[derive(Serialize)]
struct Range {
    median: f64,
    min: f64,
    max: f64,
}

impl From<Spread> for Range {
    fn from(s: Spread) -> Self {
        Self {
            median: s.median,
            min: s.min,
            max: s.max,
        }
    }
}

/// One method's row.
#[derive(Serialize)]
struct Row {
    method: &'static str,
    kept: usize,
    seconds: f64,
    chamfer_h: f64,
    hausdorff95_h: f64,
    feature_share: f64,
    feature_ratio: f64,
    normal_deviation_deg: f64,
    icp_translation_h: Range,
    icp_rotation_deg: Range,
    icp_iterations: Range,
}

impl From<&Evaluation> for Row {
    fn from(e: &Evaluation) -> Self {
        let (m, r) = (&e.metrics, &e.registration);
        Self {
            method: e.method.name(),
            kept: m.kept,
            seconds: e.seconds,
            chamfer_h: m.chamfer_h,
            hausdorff95_h: m.hausdorff95_h,
            feature_share: m.feature_share,
            feature_ratio: m.feature_ratio,
            normal_deviation_deg: m.normal_deviation_deg,
            icp_translation_h: r.translation_h.into(),
            icp_rotation_deg: r.rotation_deg.into(),
            icp_iterations: r.iterations.into(),
        }
    }
}

impl Summary {
    fn print(&self) {
        println!(
            "{}: {} points, M = {} ({}), h = {:.4e}; features: top {:.0}% by surface variation of {} neighbours; \
             ICP: {} trials of {}° and {} h (seed {}); {}; reference geometry {:.2} s",
            self.input,
            self.points,
            self.target,
            self.ratio,
            self.spacing_h,
            100.0 * self.feature_share_of_cloud,
            self.neighbours,
            self.trials,
            self.icp_motion_degrees,
            self.icp_motion_shift_h,
            self.seed,
            self.device,
            self.seconds_reference
        );
        println!(
            "{:<10} {:>7} {:>8} {:>8} {:>8} {:>9} {:>7} {:>8}  {:<27} icp rot°: med [min,max]",
            "method",
            "kept",
            "seconds",
            "chamfer",
            "haus95",
            "features",
            "vs unif",
            "normal°",
            "icp shift/h: med [min,max]",
        );
        for r in &self.methods {
            let range = |s: &Range| format!("{:.3} [{:.3},{:.3}]", s.median, s.min, s.max);
            println!(
                "{:<10} {:>7} {:>8.3} {:>8.3} {:>8.3} {:>9.3} {:>7.2} {:>8.2}  {:<27} {}",
                r.method,
                r.kept,
                r.seconds,
                r.chamfer_h,
                r.hausdorff95_h,
                r.feature_share,
                r.feature_ratio,
                r.normal_deviation_deg,
                range(&r.icp_translation_h),
                range(&r.icp_rotation_deg)
            );
        }
    }
}
