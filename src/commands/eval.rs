//! `eval`: evidence on a real scan. Samples the file with each method at one ratio and
//! measures every sample against the whole cloud (`pcresample::eval`): Chamfer and
//! Hausdorff-95 in units of the median spacing h, the share of kept points among the
//! cloud's top 10% by surface variation, the mean normal deviation, and ICP registration
//! errors over seeded trials. CPU only, so timings compare like with like. `--extra
//! NAME=FILE[@SECONDS]` adds another tool's sample of the same scan as a row
//! ([`super::eval_extra`]).

use super::eval_extra::{self, Extra};
use crate::args::{method_parser, parse_count, parse_ratio, IoArgs};
use crate::files::read_table;
use crate::usage::usage_ensure;
use anyhow::{Context, Result};
use pcresample::eval::{self, external, icp, metrics, Evaluation, Method, Reference, Spread};
use pcresample::{Engine, Size};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `eval`'s arguments.
#[derive(clap::Args)]
pub(crate) struct EvalArgs {
    /// Input (.las, .laz, .ply, .pcd, .xyz, .csv, .txt, .f32).
    pub(crate) input: PathBuf,
    /// Share of the points each method keeps, in (0, 1].
    #[arg(long, default_value_t = 0.05, value_parser = parse_ratio, allow_negative_numbers = true)]
    ratio: f64,
    /// Methods, comma-separated (default: all).
    #[arg(long, value_parser = method_parser(), value_delimiter = ',', default_values = Method::ALL.map(Method::name))]
    methods: Vec<Method>,
    /// Seed of the random samplers and of the ICP motions.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// ICP trials (different motions), at least 1.
    #[arg(long, default_value_t = 5, value_parser = parse_count, allow_negative_numbers = true)]
    trials: usize,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Also draw each method's feature share against its Hausdorff-95 into OUT.svg.
    #[arg(long, value_name = "OUT.svg")]
    plot: Option<PathBuf>,
    /// Another tool's sample of INPUT as one more row (repeatable): its kept points in FILE
    /// (any format read here; need not be INPUT's own points: each takes the normal and
    /// feature flag of its nearest INPUT point), SECONDS the peer's own time for it.
    #[arg(long, value_name = "NAME=FILE[@SECONDS]")]
    extra: Vec<Extra>,
    #[command(flatten)]
    pub(crate) io: IoArgs,
}

/// `eval`: checks the arguments that need no reading, then runs [`eval_file`].
pub(crate) fn eval(args: &EvalArgs, quiet: bool) -> Result<()> {
    usage_ensure!(
        args.io.format.is_none(),
        "eval writes no file: --format is for resample, score and denoise"
    );
    if let Some(out) = &args.plot {
        usage_ensure!(
            out.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg")),
            "{}: --plot writes SVG (name the file .svg)",
            out.display()
        );
        crate::files::check_folder(out)?;
    }
    eval_extra::check(&args.extra)?;
    eval_file(args, quiet)
}

/// `eval`: reads the file, builds the reference geometry once, runs and measures each method.
fn eval_file(job: &EvalArgs, quiet: bool) -> Result<()> {
    let show = crate::progress::enabled(quiet);
    let (_, cloud) = read_table(&job.input, &job.io, show)?;
    // The extras before the long work, so a bad file fails at once.
    let extras = job
        .extra
        .iter()
        .map(|e| eval_extra::read(e, &job.io, cloud.origin(), show).map(|kept| (e, kept)))
        .collect::<Result<Vec<_>>>()?;
    let name = job.input.display().to_string();
    let t = Instant::now();
    let reference = Reference::new(cloud.positions()).with_context(|| name.clone())?;
    let seconds_reference = t.elapsed().as_secs_f64();
    let m = Size::Ratio(job.ratio).resolve(cloud.len());
    let engine = Engine::cpu();
    let total = job.methods.len() + extras.len();
    let bar = crate::progress::Stage::start("eval", Some(total as u64), show);
    let mut rows = Vec::with_capacity(total);
    for (done, &method) in job.methods.iter().enumerate() {
        log::info!("{name}: {} for {m} points", method.name());
        let e = eval::evaluate(&cloud, &reference, method, m, job.seed, job.trials, &engine)
            .with_context(|| format!("{name}: {}", method.name()))?;
        rows.push(Row::from(&e));
        bar.set(done as u64 + 1);
    }
    for (extra, kept) in &extras {
        log::info!(
            "{name}: {} ({} points of {})",
            extra.name,
            kept.len(),
            extra.file.display()
        );
        let e = external::evaluate(&reference, kept, job.trials, job.seed)
            .with_context(|| format!("{name}: --extra {} ({})", extra.name, extra.file.display()))?;
        rows.push(Row::external(extra, &e));
        bar.set(rows.len() as u64);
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
    if let Some(out) = &job.plot {
        plot(&summary, out)?;
    }
    if job.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        summary.print();
    }
    Ok(())
}

/// `--plot`: the trade-off that matters, each method's feature ratio against its
/// Hausdorff-95 (one labelled marker per method; up and to the left is better), as SVG
/// written through a temporary file and a rename.
fn plot(summary: &Summary, out: &Path) -> Result<()> {
    use plotters::prelude::*;
    let (xs, ys): (Vec<f64>, Vec<f64>) = summary
        .methods
        .iter()
        .map(|r| (r.hausdorff95_h, r.feature_ratio))
        .unzip();
    let span = |v: &[f64], floor: f64| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min).min(floor);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max).max(lo + 1e-9);
        let pad = 0.12 * (hi - lo);
        (lo - pad).max(0.0)..hi + pad
    };
    let (x, y) = (span(&xs, f64::INFINITY), span(&ys, 2.2));
    let uniform = summary.methods.iter().find(|r| r.method == Method::Uniform.name());
    let any_off_cloud = summary.methods.iter().any(|r| r.on_cloud < r.kept);
    let name = Path::new(&summary.input)
        .file_name()
        .map_or(summary.input.clone(), |n| n.to_string_lossy().into_owned());
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (840, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let caption = format!(
            "{name}: {} of {} points ({}%), seed {}",
            summary.target,
            summary.points,
            100.0 * summary.ratio,
            summary.seed
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 20))
            .margin(20)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(x, y)?;
        chart
            .configure_mesh()
            .x_desc("Hausdorff-95 in units of the median spacing h (lower covers better)")
            .y_desc("feature share / 0.10 (uniform: about 1)")
            .draw()?;
        // The goal of a default sampler: left of uniform's Hausdorff-95, above twice its
        // feature share.
        let grey = RGBColor(150, 150, 150);
        if let Some(u) = uniform {
            let (x0, x1) = (chart.x_range().start, chart.x_range().end);
            let (y0, y1) = (chart.y_range().start, chart.y_range().end);
            chart.draw_series(LineSeries::new([(u.hausdorff95_h, y0), (u.hausdorff95_h, y1)], grey))?;
            chart.draw_series(LineSeries::new([(x0, 2.0), (x1, 2.0)], grey))?;
            chart.draw_series(std::iter::once(Text::new(
                "goal: left of uniform, above 2",
                (x0, 2.0),
                ("sans-serif", 13).into_font().color(&grey),
            )))?;
        }
        // Built-in methods as blue circles labelled above, `--extra` rows as red triangles
        // labelled below (peers land beside their built-in twins); `*` marks a sample that
        // is not the cloud's own points.
        chart.draw_series(summary.methods.iter().filter(|r| r.file.is_none()).map(|r| {
            EmptyElement::at((r.hausdorff95_h, r.feature_ratio))
                + Circle::new((0, 0), 5, BLUE.filled())
                + Text::new(r.label(), (8, -14), ("sans-serif", 15))
        }))?;
        chart.draw_series(summary.methods.iter().filter(|r| r.file.is_some()).map(|r| {
            EmptyElement::at((r.hausdorff95_h, r.feature_ratio))
                + TriangleMarker::new((0, 0), 6, RED.filled())
                + Text::new(r.label(), (8, 2), ("sans-serif", 15).into_font().color(&RED))
        }))?;
        if any_off_cloud {
            let (x0, y1) = (chart.x_range().start, chart.y_range().end);
            chart.draw_series(std::iter::once(Text::new(
                "* not points of the input cloud",
                (x0, y1),
                ("sans-serif", 13).into_font().color(&grey),
            )))?;
        }
        root.present()?;
    }
    pcresample::io::atomic_write(out, |w| {
        w.write_all(svg.as_bytes()).map_err(|e| pcresample::Error::File {
            path: out.to_path_buf(),
            what: e.to_string(),
        })
    })?;
    Ok(())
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
    method: String,
    /// The file of an `--extra` row (absent for a built-in method).
    #[serde(skip_serializing_if = "Option::is_none")]
    file: Option<String>,
    kept: usize,
    /// Kept points that are points of the cloud (within `external::ON_CLOUD_H` h): `kept`
    /// for a built-in method.
    on_cloud: usize,
    /// Seconds to choose the points; an `--extra` row's as given (null when not).
    seconds: Option<f64>,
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
            method: e.method.name().to_owned(),
            file: None,
            kept: m.kept,
            on_cloud: m.kept,
            seconds: Some(e.seconds),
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

impl Row {
    /// The row of an `--extra` sample.
    fn external(extra: &Extra, e: &external::External) -> Self {
        let (m, r) = (&e.metrics, &e.registration);
        Self {
            method: extra.name.clone(),
            file: Some(extra.file.display().to_string()),
            kept: m.kept,
            on_cloud: e.on_cloud,
            seconds: extra.seconds,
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

    /// The name as printed and plotted: `*` marks a sample that is not all the cloud's own
    /// points.
    fn label(&self) -> String {
        if self.on_cloud < self.kept {
            format!("{}*", self.method)
        } else {
            self.method.clone()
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
        let w = self.methods.iter().map(|r| r.label().len()).max().unwrap_or(0).max(10);
        println!(
            "{:<w$} {:>7} {:>8} {:>8} {:>8} {:>9} {:>7} {:>8}  {:<27} icp rot°: med [min,max]",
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
            let seconds = r.seconds.map_or("-".to_owned(), |s| format!("{s:.3}"));
            println!(
                "{:<w$} {:>7} {:>8} {:>8.3} {:>8.3} {:>9.3} {:>7.2} {:>8.2}  {:<27} {}",
                r.label(),
                r.kept,
                seconds,
                r.chamfer_h,
                r.hausdorff95_h,
                r.feature_share,
                r.feature_ratio,
                r.normal_deviation_deg,
                range(&r.icp_translation_h),
                range(&r.icp_rotation_deg)
            );
        }
        for r in self.methods.iter().filter(|r| r.file.is_some()) {
            let time = if r.seconds.is_some() {
                "seconds as given"
            } else {
                "no seconds given"
            };
            println!(
                "{}: --extra {} ({time}); {} of {} kept points are the cloud's own{}",
                r.method,
                r.file.as_deref().unwrap_or_default(),
                r.on_cloud,
                r.kept,
                if r.on_cloud < r.kept { " (*)" } else { "" }
            );
        }
    }
}
