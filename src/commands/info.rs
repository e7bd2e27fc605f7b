//! `info`: count, box, attributes and spacing of a point file, read as a stream.

use crate::args::IoArgs;
use crate::files::{read_options, with_progress};
use anyhow::{Context, Result};
use pcresample::graph::cpu;
use pcresample::io::{self, Format};
use pcresample::{GraphConfig, GraphKind, PointCloud, Sigma};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Points `info` keeps for the spacing: every point of a file this size or smaller, a
/// regular subsample (every 2nd, 4th, ... point) of a larger one, so memory stays bounded.
const INFO_SAMPLE: usize = 1 << 21;

/// Reads a file for `info` batch by batch (`io::scan::summarize`: nothing per point kept
/// but the spacing sample), with the progress bar of [`read_table`].
fn summarize_input(input: &Path, io: &IoArgs, show: bool) -> Result<io::scan::Summary> {
    let options = read_options(io);
    let summary = with_progress(&options, show, || io::scan::summarize(input, &options, INFO_SAMPLE))?;
    anyhow::ensure!(
        summary.points > 0,
        "{}: the file holds no point{}",
        input.display(),
        if summary.skipped > 0 {
            format!(" with finite coordinates ({} skipped)", summary.skipped)
        } else {
            String::new()
        }
    );
    Ok(summary)
}

/// `info`: count, box, attributes and spacing, read as a stream (bounded memory); for
/// LAS/LAZ also the header (version, point format, scale, offset, CRS, VLRs, point fields).
pub(crate) fn info_file(input: &Path, iox: &IoArgs, json_out: bool, quiet: bool) -> Result<()> {
    let t = Instant::now();
    let summary = summarize_input(input, iox, crate::progress::enabled(quiet))?;
    let cloud = PointCloud::from_f64(&summary.sample).with_context(|| input.display().to_string())?;
    let t_read = t.elapsed().as_secs_f64();
    let spacing = Spacing::of(&cloud)?;
    let las = match Format::of(input) {
        Ok(Format::Las | Format::Laz) => Some(LasHeader::from(io::las::info(input)?)),
        _ => None,
    };
    let info = Info {
        input: input.display().to_string(),
        points: summary.points,
        skipped_non_finite: summary.skipped,
        min: summary.min,
        max: summary.max,
        attributes: summary.columns.iter().map(Field::from).collect(),
        rgb: summary.rgb,
        median_spacing: spacing.median,
        mean_spacing: spacing.mean,
        points_with_a_duplicate: spacing.duplicates,
        spacing_points: summary.sample.len(),
        spacing_every: summary.sample_every,
        bounds: iox.bounds.map(|b| [b.min, b.max]),
        max_depth: iox.max_depth,
        seconds_read: t_read,
        las,
    };
    if json_out {
        println!("{}", serde_json::to_string(&info)?);
    } else {
        info.print();
    }
    Ok(())
}

/// Spacing: the median nearest-neighbour distance of every point (kNN k = 1, CPU path), of
/// the sample's points in a file over [`INFO_SAMPLE`] points.
struct Spacing {
    median: f32,
    mean: f32,
    duplicates: usize,
}

impl Spacing {
    fn of(cloud: &PointCloud) -> Result<Self> {
        let config = GraphConfig {
            kind: GraphKind::knn(1),
            sigma: Sigma::Auto,
        };
        let g = cpu::build_graph(cloud, &config)?;
        let mut d: Vec<f32> = g.dist2.iter().map(|v| v.sqrt()).collect();
        d.sort_by(f32::total_cmp);
        Ok(Self {
            median: d.get(d.len() / 2).copied().unwrap_or(0.0),
            mean: g.sigma,
            duplicates: d.iter().filter(|&&v| v == 0.0).count(),
        })
    }
}

/// A column: its name and type.
#[derive(Serialize)]
struct Field {
    name: String,
    #[serde(rename = "type")]
    ty: &'static str,
}

impl From<&(String, io::ScalarType)> for Field {
    fn from((name, ty): &(String, io::ScalarType)) -> Self {
        Self {
            name: name.clone(),
            ty: ty.ply_name(),
        }
    }
}

/// One (E)VLR of a LAS/LAZ header.
#[derive(Serialize)]
struct Record {
    user_id: String,
    record_id: u16,
    description: String,
    length: u64,
    extended: bool,
}

/// The LAS/LAZ header as `info` reports it.
#[derive(Serialize)]
struct LasHeader {
    version: String,
    point_format: u8,
    compressed: bool,
    record_length: u16,
    points: u64,
    scale: [f64; 3],
    offset: [f64; 3],
    crs: Option<String>,
    vlrs: Vec<Record>,
    fields: Vec<Field>,
}

impl From<io::las::LasInfo> for LasHeader {
    fn from(h: io::las::LasInfo) -> Self {
        Self {
            version: format!("{}.{}", h.version.0, h.version.1),
            point_format: h.point_format,
            compressed: h.compressed,
            record_length: h.record_length,
            points: h.points,
            scale: h.scale,
            offset: h.offset,
            crs: h.crs,
            vlrs: h
                .vlrs
                .into_iter()
                .map(|r| Record {
                    user_id: r.user_id,
                    record_id: r.record_id,
                    description: r.description,
                    length: r.length,
                    extended: r.extended,
                })
                .collect(),
            fields: h.fields.iter().map(Field::from).collect(),
        }
    }
}

/// What `info` reports: printed as JSON (`--json`) or as text.
#[derive(Serialize)]
struct Info {
    input: String,
    points: usize,
    skipped_non_finite: usize,
    min: [f64; 3],
    max: [f64; 3],
    attributes: Vec<Field>,
    rgb: bool,
    median_spacing: f32,
    mean_spacing: f32,
    points_with_a_duplicate: usize,
    spacing_points: usize,
    spacing_every: usize,
    bounds: Option<[[f64; 3]; 2]>,
    max_depth: Option<u32>,
    seconds_read: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    las: Option<LasHeader>,
}

impl Info {
    fn print(&self) {
        let names: Vec<String> = self
            .attributes
            .iter()
            .map(|f| format!("{} ({})", f.name, f.ty))
            .collect();
        let (lo, hi) = (self.min, self.max);
        println!(
            "{}: {} points{}; x {:.3}..{:.3}, y {:.3}..{:.3}, z {:.3}..{:.3}; attributes: {}; nearest-neighbour spacing median {}, mean {}; {} points have an exact duplicate; read in {:.2} s",
            self.input,
            self.points,
            if self.skipped_non_finite > 0 { format!(" ({} non-finite skipped)", self.skipped_non_finite) } else { String::new() },
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            lo[2],
            hi[2],
            if names.is_empty() { "none".to_owned() } else { names.join(", ") },
            significant(f64::from(self.median_spacing)),
            significant(f64::from(self.mean_spacing)),
            self.points_with_a_duplicate,
            self.seconds_read
        );
        if self.spacing_every > 1 {
            println!(
                "  (spacing and duplicates of every {}th point: {} of the {} points; memory stays bounded)",
                self.spacing_every, self.spacing_points, self.points
            );
        }
        if let Some(h) = &self.las {
            h.print();
        }
    }
}

impl LasHeader {
    fn print(&self) {
        let g = |v: [f64; 3]| v.map(|x| x.to_string()).join(" ");
        let records: Vec<String> = self
            .vlrs
            .iter()
            .map(|r| {
                let kind = if r.extended { "EVLR " } else { "" };
                format!(
                    "{kind}{}/{} \"{}\" ({} B)",
                    r.user_id, r.record_id, r.description, r.length
                )
            })
            .collect();
        let fields: Vec<String> = self.fields.iter().map(|f| format!("{} ({})", f.name, f.ty)).collect();
        println!(
            "{}LAS {}, point format {} ({}-byte records, {} points declared); scale {}, offset {}; CRS: {}; records: {}; point fields: x, y, z, {}",
            if self.compressed { "LAZ: " } else { "" },
            self.version,
            self.point_format,
            self.record_length,
            self.points,
            g(self.scale),
            g(self.offset),
            self.crs.as_deref().unwrap_or("none"),
            if records.is_empty() { "none".to_owned() } else { records.join(", ") },
            fields.join(", ")
        );
    }
}

/// `v` to 4 significant digits: plain from 0.001 to 99999, else in exponent notation
/// (`1.234e-5`); 0 as `0`.
fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".to_owned() } else { v.to_string() };
    }
    #[allow(clippy::cast_possible_truncation, reason = "a decimal exponent of a finite f64")]
    let e = v.abs().log10().floor() as i32;
    if (-3..5).contains(&e) {
        format!("{v:.*}", usize::try_from(3 - e).unwrap_or(0))
    } else {
        format!("{v:.3e}")
    }
}
