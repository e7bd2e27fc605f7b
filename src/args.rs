//! The command line's argument types and value parsers, shared by the commands: graph,
//! filter and file options, and parsers that make a malformed or out-of-range value a usage
//! error (exit 2) before any work. Nothing here reads a file or opens a device.

use clap::ValueEnum;
use pcresample::filter::Filter;
use pcresample::generate::Scene;
use pcresample::io;
use pcresample::pipeline::Band;
use pcresample::{DeviceChoice, GraphConfig, GraphKind, Sigma};
use std::path::Path;
use std::str::FromStr;

#[derive(clap::Args, Clone)]
pub(crate) struct GraphArgs {
    /// Neighbour graph: knn:K, radius:T[,MAX] or auto (kNN with k chosen from the cloud: 24
    /// where curvature dominates, 30 where noise does; in memory only) (default: knn:30 for
    /// the covariance filter, knn:10 for the others; demo: knn:48).
    #[arg(long)]
    pub(crate) graph: Option<GraphKind>,
    /// Sigma of the weights: auto (the mean edge length; on kNN graphs past 2^18 points that of a
    /// sixteenth of the rows) or a positive number.
    #[arg(long, default_value = "auto", allow_negative_numbers = true)]
    pub(crate) sigma: Sigma,
    /// Where to run: auto (a hardware GPU when one opens, else the CPU), gpu (any adapter,
    /// lavapipe included) or cpu.
    #[arg(long, default_value = "auto")]
    pub(crate) device: DeviceChoice,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

/// `--filter`: one filter, or a filter bank `bank:FILTER=SHARE,FILTER=SHARE,...` whose
/// shares are each in (0, 1] and sum to 1.
#[derive(Clone, Debug)]
pub(crate) enum FilterSpec {
    /// One filter.
    One(Filter),
    /// A filter bank.
    Bank(Vec<Band>),
}

impl FromStr for FilterSpec {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.strip_prefix("bank:") {
            Some(bank) => parse_bank(bank).map(Self::Bank),
            None => s.parse::<Filter>().map(Self::One).map_err(|e| e.to_string()),
        }
    }
}

/// A filter bank `FILTER=SHARE,FILTER=SHARE,...` (filters may hold commas).
fn parse_bank(spec: &str) -> std::result::Result<Vec<Band>, String> {
    const FORM: &str = "expected bank:FILTER=SHARE,FILTER=SHARE,... (e.g. bank:high-pass=0.7,low-pass=0.3)";
    let mut bands = Vec::new();
    let mut pending = String::new();
    for token in spec.split(',') {
        if !pending.is_empty() {
            pending.push(',');
        }
        pending.push_str(token);
        if let Some((f, share)) = pending.rsplit_once('=') {
            let filter: Filter = f.trim().parse().map_err(|e| format!("bank: {e}"))?;
            let share: f32 = share
                .trim()
                .parse()
                .ok()
                .filter(|v: &f32| *v > 0.0 && *v <= 1.0)
                .ok_or_else(|| format!("bank: the share `{share}` of `{f}` must be a number in (0, 1]"))?;
            bands.push(Band { filter, share });
            pending.clear();
        }
    }
    if !pending.is_empty() || bands.is_empty() {
        return Err(format!("bank: {FORM}"));
    }
    let total: f64 = bands.iter().map(|b| f64::from(b.share)).sum();
    if (total - 1.0).abs() > 1e-6 {
        return Err(format!(
            "bank: the shares sum to {total} (each band's share of M; they must sum to 1)"
        ));
    }
    Ok(bands)
}

/// A number in (0, 1]: `--ratio`.
pub(crate) fn parse_ratio(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(r) if r > 0.0 && r <= 1.0 => Ok(r),
        Ok(_) => Err(format!("`{s}` must be in (0, 1] (a share of the points)")),
        Err(_) => Err(format!("`{s}` is not a number (a share of the points in (0, 1])")),
    }
}

/// One of `--ratios`: its value and the text as given (the output's file name uses the text).
#[derive(Clone, Debug)]
pub(crate) struct RatioArg {
    /// As given, e.g. `0.10`.
    pub(crate) text: String,
    /// Its value.
    pub(crate) value: f64,
}

pub(crate) fn parse_ratio_arg(s: &str) -> std::result::Result<RatioArg, String> {
    Ok(RatioArg {
        text: s.trim().to_owned(),
        value: parse_ratio(s)?,
    })
}

/// A count of points, at least 1: `--count`.
pub(crate) fn parse_count(s: &str) -> std::result::Result<usize, String> {
    match s.trim().parse::<i128>() {
        Ok(m) if m >= 1 => usize::try_from(m).map_err(|_| format!("`{s}` is too large")),
        Ok(_) => Err(format!("`{s}` must be at least 1 (points to keep)")),
        Err(_) => Err(format!("`{s}` is not a whole number")),
    }
}

/// A number in [0, 1]: `--uniform-floor`.
pub(crate) fn parse_floor(s: &str) -> std::result::Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(f) if (0.0..=1.0).contains(&f) => Ok(f),
        Ok(_) => Err(format!("`{s}` must be between 0 and 1 (the uniform share of pi)")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// A positive finite number: `--c`.
pub(crate) fn parse_positive(s: &str) -> std::result::Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{s}` must be a positive number")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// A non-negative finite number: `--noise`.
pub(crate) fn parse_non_negative(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v >= 0.0 && v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{s}` must be a non-negative number")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// `--preset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum Preset {
    /// The authors' published code: Laplacian, radius graph capped at 100, 20% uniform
    /// floor, distinct.
    Reference,
}

/// `eval --methods`: one of `pcresample::eval::Method`, by its name (the list in `--help`
/// is `Method::ALL`, so the two cannot drift apart).
pub(crate) fn method_parser() -> impl clap::builder::TypedValueParser<Value = pcresample::eval::Method> {
    use clap::builder::TypedValueParser;
    use pcresample::eval::Method;
    clap::builder::PossibleValuesParser::new(Method::ALL.map(Method::name)).map(|name| {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .expect("a listed method")
    })
}
/// A generated scene by name (the possible values are listed in `--help`).
pub(crate) fn scene_parser() -> impl clap::builder::TypedValueParser<Value = Scene> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(Scene::ALL.iter().map(|(n, _)| *n))
        .map(|name| Scene::by_name(&name).expect("a listed scene"))
}

/// The name of a generated scene.
pub(crate) fn scene_name(scene: Scene) -> &'static str {
    Scene::ALL.iter().find(|&&(_, s)| s == scene).map_or("?", |&(n, _)| n)
}

/// An output file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum OutputFormat {
    /// Binary PLY.
    Ply,
    /// LAS (from a LAS/LAZ input: its header and records are kept).
    Las,
    /// LAZ (from a LAS/LAZ input).
    Laz,
    /// Text, one point per line, values separated by spaces.
    #[value(alias = "txt")]
    #[serde(rename = "xyz")]
    Xyz,
    /// Text with commas.
    Csv,
}

impl OutputFormat {
    /// The format `--format` names, else the one of `output`'s extension.
    pub(crate) fn of(output: &Path, chosen: Option<Self>) -> Option<Self> {
        chosen.or_else(|| {
            let ext = output.extension()?.to_str()?.to_ascii_lowercase();
            <Self as clap::ValueEnum>::from_str(&ext, true).ok()
        })
    }

    /// LAS or LAZ: written from the input's own records.
    pub(crate) fn is_las(self) -> bool {
        matches!(self, Self::Las | Self::Laz)
    }
}

/// Filter options shared by `resample` and `score`.
#[derive(clap::Args, Clone)]
pub(crate) struct FilterArgs {
    /// covariance (the default: the graph-weighted local covariance's squared surface
    /// variation, geometry alone; covariance:1 unsquared), high-pass (the default with
    /// --attributes: the squared local variation), high-pass:1 (its norm), low-pass,
    /// all-pass, pairwise, reference, polynomial:h0,h1,..[@W|transition|normalized|laplacian],
    /// polynomial-rv:h0,h1,..[@op][#PROBES], ideal-low-pass:B[,ORDER[,PROBES[,SEED]]], or
    /// (resample) a bank: bank:FILTER=SHARE,FILTER=SHARE,... with shares summing to 1.
    #[arg(long)]
    pub(crate) filter: Option<FilterSpec>,
    /// Attribute signals with weights, e.g. rgb:0.5,intensity:2 (rgb: three channels in
    /// [0, 1]; any other name: that column's values as stored).
    #[arg(long, value_parser = parse_attribute, value_delimiter = ',')]
    pub(crate) attributes: Option<Vec<AttributeArg>>,
    /// The paper's c: the coordinates' scale against the attributes (default 1; positive).
    #[arg(long, value_parser = parse_positive, allow_negative_numbers = true)]
    pub(crate) c: Option<f32>,
}

impl FilterArgs {
    /// `--filter`, else the default: the covariance filter, or the high-pass when
    /// `--attributes` asks for signals (the covariance scores geometry alone).
    pub(crate) fn spec(&self) -> FilterSpec {
        self.filter
            .clone()
            .unwrap_or(FilterSpec::One(Filter::default_for(self.attributes.is_some())))
    }
}

/// One `--attributes` item, NAME[:WEIGHT] (weight 1 when omitted).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct AttributeArg {
    /// The column (or `rgb`).
    pub(crate) name: String,
    /// Its weight against the coordinates.
    pub(crate) weight: f32,
}

/// Parses NAME[:WEIGHT] with a finite weight.
pub(crate) fn parse_attribute(item: &str) -> std::result::Result<AttributeArg, String> {
    let (name, w) = item.split_once(':').unwrap_or((item, "1"));
    if name.is_empty() {
        return Err(format!("`{item}`: no attribute name (NAME:WEIGHT)"));
    }
    let weight = w
        .parse()
        .ok()
        .filter(|w: &f32| w.is_finite())
        .ok_or_else(|| format!("bad weight `{w}` for `{name}` (NAME:WEIGHT)"))?;
    Ok(AttributeArg {
        name: name.to_owned(),
        weight,
    })
}

/// Input and output options shared by the file commands.
#[derive(clap::Args, Clone, Default)]
pub(crate) struct IoArgs {
    /// Reject points with NaN or infinite coordinates (default: skip them, with a count).
    #[arg(long)]
    pub(crate) strict: bool,
    /// Column names of a text input without a header, e.g. x,y,z,intensity.
    #[arg(long, value_delimiter = ',')]
    pub(crate) columns: Option<Vec<String>>,
    /// Output format: ply, las, laz (input LAS/LAZ only), xyz (or txt) or csv (default: by
    /// the output's extension).
    #[arg(long, value_enum)]
    pub(crate) format: Option<OutputFormat>,
    /// Read only the points inside the box minx,miny,minz,maxx,maxy,maxz (any format; a COPC
    /// file decodes only the octree nodes that meet it).
    #[arg(long, value_parser = parse_bounds, allow_hyphen_values = true)]
    pub(crate) bounds: Option<io::Bounds>,
    /// COPC files only: read the octree nodes down to this depth (0: the root node).
    #[arg(long)]
    pub(crate) max_depth: Option<u32>,
}

fn parse_bounds(s: &str) -> std::result::Result<io::Bounds, String> {
    io::Bounds::parse(s)
}

/// The graph options as the core's configuration.
pub(crate) fn graph_config(args: &GraphArgs) -> GraphConfig {
    GraphConfig {
        kind: args.graph.unwrap_or_default(),
        sigma: args.sigma,
    }
}

/// The graph `filter` is scored on: `--graph`, else the filter's default
/// ([`pcresample::Filter::default_graph`]).
pub(crate) fn graph_for(args: &GraphArgs, filter: pcresample::Filter) -> GraphConfig {
    GraphConfig {
        kind: args.graph.unwrap_or(filter.default_graph()),
        sigma: args.sigma,
    }
}

/// When `resample`, `score` and `denoise` cut their input into tiles.
#[derive(clap::Args, Clone, Default)]
pub(crate) struct TileArgs {
    /// Run in spatial tiles of about N points each, on the CPU path (the same result as in
    /// memory; for inputs larger than memory). Default: tiles only when the job would not
    /// fit --memory.
    #[arg(long, value_parser = parse_count)]
    pub(crate) tile_points: Option<usize>,
    /// Memory the job may use, e.g. 8G or 512M (default: the machine's available memory);
    /// a larger input runs in tiles (below about 15 bytes a point even those exceed it, and
    /// a warning says so).
    #[arg(long, value_parser = parse_size)]
    pub(crate) memory: Option<u64>,
}

/// A size in bytes: a number with an optional K, M, G or T suffix (powers of 1024).
pub(crate) fn parse_size(s: &str) -> std::result::Result<u64, String> {
    let t = s.trim();
    let (num, unit) = match t.char_indices().find(|(_, c)| c.is_ascii_alphabetic()) {
        Some((i, _)) => t.split_at(i),
        None => (t, ""),
    };
    let scale: u64 = match unit.trim().to_ascii_uppercase().trim_end_matches(['B', 'I']) {
        "" => 1,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return Err(format!("`{s}`: a size such as 8G, 512M or 1073741824")),
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: a size such as 8G, 512M or 1073741824"))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err(format!("`{s}`: a positive size"));
    }
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        clippy::cast_precision_loss,
        reason = "a byte count"
    )]
    Ok((v * scale as f64) as u64)
}
